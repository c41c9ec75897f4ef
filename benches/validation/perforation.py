#!/usr/bin/env python3
"""Perforation of the clamped steel plate by a rigid sphere (docs/cases/shells.md §6, the paper's §3.1):
`scenarios/shell_perforation.toml` at several spacings on the usual lattice, and at one spacing on a lattice
rotated by 22.5° and on a jittered (irregular) arrangement, both as OBJ meshes triangulated here (Delaunay).

    FISSURE_EXE=/tmp/fissure_val python3 benches/validation/perforation.py [--quick] [--runs NAME ...]
    python3 benches/validation/perforation.py --check      # the case definitions only (the test suite)

Writes docs/validation/perforation.csv (one row per run), docs/validation/perforation_runs.json (every figure
of every run), and renders of the plate coloured by damage (docs/validation/perforation_*.png). The petals are
counted with `fissure.Result.petals` (the connected parts of the intact links in an annulus around the impact
point). Needs h5py, numpy, matplotlib and the fissure Python package (or `python/` on the path).
"""

import argparse
import csv
import json
import math
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
EXE = Path(os.environ.get("FISSURE_EXE", ROOT / "target" / "release" / "fissure"))
OUT = Path(os.environ.get("FISSURE_VALIDATION_OUT", "/tmp/fissure_perforation"))
DOCS = ROOT / "docs" / "validation"
THREADS = int(os.environ.get("FISSURE_THREADS", "2"))
SCENARIO = ROOT / "scenarios" / "shell_perforation.toml"
R_SPHERE = 0.01
THICKNESS = 0.01
E0 = 0.5 * 2.0 * 300.0**2  # the impactor's kinetic energy, J

# (name, arrangement, spacing m); --quick keeps the coarse ones
RUNS = [
    ("lattice_10mm", "lattice", 0.01),
    ("lattice_5mm", "lattice", 0.005),
    ("lattice_3.3mm", "lattice", 0.01 / 3),
    ("rotated_5mm", "rotated", 0.005),
    ("jittered_5mm", "jittered", 0.005),
]
QUICK = {"lattice_10mm", "rotated_10mm", "jittered_10mm"}


def mesh(arrangement, dx, seed=1):
    """Vertices (n, 2) and triangles of the 1 m plate [-0.5, 0.5]²: a lattice rotated by 22.5° or a jittered
    one inside, the four edges sampled at the spacing (so that the clamped edges are straight)."""
    import matplotlib.tri as mtri

    n = int(round(1.0 / dx))
    edge = np.linspace(-0.5, 0.5, n + 1)
    ring = [(x, -0.5) for x in edge] + [(x, 0.5) for x in edge] + [(-0.5, y) for y in edge[1:-1]] + [(0.5, y) for y in edge[1:-1]]
    inner_lim = 0.5 - 0.5 * dx
    if arrangement == "rotated":
        a = math.radians(22.5)
        c, s = math.cos(a), math.sin(a)
        k = int(math.ceil(0.75 / dx))
        i, j = np.meshgrid(np.arange(-k, k + 1), np.arange(-k, k + 1))
        x, y = dx * (c * i - s * j), dx * (s * i + c * j)
    elif arrangement == "jittered":
        g = edge[1:-1]
        x, y = np.meshgrid(g, g)
        rng = np.random.default_rng(seed)
        x = x + rng.uniform(-0.3, 0.3, x.shape) * dx
        y = y + rng.uniform(-0.3, 0.3, y.shape) * dx
    else:
        raise ValueError(arrangement)
    x, y = x.ravel(), y.ravel()
    keep = (np.abs(x) < inner_lim) & (np.abs(y) < inner_lim)
    pts = np.vstack([np.array(ring), np.column_stack([x[keep], y[keep]])])
    tri = mtri.Triangulation(pts[:, 0], pts[:, 1])
    # drop slivers along the edges (Delaunay of the ring and the inner lattice)
    t = tri.triangles
    p = pts[t]
    e1, e2 = p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]
    area = 0.5 * np.abs(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])
    return pts, t[area > 0.05 * dx * dx]


def write_obj(path, pts, tris):
    with open(path, "w") as f:
        for x, y in pts:
            f.write(f"v {x:.12g} {y:.12g} 0\n")
        for a, b, c in tris:
            f.write(f"f {a + 1} {b + 1} {c + 1}\n")


def scenario(name, arrangement, dx, end_time):
    text = SCENARIO.read_text()
    text = text.replace("end_time = 0.0004", f"end_time = {end_time}")
    text = text.replace("output_interval = 0.00005", "output_interval = 0.0000125")
    text = text.replace("spacing = 0.01", f"spacing = {dx}")
    if arrangement != "lattice":
        pts, tris = mesh(arrangement, dx)
        obj = OUT / f"{name}.obj"
        write_obj(obj, pts, tris)
        old = 'shape = { type = "rectangle", corner = [-0.5, -0.5, 0.0], edges = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]] }'
        assert old in text
        text = text.replace(old, f'shape = {{ type = "file", path = "{obj}" }}')
    # the sphere 0.1 mm above the balls of radius max(h, dx) / 2
    z0 = R_SPHERE + 0.5 * max(THICKNESS, dx) + 1e-4
    text = text.replace("position = [0.0, 0.0, 0.0151]", f"position = [0.0, 0.0, {z0:.6g}]")
    return text


def columns(ds):
    return [c.decode() if isinstance(c, bytes) else str(c) for c in ds.attrs["columns"]]


def analyse(h5, name, dx, wall):
    import h5py

    with h5py.File(h5) as f:
        mon = f["series/monitors"][:]
        cols = columns(f["series/monitors"])
        en = f["series/energy"][:]
        col = lambda n: mon[:, cols.index(n)]
        t = mon[:, 0]
        vz = col("sphere.momentum_z") / 2.0
        active = col("contact:impact:active")
        frames = sorted(f["frames"].keys())
        last = f["frames"][frames[-1]]
        n = last["plate"]["position"].shape[0]
        zs = last["sphere"]["position"][0][2]
        steps = int(f.attrs["steps"])
    ke_sphere = 0.5 * 2.0 * (vz[-1] ** 2)
    plastic, fracture = col("shell:plate:plastic_work")[-1], col("shell:plate:fracture_energy")[-1]
    viscous = col("shell:plate:viscous_dissipation")[-1]
    contact = col("contact:impact:dissipated")[-1]
    elastic = en[-1, 2]
    plate_kinetic = en[-1, 1] - ke_sphere
    balance = en[-1, 5]
    reach = R_SPHERE + 0.5 * max(THICKNESS, dx)
    perforated = bool(active[-1] == 0 and zs < -reach)
    touched = np.nonzero(active > 0)[0]
    perforation_time = float(t[touched[-1]]) if perforated and len(touched) else float("nan")
    petals = count_petals(h5, dx)
    return dict(
        run=name, spacing_m=dx, particles=int(n), steps=steps, perforated=perforated,
        perforation_time_s=perforation_time, petals=petals, residual_velocity_m_s=float(-vz[-1]),
        impactor_loss_J=float(E0 - ke_sphere), plastic_work_J=float(plastic), fracture_J=float(fracture),
        elastic_J=float(elastic), plate_kinetic_J=float(plate_kinetic), contact_dissipated_J=float(contact),
        viscous_J=float(viscous), balance_error_J=float(balance),
        energy_error_rel=float(abs(balance) / max(plastic + fracture, 1e-30)),
        broken_links=int(col("shell:plate:broken_links")[-1]), fragments=int(col("shell:plate:fragments")[-1]),
        max_plastic_strain=float(col("shell:plate:max_plastic_strain")[-1]), wall_s=wall,
    )


def count_petals(h5, dx):
    """Petals: connected parts of the intact links among the particles of an annulus around the impact point,
    3 to 6 sphere radii out (past the plug, inside the petals' length)."""
    try:
        import fissure

        res = fissure.open(str(h5))
        return int(res.petals("plate", center=(0.0, 0.0, 0.0), r_inner=2.5 * R_SPHERE, r_outer=5.0 * R_SPHERE,
                              min_particles=3))
    except (ImportError, AttributeError, KeyError) as e:
        print(f"  petals not counted: {e}", file=sys.stderr)
        return -1


def render(h5, name, times=(2.5e-5, 5e-5, 1e-4, 2.5e-4)):
    """The plate near the impact coloured by damage at the frames nearest `times`: from the side (the section
    |y₀| < Δx/2 through the impact point, with the sphere) and from below (every particle, current x and y)."""
    import h5py
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Circle

    with h5py.File(h5) as f:
        frames = sorted(f["frames"].keys())
        ft = [float(f["frames"][k].attrs["time"]) for k in frames]
        pick = sorted({frames[int(np.argmin([abs(x - t) for x in ft]))] for t in times})
        fig, ax = plt.subplots(2, len(pick), figsize=(3.6 * len(pick), 7.0), squeeze=False)
        for k, fr in enumerate(pick):
            g = f["frames"][fr]
            x = g["plate"]["position"][:]
            x0 = x - g["plate"]["displacement"][:]
            dmg = g["plate"]["damage"][:] if "damage" in g["plate"] else np.zeros(len(x))
            s = g["sphere"]["position"][0]
            t = float(g.attrs["time"])
            dx = float(np.min(np.linalg.norm(x0[1:50] - x0[0], axis=1)))
            sec = np.abs(x0[:, 1]) < 0.5 * dx + 1e-9
            a = ax[0][k]
            a.scatter(x[sec, 0], x[sec, 2], c=dmg[sec], cmap="inferno_r", vmin=0, vmax=1, s=4)
            a.add_patch(Circle((s[0], s[2]), R_SPHERE, fill=False, color="steelblue"))
            a.set_xlim(-0.06, 0.06), a.set_ylim(-0.09, 0.03), a.set_aspect("equal")
            a.set_title(f"{name}\nt = {t * 1e3:.3f} ms, side (section y = 0)", fontsize=8)
            a = ax[1][k]
            near = (np.abs(x[:, 0]) < 0.06) & (np.abs(x[:, 1]) < 0.06)
            sc = a.scatter(x[near, 0], x[near, 1], c=dmg[near], cmap="inferno_r", vmin=0, vmax=1, s=2)
            a.add_patch(Circle((s[0], s[1]), R_SPHERE, fill=False, color="steelblue", linestyle="--"))
            a.set_xlim(-0.06, 0.06), a.set_ylim(-0.06, 0.06), a.set_aspect("equal")
            a.set_title(f"t = {t * 1e3:.3f} ms, from below (damage)", fontsize=8)
            for row in ax:
                row[k].tick_params(labelsize=6)
        fig.colorbar(sc, ax=ax[1].tolist(), shrink=0.6, label="damage (broken fraction of links)")
        path = DOCS / f"perforation_{name}.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
    return path


def check():
    """The case definitions load: the scenario parses, the meshes triangulate (the suite runs this)."""
    import tomllib

    tomllib.loads(SCENARIO.read_text())
    for arrangement in ["rotated", "jittered"]:
        pts, tris = mesh(arrangement, 0.05)
        assert len(tris) > len(pts), arrangement
        assert np.all(np.abs(pts) <= 0.5 + 1e-12)
    print(f"check: ok ({len(RUNS)} runs)")


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="the 10 mm runs only")
    ap.add_argument("--check", action="store_true", help="check the case definitions and stop")
    ap.add_argument("--runs", nargs="*", help="run these (names from RUNS)")
    ap.add_argument("--end-time", type=float, default=2.5e-4)
    ap.add_argument("--no-render", action="store_true")
    ap.add_argument("--reuse", action="store_true", help="analyse the result files already in the output folder")
    args = ap.parse_args()
    if args.check:
        return check()
    OUT.mkdir(parents=True, exist_ok=True)
    runs = RUNS
    if args.quick:
        runs = [("lattice_10mm", "lattice", 0.01), ("rotated_10mm", "rotated", 0.01), ("jittered_10mm", "jittered", 0.01)]
    if args.runs:
        runs = [r for r in RUNS + [("rotated_10mm", "rotated", 0.01), ("jittered_10mm", "jittered", 0.01)] if r[0] in args.runs]
    store = DOCS / "perforation_runs.json"
    results = json.loads(store.read_text()) if store.exists() else {}
    for name, arrangement, dx in runs:
        toml = OUT / f"{name}.toml"
        toml.write_text(scenario(name, arrangement, dx, args.end_time))
        h5 = OUT / f"{name}.h5"
        if args.reuse and h5.exists() and name in results and "wall_s" in results[name]:
            r = analyse(h5, name, dx, results[name]["wall_s"])
            results[name] = r
            print(json.dumps(r))
            if not args.no_render:
                print(f"  render {render(h5, name)}")
            store.write_text(json.dumps(results, indent=1))
            continue
        t0 = time.time()
        p = subprocess.run([str(EXE), "run", str(toml), "-o", str(h5), "-q", "--force", "--threads", str(THREADS)],
                           stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        wall = time.time() - t0
        if p.returncode != 0:
            print(f"{name}: failed after {wall:.0f} s: {p.stderr.strip()[-300:]}")
            results[name] = dict(run=name, spacing_m=dx, failed=p.stderr.strip()[-300:], wall_s=wall)
            continue
        r = analyse(h5, name, dx, wall)
        results[name] = r
        print(json.dumps(r))
        if not args.no_render:
            print(f"  render {render(h5, name)}")
        store.write_text(json.dumps(results, indent=1))
    keys = ["run", "spacing_m", "particles", "perforated", "perforation_time_s", "petals", "residual_velocity_m_s",
            "energy_error_rel", "wall_s"]
    with open(DOCS / "perforation.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(keys)
        for r in results.values():
            if "failed" in r:
                continue
            w.writerow([r[k] if not isinstance(r[k], float) else f"{r[k]:.6g}" for k in keys])


if __name__ == "__main__":
    main()
