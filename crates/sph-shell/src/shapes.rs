//! MLS shape functions of a shell's initial surface at any point (`ShapeSearch`: a neighbour grid over the
//! initial positions, queried at stress points, particles or load points), and the transposition of the
//! compressed (CSR) lists that map stress points to particles and back.

use crate::body::ShellError;
use crate::kinematics::tangent_frame;
use crate::mls::{self, MlsInput, Shape};
use sph_core::grid::{GridConfig, NeighborGrid};
use sph_core::kernel::{Kernel, KernelKind};
use sph_core::Vec3;

/// MLS shape functions on the initial surface: a grid over the initial positions, queried at any point.
pub(crate) struct ShapeSearch {
    grid: NeighborGrid,
    kernel: Kernel,
    h: f64,
    radius: f64,
}

impl ShapeSearch {
    pub(crate) fn new(x0: &[Vec3], h: f64) -> Result<Self, ShellError> {
        let kernel = Kernel::new(KernelKind::CubicSpline, 2);
        let radius = kernel.radius(h);
        let mut grid = NeighborGrid::new(GridConfig { radius, dim: 3, domain: None, periodic: [false; 3] })
            .map_err(|e| ShellError::Invalid(e.to_string()))?;
        grid.update_single(x0);
        Ok(Self { grid, kernel, h, radius })
    }

    /// The particles within the support of `xp` and their shape functions there, in the tangent plane of the
    /// normal `np`, sorted by particle (an order independent of the grid's); `point` names it in errors.
    pub(crate) fn at(&self, xp: Vec3, np: &Vec3, point: usize) -> Result<(Vec<u32>, Vec<Shape>), ShellError> {
        let (t1, t2) = tangent_frame(np);
        let (kernel, h) = (self.kernel, self.h);
        let mut found: Vec<(u32, MlsInput)> = Vec::new();
        self.grid.for_each_near_point(&xp, self.radius, |j, dx, r| {
            let xi = [dx.dot(&t1), dx.dot(&t2)];
            let dwdr = kernel.dw_dr(r, h);
            let dw = if r > 0.0 { [-dwdr * xi[0] / r, -dwdr * xi[1] / r] } else { [0.0; 2] };
            found.push((j as u32, MlsInput { xi, w: kernel.w(r, h), dw }));
        });
        found.sort_by_key(|f| f.0);
        let inputs: Vec<MlsInput> = found.iter().map(|f| f.1).collect();
        let shapes = mls::shape_functions(&inputs).map_err(|source| ShellError::Mls {
            point,
            x: xp.x,
            y: xp.y,
            z: xp.z,
            source,
        })?;
        Ok((found.into_iter().map(|f| f.0).collect(), shapes))
    }
}

/// The MLS shape functions at `xp` (normal `np`) of the particles `js` (at initial positions `x0`), with
/// those that `visible` rejects left out of the fit (their Φ and ∇Φ are 0): the refit of a stress point whose
/// support a crack cuts. The weights are those of [`ShapeSearch::at`] (cubic spline of length `h`).
pub(crate) fn refit(
    xp: Vec3,
    np: &Vec3,
    js: &[u32],
    x0: &[Vec3],
    h: f64,
    visible: impl Fn(usize, [f64; 2]) -> bool,
    max_condition: f64,
) -> Result<Vec<Shape>, mls::MlsError> {
    let (t1, t2) = tangent_frame(np);
    let kernel = Kernel::new(KernelKind::CubicSpline, 2);
    let inputs: Vec<MlsInput> = js
        .iter()
        .enumerate()
        .map(|(k, &j)| {
            let dx = x0[j as usize] - xp;
            let r = dx.norm();
            let xi = [dx.dot(&t1), dx.dot(&t2)];
            if !visible(k, xi) {
                return MlsInput { xi, w: 0.0, dw: [0.0; 2] };
            }
            let dwdr = kernel.dw_dr(r, h);
            let dw = if r > 0.0 { [-dwdr * xi[0] / r, -dwdr * xi[1] / r] } else { [0.0; 2] };
            MlsInput { xi, w: kernel.w(r, h), dw }
        })
        .collect();
    mls::shape_functions_within(&inputs, max_condition)
}

/// Transposes a CSR list (row r holds entries start[r]..start[r+1], entry e in column `column(e)`) into, for
/// each of the `n` columns, its (row, entry) pairs in row order.
pub(crate) fn transpose(start: &[u32], column: impl Fn(usize) -> u32, n: usize) -> (Vec<u32>, Vec<(u32, u32)>) {
    let entries = *start.last().unwrap_or(&0) as usize;
    let mut count = vec![0u32; n + 1];
    for e in 0..entries {
        count[column(e) as usize + 1] += 1;
    }
    for i in 0..n {
        count[i + 1] += count[i];
    }
    let first = count.clone();
    let mut out = vec![(0u32, 0u32); entries];
    for row in 0..start.len() - 1 {
        for e in start[row]..start[row + 1] {
            let c = column(e as usize) as usize;
            out[count[c] as usize] = (row as u32, e);
            count[c] += 1;
        }
    }
    (first, out)
}
