"""Shared fixtures: the repository, its example scenarios, a small scenario as a dict, and the CLI."""

from __future__ import annotations

import copy
import os
import shutil
import subprocess
import sys
import sysconfig
from pathlib import Path
from typing import Any

import pytest

REPO = Path(__file__).resolve().parents[2]
BALLISTIC = REPO / "scenarios" / "ballistic.toml"
BALLISTIC_2D = REPO / "scenarios" / "ballistic_2d.toml"

# A small 3-D scene: a cube of particles thrown up under gravity, a floor, two probes.
SMALL: dict[str, Any] = {
    "simulation": {
        "name": "small",
        "end_time": 0.2,
        "output_interval": 0.05,
        "series_interval": 0.01,
        "max_dt": 1e-3,
        "gravity": [0.0, 0.0, -9.81],
    },
    "material": [{"name": "steel", "density": 7800.0}],
    "body": [
        {
            "name": "cube",
            "kind": "particles",
            "material": "steel",
            "spacing": 0.05,
            "shape": {"type": "box", "min": [0.0, 0.0, 0.5], "max": [0.2, 0.2, 0.7]},
            "velocity": [1.0, 0.0, 2.0],
        }
    ],
    "plane": [{"name": "floor", "point": [0.0, 0.0, 0.0], "normal": [0.0, 0.0, 1.0], "restitution": 0.5}],
    "probe": [
        {"name": "first", "body": "cube", "kind": "particle", "index": 0, "quantity": "position"},
        {
            "name": "speed",
            "body": "cube",
            "kind": "region",
            "region": {"min": [-9.0, -9.0, -9.0], "max": [9.0, 9.0, 9.0]},
            "quantity": "velocity.norm",
            "reduce": "max",
        },
    ],
}


@pytest.fixture
def small() -> dict[str, Any]:
    """A fresh copy of the small scenario dict (tests may change it)."""
    return copy.deepcopy(SMALL)


def console_script() -> str:
    """The installed `fissure` console script."""
    name = "fissure.exe" if os.name == "nt" else "fissure"
    candidate = Path(sysconfig.get_path("scripts")) / name
    if candidate.exists():
        return str(candidate)
    found = shutil.which("fissure")
    if found is None:
        pytest.fail("the `fissure` console script is not installed (pip install . installs it)")
    return found


def run_cli(args: list[str], cwd: Path, module: bool = False) -> subprocess.CompletedProcess[str]:
    """Runs the installed CLI (the console script, or `python -m fissure`)."""
    prog = [sys.executable, "-m", "fissure"] if module else [console_script()]
    return subprocess.run(prog + args, cwd=cwd, capture_output=True, text=True, timeout=300, check=False)
