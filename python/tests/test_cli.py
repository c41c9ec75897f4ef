"""The console script is the Rust CLI, and a Python-driven run writes the same numbers as `fissure run`."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import fissure
from conftest import BALLISTIC, run_cli


def bits(a: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(a, dtype=np.float64).view(np.uint64)


@pytest.fixture(scope="module")
def cli_result(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """`fissure run scenarios/ballistic.toml` through the installed console script."""
    d = tmp_path_factory.mktemp("cli")
    p = run_cli(["run", str(BALLISTIC), "-o", "cli.h5", "-q"], cwd=d)
    assert p.returncode == 0, p.stderr
    assert "run `ballistic`: t = 2.000000e0 s in 2000 steps" in p.stdout
    assert "output cli.h5 (41 frames)" in p.stdout
    return d / "cli.h5"


def test_run_to_file_writes_what_the_cli_writes(cli_result: Path, tmp_path: Path) -> None:
    s = fissure.Scene.from_toml(BALLISTIC)
    summary = s.run_to_file(tmp_path / "py.h5")
    assert summary["steps"] == 2000 and summary["frames"] == 41 and summary["particles"] == 1000
    assert summary["output"] == str(tmp_path / "py.h5")
    assert summary["text"].startswith("run `ballistic`: t = 2.000000e0 s in 2000 steps")
    assert (tmp_path / "py.xmf").exists()
    with fissure.open(cli_result) as cli, fissure.open(tmp_path / "py.h5") as py:
        assert cli.complete and py.complete
        assert np.array_equal(cli.times, py.times)
        for i in (0, len(cli) // 2, -1):
            a, b = cli.frame(i)["shot"], py.frame(i)["shot"]
            assert a.keys() == b.keys()
            for field in a:
                assert np.array_equal(bits(a[field]), bits(b[field])), (i, field)
        for name in cli.series_names:
            assert np.array_equal(bits(cli.series_table(name)), bits(py.series_table(name))), name
    # and the scene ends where the file does
    assert np.array_equal(bits(s.body("shot").position), bits(fissure.open(cli_result).field("shot", "position")))


def test_a_python_step_loop_matches_the_cli(cli_result: Path) -> None:
    # run() without `every` lands on the scenario's frame and series times, as `fissure run` does
    s = fissure.Scene.from_toml(BALLISTIC)
    frames: list[np.ndarray] = []
    s.run(callback=lambda scene: frames.append(scene.body("shot").position))
    assert s.step_count == 2000
    with fissure.open(cli_result) as cli:
        assert np.array_equal(bits(s.body("shot").position), bits(cli.field("shot", "position", -1)))
        # the callback saw every series time; every 5th is a frame time
        assert len(frames) == 200
        assert np.array_equal(bits(frames[49]), bits(cli.field("shot", "position", 10)))
        # the probe and energy values agree with the series written by the CLI
        energy = cli.series("energy")
        assert s.energies()["kinetic"] == energy["kinetic"][-1]
        corner = cli.series("corner")
        assert s.probe("corner").tolist() == [corner[c][-1] for c in s.probe_columns("corner")]
    # a loop of plain step() calls to the same output times gives the same numbers too
    s2 = fissure.Scene.from_toml(BALLISTIC)
    k = 0
    while not s2.done:
        k += 1
        target = min(k * 0.01, s2.end_time)
        while s2.time < target - 1e-9 * 0.01:
            s2.step(until=target)
    assert np.array_equal(bits(s2.body("shot").position), bits(s.body("shot").position))


def test_python_m_fissure_is_the_same_cli(tmp_path: Path) -> None:
    p = run_cli(["check", str(BALLISTIC)], cwd=tmp_path, module=True)
    assert p.returncode == 0, p.stderr
    assert p.stdout.startswith(f"{BALLISTIC}: ok")
    assert "body `shot` (particles): 1000 particles" in p.stdout
    p = run_cli(["--version"], cwd=tmp_path, module=True)
    assert p.returncode == 0 and p.stdout.strip() == f"fissure {fissure.__version__}"


def test_cli_exit_codes(tmp_path: Path, cli_result: Path) -> None:
    p = run_cli(["info", str(cli_result)], cwd=tmp_path)
    assert p.returncode == 0 and "status          complete (run finished)" in p.stdout
    p = run_cli(["run"], cwd=tmp_path)
    assert p.returncode == 2 and "Usage" in p.stderr
    p = run_cli(["info", str(tmp_path / "nothing.h5")], cwd=tmp_path)
    assert p.returncode == 2
    from fissure._cli import main

    assert main(["check", str(BALLISTIC)]) == 0
