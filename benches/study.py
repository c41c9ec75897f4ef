#!/usr/bin/env python3
"""The speed/accuracy study: every validation case that has a reference number, at three resolutions and
across the accuracy knobs, run with the release `fissure` binary; writes

  docs/speed-accuracy.md          per case a table (particles, steps, wall time, error) and the derived presets
  docs/speed-accuracy/*.png       error against wall time per case, the Pareto front marked
  src/scenario/presets.toml       the `quality` presets (draft / standard / fine), derived from the fronts

Usage:  python3 benches/study.py [--jobs N] [--cases a,b] [--rerun] [--report-only] [--check]
Needs:  cargo build --release; pip install h5py matplotlib numpy

Every run is one thread (`--threads 1`), `--jobs` runs go side by side (default 2, the development machine's
cores), so wall times compare within the study. Results are cached in target/study/results.json keyed by
case, level and variant; `--rerun` ignores the cache. Cases whose reference is held for review (dam-break wall
pressure, pull-out cylinder) have no error to measure and are not in the study.

The knobs are varied one at a time from the scenario's defaults ("default"), at each of the three levels
(resolutions a factor 2 apart). A point is on its case's Pareto front when no other point of that case is both
faster and more accurate (errors within 2 % of each other and times within 5 % count as equal). The presets are derived per family (fluid, shell): at the coarse, middle and fine
level, the variant whose points lie on the most fronts of that family's cases (every run of it stable), ties
broken by the lower geometric-mean wall time (draft), error × time (standard) or error (fine). Not eligible: a
variant with any failed run in its family, at any level (a preset must run wherever the defaults do), and nodal
integration, measured but never chosen (its hourglass mode grows in dynamic runs, which no case here shows). The preset's
spacing factor is the level's (2, 1, ½: the study's middle level stands for a scenario's own spacing)."""
import argparse, json, re, subprocess, sys, time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import h5py
import numpy as np
import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benches" / "validation"))
from dam_break_front import front_against, front_against_computation, front_in_widths, load_computation  # noqa: E402

import os
EXE = Path(os.environ.get("FISSURE_EXE", ROOT / "target" / "release" / "fissure"))
OUT = ROOT / "target" / "study"
DOC = ROOT / "docs"
FIG = DOC / "speed-accuracy"
PRESETS = ROOT / "src" / "scenario" / "presets.toml"
REF = ROOT / "tests" / "data"   # reference data, each file's source in its header (docs/cases/README.md)
G = 9.81
LEVELS = ("coarse", "middle", "fine")
PRESET_OF_LEVEL = dict(coarse="draft", middle="standard", fine="fine")
SPACING_FACTOR = dict(coarse=2.0, middle=1.0, fine=0.5)


# ------------------------------------------------------------------------------------------- text edits
def set_sim(key, value):
    """Sets `key = value` in [simulation] (replacing the key if the scenario has it)."""
    def edit(text):
        pat = rf"^{key} = .*$"
        head, sep, rest = text.partition("\n[[")
        if re.search(pat, head, flags=re.M):
            head = re.sub(pat, f"{key} = {value}", head, count=1, flags=re.M)
        else:
            head = head.replace("[simulation]\n", f"[simulation]\n{key} = {value}\n", 1)
        return head + sep + rest
    return edit


def after_line(pattern, line):
    """Inserts `line` after every line matching `pattern` (a regex)."""
    def edit(text):
        out, n = re.subn(rf"^({pattern}.*)$", rf"\1\n{line}", text, flags=re.M)
        assert n, f"`{pattern}` not found"
        return out
    return edit


def set_fluid(key, value):
    """Sets `key = value` in every fluid material (those with a sound speed), replacing an existing key."""
    def edit(text):
        blocks = text.split("\n[[")
        for k, b in enumerate(blocks):
            if b.startswith("material]]") and re.search(r"^sound_speed = ", b, flags=re.M):
                if re.search(rf"^{key} = ", b, flags=re.M):
                    b = re.sub(rf"^{key} = .*$", f"{key} = {value}", b, flags=re.M)
                else:
                    b = re.sub(r"^(sound_speed = .*)$", rf"\1\n{key} = {value}", b, count=1, flags=re.M)
                blocks[k] = b
        return "\n[[".join(blocks)
    return edit


def spacing(dx):
    return lambda text: re.sub(r"^spacing = [0-9.eE+-]+", f"spacing = {dx!r}", text, flags=re.M)


def subs(*pairs):
    def edit(text):
        for a, b in pairs:
            assert a in text, f"`{a}` not in scenario"
            text = text.replace(a, b)
        return text
    return edit


# the knobs, one at a time from the scenario's defaults: name -> (description, edit, preset settings)
FLUID_KNOBS = {
    "default": ("scenario defaults (cubic spline, h = 1.3 Δx, δ-SPH 0.1, no gradient correction)", None, {}),
    "courant=0.1": ("Courant factor 0.1", set_sim("courant", "0.1"), {"courant": 0.1}),
    "courant=0.3": ("Courant factor 0.3", set_sim("courant", "0.3"), {"courant": 0.3}),
    "wendland": ("Wendland C2 kernel", set_sim("kernel", '"wendland_c2"'), {"kernel": "wendland_c2"}),
    "no_diffusion": ("density diffusion off (δ = 0)", set_fluid("density_diffusion", "0.0"),
                     {"density_diffusion": 0.0}),
    "correction": ("kernel gradient correction on", set_fluid("gradient_correction", "true"),
                   {"gradient_correction": True}),
}
SHELL_KNOBS = {
    "default": ("scenario defaults (stress points, MLS support 2Δx, Courant 0.5)", None, {}),
    "courant=0.25": ("Courant factor 0.25", set_sim("courant", "0.25"), {"courant": 0.25}),
    "courant=0.7": ("Courant factor 0.7 (the largest a shell scene accepts; 0.8 was unstable)", set_sim("courant", "0.7"),
                    {"courant": 0.7}),
    "nodal": ("stress points off (nodal integration)", after_line(r"\[body\.shell\]", "stress_points = false"),
              {"stress_points": False}),
    "support=1.2": ("MLS support 2.4Δx (smoothing_ratio 1.2)", after_line(r"\[body\.shell\]", "smoothing_ratio = 1.2"),
                    {"smoothing_ratio": 1.2}),
}
def set_plastic(model, points=None):
    """The plastic material's model (and layered point count)."""
    def edit(text):
        text, n = re.subn(r'^model = ".*"$', f'model = "{model}"' + (f"\npoints = {points}" if points else ""), text,
                          flags=re.M)
        assert n == 1, "no plasticity model line"
        return text
    return edit


PLASTIC_KNOBS = {
    "default": ("Ilyushin's resultant yield function (the scenario's model)", None, {"model": "ilyushin"}),
    "layered3": ("layered, 3 Gauss–Lobatto points", set_plastic("layered", 3), {"model": "layered", "points": 3}),
    "layered5": ("layered, 5 points", set_plastic("layered", 5), {"model": "layered", "points": 5}),
    "layered9": ("layered, 9 points", set_plastic("layered", 9), {"model": "layered", "points": 9}),
}
KNOBS = dict(fluid=FLUID_KNOBS, shell=SHELL_KNOBS, plastic=PLASTIC_KNOBS)
# measured but never chosen for a preset: without stress points the hourglass mode grows in dynamic runs
# (docs/validation/shells.md, hourglass study), which no static case of this study would show
NOT_FOR_PRESETS = {"nodal"}


# ------------------------------------------------------------------------------------------- measures
def series(f, name):
    return f["series"][name][:]


def columns(ds):
    return [c.decode() if isinstance(c, bytes) else str(c) for c in ds.attrs["columns"]]


def body_frame(f, frame=-1, body=None):
    keys = sorted(f["frames"].keys())
    g = f["frames"][keys[frame]]
    b = g[body or list(g.keys())[0]]
    x, u = b["position"][:], b["displacement"][:]
    return x - u, u


def tip_mean(f, x_tip, frame=-1):
    x0, u = body_frame(f, frame)
    sel = np.abs(x0[:, 0] - x_tip) < 1e-6
    return u[sel].mean(axis=0)


def m_hydrostatic(f, dx):
    z = 0.05 + 0.1 * np.arange(10)
    s = series(f, "pressure_line")
    err = np.abs(s[-1, 1:] - 1000 * G * (1.0 - z)).max() / (1000 * G)
    return 100 * err, f"max |p − ρ₀g(H − z)| = {100 * err:.2f} % of ρ₀gH"


def m_acoustic(f, dx):
    amp, pb = 1000 * 1482 * 0.1 / 2, 1e5

    def arrival(s):
        t, p = s[:, 0], s[:, 1] - pb
        k = np.argmax(p > 0.5 * amp)
        return t[k - 1] + (0.5 * amp - p[k - 1]) / (p[k] - p[k - 1]) * (t[k] - t[k - 1])
    c = 0.4 / (arrival(series(f, "p_far")) - arrival(series(f, "p_near")))
    return 100 * abs(c / 1482 - 1), f"c = {c:.1f} m/s"


def m_martin_moyce(f, dx):
    ref = np.loadtxt(REF / "dam_break_martin_moyce.csv", delimiter=",", skiprows=3)
    s = series(f, "front")
    _, _, _, _, e, _, _ = front_against(ref, s[:, 0], s[:, 1], dx, 0.05715, 15.0)
    return 100 * np.abs(e).max(), f"max front error {100 * np.abs(e).max():.1f} %, mean {100 * e.mean():+.1f} %"


def m_dam_break_ideal(f, dx):
    s = series(f, "front")
    T, Z, upto = front_in_widths(s[:, 0], s[:, 1], dx, 0.146, 4.0)
    _, e = front_against_computation(load_computation(ROOT / "tests" / "data" / "koshizuka_oka_mps.csv"),
                                     T[:upto], Z[:upto])
    return 100 * np.abs(e).max(), f"max front error {100 * np.abs(e).max():.1f} %, mean {100 * e.mean():+.1f} %"


def m_orifice(f, dx):
    W, h0, b = 0.4, 0.4, 0.04
    below, mon = series(f, "below"), series(f, "monitors")
    t = below[:, 0]
    passed = (below[:, 1] + mon[:, 1]) / 1000.0
    win = (t >= 0.15) & (t <= 0.35)
    slope, _ = np.polyfit(t[win], passed[win], 1)
    cd = slope / (b * np.sqrt(2 * G * (h0 - passed[win].mean() / W)))
    cd0 = np.pi / (np.pi + 2)
    return 100 * abs(cd / cd0 - 1), f"Cd = {cd:.3f} (free streamline {cd0:.3f})"


def m_cantilever(f, dx):
    w = tip_mean(f, 10.0)[2]
    exact = 1e-3 * 1000 / 300
    return 100 * abs(w / exact - 1), f"w = {w:.5e} (beam theory {exact:.5e})"


def m_sze(f, dx):
    ref = np.loadtxt(REF / "sze31_cantilever_shear.csv", delimiter=",", skiprows=3)
    r = ref[np.isclose(ref[:, 0], 1.0)][0]
    u = tip_mean(f, 10.0)
    e = max(abs(-u[0] / r[1] - 1), abs(u[2] / r[2] - 1))
    return 100 * e, f"−u = {-u[0]:.3f} (ref {r[1]:.3f}), w = {u[2]:.3f} (ref {r[2]:.3f})"


def m_rollup(f, dx):
    L, EI = 12.0, 100.0
    rho = EI / (0.5 * 2 * np.pi * EI / L)
    ue, we = rho * np.sin(L / rho) - L, rho * (1 - np.cos(L / rho))
    keys = sorted(f["frames"].keys())
    times = np.array([float(f["frames"][k].attrs["time"]) for k in keys])
    mon = f["series"]["monitors"]
    m = mon[:]
    res = np.interp(times, m[:, 0], m[:, columns(mon).index("relaxation:strip:residual")])
    best = min([k for k in range(len(keys)) if times[k] >= 50.0], key=lambda k: res[k])
    u = tip_mean(f, L, best)
    err = np.hypot(u[0] - ue, u[2] - we) / L
    return 100 * err, f"tip ({u[0]:.3f}, {u[2]:.3f}), exact ({ue:.3f}, {we:.3f}); error in % of L"


def m_twisted(comp, refv):
    def measure(f, dx):
        v = tip_mean(f, 12.0)[comp]
        return 100 * abs(v / refv - 1), f"tip {v:.4e} (ref {refv:.4e})"
    return measure


def m_plate(f, dx):
    exact = 0.00126 * 1000 / 18315.0
    x0, u = body_frame(f)
    c = np.argmin(np.linalg.norm(x0 - [0.5, 0.5, 0.0], axis=1))
    w = -u[c, 2]
    return 100 * abs(w / exact - 1), f"w = {w:.4e} (plate theory {exact:.4e})"


def m_vibration(f, dx):
    e = series(f, "energy")
    t, ke = e[:, 0], e[:, 1]
    mins = [i for i in range(1, len(ke) - 1) if ke[i] < ke[i - 1] and ke[i] <= ke[i + 1] and ke[i] < 0.2 * ke.max()]
    if len(mins) < 3:
        return float("inf"), "no period found"
    omega = 2 * np.pi / (2 * (t[mins[-1]] - t[mins[0]]) / (len(mins) - 1))
    return 100 * abs(omega / 551.4 - 1), f"ω₁ = {omega:.1f} rad/s (Leissa 551.4)"


# the first maximum of the 1 MPa plate's centre deflection from the validation's finest run (layered, 5 points,
# a/80: docs/validation/clamped_plate_1MPa.csv), the self-convergence reference of a case whose published
# reference is held for review
PLATE_1MPA_PEAK = 0.04361


def m_plastic_plate(f, dx):
    s = series(f, "wmax")
    t, w = s[:, 0], -s[:, 1]
    peaks = [i for i in range(1, len(w) - 1) if w[i] >= w[i - 1] and w[i] > w[i + 1]]
    if not peaks:
        return float("inf"), "no maximum"
    i = peaks[0]
    return 100 * abs(w[i] / PLATE_1MPA_PEAK - 1), f"first maximum {w[i]:.4f} m at {1e3 * t[i]:.2f} ms"


# the largest deflection over the plate (regions select by current position: a box round the whole plate)
WMAX_PROBE = ('\n[[probe]]\nname = "wmax"\nbody = "plate"\nkind = "region"\n'
              'region = { min = [-1.0, -1.0, -2.0], max = [2.0, 2.0, 2.0] }\nquantity = "displacement.z"\nreduce = "min"\n')


# ------------------------------------------------------------------------------------------- cases
class Case:
    def __init__(self, name, title, family, scenario, levels, measure, reference, setup=()):
        self.name, self.title, self.family, self.scenario = name, title, family, scenario
        self.levels = levels          # {level: (label, spacing)}
        self.measure, self.reference, self.setup = measure, reference, list(setup)


# loads named after the loaded (tip) section, as MacNeal & Harder's numbers require (docs/validation/shells.md):
# in-plane = along the tip's width (global z), out-of-plane = the tip's normal (global y, the scenario's load)
TWISTED_LOAD = lambda p: subs(("value = [0.0, 1.0, 0.0]", p))
VIBRATION = [subs(('relaxation = "kinetic"\n', ""), ("end_time = 0.1 ", "end_time = 0.12 "),
                  ("series_interval = 0.001", "series_interval = 2e-5")),
             lambda t: re.sub(r"^output_interval = .*$", "output_interval = 0.12", t, flags=re.M)]
CASES = [
    Case("hydrostatic", "Hydrostatic column", "fluid", "hydrostatic_2d.toml",
         dict(coarse=("H/10", 0.1), middle=("H/20", 0.05), fine=("H/40", 0.025)), m_hydrostatic,
         "p = ρ₀g(H − z) (fluids.md §1); error: max over the centre line at t = 2 s, in % of ρ₀gH"),
    Case("acoustic", "Acoustic pulse, real water", "fluid", "acoustic_pulse_2d.toml",
         dict(coarse=("10 mm", 0.01), middle=("5 mm", 0.005), fine=("2.5 mm", 0.0025)), m_acoustic,
         "pulse speed c₀ = 1482 m/s; error: |c/c₀ − 1|"),
    Case("martin_moyce", "Dam break, Martin & Moyce", "fluid", "dam_break_mm_2d.toml",
         dict(coarse=("a/10", 0.05715 / 10), middle=("a/20", 0.05715 / 20), fine=("a/40", 0.05715 / 40)),
         m_martin_moyce, "front Z/a against the data up to the far wall (before T ≈ 4 dominated by the experiment's lag "
         "behind the ideal release, which no setting removes: docs/validation.md); error: max relative"),
    Case("dam_break_ideal", "Dam break, the ideal problem (Koshizuka & Oka's column)", "fluid", "dam_break_ko_2d.toml",
         dict(coarse=("L/10", 0.0146), middle=("L/20", 0.0073), fine=("L/40", 0.00365)), m_dam_break_ideal,
         "front z/L against Koshizuka & Oka's own MPS solution of the same problem (instant release, no friction; "
         "tests/data/koshizuka_oka_mps.csv) up to 4L, the numerical reference for the early front the "
         "experiments do not give; error: max relative",
         setup=[subs(("end_time = 0.4 ", "end_time = 0.26 "))]),
    Case("orifice", "Draining through a floor slot", "fluid", "orifice_2d.toml",
         dict(coarse=("b/2", 0.02), middle=("b/4", 0.01), fine=("b/8", 0.005)), m_orifice,
         "2-D free-streamline discharge coefficient π/(π + 2) = 0.611; error: |Cd/0.611 − 1|"),
    Case("cantilever", "Linear cantilever", "shell", "shell_cantilever_shear.toml",
         dict(coarse=("Δx = 1", 1.0), middle=("Δx = 0.5", 0.5), fine=("Δx = 0.25", 0.25)), m_cantilever,
         "tip deflection P L³/(3EI) = 3.3333e-3 (P = 1e-3)", setup=[subs(("value = [0.0, 0.0, 4.0]", "value = [0.0, 0.0, 1e-3]"))]),
    Case("sze", "Cantilever under end shear at Pmax (Sze §3.1)", "shell", "shell_cantilever_shear.toml",
         dict(coarse=("Δx = 1", 1.0), middle=("Δx = 0.5", 0.5), fine=("Δx = 0.25", 0.25)), m_sze,
         "Sze et al. tip −u, w at P = Pmax; error: the larger relative error"),
    Case("rollup", "Roll-up to M/Mmax = 0.5 (Sze §3.2)", "shell", "shell_rollup.toml",
         dict(coarse=("Δx = 1", 1.0), middle=("Δx = 0.5", 0.5), fine=("Δx = 0.25", 0.25)), m_rollup,
         "exact arc of radius EI/M; error: tip distance / L",
         setup=[subs(("value = [0.0, -52.35987755982988, 0.0]", "value = [0.0, -26.17993877991494, 0.0]")),
                lambda t: re.sub(r"^end_time = .*$", "end_time = 100.0", t, flags=re.M),
                lambda t: re.sub(r"^ramp_time = .*$", "ramp_time = 50.0", t, flags=re.M),
                lambda t: re.sub(r"^output_interval = .*$", "output_interval = 5.0", t, flags=re.M)]),
    Case("twisted_in", "Twisted beam t = 0.32, in-plane load", "shell", "shell_twisted_beam.toml",
         dict(coarse=("Δx = 0.55", 0.55), middle=("Δx = 0.275", 0.275), fine=("Δx = 0.1375", 0.1375)),
         m_twisted(2, 5.424e-3), "MacNeal & Harder 5.424e-3 (load along the tip section's width, global z)",
         setup=[TWISTED_LOAD("value = [0.0, 0.0, 1.0]")]),
    Case("twisted_out", "Twisted beam t = 0.32, out-of-plane load", "shell", "shell_twisted_beam.toml",
         dict(coarse=("Δx = 0.55", 0.55), middle=("Δx = 0.275", 0.275), fine=("Δx = 0.1375", 0.1375)),
         m_twisted(1, 1.754e-3), "MacNeal & Harder 1.754e-3 (load normal to the tip section, global y)"),
    Case("plate", "Clamped plate, static", "shell", "shell_plate_static.toml",
         dict(coarse=("a/10", 0.1), middle=("a/20", 0.05), fine=("a/40", 0.025)), m_plate,
         "w = 0.00126 q a⁴/D = 6.880e-5 m"),
    Case("vibration", "Clamped plate, first frequency", "shell", "shell_plate_static.toml",
         dict(coarse=("a/10", 0.1), middle=("a/20", 0.05), fine=("a/40", 0.025)), m_vibration,
         "ω₁ = 551.4 rad/s (Leissa), from a free vibration without viscosity", setup=VIBRATION),
    Case("plastic_plate", "Clamped plate, 1 MPa step, elastoplastic (first maximum of the deflection)", "plastic",
         "shell_plate_1MPa.toml", dict(coarse=("a/10", 0.1), middle=("a/20", 0.05), fine=("a/40", 0.025)),
         m_plastic_plate, "the first maximum of the centre deflection of the finest validation run (layered, 5 points,"
         " a/80; docs/validation/clamped_plate_1MPa.csv), the published reference being held for review",
         setup=[lambda t: t + WMAX_PROBE, lambda t: re.sub(r"^end_time = .*$", "end_time = 0.006", t, flags=re.M),
                lambda t: re.sub(r"^index = .*$", "index = 0", t, flags=re.M)]),
]


# ------------------------------------------------------------------------------------------- running
def run_one(case, level, variant):
    label, dx = case.levels[level]
    text = (ROOT / "scenarios" / case.scenario).read_text()
    for edit in case.setup + [spacing(dx)]:
        text = edit(text)
    knob = KNOBS[case.family][variant][1]
    if knob:
        text = knob(text)
    OUT.mkdir(parents=True, exist_ok=True)
    stem = f"{case.name}_{level}_{variant}"
    toml, h5 = OUT / f"{stem}.toml", OUT / f"{stem}.h5"
    toml.write_text(text)
    t0 = time.time()
    p = subprocess.run([str(EXE), "run", str(toml), "-o", str(h5), "-q", "--threads", "1"],
                       stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    wall = time.time() - t0
    rec = dict(case=case.name, level=level, variant=variant, label=label, spacing=dx, wall=wall)
    if p.returncode != 0:
        lines = [l for l in p.stderr.splitlines() if l.strip()]
        rec.update(ok=False, error=None, detail="run failed: " + (lines[0] if lines else "?")[:300])
        return rec
    with h5py.File(h5) as f:
        last = sorted(f["frames"].keys())[-1]
        rec["particles"] = int(sum(f["frames"][last][b]["position"].shape[0] for b in f["frames"][last]))
        rec["steps"] = int(f.attrs["steps"])
        err, detail = case.measure(f, dx)
    rec.update(ok=bool(np.isfinite(err)), error=float(err), detail=detail)
    return rec


def key(r):
    return f"{r['case']}|{r['level']}|{r['variant']}"


CACHE = "results.json"


def load_cache(all_files=False):
    """This run's cache, or with `all_files` every target/study/results*.json merged (studies run side by side
    write their own files)."""
    files = sorted(OUT.glob("results*.json")) if all_files else [OUT / CACHE]
    out = {}
    for path in files:
        if path.exists():
            out.update(json.loads(path.read_text()))
    return out


def save_cache(cache):
    OUT.mkdir(parents=True, exist_ok=True)
    (OUT / CACHE).write_text(json.dumps(cache, indent=1, sort_keys=True))


# ------------------------------------------------------------------------------------------- analysis
# errors within 2 % (relative) of each other and wall times within 5 % count as equal: round-off and timer
# noise must not put a point on a front
ERR_TOL, TIME_TOL = 0.02, 0.05


def pareto(points):
    """Indices of the points that no other point dominates: at most as slow and as inaccurate (within the
    tolerances) and clearly better in one of the two."""
    def dominates(q, p):
        (t2, e2), (t, e) = q, p
        return (t2 <= t * (1 + TIME_TOL) and e2 <= e * (1 + ERR_TOL)
                and (t2 < t * (1 - TIME_TOL) or e2 < e * (1 - ERR_TOL)))
    return [i for i, p in enumerate(points) if not any(dominates(q, p) for j, q in enumerate(points) if j != i)]


def gmean(xs):
    xs = [max(x, 1e-6) for x in xs]
    return float(np.exp(np.mean(np.log(xs))))


def analyse(results):
    """Marks Pareto points and derives the presets; returns (per-case records, presets, derivation text)."""
    by_case = {}
    for r in results.values():
        by_case.setdefault(r["case"], []).append(r)
    for case, rs in by_case.items():
        ok = [r for r in rs if r["ok"]]
        front = set(pareto([(r["wall"], r["error"]) for r in ok]))
        for k, r in enumerate(ok):
            r["pareto"] = k in front
        for r in rs:
            r.setdefault("pareto", False)
    presets, lines = {}, []
    tie = dict(coarse=("time", lambda rs: gmean([r["wall"] for r in rs])),
               middle=("error × time", lambda rs: gmean([r["wall"] * r["error"] for r in rs])),
               fine=("error", lambda rs: gmean([r["error"] for r in rs])))
    for family, knobs in KNOBS.items():
        cases = [c.name for c in CASES if c.family == family and c.name in by_case]
        if not cases:
            continue
        # a preset must not fail: a variant with any failed run of this family, at any level, is not eligible
        unstable = {r["variant"] for c in cases for r in by_case[c] if not r["ok"]}
        for level in LEVELS:
            scored = []
            for v in knobs:
                if v in NOT_FOR_PRESETS or v in unstable:
                    continue
                rs = [r for c in cases for r in by_case[c] if r["level"] == level and r["variant"] == v]
                if len(rs) < len(cases) or not all(r["ok"] for r in rs):
                    continue
                scored.append((-sum(r["pareto"] for r in rs), tie[level][1](rs), v, rs))
            if not scored:
                continue
            scored.sort(key=lambda s: (s[0], s[1]))
            best = scored[0]
            p = presets.setdefault(PRESET_OF_LEVEL[level], dict(spacing_factor=SPACING_FACTOR[level]))
            p[family] = dict(knobs[best[2]][2], variant=best[2])
            p.setdefault("results", {}).update({r["case"]: r for r in best[3]})
            skipped = sorted((unstable | NOT_FOR_PRESETS) & set(knobs))
            lines.append(f"- **{PRESET_OF_LEVEL[level]}**, {family}: at the {level} level, "
                         + ", ".join(f"`{v}` on {-n} front(s)" for n, _, v, _ in scored)
                         + f" → `{best[2]}` (ties by the geometric-mean {tie[level][0]})"
                         + (f"; not eligible: {', '.join(f'`{v}`' for v in skipped)}" if skipped else "") + ".")
    return by_case, presets, lines


def preset_blocks(text):
    """The `[name.family]` tables of a presets file as raw text (comments kept), keyed by (name, family)."""
    blocks, key = {}, None
    for line in text.splitlines(keepends=True):
        m = re.match(r"^\[(\w+)\.(\w+)\]", line)
        if m:
            key = (m.group(1), m.group(2))
            blocks[key] = ""
        elif line.startswith("["):
            key = None
        if key:
            blocks[key] += line
    return blocks


def write_presets(presets):
    """Writes the presets; a family the results do not cover keeps its tables from the current file, comments and
    all (a study of one family, e.g. `--cases plastic_plate`, leaves the others' presets as they are)."""
    kept = preset_blocks(PRESETS.read_text()) if PRESETS.exists() else {}
    head = ("# The `quality` presets, written by `python3 benches/study.py` from the speed/accuracy study's Pareto\n"
            "# fronts (docs/speed-accuracy.md). Do not edit by hand: rerun the study. A scenario's explicit keys win\n"
            "# over a preset; `spacing_factor` multiplies every body's spacing.\n")
    out = [head]
    for name in ("draft", "standard", "fine"):
        p = presets.get(name) or dict(spacing_factor=SPACING_FACTOR[LEVELS[list(PRESET_OF_LEVEL.values()).index(name)]])
        out.append(f"[{name}]\nspacing_factor = {p['spacing_factor']}\n")
        for family in KNOBS:
            if family in p:
                kv = {k: v for k, v in p[family].items() if k != "variant"}
                out.append(f"[{name}.{family}]\n# study variant `{p[family]['variant']}`\n"
                           + "".join(f"{k} = {json.dumps(v)}\n" for k, v in kv.items()))
            elif (name, family) in kept:
                out.append(kept[(name, family)].rstrip("\n") + "\n")
    PRESETS.write_text("\n".join(out))


def plot(case, rs):
    fig, ax = plt.subplots(figsize=(5.5, 4))
    variants = list(KNOBS[case.family])
    markers = "os^vDP*X"
    colours = dict(coarse="tab:blue", middle="tab:orange", fine="tab:green")
    for vi, v in enumerate(variants):
        for level in LEVELS:
            pts = [r for r in rs if r["variant"] == v and r["level"] == level and r["ok"]]
            for r in pts:
                ax.scatter(r["wall"], max(r["error"], 1e-4), marker=markers[vi % len(markers)], color=colours[level],
                           s=30, label=f"{v}" if level == "middle" else None, edgecolors="k" if r["pareto"] else "none")
    front = sorted([r for r in rs if r.get("pareto")], key=lambda r: r["wall"])
    if front:
        ax.step([r["wall"] for r in front], [max(r["error"], 1e-4) for r in front], "k--", where="post", lw=1,
                label="Pareto front")
    ax.set_xscale("log"); ax.set_yscale("log")
    ax.set_xlabel("wall time [s], 1 thread"); ax.set_ylabel("error [%]")
    ax.set_title(f"{case.title}\n(blue coarse, orange middle, green fine)", fontsize=9)
    ax.legend(fontsize=6, loc="best")
    fig.tight_layout()
    FIG.mkdir(parents=True, exist_ok=True)
    fig.savefig(FIG / f"{case.name}.png", dpi=110)
    plt.close(fig)


def report(results):
    by_case, presets, derivation = analyse(results)
    if presets:
        write_presets(presets)
    if set(by_case) != {c.name for c in CASES}:
        return report_sections(by_case, derivation)
    parts = ["# Speed and accuracy (generated by `python3 benches/study.py`)\n",
             "Every validation case with a reference number, at three resolutions a factor 2 apart (coarse, middle,"
             " fine) and with the accuracy knobs varied one at a time from the scenario's defaults. Each run uses one"
             " thread on the 2-core development machine, two runs side by side: compare wall times within this page."
             " Error is against the case's reference (below each title); **P** marks the case's Pareto front (no"
             " other run is both faster and more accurate; errors within 2 % of each other and times within 5 % count"
             " as equal). The plots show error against wall time, log–log, the"
             " front dashed and its points outlined.\n",
             "Knobs: " + "; ".join(f"`{v}`: {d}" for fam in KNOBS.values() for v, (d, _, _) in fam.items() if v != "default") + ".\n"]
    parts.append("## Presets (`quality` in `[simulation]`)\n")
    parts.append("Derived from the fronts (rule in `benches/study.py`'s docstring): at each level, the variant on the"
                 " most Pareto fronts of its family's cases.\n")
    parts += derivation
    parts.append("")
    if presets:
        cases = [c for c in CASES if c.name in by_case]
        parts.append("| case | " + " | ".join(f"{n} (×{presets[n]['spacing_factor']:g} spacing)" for n in presets) + " |")
        parts.append("| --- |" + " --- |" * len(presets))
        for c in cases:
            cells = []
            for n in presets:
                r = presets[n].get("results", {}).get(c.name)
                cells.append(f"{r['error']:.3g} %, {r['wall']:.1f} s ({r['label']}, `{r['variant']}`)" if r else "–")
            parts.append(f"| {c.title} | " + " | ".join(cells) + " |")
        parts.append("\nThe presets are written to `src/scenario/presets.toml`, which the scenario loader reads.\n")
    for c in CASES:
        rs = by_case.get(c.name)
        if not rs:
            continue
        plot(c, rs)
        order = {v: i for i, v in enumerate(KNOBS[c.family])}
        rs = sorted(rs, key=lambda r: (LEVELS.index(r["level"]), order[r["variant"]]))
        parts.append(f"## {c.title}\n\nReference: {c.reference}. Scenario `scenarios/{c.scenario}`.\n")
        parts.append("| resolution | variant | particles | steps | wall [s] | error [%] | P | detail |")
        parts.append("| --- | --- | --- | --- | --- | --- | --- | --- |")
        for r in rs:
            err = f"{r['error']:.3g}" if r["ok"] else "–"
            parts.append(f"| {r['label']} | `{r['variant']}` | {r.get('particles', '–')} | {r.get('steps', '–')} | "
                         f"{r['wall']:.1f} | {err} | {'**P**' if r['pareto'] else ''} | {r['detail'].replace('|', chr(92) + '|')} |")
        parts.append(f"\n![{c.title}](speed-accuracy/{c.name}.png)\n")
    (DOC / "speed-accuracy.md").write_text("\n".join(parts))


def case_section(c, rs):
    plot(c, rs)
    order = {v: i for i, v in enumerate(KNOBS[c.family])}
    rs = sorted(rs, key=lambda r: (LEVELS.index(r["level"]), order[r["variant"]]))
    lines = [f"## {c.title}\n\nReference: {c.reference}. Scenario `scenarios/{c.scenario}`.\n",
             "| resolution | variant | particles | steps | wall [s] | error [%] | P | detail |",
             "| --- | --- | --- | --- | --- | --- | --- | --- |"]
    for r in rs:
        err = f"{r['error']:.3g}" if r["ok"] else "–"
        lines.append(f"| {r['label']} | `{r['variant']}` | {r.get('particles', '–')} | {r.get('steps', '–')} | "
                     f"{r['wall']:.1f} | {err} | {'**P**' if r['pareto'] else ''} | {r['detail'].replace('|', chr(92) + '|')} |")
    lines.append(f"\n![{c.title}](speed-accuracy/{c.name}.png)\n")
    return "\n".join(lines)


def report_sections(by_case, derivation):
    """A study of some cases only: their sections of docs/speed-accuracy.md are replaced (or appended), with the
    derivation of the presets of their families; the rest of the page is kept."""
    doc = DOC / "speed-accuracy.md"
    text = doc.read_text()
    for c in CASES:
        if c.name not in by_case:
            continue
        fam = [d for d in derivation if f", {c.family}:" in d]
        sec = case_section(c, by_case[c.name]) + ("\nPresets of this family: " + " ".join(fam) + "\n" if fam else "")
        head = f"## {c.title}\n"
        if head in text:
            start = text.index(head)
            nxt = text.find("\n## ", start + len(head))
            text = text[:start] + sec + ("\n" + text[nxt + 1:] if nxt >= 0 else "")
        else:
            text = text.rstrip("\n") + "\n\n" + sec
    doc.write_text(text)


def check(cases, variants, levels):
    """--check: the named cases, variants and levels exist, and the reference data, the scenarios and the presets
    load; runs nothing."""
    import tomllib
    names = {c.name for c in CASES}
    knobs = {v for family in KNOBS.values() for v in family}
    for kind, asked, known in (("case", cases, names), ("variant", variants, knobs), ("level", levels, LEVELS)):
        unknown = sorted(set(asked or ()) - set(known))
        if unknown:
            raise SystemExit(f"unknown {kind}(s) {', '.join(unknown)}; known: {' '.join(sorted(known))}")
    mm = np.loadtxt(REF / "dam_break_martin_moyce.csv", delimiter=",", skiprows=3)
    sze = np.loadtxt(REF / "sze31_cantilever_shear.csv", delimiter=",", skiprows=3)
    assert mm.shape[1] == 2 and np.isclose(sze[:, 0], 1.0).any()
    assert load_computation(ROOT / "tests" / "data" / "koshizuka_oka_mps.csv").shape[1] == 2
    for c in CASES:
        tomllib.loads((ROOT / "scenarios" / c.scenario).read_text())
    tomllib.loads(PRESETS.read_text())
    print(f"check: ok ({len(CASES)} cases, 3 reference files, the presets)")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--cases", default="", help="comma-separated subset of " + ", ".join(c.name for c in CASES))
    ap.add_argument("--variants", default="", help="comma-separated subset of the knob variants")
    ap.add_argument("--levels", default="", help="comma-separated subset of coarse, middle, fine")
    ap.add_argument("--rerun", action="store_true", help="ignore cached results")
    ap.add_argument("--report-only", action="store_true", help="rewrite the report from cached results")
    ap.add_argument("--cache", default="results.json", help="cache file under target/study (side-by-side studies)")
    ap.add_argument("--check", action="store_true", help="load the reference data and scenarios, run nothing")
    a = ap.parse_args()
    if a.check:
        return check(*(x.split(",") if x else None for x in (a.cases, a.variants, a.levels)))
    global CACHE
    CACHE = a.cache
    cache = {} if a.rerun else load_cache()
    want = set(a.cases.split(",")) if a.cases else None
    wantv = set(a.variants.split(",")) if a.variants else None
    levels = a.levels.split(",") if a.levels else LEVELS
    todo = [(c, lv, v) for c in CASES if want is None or c.name in want for lv in levels for v in KNOBS[c.family]
            if (wantv is None or v in wantv) and f"{c.name}|{lv}|{v}" not in cache]
    if not a.report_only and todo:
        # the most expensive first so the pool stays busy
        todo.sort(key=lambda t: -LEVELS.index(t[1]))
        print(f"{len(todo)} runs on {a.jobs} jobs", flush=True)
        with ThreadPoolExecutor(a.jobs) as pool:
            for r in pool.map(lambda t: run_one(*t), todo):
                cache[key(r)] = r
                save_cache(cache)
                print(f"{r['case']:12s} {r['level']:6s} {r['variant']:13s} {r['wall']:7.1f} s  "
                      f"{r['error'] if r['ok'] else 'FAILED'}  {r['detail'][:80]}", flush=True)
    report(load_cache(all_files=True))


if __name__ == "__main__":
    main()
