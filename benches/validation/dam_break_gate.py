#!/usr/bin/env python3
"""Exploration, not a validation: the Martin & Moyce dam break (scenarios/dam_break_mm_2d.toml) released by a
gate lifted at a constant speed instead of at once, to see whether a finite gate opening explains the
experiment's lag behind the ideal release (docs/validation/notes.md). The gate is a 3-layer wall against the
column (x = a to a + 3Δx, up to 0.13 m) with `motion = { velocity = [0, V] }` from t = 0; V = 0 runs without it.

Usage:  python3 benches/validation/dam_break_gate.py [--divisions K] [--speeds V ...] [--free-slip] [--check]
        K: spacing a/K (default 20); V: gate speeds in m/s (default 0 1 2 4 8); --free-slip: without water's
        viscosity and the law of the wall (which also act on the gate)
Prints per speed the front's error against the data at every data point, its max and mean, and the max against
Koshizuka & Oka's MPS computation of the ideal problem; runs go to target/gate/.
Needs:  cargo build --release; pip install h5py numpy
"""
import argparse, os, re, subprocess, sys, time
from pathlib import Path

import h5py
import numpy as np

from dam_break_front import front_against, front_against_computation, load_computation

ROOT = Path(__file__).resolve().parents[2]
EXE = Path(os.environ.get("FISSURE_EXE", ROOT / "target" / "release" / "fissure"))
REF = ROOT / "tests" / "data" / "dam_break_martin_moyce.csv"
MPS = ROOT / "tests" / "data" / "koshizuka_oka_mps.csv"
A = 0.05715
WALL_FUNCTION = (("alpha = 0.02\n", "alpha = 0.02\nviscosity = 1.0e-3\n"),
                 ("hydrostatic = true\n", "hydrostatic = true\nwall_function = true\n"))


def scenario(k, speed, friction):
    dx = A / k
    text = (ROOT / "scenarios" / "dam_break_mm_2d.toml").read_text()
    text = re.sub(r"^spacing = [0-9.eE+-]+", f"spacing = {dx!r}", text, flags=re.M)
    for a, b in WALL_FUNCTION if friction else ():
        assert a in text
        text = text.replace(a, b)
    if speed > 0:
        gate = (f'[[body]]\nname = "gate"\nkind = "wall"\nspacing = {dx!r}\n'
                f'shape = {{ type = "box", min = [{A!r}, 0.0], max = [{A + 3 * dx!r}, 0.13] }}\n'
                f'motion = {{ velocity = [0.0, {speed!r}] }}\n\n')
        anchor = '[[probe]]\nname = "front"'
        assert anchor in text
        text = text.replace(anchor, gate + anchor, 1)
    return text, dx


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--divisions", type=int, default=20)
    ap.add_argument("--speeds", type=float, nargs="+", default=[0.0, 1.0, 2.0, 4.0, 8.0])
    ap.add_argument("--free-slip", action="store_true")
    ap.add_argument("--check", action="store_true", help="load the data, build the scenarios, run nothing")
    args = ap.parse_args()
    if args.check:
        ref, mps = np.loadtxt(REF, delimiter=",", skiprows=3), load_computation(MPS)
        assert ref.shape[1] == 2 and mps.shape[1] == 2
        for v in args.speeds:
            scenario(args.divisions, v, not args.free_slip)
        print(f"check: ok (2 reference files, {len(args.speeds)} scenario(s))")
        return
    out = ROOT / "target" / "gate"
    out.mkdir(parents=True, exist_ok=True)
    ref = np.loadtxt(REF, delimiter=",", skiprows=3)
    mps = load_computation(MPS)
    rows = []
    for v in args.speeds:
        text, dx = scenario(args.divisions, v, not args.free_slip)
        stem = f"gate_a{args.divisions}_v{v:g}{'_fs' if args.free_slip else ''}"
        (out / f"{stem}.toml").write_text(text)
        t0 = time.time()
        subprocess.run([str(EXE), "run", str(out / f"{stem}.toml"), "-o", str(out / f"{stem}.h5"), "-q",
                        "--threads", "1"], check=True, stdout=subprocess.DEVNULL)
        wall = time.time() - t0
        with h5py.File(out / f"{stem}.h5") as f:
            s = f["series"]["front"][:]
        T, Z, upto, keep, e, _, _ = front_against(ref, s[:, 0], s[:, 1], dx, A, 15.0)
        _, em = front_against_computation(mps, T[:upto], Z[:upto])
        rows.append((v, e, em, wall))
        print(f"V = {v:g} m/s: {wall:.1f} s", flush=True)
    times = ref[:, 0][: max(len(r[1]) for r in rows)]
    print(f"\nMartin & Moyce a/{args.divisions}, {'free slip' if args.free_slip else 'law of the wall'}; "
          "front error against the data [%] at each data time T\n")
    print("| gate speed [m/s] | " + " | ".join(f"{t:.2f}" for t in times) + " | max | mean | against MPS: max |")
    print("| --- " * (len(times) + 4) + "|")
    for v, e, em, _ in rows:
        cells = [f"{100 * x:+.1f}" for x in e] + [""] * (len(times) - len(e))
        print(f"| {'none' if v == 0 else f'{v:g}'} | " + " | ".join(cells)
              + f" | {100 * np.abs(e).max():.1f} | {100 * e.mean():+.1f} | {100 * np.abs(em).max():.1f} |")


if __name__ == "__main__":
    main()
