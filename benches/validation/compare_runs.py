#!/usr/bin/env python3
"""Run every scenario with two fissure binaries and compare their result files dataset by dataset.

    python3 benches/validation/compare_runs.py --base /tmp/base/fissure [--new target/release/fissure]
        [--scenarios scenarios/*.toml] [--out /tmp/compare] [--skip NAME ...]

Frames (every field of every body) and series are compared bitwise; a difference is reported with its largest
absolute and relative size. Series that hold wall-clock figures are not compared. Exit status 1 on any
difference. Needs h5py and numpy. The base outputs are cached in --out/base (rerun with --fresh to redo them).
"""

import argparse
import glob
import os
import subprocess
import sys
import time

import h5py
import numpy as np

WALL_CLOCK = {"timings", "wall_time"}


def run(exe, scenario, out, threads):
    t0 = time.time()
    r = subprocess.run([exe, "run", scenario, "-o", out, "-q", "--threads", str(threads)], capture_output=True, text=True)
    return r.returncode, time.time() - t0, r.stderr


def datasets(f):
    found = {}

    def visit(name, obj):
        if isinstance(obj, h5py.Dataset):
            found[name] = obj

    f.visititems(visit)
    return found


def compare(a_path, b_path):
    """Differences between two result files: a list of (dataset, what)."""
    diffs = []
    with h5py.File(a_path, "r") as a, h5py.File(b_path, "r") as b:
        da, db = datasets(a), datasets(b)
        for name in sorted(set(da) | set(db)):
            if name.split("/")[-1] in WALL_CLOCK:
                continue
            if name not in da or name not in db:
                diffs.append((name, "only in " + ("new" if name in db else "base")))
                continue
            x, y = da[name][()], db[name][()]
            if x.shape != y.shape:
                diffs.append((name, f"shape {x.shape} vs {y.shape}"))
                continue
            if x.dtype.kind in "fiu":
                if not np.array_equal(x, y, equal_nan=x.dtype.kind == "f"):
                    d = np.abs(x.astype(float) - y.astype(float))
                    scale = np.abs(x.astype(float)).max() or 1.0
                    diffs.append((name, f"max |diff| {np.nanmax(d):.3e} (relative to max |base| {np.nanmax(d) / scale:.3e})"))
            elif not np.array_equal(x, y):
                diffs.append((name, "differs"))
        for path in ("frames",):
            if path in a and path in b:
                for k in a[path]:
                    if k in b[path] and a[path][k].attrs.get("time") != b[path][k].attrs.get("time"):
                        diffs.append((f"{path}/{k}", "frame time differs"))
    return diffs


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--base", required=True, help="the reference binary")
    ap.add_argument("--new", default="target/release/fissure")
    ap.add_argument("--scenarios", nargs="*", default=sorted(glob.glob("scenarios/*.toml")))
    ap.add_argument("--out", default="/tmp/compare")
    ap.add_argument("--skip", nargs="*", default=[])
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--fresh", action="store_true", help="rerun the base binary even where its output exists")
    ap.add_argument("--check", action="store_true", help="parse the arguments and the scenarios, run nothing")
    args = ap.parse_args()
    if args.check:
        import tomllib
        assert args.scenarios, "no scenarios"
        for s in args.scenarios:
            with open(s, "rb") as f:
                tomllib.load(f)
        print(f"check: ok ({len(args.scenarios)} scenarios, no reference file)")
        return
    os.makedirs(os.path.join(args.out, "base"), exist_ok=True)
    os.makedirs(os.path.join(args.out, "new"), exist_ok=True)
    bad = 0
    for sc in args.scenarios:
        name = os.path.splitext(os.path.basename(sc))[0]
        if name in args.skip:
            continue
        base_out = os.path.join(args.out, "base", name + ".h5")
        new_out = os.path.join(args.out, "new", name + ".h5")
        if args.fresh or not os.path.exists(base_out):
            rc, tb, err = run(args.base, sc, base_out, args.threads)
            if rc != 0:
                print(f"{name}: base run failed ({rc}): {err.strip()[:300]}")
        else:
            tb = float("nan")
        rc, tn, err = run(args.new, sc, new_out, args.threads)
        if rc != 0:
            print(f"{name}: new run failed ({rc}): {err.strip()[:300]}")
            bad += 1
            continue
        diffs = compare(base_out, new_out)
        status = "identical" if not diffs else f"{len(diffs)} datasets differ"
        print(f"{name}: {status} (base {tb:.1f} s, new {tn:.1f} s)")
        for d in diffs[:12]:
            print(f"    {d[0]}: {d[1]}")
        bad += bool(diffs)
    sys.exit(1 if bad else 0)


if __name__ == "__main__":
    main()
