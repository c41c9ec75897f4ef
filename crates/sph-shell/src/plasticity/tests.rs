//! Unit tests of the elastoplastic laws against closed-form values (figures quoted in
//! `docs/theory/shell.md`, "Plasticity"; run with `--nocapture` to see the measured tables).

use super::common::lobatto;
use super::{Ilyushin, Layered};
use crate::constitutive::{LinearElastic, PointHistory, PointInput, Response, ShellLaw, Strains};
use crate::material::{CowperSymonds, PlasticModel, Plasticity, ShellMaterial, ShellParams};
use nalgebra::{Matrix2, Vector2};

const YOUNG: f64 = 200e9;
const NU: f64 = 0.3;
const H0: f64 = 0.01;
const SY: f64 = 200e6;
/// Uniaxial yield strain σy/E.
const EY: f64 = SY / YOUNG;

fn elastic() -> LinearElastic {
    let material = ShellMaterial { density: 7800.0, young: YOUNG, poisson: NU, shear_factor: 5.0 / 6.0 };
    LinearElastic::new(&ShellParams::new(material, H0), 0.01)
}

fn plasticity(hardening: f64, rate: Option<CowperSymonds>) -> Plasticity {
    Plasticity { model: PlasticModel::Layered { points: 5 }, yield_stress: SY, hardening, rate }
}

/// Either law, with its test-only yield check.
enum Law {
    Ily(Ilyushin),
    Lay(Layered),
}

impl Law {
    fn ilyushin(alpha: f64, p: Plasticity) -> Self {
        Law::Ily(Ilyushin::new(elastic(), &p, alpha))
    }
    fn layered(points: usize, p: Plasticity) -> Self {
        Law::Lay(Layered::new(elastic(), &p, points))
    }
    fn dyn_law(&self) -> &dyn ShellLaw {
        match self {
            Law::Ily(l) => l,
            Law::Lay(l) => l,
        }
    }
    fn yield_value(&self, input: &PointInput<'_>, trial: &[f64]) -> f64 {
        match self {
            Law::Ily(l) => l.yield_value(input, trial),
            Law::Lay(l) => l.yield_value(input, trial),
        }
    }
}

/// A single stress point driven through a path: committed history plus the last trial.
struct Point {
    law: Law,
    history: PointHistory,
    trial: Vec<f64>,
}

impl Point {
    fn new(law: Law) -> Self {
        let history = PointHistory::new(law.dyn_law(), 1);
        let trial = vec![0.0; history.width()];
        Self { law, history, trial }
    }
    fn eval(&mut self, s: &Strains, rate: Option<&Strains>) -> Response {
        let input = PointInput { strain: s, rate, dt: 1e-6 };
        self.law.dyn_law().evaluate(&input, self.history.point(0), &mut self.trial)
    }
    fn commit(&mut self) {
        let w = self.history.width();
        self.history.commit(&self.trial, w);
    }
    fn committed(&self) -> Vec<f64> {
        (0..self.history.width()).map(|k| self.history.point(0).get(k)).collect()
    }
}

fn strains(e: [f64; 3], k: [f64; 3]) -> Strains {
    Strains {
        membrane: Matrix2::new(e[0], e[2], e[2], e[1]),
        shear: Vector2::zeros(),
        bending: Matrix2::new(k[0], k[2], k[2], k[1]),
    }
}

/// Evaluates with the 22 component of the membrane (`bending` false) or bending strain chosen so that its
/// resultant vanishes (a strip free in the width direction), by secant iterations; returns the response
/// and the free strain.
fn free_width(pt: &mut Point, mut s: Strains, bending: bool, rate: Option<&Strains>) -> (Response, Strains) {
    let pick = |r: &Response| if bending { r.resultants.bending[(1, 1)] } else { r.resultants.membrane[(1, 1)] };
    let set = |s: &mut Strains, v: f64| if bending { s.bending[(1, 1)] = v } else { s.membrane[(1, 1)] = v };
    let get = |s: &Strains| if bending { s.bending[(1, 1)] } else { s.membrane[(1, 1)] };
    let scale = if bending { SY * H0 * H0 } else { SY * H0 };
    let step = if bending { EY / H0 } else { EY };
    let mut x0 = get(&s);
    let mut r0 = pick(&pt.eval(&s, rate));
    let mut x1 = x0 - 0.5 * step;
    for _ in 0..60 {
        set(&mut s, x1);
        let resp = pt.eval(&s, rate);
        let r1 = pick(&resp);
        if r1.abs() < 1e-11 * scale {
            return (resp, s);
        }
        let x2 = x1 - r1 * (x1 - x0) / (r1 - r0);
        (x0, r0, x1) = (x1, r1, x2);
    }
    panic!("the free width did not converge");
}

/// Kirchhoff membrane stress τ₁₁ = c₁ N₁₁/h₀ (principal axes on the frame axes) and E₁₁ = ½ ln c₁.
fn kirchhoff11(r: &Response, s: &Strains) -> (f64, f64) {
    let c1 = 1.0 + 2.0 * s.membrane[(0, 0)];
    (c1 * r.resultants.membrane[(0, 0)] / H0, 0.5 * c1.ln())
}

#[test]
fn lobatto_rules_integrate_degree_2n_minus_3_exactly() {
    for n in 2..=12 {
        let rule = lobatto(n);
        assert_eq!(rule.len(), n);
        assert!((rule[0].0 - 1.0).abs() < 1e-15 && (rule[n - 1].0 + 1.0).abs() < 1e-15);
        for d in 0..=(2 * n - 3) {
            let q: f64 = rule.iter().map(|&(x, w)| w * x.powi(d as i32)).sum();
            let exact = if d % 2 == 0 { 2.0 / (d as f64 + 1.0) } else { 0.0 };
            assert!((q - exact).abs() < 1e-13, "n = {n}, degree {d}: {q} vs {exact}");
        }
    }
    // the 5-point rule (A&S 25.4.32): ±1 (1/10), ±√(3/7) (49/90), 0 (32/45)
    let r5 = lobatto(5);
    assert!((r5[1].0 - (3.0f64 / 7.0).sqrt()).abs() < 1e-15 && (r5[1].1 - 49.0 / 90.0).abs() < 1e-15);
    assert!(r5[2].0.abs() < 1e-15 && (r5[2].1 - 32.0 / 45.0).abs() < 1e-15);
}

/// Stored energy of an elastic evaluation (with the committed history of `pt`).
fn energy(pt: &mut Point, s: &Strains) -> f64 {
    pt.eval(s, None).energy.iter().sum()
}

#[test]
fn membrane_and_bending_resultants_are_the_elastic_energy_derivative() {
    let strong = plasticity(0.0, None);
    let strong = Plasticity { yield_stress: 1e3 * SY, ..strong };
    let cases = [
        ([0.10, -0.05, 0.07], [0.3, -0.2, 0.1]),
        ([0.20, 0.20 + 1e-9, 1e-10], [0.1, 0.1, 0.0]), // nearly equal eigenvalues: the series branch
        ([0.0, 0.0, 0.0], [0.0, 0.0, 0.0]),
        ([-0.2, 0.3, -0.15], [-0.5, 0.2, 0.3]),
    ];
    for law in [Law::ilyushin(2.0 / 3.0, strong), Law::layered(5, strong), Law::layered(4, strong)] {
        let mut pt = Point::new(law);
        for (e, k) in cases {
            let s = strains(e, k);
            let r = pt.eval(&s, None).resultants;
            for (i, j) in [(0, 0), (1, 1), (0, 1)] {
                let mut fd = |bending: bool| {
                    // the bending energy is quadratic in κ: a larger step costs no truncation, less rounding
                    let h = if bending { 1e-3 } else { 1e-6 };
                    let (mut a, mut b) = (s, s);
                    let (ma, mb) =
                        if bending { (&mut a.bending, &mut b.bending) } else { (&mut a.membrane, &mut b.membrane) };
                    ma[(i, j)] += h;
                    mb[(i, j)] -= h;
                    if i != j {
                        ma[(j, i)] += h;
                        mb[(j, i)] -= h;
                    }
                    let sym = if i == j { 1.0 } else { 2.0 };
                    (energy(&mut pt, &a) - energy(&mut pt, &b)) / (2.0 * h * sym)
                };
                let (n, m) = (r.membrane[(i, j)], r.bending[(i, j)]);
                let (fn_, fm) = (fd(false), fd(true));
                let (sn, sm) = (r.membrane.norm(), r.bending.norm());
                assert!((n - fn_).abs() <= 1e-6 * (sn + YOUNG * H0 * 1e-3), "N{i}{j}: {n} vs {fn_} at {e:?}");
                assert!((m - fm).abs() <= 1e-6 * (sm + YOUNG * H0.powi(3) * 1e-3), "M{i}{j}: {m} vs {fm} at {e:?}");
            }
        }
    }
}

#[test]
fn uniaxial_tension_yields_at_the_yield_resultant() {
    for law in [Law::ilyushin(2.0 / 3.0, plasticity(0.0, None)), Law::layered(5, plasticity(0.0, None))] {
        let mut pt = Point::new(law);
        let mut s = strains([0.0; 3], [0.0; 3]);
        let mut first = None;
        for step in 1..=200 {
            s.membrane[(0, 0)] = 2.0 * EY * step as f64 / 200.0;
            let (r, free) = free_width(&mut pt, s, false, None);
            s = free;
            let (tau, _) = kirchhoff11(&r, &s);
            if r.yielding && first.is_none() {
                first = Some((step, tau, r.resultants.membrane[(0, 0)]));
            }
            pt.commit();
        }
        let (step, tau, n) = first.expect("the strip yields");
        // yield within one step (0.5 % of the yield strain) of E ε_y, at the Kirchhoff stress σy
        let err = (tau / SY - 1.0).abs();
        let gl = n / (SY * H0) - 1.0;
        println!("uniaxial: yields at step {step}, |τ/σy − 1| = {err:.2e}, N_GL/(σy h₀) − 1 = {gl:.2e}");
        assert!(err < 1e-3 && (99..=101).contains(&step), "yield at step {step}, τ/σy − 1 = {err:e}");
    }
}

#[test]
fn stretch_to_30_percent_keeps_the_kirchhoff_stress_and_thins_isochorically() {
    let target = 0.5 * (1.3f64 * 1.3 - 1.0);
    for law in [Law::ilyushin(2.0 / 3.0, plasticity(0.0, None)), Law::layered(5, plasticity(0.0, None))] {
        let mut pt = Point::new(law);
        let mut s = strains([0.0; 3], [0.0; 3]);
        let mut last = None;
        for step in 1..=150 {
            s.membrane[(0, 0)] = target * step as f64 / 150.0;
            let (r, free) = free_width(&mut pt, s, false, None);
            s = free;
            pt.commit();
            last = Some(r);
        }
        let r = last.unwrap();
        let (tau, _) = kirchhoff11(&r, &s);
        // plastic incompressibility and the plane-stress elastic part: λ₃ = exp(−½ E_p11 − ν σy/E)
        let expect = 1.3f64.powf(-0.5) * ((0.5 - NU) * EY).exp();
        let dl = r.thickness_stretch / expect - 1.0;
        let j = ((1.0 - 2.0 * NU) * EY).exp(); // elastic volume change: true stress = τ/J
        println!("30 %: τ/σy − 1 = {:.2e}, λ₃ error {dl:.2e}, true/τ − 1 = {:.2e}", tau / SY - 1.0, 1.0 / j - 1.0);
        assert!((tau / SY - 1.0).abs() < 1e-9, "Kirchhoff stress {tau}");
        assert!(dl.abs() < 1e-3, "thickness stretch {} vs {expect}", r.thickness_stretch);
    }
}

/// Bending curvature at first yield of the outer fibre in uniaxial bending: κ_y = 2σy/(E h₀).
const KY: f64 = 2.0 * EY / H0;

/// Drives uniaxial bending (M₂₂ = 0) to `kappa` in `steps`; returns M₁₁.
fn bend(pt: &mut Point, kappa: f64, steps: usize) -> f64 {
    let mut s = strains([0.0; 3], [0.0; 3]);
    let mut m = 0.0;
    for step in 1..=steps {
        s.bending[(0, 0)] = kappa * step as f64 / steps as f64;
        let (r, free) = free_width(pt, s, true, None);
        s = free;
        pt.commit();
        m = r.resultants.bending[(0, 0)];
    }
    m
}

#[test]
fn ilyushin_pure_bending_reaches_its_plateau_moment() {
    let m0 = SY * H0 * H0 / 4.0;
    for (alpha, plateau) in [(2.0 / 3.0, m0), (1.0, SY * H0 * H0 / 6.0)] {
        for sign in [1.0, -1.0] {
            let mut pt = Point::new(Law::ilyushin(alpha, plasticity(0.0, None)));
            let m = bend(&mut pt, sign * 10.0 * KY, 50);
            assert!((m / (sign * plateau) - 1.0).abs() < 1e-9, "α = {alpha}: M = {m}, plateau {plateau}");
        }
    }
}

#[test]
fn layered_bending_plateau_converges_to_the_fully_plastic_moment() {
    let m0 = SY * H0 * H0 / 4.0;
    println!("| n | M/M0 at 200 κ_y | closed form Σ w|ζ| | error vs M0 |");
    for n in [2, 3, 5, 7, 9] {
        let mut pt = Point::new(Law::layered(n, plasticity(0.0, None)));
        let m = bend(&mut pt, 200.0 * KY, 100) / m0;
        // every point off the mid-plane is fully plastic at τ₁₁ = ±σy: M = σy h₀²/4 Σ w |ζ|
        let closed: f64 = lobatto(n).iter().map(|&(z, w)| w * z.abs()).sum();
        println!("| {n} | {m:.6} | {closed:.6} | {:+.2} % |", 100.0 * (m - 1.0));
        assert!((m - closed).abs() < 1e-6, "n = {n}: {m} vs {closed}");
    }
}

#[test]
fn unloading_is_elastic_and_elastic_cycles_do_not_drift() {
    for law in [Law::ilyushin(2.0 / 3.0, plasticity(0.0, None)), Law::layered(5, plasticity(0.0, None))] {
        let mut pt = Point::new(law);
        let mut s = strains([0.0; 3], [0.0; 3]);
        let go = |pt: &mut Point, s: &mut Strains, e11: f64| {
            s.membrane[(0, 0)] = e11;
            let (r, free) = free_width(pt, *s, false, None);
            *s = free;
            pt.commit();
            (kirchhoff11(&r, s), r)
        };
        for k in 1..=30 {
            go(&mut pt, &mut s, 3.0 * EY * k as f64 / 30.0);
        }
        let before = pt.committed();
        // unloading slope dτ₁₁/dE₁₁ = E, and 20 elastic cycles inside the yield surface
        let ((t1, e1), _) = go(&mut pt, &mut s, 2.5 * EY);
        let ((t2, e2), _) = go(&mut pt, &mut s, 1.5 * EY);
        let slope = (t1 - t2) / (e1 - e2) / YOUNG - 1.0;
        assert!(slope.abs() < 1e-9, "unloading slope error {slope:e}");
        for _ in 0..20 {
            for e in [1.2 * EY, 2.9 * EY, 1.5 * EY] {
                let (_, r) = go(&mut pt, &mut s, e);
                assert!(!r.yielding && r.plastic_work == 0.0);
            }
        }
        assert_eq!(pt.committed(), before, "elastic cycles changed the plastic state");
        // reloading yields again at σy
        let ((t, _), r) = go(&mut pt, &mut s, 3.5 * EY);
        assert!(r.yielding && (t / SY - 1.0).abs() < 1e-9);
    }
}

#[test]
fn random_paths_stay_inside_the_yield_surface_and_dissipate() {
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(15);
    let (mut worst, mut returns) = (f64::NEG_INFINITY, 0);
    for path in 0..300 {
        let hardening = if path % 2 == 0 { 0.0 } else { 0.02 * YOUNG };
        let law = match path % 3 {
            0 => Law::layered(5, plasticity(hardening, None)),
            1 => Law::ilyushin(2.0 / 3.0, plasticity(hardening, None)),
            _ => Law::ilyushin(1.0, plasticity(hardening, None)),
        };
        let mut pt = Point::new(law);
        let (mut e, mut k) = ([0.0f64; 3], [0.0f64; 3]);
        let mut p_old = 0.0;
        for _ in 0..20 {
            for i in 0..3 {
                e[i] += rng.random_range(-1.5..1.5) * EY;
                k[i] += rng.random_range(-1.5..1.5) * KY;
            }
            let s = strains(e, k);
            let r = pt.eval(&s, None);
            let f = pt.law.yield_value(&PointInput { strain: &s, rate: None, dt: 1e-6 }, &pt.trial);
            worst = worst.max(f);
            returns += usize::from(r.yielding);
            assert!(f <= 1e-10, "path {path}: f = {f:e} after the return");
            assert!(r.yielding || f <= 1e-10);
            if r.yielding {
                assert!(f.abs() <= 1e-10, "path {path}: flowing point off the surface, f = {f:e}");
            }
            assert!(r.plastic_work >= 0.0 && r.plastic_strain >= p_old, "path {path}: dissipation");
            assert!(r.energy.iter().all(|&w| w >= -1e-12 * SY * H0));
            p_old = r.plastic_strain;
            pt.commit();
        }
    }
    println!("random paths: {returns} returns, largest f after a return {worst:.2e}");
    assert!(returns > 1000, "the paths must exercise the return ({returns})");
}

#[test]
fn ilyushin_and_layered_agree_on_a_combined_path() {
    let (mut il, mut la) = (
        Point::new(Law::ilyushin(2.0 / 3.0, plasticity(0.0, None))),
        Point::new(Law::layered(15, plasticity(0.0, None))),
    );
    let mut worst: f64 = 0.0;
    for step in 1..=100 {
        // proportional membrane + bending path to 4 ε_y and 4 κ_y, width strains held at zero
        let t = 4.0 * step as f64 / 100.0;
        let s = strains([t * EY, 0.0, 0.0], [t * KY, 0.0, 0.0]);
        let (a, b) = (il.eval(&s, None), la.eval(&s, None));
        il.commit();
        la.commit();
        let dn = (a.resultants.membrane - b.resultants.membrane).norm() / (SY * H0);
        let dm = (a.resultants.bending - b.resultants.bending).norm() / (SY * H0 * H0 / 4.0);
        worst = worst.max(dn).max(dm);
    }
    println!("Ilyushin (α = 2/3) vs layered (15 points): largest difference {:.1} % of σy h₀ or M₀", 100.0 * worst);
    assert!(worst < 0.2, "{worst}");
}

#[test]
fn linear_hardening_gives_the_elastoplastic_uniaxial_slope() {
    let hh = 0.1 * YOUNG;
    let expect = YOUNG * hh / (YOUNG + hh);
    for law in [Law::ilyushin(2.0 / 3.0, plasticity(hh, None)), Law::layered(5, plasticity(hh, None))] {
        let mut pt = Point::new(law);
        let mut s = strains([0.0; 3], [0.0; 3]);
        let mut pts = Vec::new();
        for step in 1..=40 {
            s.membrane[(0, 0)] = 4.0 * EY * step as f64 / 40.0;
            let (r, free) = free_width(&mut pt, s, false, None);
            s = free;
            pt.commit();
            pts.push(kirchhoff11(&r, &s));
        }
        let ((t1, e1), (t2, e2)) = (pts[30], pts[39]);
        let slope = (t2 - t1) / (e2 - e1);
        println!("hardening slope error {:.2e}", slope / expect - 1.0);
        assert!((slope / expect - 1.0).abs() < 5e-3, "slope {slope} vs {expect}");
    }
}

#[test]
fn cowper_symonds_raises_the_yield_stress_at_a_constant_rate() {
    let cs = CowperSymonds { d: 40.4, q: 5.0 };
    let rate = 100.0;
    let expect = SY * (1.0 + (rate / cs.d).powf(1.0 / cs.q));
    for law in [Law::ilyushin(2.0 / 3.0, plasticity(0.0, Some(cs))), Law::layered(5, plasticity(0.0, Some(cs)))] {
        let mut pt = Point::new(law);
        assert!(pt.law.dyn_law().needs_rates());
        let mut s = strains([0.0; 3], [0.0; 3]);
        let mut tau = 0.0;
        for step in 1..=60 {
            s.membrane[(0, 0)] = 6.0 * EY * step as f64 / 60.0;
            // Green–Lagrange rates whose logarithmic rate is (ε̇, −ε̇/2): von Mises equivalent ε̇
            let c1 = 1.0 + 2.0 * s.membrane[(0, 0)];
            let c2 = 1.0 + 2.0 * s.membrane[(1, 1)];
            let r = strains([rate * c1, -0.5 * rate * c2, 0.0], [0.0; 3]);
            let (resp, free) = free_width(&mut pt, s, false, Some(&r));
            s = free;
            pt.commit();
            tau = kirchhoff11(&resp, &s).0;
        }
        assert!((tau / expect - 1.0).abs() < 1e-6, "τ = {tau} vs {expect}");
    }
}

#[test]
fn stored_energy_plus_plastic_work_is_the_work_of_the_resultants() {
    for law in
        [Law::ilyushin(2.0 / 3.0, plasticity(0.05 * YOUNG, None)), Law::layered(5, plasticity(0.05 * YOUNG, None))]
    {
        let mut pt = Point::new(law);
        let path = |t: f64| {
            // load to 5 ε_y / 5 κ_y and back half way, with shear and a twist
            let a = if t < 0.5 { 2.0 * t } else { 1.5 - t };
            strains([5.0 * EY * a, -EY * a, 2.0 * EY * a * a], [5.0 * KY * a, KY * a, -KY * a])
        };
        let steps = 2000;
        let (mut work, mut plastic) = (0.0, 0.0);
        let mut prev = pt.eval(&path(0.0), None);
        let mut sp = path(0.0);
        for step in 1..=steps {
            let s = path(step as f64 / steps as f64);
            let r = pt.eval(&s, None);
            pt.commit();
            let de = s.membrane - sp.membrane;
            let dk = s.bending - sp.bending;
            let mid = |a: &Matrix2<f64>, b: &Matrix2<f64>, d: &Matrix2<f64>| 0.5 * (a + b).component_mul(d).sum();
            work += mid(&prev.resultants.membrane, &r.resultants.membrane, &de)
                + mid(&prev.resultants.bending, &r.resultants.bending, &dk);
            plastic += r.plastic_work;
            (prev, sp) = (r, s);
        }
        let stored: f64 = prev.energy.iter().sum();
        let err = (stored + plastic) / work - 1.0;
        println!("energy balance: stored {stored:.4e}, plastic {plastic:.4e}, work {work:.4e}, error {err:.2e}");
        assert!(plastic > 0.5 * stored && err.abs() < 1e-2, "balance error {err:e}");
    }
}

#[test]
fn ilyushin_is_symmetric_under_reversed_bending() {
    // with |Q_tm| the section's response to (ε, −κ) mirrors that to (ε, κ); without it, it would not
    let (mut a, mut b) = (
        Point::new(Law::ilyushin(2.0 / 3.0, plasticity(0.0, None))),
        Point::new(Law::ilyushin(2.0 / 3.0, plasticity(0.0, None))),
    );
    for step in 1..=40 {
        let t = 3.0 * step as f64 / 40.0;
        let (ra, rb) = (
            a.eval(&strains([t * EY, 0.3 * t * EY, 0.0], [t * KY, -0.5 * t * KY, 0.2 * t * KY]), None),
            b.eval(&strains([t * EY, 0.3 * t * EY, 0.0], [-t * KY, 0.5 * t * KY, -0.2 * t * KY]), None),
        );
        a.commit();
        b.commit();
        assert!((ra.resultants.membrane - rb.resultants.membrane).norm() <= 1e-9 * SY * H0);
        assert!((ra.resultants.bending + rb.resultants.bending).norm() <= 1e-9 * SY * H0 * H0);
        assert_eq!(ra.yielding, rb.yielding);
        if step == 40 {
            assert!(ra.yielding, "the path must flow");
        }
    }
}
