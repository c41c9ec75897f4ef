"""Links, fragments and petals read from result files: synthetic files in the documented layout
(docs/output.md, "Links and cracks") with radial cuts made by hand, and a real run of a breaking strip."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import h5py
import numpy as np
import numpy.typing as npt
import pytest

import fissure

Array = npt.NDArray[np.float64]
Pairs = npt.NDArray[np.int64]


def plate(n: int, side: float) -> tuple[Array, Pairs]:
    """A square plate of n by n cells on [-side/2, side/2]², split into right triangles with alternating
    diagonals (as `ShellMesh::rectangle`): the particles and the mesh edges, rows i < j, sorted."""
    s = side / n
    ij = np.array([(i, j) for j in range(n + 1) for i in range(n + 1)], dtype=np.float64)
    x = np.column_stack([ij * s - 0.5 * side, np.zeros(len(ij))])
    edges = set()
    for j in range(n):
        for i in range(n):
            a, b, c, d = j * (n + 1) + i, j * (n + 1) + i + 1, (j + 1) * (n + 1) + i + 1, (j + 1) * (n + 1) + i
            tris = [(a, b, c), (a, c, d)] if (i + j) % 2 == 0 else [(a, b, d), (b, c, d)]
            for t in tris:
                for p, q in ((t[0], t[1]), (t[1], t[2]), (t[2], t[0])):
                    edges.add((min(p, q), max(p, q)))
    return x, np.array(sorted(edges), dtype=np.int64)


def crossing(x: Array, pairs: Pairs, p: Array, q: Array) -> npt.NDArray[np.bool_]:
    """Which links cross the segment p-q (all in the xy plane)."""

    def side(a: Array, b: Array, c: Array) -> Array:
        return np.asarray(
            (b[..., 0] - a[..., 0]) * (c[..., 1] - a[..., 1]) - (b[..., 1] - a[..., 1]) * (c[..., 0] - a[..., 0])
        )

    a, b = x[pairs[:, 0], :2], x[pairs[:, 1], :2]
    return np.asarray((side(p, q, a) * side(p, q, b) < 0) & (side(a, b, p) * side(a, b, q) < 0))


def radial_cuts(x: Array, pairs: Pairs, k: int, r0: float = 0.05, r1: float = 0.6) -> npt.NDArray[np.bool_]:
    """The links crossing k radial cracks from r0 to r1 about the origin, the first along 10°."""
    broken = np.zeros(len(pairs), dtype=bool)
    for m in range(k):
        phi = np.radians(10.0) + 2.0 * np.pi * m / k
        e = np.array([np.cos(phi), np.sin(phi)])
        broken |= crossing(x, pairs, r0 * e, r1 * e)
    return broken


def write_result(path: Path, x: Array, pairs: Pairs, broken: npt.NDArray[np.bool_], body: str = "plate") -> Path:
    """A result file of two frames (t = 0: nothing broken; t = 1: `broken`) in the documented layout; the
    positions of the second frame are the first's displaced (a shell's frames carry its displacement)."""
    with h5py.File(path, "w") as f:
        f.attrs["fissure_version"] = fissure.__version__
        f.attrs["status"] = "complete"
        f.attrs["complete"] = np.uint8(1)
        f.create_group(f"links/{body}")
        f[f"links/{body}/pairs"] = pairs.astype(np.uint32)
        f[f"links/{body}/rest_length"] = np.linalg.norm(x[pairs[:, 0]] - x[pairs[:, 1]], axis=1)
        for k, mask in enumerate([np.zeros(len(pairs), dtype=bool), broken]):
            g = f.create_group(f"frames/{k:06d}")
            g.attrs["time"], g.attrs["step"] = float(k), np.uint64(k)
            b = g.create_group(body)
            u = 0.01 * k * np.sin(7.0 * x)
            b["position"], b["displacement"] = x + u, u
            b["broken_links"] = pairs[mask].astype(np.uint32).reshape(-1, 2)
            b["broken_link_time"] = np.full(int(mask.sum()), 0.5)
        f.create_group("series")
    return path


@pytest.mark.parametrize("k", [0, 1, 2, 3, 4, 8])
def test_petals_count_the_radial_cracks(tmp_path: Path, k: int) -> None:
    x, pairs = plate(50, 1.0)
    with fissure.open(write_result(tmp_path / "plate.h5", x, pairs, radial_cuts(x, pairs, k))) as r:
        assert r.petals("plate", [0.0, 0.0, 0.0], 0.25, 0.45) == k
        assert r.petals("plate", [0.0, 0.0], 0.25, 0.45, frame=0) == 0  # before the cracks
        # the cracks start at r = 0.05: the plate's centre still holds the petals together
        assert r.fragments("plate") == 1 and r.fragments("plate", frame=0) == 1


def test_eight_petals_on_a_rotated_tilted_plate(tmp_path: Path) -> None:
    # the mesh turned by 22.5° in its plane, then the plate tilted out of the xy plane: the normal is found
    # from the positions, and the cracks cross the mesh at other angles
    x, pairs = plate(50, 1.0)
    turn = np.radians(22.5)
    rot = np.array([[np.cos(turn), -np.sin(turn), 0.0], [np.sin(turn), np.cos(turn), 0.0], [0.0, 0.0, 1.0]])
    x = x @ rot.T
    broken = radial_cuts(x, pairs, 8)
    tilt = np.radians(30.0)
    lift = np.array([[1.0, 0.0, 0.0], [0.0, np.cos(tilt), -np.sin(tilt)], [0.0, np.sin(tilt), np.cos(tilt)]])
    centre = np.array([0.3, -0.2, 1.0])
    x = x @ lift.T + centre
    with fissure.open(write_result(tmp_path / "plate.h5", x, pairs, broken)) as r:
        assert r.petals("plate", centre, 0.25, 0.45) == 8
        assert r.petals("plate", centre, 0.25, 0.45, normal=lift @ [0.0, 0.0, 1.0]) == 8
        assert r.petals("plate", centre, 0.25, 0.45, frame=0) == 0


def test_shed_particles_are_not_petals(tmp_path: Path) -> None:
    x, pairs = plate(50, 1.0)
    broken = radial_cuts(x, pairs, 3)
    # free one particle in the annulus and a pair of two
    loose = [int(np.argmin(np.linalg.norm(x[:, :2] - p, axis=1))) for p in ([0.35, 0.0], [0.0, -0.35])]
    loose.append(loose[1] + 1)
    touching = np.isin(pairs, loose).any(axis=1)
    broken |= touching & ~np.isin(pairs, loose[1:]).all(axis=1)
    with fissure.open(write_result(tmp_path / "plate.h5", x, pairs, broken)) as r:
        assert r.petals("plate", [0.0, 0.0, 0.0], 0.25, 0.45) == 3
        assert r.petals("plate", [0.0, 0.0, 0.0], 0.25, 0.45, min_particles=1) == 5
        assert r.fragments("plate") == 3 and r.fragments("plate", min_particles=3) == 1
        assert len(r.intact_links("plate")) == len(pairs) - int(broken.sum())
        assert len(r.intact_links("plate", frame=0)) == len(pairs)


def test_misuse_is_refused(tmp_path: Path) -> None:
    x, pairs = plate(10, 1.0)
    with fissure.open(write_result(tmp_path / "plate.h5", x, pairs, radial_cuts(x, pairs, 2))) as r:
        with pytest.raises(ValueError, match="r_inner < r_outer"):
            r.petals("plate", [0.0, 0.0, 0.0], 0.4, 0.3)
        with pytest.raises(ValueError, match="no particle"):
            r.petals("plate", [0.0, 0.0, 0.0], 0.01, 0.02)
        with pytest.raises(KeyError, match="no links"):
            r.links("other")


def notched_strip(dir: Path) -> dict[str, Any]:
    """The notched strip of tests/fracture.rs: 20 by 5 particles at 0.05 m, the two middle columns without
    their edge particles, rubber breaking at ε_R = 0.1; to 12 ms (it breaks in two near 10 ms), a frame and a
    series row each millisecond."""
    s, nx, ny = 0.05, 20, 5

    def notch(i: int, j: int) -> bool:
        return i in (9, 10) and j in (0, ny - 1)

    index: dict[tuple[int, int], int] = {}
    lines = []
    for i in range(nx):
        for j in range(ny):
            if not notch(i, j):
                index[(i, j)] = len(index) + 1
                lines.append(f"v {i * s} {j * s} 0")
    for i in range(nx - 1):
        for j in range(ny - 1):
            a, b, c, d = (i, j), (i + 1, j), (i + 1, j + 1), (i, j + 1)
            for t in ([a, b, c], [a, c, d]):
                if not any(notch(*p) for p in t):
                    lines.append("f " + " ".join(str(index[p]) for p in t))
    (dir / "notched.obj").write_text("\n".join(lines) + "\n")
    return {
        "simulation": {"end_time": 0.012, "output_interval": 0.001, "series_interval": 0.001, "courant": 0.5},
        "material": [{"name": "rubber", "density": 1000.0, "young": 1e6, "poisson": 0.3, "fracture": {"strain": 0.1}}],
        "body": [
            {
                "name": "strip",
                "kind": "shell",
                "material": "rubber",
                "spacing": s,
                "shape": {"type": "file", "path": dir / "notched.obj"},
                "shell": {"thickness": 0.005},
                "boundary": [{"fix": ["z", "rx", "ry"]}],
            }
        ],
    }


def test_a_breaking_strip_is_in_two_fragments(tmp_path: Path) -> None:
    scene = fissure.Scene.from_dict(notched_strip(tmp_path))
    strip = scene.body("strip")
    x = strip.position
    velocity = np.zeros_like(x)
    velocity[:, 0] = 4.0 * (x[:, 0] - 0.475) / 0.475
    strip.velocity = velocity
    scene.run_to_file(tmp_path / "strip.h5")
    with fissure.open(tmp_path / "strip.h5") as r:
        assert r.complete and len(r) == 13
        counts = [r.fragments("strip", frame=k) for k in range(len(r))]
        k = counts.index(2)  # the first frame in two pieces
        assert set(counts[:k]) == {1} and 0 < k < len(r)
        monitors = r.series("monitors")
        np.testing.assert_array_equal(monitors["shell:strip:fragments"], counts)
        pairs, rest = r.links("strip")
        broken = r.field("strip", "broken_links", frame=k)
        assert len(pairs) == len(rest) and len(r.intact_links("strip", frame=k)) == len(pairs) - len(broken)
        assert monitors["shell:strip:broken_links"][k] == len(broken) >= 5  # at least the neck's five
        # the crack across the neck: its width (two spacings between its outer particles) within one spacing
        assert abs(monitors["shell:strip:crack_length"][k] - 0.1) <= 0.05
