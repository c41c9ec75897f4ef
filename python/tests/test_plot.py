"""Plot helpers write PNG files with matplotlib's Agg backend."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import fissure
from conftest import BALLISTIC

pytest.importorskip("matplotlib")

PNG = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def ballistic(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("plot") / "ballistic.h5"
    fissure.Scene.from_toml(BALLISTIC).run_to_file(out)
    return out


def test_plot_series_png(ballistic: Path, tmp_path: Path) -> None:
    png = tmp_path / "energy.png"
    fig = fissure.plot_series(ballistic, "energy", columns=["kinetic", "external_work", "dissipated"], save=png)
    assert png.read_bytes()[:8] == PNG
    ax = fig.axes[0]
    assert [line.get_label() for line in ax.get_lines()] == ["kinetic", "external_work", "dissipated"]
    with fissure.open(ballistic) as r:
        fig = fissure.plot_series(r, "corner", "position.z")
    assert fig.axes[0].get_ylabel() == "position.z"
    with pytest.raises(KeyError, match="columns: time"):
        fissure.plot_series(ballistic, "energy", columns=["potential"])


def test_plot_probe_vs_exact_parabola(ballistic: Path, tmp_path: Path) -> None:
    # before its first bounce the corner particle follows z = z0 + vz t - g t^2 / 2 exactly
    t = np.linspace(0.0, 0.5, 26)
    csv = tmp_path / "parabola.csv"
    rows = "".join(f"{float(a)!r},{float(1.01 + 3.0 * a - 0.5 * 9.81 * a * a)!r}\n" for a in t)
    csv.write_text("# exact solution\ntime,z\n" + rows)
    png = tmp_path / "probe.png"
    fig = fissure.plot_probe_vs_reference(
        ballistic, "corner", "position.z", csv, reference_columns=("time", "z"), reference_label="exact", save=png
    )
    assert png.read_bytes()[:8] == PNG
    assert fig.fissure_max_abs_error < 1e-9  # type: ignore[attr-defined]
    assert len(fig.axes) == 2
    fig = fissure.plot_probe_vs_reference(ballistic, "corner", "position.z", np.column_stack([t, 0 * t]))
    assert fig.fissure_max_abs_error > 0.1  # type: ignore[attr-defined]


def test_plot_speed_accuracy_png(tmp_path: Path) -> None:
    table = [
        {"label": "draft", "kernel": "cubic", "wall_s": 0.5, "error": 3e-2},
        {"label": "standard", "kernel": "cubic", "wall_s": 4.0, "error": 8e-3},
        {"label": "fine", "kernel": "cubic", "wall_s": 35.0, "error": 2e-3},
        {"label": "standard", "kernel": "wendland", "wall_s": 5.0, "error": 6e-3},
    ]
    png = tmp_path / "speed.png"
    fig = fissure.plot_speed_accuracy(table, group="kernel", save=png)
    assert png.read_bytes()[:8] == PNG
    assert fig.axes[0].get_xscale() == "log"
    columns = {k: [row[k] for row in table] for k in table[0]}
    fissure.plot_speed_accuracy(columns, logy=False, save=tmp_path / "speed2.png")
    assert (tmp_path / "speed2.png").exists()
    with pytest.raises(KeyError, match="no column `cost`"):
        fissure.plot_speed_accuracy(table, x="cost")


def test_reference_csv_reader(tmp_path: Path) -> None:
    p = tmp_path / "r.csv"
    p.write_text("1 2 3\n4 5 6 # comment\n\n")
    x, y = fissure.plot.read_reference_csv(p, (0, 2))
    assert x.tolist() == [1.0, 4.0] and y.tolist() == [3.0, 6.0]
    p.write_text("a,b\n1,x\n")
    with pytest.raises(ValueError, match=":2: not a row of numbers"):
        fissure.plot.read_reference_csv(p)
