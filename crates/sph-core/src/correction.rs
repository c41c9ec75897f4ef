//! First-order corrected kernel gradients (the linear-exact, MLS-type correction behind MLSPH).
//!
//! A plain SPH gradient ∇f_i ≈ Σ_j V_j (f_j − f_i) ∇_i W_ij is exact for constants but not for linear fields
//! once the neighbourhood is irregular or truncated (free surfaces, walls). With
//! B_i = Σ_j V_j ∇_i W_ij ⊗ (x_j − x_i) the corrected gradient ∇̃_i W_ij = B_i⁻¹ ∇_i W_ij makes
//! Σ_j V_j (f_j − f_i) ∇̃_i W_ij = ∇f exactly for every linear f (Randles & Libersky 1996; Bonet & Lok 1999;
//! it coincides with the gradient of a linear moving-least-squares fit at x_i).
//! In 2-D the z row and column of B are set to the identity.

use crate::{Mat3, Vec3};

/// Why a correction matrix could not be formed.
#[derive(Clone, Copy, Debug, PartialEq, thiserror::Error)]
pub enum CorrectionError {
    /// Too few, or collinear/coplanar, neighbours: the moment matrix has no stable inverse.
    #[error("neighbourhood is degenerate (moment-matrix condition estimate {condition:.3e})")]
    Degenerate { condition: f64 },
}

/// Accumulates B_i = Σ_j V_j ∇_i W_ij ⊗ (x_j − x_i) over a particle's neighbours.
#[derive(Clone, Copy, Debug)]
pub struct MomentMatrix {
    b: Mat3,
    dim: usize,
}

impl MomentMatrix {
    pub fn new(dim: usize) -> Self {
        Self { b: Mat3::zeros(), dim }
    }

    /// Add neighbour j: `grad` = ∇_i W(x_i − x_j), `xji` = x_j − x_i, `vj` = its volume.
    #[inline]
    pub fn add(&mut self, vj: f64, grad: &Vec3, xji: &Vec3) {
        self.b += (grad * vj) * xji.transpose();
    }

    /// The accumulated matrix (before inversion).
    pub fn matrix(&self) -> Mat3 {
        let mut b = self.b;
        if self.dim == 2 {
            for k in 0..3 {
                b[(2, k)] = 0.0;
                b[(k, 2)] = 0.0;
            }
            b[(2, 2)] = 1.0;
        }
        b
    }

    /// L_i = B_i⁻¹, refusing neighbourhoods whose condition estimate exceeds `max_condition`.
    pub fn inverse(&self, max_condition: f64) -> Result<Mat3, CorrectionError> {
        let b = self.matrix();
        let norm1 = |m: &Mat3| (0..3).map(|c| m.column(c).abs().sum()).fold(0.0, f64::max);
        match b.try_inverse() {
            Some(inv) => {
                let condition = norm1(&b) * norm1(&inv);
                if condition.is_finite() && condition <= max_condition {
                    Ok(inv)
                } else {
                    Err(CorrectionError::Degenerate { condition })
                }
            }
            None => Err(CorrectionError::Degenerate { condition: f64::INFINITY }),
        }
    }
}

/// Default bound on the condition estimate of B before the correction is refused.
pub const DEFAULT_MAX_CONDITION: f64 = 1e8;

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kernel::{Kernel, KernelKind};
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// A perturbed, non-uniformly stretched cloud in [0,1]^dim: free surfaces on every side.
    fn cloud(dim: usize, n: usize, seed: u64) -> (Vec<Vec3>, Vec<f64>, f64) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let dx = 1.0 / n as f64;
        let mut pts = Vec::new();
        let nz = if dim == 3 { n } else { 1 };
        for k in 0..nz {
            for j in 0..n {
                for i in 0..n {
                    let mut p =
                        Vec3::new(i as f64 + 0.5, j as f64 + 0.5, if dim == 3 { k as f64 + 0.5 } else { 0.0 }) * dx;
                    for c in 0..dim {
                        p[c] += rng.random_range(-0.3..0.3) * dx;
                        // stretch: spacing varies by a factor ~2 across the cloud
                        p[c] = p[c] + 0.35 * p[c] * p[c];
                    }
                    pts.push(p);
                }
            }
        }
        let vol = vec![dx.powi(dim as i32) * 1.4; pts.len()];
        (pts, vol, 1.3 * dx * 1.35)
    }

    #[test]
    fn corrected_gradient_is_exact_for_linear_fields() {
        for (dim, n) in [(2, 20), (3, 9)] {
            for kind in [KernelKind::CubicSpline, KernelKind::WendlandC2] {
                let k = Kernel::new(kind, dim);
                let (pts, vol, h) = cloud(dim, n, 7 + dim as u64);
                let a = if dim == 3 { Vec3::new(1.7, -0.4, 2.3) } else { Vec3::new(1.7, -0.4, 0.0) };
                let f = |x: &Vec3| a.dot(x) + 0.9;
                let mut worst_plain: f64 = 0.0;
                for (i, xi) in pts.iter().enumerate() {
                    let mut m = MomentMatrix::new(dim);
                    let mut raw = Vec3::zeros();
                    for (j, xj) in pts.iter().enumerate() {
                        let r = (xi - xj).norm();
                        if j == i || r >= k.radius(h) {
                            continue;
                        }
                        let g = k.grad(xi - xj, h);
                        m.add(vol[j], &g, &(xj - xi));
                        raw += g * (vol[j] * (f(xj) - f(xi)));
                    }
                    let l = m.inverse(DEFAULT_MAX_CONDITION).expect("well-posed neighbourhood");
                    let grad = l * raw;
                    assert!((grad - a).norm() < 1e-10 * a.norm(), "{dim}-D particle {i}: {grad:?} vs {a:?}");
                    worst_plain = worst_plain.max((raw - a).norm() / a.norm());
                }
                // The uncorrected estimate is far off at the free surface: the correction matters.
                assert!(worst_plain > 0.2, "plain SPH gradient unexpectedly accurate ({worst_plain})");
            }
        }
    }

    #[test]
    fn degenerate_neighbourhood_is_refused() {
        let k = Kernel::new(KernelKind::CubicSpline, 3);
        let h = 1.0;
        let xi = Vec3::zeros();
        let mut m = MomentMatrix::new(3);
        for t in [-1.0, -0.5, 0.5, 1.0] {
            let xj = Vec3::new(t, 0.0, 0.0); // collinear
            m.add(1.0, &k.grad(xi - xj, h), &(xj - xi));
        }
        assert!(matches!(m.inverse(DEFAULT_MAX_CONDITION), Err(CorrectionError::Degenerate { .. })));
    }
}
