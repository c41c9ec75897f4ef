//! Ilyushin's resultant yield function (the paper's eq. 22, with |·| on the coupling term and no shear
//! term) and its backward-Euler closest-point return in the elastic-energy metric, on the logarithmic
//! membrane strain and the (linear) bending strain of the section (`docs/theory/shell.md`, "Plasticity").
//!
//! With n = N/(σy0 h₀) (N the Kirchhoff membrane resultant h₀τ) and m = 6αM/(σy0 h₀²),
//! f = nᵀPn + mᵀPm + |nᵀPm|/√3 − (σy/σy0)², P the plane-stress von Mises matrix. α = 2/3 puts the
//! plateau of pure bending at the fully plastic moment σy h₀²/4, α = 1 at the elastic-limit moment σy h₀²/6.

use super::common::{
    equivalent_rate, from_modes, rate_factor, solve_multiplier, to_modes, Elastic, LogStrain, YieldStress, MISES,
};
use crate::constitutive::{HistoryRef, LinearElastic, PointInput, Response, Resultants, ShellLaw};
use crate::material::Plasticity;
use nalgebra::{Matrix2, Vector2, Vector3};

/// History columns: plastic log membrane strain, plastic curvature (11, 22, 12 tensor components) and p.
const NAMES: [&str; 7] = ["ep11", "ep22", "ep12", "kp11", "kp22", "kp12", "p"];

/// How far from the ridge Q_tm = 0 a corner return may stop, relative to (σy/σy0)².
const CORNER_TOL: f64 = 1e-11;

/// Mode i of the projection y(μ, c) = (I + μ K A_c)⁻¹ y_tr, with K A_c = k Λ B on the mode (Λ = diag(1, λ),
/// B = [[1, c], [c, 1]]): y, ∂y/∂μ and the inverse (`None` when I + μ K A_c is singular).
fn mode_projection(
    k: f64,
    lam: f64,
    c: f64,
    mu: f64,
    trial: &Vector2<f64>,
) -> Option<(Vector2<f64>, Vector2<f64>, Matrix2<f64>)> {
    let kab = Matrix2::new(1.0, c, lam * c, lam) * k;
    let inv = (Matrix2::identity() + kab * mu).try_inverse()?;
    let y = inv * trial;
    Some((y, -(inv * (kab * y)), inv))
}

/// A symmetric tensor from (11, 22, 12).
pub(crate) fn sym(v: &[f64]) -> Matrix2<f64> {
    Matrix2::new(v[0], v[2], v[2], v[1])
}

/// Writes (11, 22, 12) of a symmetric tensor.
pub(crate) fn put(m: &Matrix2<f64>, out: &mut [f64]) {
    out[0] = m[(0, 0)];
    out[1] = m[(1, 1)];
    out[2] = 0.5 * (m[(0, 1)] + m[(1, 0)]);
}

/// The section's dimensionless resultants on the three von Mises modes: (n_i, m_i) per mode.
type Section = [Vector2<f64>; 3];

#[derive(Clone, Debug)]
pub struct Ilyushin {
    elastic: Elastic,
    plasticity: Plasticity,
    alpha: f64,
}

/// Kirchhoff resultants and plastic state after a return.
struct Returned {
    membrane: Matrix2<f64>,
    bending: Matrix2<f64>,
    /// Multiplier μ = 2Δλ Ē/h₀ and the yield stress at the end of the step.
    mu: f64,
    yield_stress: f64,
}

impl Ilyushin {
    pub fn new(elastic: LinearElastic, plasticity: &Plasticity, alpha: f64) -> Self {
        assert!(alpha > 0.0, "Ilyushin's α must be positive");
        Self { elastic: Elastic::new(elastic), plasticity: *plasticity, alpha }
    }
    /// Resultant scales: N = σy0 h₀ n, M = σy0 h₀²/(6α) m.
    fn scales(&self) -> (f64, f64) {
        let (s, h) = (self.plasticity.yield_stress, self.elastic.thickness);
        (s * h, s * h * h / (6.0 * self.alpha))
    }
    /// Q_tm = nᵀPm.
    fn coupling(y: &Section) -> f64 {
        (0..3).map(|i| MISES[i] * y[i][0] * y[i][1]).sum()
    }
    /// The quadratic form yᵀA_c y = Q_t + Q_m + 2c Q_tm, A_c = [[P, cP], [cP, P]].
    fn form(y: &Section, c: f64) -> f64 {
        (0..3).map(|i| MISES[i] * (y[i][0] * y[i][0] + y[i][1] * y[i][1] + 2.0 * c * y[i][0] * y[i][1])).sum()
    }
    /// The full yield form Q_t + Q_m + |Q_tm|/√3.
    fn full_form(y: &Section) -> f64 {
        Self::form(y, 0.0) + Self::coupling(y).abs() / 3f64.sqrt()
    }
    /// Backward-Euler projection onto one smooth surface yᵀA_c y = (σy/σy0)², c = σ/(2√3), σ ∈ [−1, 1]
    /// (σ = ±1: the two smooth branches; |σ| < 1: the corner's flow mix): y = (I + μ K A_c)⁻¹ y_tr,
    /// K = diag(1, 3α²) ⊗ C/Ē, which decouples into one 2 × 2 system per von Mises mode.
    fn project(&self, trial: &Section, sigma: f64, ys: &YieldStress) -> (f64, Section) {
        let c = sigma / (2.0 * 3f64.sqrt());
        let (lam, k) = self.mode_stiffnesses();
        let solve = |mu: f64| {
            let mut out = [Vector2::zeros(); 3];
            let (mut phi, mut dphi) = (0.0, 0.0);
            for i in 0..3 {
                let (y, dy, _) = mode_projection(k[i], lam, c, mu, &trial[i]).expect("I + μKA is regular for μ ≥ 0");
                let by = Vector2::new(y[0] + c * y[1], c * y[0] + y[1]);
                phi += MISES[i] * y.dot(&by);
                dphi += 2.0 * MISES[i] * by.dot(&dy);
                out[i] = y;
            }
            (phi, dphi, out)
        };
        let root = |mu: f64| {
            let (phi, dphi, _) = solve(mu);
            let s = f64::max(phi, 0.0).sqrt();
            (s, 0.5 * dphi / s.max(1e-300))
        };
        let s0 = Self::form(trial, c).sqrt() * self.plasticity.yield_stress;
        let kmin = k.iter().fold(f64::INFINITY, |a, &b| a.min(b)) * lam.min(1.0) * (1.0 - c.abs());
        let guess = ((s0 / ys.a - 1.0) / kmin).max(1e-12);
        let scale = 1.0 / self.plasticity.yield_stress;
        let scaled = YieldStress { a: ys.a * scale, b: ys.b };
        let mu = solve_multiplier(root, &scaled, guess);
        (mu, solve(mu).2)
    }
    /// The closest-point return from an outside trial: the smooth branch of the trial's sign of Q_tm,
    /// else the other one, each accepted when its result keeps that sign (then it is the projection onto
    /// f ≤ 0, the intersection of both branches' domains); else the corner Q_tm = 0, where the flow is a
    /// non-negative mix σ ∈ (−1, 1) of both branches, found by the Illinois method on Q_tm(σ) = 0.
    fn return_map(&self, trial: &Section, ys: &YieldStress) -> (f64, Section) {
        // |f − (Q_t + Q_m + σ Q_tm/√3 − 1)| ≤ 2|Q_tm|/√3 at the corner: this keeps |f| ≤ 1.2·10⁻¹¹
        let r2 = (ys.a / self.plasticity.yield_stress).powi(2);
        let s0 = if Self::coupling(trial) >= 0.0 { 1.0 } else { -1.0 };
        for sigma in [s0, -s0] {
            let (mu, y) = self.project(trial, sigma, ys);
            if sigma * Self::coupling(&y) >= -1e-13 * r2 {
                return (mu, y);
            }
        }
        // Q_tm(σ = 1) < 0 < Q_tm(σ = −1): the corner. Newton on (μ, c) from the uncoupled projection
        // (c = 0, where pure membrane or pure bending trials land at once); Illinois on σ if it fails
        let start = self.project(trial, 0.0, ys);
        if Self::coupling(&start.1).abs() <= CORNER_TOL * r2 {
            return start;
        }
        if let Some(found) = self.corner_newton(trial, ys, start.0) {
            return found;
        }
        let (mut lo, mut hi, mut qlo, mut qhi) = (-1.0, 1.0, f64::NAN, f64::NAN);
        let mut sigma = 0.0;
        let mut best = start;
        for it in 0..100 {
            let q = Self::coupling(&best.1);
            if q.abs() <= CORNER_TOL * r2 || hi - lo < 1e-14 {
                break;
            }
            if q > 0.0 {
                lo = sigma;
                if it > 0 && qlo > 0.0 {
                    qhi *= 0.5;
                }
                qlo = q;
            } else {
                hi = sigma;
                if it > 0 && qhi < 0.0 {
                    qlo *= 0.5;
                }
                qhi = q;
            }
            sigma =
                if qlo.is_finite() && qhi.is_finite() { (lo * qhi - hi * qlo) / (qhi - qlo) } else { 0.5 * (lo + hi) };
            best = self.project(trial, sigma, ys);
        }
        best
    }
    /// The corner return by Newton on (μ, c), c = σ/(2√3): y(μ, c) = (I + μ K A_c)⁻¹ y_tr on the surface
    /// Q_t + Q_m = (σy(μ)/σy0)² with Q_tm = 0. `None` when it leaves |c| ≤ 1/(2√3), μ ≥ 0 or does not
    /// converge in 30 steps.
    fn corner_newton(&self, trial: &Section, ys: &YieldStress, mu0: f64) -> Option<(f64, Section)> {
        let (lam, k) = self.mode_stiffnesses();
        let scaled = YieldStress { a: ys.a / self.plasticity.yield_stress, b: ys.b };
        let cmax = 0.5 / 3f64.sqrt();
        let (mut mu, mut c) = (mu0, 0.0);
        for _ in 0..30 {
            let (r, dr) = scaled.at(mu);
            let (mut r1, mut r2, mut j) = (-r * r, 0.0, Matrix2::zeros());
            j[(0, 0)] = -2.0 * r * dr;
            let mut out = [Vector2::zeros(); 3];
            for i in 0..3 {
                let (y, dmu, inv) = mode_projection(k[i], lam, c, mu, &trial[i])?;
                let dc = -(inv * (Matrix2::new(0.0, 1.0, lam, 0.0) * y * (mu * k[i])));
                let w = MISES[i];
                r1 += w * y.norm_squared();
                r2 += w * y[0] * y[1];
                j[(0, 0)] += 2.0 * w * y.dot(&dmu);
                j[(0, 1)] += 2.0 * w * y.dot(&dc);
                j[(1, 0)] += w * (dmu[0] * y[1] + y[0] * dmu[1]);
                j[(1, 1)] += w * (dc[0] * y[1] + y[0] * dc[1]);
                out[i] = y;
            }
            let r2sq = r * r;
            if r1.abs() <= 1e-13 * r2sq && r2.abs() <= CORNER_TOL * r2sq {
                return Some((mu, out));
            }
            let step = j.try_inverse()? * Vector2::new(r1, r2);
            mu -= step[0];
            c -= step[1];
            if !(mu >= 0.0 && c.abs() <= cmax && mu.is_finite()) {
                return None;
            }
        }
        None
    }
    /// Λ's bending factor 3α² and the von Mises modes' stiffnesses k_i (K = diag(1, 3α²) ⊗ C/Ē on mode i is
    /// k_i diag(1, 3α²)).
    fn mode_stiffnesses(&self) -> (f64, [f64; 3]) {
        let modes = self.elastic.modes();
        (3.0 * self.alpha * self.alpha, std::array::from_fn(|i| MISES[i] * modes[i]))
    }
    /// Trial Kirchhoff resultants, yield stress and the elastic / returned state at one point.
    fn state(&self, input: &PointInput<'_>, committed: &[f64]) -> (LogStrain, Returned, bool) {
        let el = &self.elastic;
        let h0 = el.thickness;
        let log = LogStrain::new(&input.strain.membrane);
        let big_e = log.strain();
        let n_tr = el.plane(&(big_e - sym(&committed[0..3]))) * h0;
        let m_tr = el.plane(&(input.strain.bending - sym(&committed[3..6]))) * (h0 * h0 * h0 / 12.0);
        let rate = input
            .rate
            .map_or(0.0, |r| equivalent_rate(&log.rate(&r.membrane)) + 0.5 * h0 * equivalent_rate(&r.bending));
        let ys =
            YieldStress::new(&self.plasticity, el.plane_modulus, committed[6], rate_factor(&self.plasticity, rate));
        let (ns, ms) = self.scales();
        let (yn, ym) = (to_modes(&n_tr) / ns, to_modes(&m_tr) / ms);
        let trial: Section = [0, 1, 2].map(|i| Vector2::new(yn[i], ym[i]));
        let f_trial = Self::full_form(&trial).sqrt() * self.plasticity.yield_stress / ys.a - 1.0;
        if f_trial <= 1e-12 {
            let r = Returned { membrane: n_tr, bending: m_tr, mu: 0.0, yield_stress: ys.a };
            return (log, r, false);
        }
        let (mu, y) = self.return_map(&trial, &ys);
        let back = |j: usize, s: f64| from_modes(&Vector3::new(y[0][j], y[1][j], y[2][j])) * s;
        let r = Returned { membrane: back(0, ns), bending: back(1, ms), mu, yield_stress: ys.at(mu).0 };
        (log, r, true)
    }
    /// The yield function f = (Q_t + Q_m + |Q_tm|/√3)/(σy/σy0)² − 1 at the state a trial history describes
    /// (for the tests: ≤ tolerance after every return, ≈ 0 where the point flows).
    #[cfg(test)]
    pub(crate) fn yield_value(&self, input: &PointInput<'_>, trial: &[f64]) -> f64 {
        let el = &self.elastic;
        let h0 = el.thickness;
        let log = LogStrain::new(&input.strain.membrane);
        let n = el.plane(&(log.strain() - sym(&trial[0..3]))) * h0;
        let m = el.plane(&(input.strain.bending - sym(&trial[3..6]))) * (h0 * h0 * h0 / 12.0);
        let rate = input
            .rate
            .map_or(0.0, |r| equivalent_rate(&log.rate(&r.membrane)) + 0.5 * h0 * equivalent_rate(&r.bending));
        let ys = YieldStress::new(&self.plasticity, el.plane_modulus, trial[6], rate_factor(&self.plasticity, rate));
        let (ns, ms) = self.scales();
        let (yn, ym) = (to_modes(&n) / ns, to_modes(&m) / ms);
        let y: Section = [0, 1, 2].map(|i| Vector2::new(yn[i], ym[i]));
        Self::full_form(&y) / (ys.a / self.plasticity.yield_stress).powi(2) - 1.0
    }
}

impl ShellLaw for Ilyushin {
    fn history(&self) -> &[&'static str] {
        &NAMES
    }
    fn needs_rates(&self) -> bool {
        self.plasticity.rate.is_some()
    }
    fn evaluate(&self, input: &PointInput<'_>, committed: HistoryRef<'_>, trial: &mut [f64]) -> Response {
        let el = &self.elastic;
        let h0 = el.thickness;
        let old: [f64; 7] = std::array::from_fn(|k| committed.get(k));
        let (log, r, yielding) = self.state(input, &old);
        let (strain, gamma) = (input.strain, &input.strain.shear);
        // elastic strains from the resultants, plastic ones as the rest
        let ee = el.compliance(&r.membrane) / h0;
        let ke = el.compliance(&r.bending) * (12.0 / (h0 * h0 * h0));
        if yielding {
            put(&(log.strain() - ee), &mut trial[0..3]);
            put(&(strain.bending - ke), &mut trial[3..6]);
        } else {
            // elastic: the plastic state is the committed one, bit for bit (no round-off drift)
            trial[..6].copy_from_slice(&old[..6]);
        }
        // backward Euler: ΔW_p = Σ_{n+1}·Δε_p = 2Δλ Φ = μ h₀ σy²/Ē, Δp = ΔW_p/(σy h₀)
        let work = r.mu * h0 * r.yield_stress * r.yield_stress / el.plane_modulus;
        trial[6] = old[6] + r.mu * r.yield_stress / el.plane_modulus;
        let shear = gamma * el.shear;
        Response {
            resultants: Resultants { membrane: log.green_lagrange_stress(&r.membrane), shear, bending: r.bending },
            energy: [
                0.5 * r.membrane.component_mul(&ee).sum(),
                0.5 * shear.dot(gamma),
                0.5 * r.bending.component_mul(&ke).sum(),
            ],
            plastic_work: work,
            thickness_stretch: (el.thickness_strain(&ee) - sym(&trial[0..3]).trace()).exp(),
            plastic_strain: trial[6],
            yielding,
        }
    }
}
