"""Reading result files: frames, series, metadata."""

from __future__ import annotations

import importlib.util
import threading
import time
from pathlib import Path

import numpy as np
import pytest

import fissure
from conftest import BALLISTIC, SMALL


@pytest.fixture(scope="module")
def result_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("result") / "small.h5"
    fissure.Scene.from_dict(SMALL).run_to_file(out)
    return out


def test_read_frames(result_file: Path) -> None:
    with fissure.open(result_file) as r:
        assert r.complete and r.status == "complete" and r.error is None
        assert r.dimension == 3
        assert r.attrs["fissure_version"] == fissure.__version__
        assert r.attrs["scenario_path"] == "<dict>"
        assert r.scenario == fissure.dict_to_toml(SMALL)
        np.testing.assert_allclose(r.times, [0.0, 0.05, 0.1, 0.15, 0.2])
        assert r.steps[0] == 0 and r.steps[-1] == 200
        assert len(r) == 5 and r.bodies == ["cube"]
        assert r.fields("cube") == sorted(["position", "velocity", "acceleration", "mass", "volume"])
        f0 = r.frame(0)
        assert list(f0) == ["cube"]
        assert f0["cube"]["position"].shape == (64, 3) and f0["cube"]["mass"].shape == (64,)
        assert f0["cube"]["position"].dtype == np.float64
        np.testing.assert_array_equal(r.frame(-1)["cube"]["position"], r.field("cube", "position"))
        assert r.frame_time(-1) == 0.2
        assert [t for t, _ in r.iter_frames()] == r.times.tolist()
        with pytest.raises(IndexError):
            r.frame(5)
        with pytest.raises(KeyError, match="bodies: cube"):
            r.field("ball", "position")


def test_read_series(result_file: Path) -> None:
    r = fissure.open(result_file)
    assert set(r.series_names) == {"energy", "mass", "timestep", "first", "speed"}
    e = r.series("energy")
    assert list(e) == ["time", "kinetic", "internal", "dissipated", "external_work", "balance_error"]
    assert len(e["time"]) == 21 and e["time"][-1] == 0.2
    assert e["balance_error"][0] == 0.0
    assert r.series_columns("first") == ["time", "position.x", "position.y", "position.z"]
    assert r.series_table("speed").shape == (21, 2)
    assert r.series("mass")["cube"][0] == pytest.approx(64 * 7800.0 * 0.05**3)
    with pytest.raises(KeyError, match="series: "):
        r.series("pressure")
    r.close()


def test_to_pandas(result_file: Path) -> None:
    r = fissure.open(result_file)
    if importlib.util.find_spec("pandas") is None:
        with pytest.raises(ImportError, match="pip install pandas"):
            r.to_pandas("energy")
    else:
        df = r.to_pandas("energy")
        assert next(iter(df.columns)) == "time" and len(df) == 21  # type: ignore[union-attr]
        assert set(r.to_pandas()) == set(r.series_names)


def test_not_a_result_file(tmp_path: Path) -> None:
    with pytest.raises(FileNotFoundError):
        fissure.open(tmp_path / "none.h5")
    import h5py

    with h5py.File(tmp_path / "other.h5", "w") as f:
        f["x"] = [1.0]
    with pytest.raises(ValueError, match="not a fissure result"):
        fissure.open(tmp_path / "other.h5")
    bad = tmp_path / "text.h5"
    bad.write_text("not hdf5")
    with pytest.raises(OSError):
        fissure.open(bad)


def test_a_file_being_written_can_be_read(tmp_path: Path) -> None:
    # while a run writes (and holds the HDF5 lock), the reader opens the file without locking and sees the
    # frames flushed so far, marked as running
    text = BALLISTIC.read_text().replace("spacing = 0.02", "spacing = 0.01")  # 8000 particles: ~1 s
    s = fissure.Scene.from_str(text)
    out = tmp_path / "live.h5"
    worker = threading.Thread(target=lambda: s.run_to_file(out))
    worker.start()
    seen: list[tuple[str, int]] = []
    while worker.is_alive():
        time.sleep(0.05)
        try:
            with fissure.open(out) as r:
                seen.append((r.status, len(r)))
        except (OSError, ValueError):
            pass  # not created yet, or caught between two flushes (the reader says so with an OSError)
    worker.join()
    assert any(status == "running" and 0 < n < 41 for status, n in seen), seen
    with fissure.open(out) as r:
        assert r.complete and len(r) == 41
