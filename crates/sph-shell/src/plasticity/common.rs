//! What the two elastoplastic laws share: the elastic constants read back from [`LinearElastic`]
//! ([`Elastic`]), the logarithmic membrane strain and its conversion to the Green–Lagrange-conjugate stress
//! ([`LogStrain`]), the plane-stress von Mises form in the eigenbasis it shares with the elastic matrix
//! ([`to_modes`], [`MISES`]), the yield stress with linear and Cowper–Symonds hardening ([`YieldStress`]),
//! the safeguarded Newton solve for the plastic multiplier ([`solve_multiplier`]) and the Gauss–Lobatto
//! rule through the thickness ([`lobatto`]).

use crate::constitutive::LinearElastic;
use crate::material::Plasticity;
use nalgebra::{Matrix2, Vector3};

/// The elastic constants of a [`LinearElastic`], read back once from its behaviour (its fields are private
/// to `constitutive`): Ē from `plane`, ν from the lateral term, h₀ and k G_s h₀ from one evaluation.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Elastic {
    pub law: LinearElastic,
    /// Ē = E/(1 − ν²).
    pub plane_modulus: f64,
    pub poisson: f64,
    /// h₀.
    pub thickness: f64,
    /// k G_s h₀: T = shear · γ.
    pub shear: f64,
}

impl Elastic {
    pub fn new(law: LinearElastic) -> Self {
        let (plane_modulus, poisson, thickness, shear_stiffness) = law.moduli();
        Self { law, plane_modulus, poisson, thickness, shear: shear_stiffness * thickness }
    }
    /// C e (plane stress, tensor components).
    pub fn plane(&self, e: &Matrix2<f64>) -> Matrix2<f64> {
        self.law.plane(e)
    }
    /// C⁻¹ s = [s − ν/(1 + ν) (tr s) I] / (Ē (1 − ν)).
    pub fn compliance(&self, s: &Matrix2<f64>) -> Matrix2<f64> {
        let nu = self.poisson;
        (s - Matrix2::identity() * (nu / (1.0 + nu) * s.trace())) / (self.plane_modulus * (1.0 - nu))
    }
    /// Eigenvalues of C/Ē on the von Mises modes of [`to_modes`] (C acts on engineering-shear strain
    /// vectors there): 1 + ν, 1 − ν, (1 − ν)/2.
    pub fn modes(&self) -> [f64; 3] {
        let nu = self.poisson;
        [1.0 + nu, 1.0 - nu, 0.5 * (1.0 - nu)]
    }
    /// Thickness strain of plane stress from an elastic membrane strain: −ν/(1 − ν) tr e.
    pub fn thickness_strain(&self, e: &Matrix2<f64>) -> f64 {
        -self.poisson / (1.0 - self.poisson) * e.trace()
    }
}

/// Eigenvalues of the plane-stress von Mises matrix P (x₁₁² + x₂₂² − x₁₁x₂₂ + 3x₁₂² = Σ MISES_i y_i²) on
/// the modes y of [`to_modes`].
pub(crate) const MISES: [f64; 3] = [0.5, 1.5, 3.0];

/// Coordinates of a symmetric stress tensor on the common eigenvectors of P and of the plane-stress
/// elastic matrix (Voigt, tensor shear stress): ((s₁₁+s₂₂)/√2, (s₁₁−s₂₂)/√2, s₁₂).
pub(crate) fn to_modes(s: &Matrix2<f64>) -> Vector3<f64> {
    let r = std::f64::consts::FRAC_1_SQRT_2;
    Vector3::new(r * (s[(0, 0)] + s[(1, 1)]), r * (s[(0, 0)] - s[(1, 1)]), 0.5 * (s[(0, 1)] + s[(1, 0)]))
}

/// The inverse of [`to_modes`].
pub(crate) fn from_modes(y: &Vector3<f64>) -> Matrix2<f64> {
    let r = std::f64::consts::FRAC_1_SQRT_2;
    Matrix2::new(r * (y[0] + y[1]), y[2], y[2], r * (y[0] - y[1]))
}

/// xᵀ P y on modes.
pub(crate) fn mises(x: &Vector3<f64>, y: &Vector3<f64>) -> f64 {
    (0..3).map(|i| MISES[i] * x[i] * y[i]).sum()
}

/// Von Mises equivalent of a plane strain rate with isochoric thickness rate ε̇₃₃ = −(ε̇₁₁ + ε̇₂₂):
/// √(2/3 ė:ė) = (2/√3) √(ε̇₁₁² + ε̇₂₂² + ε̇₁₁ε̇₂₂ + ε̇₁₂²); equals ε̇₁₁ in uniaxial plastic flow.
pub(crate) fn equivalent_rate(e: &Matrix2<f64>) -> f64 {
    let (a, b, s) = (e[(0, 0)], e[(1, 1)], 0.5 * (e[(0, 1)] + e[(1, 0)]));
    2.0 / 3f64.sqrt() * (a * a + b * b + a * b + s * s).max(0.0).sqrt()
}

/// The logarithmic (Hencky) membrane strain E = ½ ln C of C = I + 2ε, kept in C's eigenbasis.
#[derive(Clone, Copy, Debug)]
pub(crate) struct LogStrain {
    /// Columns: unit eigenvectors of C (the first for the larger eigenvalue).
    rot: Matrix2<f64>,
    c: [f64; 2],
    /// dE/dε in the eigenbasis: Ẽ̇_ij = g_ij ε̃̇_ij with g_ii = 1/c_i, g₁₂ = (ln c₁ − ln c₂)/(c₁ − c₂).
    g: Matrix2<f64>,
}

impl LogStrain {
    /// Smallest eigenvalue of C accepted; a fibre compressed below 10⁻⁴ of its length is clamped there
    /// (no physical state reaches it).
    const FLOOR: f64 = 1e-8;

    pub fn new(eps: &Matrix2<f64>) -> Self {
        let (a, b) = (1.0 + 2.0 * eps[(0, 0)], 1.0 + 2.0 * eps[(1, 1)]);
        let o = eps[(0, 1)] + eps[(1, 0)]; // C₁₂ = 2ε₁₂
        let mean = 0.5 * (a + b);
        let rad = (0.5 * (a - b)).hypot(o);
        let theta = 0.5 * o.atan2(0.5 * (a - b));
        let (s, co) = theta.sin_cos();
        let rot = Matrix2::new(co, -s, s, co);
        let c = [(mean + rad).max(Self::FLOOR), (mean - rad).max(Self::FLOOR)];
        let g12 = Self::log_slope(c[0], c[1]);
        Self { rot, c, g: Matrix2::new(1.0 / c[0], g12, g12, 1.0 / c[1]) }
    }
    /// (ln c₁ − ln c₂)/(c₁ − c₂), by its series (1/m)(1 + t²/3 + t⁴/5), t = (c₁ − c₂)/(c₁ + c₂),
    /// m = (c₁ + c₂)/2 when the eigenvalues nearly coincide (truncation t⁶/7 < 10⁻²⁵ there).
    fn log_slope(c1: f64, c2: f64) -> f64 {
        let m = 0.5 * (c1 + c2);
        let t = 0.5 * (c1 - c2) / m;
        if t.abs() < 1e-4 {
            let t2 = t * t;
            (1.0 + t2 / 3.0 + t2 * t2 / 5.0) / m
        } else {
            (c1.ln() - c2.ln()) / (c1 - c2)
        }
    }
    /// E = ½ ln C.
    pub fn strain(&self) -> Matrix2<f64> {
        let d = Matrix2::new(0.5 * self.c[0].ln(), 0.0, 0.0, 0.5 * self.c[1].ln());
        self.rot * d * self.rot.transpose()
    }
    /// Ė from the Green–Lagrange rate ε̇.
    pub fn rate(&self, eps_rate: &Matrix2<f64>) -> Matrix2<f64> {
        self.through(eps_rate)
    }
    /// The stress S conjugate to ε for a stress τ conjugate to E: S = τ : dE/dε (the same map as
    /// [`LogStrain::rate`], dE/dε being self-adjoint).
    pub fn green_lagrange_stress(&self, tau: &Matrix2<f64>) -> Matrix2<f64> {
        self.through(tau)
    }
    fn through(&self, x: &Matrix2<f64>) -> Matrix2<f64> {
        let sym = 0.5 * (x + x.transpose());
        let local = (self.rot.transpose() * sym * self.rot).component_mul(&self.g);
        self.rot * local * self.rot.transpose()
    }
}

/// The current yield stress σy = R (σy0 + H p) with p = p_n + μ σy/Ē (the plastic-work-equivalent
/// increment of a return with multiplier μ): σy(μ) = a/(1 − b μ), a = R(σy0 + H p_n), b = R H/Ē.
#[derive(Clone, Copy, Debug)]
pub(crate) struct YieldStress {
    pub a: f64,
    pub b: f64,
}

impl YieldStress {
    /// `factor` is the Cowper–Symonds factor R = 1 + (ε̇/D)^(1/q) (1 without rate hardening).
    pub fn new(plasticity: &Plasticity, plane_modulus: f64, p: f64, factor: f64) -> Self {
        let a = factor * (plasticity.yield_stress + plasticity.hardening * p);
        Self { a, b: factor * plasticity.hardening / plane_modulus }
    }
    /// σy and dσy/dμ at multiplier μ.
    pub fn at(&self, mu: f64) -> (f64, f64) {
        let y = self.a / (1.0 - self.b * mu);
        (y, self.b * y * y / self.a)
    }
}

/// The Cowper–Symonds factor 1 + (ε̇/D)^(1/q) at equivalent rate `rate` (1 without rate hardening).
pub(crate) fn rate_factor(plasticity: &Plasticity, rate: f64) -> f64 {
    match plasticity.rate {
        Some(cs) if rate > 0.0 => 1.0 + (rate / cs.d).powf(1.0 / cs.q),
        _ => 1.0,
    }
}

/// Relative tolerance of the consistency condition √Φ = σy at the end of a return (|f| = |Φ/σy² − 1| is
/// then below 2·10⁻¹³ plus rounding; the tests check 10⁻¹⁰).
pub(crate) const RETURN_TOL: f64 = 1e-13;

/// The plastic multiplier μ ≥ 0 with √Φ(μ) = σy(μ), for `phi(μ)` = (√Φ, d√Φ/dμ), √Φ decreasing, and
/// √Φ(0) > σy(0): Newton from μ = 0 inside a bracket kept by bisection; `guess` starts the bracket search
/// (doubled until √Φ ≤ σy, kept below the pole 1/b of σy(μ)).
pub(crate) fn solve_multiplier(phi: impl Fn(f64) -> (f64, f64), yield_stress: &YieldStress, guess: f64) -> f64 {
    let g = |mu: f64| {
        let (s, ds) = phi(mu);
        let (y, dy) = yield_stress.at(mu);
        (s - y, ds - dy, y)
    };
    let pole = if yield_stress.b > 0.0 { 1.0 / yield_stress.b } else { f64::INFINITY };
    let (mut lo, mut hi) = (0.0, guess.max(1e-300).min(0.5 * pole));
    for _ in 0..400 {
        if g(hi).0 <= 0.0 {
            break;
        }
        lo = hi;
        hi = if pole.is_finite() { (2.0 * hi).min(0.5 * (hi + pole)) } else { 2.0 * hi };
    }
    let mut mu = lo;
    for _ in 0..200 {
        let (r, dr, y) = g(mu);
        if r.abs() <= RETURN_TOL * y {
            return mu;
        }
        if r > 0.0 {
            lo = mu;
        } else {
            hi = mu;
        }
        let newton = mu - r / dr;
        mu = if dr < 0.0 && newton > lo && newton < hi { newton } else { 0.5 * (lo + hi) };
        if hi - lo <= 4.0 * f64::EPSILON * hi {
            return mu;
        }
    }
    mu
}

/// The n-point Gauss–Lobatto rule on [−1, 1] (n ≥ 2): nodes ±1 and the roots of P′_{n−1}, weights
/// 2/(n(n − 1) P_{n−1}(ζ)²) (Abramowitz & Stegun 25.4.32); exact for polynomials of degree 2n − 3.
pub(crate) fn lobatto(n: usize) -> Vec<(f64, f64)> {
    assert!(n >= 2, "a Gauss–Lobatto rule needs at least 2 points");
    let order = n - 1;
    let legendre = |x: f64| {
        // (P_{order−1}(x), P_order(x)) by the three-term recurrence
        let (mut p0, mut p1) = (1.0, x);
        for k in 2..=order {
            let p2 = ((2 * k - 1) as f64 * x * p1 - (k - 1) as f64 * p0) / k as f64;
            p0 = p1;
            p1 = p2;
        }
        (p0, p1)
    };
    (0..n)
        .map(|k| {
            // Chebyshev–Gauss–Lobatto start, Newton on (1 − x²) P′_N = N (P_{N−1} − x P_N)
            let mut x: f64 = (std::f64::consts::PI * k as f64 / order as f64).cos();
            if k > 0 && k < order {
                for _ in 0..100 {
                    let (pm, p) = legendre(x);
                    let dx = (x * p - pm) / (n as f64 * p);
                    x -= dx;
                    if dx.abs() < 1e-16 {
                        break;
                    }
                }
            }
            let p = legendre(x).1;
            (x, 2.0 / ((order * n) as f64 * p * p))
        })
        .collect()
}
