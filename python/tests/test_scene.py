"""Scenes from dicts and TOML files, stepped from Python: fields, velocities, energies, probes, errors."""

from __future__ import annotations

import subprocess
import sys
import textwrap
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import fissure
from conftest import BALLISTIC, BALLISTIC_2D, SMALL


def test_scene_from_toml_file() -> None:
    s = fissure.Scene.from_toml(BALLISTIC)
    assert s.name == "ballistic"
    assert s.dimension == 3
    assert s.bodies == ["shot"]
    assert s.probes == ["corner", "low_count"]
    assert s.stages == ["gravity", "floor"]
    assert s.time == 0.0 and s.step_count == 0 and not s.done
    assert s.end_time == 2.0 and s.output_interval == 0.05 and s.series_interval == 0.01
    assert s.particle_count == 1000
    assert s.source == BALLISTIC.read_text()
    assert s.source_path == str(BALLISTIC)
    shot = s.body("shot")
    assert len(shot) == 1000
    assert shot.kind == "particles" and shot.spacing == pytest.approx(0.02) and not shot.fixed
    assert shot.fields == ["position", "velocity", "acceleration", "mass", "volume"]
    x = shot.position
    assert x.shape == (1000, 3) and x.dtype == np.float64
    assert x[:, 2].min() == pytest.approx(1.01) and x[:, 0].max() == pytest.approx(0.19)
    np.testing.assert_array_equal(shot.velocity, np.tile([2.0, 0.0, 3.0], (1000, 1)))
    assert shot["mass"].shape == (1000,)
    np.testing.assert_allclose(shot.mass, 7800.0 * 0.02**3)
    assert set(shot.to_dict()) == set(shot.fields)
    assert "volume" in shot and "density" not in shot


def test_scene_from_dict_and_step(small: dict[str, Any]) -> None:
    s = fissure.Scene.from_dict(small)
    assert s.bodies == ["cube"] and s.source_path == "<dict>"
    cube = s.body("cube")
    n = len(cube)
    assert n == 64
    x0, v0 = cube.position, cube.velocity
    dt = s.step()
    assert dt == pytest.approx(1e-3)
    assert s.time == pytest.approx(1e-3) and s.step_count == 1
    g = np.array([0.0, 0.0, -9.81])
    # velocity Verlet under constant gravity is exact: x = x0 + v0 t + g t^2 / 2
    np.testing.assert_allclose(cube.position, x0 + v0 * dt + 0.5 * g * dt**2, rtol=0, atol=1e-14)
    np.testing.assert_allclose(cube.velocity, v0 + g * dt, rtol=0, atol=1e-14)
    np.testing.assert_allclose(cube.acceleration, np.tile(g, (n, 1)))
    # the arrays are copies: changing them does not change the scene
    x = cube.position
    x[:] = 0.0
    assert cube.position[0, 2] != 0.0


def test_dict_and_toml_of_the_same_scene_agree() -> None:
    # the dict's TOML text, loaded through a file, gives the same scene and the same steps
    text = fissure.dict_to_toml(SMALL)
    a = fissure.Scene.from_dict(SMALL)
    b = fissure.Scene.from_str(text)
    for _ in range(50):
        assert a.step() == b.step()
    assert np.array_equal(a.body("cube").position, b.body("cube").position)


def test_numpy_values_and_none_in_dicts(small: dict[str, Any]) -> None:
    small["body"][0]["shape"]["max"] = np.array([0.2, 0.2, 0.7])
    small["body"][0]["spacing"] = np.float64(0.05)
    small["simulation"]["courant"] = None  # None: the key is left out
    s = fissure.Scene.from_dict(small)
    assert len(s.body("cube")) == 64


def test_energies_and_probes() -> None:
    s = fissure.Scene.from_toml(BALLISTIC)
    e = s.energies()
    assert set(e) == {"kinetic", "internal", "dissipated", "external_work", "balance"}
    m = 1000 * 7800.0 * 0.02**3
    assert e["kinetic"] == pytest.approx(0.5 * m * (2.0**2 + 3.0**2))
    assert e["balance"] == pytest.approx(e["kinetic"] + e["internal"] + e["dissipated"] - e["external_work"])
    assert s.probe_columns("corner") == ["position.x", "position.y", "position.z"]
    corner = s.probe("corner")
    assert corner.dtype == np.float64
    np.testing.assert_array_equal(corner, s.body("shot").position[0])
    assert s.probe_columns("low_count") == ["count"]
    assert s.probe("low_count").tolist() == [0.0]
    assert set(s.probe_values()) == {"corner", "low_count"}
    with pytest.raises(KeyError, match="corner, low_count"):
        s.probe("nope")
    with pytest.raises(KeyError, match="bodies: shot"):
        s.body("nope")
    with pytest.raises(KeyError, match="fields: position"):
        s.body("shot")["density"]


def test_setting_initial_velocities_matches_the_scenario_key(small: dict[str, Any]) -> None:
    ref = fissure.Scene.from_dict(small)
    del small["body"][0]["velocity"]
    s = fissure.Scene.from_dict(small)
    cube = s.body("cube")
    np.testing.assert_array_equal(cube.velocity, 0.0)
    cube.velocity = [1.0, 0.0, 2.0]  # one vector for every particle
    np.testing.assert_array_equal(cube.velocity, ref.body("cube").velocity)
    ref.run()
    s.run()
    assert np.array_equal(cube.position, ref.body("cube").position)
    # a full (n, 3) array, before the first step only
    s2 = fissure.Scene.from_dict(small)
    v = np.random.default_rng(1).normal(size=(64, 3))
    s2.body("cube").velocity = v
    np.testing.assert_array_equal(s2.body("cube").velocity, v)
    with pytest.raises(ValueError, match=r"shape \(64, 3\)"):
        s2.body("cube").velocity = np.zeros((3, 3))
    with pytest.raises(ValueError, match="not finite"):
        s2.body("cube").velocity = np.full((64, 3), np.nan)
    s2.step()
    with pytest.raises(RuntimeError, match="before the first step"):
        s2.body("cube").velocity = v


def test_two_d_scene() -> None:
    s = fissure.Scene.from_toml(BALLISTIC_2D)
    assert s.dimension == 2
    drops = s.body("drops")
    assert drops.position.shape == (len(drops), 3)
    np.testing.assert_array_equal(drops.position[:, 2], 0.0)
    drops.velocity = np.tile([0.5, 0.0], (len(drops), 1))  # (n, 2) in 2-D
    assert drops.velocity[0].tolist() == [0.5, 0.0, 0.0]
    with pytest.raises(ValueError, match="x-y plane"):
        drops.velocity = [0.0, 0.0, 1.0]
    s.run(until=0.1)
    assert s.time == 0.1
    assert s.probe_columns("mean_height") == ["position.y"]


def test_step_bounds() -> None:
    s = fissure.Scene.from_dict(SMALL)
    assert s.step(until=2.5e-4) == pytest.approx(2.5e-4)
    assert s.time == 2.5e-4
    s.run()
    assert s.done and s.time == s.end_time
    with pytest.raises(ValueError, match="end time"):
        s.step()
    s.step(until=0.25)  # past the end time on request
    assert s.time > 0.2


def test_run_lands_on_every_interval_and_calls_back() -> None:
    s = fissure.Scene.from_dict(SMALL)
    seen: list[tuple[float, float]] = []

    def record(scene: fissure.Scene) -> None:
        seen.append((scene.time, float(scene.body("cube").position[:, 2].mean())))

    steps = s.run(until=0.1, every=0.025, callback=record)
    assert steps == s.step_count == 100
    assert [t for t, _ in seen] == pytest.approx([0.025, 0.05, 0.075, 0.1], abs=1e-15)
    assert seen[-1][0] == 0.1
    # without `every`: the scenario's frame and series times (series every 0.01 s)
    seen.clear()
    s.run(callback=record)
    assert len(seen) == 10 and s.time == 0.2


def test_callback_returning_false_stops_the_run() -> None:
    s = fissure.Scene.from_dict(SMALL)
    s.run(every=0.01, callback=lambda scene: scene.time < 0.05)
    assert s.time == pytest.approx(0.05)
    with pytest.raises(TypeError):
        s.run(callback=3)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="every"):
        s.run(every=-1.0)


def test_callback_errors_propagate() -> None:
    s = fissure.Scene.from_dict(SMALL)

    def boom(scene: fissure.Scene) -> None:
        raise ZeroDivisionError("from the callback")

    with pytest.raises(ZeroDivisionError, match="from the callback"):
        s.run(callback=boom)
    assert s.time == pytest.approx(0.01)
    s.run()  # the scene is still usable
    assert s.done


def test_run_releases_the_gil() -> None:
    # a long run in a thread, with one worker: the main thread keeps running Python code meanwhile
    sim = {"end_time": 1e3, "output_interval": 100.0, "series_interval": 100.0, "max_dt": 1e-4, "threads": 1}
    long = {**SMALL, "simulation": {**SMALL["simulation"], **sim}}
    s = fissure.Scene.from_dict(long)

    def count(seconds: float) -> int:
        n, end = 0, time.perf_counter() + seconds
        while time.perf_counter() < end:
            n += 1
        return n

    alone = count(0.3)
    stop = threading.Event()
    worker = threading.Thread(target=lambda: s.run(every=0.01, callback=lambda _: not stop.is_set()))
    worker.start()
    try:
        time.sleep(0.05)
        during = count(0.3)
    finally:
        stop.set()
        worker.join(timeout=30)
    assert not worker.is_alive()
    assert s.step_count > 100
    assert during > 0.2 * alone, (during, alone)


def test_ctrl_c_stops_a_run_between_steps(tmp_path: Path) -> None:
    script = tmp_path / "interrupt.py"
    script.write_text(
        textwrap.dedent(
            """
            import os, signal, sys, threading
            import fissure
            # a process started in the background inherits SIGINT ignored, and Python then installs no
            # KeyboardInterrupt handler: set it, as an interactive session has it (issue #18, item 7)
            signal.signal(signal.SIGINT, signal.default_int_handler)
            sys.path.insert(0, sys.argv[1])
            from conftest import SMALL
            sim = {"end_time": 1e3, "output_interval": 100.0, "series_interval": 100.0, "max_dt": 1e-4}
            long = {**SMALL, "simulation": {**SMALL["simulation"], **sim}}
            s = fissure.Scene.from_dict(long)
            threading.Timer(0.5, lambda: os.kill(os.getpid(), signal.SIGINT)).start()
            try:
                s.run()
            except KeyboardInterrupt:
                # the scene stopped between two steps and can go on
                t = s.time
                s.step()
                print("interrupted", t, s.time > t, flush=True)
                sys.exit(0)
            print("not interrupted")
            sys.exit(1)
            """
        )
    )
    started = time.perf_counter()
    p = subprocess.run(
        [sys.executable, str(script), str(Path(__file__).parent)],
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    assert p.returncode == 0, p.stdout + p.stderr
    words = p.stdout.split()
    assert words[0] == "interrupted" and float(words[1]) > 0.0 and words[2] == "True", p.stdout
    assert time.perf_counter() - started < 30


def test_bad_dict_raises_scenario_error_naming_the_key(small: dict[str, Any]) -> None:
    small["body"][0]["spacing"] = -0.05
    with pytest.raises(fissure.ScenarioError) as info:
        fissure.Scene.from_dict(small)
    e = info.value
    assert isinstance(e, ValueError)
    assert e.key == "body[0].spacing"
    assert e.path == "<dict>"
    assert e.line is not None and e.column is not None
    assert str(e).startswith("error: `body[0].spacing`: ")
    assert "<dict>:" in str(e)
    assert e.diagnostics[0]["key"] == "body[0].spacing"


@pytest.mark.parametrize(
    ("change", "key"),
    [
        (lambda d: d["body"][0].update(spacin=1.0), "body[0].spacin"),
        (lambda d: d["body"][0].update(material="lead"), "body[0].material"),
        (lambda d: d["body"][0]["shape"].update(radius=1.0), "body[0].shape"),
        (lambda d: d["simulation"].update(end_time="long"), "simulation.end_time"),
        (lambda d: d["probe"][1].update(quantity="pressure"), "probe[1].quantity"),
        (lambda d: d["plane"][0].update(normal={1, 2}), "plane[0].normal"),
        (lambda d: d["body"][0].update(velocity=[1.0, None, 0.0]), "body[0].velocity[1]"),
    ],
)
def test_dict_errors_name_their_key(small: dict[str, Any], change: Any, key: str) -> None:
    change(small)
    with pytest.raises(fissure.ScenarioError) as info:
        fissure.Scene.from_dict(small)
    assert info.value.key is not None and info.value.key.startswith(key), str(info.value)
    assert f"`{info.value.key}`" in str(info.value)


def test_not_a_dict() -> None:
    with pytest.raises(fissure.ScenarioError, match="dict of tables"):
        fissure.Scene.from_dict([1, 2])  # type: ignore[arg-type]


def test_bad_file_raises_the_cli_message(tmp_path: Path) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text(BALLISTIC.read_text().replace('material = "steel"', 'material = "steal"'))
    with pytest.raises(fissure.ScenarioError) as info:
        fissure.Scene.from_toml(bad)
    e = info.value
    assert (e.path, e.key) == (str(bad), "body[0].material")
    line = BALLISTIC.read_text().splitlines().index('material = "steel"') + 1
    assert (e.line, e.column) == (line, 12)
    assert f"--> {bad}:{line}:12" in str(e)
    assert e.diagnostics[0]["help"] == "defined materials: steel"
    from conftest import run_cli

    p = run_cli(["check", str(bad)], cwd=tmp_path)
    assert p.returncode == 2
    assert p.stderr.startswith(str(e) + "\n"), (p.stderr, str(e))
    with pytest.raises(fissure.ScenarioError, match="cannot read scenario file"):
        fissure.Scene.from_toml(tmp_path / "missing.toml")


UNSTABLE = (Path(__file__).resolve().parents[2] / "tests" / "data" / "unstable_overflow.toml").read_text()

WHERE = "non-finite acceleration at t = 3.600000e-1 s in body `wild`, particle 1"


def test_failed_steps_raise_simulation_error() -> None:
    s = fissure.Scene.from_str(UNSTABLE)
    with pytest.raises(fissure.SimulationError) as info:
        s.run()
    e = info.value
    assert isinstance(e, RuntimeError)
    assert str(e).startswith(WHERE), str(e)
    assert (e.body, e.particle, e.field, e.stage, e.output) == ("wild", 1, "acceleration", None, None)
    assert e.time == pytest.approx(0.36)


def test_failed_run_to_file_raises_and_marks_the_file(tmp_path: Path) -> None:
    s = fissure.Scene.from_str(UNSTABLE, path=tmp_path / "wild.toml")
    out = tmp_path / "wild.h5"
    with pytest.raises(fissure.SimulationError) as info:
        s.run_to_file(out)
    assert str(info.value).startswith(WHERE)
    assert info.value.output == str(out)
    with fissure.open(out) as r:
        assert not r.complete and r.status == "failed"
        assert r.error is not None and r.error.startswith(WHERE)
        assert r.times.tolist() == pytest.approx([0.0, 0.1, 0.2, 0.3])


def test_thread_counts_do_not_change_results() -> None:
    finals = []
    for threads in (1, 2, 0):
        s = fissure.Scene.from_toml(BALLISTIC, threads=threads)
        assert s.threads == threads
        s.run(until=0.5)
        finals.append(s.body("shot").position)
    assert all(np.array_equal(finals[0], f) for f in finals[1:])
    with pytest.raises(ValueError, match="between 0"):
        fissure.Scene.from_dict(SMALL, threads=5000)
    with pytest.raises(ValueError, match="between 0"):
        fissure.Scene.from_dict(SMALL).run_to_file("never.h5", threads=5000)
