//! The scene's neighbour structure: a uniform cell grid built by a parallel counting sort.
//!
//! Build ([`NeighborGrid::update`]):
//! 1. each particle's cell index, in parallel (periodic axes wrap, other axes clamp to the grid);
//! 2. a counting sort into cell order: the particles are cut into a fixed number of chunks (a function of
//!    the particle count only, never of the thread count), each chunk counts its particles per cell in
//!    parallel, one prefix sum gives every (cell, chunk) its first slot, and each chunk scatters its particles
//!    in parallel. Within a cell particles stay in increasing index order, so the result is the same for any
//!    number of threads and chunks;
//! 3. positions are copied in cell order, so a neighbour sweep reads contiguous memory.
//!
//! Queries either sweep the 3^d cells around a particle on the fly ([`NeighborGrid::for_each_neighbor`]) or
//! read compressed lists built once ([`NeighborList`]): the right choice for total-Lagrangian bodies whose
//! neighbour sets are fixed in the initial configuration. Neighbours are always visited in the same order
//! (cell by cell, then by particle index), so sums over them are deterministic.
//!
//! Several bodies share one grid: [`NeighborGrid::update`] takes one position slice per body and numbers
//! particles globally (body offsets in [`NeighborGrid::body_offsets`]).

use crate::Vec3;
use rayon::prelude::*;

/// An axis-aligned box.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Aabb {
    pub min: Vec3,
    pub max: Vec3,
}

impl Aabb {
    pub fn new(min: Vec3, max: Vec3) -> Self {
        Self { min, max }
    }
    pub fn contains(&self, p: &Vec3) -> bool {
        (0..3).all(|a| p[a] >= self.min[a] && p[a] <= self.max[a])
    }
    pub fn extent(&self) -> Vec3 {
        self.max - self.min
    }
}

/// How a grid is laid out.
#[derive(Clone, Debug, PartialEq)]
pub struct GridConfig {
    /// Search radius (the kernel support, 2h).
    pub radius: f64,
    /// 2 or 3; in 2-D the z coordinate is ignored.
    pub dim: usize,
    /// A fixed domain box. Required for periodic axes; without it the grid follows the particles' bounding
    /// box at every rebuild. Particles outside a fixed box are still found (they fall in the edge cells).
    pub domain: Option<Aabb>,
    /// Periodic axes (x, y, z): displacements use the minimum image across the domain box.
    pub periodic: [bool; 3],
}

/// Why a grid cannot be laid out.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum GridError {
    #[error("search radius must be positive and finite, got {0}")]
    BadRadius(f64),
    #[error("dimension must be 2 or 3, got {0}")]
    BadDimension(usize),
    #[error("axis {axis} is periodic but no domain box is given")]
    PeriodicWithoutDomain { axis: usize },
    #[error("periodic axis {axis} has length {length}, shorter than twice the search radius {radius}")]
    PeriodTooShort { axis: usize, length: f64, radius: f64 },
    #[error("domain box is empty or inverted along axis {axis}")]
    EmptyDomain { axis: usize },
}

/// Most cells per particle the grid will allocate (beyond that, cells grow; correctness is unaffected).
const MAX_CELLS_PER_PARTICLE: usize = 4;
/// Particles per counting-sort chunk.
const CHUNK: usize = 1 << 15;
/// At most this many chunks (each holds one count per cell).
const MAX_CHUNKS: usize = 8;

/// A raw pointer that may be shared between the threads of a scatter whose writes are disjoint.
#[derive(Clone, Copy)]
struct SharedMut<T>(*mut T);
unsafe impl<T> Send for SharedMut<T> {}
unsafe impl<T> Sync for SharedMut<T> {}
impl<T> SharedMut<T> {
    /// # Safety
    /// `k` must be in bounds and no other thread may access slot `k` concurrently.
    #[inline]
    unsafe fn write(self, k: usize, v: T) {
        unsafe { self.0.add(k).write(v) }
    }
    /// # Safety
    /// As for [`SharedMut::write`].
    #[inline]
    #[allow(clippy::mut_from_ref)]
    unsafe fn get(&self, k: usize) -> &mut T {
        unsafe { &mut *self.0.add(k) }
    }
}

/// A uniform cell grid over one or more particle sets.
#[derive(Clone, Debug)]
pub struct NeighborGrid {
    config: GridConfig,
    any_periodic: bool,
    origin: Vec3,
    cell: Vec3,
    dims: [usize; 3],
    period: Vec3,
    body_offsets: Vec<usize>,
    cell_of: Vec<u32>,
    cell_start: Vec<u32>,
    sorted: Vec<u32>,
    rank: Vec<u32>,
    sorted_pos: Vec<Vec3>,
    counts: Vec<u32>,
}

impl NeighborGrid {
    /// An empty grid; call [`NeighborGrid::update`] to fill it.
    pub fn new(config: GridConfig) -> Result<Self, GridError> {
        let r = config.radius;
        if !(r.is_finite() && r > 0.0) {
            return Err(GridError::BadRadius(r));
        }
        if config.dim != 2 && config.dim != 3 {
            return Err(GridError::BadDimension(config.dim));
        }
        let mut period = Vec3::zeros();
        for axis in 0..config.dim {
            if let Some(d) = &config.domain {
                if d.max[axis].partial_cmp(&d.min[axis]) != Some(std::cmp::Ordering::Greater) {
                    return Err(GridError::EmptyDomain { axis });
                }
            }
            if config.periodic[axis] {
                let d = config.domain.ok_or(GridError::PeriodicWithoutDomain { axis })?;
                let length = d.max[axis] - d.min[axis];
                if length < 2.0 * r {
                    return Err(GridError::PeriodTooShort { axis, length, radius: r });
                }
                period[axis] = length;
            }
        }
        let any_periodic = config.periodic[..config.dim].iter().any(|&p| p);
        Ok(Self {
            config,
            any_periodic,
            origin: Vec3::zeros(),
            cell: Vec3::repeat(r),
            dims: [1; 3],
            period,
            body_offsets: vec![0],
            cell_of: Vec::new(),
            cell_start: vec![0, 0],
            sorted: Vec::new(),
            rank: Vec::new(),
            sorted_pos: Vec::new(),
            counts: Vec::new(),
        })
    }

    pub fn config(&self) -> &GridConfig {
        &self.config
    }
    pub fn radius(&self) -> f64 {
        self.config.radius
    }
    /// Number of particles indexed.
    pub fn len(&self) -> usize {
        self.sorted.len()
    }
    pub fn is_empty(&self) -> bool {
        self.sorted.is_empty()
    }
    /// Global index of the first particle of each body, plus the total at the end.
    pub fn body_offsets(&self) -> &[usize] {
        &self.body_offsets
    }
    /// Cells along each axis.
    pub fn dims(&self) -> [usize; 3] {
        self.dims
    }
    /// Position of particle `i` (global index) as stored at the last update.
    #[inline]
    pub fn position(&self, i: usize) -> Vec3 {
        self.sorted_pos[self.rank[i] as usize]
    }
    /// Particle indices in cell order.
    pub fn sorted(&self) -> &[u32] {
        &self.sorted
    }

    /// Bytes held by the grid (per-particle arrays and per-cell arrays).
    pub fn memory_bytes(&self) -> usize {
        4 * (self.cell_of.capacity() + self.sorted.capacity() + self.rank.capacity())
            + 24 * self.sorted_pos.capacity()
            + 4 * (self.cell_start.capacity() + self.counts.capacity())
            + 8 * self.body_offsets.capacity()
    }

    /// Rebuild for a single particle set.
    pub fn update_single(&mut self, positions: &[Vec3]) {
        self.update(&[positions]);
    }

    /// Rebuild for the given particle sets (one slice per body, numbered consecutively).
    pub fn update(&mut self, bodies: &[&[Vec3]]) {
        self.body_offsets.clear();
        let mut n = 0usize;
        for b in bodies {
            self.body_offsets.push(n);
            n += b.len();
        }
        self.body_offsets.push(n);
        assert!(n < u32::MAX as usize, "more particles than a u32 index holds");
        self.layout(bodies, n);

        // 1. cell of every particle
        self.cell_of.resize(n, 0);
        {
            let (origin, cell, dims, periodic) = (self.origin, self.cell, self.dims, self.config.periodic);
            let mut rest: &mut [u32] = &mut self.cell_of;
            for b in bodies {
                let (head, tail) = rest.split_at_mut(b.len());
                head.par_iter_mut()
                    .zip(b.par_iter())
                    .with_min_len(4096)
                    .for_each(|(c, p)| *c = cell_index(p, &origin, &cell, &dims, &periodic) as u32);
                rest = tail;
            }
        }

        // 2. counting sort, chunked
        let ncells = self.dims[0] * self.dims[1] * self.dims[2];
        let nchunks = n.div_ceil(CHUNK).clamp(1, MAX_CHUNKS);
        let chunk_len = n.div_ceil(nchunks).max(1);
        self.counts.clear();
        self.counts.resize(ncells * nchunks, 0);
        let counts = SharedMut(self.counts.as_mut_ptr());
        let cell_of = &self.cell_of;
        (0..nchunks).into_par_iter().for_each(|k| {
            let lo = (k * chunk_len).min(n);
            let hi = ((k + 1) * chunk_len).min(n);
            for &c in &cell_of[lo..hi] {
                // SAFETY: entry (c, k) is touched only by chunk k.
                unsafe { *counts.get(c as usize * nchunks + k) += 1 };
            }
        });
        self.cell_start.clear();
        self.cell_start.resize(ncells + 1, 0);
        let mut running = 0u32;
        for (c, per_chunk) in self.counts.chunks_mut(nchunks).enumerate() {
            self.cell_start[c] = running;
            for slot in per_chunk {
                let cnt = *slot;
                *slot = running;
                running += cnt;
            }
        }
        self.cell_start[ncells] = running;

        self.sorted.resize(n, 0);
        let sorted = SharedMut(self.sorted.as_mut_ptr());
        let counts = SharedMut(self.counts.as_mut_ptr());
        (0..nchunks).into_par_iter().for_each(|k| {
            let lo = (k * chunk_len).min(n);
            let hi = ((k + 1) * chunk_len).min(n);
            for (i, &c) in cell_of[lo..hi].iter().enumerate() {
                // SAFETY: slot (c, k) belongs to chunk k; the slots it hands out are disjoint ranges of
                // `sorted` by construction of the prefix sum.
                unsafe {
                    let slot = counts.get(c as usize * nchunks + k);
                    sorted.write(*slot as usize, (lo + i) as u32);
                    *slot += 1;
                }
            }
        });

        // 3. positions in cell order, and each particle's rank
        self.sorted_pos.resize(n, Vec3::zeros());
        self.rank.resize(n, 0);
        let offsets = &self.body_offsets;
        let fetch = |g: usize| -> Vec3 {
            let b = offsets.partition_point(|&o| o <= g) - 1;
            bodies[b][g - offsets[b]]
        };
        let rank = SharedMut(self.rank.as_mut_ptr());
        self.sorted_pos.par_iter_mut().zip(self.sorted.par_iter()).enumerate().with_min_len(4096).for_each(
            |(k, (p, &i))| {
                *p = fetch(i as usize);
                // SAFETY: `sorted` is a permutation, so every i is written once.
                unsafe { rank.write(i as usize, k as u32) };
            },
        );
    }

    /// Choose origin, cell size and cell counts for this rebuild.
    fn layout(&mut self, bodies: &[&[Vec3]], n: usize) {
        let r = self.config.radius;
        let dim = self.config.dim;
        let bbox = match self.config.domain {
            Some(d) => d,
            None => {
                let full = bounding_box(bodies).unwrap_or(Aabb::new(Vec3::zeros(), Vec3::zeros()));
                let cells_at_radius: f64 = (0..dim).map(|a| extent_cells(full.extent()[a], r)).product();
                if cells_at_radius > (MAX_CELLS_PER_PARTICLE * n).max(4096) as f64 {
                    // A few far particles would stretch the cells over everyone: grid the bulk only.
                    // Particles outside the box fall in its edge cells, so no neighbour is lost.
                    core_box(bodies, n, r, &full)
                } else {
                    full
                }
            }
        };
        self.origin = bbox.min;
        let extent = bbox.extent();
        let mut cell = Vec3::repeat(r);
        let count = |cell: &Vec3, a: usize| -> usize {
            if a >= dim {
                1
            } else if self.config.periodic[a] {
                ((self.period[a] / cell[a]).floor() as usize).max(1)
            } else {
                ((extent[a] / cell[a]).floor() as usize + 1).max(1)
            }
        };
        let cap = (MAX_CELLS_PER_PARTICLE * n).max(4096);
        loop {
            let dims = [count(&cell, 0), count(&cell, 1), count(&cell, 2)];
            let total = dims.iter().try_fold(1usize, |acc, &d| acc.checked_mul(d));
            if total.is_some_and(|t| t <= cap) {
                self.dims = dims;
                break;
            }
            for a in 0..dim {
                if !self.config.periodic[a] {
                    cell[a] *= 1.5;
                }
            }
            if (0..dim).all(|a| self.config.periodic[a]) {
                // all axes periodic: the count is bounded by the box, accept it
                self.dims = dims;
                break;
            }
        }
        for a in 0..3 {
            if a < dim && self.config.periodic[a] {
                cell[a] = self.period[a] / self.dims[a] as f64;
            }
        }
        self.cell = cell;
    }

    /// Displacement from `a` to `b`, with the minimum image along periodic axes.
    #[inline]
    pub fn displacement(&self, a: &Vec3, b: &Vec3) -> Vec3 {
        let mut d = b - a;
        if self.any_periodic {
            for axis in 0..self.config.dim {
                if self.config.periodic[axis] {
                    let l = self.period[axis];
                    d[axis] -= l * (d[axis] / l).round();
                }
            }
        }
        if self.config.dim == 2 {
            d.z = 0.0;
        }
        d
    }

    /// Calls `f(j, x_j − x_i, |x_j − x_i|)` for every particle j ≠ i within the search radius of particle i
    /// (global indices), in a fixed order.
    #[inline]
    pub fn for_each_neighbor(&self, i: usize, mut f: impl FnMut(usize, Vec3, f64)) {
        let xi = self.position(i);
        self.sweep(&xi, self.config.radius, |j, d, r| {
            if j != i {
                f(j, d, r)
            }
        });
    }

    /// [`NeighborGrid::for_each_neighbor`] restricted to neighbours with a global index below `limit` (the
    /// bodies before a given one), visited in the same order. Within a cell particles are in index order, so
    /// each cell's scan stops at the first index ≥ `limit` without testing the rest.
    #[inline]
    pub fn for_each_neighbor_below(&self, i: usize, limit: usize, mut f: impl FnMut(usize, Vec3, f64)) {
        if self.sorted.is_empty() {
            return;
        }
        let x = self.position(i);
        let r2 = self.config.radius * self.config.radius;
        let mut axes = [[0usize; 3]; 3];
        let mut lens = [0usize; 3];
        for a in 0..3 {
            let (list, len) = self.axis_candidates(&x, a);
            axes[a] = list;
            lens[a] = len;
        }
        let (nx, ny) = (self.dims[0], self.dims[1]);
        let limit = limit.min(u32::MAX as usize) as u32;
        for &cz in &axes[2][..lens[2]] {
            for &cy in &axes[1][..lens[1]] {
                let row = (cz * ny + cy) * nx;
                for &cx in &axes[0][..lens[0]] {
                    let (lo, hi) = (self.cell_start[row + cx] as usize, self.cell_start[row + cx + 1] as usize);
                    for k in lo..hi {
                        let j = self.sorted[k];
                        if j >= limit {
                            break;
                        }
                        let d = self.displacement(&x, &self.sorted_pos[k]);
                        let d2 = d.norm_squared();
                        if d2 < r2 && j as usize != i {
                            f(j as usize, d, d2.sqrt());
                        }
                    }
                }
            }
        }
    }

    /// Calls `f(j, x_j − x, |x_j − x|)` for every particle within `radius` (≤ the grid's) of point `x`.
    pub fn for_each_near_point(&self, x: &Vec3, radius: f64, f: impl FnMut(usize, Vec3, f64)) {
        debug_assert!(radius <= self.config.radius * (1.0 + 1e-12));
        self.sweep(x, radius.min(self.config.radius), f);
    }

    #[inline]
    fn sweep(&self, x: &Vec3, radius: f64, mut f: impl FnMut(usize, Vec3, f64)) {
        if self.sorted.is_empty() {
            return;
        }
        let r2 = radius * radius;
        let mut axes = [[0usize; 3]; 3];
        let mut lens = [0usize; 3];
        for a in 0..3 {
            let (list, len) = self.axis_candidates(x, a);
            axes[a] = list;
            lens[a] = len;
        }
        let (nx, ny) = (self.dims[0], self.dims[1]);
        for &cz in &axes[2][..lens[2]] {
            for &cy in &axes[1][..lens[1]] {
                let row = (cz * ny + cy) * nx;
                // consecutive cells of a row are consecutive in `sorted`: sweep each run as one range
                let xs = &axes[0][..lens[0]];
                let mut first = 0;
                while first < xs.len() {
                    let mut last = first;
                    while last + 1 < xs.len() && xs[last + 1] == xs[last] + 1 {
                        last += 1;
                    }
                    let lo = self.cell_start[row + xs[first]] as usize;
                    let hi = self.cell_start[row + xs[last] + 1] as usize;
                    for k in lo..hi {
                        let d = self.displacement(x, &self.sorted_pos[k]);
                        let d2 = d.norm_squared();
                        if d2 < r2 {
                            f(self.sorted[k] as usize, d, d2.sqrt());
                        }
                    }
                    first = last + 1;
                }
            }
        }
    }

    /// Distinct cell indices along `axis` that can hold neighbours of `x`, in increasing order.
    #[inline]
    fn axis_candidates(&self, x: &Vec3, axis: usize) -> ([usize; 3], usize) {
        let n = self.dims[axis];
        if axis >= self.config.dim || n == 1 {
            return ([0, 0, 0], 1);
        }
        let periodic = self.config.periodic[axis];
        let c = axis_cell(x[axis], self.origin[axis], self.cell[axis], n, periodic) as i64;
        if !periodic {
            // the common case: a contiguous, already sorted run
            let lo = (c - 1).max(0) as usize;
            let hi = (c + 1).min(n as i64 - 1) as usize;
            let mut out = [0usize; 3];
            for (k, v) in (lo..=hi).enumerate() {
                out[k] = v;
            }
            return (out, hi - lo + 1);
        }
        let mut out = [0usize; 3];
        let mut len = 0;
        let mut push = |v: usize| {
            if !out[..len].contains(&v) {
                out[len] = v;
                len += 1;
            }
        };
        for o in -1i64..=1 {
            let v = c + o;
            if self.config.periodic[axis] {
                push(v.rem_euclid(n as i64) as usize);
            } else if v >= 0 && v < n as i64 {
                push(v as usize);
            }
        }
        out[..len].sort_unstable();
        (out, len)
    }

    /// Compressed neighbour lists of every indexed particle at the current positions.
    pub fn neighbor_list(&self) -> NeighborList {
        let n = self.len();
        let mut counts = vec![0u32; n];
        counts.par_iter_mut().enumerate().with_min_len(1024).for_each(|(i, c)| {
            let mut k = 0u32;
            self.for_each_neighbor(i, |_, _, _| k += 1);
            *c = k;
        });
        let mut offsets = Vec::with_capacity(n + 1);
        let mut total = 0usize;
        offsets.push(0u32);
        for c in &counts {
            total += *c as usize;
            assert!(total < u32::MAX as usize, "neighbour list overflows u32 offsets");
            offsets.push(total as u32);
        }
        let mut neighbors = vec![0u32; total];
        let mut slices: Vec<&mut [u32]> = Vec::with_capacity(n);
        let mut rest: &mut [u32] = &mut neighbors;
        for c in &counts {
            let (head, tail) = rest.split_at_mut(*c as usize);
            slices.push(head);
            rest = tail;
        }
        slices.into_par_iter().enumerate().with_min_len(1024).for_each(|(i, out)| {
            let mut k = 0;
            self.for_each_neighbor(i, |j, _, _| {
                out[k] = j as u32;
                k += 1;
            });
        });
        NeighborList { offsets, neighbors }
    }
}

#[inline]
fn axis_cell(x: f64, origin: f64, cell: f64, n: usize, periodic: bool) -> usize {
    let c = ((x - origin) / cell).floor();
    if periodic {
        (c as i64).rem_euclid(n as i64) as usize
    } else if c.is_nan() || c < 0.0 {
        0
    } else {
        (c as usize).min(n - 1)
    }
}

#[inline]
fn cell_index(p: &Vec3, origin: &Vec3, cell: &Vec3, dims: &[usize; 3], periodic: &[bool; 3]) -> usize {
    let cx = axis_cell(p.x, origin.x, cell.x, dims[0], periodic[0]);
    let cy = axis_cell(p.y, origin.y, cell.y, dims[1], periodic[1]);
    let cz = if dims[2] == 1 { 0 } else { axis_cell(p.z, origin.z, cell.z, dims[2], periodic[2]) };
    (cz * dims[1] + cy) * dims[0] + cx
}

fn extent_cells(extent: f64, r: f64) -> f64 {
    (extent / r).floor() + 1.0
}

/// The box holding the central 99 % of particles along each axis (from a strided sample), widened by one
/// search radius and kept inside `full`.
fn core_box(bodies: &[&[Vec3]], n: usize, r: f64, full: &Aabb) -> Aabb {
    let stride = (n / 20_000).max(1);
    let sample: Vec<Vec3> = bodies
        .iter()
        .flat_map(|b| b.iter())
        .step_by(stride)
        .filter(|p| p.x.is_finite() && p.y.is_finite() && p.z.is_finite())
        .copied()
        .collect();
    if sample.is_empty() {
        return *full;
    }
    let mut lo = full.min;
    let mut hi = full.max;
    let m = sample.len();
    let (klo, khi) = (m / 200, (m - 1) - m / 200);
    for a in 0..3 {
        let mut v: Vec<f64> = sample.iter().map(|p| p[a]).collect();
        v.sort_unstable_by(f64::total_cmp);
        lo[a] = (v[klo] - r).max(full.min[a]);
        hi[a] = (v[khi] + r).min(full.max[a]);
    }
    Aabb::new(lo, hi)
}

/// Bounding box of all finite positions (non-finite ones are ignored here and clamp to an edge cell).
pub fn bounding_box(bodies: &[&[Vec3]]) -> Option<Aabb> {
    let fold = |acc: Option<Aabb>, p: &Vec3| -> Option<Aabb> {
        if !(p.x.is_finite() && p.y.is_finite() && p.z.is_finite()) {
            return acc;
        }
        Some(match acc {
            None => Aabb::new(*p, *p),
            Some(b) => Aabb::new(b.min.inf(p), b.max.sup(p)),
        })
    };
    let merge = |a: Option<Aabb>, b: Option<Aabb>| match (a, b) {
        (Some(a), Some(b)) => Some(Aabb::new(a.min.inf(&b.min), a.max.sup(&b.max))),
        (a, None) => a,
        (None, b) => b,
    };
    bodies.iter().map(|b| b.par_iter().with_min_len(8192).fold(|| None, fold).reduce(|| None, merge)).fold(None, merge)
}

/// Compressed (CSR) neighbour lists: the neighbours of i are `neighbors[offsets[i]..offsets[i + 1]]`.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct NeighborList {
    pub offsets: Vec<u32>,
    pub neighbors: Vec<u32>,
}

impl NeighborList {
    #[inline]
    pub fn of(&self, i: usize) -> &[u32] {
        &self.neighbors[self.offsets[i] as usize..self.offsets[i + 1] as usize]
    }
    pub fn len(&self) -> usize {
        self.offsets.len().saturating_sub(1)
    }
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
    pub fn memory_bytes(&self) -> usize {
        4 * (self.offsets.capacity() + self.neighbors.capacity())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn brute(points: &[Vec3], grid: &NeighborGrid) -> Vec<Vec<u32>> {
        let r = grid.radius();
        (0..points.len())
            .map(|i| {
                let mut v: Vec<u32> = (0..points.len())
                    .filter(|&j| j != i && grid.displacement(&points[i], &points[j]).norm() < r)
                    .map(|j| j as u32)
                    .collect();
                v.sort_unstable();
                v
            })
            .collect()
    }

    fn from_grid(grid: &NeighborGrid) -> Vec<Vec<u32>> {
        (0..grid.len())
            .map(|i| {
                let mut v = Vec::new();
                grid.for_each_neighbor(i, |j, _, _| v.push(j as u32));
                v.sort_unstable();
                v
            })
            .collect()
    }

    fn uniform(n: usize, dim: usize, seed: u64, scale: f64) -> Vec<Vec3> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        (0..n)
            .map(|_| {
                let mut p = Vec3::new(rng.random(), rng.random(), rng.random()) * scale;
                if dim == 2 {
                    p.z = 0.0;
                }
                p
            })
            .collect()
    }

    fn clustered(n: usize, seed: u64) -> Vec<Vec3> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let centres: Vec<Vec3> = (0..5).map(|_| Vec3::new(rng.random(), rng.random(), rng.random())).collect();
        (0..n)
            .map(|k| {
                let c = centres[k % 5];
                let s = if k % 7 == 0 { 0.5 } else { 0.02 };
                c + Vec3::new(rng.random_range(-s..s), rng.random_range(-s..s), rng.random_range(-s..s))
            })
            .collect()
    }

    #[test]
    fn matches_brute_force_uniform_2d_and_3d() {
        for dim in [2, 3] {
            let pts = uniform(1500, dim, 11, 1.0);
            let cfg = GridConfig { radius: 0.08, dim, domain: None, periodic: [false; 3] };
            let mut g = NeighborGrid::new(cfg).unwrap();
            g.update_single(&pts);
            assert_eq!(from_grid(&g), brute(&pts, &g));
        }
    }

    #[test]
    fn neighbours_below_a_limit_are_the_same_in_the_same_order() {
        for (dim, periodic) in [(2, [false; 3]), (3, [false; 3]), (3, [true, false, true])] {
            // two bodies, the second interleaved with the first in space
            let a = uniform(900, dim, 21, 1.0);
            let b = uniform(700, dim, 22, 1.0);
            let dom = Aabb::new(Vec3::zeros(), Vec3::repeat(1.0));
            let cfg = GridConfig { radius: 0.09, dim, domain: periodic[0].then_some(dom), periodic };
            let mut g = NeighborGrid::new(cfg).unwrap();
            g.update(&[&a, &b]);
            for limit in [0, 900, 1200, 1600] {
                for i in (0..1600).step_by(7) {
                    let (mut all, mut below) = (Vec::new(), Vec::new());
                    g.for_each_neighbor(i, |j, d, r| {
                        if j < limit {
                            all.push((j, d, r))
                        }
                    });
                    g.for_each_neighbor_below(i, limit, |j, d, r| below.push((j, d, r)));
                    assert_eq!(all, below, "{dim}-D, periodic {periodic:?}, particle {i}, limit {limit}");
                }
            }
        }
    }

    #[test]
    fn matches_brute_force_clustered() {
        let mut pts = clustered(2000, 3);
        // a few far outliers stretch the bounding box: the grid must still find every pair
        pts.extend([Vec3::new(50.0, 0.2, 0.2), Vec3::new(50.005, 0.2, 0.2), Vec3::new(-30.0, 9.0, 0.0)]);
        let mut g = NeighborGrid::new(GridConfig { radius: 0.01, dim: 3, domain: None, periodic: [false; 3] }).unwrap();
        g.update_single(&pts);
        assert_eq!(from_grid(&g), brute(&pts, &g));
    }

    #[test]
    fn matches_brute_force_periodic() {
        let dom = Aabb::new(Vec3::new(-0.5, 0.0, 0.0), Vec3::new(0.5, 0.25, 1.0));
        // some particles slightly outside the box on the periodic axes too
        let mut pts: Vec<Vec3> =
            uniform(1500, 3, 5, 1.0).into_iter().map(|p| Vec3::new(p.x * 1.04 - 0.52, p.y * 0.25, p.z)).collect();
        pts.push(Vec3::new(0.499, 0.1, 0.5));
        pts.push(Vec3::new(-0.499, 0.1, 0.5));
        for periodic in [[true, false, false], [true, true, false], [true, true, true]] {
            for radius in [0.05, 0.12] {
                let cfg = GridConfig { radius, dim: 3, domain: Some(dom), periodic };
                let mut g = NeighborGrid::new(cfg).unwrap();
                g.update_single(&pts);
                let got = from_grid(&g);
                assert_eq!(got, brute(&pts, &g), "periodic {periodic:?} radius {radius}");
                let n = pts.len();
                assert!(got[n - 1].contains(&(n as u32 - 2)), "pair across the periodic x boundary");
            }
        }
    }

    #[test]
    fn csr_matches_sweep_and_multiple_bodies_number_globally() {
        let a = uniform(700, 3, 1, 1.0);
        let b = uniform(300, 3, 2, 1.0);
        let mut g = NeighborGrid::new(GridConfig { radius: 0.1, dim: 3, domain: None, periodic: [false; 3] }).unwrap();
        g.update(&[&a, &b]);
        assert_eq!(g.body_offsets(), &[0, 700, 1000]);
        let all: Vec<Vec3> = a.iter().chain(b.iter()).copied().collect();
        let list = g.neighbor_list();
        let expect = brute(&all, &g);
        for (i, e) in expect.iter().enumerate() {
            let mut v = list.of(i).to_vec();
            v.sort_unstable();
            assert_eq!(&v, e);
        }
    }

    #[test]
    fn identical_with_one_and_two_threads_and_far_outliers() {
        let mut pts = uniform(120_000, 3, 9, 1.0);
        pts.push(Vec3::new(1e6, -3e5, 2.0)); // one far particle must not blow up the cell count
        let run = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
            pool.install(|| {
                let mut g =
                    NeighborGrid::new(GridConfig { radius: 0.02, dim: 3, domain: None, periodic: [false; 3] }).unwrap();
                g.update_single(&pts);
                let l = g.neighbor_list();
                (g.sorted().to_vec(), l)
            })
        };
        let (s1, l1) = run(1);
        let (s2, l2) = run(2);
        assert_eq!(s1, s2);
        assert_eq!(l1, l2);
        let n = pts.len();
        assert!(l1.of(n - 1).is_empty());
    }

    #[test]
    fn bad_configs_are_refused() {
        let dom = Some(Aabb::new(Vec3::zeros(), Vec3::new(0.1, 1.0, 1.0)));
        let e = NeighborGrid::new(GridConfig { radius: 0.06, dim: 3, domain: dom, periodic: [true, false, false] });
        assert!(matches!(e, Err(GridError::PeriodTooShort { axis: 0, .. })));
        let e = NeighborGrid::new(GridConfig { radius: 0.06, dim: 3, domain: None, periodic: [false, true, false] });
        assert!(matches!(e, Err(GridError::PeriodicWithoutDomain { axis: 1 })));
        assert!(NeighborGrid::new(GridConfig { radius: 0.0, dim: 3, domain: None, periodic: [false; 3] }).is_err());
    }
}
