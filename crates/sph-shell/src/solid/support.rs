//! Where a solid's stress points sit and what each one sees: its support (the particles within 2h of it in
//! the reference configuration) and the gradient weights of a linear moving-least-squares fit there, built
//! once on the initial positions (`docs/theory/solid.md` §2 and §4).
//!
//! At a point x_p with neighbours at y_j = X_j − x_p, weights w_j = V_j W(|y_j|, h) (the cubic spline of
//! eq. 1) and the basis p(y) = (1, y), the fit f ≈ a₀ + a·y minimises Σ_j w_j (f_j − a₀ − a·y_j)², so that
//!
//! A = Σ_j w_j p_j p_jᵀ,   (a₀, a) = A⁻¹ Σ_j w_j p_j f_j,   ∇f(x_p) ≈ a = Σ_j G_j f_j,   G_j = [A⁻¹ p_j w_j]_{1..d}.
//!
//! Because A e₀ = Σ_j w_j p_j, these weights satisfy Σ_j G_j = 0 and Σ_j X_j ⊗ G_j = I exactly: the gradient
//! of any linear field is exact at any point, at a free surface as inside (the first-order corrected
//! gradient of `sph_core::correction`, at points that need not be particles). In 2-D the basis is (1, y₁, y₂).

use rayon::prelude::*;
use sph_core::grid::{GridConfig, NeighborGrid};
use sph_core::kernel::{Kernel, KernelKind};
use sph_core::Vec3;

/// Why a solid's supports cannot be built.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum SolidError {
    #[error(
        "stress point {point} (at {x:.4e}, {y:.4e}, {z:.4e}) sees {neighbours} particle(s) whose linear fit is \
         degenerate (moment-matrix condition {condition:.2e}); refine the spacing where the body is thin, or raise \
         the smoothing ratio"
    )]
    Degenerate { point: usize, x: f64, y: f64, z: f64, neighbours: usize, condition: f64 },
    #[error("{0}")]
    Invalid(String),
}

/// The largest condition number of a support's (scaled) moment matrix that is accepted.
pub const MAX_CONDITION: f64 = 1e6;

/// The stress points of a body, `per_particle` consecutive ones for each particle (particle i owns points
/// i·k … i·k + k − 1): their positions in the reference configuration and their weights (volumes).
#[derive(Clone, Debug, PartialEq)]
pub struct Sites {
    pub position: Vec<Vec3>,
    pub weight: Vec<f64>,
    pub per_particle: usize,
}

/// The offset of the Gauss points of a two-point rule on a cell of side a: ±a/(2√3).
const GAUSS: f64 = 0.288_675_134_594_812_9;

/// The stress points of particles at `x0` with volumes `volume`: with `stress_points`, the 2^d Gauss points
/// of each particle's cell (the cube of side V^(1/d) around it), each with an equal share of its volume;
/// without, the particles themselves (nodal integration).
pub fn sites(x0: &[Vec3], volume: &[f64], dim: usize, stress_points: bool) -> Sites {
    if !stress_points {
        return Sites { position: x0.to_vec(), weight: volume.to_vec(), per_particle: 1 };
    }
    let k = 1usize << dim;
    let mut position = Vec::with_capacity(k * x0.len());
    let mut weight = Vec::with_capacity(k * x0.len());
    for (x, &v) in x0.iter().zip(volume) {
        let a = v.powf(1.0 / dim as f64) * GAUSS;
        for s in 0..k {
            let mut o = Vec3::zeros();
            for axis in 0..dim {
                o[axis] = if s >> axis & 1 == 0 { -a } else { a };
            }
            position.push(x + o);
            weight.push(v / k as f64);
        }
    }
    Sites { position, weight, per_particle: k }
}

/// One particle of a stress point's support and its gradient weight G_j (z = 0 in 2-D).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Entry {
    pub particle: u32,
    pub gradient: Vec3,
}

/// Every stress point's support in compressed rows: point p holds `entries[start[p]..start[p + 1]]`, by
/// increasing particle index.
#[derive(Clone, Debug, Default)]
pub struct Supports {
    pub start: Vec<u32>,
    pub entries: Vec<Entry>,
}

/// The supports of the stress points `at` among particles at `x0` with volumes `volume`, with MLS weights
/// of smoothing length `h`.
pub fn supports(x0: &[Vec3], volume: &[f64], at: &[Vec3], h: f64, dim: usize) -> Result<Supports, SolidError> {
    let kernel = Kernel::new(KernelKind::CubicSpline, dim);
    let radius = kernel.radius(h);
    let mut grid = NeighborGrid::new(GridConfig { radius, dim, domain: None, periodic: [false; 3] })
        .map_err(|e| SolidError::Invalid(e.to_string()))?;
    grid.update_single(x0);
    let rows: Vec<Result<Vec<Entry>, SolidError>> = at
        .par_iter()
        .enumerate()
        .with_min_len(64)
        .map(|(p, xp)| {
            let mut found: Vec<(u32, Vec3, f64)> = Vec::new();
            grid.for_each_near_point(xp, radius, |j, d, r| {
                let w = volume[j] * kernel.w(r, h);
                if w > 0.0 {
                    found.push((j as u32, d, w));
                }
            });
            found.sort_by_key(|f| f.0);
            let g = gradients(&found, h, dim).map_err(|condition| SolidError::Degenerate {
                point: p,
                x: xp.x,
                y: xp.y,
                z: xp.z,
                neighbours: found.len(),
                condition,
            })?;
            Ok(found.iter().zip(g).map(|(f, gradient)| Entry { particle: f.0, gradient }).collect())
        })
        .collect();
    let mut start = vec![0u32];
    let mut entries = Vec::new();
    for r in rows {
        entries.extend(r?);
        assert!(entries.len() < u32::MAX as usize, "more support entries than a u32 index holds");
        start.push(entries.len() as u32);
    }
    Ok(Supports { start, entries })
}

/// The gradient weights G_j of the linear MLS fit at a point whose neighbours are at offsets `y_j` with
/// weights `w_j` (`found`: (index, y_j, w_j)); `Err(condition)` when the fit is ill-posed.
pub fn gradients(found: &[(u32, Vec3, f64)], h: f64, dim: usize) -> Result<Vec<Vec3>, f64> {
    use nalgebra::{Matrix4, Vector4};
    // coordinates in units of h, so that A's entries are of one scale
    let basis = |y: &Vec3| Vector4::new(1.0, y.x / h, y.y / h, if dim == 3 { y.z / h } else { 0.0 });
    let mut a = Matrix4::zeros();
    for (_, y, w) in found {
        let p = basis(y);
        a += p * p.transpose() * *w;
    }
    let a00 = a[(0, 0)];
    if !(a00 > 0.0) {
        return Err(f64::INFINITY);
    }
    let mut a = a / a00;
    if dim == 2 {
        a[(3, 3)] = 1.0;
    }
    let eig = a.symmetric_eigenvalues();
    let (lo, hi) = (eig.min(), eig.max());
    let condition = if lo > 0.0 { hi / lo } else { f64::INFINITY };
    if !(condition <= MAX_CONDITION) {
        return Err(condition);
    }
    let inv = a.try_inverse().ok_or(condition)?;
    Ok(found
        .iter()
        .map(|(_, y, w)| {
            let c = inv * basis(y) * (*w / a00 / h);
            Vec3::new(c[1], c[2], if dim == 3 { c[3] } else { 0.0 })
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A jittered block of particles (free surfaces on every side).
    fn block(dim: usize, n: usize) -> (Vec<Vec3>, Vec<f64>) {
        let mut x = Vec::new();
        let nz = if dim == 3 { n } else { 1 };
        for k in 0..nz {
            for j in 0..n {
                for i in 0..n {
                    let t = (i * 7 + j * 13 + k * 29) as f64;
                    let z = if dim == 3 { k as f64 + 0.5 + 0.1 * (1.3 * t).cos() } else { 0.0 };
                    x.push(Vec3::new(i as f64 + 0.5 + 0.1 * t.sin(), j as f64 + 0.5 + 0.1 * (0.7 * t).cos(), z) * 0.1);
                }
            }
        }
        let v = if dim == 3 { 1e-3 } else { 1e-2 };
        let n = x.len();
        (x, vec![v; n])
    }

    #[test]
    fn gradients_of_linear_fields_are_exact_at_every_stress_point() {
        for dim in [2, 3] {
            let (x, v) = block(dim, 6);
            for stress_points in [true, false] {
                let s = sites(&x, &v, dim, stress_points);
                assert!((s.weight.iter().sum::<f64>() - v.iter().sum::<f64>()).abs() < 1e-12);
                let sup = supports(&x, &v, &s.position, 0.08, dim).unwrap();
                let a = Vec3::new(1.7, -0.4, if dim == 3 { 2.3 } else { 0.0 });
                for p in 0..s.position.len() {
                    let es = &sup.entries[sup.start[p] as usize..sup.start[p + 1] as usize];
                    let (mut g, mut zero) = (Vec3::zeros(), Vec3::zeros());
                    for e in es {
                        g += e.gradient * (a.dot(&x[e.particle as usize]) + 0.9);
                        zero += e.gradient;
                    }
                    assert!((g - a).norm() < 1e-8 * a.norm(), "{dim}-D point {p}: {g:?}");
                    assert!(zero.norm() < 1e-10 * a.norm() * 10.0, "Σ G = {zero:?}");
                    assert!(es.windows(2).all(|w| w[0].particle < w[1].particle), "sorted by particle");
                }
            }
        }
    }

    #[test]
    fn a_lone_particle_or_a_line_has_no_support() {
        let x: Vec<Vec3> = (0..5).map(|i| Vec3::new(i as f64 * 0.1, 0.0, 0.0)).collect();
        let v = vec![1e-3; 5];
        let err = supports(&x, &v, &x, 0.1, 3).unwrap_err();
        assert!(matches!(err, SolidError::Degenerate { .. }), "{err}");
        assert!(err.to_string().contains("degenerate"), "{err}");
    }
}
