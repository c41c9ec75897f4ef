"""Plot helpers (matplotlib, the optional extra ``fissure[plot]``).

Every helper draws on a new :class:`matplotlib.figure.Figure` that is not registered with pyplot (so it
works with the Agg backend, in threads and in loops without leaking figures), or on the ``ax`` given;
returns the Figure; and with ``save=`` writes it as a PNG (or any format matplotlib knows from the suffix).
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from .result import Result

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

__all__ = ["plot_probe_vs_reference", "plot_series", "plot_speed_accuracy", "read_reference_csv"]

PathLike = str | os.PathLike[str]


def _matplotlib() -> Any:
    try:
        import matplotlib
        from matplotlib.figure import Figure
    except ImportError as e:
        raise ImportError(
            "fissure's plot helpers need matplotlib: pip install 'fissure[plot]' (or pip install matplotlib)"
        ) from e
    del matplotlib
    return Figure


def _figure(ax: Axes | None, rows: int = 1, **kw: Any) -> tuple[Figure, list[Axes]]:
    figure_class = _matplotlib()
    if ax is not None:
        fig = ax.get_figure()
        assert fig is not None
        return fig, [ax]  # type: ignore[return-value]
    fig = figure_class(figsize=kw.pop("figsize", (7.0, 4.0 if rows == 1 else 6.0)), layout="constrained")
    axes = fig.subplots(rows, 1, sharex=True, squeeze=False, **kw)
    return fig, [a for a in axes[:, 0]]


def _save(fig: Figure, save: PathLike | None, dpi: int) -> None:
    if save is not None:
        fig.savefig(os.fspath(save), dpi=dpi)


def _result(result: Result | PathLike) -> tuple[Result, bool]:
    if isinstance(result, Result):
        return result, False
    return Result(result), True


def plot_series(
    result: Result | PathLike,
    name: str,
    columns: Sequence[str] | str | None = None,
    *,
    ax: Axes | None = None,
    title: str | None = None,
    ylabel: str | None = None,
    save: PathLike | None = None,
    dpi: int = 120,
) -> Figure:
    """Columns of series ``name`` against time.

    ``result`` is a :class:`Result` or a result file path; ``columns`` one column, several, or None for
    every column but ``time``.
    """
    res, owned = _result(result)
    try:
        data = res.series(name)
        source = res.path
    finally:
        if owned:
            res.close()
    if columns is None:
        cols = [c for c in data if c != "time"]
    elif isinstance(columns, str):
        cols = [columns]
    else:
        cols = list(columns)
    missing = [c for c in cols if c not in data]
    if missing:
        raise KeyError(f"series `{name}` has no column {', '.join(missing)}; columns: {', '.join(data)}")
    fig, (axis,) = _figure(ax)
    for c in cols:
        axis.plot(data["time"], data[c], label=c)
    axis.set_xlabel("time [s]")
    if ylabel is not None:
        axis.set_ylabel(ylabel)
    elif len(cols) == 1:
        axis.set_ylabel(cols[0])
    if len(cols) > 1:
        axis.legend()
    axis.grid(True, alpha=0.3)
    axis.set_title(title if title is not None else f"{name} ({os.path.basename(source)})")
    _save(fig, save, dpi)
    return fig


def read_reference_csv(
    path: PathLike, columns: tuple[str | int, str | int] = (0, 1)
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """Two columns (x, y) of a CSV file: commas or blanks between values, ``#`` comments, an optional header
    line of names. ``columns`` picks them by index or by header name."""
    header: list[str] | None = None
    rows: list[list[float]] = []
    with open(os.fspath(path), encoding="utf-8") as f:
        for number, raw in enumerate(f, start=1):
            line = raw.split("#", 1)[0].strip()
            if not line:
                continue
            parts = [p for p in line.replace(",", " ").replace(";", " ").split() if p]
            try:
                rows.append([float(p) for p in parts])
            except ValueError:
                if header is None and not rows:
                    header = parts
                    continue
                raise ValueError(f"{os.fspath(path)}:{number}: not a row of numbers: {raw.strip()!r}") from None
    if not rows:
        raise ValueError(f"{os.fspath(path)}: no data rows")
    width = min(len(r) for r in rows)
    table = np.array([r[:width] for r in rows], dtype=np.float64)

    def pick(c: str | int) -> int:
        if isinstance(c, int):
            if not -width <= c < width:
                raise IndexError(f"{os.fspath(path)}: column {c} out of range ({width} columns)")
            return c
        if header is None or c not in header:
            raise KeyError(f"{os.fspath(path)}: no column named `{c}`; header: {header}")
        return header.index(c)

    return table[:, pick(columns[0])].copy(), table[:, pick(columns[1])].copy()


def plot_probe_vs_reference(
    result: Result | PathLike,
    probe: str,
    column: str,
    reference_csv: PathLike | npt.ArrayLike,
    *,
    reference_columns: tuple[str | int, str | int] = (0, 1),
    reference_label: str = "reference",
    title: str | None = None,
    ylabel: str | None = None,
    save: PathLike | None = None,
    dpi: int = 120,
) -> Figure:
    """A probe column against a reference curve (a CSV file of time, value, or an (n, 2) array), with the
    difference (probe interpolated at the reference times, minus the reference) below.

    The figure title gives the largest absolute difference; the values are also on the figure as
    ``fig.fissure_max_abs_error``.
    """
    res, owned = _result(result)
    try:
        data = res.series(probe)
    finally:
        if owned:
            res.close()
    if column not in data:
        raise KeyError(f"series `{probe}` has no column `{column}`; columns: {', '.join(data)}")
    if isinstance(reference_csv, (str, os.PathLike)):
        rt, rv = read_reference_csv(reference_csv, reference_columns)
    else:
        ref = np.asarray(reference_csv, dtype=np.float64)
        if ref.ndim != 2 or ref.shape[1] < 2:
            raise ValueError(f"a reference array must have shape (n, 2), got {ref.shape}")
        rt, rv = ref[:, 0], ref[:, 1]
    t, v = data["time"], data[column]
    inside = (rt >= t.min()) & (rt <= t.max()) if len(t) else np.zeros(len(rt), dtype=bool)
    diff = np.interp(rt[inside], t, v) - rv[inside]
    max_err = float(np.max(np.abs(diff))) if diff.size else float("nan")

    fig, (top, bottom) = _figure(None, rows=2, height_ratios=[3, 1])
    top.plot(t, v, label=f"{probe}: {column}")
    top.plot(rt, rv, "o", markersize=3, fillstyle="none", label=reference_label)
    top.set_ylabel(ylabel if ylabel is not None else column)
    top.legend()
    top.grid(True, alpha=0.3)
    top.set_title(title if title is not None else f"{probe} vs {reference_label} (max |difference| {max_err:.3e})")
    bottom.plot(rt[inside], diff, ".-", markersize=3)
    bottom.axhline(0.0, color="0.5", linewidth=0.8)
    bottom.set_xlabel("time [s]")
    bottom.set_ylabel("difference")
    bottom.grid(True, alpha=0.3)
    fig.fissure_max_abs_error = max_err  # type: ignore[attr-defined]
    _save(fig, save, dpi)
    return fig


def _columns(table: Any) -> dict[str, list[Any]]:
    """A table as columns: a dict of sequences, a sequence of dicts (rows), a numpy structured array or a
    pandas DataFrame."""
    if hasattr(table, "to_dict") and hasattr(table, "columns"):  # pandas
        return {str(k): list(v) for k, v in table.to_dict(orient="list").items()}
    if isinstance(table, np.ndarray) and table.dtype.names:
        return {n: table[n].tolist() for n in table.dtype.names}
    if isinstance(table, Mapping):
        return {str(k): list(v) for k, v in table.items()}
    rows = list(table)
    if rows and all(isinstance(r, Mapping) for r in rows):
        keys: dict[str, None] = {}
        for r in rows:
            for k in r:
                keys.setdefault(str(k), None)
        return {k: [r.get(k) for r in rows] for k in keys}
    raise TypeError("a table must be a dict of columns, a list of row dicts, a structured array or a DataFrame")


def plot_speed_accuracy(
    table: Any,
    *,
    x: str = "wall_s",
    y: str = "error",
    label: str | None = "label",
    group: str | None = None,
    logx: bool = True,
    logy: bool = True,
    ax: Axes | None = None,
    title: str | None = None,
    xlabel: str | None = None,
    ylabel: str | None = None,
    save: PathLike | None = None,
    dpi: int = 120,
) -> Figure:
    """Accuracy against cost: column ``y`` (an error) against column ``x`` (a wall time) for each row of a
    speed/accuracy study, points annotated with column ``label`` (when present). Rows sharing a value of
    ``group`` (say, a kernel) are joined by a line, in order of ``x``.

    ``table`` is a dict of columns, a list of row dicts, a numpy structured array or a pandas DataFrame.
    """
    cols = _columns(table)
    for c in (x, y):
        if c not in cols:
            raise KeyError(f"the table has no column `{c}`; columns: {', '.join(cols)}")
    xs = np.asarray(cols[x], dtype=np.float64)
    ys = np.asarray(cols[y], dtype=np.float64)
    labels = [str(v) for v in cols[label]] if label is not None and label in cols else None
    groups = [str(v) for v in cols[group]] if group is not None and group in cols else ["" for _ in xs]
    fig, (axis,) = _figure(ax)
    for g in dict.fromkeys(groups):
        idx = np.array([i for i, gi in enumerate(groups) if gi == g], dtype=np.int64)
        idx = idx[np.argsort(xs[idx], kind="stable")]
        axis.plot(xs[idx], ys[idx], "o-", label=g if g else None)
    if labels is not None:
        for xi, yi, li in zip(xs, ys, labels, strict=True):
            axis.annotate(li, (xi, yi), textcoords="offset points", xytext=(4, 4), fontsize=8)
    if logx:
        axis.set_xscale("log")
    if logy:
        axis.set_yscale("log")
    axis.set_xlabel(xlabel if xlabel is not None else x)
    axis.set_ylabel(ylabel if ylabel is not None else y)
    if any(groups):
        axis.legend(title=group)
    axis.grid(True, which="both", alpha=0.3)
    axis.set_title(title if title is not None else "speed / accuracy")
    _save(fig, save, dpi)
    return fig
