"""``python -m fissure``: the ``fissure`` command line."""

from ._cli import run

run()
