//! Moving-least-squares (MLS) shape functions on the shell's mid-surface, with a linear basis in the two
//! tangent coordinates of a point's initial local frame (the paper's MLSPH interpolation).
//!
//! At an evaluation point ξ = 0 with neighbours at tangent coordinates ξ_j and kernel weights w_j,
//! with the shifted basis p(y) = (1, y₁, y₂) and y_j = ξ_j − ξ:
//!
//! A(ξ) = Σ_j w_j p(y_j) p(y_j)ᵀ,   Φ_j(ξ) = e₁ᵀ A⁻¹ p(y_j) w_j,
//!
//! ∂Φ_j/∂ξ_α = e₁ᵀ [ −A⁻¹ A_{,α} A⁻¹ p_j w_j − A⁻¹ e_{α+1} w_j + A⁻¹ p_j w_{j,α} ],
//! A_{,α} = Σ_j [ w_{j,α} p_j p_jᵀ − w_j (e_{α+1} p_jᵀ + p_j e_{α+1}ᵀ) ].
//!
//! These reproduce constants and linear functions of ξ exactly (values and gradients), which the tests
//! check along with a finite-difference check of the gradients.

use nalgebra::{Matrix3, Vector3};

/// One neighbour of an evaluation point, as the MLS fit sees it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MlsInput {
    /// Tangent coordinates relative to the evaluation point.
    pub xi: [f64; 2],
    /// Kernel weight w_j at the evaluation point.
    pub w: f64,
    /// ∂w_j/∂ξ_α (derivative with respect to the evaluation point's position).
    pub dw: [f64; 2],
}

/// Value and tangent gradient of one shape function at the evaluation point.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Shape {
    pub phi: f64,
    pub dphi: [f64; 2],
}

/// Why an MLS fit failed.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum MlsError {
    #[error("only {0} neighbour(s) carry weight: a linear MLS fit needs at least 3 that are not collinear")]
    TooFew(usize),
    #[error("the neighbours are (nearly) collinear: moment-matrix condition number {0:.2e}")]
    Degenerate(f64),
}

/// Condition number above which a fit is refused.
pub const MAX_CONDITION: f64 = 1e8;

/// Shape functions of every input neighbour at ξ = 0, in input order.
pub fn shape_functions(inputs: &[MlsInput]) -> Result<Vec<Shape>, MlsError> {
    shape_functions_within(inputs, MAX_CONDITION)
}

/// The same, refused above the condition number `max_condition` (a neighbour of weight and weight
/// gradient 0 gets Φ = 0 and ∇Φ = 0 exactly and does not enter the fit: the refit of a cut support).
pub fn shape_functions_within(inputs: &[MlsInput], max_condition: f64) -> Result<Vec<Shape>, MlsError> {
    let weighted = inputs.iter().filter(|n| n.w > 0.0).count();
    if weighted < 3 {
        return Err(MlsError::TooFew(weighted));
    }
    let p = |n: &MlsInput| Vector3::new(1.0, n.xi[0], n.xi[1]);
    let e = [Vector3::new(0.0, 1.0, 0.0), Vector3::new(0.0, 0.0, 1.0)];
    let mut a = Matrix3::zeros();
    let mut da = [Matrix3::zeros(); 2];
    for n in inputs {
        let pj = p(n);
        let ppt = pj * pj.transpose();
        a += ppt * n.w;
        for al in 0..2 {
            da[al] += ppt * n.dw[al] - (e[al] * pj.transpose() + pj * e[al].transpose()) * n.w;
        }
    }
    // the scale of A's entries differs by the squared spacing: compare the condition of the scaled matrix
    let s = (a[(1, 1)] + a[(2, 2)]).max(f64::MIN_POSITIVE) / a[(0, 0)].max(f64::MIN_POSITIVE);
    let scale = Matrix3::from_diagonal(&Vector3::new(1.0, 1.0 / s.sqrt(), 1.0 / s.sqrt()));
    let eig = (scale * a * scale).symmetric_eigenvalues();
    let (lo, hi) = (eig.min(), eig.max());
    let cond = if lo > 0.0 { hi / lo } else { f64::INFINITY };
    // written so that a NaN condition number is refused too
    #[allow(clippy::neg_cmp_op_on_partial_ord)]
    if !(cond < max_condition) {
        return Err(MlsError::Degenerate(cond));
    }
    let ainv = a.try_inverse().ok_or(MlsError::Degenerate(cond))?;
    // row vector e₁ᵀ A⁻¹ and its derivatives
    let r0 = ainv.row(0).transpose();
    let dr: [Vector3<f64>; 2] = [-(ainv * da[0] * ainv).row(0).transpose(), -(ainv * da[1] * ainv).row(0).transpose()];
    Ok(inputs
        .iter()
        .map(|n| {
            let pj = p(n);
            let phi = r0.dot(&pj) * n.w;
            let mut dphi = [0.0; 2];
            for al in 0..2 {
                dphi[al] = dr[al].dot(&pj) * n.w - r0.dot(&e[al]) * n.w + r0.dot(&pj) * n.dw[al];
            }
            Shape { phi, dphi }
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use sph_core::kernel::{Kernel, KernelKind};

    /// Inputs for points `pts` seen from evaluation point `at`, with a 2-D cubic spline of length h.
    fn inputs(pts: &[[f64; 2]], at: [f64; 2], h: f64) -> Vec<MlsInput> {
        let k = Kernel::new(KernelKind::CubicSpline, 2);
        pts.iter()
            .map(|q| {
                let xi = [q[0] - at[0], q[1] - at[1]];
                let r = (xi[0] * xi[0] + xi[1] * xi[1]).sqrt();
                let dwdr = k.dw_dr(r, h);
                let dw = if r > 0.0 { [-dwdr * xi[0] / r, -dwdr * xi[1] / r] } else { [0.0; 2] };
                MlsInput { xi, w: k.w(r, h), dw }
            })
            .collect()
    }

    fn cloud() -> Vec<[f64; 2]> {
        // a perturbed lattice with a free edge at x = 0
        let mut v = Vec::new();
        for i in 0..6 {
            for j in -3..4 {
                let (x, y) = (i as f64 * 0.1, j as f64 * 0.1);
                let d = ((i * 7 + j * 13) as f64).sin() * 0.02;
                v.push([x + d, y - 0.7 * d]);
            }
        }
        v
    }

    #[test]
    fn reproduces_linear_fields_and_their_gradients() {
        let pts = cloud();
        for at in [[0.0, 0.0], [0.23, 0.07], [0.05, -0.21]] {
            let inp = inputs(&pts, at, 0.12);
            let s = shape_functions(&inp).unwrap();
            let f = |x: f64, y: f64| 2.0 - 3.0 * x + 5.0 * y;
            let (mut val, mut g) = (0.0, [0.0; 2]);
            for (n, sh) in inp.iter().zip(&s) {
                let fx = f(n.xi[0] + at[0], n.xi[1] + at[1]);
                val += sh.phi * fx;
                g[0] += sh.dphi[0] * fx;
                g[1] += sh.dphi[1] * fx;
            }
            assert!((val - f(at[0], at[1])).abs() < 1e-12, "{val}");
            assert!((g[0] + 3.0).abs() < 1e-10 && (g[1] - 5.0).abs() < 1e-10, "{g:?}");
        }
    }

    #[test]
    fn gradients_match_finite_differences() {
        let pts = cloud();
        let (at, h, eps) = ([0.21, 0.03], 0.12, 1e-6);
        let s = shape_functions(&inputs(&pts, at, h)).unwrap();
        for al in 0..2 {
            let mut ap = at;
            let mut am = at;
            ap[al] += eps;
            am[al] -= eps;
            let sp = shape_functions(&inputs(&pts, ap, h)).unwrap();
            let sm = shape_functions(&inputs(&pts, am, h)).unwrap();
            for j in 0..pts.len() {
                let fd = (sp[j].phi - sm[j].phi) / (2.0 * eps);
                assert!((fd - s[j].dphi[al]).abs() < 1e-6 * (1.0 + fd.abs()), "j {j}: {fd} vs {}", s[j].dphi[al]);
            }
        }
    }

    #[test]
    fn collinear_neighbours_are_refused() {
        let pts: Vec<[f64; 2]> = (0..5).map(|i| [i as f64 * 0.1, 0.0]).collect();
        assert!(matches!(shape_functions(&inputs(&pts, [0.1, 0.0], 0.1)), Err(MlsError::Degenerate(_))));
        assert!(matches!(shape_functions(&inputs(&pts[..2], [0.0, 0.0], 0.1)), Err(MlsError::TooFew(2))));
    }
}
