#!/usr/bin/env python3
"""Zero-energy modes of the solid's integration-point placements (docs/theory/solid.md §4).

On a periodic lattice (8 x 8 in 2-D, 6^3 in 3-D, unit spacing and volumes) the linear MLS gradient weights of
the solid (cubic spline weights V_j W(|X_j - x_p|, h), basis (1, y)) are built at each candidate set of
integration points, and the strain operator u -> sym(grad u) at every point (scaled by the square root of the
point's weight) is decomposed. Singular values below 1e-8 of the largest, past the d translations, are
spurious zero-energy modes; the smallest nonzero one shows weakly held modes. numpy only:

    python3 benches/validation/solid_modes.py
    python3 benches/validation/solid_modes.py --check   # the definitions only (the test suite)
"""
import itertools

import numpy as np


def kernel(r, h, dim):
    q = r / h
    s = 10.0 / (7.0 * np.pi * h * h) if dim == 2 else 1.0 / (np.pi * h ** 3)
    return np.where(q < 1, s * (1 - 1.5 * q * q + 0.75 * q ** 3), np.where(q < 2, s * 0.25 * (2 - q) ** 3, 0.0))


def gradients(x, xp, h, dim, period):
    y = x - xp
    y -= period * np.round(y / period)
    w = kernel(np.linalg.norm(y, axis=1), h, dim)
    idx = np.nonzero(w > 0)[0]
    p = np.hstack([np.ones((len(idx), 1)), y[idx]])
    a = (p * w[idx, None]).T @ p
    return idx, (np.linalg.inv(a) @ (p * w[idx, None]).T)[1:].T


def points(x, dim, kind):
    gauss = 0.5 / np.sqrt(3.0)
    if kind == "particles (nodal)":
        return x, np.ones(len(x))
    if kind == "cell centres":
        return x + 0.5, np.ones(len(x))
    if kind == "particles and cell centres":
        return np.vstack([x, x + 0.5]), np.full(2 * len(x), 0.5)
    off = 0.25 if kind.startswith("2^d points at") else gauss
    offsets = np.array(list(itertools.product(*[[-off, off]] * dim)))
    return (x[:, None, :] + offsets[None]).reshape(-1, dim), np.full(len(x) * len(offsets), 1.0 / len(offsets))


def spectrum(n, dim, kind, ratio):
    x = np.array([np.array(c) + 0.5 for c in itertools.product(*[range(k) for k in n])], float)
    count, period = len(x), np.array(n, float)
    rows = []
    for xp, wp in zip(*points(x, dim, kind)):
        idx, g = gradients(x, xp, ratio, dim, period)
        for a in range(dim):
            for b in range(a, dim):
                row = np.zeros(count * dim)
                for k, j in enumerate(idx):
                    row[j * dim + a] += 0.5 * g[k, b] * np.sqrt(wp)
                    row[j * dim + b] += 0.5 * g[k, a] * np.sqrt(wp)
                rows.append(row)
    s = np.linalg.svd(np.array(rows), compute_uv=False)
    s = np.sort(np.concatenate([s / s.max(), np.zeros(max(0, count * dim - len(s)))]))
    zero = int((s < 1e-8).sum())
    return zero - dim, s[zero]


KINDS = ["particles (nodal)", "cell centres", "particles and cell centres", "2^d points at +-dx/4",
         "2^d Gauss points (the choice)"]

if __name__ == "__main__":
    import sys

    if "--check" in sys.argv[1:]:
        assert len(KINDS) == 5 and callable(spectrum)
        print(f"check: ok ({len(KINDS)} placements)")
        sys.exit(0)
    print("| integration points | h/dx | 2-D spurious | 2-D smallest | 3-D spurious | 3-D smallest |")
    print("| --- | --- | --- | --- | --- | --- |")
    for ratio in [0.8, 1.0]:
        for kind in KINDS:
            z2, s2 = spectrum([8, 8], 2, kind, ratio)
            z3, s3 = spectrum([6, 6, 6], 3, kind, ratio)
            print(f"| {kind} | {ratio} | {z2} | {s2:.2e} | {z3} | {s3:.2e} |")
