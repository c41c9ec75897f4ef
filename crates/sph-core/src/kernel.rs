//! Smoothing kernels W(r, h) with support radius 2h, in 2-D and 3-D.
//!
//! The cubic spline is eq. (1) of Combescure, Maurel & Potapov (2008): with q = r/h,
//! W = σ (1 − 3/2 q² + 3/4 q³) for q < 1, σ/4 (2 − q)³ for 1 ≤ q < 2, 0 beyond, σ = 1/(π h³) in 3-D
//! and 10/(7π h²) in 2-D. Wendland C2 (Wendland 1995, scaled to the same 2h support) is
//! W = σ (1 − q/2)⁴ (2q + 1), σ = 21/(16π h³) in 3-D and 7/(4π h²) in 2-D.

use crate::Vec3;
use std::f64::consts::PI;

/// Which kernel function.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum KernelKind {
    /// Cubic B-spline (M4), the paper's eq. (1).
    CubicSpline,
    /// Wendland C2: smoother, no pairing instability, slightly wider effective support.
    WendlandC2,
}

impl KernelKind {
    /// Parse the name used in scenario files.
    pub fn from_name(name: &str) -> Option<Self> {
        match name {
            "cubic_spline" => Some(Self::CubicSpline),
            "wendland_c2" => Some(Self::WendlandC2),
            _ => None,
        }
    }
    /// The scenario-file name of this kernel.
    pub fn name(self) -> &'static str {
        match self {
            Self::CubicSpline => "cubic_spline",
            Self::WendlandC2 => "wendland_c2",
        }
    }
}

/// A kernel of a given kind and spatial dimension (2 or 3).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Kernel {
    kind: KernelKind,
    dim: usize,
    /// Normalisation σ·h^dim, so that σ = norm / h^dim.
    norm: f64,
}

impl Kernel {
    /// Support radius in units of h.
    pub const SUPPORT: f64 = 2.0;

    /// # Panics
    /// If `dim` is not 2 or 3.
    pub fn new(kind: KernelKind, dim: usize) -> Self {
        let norm = match (kind, dim) {
            (KernelKind::CubicSpline, 2) => 10.0 / (7.0 * PI),
            (KernelKind::CubicSpline, 3) => 1.0 / PI,
            (KernelKind::WendlandC2, 2) => 7.0 / (4.0 * PI),
            (KernelKind::WendlandC2, 3) => 21.0 / (16.0 * PI),
            _ => panic!("kernels exist in 2-D and 3-D, not in {dim}-D"),
        };
        Self { kind, dim, norm }
    }

    pub fn kind(&self) -> KernelKind {
        self.kind
    }
    pub fn dim(&self) -> usize {
        self.dim
    }
    /// Support radius 2h.
    #[inline]
    pub fn radius(&self, h: f64) -> f64 {
        Self::SUPPORT * h
    }

    #[inline]
    fn sigma(&self, h: f64) -> f64 {
        if self.dim == 3 {
            self.norm / (h * h * h)
        } else {
            self.norm / (h * h)
        }
    }

    /// Kernel value at distance `r`.
    #[inline]
    pub fn w(&self, r: f64, h: f64) -> f64 {
        let q = r / h;
        if q >= 2.0 {
            return 0.0;
        }
        let s = self.sigma(h);
        match self.kind {
            KernelKind::CubicSpline => {
                if q < 1.0 {
                    s * (1.0 - 1.5 * q * q + 0.75 * q * q * q)
                } else {
                    let t = 2.0 - q;
                    s * 0.25 * t * t * t
                }
            }
            KernelKind::WendlandC2 => {
                let t = 1.0 - 0.5 * q;
                let t2 = t * t;
                s * t2 * t2 * (2.0 * q + 1.0)
            }
        }
    }

    /// dW/dr at distance `r` (≤ 0 inside the support, 0 outside).
    #[inline]
    pub fn dw_dr(&self, r: f64, h: f64) -> f64 {
        let q = r / h;
        if q >= 2.0 {
            return 0.0;
        }
        let s = self.sigma(h) / h;
        match self.kind {
            KernelKind::CubicSpline => {
                if q < 1.0 {
                    s * (-3.0 * q + 2.25 * q * q)
                } else {
                    let t = 2.0 - q;
                    -s * 0.75 * t * t
                }
            }
            KernelKind::WendlandC2 => {
                // d/dq [(1 − q/2)^4 (2q + 1)] = −5 q (1 − q/2)^3
                let t = 1.0 - 0.5 * q;
                -s * 5.0 * q * t * t * t
            }
        }
    }

    /// (dW/dr)/r, so that ∇_i W(x_i − x_j) = (x_i − x_j) × this; 0 at r ≈ 0 (as [`Kernel::grad_with_r`]).
    #[inline]
    pub fn grad_factor(&self, r: f64, h: f64) -> f64 {
        if r <= 1e-14 * h {
            return 0.0;
        }
        self.dw_dr(r, h) / r
    }

    /// ∇_i W(x_i − x_j) for `rij = x_i − x_j` whose length `r` is already known.
    #[inline]
    pub fn grad_with_r(&self, rij: Vec3, r: f64, h: f64) -> Vec3 {
        if r <= 1e-14 * h {
            return Vec3::zeros();
        }
        rij * (self.dw_dr(r, h) / r)
    }

    /// ∇_i W(x_i − x_j) for `rij = x_i − x_j`.
    #[inline]
    pub fn grad(&self, rij: Vec3, h: f64) -> Vec3 {
        let r = rij.norm();
        if r <= 1e-14 * h {
            return Vec3::zeros();
        }
        rij * (self.dw_dr(r, h) / r)
    }
}

/// A kernel at a fixed smoothing length, with its constants worked out once: the same values as
/// [`Kernel::w`] and [`Kernel::grad_factor`] up to round-off, with no division in W and at most one in
/// (dW/dr)/r, for inner loops that evaluate it at every neighbour pair.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ScaledKernel {
    kind: KernelKind,
    h: f64,
    inv_h: f64,
    /// σ
    s: f64,
    /// σ/h²
    s_g: f64,
}

impl Kernel {
    /// This kernel at smoothing length `h`.
    pub fn at(&self, h: f64) -> ScaledKernel {
        let s = self.sigma(h);
        ScaledKernel { kind: self.kind, h, inv_h: 1.0 / h, s, s_g: s / (h * h) }
    }
}

impl ScaledKernel {
    pub fn h(&self) -> f64 {
        self.h
    }

    /// W at distance `r`.
    #[inline]
    pub fn w(&self, r: f64) -> f64 {
        let q = r * self.inv_h;
        if q >= 2.0 {
            return 0.0;
        }
        match self.kind {
            KernelKind::CubicSpline => {
                if q < 1.0 {
                    self.s * (1.0 - q * q * (1.5 - 0.75 * q))
                } else {
                    let t = 2.0 - q;
                    self.s * 0.25 * t * t * t
                }
            }
            KernelKind::WendlandC2 => {
                let t = 1.0 - 0.5 * q;
                let t2 = t * t;
                self.s * t2 * t2 * (2.0 * q + 1.0)
            }
        }
    }

    /// (dW/dr)/r at distance `r`, 0 at r ≈ 0 and outside the support: ∇_i W(x_i − x_j) = (x_i − x_j) × this.
    #[inline]
    pub fn grad_factor(&self, r: f64) -> f64 {
        let q = r * self.inv_h;
        if q >= 2.0 || q <= 1e-14 {
            return 0.0;
        }
        match self.kind {
            // dW/dr = σ/h (−3q + 9/4 q²) for q < 1, −σ/h · 3/4 (2 − q)² beyond; r = q h
            KernelKind::CubicSpline => {
                if q < 1.0 {
                    self.s_g * (2.25 * q - 3.0)
                } else {
                    let t = 2.0 - q;
                    -self.s_g * 0.75 * t * t / q
                }
            }
            // dW/dr = −5 σ/h q (1 − q/2)³
            KernelKind::WendlandC2 => {
                let t = 1.0 - 0.5 * q;
                -self.s_g * 5.0 * t * t * t
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lattice_sum(k: &Kernel, h: f64, dx: f64) -> f64 {
        let n = (2.0 * h / dx).ceil() as i64 + 1;
        let mut s = 0.0;
        let zr = if k.dim() == 3 { -n..=n } else { 0..=0 };
        for iz in zr {
            for iy in -n..=n {
                for ix in -n..=n {
                    let r = Vec3::new(ix as f64, iy as f64, iz as f64) * dx;
                    s += k.w(r.norm(), h);
                }
            }
        }
        s * dx.powi(k.dim() as i32)
    }

    #[test]
    fn kernels_integrate_to_one() {
        for kind in [KernelKind::CubicSpline, KernelKind::WendlandC2] {
            for dim in [2, 3] {
                let k = Kernel::new(kind, dim);
                let h = 0.37;
                let s = lattice_sum(&k, h, h / 12.0);
                assert!((s - 1.0).abs() <= 1e-3, "{kind:?} {dim}-D integrates to {s}");
            }
        }
    }

    #[test]
    fn zero_outside_support_and_continuous_at_edges() {
        for kind in [KernelKind::CubicSpline, KernelKind::WendlandC2] {
            for dim in [2, 3] {
                let k = Kernel::new(kind, dim);
                let h = 0.5;
                for r in [1.0, 1.0 + 1e-12, 1.5, 10.0] {
                    assert_eq!(k.w(r, h), 0.0);
                    assert_eq!(k.dw_dr(r, h), 0.0);
                }
                assert!(k.w(1.0 - 1e-9, h) < 1e-20);
                // continuity of the cubic spline at q = 1
                let a = k.w(h * (1.0 - 1e-10), h);
                let b = k.w(h * (1.0 + 1e-10), h);
                assert!((a - b).abs() < 1e-8 * a);
            }
        }
    }

    #[test]
    fn derivative_matches_finite_difference() {
        for kind in [KernelKind::CubicSpline, KernelKind::WendlandC2] {
            let k = Kernel::new(kind, 3);
            let h = 0.2;
            for i in 1..40 {
                let r = 2.0 * h * i as f64 / 40.0;
                let e = 1e-7;
                let fd = (k.w(r + e, h) - k.w(r - e, h)) / (2.0 * e);
                let an = k.dw_dr(r, h);
                assert!((fd - an).abs() < 1e-5 * k.w(0.0, h) / h, "{kind:?} r={r}: {fd} vs {an}");
            }
        }
    }

    #[test]
    fn scaled_kernel_agrees_with_the_kernel() {
        for kind in [KernelKind::CubicSpline, KernelKind::WendlandC2] {
            for dim in [2, 3] {
                let k = Kernel::new(kind, dim);
                let h = 0.0371;
                let sk = k.at(h);
                for i in 0..=420 {
                    let r = 2.1 * h * i as f64 / 420.0;
                    let (w, f) = (k.w(r, h), k.grad_factor(r, h));
                    assert!((sk.w(r) - w).abs() <= 1e-13 * k.w(0.0, h), "{kind:?} {dim}-D W at r = {r}");
                    let scale = k.dw_dr(h, h).abs() / h;
                    assert!((sk.grad_factor(r) - f).abs() <= 1e-12 * scale, "{kind:?} {dim}-D dW/dr/r at r = {r}");
                }
            }
        }
    }

    #[test]
    fn gradient_is_antisymmetric_and_radial() {
        let k = Kernel::new(KernelKind::CubicSpline, 3);
        let h = 0.1;
        let rij = Vec3::new(0.03, -0.05, 0.07);
        let g = k.grad(rij, h);
        let g2 = k.grad(-rij, h);
        assert_eq!(g, -g2);
        assert!(g.cross(&rij).norm() < 1e-12 * g.norm() * rij.norm());
        assert!(g.dot(&rij) < 0.0, "the kernel decreases outwards");
        assert_eq!(k.grad(Vec3::zeros(), h), Vec3::zeros());
    }
}
