//! Solid verification cases in the suite (coarse, fast versions of `docs/validation/solid.md`): the
//! longitudinal wave speed and the first axial frequency of a bar, a cantilever against Timoshenko's beam at
//! three resolutions, the undamped energy balance, a spinning block (large rotation), a body from a point file,
//! and results independent of the thread count.

mod common;

use common::*;
use fissure::scene::Scene;
use sph_core::Vec3;
use sph_shell::solid::SolidData;

/// Young's modulus, density and bar speed √(E/ρ) of the bar cases (steel-like, ν = 0: no Poisson effect,
/// so the dilatational speed is the bar speed).
const E: f64 = 2e11;
const RHO: f64 = 8000.0;
const C: f64 = 5000.0;

/// A solid box from x = `x0` to `x1`, `w` wide (and deep in 3-D) at spacing `dx`, of density `rho` and Young's
/// modulus `e` with ν = 0, no viscosity, courant 0.9, with `extra` TOML after its `[body.solid]` table.
#[allow(clippy::too_many_arguments)]
fn solid_box(
    dim: usize,
    rho: f64,
    e: f64,
    (x0, x1): (f64, f64),
    w: f64,
    dx: f64,
    end_time: f64,
    extra: &str,
) -> String {
    let (min, max) = if dim == 2 {
        (format!("[{x0}, 0.0]"), format!("[{x1}, {w}]"))
    } else {
        (format!("[{x0}, 0.0, 0.0]"), format!("[{x1}, {w}, {w}]"))
    };
    format!(
        r#"
[simulation]
dimension = {dim}
end_time = {end_time}
output_interval = {end_time}
courant = 0.9

[[material]]
name = "m"
density = {rho}
young = {e}
poisson = 0.0

[[body]]
name = "bar"
kind = "solid"
material = "m"
spacing = {dx}
shape = {{ type = "box", min = {min}, max = {max} }}
[body.solid]
alpha = 0.0
{extra}
"#
    )
}

/// A steel-like bar (E, RHO) along x from `x0` to `x1`, `across` particles of spacing `dx` across.
fn bar(dim: usize, x0: f64, x1: f64, dx: f64, across: usize, end_time: f64, extra: &str) -> String {
    solid_box(dim, RHO, E, (x0, x1), across as f64 * dx, dx, end_time, extra)
}

/// The indices of the particles whose initial x is within `tol` of `x`.
fn column(s: &Scene, x: f64, tol: f64) -> Vec<usize> {
    let p = &s.world.bodies[0].get::<SolidData>().unwrap().initial_position;
    (0..p.len()).filter(|&i| (p[i].x - x).abs() < tol).collect()
}

/// The first time the mean of `f` over `idx` reaches `level` (linear interpolation between steps), stepping
/// the scene to `until`.
fn crossing(s: &mut Scene, idx: &[usize], level: f64, until: f64, f: impl Fn(&Scene, usize) -> f64) -> f64 {
    let mean = |s: &Scene| idx.iter().map(|&i| f(s, i)).sum::<f64>() / idx.len() as f64;
    let (mut t0, mut v0) = (s.time(), mean(s));
    while s.time() < until {
        s.step_until(until).unwrap();
        let (t1, v1) = (s.time(), mean(s));
        if v1 >= level && v0 < level {
            return t0 + (level - v0) / (v1 - v0) * (t1 - t0);
        }
        (t0, v0) = (t1, v1);
    }
    panic!("level {level} not reached by t = {until}");
}

/// The speed of a smooth compression front in a bar of spacing `dx` (2-D: 4 particles across, 3-D: 3 × 3) at
/// Courant factor `courant`: a total force on the free left end raised smoothly over 40 µs (c × 40 µs = 0.2 m);
/// behind the front the particles move at v = F/(ρ c A), and the front's mid-level passes two sensors 0.4 m
/// apart 0.4/c apart.
fn front_speed(dim: usize, dx: f64, courant: f64) -> f64 {
    let (across, pressure) = (if dim == 2 { 4 } else { 3 }, 1e6);
    let area = (across as f64 * dx).powi(dim as i32 - 1);
    let f = pressure * area;
    let (lo, hi, value) = if dim == 2 {
        ("[-1.0, -1.0]", "[0.01, 1.0]", format!("[{f}, 0.0]"))
    } else {
        ("[-1.0, -1.0, -1.0]", "[0.01, 1.0, 1.0]", format!("[{f}, 0.0, 0.0]"))
    };
    let load = format!(
        "[[load]]\nbody = \"bar\"\nkind = \"force\"\nvalue = {value}\nregion = {{ min = {lo}, max = {hi} }}\nramp = \"smooth\"\nramp_time = 4e-5"
    );
    let end = 2.2e-4;
    let mut s =
        scene(&bar(dim, 0.0, 1.0, dx, across, end, &load).replace("courant = 0.9", &format!("courant = {courant}")));
    let vx = |s: &Scene, i: usize| s.world.bodies[0].particles.velocity[i].x;
    let half = 0.5 * pressure / (RHO * C);
    let (a, b) = (column(&s, 0.3 + 0.5 * dx, 1e-6), column(&s, 0.7 + 0.5 * dx, 1e-6));
    let t1 = crossing(&mut s, &a, half, end, vx);
    let t2 = crossing(&mut s, &b, half, end, vx);
    0.4 / (t2 - t1)
}

#[test]
fn a_front_travels_at_the_bar_speed() {
    for dim in [2, 3] {
        let c = front_speed(dim, 0.01, 0.9);
        println!(
            "{dim}-D bar, Δx = 0.01 m: front speed {c:.1} m/s, √(E/ρ) = {C} m/s, error {:+.3} %",
            (c / C - 1.0) * 100.0
        );
        assert!((c / C - 1.0).abs() < 0.01, "{dim}-D: front speed {c} vs {C}");
    }
}

/// The times at which the mean of `f` over `idx` changes sign (linear interpolation between steps), stepping
/// the scene to `until`.
fn sign_changes(s: &mut Scene, idx: &[usize], until: f64, f: impl Fn(&Scene, usize) -> f64) -> Vec<f64> {
    let mean = |s: &Scene| idx.iter().map(|&i| f(s, i)).sum::<f64>() / idx.len() as f64;
    let (mut t0, mut v0) = (s.time(), mean(s));
    let mut out = Vec::new();
    while s.time() < until {
        s.step_until(until).unwrap();
        let (t1, v1) = (s.time(), mean(s));
        if v0 != 0.0 && v0 * v1 <= 0.0 {
            out.push(t0 + v0 / (v0 - v1) * (t1 - t0));
        }
        (t0, v0) = (t1, v1);
    }
    out
}

/// The first axial frequency of a fixed–free bar of length 1 m in 2-D (4 particles across) at spacing `dx`:
/// two columns behind x = 0 held, the bar started in its first mode's shape, v = v₀ sin(πX/2L); the period
/// from the tip velocity's sign changes over three periods.
fn axial_frequency(dx: f64, alpha: f64) -> f64 {
    let hold = "[[body.boundary]]\nregion = { min = [-1.0, -1.0], max = [0.0, 1.0] }\nfix = [\"all\"]";
    let text = bar(2, -2.0 * dx, 1.0, dx, 4, 2.6e-3, hold).replace("alpha = 0.0", &format!("alpha = {alpha}"));
    let mut s = scene(&text);
    let b = &mut s.world.bodies[0].particles;
    for (v, x) in b.velocity.iter_mut().zip(&b.position) {
        v.x = if x.x > 0.0 { (std::f64::consts::FRAC_PI_2 * x.x).sin() } else { 0.0 };
    }
    let tip = column(&s, 1.0 - 0.5 * dx, 1e-6);
    let vx = |s: &Scene, i: usize| s.world.bodies[0].particles.velocity[i].x;
    let t = sign_changes(&mut s, &tip, 2.6e-3, vx);
    assert!(t.len() >= 6, "{} sign changes", t.len());
    let half_periods = (t.len() - 1) as f64;
    half_periods / (2.0 * (t[t.len() - 1] - t[0]))
}

#[test]
fn the_first_axial_frequency_of_a_fixed_free_bar_is_c_over_4l() {
    let exact = C / 4.0;
    let f = axial_frequency(0.01, 0.0);
    println!(
        "fixed–free bar, L = 1 m, Δx = 0.01 m: f₁ = {f:.2} Hz, c/4L = {exact} Hz, error {:+.3} %",
        (f / exact - 1.0) * 100.0
    );
    assert!((f / exact - 1.0).abs() < 0.01, "f₁ = {f} vs {exact}");
}

/// A 2-D (plane strain, ν = 0) cantilever of length `l` (m) and depth H = 0.2 m at `n` particles across the
/// depth, with `extra` keys in its `[body.solid]`: three columns behind x = 0 held, a total force P = 1 N (per
/// metre of width) down on the tip column, raised smoothly over 0.2 l² s, settled by mass-proportional damping
/// c = 1.6 ω₁ (ω₁ of Euler–Bernoulli: below critical for the first mode, every mode decays about as
/// e^(−0.8 ω₁ t), e^(−10) by the end, 0.8 l² s). Returns the tip deflection (the mean of the tip column) and
/// Timoshenko's P L³/(3EI) + P L/(κGA), κ = 5/6.
fn cantilever(n: usize, l: f64, extra: &str) -> (f64, f64) {
    let (h, e, rho, p) = (0.2, 1e7, 1000.0, 1.0);
    let dx = h / n as f64;
    let i = h * h * h / 12.0;
    let omega1 = 1.875f64.powi(2) * (e * i / (rho * h)).sqrt() / (l * l);
    let (ramp, end) = (0.2 * l * l, 0.8 * l * l);
    let supports = format!(
        r#"{extra}
[[body.boundary]]
region = {{ min = [-1.0, -1.0], max = [0.0, 1.0] }}
fix = ["all"]

[[load]]
body = "bar"
kind = "force"
value = [0.0, {down}]
region = {{ min = [{tip}, -1.0], max = [{far}, 1.0] }}
ramp = "smooth"
ramp_time = {ramp}

[[damping]]
body = "bar"
coefficient = {c}
"#,
        down = -p,
        tip = l - dx,
        far = l + 1.0,
        c = 1.6 * omega1,
    );
    let text = solid_box(2, rho, e, (-3.0 * dx, l), h, dx, end, &supports);
    let mut s = scene(&text);
    while s.time() < end {
        s.step_until(end).unwrap();
    }
    let tip = column(&s, l - 0.5 * dx, 1e-9);
    let d = s.world.bodies[0].get::<SolidData>().unwrap();
    let w = -tip.iter().map(|&k| d.displacement[k].y).sum::<f64>() / tip.len() as f64;
    let g = e / 2.0;
    (w, p * l * l * l / (3.0 * e * i) + p * l / (5.0 / 6.0 * g * h))
}

#[test]
fn a_cantilever_converges_to_timoshenko_beam_theory() {
    // too flexible at coarse resolution (the one-sided linear fits at the free faces see a smaller bending
    // strain: docs/theory/solid.md §4), converging at about second order
    let mut errors = Vec::new();
    for n in [4, 8, 16] {
        let (w, exact) = cantilever(n, 1.0, "");
        let err = w / exact - 1.0;
        println!(
            "cantilever L/H = 5, {n} particles across: tip {w:.5e} m, Timoshenko {exact:.5e} m, error {:+.2} %",
            err * 100.0
        );
        errors.push(err);
    }
    assert!(errors.windows(2).all(|e| e[1] > 0.0 && e[1] < e[0] / 3.0), "errors {errors:?} do not converge");
    assert!(errors[2] < 0.02, "16 across: {:+.2} %", errors[2] * 100.0);
}

#[test]
fn undamped_free_vibration_conserves_energy() {
    // the cantilever at 8 across, no load, no damping, no viscosity, started with v_y = v₀ (x/L)²: many modes
    // ring for three periods of the first; the balance error stays within a small band and does not drift
    let clamp = "[[body.boundary]]\nregion = { min = [-1.0, -1.0], max = [0.0, 1.0] }\nfix = [\"all\"]";
    let text = solid_box(2, 1000.0, 1e7, (-0.075, 1.0), 0.2, 0.025, 0.9, clamp);
    let mut s = scene(&text);
    let b = &mut s.world.bodies[0].particles;
    for (v, x) in b.velocity.iter_mut().zip(&b.position) {
        v.y = if x.x > 0.0 { 0.01 * x.x * x.x } else { 0.0 };
    }
    s.init().unwrap();
    let e0 = s.energies();
    let scale = e0.kinetic;
    let (mut first, mut second, mut peak_strain) = (0.0f64, 0.0f64, 0.0f64);
    while s.time() < 0.9 {
        s.step_until(0.9).unwrap();
        let e = s.energies();
        let err = (e.balance() - e0.balance()).abs() / scale;
        if s.time() < 0.45 {
            first = first.max(err)
        } else {
            second = second.max(err)
        }
        peak_strain = peak_strain.max(e.internal / scale);
    }
    println!("undamped cantilever, 3 periods: balance error ≤ {first:.2e} (first half), {second:.2e} (second half) of the initial energy; peak strain energy {peak_strain:.2} of it");
    assert!(peak_strain > 0.5, "the energy goes back and forth between kinetic and strain ({peak_strain})");
    assert!(first.max(second) < 1e-3, "balance error {first:e}, {second:e}");
    assert!(second < 2.0 * first + 1e-6, "the error drifts: {first:e} then {second:e}");
}

#[test]
fn one_and_two_threads_give_identical_results() {
    // 3-D, 6 336 particles (50 688 stress points): several blocks per reduction
    let dir = tempfile::tempdir().unwrap();
    let text = bar(
        3,
        0.0,
        0.44,
        0.01,
        12,
        2e-5,
        "[[body.initial]]\nregion = { min = [0.2, -1.0, -1.0], max = [0.3, 1.0, 1.0] }\nvelocity = [1.0, 0.5, -0.2]",
    )
    .replace("alpha = 0.0", "alpha = 0.2\nbeta = 0.5");
    let mut results = Vec::new();
    for threads in [1, 2] {
        let mut s = scene(&text);
        run(&mut s, dir.path(), &format!("t{threads}"), Some(threads));
        let pos: Vec<[f64; 3]> = s.world.bodies[0].particles.position.iter().map(|p| [p.x, p.y, p.z]).collect();
        let energy = read_series(&dir.path().join(format!("t{threads}.h5")), "energy");
        results.push((pos, energy));
    }
    assert_eq!(results[0].0.len(), 6336);
    assert!(results[0].0 == results[1].0, "positions differ between 1 and 2 threads");
    let bits = |e: &Vec<Vec<f64>>| e.iter().flatten().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&results[0].1), bits(&results[1].1), "energy series differ between 1 and 2 threads");
}

/// The study behind docs/validation/solid.md: the front speed at three spacings and two Courant factors, the
/// axial frequency at three spacings, and the cantilever at four resolutions, two slendernesses and several
/// smoothing ratios.
#[test]
#[ignore = "study: cargo test --release --test solid study -- --ignored --nocapture"]
fn study() {
    for dim in [2, 3] {
        for courant in [0.9, 0.5] {
            for dx in [0.02, 0.01, 0.005] {
                let c = front_speed(dim, dx, courant);
                println!("| front | {dim}-D | {courant} | {dx} | {c:.1} m/s | {:+.3} % |", (c / C - 1.0) * 100.0);
            }
        }
    }
    for dx in [0.02, 0.01, 0.005] {
        let f = axial_frequency(dx, 0.0);
        let shifted = C / (4.0 * (1.0 + 0.5 * dx));
        println!(
            "| frequency | Δx = {dx} | {f:.2} Hz | {:+.3} % vs c/4L | {:+.3} % vs c/4(L + Δx/2) |",
            (f / (C / 4.0) - 1.0) * 100.0,
            (f / shifted - 1.0) * 100.0
        );
    }
    let f = axial_frequency(0.01, 0.1);
    println!("| frequency, α = 0.1 | Δx = 0.01 | {f:.2} Hz | {:+.3} % vs c/4L |", (f / (C / 4.0) - 1.0) * 100.0);
    for (l, ns) in [(1.0, &[4usize, 8, 16, 32][..]), (2.0, &[4, 8, 16][..])] {
        for &n in ns {
            let (w, exact) = cantilever(n, l, "");
            println!(
                "| cantilever | L/H = {} | {n} | {w:.5e} | {exact:.5e} | {:+.2} % |",
                l / 0.2,
                (w / exact - 1.0) * 100.0
            );
        }
    }
    for extra in ["smoothing_ratio = 0.7", "smoothing_ratio = 1.0", "stress_points = false"] {
        for n in [4, 8, 16] {
            let (w, exact) = cantilever(n, 1.0, extra);
            println!(
                "| cantilever, {extra} | L/H = 5 | {n} | {w:.5e} | {exact:.5e} | {:+.2} % |",
                (w / exact - 1.0) * 100.0
            );
        }
    }
}

#[test]
fn a_solid_from_a_point_file_is_the_solid_of_its_points() {
    // the particles of a 2-D box written to a file: the same body, the same motion, bit for bit
    let dir = tempfile::tempdir().unwrap();
    let extra = "[[body.initial]]\nregion = { min = [0.0, -1.0], max = [0.05, 1.0] }\nvelocity = [1.0, 0.3]";
    let boxed = bar(2, 0.0, 0.2, 0.01, 4, 2e-5, extra);
    let mut a = scene(&boxed);
    let points: String = a.world.bodies[0].particles.position.iter().map(|p| format!("{} {}\n", p.x, p.y)).collect();
    std::fs::write(dir.path().join("bar.xy"), format!("# x y\n{points}")).unwrap();
    let filed = boxed.replace(
        "shape = { type = \"box\", min = [0, 0.0], max = [0.2, 0.04] }",
        "shape = { type = \"file\", path = \"bar.xy\" }",
    );
    assert_ne!(filed, boxed, "test setup: the shape line");
    let mut b = fissure::scenario::load_str(&filed, &dir.path().join("bar.toml")).unwrap_or_else(|e| panic!("{e}"));
    for s in [&mut a, &mut b] {
        while s.time() < 2e-5 {
            s.step_until(2e-5).unwrap();
        }
    }
    assert!(a.world.bodies[0].particles.position == b.world.bodies[0].particles.position);
    assert_eq!(a.energies().internal.to_bits(), b.energies().internal.to_bits());
}

#[test]
fn a_spinning_block_turns_rigidly_without_strain_or_dissipation() {
    // a free 2-D steel square spun at 100 rad/s about its centre, viscosity on (α = 0.1): the Green–Lagrange
    // strain and its rate see no rotation, so after 3 rad only the centrifugal stretch (ρω²R²/E ≈ 2e-6) is
    // strained and damped; a viscosity on sym(Ḟ) would have taken about 20 % of the kinetic energy. Angular
    // momentum is kept to round-off
    let text = bar(2, 0.0, 0.1, 0.01, 10, 0.03, "").replace("alpha = 0.0", "alpha = 0.1");
    let mut s = scene(&text);
    let (omega, centre) = (100.0, Vec3::new(0.05, 0.05, 0.0));
    let p = &mut s.world.bodies[0].particles;
    for (v, x) in p.velocity.iter_mut().zip(&p.position) {
        let r = x - centre;
        *v = Vec3::new(-omega * r.y, omega * r.x, 0.0);
    }
    let spin = |s: &Scene| {
        let p = &s.world.bodies[0].particles;
        (0..p.len()).map(|i| p.mass[i] * (p.position[i] - centre).cross(&p.velocity[i]).z).sum::<f64>()
    };
    s.init().unwrap();
    let (l0, k0) = (spin(&s), s.energies().kinetic);
    while s.time() < 0.03 {
        s.step_until(0.03).unwrap();
    }
    let e = s.energies();
    let angle = omega * 0.03;
    let rot = nalgebra::Rotation3::from_axis_angle(&Vec3::z_axis(), angle);
    let d = s.world.bodies[0].get::<SolidData>().unwrap();
    let off = (0..d.initial_position.len())
        .map(|i| (s.world.bodies[0].particles.position[i] - (centre + rot * (d.initial_position[i] - centre))).norm())
        .fold(0.0, f64::max);
    println!(
        "spinning block, 3 rad: |ΔL|/L = {:.1e}, strain energy {:.1e} and dissipation {:.1e} of the kinetic energy, \
         largest offset from the rigid rotation {off:.1e} m",
        (spin(&s) / l0 - 1.0).abs(),
        e.internal / k0,
        e.dissipated / k0
    );
    assert!((spin(&s) / l0 - 1.0).abs() < 1e-10);
    assert!(e.internal < 1e-5 * k0 && e.dissipated < 1e-5 * k0, "{e:?}");
    assert!(off < 1e-3 * 0.01, "offset {off} m from the rigid rotation");
}
