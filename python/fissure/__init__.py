"""fissure: SPH for fluid-filled thin shells, from Python.

Load a scenario with :meth:`Scene.from_toml` or :meth:`Scene.from_dict` (the same loader and checks as the
``fissure`` command), step it (:meth:`Scene.step`, :meth:`Scene.run`) and read its bodies as numpy arrays, or
run it to a result file (:meth:`Scene.run_to_file`) and read that with :func:`open`. See docs/python.md.
"""

from ._core import Body, ScenarioError, Scene, SimulationError, __version__, dict_to_toml
from .plot import plot_probe_vs_reference, plot_series, plot_speed_accuracy
from .result import Result, open

__all__ = [
    "Body",
    "Result",
    "ScenarioError",
    "Scene",
    "SimulationError",
    "__version__",
    "dict_to_toml",
    "open",
    "plot_probe_vs_reference",
    "plot_series",
    "plot_speed_accuracy",
]
