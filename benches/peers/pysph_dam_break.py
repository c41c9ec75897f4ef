#!/usr/bin/env python3
"""Side by side with PySPH (issue #6): the 2-D Martin & Moyce dam break of scenarios/dam_break_mm_2d.toml, run
by fissure and by PySPH's WCSPH scheme on the same particles, one code after the other on this machine.

Measures, for each run: particles, steps, wall time, particle-steps/s, peak memory (maximum resident set size,
from /usr/bin/time), and the surge front against Martin & Moyce (tests/data/dam_break_martin_moyce.csv, with
the error definition of benches/validation/fluids.py). Writes docs/peers.md (unless --no-doc) and target/peers/results.json.

Usage:  python3 benches/peers/pysph_dam_break.py [--resolution K] [--fissure PATH] [--venv DIR] [--no-openmp]
        K: spacing a/K (default 20: 20-30 s per run here); the scenario file's own resolution is a/40.
Needs:  h5py and numpy for the python3 that runs it; PySPH is installed into --venv (default
        target/peers/venv) with `pip install pysph` when missing (a source build, about 7 minutes).

The PySPH side runs in the venv's python as `pysph_dam_break.py --pysph-case ...` (the same file): it takes
fissure's initial particles (positions, masses, hydrostatic densities of frame 0), so the geometry is the same
particle for particle, and fissure's mean step (end time / fissure's step count) as its fixed step, so both
codes take the same number of steps.
"""
import argparse, json, os, re, shutil, subprocess, sys, time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
SCENARIO = ROOT / "scenarios" / "dam_break_mm_2d.toml"
REF = ROOT / "tests" / "data" / "dam_break_martin_moyce.csv"
MPS = ROOT / "tests" / "data" / "koshizuka_oka_mps.csv"
A = 0.05715            # column width a [m]; the column is a x 2a, the tank 15a long, 3a high, open at the top
G = 9.81
RHO0, C0, ALPHA, GAMMA, HDX, DELTA, COURANT = 1000.0, 20.0, 0.02, 7.0, 1.3, 0.1, 0.2
END_TIME, FRAME_DT, SERIES_DT = 0.5, 0.025, 0.0025
FRONT_BAND = 0.1 * A   # the front: furthest fluid particle within 0.1a of the floor (the scenario's probe)


# ---------------------------------------------------------------------------------------------------------------
# PySPH side (runs in the venv's python; imports nothing but numpy and pysph)
# ---------------------------------------------------------------------------------------------------------------
def pysph_case(argv):
    import numpy as np
    from pysph.base.kernels import CubicSpline
    from pysph.base.utils import get_particle_array_wcsph
    from pysph.solver.application import Application
    from pysph.sph.scheme import WCSPHScheme

    class MartinMoyce(Application):
        def add_user_options(self, group):
            group.add_argument("--geometry", required=True, help="npz of fissure's frame 0")
            group.add_argument("--step", type=float, required=True, help="fixed time step [s]")
            group.add_argument("--end", type=float, default=END_TIME)
            group.add_argument("--result", required=True, help="json written at the end")
            group.add_argument("--xsph", type=float, default=0.0,
                               help="XSPH epsilon (the scheme always adds XSPH, with 0.5; fissure has none)")

        def consume_user_options(self):
            self.geo = dict(np.load(self.options.geometry))
            self.dx = float(self.geo["dx"])
            self.h = HDX * self.dx
            self.step = self.options.step
            self.front = []
            self.next_series = 0.0

        def create_scheme(self):
            # cubic spline, Tait gamma = 7, c0, Monaghan alpha (beta = 0), delta-SPH diffusion delta = 0.1;
            # the tank is PySPH's WCSPH boundary (dynamic boundary particles: continuity and EOS, with the
            # Hughes-Graham correction, i.e. no tension on the walls); no tensile correction; XSPH off (--xsph).
            # With delta_sph the scheme's artificial viscosity is MomentumEquationDeltaSPH (fluid pairs).
            return WCSPHScheme(["fluid"], ["boundary"], dim=2, rho0=RHO0, c0=C0, h0=None, hdx=HDX, gy=-G,
                               alpha=ALPHA, beta=0.0, gamma=GAMMA, hg_correction=True, tensile_correction=False,
                               delta_sph=True, delta=DELTA)

        def configure_scheme(self):
            frame_steps = max(1, int(round(FRAME_DT / self.step)))
            self.scheme.configure(h0=self.h, hdx=HDX)
            self.scheme.configure_solver(kernel=CubicSpline(dim=2), dt=self.step, tf=self.options.end,
                                         adaptive_timestep=False, pfreq=frame_steps)

        def create_equations(self):
            from pysph.sph.basic_equations import XSPHCorrection
            eqs = self.scheme.get_equations()
            for group in eqs:
                for eq in group.equations:
                    if isinstance(eq, XSPHCorrection):
                        eq.eps = self.options.xsph
            return eqs

        def create_particles(self):
            g = self.geo
            fluid = get_particle_array_wcsph(name="fluid", x=g["fx"], y=g["fy"], m=g["fm"], rho=g["frho"],
                                             h=np.full(len(g["fx"]), self.h))
            wall = get_particle_array_wcsph(name="boundary", x=g["wx"], y=g["wy"], m=g["wm"],
                                            rho=np.full(len(g["wx"]), RHO0), h=np.full(len(g["wx"]), self.h))
            self.scheme.setup_properties([fluid, wall])
            return [fluid, wall]

        def _record(self, t):
            fl = self.particles[0]
            x, y = fl.get("x", only_real_particles=True), fl.get("y", only_real_particles=True)
            band = y <= FRONT_BAND
            self.front.append((t, float(x[band].max()) if band.any() else float("nan"), float(x.max())))

        def pre_step(self, solver):
            # the front at the series times (as fissure's probe, in memory, not from files)
            if solver.t >= self.next_series - 0.5 * self.step:
                self._record(solver.t)
                self.next_series += SERIES_DT

    app = MartinMoyce(fname="mm_pysph")
    t0 = time.time()
    app.run(argv)
    run_s = time.time() - t0
    app._record(app.solver.t)
    n = sum(pa.get_number_of_particles() for pa in app.particles)
    with open(app.options.result, "w") as f:
        json.dump(dict(steps=int(app.solver.count), t=float(app.solver.t), particles=n,
                       fluid=app.particles[0].get_number_of_particles(), run_s=run_s,
                       front=app.front, output_dir=app.output_dir), f)


# ---------------------------------------------------------------------------------------------------------------
# driver (the python3 that has h5py and numpy)
# ---------------------------------------------------------------------------------------------------------------
def timed(cmd, env=None, log=None, timeout=None):
    """Runs cmd; returns (wall seconds, peak RSS of the command in MiB). Raises on failure. The RSS comes from
    /usr/bin/time (%M) where it exists: wait4's ru_maxrss of a child forked from this python counts the
    python's own pages too (~40 MiB with h5py loaded)."""
    log = Path(log) if log else None
    rssfile = Path(str(log or "/tmp/peers") + ".rss")
    gnu_time = Path("/usr/bin/time")
    full = [str(gnu_time), "-f", "%M", "-o", str(rssfile)] + [str(c) for c in cmd] if gnu_time.exists() else cmd
    t0 = time.time()
    with open(log or os.devnull, "w") as out:
        p = subprocess.Popen(full, env=env, stdout=out, stderr=subprocess.STDOUT, start_new_session=True)
        while True:
            pid, status, ru = os.wait4(p.pid, os.WNOHANG)
            if pid:
                break
            if timeout and time.time() - t0 > timeout:
                os.killpg(p.pid, 15)
                os.wait4(p.pid, 0)
                raise TimeoutError(f"stopped after {timeout:.0f} s")
            time.sleep(0.05)
    wall = time.time() - t0
    code = os.waitstatus_to_exitcode(status)
    if code != 0:
        tail = log.read_text()[-3000:] if log else ""
        raise RuntimeError(f"{' '.join(map(str, cmd))} failed ({code})\n{tail}")
    rss_kib = int(rssfile.read_text().split()[-1]) if gnu_time.exists() else ru.ru_maxrss
    return wall, rss_kib / 1024.0


def ensure_fissure(path):
    path = Path(path)
    if not path.exists():
        if path != ROOT / "target" / "release" / "fissure":
            sys.exit(f"{path} not found")
        print("building fissure (cargo build --release)", flush=True)
        subprocess.run(["cargo", "build", "--release"], cwd=ROOT, check=True)
    return path


def ensure_pysph(venv):
    py = venv / "bin" / "python"
    probe = [str(py), "-c", "import pysph, pysph.solver.application, pysph.sph.scheme; print(pysph.__version__)"]
    if py.exists() and subprocess.run(probe, capture_output=True).returncode == 0:
        return py
    print(f"installing PySPH into {venv} (pip install pysph: a source build, ~5 min)", flush=True)
    if not py.exists():
        subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
    log = venv.parent / "pip_install.log"
    with open(log, "w") as out:
        steps = [[str(py), "-m", "pip", "install", "--upgrade", "pip", "setuptools", "wheel"],
                 [str(py), "-m", "pip", "install", "pysph"]]
        for cmd in steps:
            if subprocess.run(cmd, stdout=out, stderr=subprocess.STDOUT).returncode != 0:
                sys.exit(f"PySPH could not be installed ({' '.join(cmd)}); pip's output is in {log}:\n"
                         + log.read_text()[-4000:])
    if subprocess.run(probe, capture_output=True).returncode != 0:
        sys.exit(f"PySPH installed into {venv} but does not import:\n"
                 + subprocess.run(probe, capture_output=True, text=True).stderr[-3000:])
    return py


def front_stats(t, x, dx):
    """fluids.py's Martin & Moyce statistics of a front x(t) [m] (furthest particle in the floor band)."""
    import numpy as np
    sys.path.insert(0, str(ROOT / "benches" / "validation"))
    from dam_break_front import front_against, front_against_computation, load_computation
    ref = np.loadtxt(REF, delimiter=",", skiprows=3)
    T, Z, upto, keep, e, shift, ea = front_against(ref, t, x, dx, A, 15.0)   # up to the far wall
    # Koshizuka & Oka's MPS solution of the same dimensionless problem (ideal release), up to 4 widths
    _, em = front_against_computation(load_computation(MPS), T[:upto], Z[:upto])
    return dict(max=float(np.abs(e).max()), mean=float(e.mean()), shift=float(shift),
                aligned_max=float(np.abs(ea).max()), aligned_mean=float(ea.mean()), points=int(keep.sum()),
                mps_max=float(np.abs(em).max()), mps_mean=float(em.mean()),
                T=T[:upto].tolist(), Z=Z[:upto].tolist())


def best_of(repeat, fn):
    """Runs fn() `repeat` times; returns the result with the least wall time (the machine is shared)."""
    return min((fn() for _ in range(max(1, repeat))), key=lambda r: r[0])


def run_fissure(exe, toml, out, threads, dx, repeat=1):
    import h5py
    h5 = out / f"fissure_{threads}t.h5"

    def once():
        wall, rss = timed([str(exe), "run", str(toml), "-o", str(h5), "-q", "--threads", str(threads)],
                          log=out / f"fissure_{threads}t.log")
        with h5py.File(h5) as f:
            return wall, rss, float(f.attrs["wall_time_s"])

    wall, rss, loop = best_of(repeat, once)
    with h5py.File(h5) as f:
        steps = int(f.attrs["steps"])
        fr = f["frames"]["000000"]
        n = sum(fr[b]["position"].shape[0] for b in fr)
        nf = fr["water"]["position"].shape[0]
        s = f["series"]["front"][:]
    r = dict(code="fissure", threads=threads, particles=n, fluid=nf, steps=steps, wall=wall, loop=loop, rss=rss,
             rate=n * steps / wall, loop_rate=n * steps / loop, front=front_stats(s[:, 0], s[:, 1], dx), h5=str(h5))
    print(f"fissure {threads} thread(s): {n} particles, {steps} steps, {wall:.1f} s "
          f"({r['rate']:.3g} particle-steps/s), {rss:.0f} MiB", flush=True)
    return r


def export_geometry(h5, path, dx):
    import h5py, numpy as np
    with h5py.File(h5) as f:
        w, t = f["frames"]["000000"]["water"], f["frames"]["000000"]["tank"]
        np.savez(path, dx=dx, fx=w["position"][:, 0], fy=w["position"][:, 1], fm=w["mass"][:], frho=w["density"][:],
                 wx=t["position"][:, 0], wy=t["position"][:, 1], wm=t["mass"][:])


def run_pysph(py, geo, out, step, threads, dx, end=END_TIME, tag=None, repeat=1, timeout=None):
    """One PySPH run (serial, or OpenMP on `threads`); the first run of a configuration compiles its
    generated code, so a short untimed run with the same equations goes first."""
    tag = tag or (f"pysph_omp{threads}" if threads > 1 else "pysph_serial")
    env = dict(os.environ, OMP_NUM_THREADS=str(threads))
    base = [str(py), str(Path(__file__).resolve()), "--pysph-case", "--geometry", str(geo), "--step", repr(step)]
    if threads > 1:
        base.append("--openmp")
    warm = out / f"{tag}_warmup"
    timed(base + ["--end", repr(20 * step), "--result", str(out / f"{tag}_warmup.json"), "-d", str(warm),
                  "--disable-output"], env=env, log=out / f"{tag}_warmup.log")
    res = out / f"{tag}.json"

    def once():
        wall, rss = timed(base + ["--end", repr(end), "--result", str(res), "-d", str(out / tag)], env=env,
                          log=out / f"{tag}.log", timeout=timeout)
        return wall, rss, json.loads(res.read_text())

    wall, rss, j = best_of(repeat, once)
    fr = [row for row in j["front"] if row[1] == row[1]]
    r = dict(code="PySPH", threads=threads, particles=j["particles"], fluid=j["fluid"], steps=j["steps"], wall=wall,
             loop=j["run_s"], rss=rss, rate=j["particles"] * j["steps"] / wall,
             loop_rate=j["particles"] * j["steps"] / j["run_s"],
             front=front_stats([row[0] for row in fr], [row[1] for row in fr], dx), log=str(out / f"{tag}.log"))
    # cross-check the in-memory front against PySPH's own output files (written every FRAME_DT)
    r["files_front_check"] = files_front_check(py, out / tag, fr)
    print(f"PySPH {'serial' if threads == 1 else f'OpenMP {threads} threads'}: {r['particles']} particles, "
          f"{r['steps']} steps, {wall:.1f} s ({r['rate']:.3g} particle-steps/s), {rss:.0f} MiB", flush=True)
    return r


def files_front_check(py, outdir, fr):
    """Largest difference between the front read from PySPH's output files and the in-memory one (same time)."""
    code = ("import sys, json, glob\nfrom pysph.solver.utils import load, get_files\n"
            f"B = {FRONT_BAND!r}\nres = []\n"
            "for fn in get_files(sys.argv[1]):\n"
            "    d = load(fn); pa = d['arrays']['fluid']; t = d['solver_data']['t']\n"
            "    m = pa.y <= B\n"
            "    res.append((t, float(pa.x[m].max()) if m.any() else None))\n"
            "print(json.dumps(res))\n")
    try:
        out = subprocess.run([str(py), "-c", code, str(outdir)], capture_output=True, text=True, check=True).stdout
        files = json.loads(out)
    except Exception as e:   # a check only
        return f"not read ({e})"
    import numpy as np
    t = np.array([row[0] for row in fr]); x = np.array([row[1] for row in fr])
    diffs = [abs(xf - x[np.argmin(abs(t - tf))]) for tf, xf in files if xf is not None and abs(t - tf).min() < 1e-6]
    # (the front is kept at the step nearest each series time; a file written one step off is not compared)
    return dict(files=len(files), matched=len(diffs), max_diff=float(max(diffs)) if diffs else None)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--resolution", type=int, default=20, help="spacing a/K (default 20)")
    ap.add_argument("--fissure", default=str(ROOT / "target" / "release" / "fissure"),
                    help="fissure binary (default target/release/fissure, built if missing)")
    ap.add_argument("--venv", default=str(ROOT / "target" / "peers" / "venv"),
                    help="virtual environment holding PySPH (default target/peers/venv; made if missing)")
    ap.add_argument("--threads", type=int, default=2, help="the multi-threaded runs' thread count (default 2)")
    ap.add_argument("--no-openmp", action="store_true", help="skip PySPH with OpenMP")
    ap.add_argument("--repeat", type=int, default=1, help="time each run N times, keep the fastest (default 1)")
    ap.add_argument("--no-doc", action="store_true", help="do not rewrite docs/peers.md")
    ap.add_argument("--doc-only", action="store_true",
                    help="rewrite docs/peers.md's section of this resolution from target/peers/aK/results.json")
    ap.add_argument("--check", action="store_true",
                    help="load the reference data and the scenario, build nothing, install nothing, run nothing")
    args = ap.parse_args()
    if args.check:
        import numpy as np
        sys.path.insert(0, str(ROOT / "benches" / "validation"))
        from dam_break_front import load_computation
        ref, mps = np.loadtxt(REF, delimiter=",", skiprows=3), load_computation(MPS)
        assert ref.shape[1] == 2 and mps.shape[1] == 2
        count = len(re.findall(r"^spacing = [0-9.eE+-]+", SCENARIO.read_text(), flags=re.M))
        assert count == 2, f"{SCENARIO}: {count} spacings, not the two this script sets"
        print("check: ok (2 reference files, the scenario)")
        return
    if args.doc_only:
        info = json.loads((ROOT / "target" / "peers" / f"a{args.resolution}" / "results.json").read_text())
        print(results_table(info))
        write_doc(info)
        return
    try:
        import h5py, numpy  # noqa: F401
    except ImportError as e:
        sys.exit(f"{e}: the driver needs h5py and numpy (pip install h5py numpy)")

    exe = ensure_fissure(args.fissure)
    py = ensure_pysph(Path(args.venv).resolve())
    k = args.resolution
    dx = A / k
    out = ROOT / "target" / "peers" / f"a{k}"
    if out.exists():
        shutil.rmtree(out)
    out.mkdir(parents=True)
    text = SCENARIO.read_text()
    text, count = re.subn(r"^spacing = [0-9.eE+-]+", f"spacing = {dx!r}", text, flags=re.M)
    assert count == 2, "the scenario's two spacings"
    toml = out / "dam_break_mm_2d.toml"
    toml.write_text(text)

    rep = args.repeat
    runs = [run_fissure(exe, toml, out, 1, dx, rep)]
    export_geometry(runs[0]["h5"], out / "geometry.npz", dx)
    step = END_TIME / runs[0]["steps"]          # fissure's mean step: both codes take the same number of steps
    runs.append(run_pysph(py, out / "geometry.npz", out, step, 1, dx, repeat=rep))
    if args.threads > 1:
        runs.append(run_fissure(exe, toml, out, args.threads, dx, rep))
        if not args.no_openmp:
            try:
                # OpenMP threads spin at barriers: on a loaded machine a run can take many times the serial one
                limit = max(60.0, 3 * runs[1]["wall"])
                runs.append(run_pysph(py, out / "geometry.npz", out, step, args.threads, dx, repeat=rep,
                                      timeout=limit))
            except (RuntimeError, TimeoutError) as e:
                why = (f"did not finish within 3x the serial wall time ({e})" if isinstance(e, TimeoutError)
                       else str(e).splitlines()[0][-200:])
                print(f"PySPH with OpenMP: {why}", flush=True)
                runs.append(dict(code="PySPH (OpenMP)", threads=args.threads, failed=why))
    info = dict(resolution=k, dx=dx, step=step, h=HDX * dx, fissure=str(exe), fissure_version=fissure_version(exe),
                pysph_version=subprocess.run([str(py), "-c", "import pysph; print(pysph.__version__)"],
                                             capture_output=True, text=True).stdout.strip(),
                cpu=cpu_name(), repeat=rep, threads=args.threads, date=time.strftime("%Y-%m-%d"), runs=runs)
    (out / "results.json").write_text(json.dumps(info, indent=1))
    (ROOT / "target" / "peers" / "results.json").write_text(json.dumps(info, indent=1))
    print(results_table(info))
    if not args.no_doc:
        write_doc(info)


def fissure_version(exe):
    return subprocess.run([str(exe), "--version"], capture_output=True, text=True).stdout.strip()


def cpu_name():
    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return "unknown"


def results_table(info):
    lines = ["| code | threads | particles (fluid) | steps | wall time [s] (loop) | particle-steps/s | peak RSS [MiB] | "
             "front error: max, mean | aligned: ΔT, max, mean | against the MPS computation: max, mean |",
             "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for r in info["runs"]:
        if "failed" in r:
            lines.append(f"| {r['code']} | {r['threads']} | failed: {r['failed']} | | | | | | | |")
            continue
        f = r["front"]
        lines.append(f"| {r['code']} | {r['threads']} | {r['particles']} ({r['fluid']}) | {r['steps']} | "
                     f"{r['wall']:.1f} ({r['loop']:.1f}) | {r['rate']:.3g} | {r['rss']:.0f} | "
                     f"{100 * f['max']:.1f} %, {100 * f['mean']:+.1f} % | "
                     f"{f['shift']:+.2f}, {100 * f['aligned_max']:.1f} %, {100 * f['aligned_mean']:+.1f} % | "
                     + (f"{100 * f['mps_max']:.1f} %, {100 * f['mps_mean']:+.1f} % |" if "mps_max" in f else "|"))
    return "\n".join(lines)


def ratios(info):
    by = {(r["code"], r["threads"]): r for r in info["runs"] if "failed" not in r}
    out = {}
    for t in sorted({r["threads"] for r in info["runs"]}):
        if ("fissure", t) in by and ("PySPH", t) in by:
            out[t] = by[("fissure", t)]["rate"] / by[("PySPH", t)]["rate"]
    return out


def write_doc(info):
    """docs/peers.md: the measured tables; the prose around them is in the template below."""
    doc = ROOT / "docs" / "peers.md"
    k = info["resolution"]
    marker_a, marker_b = f"<!-- results a/{k}: begin -->", f"<!-- results a/{k}: end -->"
    rs = ratios(info)
    body = (f"{marker_a}\n**a/{k}.** Generated by `python3 benches/peers/pysph_dam_break.py --resolution {k}"
            f"{' --threads ' + str(info.get('threads', 2)) if info.get('threads', 2) != 2 else ''}"
            f"{' --repeat ' + str(info.get('repeat', 1)) if info.get('repeat', 1) > 1 else ''}` "
            f"on {info.get('date', 'an earlier day')}. "
            f"Resolution a/{k} (Δx = {info['dx']:.6g} m, h = {info['h']:.6g} m), fixed "
            f"PySPH step {info['step']:.4g} s (fissure's mean step); {info['fissure_version']}, PySPH "
            f"{info['pysph_version']}; {info['cpu']}.\n\n{results_table(info)}\n\n"
            + "Ratio of particle-steps/s, fissure / PySPH: "
            + ", ".join(f"{t} thread(s): {v:.2f}×" for t, v in rs.items()) + f"\n{marker_b}")
    if doc.exists() and marker_a in doc.read_text():
        text = doc.read_text()
        text = text[:text.index(marker_a)] + body + text[text.index(marker_b) + len(marker_b):]
    else:
        text = (doc.read_text() if doc.exists() else "# Side by side with PySPH\n") + f"\n{body}\n"
    doc.write_text(text)
    print(f"wrote {doc}")


if __name__ == "__main__":
    if "--pysph-case" in sys.argv:
        argv = [a for a in sys.argv[1:] if a != "--pysph-case"]
        sys.argv = [sys.argv[0]] + argv
        pysph_case(argv)
    else:
        main()
