"""Reading result files (HDF5, layout in docs/output.md) with h5py: frames, series and run metadata."""

from __future__ import annotations

import os
from collections.abc import Iterator
from types import TracebackType
from typing import TYPE_CHECKING, Any

import h5py
import numpy as np
import numpy.typing as npt

if TYPE_CHECKING:
    import pandas

__all__ = ["Result", "open"]

Frame = dict[str, dict[str, npt.NDArray[Any]]]


def open(path: str | os.PathLike[str]) -> Result:
    """Opens a result file written by ``fissure run`` or :meth:`fissure.Scene.run_to_file`.

    The file stays open until :meth:`Result.close` (or the end of a ``with`` block). A file still being
    written (its writer holds the HDF5 lock) is opened without locking and shows the writer's last flush.
    """
    return Result(path)


def _attr(value: Any) -> Any:
    """h5py attribute values as plain Python values."""
    if isinstance(value, bytes):
        return value.decode("utf-8", "replace")
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return [_attr(v) for v in value.tolist()]
    return value


class Result:
    """A fissure result file: frames (particle snapshots), series (time tables) and run metadata."""

    def __init__(self, path: str | os.PathLike[str]) -> None:
        self.path = os.fspath(path)
        live = False
        try:
            self._file = h5py.File(self.path, "r")
        except OSError as first:
            if not os.path.exists(self.path):
                raise FileNotFoundError(f"no such result file: {self.path}") from first
            try:  # a running writer holds the file lock: read its last flush
                self._file = h5py.File(self.path, "r", locking=False)
                live = True
            except OSError:
                raise first from None
        try:
            self._read_index()
        except (RuntimeError, KeyError, OSError) as e:
            self._file.close()
            if not live:
                raise
            # the writer changed the file while the index was read (HDF5 reports a torn read in several ways)
            raise OSError(f"{self.path} is being written and was read between two flushes; open it again") from e

    def _read_index(self) -> None:
        """Reads the frame index (names, times, steps)."""
        if "fissure_version" not in self._file.attrs:
            self._file.close()
            raise ValueError(f"{self.path} is not a fissure result file (no `fissure_version` attribute)")
        frames = self._file.get("frames")
        names = list(frames.keys()) if frames is not None else []
        self._frames: list[str] = sorted(names, key=int)
        self._times = np.array([float(self._group(k).attrs["time"]) for k in self._frames], dtype=np.float64)
        self._steps = np.array([int(self._group(k).attrs["step"]) for k in self._frames], dtype=np.int64)

    def _group(self, name: str) -> h5py.Group:
        group = self._file["frames"][name]
        assert isinstance(group, h5py.Group)
        return group

    # -- life cycle ---------------------------------------------------------------------------------------

    def close(self) -> None:
        """Closes the file (arrays already read stay valid)."""
        self._file.close()

    def __enter__(self) -> Result:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()

    def __repr__(self) -> str:
        return (
            f"<fissure.Result {self.path}: {self.status}, {len(self._frames)} frames, "
            f"series {', '.join(self.series_names)}>"
        )

    # -- metadata -----------------------------------------------------------------------------------------

    @property
    def attrs(self) -> dict[str, Any]:
        """Every root attribute (run metadata), as plain Python values."""
        return {k: _attr(v) for k, v in self._file.attrs.items()}

    @property
    def status(self) -> str:
        """``"complete"``, ``"failed"``, or ``"running"`` (still running, or killed before it finished)."""
        return str(_attr(self._file.attrs.get("status", "unknown")))

    @property
    def complete(self) -> bool:
        """True only for a run that finished: test this before trusting the file."""
        return bool(_attr(self._file.attrs.get("complete", 0)) == 1)

    @property
    def error(self) -> str | None:
        """The failure message of a failed run."""
        e = self._file.attrs.get("error")
        return None if e is None else str(_attr(e))

    @property
    def scenario(self) -> str:
        """The scenario's TOML text."""
        return str(_attr(self._file.attrs.get("scenario", "")))

    @property
    def dimension(self) -> int:
        return int(_attr(self._file.attrs.get("dimension", 3)))

    # -- frames -------------------------------------------------------------------------------------------

    @property
    def times(self) -> npt.NDArray[np.float64]:
        """Frame times, s, in frame order."""
        return self._times.copy()

    @property
    def steps(self) -> npt.NDArray[np.int64]:
        """Solver step of each frame."""
        return self._steps.copy()

    def __len__(self) -> int:
        """The number of frames."""
        return len(self._frames)

    @property
    def bodies(self) -> list[str]:
        """Body names, in the order they appear in the frames."""
        seen: dict[str, None] = {}
        for k in self._frames:
            for b in self._group(k):
                seen.setdefault(b, None)
        return list(seen)

    def fields(self, body: str, frame: int = -1) -> list[str]:
        """The field names of ``body`` in a frame (default: the last)."""
        return list(self._body_group(body, frame).keys())

    def _index(self, i: int) -> int:
        n = len(self._frames)
        if not -n <= i < n:
            raise IndexError(f"frame {i} out of range: the file has {n} frames")
        return i % n

    def _body_group(self, body: str, frame: int) -> h5py.Group:
        g = self._group(self._frames[self._index(frame)])
        if body not in g:
            raise KeyError(f"no body `{body}` in frame {self._index(frame)}; bodies: {', '.join(g.keys())}")
        bg = g[body]
        assert isinstance(bg, h5py.Group)
        return bg

    def frame(self, i: int) -> Frame:
        """Frame ``i`` (negative counts from the end): body → field → array ((n, 3) or (n,))."""
        g = self._group(self._frames[self._index(i)])
        return {b: {f: np.asarray(ds[()]) for f, ds in g[b].items()} for b in g}

    def field(self, body: str, name: str, frame: int = -1) -> npt.NDArray[Any]:
        """One field of one body in frame ``frame`` (default: the last)."""
        g = self._body_group(body, frame)
        if name not in g:
            raise KeyError(f"body `{body}` has no field `{name}`; fields: {', '.join(g.keys())}")
        return np.asarray(g[name][()])

    def frame_time(self, i: int) -> float:
        return float(self._times[self._index(i)])

    def iter_frames(self) -> Iterator[tuple[float, Frame]]:
        """(time, frame) for every frame, in order."""
        for i in range(len(self._frames)):
            yield float(self._times[i]), self.frame(i)

    # -- links and fragments ------------------------------------------------------------------------------

    def links(self, body: str) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.float64]]:
        """A body's links: their particles, an (L, 2) array of rows ``i < j``, and their initial lengths (m).
        Only bodies with breakable links have them (a ``KeyError`` otherwise)."""
        group = self._file.get("links")
        if group is None or body not in group:
            raise KeyError(f"body `{body}` has no links (only a breaking shell has)")
        pairs = np.asarray(group[body]["pairs"][()], dtype=np.int64).reshape(-1, 2)
        return pairs, np.asarray(group[body]["rest_length"][()], dtype=np.float64)

    def intact_links(self, body: str, frame: int = -1) -> npt.NDArray[np.int64]:
        """The links of ``body`` still intact in frame ``frame``: an (k, 2) array of particle indices."""
        pairs, _ = self.links(body)
        g = self._body_group(body, frame)
        broken = np.asarray(g["broken_links"][()], dtype=np.int64).reshape(-1, 2)
        n = max(int(g["position"].shape[0]), 1)
        keep = ~np.isin(pairs[:, 0] * n + pairs[:, 1], broken[:, 0] * n + broken[:, 1])
        return pairs[keep]

    def fragments(self, body: str, frame: int = -1, min_particles: int = 1) -> int:
        """The pieces of ``body`` in frame ``frame``: connected parts of its intact link graph with at least
        ``min_particles`` particles. With the default 1 every isolated particle counts, as in the
        ``shell:<body>:fragments`` monitor; a larger value leaves shed particles out."""
        n = int(self._body_group(body, frame)["position"].shape[0])
        links = self.intact_links(body, frame)
        _, sizes = np.unique(_parts(n, links[:, 0], links[:, 1]), return_counts=True)
        return int(np.count_nonzero(sizes >= min_particles))

    def petals(
        self,
        body: str,
        center: npt.ArrayLike,
        r_inner: float,
        r_outer: float,
        frame: int = -1,
        *,
        normal: npt.ArrayLike | None = None,
        min_particles: int = 5,
    ) -> int:
        """The petals around an impact point: the particles of ``body`` whose initial positions lie in the
        annulus ``r_inner < r < r_outer`` around ``center`` (r measured in the plate's plane), joined by the
        links still intact among them in frame ``frame``; radial cracks split the annulus into parts, and
        each part of at least ``min_particles`` particles is a petal (smaller ones, shed particles, are
        left out). Returns 0 while the annulus is not cut through (a part still closes around the centre),
        1 for a single radial crack, k for k of them.

        ``normal`` is the plate's normal; by default the direction in which the body's initial positions
        spread least (a flat plate's normal). The initial positions are ``position - displacement`` (a
        shell's frames have both), or the first frame's positions. ``r_inner`` should exceed a spacing or
        two, so that no link passes near the centre."""
        if not 0.0 < r_inner < r_outer:
            raise ValueError(f"the annulus needs 0 < r_inner < r_outer, got {r_inner}, {r_outer}")
        x0 = self._initial_positions(body, frame)
        c = np.zeros(3)
        given = np.asarray(center, dtype=np.float64).ravel()
        c[: given.size] = given
        if normal is None:
            n = np.linalg.svd(x0 - x0.mean(axis=0), full_matrices=False)[2][-1]
        else:
            n = np.asarray(normal, dtype=np.float64).ravel()
            n = n / np.linalg.norm(n)
        d = x0 - c
        d -= np.outer(d @ n, n)
        r = np.linalg.norm(d, axis=1)
        inside = (r > r_inner) & (r < r_outer)
        count = int(np.count_nonzero(inside))
        if count == 0:
            raise ValueError(f"no particle of `{body}` lies between r = {r_inner} and {r_outer} m")
        local = np.full(len(x0), -1, dtype=np.int64)
        local[inside] = np.arange(count)
        links = local[self.intact_links(body, frame)]
        a, b = links[(links >= 0).all(axis=1)].T
        label = _parts(count, a, b)
        parts, sizes = np.unique(label, return_counts=True)
        big = parts[sizes >= min_particles]
        # a part closes around the centre when one of its cycles winds about it: in the double cover that
        # switches sheets across the ray θ = ±π, a particle then reaches its own copy on the other sheet
        t1 = np.cross(n, [1.0, 0.0, 0.0] if abs(n[0]) < 0.9 else [0.0, 1.0, 0.0])
        t1 /= np.linalg.norm(t1)
        theta = np.arctan2(d[inside] @ np.cross(n, t1), d[inside] @ t1)
        cross = np.abs(theta[a] - theta[b]) > np.pi
        b2 = np.where(cross, b + count, b)
        cover = _parts(2 * count, np.concatenate([a, a + count]), np.concatenate([b2, np.where(cross, b, b + count)]))
        closed = np.unique(label[cover[:count] == cover[count:]])
        if np.isin(big, closed).any():
            return 0
        return len(big)

    def _initial_positions(self, body: str, frame: int) -> npt.NDArray[np.float64]:
        g = self._body_group(body, frame)
        if "displacement" in g:
            return np.asarray(g["position"][()] - g["displacement"][()], dtype=np.float64)
        return np.asarray(self._body_group(body, 0)["position"][()], dtype=np.float64)

    # -- series -------------------------------------------------------------------------------------------

    @property
    def series_names(self) -> list[str]:
        """The names of every series (``energy``, ``mass``, ``timestep`` and each probe)."""
        s = self._file.get("series")
        return list(s.keys()) if s is not None else []

    def _dataset(self, name: str) -> h5py.Dataset:
        s = self._file.get("series")
        if s is None or name not in s:
            raise KeyError(f"no series `{name}`; series: {', '.join(self.series_names) or 'none'}")
        ds = s[name]
        assert isinstance(ds, h5py.Dataset)
        return ds

    def series_columns(self, name: str) -> list[str]:
        """Column names of a series; the first is ``time``."""
        return [str(_attr(c)) for c in self._dataset(name).attrs["columns"]]

    def series(self, name: str) -> dict[str, npt.NDArray[np.float64]]:
        """A series as columns: column name → 1-D float64 array (``time`` first)."""
        ds = self._dataset(name)
        table = np.asarray(ds[()], dtype=np.float64).reshape(-1, ds.shape[1])
        return {c: table[:, k].copy() for k, c in enumerate(self.series_columns(name))}

    def series_table(self, name: str) -> npt.NDArray[np.float64]:
        """A series as its (rows, columns) float64 table; see :meth:`series_columns` for the names."""
        ds = self._dataset(name)
        return np.asarray(ds[()], dtype=np.float64).reshape(-1, ds.shape[1])

    def to_pandas(self, name: str | None = None) -> pandas.DataFrame | dict[str, pandas.DataFrame]:
        """A series as a pandas DataFrame (one column per series column), or every series (name → DataFrame)
        when ``name`` is None. Needs pandas, which fissure does not install."""
        try:
            import pandas as pd
        except ImportError as e:
            raise ImportError(
                "Result.to_pandas needs pandas, which fissure does not install: pip install pandas"
            ) from e
        if name is not None:
            return pd.DataFrame(self.series(name))
        return {n: pd.DataFrame(self.series(n)) for n in self.series_names}


def _parts(n: int, a: npt.NDArray[np.int64], b: npt.NDArray[np.int64]) -> npt.NDArray[np.int64]:
    """The connected part of each of ``n`` nodes joined by the edges (a[k], b[k]), as the smallest node index
    in it: labels propagate to the smaller along every edge, with pointer jumping, until nothing changes."""
    label = np.arange(n, dtype=np.int64)
    while True:
        m = np.minimum(label[a], label[b])
        new = label.copy()
        np.minimum.at(new, a, m)
        np.minimum.at(new, b, m)
        new = new[new]
        if np.array_equal(new, label):
            return label
        label = new
