#!/usr/bin/env python3
"""An independent reference for the twisted beam (docs/cases/shells.md §1): the same geometry in CalculiX with 8-node
quadratic shell elements (S8R), clamped root, the tip load spread over the tip edge as a uniform line load
(consistent nodal forces), tip displacement = mean over the tip nodes in the load direction (as fissure's
study measures it). Checks the MacNeal–Harder references (t = 0.32 and 0.0032) and gives the paper's variant
(t = 0.032, E = 290e6, P = 0.2), whose 0.1084 in docs/cases/shells.md is a t³-rescaling of the thick case.

Usage:  python3 benches/validation/twisted_ccx.py [--meshes 24x2,48x4,96x8] [--check]
Needs:  CalculiX `ccx` (Debian: apt-get install calculix-ccx)
Writes: docs/validation/twisted_ccx.md
"""
import argparse, math, shutil, subprocess, tempfile, time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
L, W, TWIST, NU = 12.0, 1.1, math.pi / 2, 0.22
CASES = [  # (name, thickness, E, P, load axis (0 x, 1 y, 2 z), reference, source)
    ("t = 0.32, in-plane (z)", 0.32, 29.0e6, 1.0, 2, 5.424e-3, "MacNeal & Harder"),
    ("t = 0.32, out-of-plane (y)", 0.32, 29.0e6, 1.0, 1, 1.754e-3, "MacNeal & Harder"),
    ("t = 0.0032, in-plane (z)", 0.0032, 29.0e6, 1e-6, 2, 5.256e-3, "MacNeal & Harder"),
    ("t = 0.0032, out-of-plane (y)", 0.0032, 29.0e6, 1e-6, 1, 1.294e-3, "MacNeal & Harder"),
    ("paper variant t = 0.032, in-plane (z)", 0.032, 290e6, 0.2, 2, 0.1084, "shells.md (t³-rescaled)"),
]


def point(x, s):
    th = TWIST * x / L
    return (x, s * math.cos(th), s * math.sin(th))


def deck(nl, nw, t, e, p, axis):
    """An S8R mesh of nl × nw elements; returns (deck text, tip node ids)."""
    # node grid (2 nl + 1) × (2 nw + 1), the centre node of each element unused by S8R
    ni, nj = 2 * nl + 1, 2 * nw + 1
    nid = lambda i, j: i * nj + j + 1
    lines = ["*HEADING", "twisted beam", "*NODE"]
    for i in range(ni):
        for j in range(nj):
            if i % 2 == 1 and j % 2 == 1:
                continue
            x, y, z = point(L * i / (ni - 1), W * (j / (nj - 1) - 0.5))
            lines.append(f"{nid(i, j)}, {x:.15g}, {y:.15g}, {z:.15g}")
    lines.append("*ELEMENT, TYPE=S8R, ELSET=BEAM")
    k = 1
    for a in range(nl):
        for b in range(nw):
            i, j = 2 * a, 2 * b
            corners = [nid(i, j), nid(i + 2, j), nid(i + 2, j + 2), nid(i, j + 2)]
            mids = [nid(i + 1, j), nid(i + 2, j + 1), nid(i + 1, j + 2), nid(i, j + 1)]
            lines.append(f"{k}, " + ", ".join(map(str, corners + mids)))
            k += 1
    root = [nid(0, j) for j in range(nj)]
    tip = [nid(ni - 1, j) for j in range(nj)]
    lines += ["*NSET, NSET=ROOT"] + [f"{n}," for n in root]
    lines += ["*NSET, NSET=TIP"] + [f"{n}," for n in tip]
    lines += ["*MATERIAL, NAME=M", "*ELASTIC", f"{e:.15g}, {NU}",
              "*SHELL SECTION, ELSET=BEAM, MATERIAL=M", f"{t:.15g}",
              "*BOUNDARY", "ROOT, 1, 6",
              "*STEP", "*STATIC", "*CLOAD"]
    # a uniform line load P/W along the tip edge: per quadratic edge, 1/6 at the ends and 4/6 in the middle
    share = {}
    for b in range(nw):
        for j, wgt in ((2 * b, 1 / 6), (2 * b + 1, 4 / 6), (2 * b + 2, 1 / 6)):
            share[j] = share.get(j, 0.0) + wgt * p / nw
    for j, f in sorted(share.items()):
        lines.append(f"{nid(ni - 1, j)}, {axis + 1}, {f:.15g}")
    lines += ["*NODE PRINT, NSET=TIP", "U", "*END STEP"]
    return "\n".join(lines) + "\n", tip


def run(nl, nw, t, e, p, axis, ccx):
    text, tip = deck(nl, nw, t, e, p, axis)
    with tempfile.TemporaryDirectory() as d:
        (Path(d) / "beam.inp").write_text(text)
        t0 = time.time()
        subprocess.run([ccx, "beam"], cwd=d, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        wall = time.time() - t0
        u = {}
        for line in (Path(d) / "beam.dat").read_text().splitlines():
            f = line.split()
            if len(f) == 4 and f[0].isdigit():
                u[int(f[0])] = [float(v) for v in f[1:]]
    vals = [u[n][axis] for n in tip]
    return sum(vals) / len(vals), wall


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--meshes", default="24x2,24x4,48x4,96x8")
    ap.add_argument("--check", action="store_true", help="build every input deck, run nothing (no ccx needed)")
    a = ap.parse_args()
    if a.check:
        meshes = [tuple(int(v) for v in m.split("x")) for m in a.meshes.split(",")]
        for _, t, e, p, axis, _, _ in CASES:
            for nl, nw in meshes:
                deck(nl, nw, t, e, p, axis)
        print(f"check: ok ({len(CASES)} cases × {len(meshes)} meshes, no reference file)")
        return
    ccx = shutil.which("ccx") or shutil.which("ccx_2.20")
    if not ccx:
        raise SystemExit("CalculiX `ccx` not found (Debian: apt-get install calculix-ccx)")
    meshes = [tuple(int(v) for v in m.split("x")) for m in a.meshes.split(",")]
    rows = ["| case | reference | " + " | ".join(f"S8R {nl}×{nw}" for nl, nw in meshes) + " |",
            "| --- | --- |" + " --- |" * len(meshes)]
    for name, t, e, p, axis, ref, src in CASES:
        cells = []
        for nl, nw in meshes:
            try:
                v, wall = run(nl, nw, t, e, p, axis, ccx)
            except subprocess.CalledProcessError:
                # ccx expands S8R into 20-node bricks; elements shorter than the thickness near the free tip
                # come out with a non-positive Jacobian (seen at t = 0.32 with 0.25-long elements)
                cells.append("– (ccx: non-positive Jacobian)")
                continue
            cells.append(f"{v:.5g} ({100 * (v / ref - 1):+.2f} %)")
            print(name, nl, nw, v, f"{wall:.1f} s", flush=True)
        rows.append(f"| {name} | {ref:.4g} ({src}) | " + " | ".join(cells) + " |")
    out = ROOT / "docs" / "validation" / "twisted_ccx.md"
    out.write_text("### Twisted beam in CalculiX (generated by `python3 benches/validation/twisted_ccx.py`)\n\n"
                   "S8R shells, clamped root (all six dof), uniform line load along the tip edge, tip displacement ="
                   " mean over the tip nodes in the load direction; error against the reference in brackets.\n\n"
                   + "\n".join(rows) + "\n")
    print(out.read_text())


if __name__ == "__main__":
    main()
