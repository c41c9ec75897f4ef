//! The shell's mechanics (Combescure, Maurel & Potapov 2008, §1.3): a total-Lagrangian MLS SPH
//! Mindlin–Reissner shell with stress points. The derivation, and where it departs from the paper's text,
//! is in `docs/theory/shell.md`.
//!
//! State per particle: mid-surface position x and velocity (in the body's [`ParticleSet`]), and in
//! [`ShellData`] the rotation Q taking the initial normal n₀ to the current pseudo-normal (director)
//! d = Q n₀, the angular velocity ω (kept perpendicular to d: two rotational dof, no drilling), rotary
//! inertia, area and thickness.
//!
//! Stress points sit at the barycentres of the particle mesh's triangles (or, without stress points, at the
//! particles: nodal integration). Each carries MLS shape functions Φ_j and their gradients Φ_{j,α} in the
//! tangent coordinates of its initial local frame, computed once. A step evaluates at every stress point
//!
//! a_α = Σ Φ_{j,α} x_j,  d = Σ Φ_j d_j,  d_{,α} = Σ Φ_{j,α} d_j,
//!
//! the Green–Lagrange membrane, transverse shear and bending strains
//!
//! ε_αβ = ½(a_α·a_β − A_α·A_β),  γ_α = a_α·d − A_α·D,  κ_αβ = ½(a_α·d_{,β} + a_β·d_{,α}) − (same at t = 0),
//!
//! turned into an orthonormal frame of the initial tangent plane, the resultants N = h C ε, T = k G h γ,
//! M = h³/12 C κ (plus Monaghan-type viscous parts), and the stored energy. Forces and director forces are
//! the exact derivatives of that energy, gathered from the stress points (the paper's eq. 21):
//!
//! f_i = −Σ_p A_p (N^{αβ} a_β + T^α d + M^{αβ} d_{,β}) Φ_{i,α}(p),
//! g_i = −Σ_p A_p (T^α a_α Φ_i(p) + M^{αβ} a_β Φ_{i,α}(p)),  torque m_i = d_i × g_i.
//!
//! Rotations are integrated like translations (kick–drift–kick): ω ← ω + Δt/2 · m/I, Q ← R(ω Δt) Q by
//! Rodrigues' formula (eq. 20), re-orthonormalised every step.

use crate::mls::{self, MlsInput, Shape};
use nalgebra::{Matrix2, Vector2};
use rayon::prelude::*;
use sph_core::ballistic::{Ramp, Selection};
use sph_core::grid::{GridConfig, NeighborGrid};
use sph_core::kernel::{Kernel, KernelKind};
use sph_core::particles::{FieldMut, FieldRef, ParticleSet};
use sph_core::stage::{Access, EnergyShare, Phase, SimError, Stage, StepCtx, StepLimit};
use sph_core::world::{Body, BodyData, BodyId, BodyKind, World};
use sph_core::{reduce, Mat3, Vec3};
use std::any::Any;

/// An isotropic linear-elastic shell material.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ShellMaterial {
    /// kg/m³.
    pub density: f64,
    /// Young's modulus, Pa.
    pub young: f64,
    pub poisson: f64,
    /// Transverse shear correction factor k (5/6 by default).
    pub shear_factor: f64,
}

impl ShellMaterial {
    /// Plane-stress modulus E/(1 − ν²).
    pub fn plane_modulus(&self) -> f64 {
        self.young / (1.0 - self.poisson * self.poisson)
    }
    pub fn shear_modulus(&self) -> f64 {
        self.young / (2.0 * (1.0 + self.poisson))
    }
    /// Membrane wave speed √(E/(ρ(1 − ν²))).
    pub fn membrane_speed(&self) -> f64 {
        (self.plane_modulus() / self.density).sqrt()
    }
}

/// How the rotary inertia is set.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum RotaryInertia {
    /// I = ρ h³/12 per unit area: the physical value.
    Physical,
    /// The physical value times a factor ≥ 1.
    Scaled(f64),
    /// The smallest factor that makes the rotational time-step limit no tighter than the membrane one
    /// (for thin shells this can be large; it slows the rotational dynamics, which is harmless for static
    /// answers and changes the highest frequencies of dynamic ones).
    Auto,
}

/// Numerical and physical settings of one shell body.
#[derive(Clone, Debug, PartialEq)]
pub struct ShellParams {
    pub material: ShellMaterial,
    /// Initial thickness, m.
    pub thickness: f64,
    /// Stress points at triangle barycentres (true, the paper's choice) or nodal integration (false).
    pub stress_points: bool,
    /// Smoothing length over spacing (MLS support radius 2h).
    pub smoothing_ratio: f64,
    /// Monaghan-type viscosity on membrane, shear and bending resultants: linear (α) and quadratic (β).
    pub alpha: f64,
    pub beta: f64,
    pub rotary_inertia: RotaryInertia,
    /// Shear stabilisation c: the transverse shear stiffness is k G h · h²/(h² + c ℓ²) (ℓ = spacing), which
    /// removes shear locking of thin shells and tends to the exact value as ℓ → 0. 0 switches it off.
    pub shear_stabilisation: f64,
    /// Fictitious masses for dynamic relaxation (static answers only): the in-plane translational mass is
    /// raised so that in-plane waves travel at the transverse shear speed, and the rotary inertia so that
    /// rotations do not limit the step further (for thick shells, h > Δx, the bending–rotation limit can
    /// still be the tighter one).
    /// The path to equilibrium is then not physical; the equilibrium is unchanged.
    pub relaxation_masses: bool,
    /// Director hourglass control c: a penalty ½ c (D/ℓ²) Σ_i A_i |Q_i c_i − d^h(X_i)|² on the difference
    /// between each particle's (rotated) director and the MLS-interpolated director field at that particle. It vanishes for
    /// fields the interpolation reproduces (O(ℓ²) for smooth ones) and stiffens the sawtooth director modes
    /// that the smoothing of the MLS fit hides from the stress points. 0 (the default) switches it off.
    /// The residual is measured against the rotated interpolant of the initial normals, so curved shells
    /// start unstressed and rigid rotations cost nothing.
    pub hourglass: f64,
}

impl ShellParams {
    /// Defaults for a material and thickness (see `docs/scenarios.md` for why these values).
    pub fn new(material: ShellMaterial, thickness: f64) -> Self {
        Self {
            material,
            thickness,
            stress_points: true,
            smoothing_ratio: 1.0,
            alpha: 0.1,
            beta: 0.0,
            rotary_inertia: RotaryInertia::Physical,
            shear_stabilisation: 0.1,
            relaxation_masses: false,
            hourglass: 0.0,
        }
    }
    /// Transverse shear wave speed with the stabilised modulus.
    pub fn shear_speed(&self, spacing: f64) -> f64 {
        (self.shear_stiffness(spacing) / self.material.density).sqrt()
    }
    /// Factor on the in-plane translational mass (1 unless `relaxation_masses`).
    pub fn inplane_mass_factor(&self, spacing: f64) -> f64 {
        if self.relaxation_masses {
            (self.material.membrane_speed() / self.shear_speed(spacing)).powi(2).max(1.0)
        } else {
            1.0
        }
    }
    /// The fastest in-plane wave speed the integrator sees.
    pub fn effective_membrane_speed(&self, spacing: f64) -> f64 {
        self.material.membrane_speed() / self.inplane_mass_factor(spacing).sqrt()
    }
    /// Effective transverse shear modulus k G · h²/(h² + c ℓ²).
    pub fn shear_stiffness(&self, spacing: f64) -> f64 {
        let h = self.thickness;
        self.material.shear_factor * self.material.shear_modulus() * h * h
            / (h * h + self.shear_stabilisation * spacing * spacing)
    }
    /// The rotary-inertia factor s for a spacing.
    pub fn inertia_factor(&self, spacing: f64) -> f64 {
        let auto = || {
            let cs2 = self.shear_speed(spacing).powi(2);
            let c2 = self.effective_membrane_speed(spacing).powi(2);
            // shear-rotation limit h√s/(√3 c_s) and bending-rotation limit ℓ√s/c_m both ≥ ℓ/c
            let shear = 3.0 * cs2 * spacing * spacing / (self.thickness * self.thickness * c2);
            let bending = self.material.membrane_speed().powi(2) / c2;
            shear.max(bending).max(1.0)
        };
        if self.relaxation_masses {
            return auto();
        }
        match self.rotary_inertia {
            RotaryInertia::Physical => 1.0,
            RotaryInertia::Scaled(s) => s,
            RotaryInertia::Auto => auto(),
        }
    }
}

/// Why a shell cannot be built.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum ShellError {
    #[error("{0}")]
    Mesh(#[from] crate::mesh::MeshError),
    #[error(
        "stress point {point} (at {x:.4e}, {y:.4e}, {z:.4e}): {source}; refine the mesh or raise the smoothing ratio"
    )]
    Mls { point: usize, x: f64, y: f64, z: f64, source: mls::MlsError },
    #[error("{0}")]
    Invalid(String),
}

/// A shell body's per-particle state (allocated only for shell bodies).
#[derive(Clone, Debug)]
pub struct ShellData {
    pub initial_position: Vec<Vec3>,
    pub displacement: Vec<Vec3>,
    /// Initial unit normal n₀.
    pub normal0: Vec<Vec3>,
    /// Current pseudo-normal d = Q n₀.
    pub director: Vec<Vec3>,
    /// Rotation from the initial to the current configuration.
    pub rotation: Vec<Mat3>,
    pub angular_velocity: Vec<Vec3>,
    pub angular_acceleration: Vec<Vec3>,
    /// Rotary inertia (after scaling), kg·m².
    pub inertia: Vec<f64>,
    /// Initial area, m².
    pub area: Vec<f64>,
    /// Current thickness (from the plane-stress through-thickness strain), m.
    pub thickness: Vec<f64>,
    pub triangles: Vec<[u32; 3]>,
    /// ‖internal forces‖ at the last evaluation (the scale of the residual in dynamic relaxation).
    pub internal_force_norm: f64,
}

impl BodyData for ShellData {
    fn fields(&self) -> Vec<(&'static str, FieldRef<'_>)> {
        vec![
            ("displacement", FieldRef::Vector(&self.displacement)),
            ("normal", FieldRef::Vector(&self.director)),
            ("angular_velocity", FieldRef::Vector(&self.angular_velocity)),
            ("thickness", FieldRef::Scalar(&self.thickness)),
        ]
    }
    fn per_particle(&mut self) -> Vec<FieldMut<'_>> {
        vec![
            FieldMut::Vector(&mut self.initial_position),
            FieldMut::Vector(&mut self.displacement),
            FieldMut::Vector(&mut self.normal0),
            FieldMut::Vector(&mut self.director),
            FieldMut::Matrix(&mut self.rotation),
            FieldMut::Vector(&mut self.angular_velocity),
            FieldMut::Vector(&mut self.angular_acceleration),
            FieldMut::Scalar(&mut self.inertia),
            FieldMut::Scalar(&mut self.area),
            FieldMut::Scalar(&mut self.thickness),
        ]
    }
    /// The loads' moments and the shell's torques accumulate into the angular accelerations.
    fn clear_accumulators(&mut self) {
        self.angular_acceleration.par_iter_mut().for_each(|a| *a = Vec3::zeros());
    }
    /// Causes first, as for the kinematic fields: angular acceleration, angular velocity, rotation, then the
    /// director and thickness that follow from them.
    fn first_non_finite(&self) -> Option<(usize, &'static str)> {
        let vec_ok = |v: &Vec3| v.iter().all(|x| x.is_finite());
        let first = |ok: &dyn Fn(usize) -> bool, n: usize| (0..n).find(|&i| !ok(i));
        let n = self.thickness.len();
        let checks: [(&'static str, &dyn Fn(usize) -> bool); 5] = [
            ("angular_acceleration", &|i| vec_ok(&self.angular_acceleration[i])),
            ("angular_velocity", &|i| vec_ok(&self.angular_velocity[i])),
            ("rotation", &|i| self.rotation[i].iter().all(|x| x.is_finite())),
            ("normal", &|i| vec_ok(&self.director[i])),
            ("thickness", &|i| self.thickness[i].is_finite()),
        ];
        checks.iter().filter_map(|(name, ok)| first(*ok, n).map(|i| (i, *name))).min_by_key(|(i, _)| *i)
    }
    fn as_any(&self) -> &dyn Any {
        self
    }
    fn as_any_mut(&mut self) -> &mut dyn Any {
        self
    }
}

/// A shell body from a mesh: particle masses ρ h A, rotary inertia, frames.
pub fn shell_body(
    name: &str,
    mesh: &crate::mesh::ShellMesh,
    spacing: f64,
    params: &ShellParams,
) -> Result<Body, ShellError> {
    mesh.validate()?;
    let area = mesh.particle_areas();
    let h = params.thickness;
    let rho = params.material.density;
    let n = mesh.len();
    let mut particles = ParticleSet::new(mesh.position.clone(), 0.0, rho);
    particles.volume = area.iter().map(|a| a * h).collect();
    particles.mass = area.iter().map(|a| a * h * rho).collect();
    let s = params.inertia_factor(spacing);
    let data = ShellData {
        initial_position: mesh.position.clone(),
        displacement: vec![Vec3::zeros(); n],
        normal0: mesh.normal.clone(),
        director: mesh.normal.clone(),
        rotation: vec![Mat3::identity(); n],
        angular_velocity: vec![Vec3::zeros(); n],
        angular_acceleration: vec![Vec3::zeros(); n],
        inertia: area.iter().map(|a| rho * h * h * h / 12.0 * a * s).collect(),
        area,
        thickness: vec![h; n],
        triangles: mesh.triangles.clone(),
        internal_force_norm: 0.0,
    };
    let mut body = Body::new(name, BodyKind::Shell, particles, spacing);
    body.smoothing_length = params.smoothing_ratio * spacing;
    body.insert(data);
    Ok(body)
}

/// One entry of a stress point's support.
#[derive(Clone, Copy, Debug)]
struct Entry {
    particle: u32,
    shape: Shape,
}

/// The reference (t = 0) quantities of a stress point.
#[derive(Clone, Copy, Debug)]
struct Reference {
    a: [Vec3; 2],
    d: Vec3,
    da: [Vec3; 2],
    /// G^{-1/2}: takes covariant components in the ξ chart to an orthonormal frame.
    lambda: Matrix2<f64>,
}

/// Kinematics at a stress point.
#[derive(Clone, Copy, Debug)]
struct Kin {
    a: [Vec3; 2],
    d: Vec3,
    da: [Vec3; 2],
}

/// Per stress point results of one evaluation.
#[derive(Clone, Copy, Debug, Default)]
struct Flux {
    /// A_p × (P₁, P₂, q, R₁, R₂).
    f: [Vec3; 5],
    /// membrane, shear, bending energy; viscous power; through-thickness strain
    energy: [f64; 3],
    power: f64,
    e33: f64,
    /// Largest principal curvature of the current surface here.
    curvature: f64,
}

/// The shell's internal forces and the integration of its rotations.
pub struct ShellStage {
    name: String,
    body: BodyId,
    params: ShellParams,
    spacing: f64,
    area: Vec<f64>,
    reference: Vec<Reference>,
    start: Vec<u32>,
    entries: Vec<Entry>,
    /// For each particle, the (stress point, entry) pairs that involve it, in a fixed order.
    adj_start: Vec<u32>,
    adj: Vec<(u32, u32)>,
    flux: Vec<Flux>,
    /// Nodal interpolation for the hourglass control: particle i's Φ_j(X_i), and the transpose.
    node_start: Vec<u32>,
    node_entries: Vec<(u32, f64)>,
    node_adj_start: Vec<u32>,
    node_adj: Vec<(u32, f64)>,
    residual: Vec<Vec3>,
    /// The interpolated initial director at each particle, c_i = Σ_j Φ_j(X_i) n₀_j: the hourglass residual
    /// is r_i = Q_i c_i − Σ_j Φ_j(X_i) d_j, zero at t = 0 and under rigid rotations on any shell.
    node_reference: Vec<Vec3>,
    energy: [f64; 4],
    dissipated: f64,
    orthonormality: f64,
    /// Largest principal curvature of the initial surface over the stress points, 1/m.
    curvature: f64,
    /// The same on the current surface, at the last evaluation.
    current_curvature: f64,
}

impl std::fmt::Debug for ShellStage {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ShellStage").field("name", &self.name).field("stress_points", &self.area.len()).finish()
    }
}

fn sym(m: &[[f64; 2]; 2]) -> Matrix2<f64> {
    Matrix2::new(m[0][0], m[0][1], m[1][0], m[1][1])
}

/// Two unit tangents completing a right-handed frame with the unit normal `n`.
pub(crate) fn tangent_frame(n: &Vec3) -> (Vec3, Vec3) {
    let g = if n.x.abs() < 0.9 { Vec3::x() } else { Vec3::y() };
    let t1 = (g - n * g.dot(n)).normalize();
    (t1, n.cross(&t1))
}

/// MLS shape functions on the initial surface: a grid over the initial positions, queried at any point.
struct Support {
    grid: NeighborGrid,
    kernel: Kernel,
    h: f64,
    radius: f64,
}

impl Support {
    fn new(x0: &[Vec3], h: f64) -> Result<Self, ShellError> {
        let kernel = Kernel::new(KernelKind::CubicSpline, 2);
        let radius = kernel.radius(h);
        let mut grid = NeighborGrid::new(GridConfig { radius, dim: 3, domain: None, periodic: [false; 3] })
            .map_err(|e| ShellError::Invalid(e.to_string()))?;
        grid.update_single(x0);
        Ok(Self { grid, kernel, h, radius })
    }

    /// The particles within the support of `xp` and their shape functions there, in the tangent plane of the
    /// normal `np`, sorted by particle (an order independent of the grid's); `point` names it in errors.
    fn at(&self, xp: Vec3, np: &Vec3, point: usize) -> Result<(Vec<u32>, Vec<Shape>), ShellError> {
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

/// Transposes a CSR list (row r holds entries start[r]..start[r+1], entry e in column `column(e)`) into, for
/// each of the `n` columns, its (row, entry) pairs in row order.
fn transpose(start: &[u32], column: impl Fn(usize) -> u32, n: usize) -> (Vec<u32>, Vec<(u32, u32)>) {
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

impl ShellStage {
    /// Builds the stress points and their shape functions on the body's current (initial) configuration.
    pub fn new(world: &World, body: BodyId, params: ShellParams) -> Result<Self, ShellError> {
        let b = &world.bodies[body];
        let data =
            b.get::<ShellData>().ok_or_else(|| ShellError::Invalid(format!("body `{}` is not a shell", b.name)))?;
        let x0 = &data.initial_position;
        let n0 = &data.normal0;
        // stress points: (position, normal, weight)
        let pts: Vec<(Vec3, Vec3, f64)> = if params.stress_points {
            data.triangles
                .iter()
                .map(|t| {
                    let [a, b, c] = t.map(|k| x0[k as usize]);
                    let nrm: Vec3 = t.iter().map(|&k| n0[k as usize]).sum();
                    ((a + b + c) / 3.0, nrm.normalize(), 0.5 * (b - a).cross(&(c - a)).norm())
                })
                .collect()
        } else {
            (0..x0.len()).map(|i| (x0[i], n0[i], data.area[i])).collect()
        };
        let support = Support::new(x0, params.smoothing_ratio * b.spacing)?;
        let built: Vec<Result<(Vec<Entry>, Reference), ShellError>> = pts
            .par_iter()
            .enumerate()
            .map(|(p, &(xp, np, _))| {
                let (js, shapes) = support.at(xp, &np, p)?;
                let entries: Vec<Entry> =
                    js.iter().zip(&shapes).map(|(&particle, &shape)| Entry { particle, shape }).collect();
                let k = interpolate(&entries, x0, n0);
                let g =
                    Matrix2::new(k.a[0].dot(&k.a[0]), k.a[0].dot(&k.a[1]), k.a[1].dot(&k.a[0]), k.a[1].dot(&k.a[1]));
                let eig = g.symmetric_eigen();
                let lambda = eig.eigenvectors
                    * Matrix2::from_diagonal(&eig.eigenvalues.map(|v| 1.0 / v.sqrt()))
                    * eig.eigenvectors.transpose();
                Ok((entries, Reference { a: k.a, d: k.d, da: k.da, lambda }))
            })
            .collect();
        let mut start = vec![0u32];
        let mut entries = Vec::new();
        let mut reference = Vec::new();
        for r in built {
            let (e, rf) = r?;
            entries.extend(e);
            start.push(entries.len() as u32);
            reference.push(rf);
        }
        // transpose: particle → (stress point, entry)
        let n = x0.len();
        let (adj_start, adj) = transpose(&start, |e| entries[e].particle, n);
        // nodal MLS values for the hourglass control, built only when that control is on: a scene pays for
        // what it uses
        let nodal_count = if params.hourglass > 0.0 { n } else { 0 };
        let nodal: Vec<Result<Vec<(u32, f64)>, ShellError>> = (0..nodal_count)
            .into_par_iter()
            .map(|i| {
                let (js, shapes) = support.at(x0[i], &n0[i], i)?;
                Ok(js.into_iter().zip(&shapes).map(|(j, s)| (j, s.phi)).collect())
            })
            .collect();
        let mut node_start = vec![0u32];
        let mut node_entries = Vec::new();
        for r in nodal {
            node_entries.extend(r?);
            node_start.push(node_entries.len() as u32);
        }
        if nodal_count == 0 {
            node_start = vec![0u32; n + 1];
        }
        let (node_adj_start, node_adj) = transpose(&node_start, |e| node_entries[e].0, n);
        let node_adj: Vec<(u32, f64)> = node_adj.into_iter().map(|(i, e)| (i, node_entries[e as usize].1)).collect();
        let node_reference: Vec<Vec3> = (0..n)
            .map(|i| {
                node_entries[node_start[i] as usize..node_start[i + 1] as usize]
                    .iter()
                    .map(|&(j, phi)| n0[j as usize] * phi)
                    .sum()
            })
            .collect();
        // initial curvature b_αβ = A_α·D_,β (orthonormal components): membrane stiffness acts on the normal
        // translation through it (a ring's breathing mode, ω = c_m/R)
        let curvature = reference
            .iter()
            .map(|r| {
                let b = r.lambda * sym(&strain_bending(&r.a, &r.da)) * r.lambda;
                let e = b.symmetric_eigenvalues();
                e[0].abs().max(e[1].abs())
            })
            .fold(0.0, f64::max);
        let np = reference.len();
        Ok(Self {
            name: format!("shell:{}", b.name),
            body,
            spacing: b.spacing,
            area: pts.iter().map(|p| p.2).collect(),
            reference,
            start,
            entries,
            adj_start,
            adj,
            flux: vec![Flux::default(); np],
            params,
            node_start,
            node_entries,
            node_adj_start,
            node_adj,
            residual: vec![Vec3::zeros(); nodal_count],
            node_reference,
            energy: [0.0; 4],
            dissipated: 0.0,
            orthonormality: 0.0,
            curvature,
            current_curvature: curvature,
        })
    }

    /// Number of stress points.
    pub fn stress_point_count(&self) -> usize {
        self.area.len()
    }
    /// Total support entries (shape functions stored).
    pub fn entry_count(&self) -> usize {
        self.entries.len()
    }
    /// The groups of particles whose dof enter one term of the energy together: each stress point's support
    /// and, with hourglass control, each particle with the particles of its nodal interpolation. Two
    /// particles couple in the stiffness only if they share a group.
    pub(crate) fn coupling_groups(&self) -> Vec<Vec<u32>> {
        let mut groups: Vec<Vec<u32>> = (0..self.area.len())
            .map(|p| {
                self.entries[self.start[p] as usize..self.start[p + 1] as usize].iter().map(|e| e.particle).collect()
            })
            .collect();
        if self.params.hourglass > 0.0 {
            for i in 0..self.node_start.len() - 1 {
                let mut g = vec![i as u32];
                g.extend(
                    self.node_entries[self.node_start[i] as usize..self.node_start[i + 1] as usize].iter().map(|e| e.0),
                );
                groups.push(g);
            }
        }
        groups
    }
    /// Strain energies (membrane, shear, bending, hourglass control) at the last evaluation.
    pub fn strain_energies(&self) -> [f64; 4] {
        self.energy
    }
    pub fn params(&self) -> &ShellParams {
        &self.params
    }

    /// Internal forces (into accelerations), torques (into angular accelerations), energies.
    pub(crate) fn evaluate(&mut self, world: &mut World, dt: f64) {
        let params = &self.params;
        let mat = params.material;
        let h0 = params.thickness;
        let cm = mat.plane_modulus();
        let nu = mat.poisson;
        let gs = params.shear_stiffness(self.spacing);
        let bend = h0 * h0 * h0 / 12.0;
        let c = mat.membrane_speed();
        let ell = self.spacing;
        let (alpha, beta) = (params.alpha, params.beta);
        let viscous = alpha > 0.0 || beta > 0.0;
        let body = &mut world.bodies[self.body];
        let x = &body.particles.position;
        let v = &body.particles.velocity;
        let data = body.components.get_mut::<ShellData>().expect("shell data");
        let dir = &data.director;
        let omega = &data.angular_velocity;
        let (start, entries, reference, area) = (&self.start, &self.entries, &self.reference, &self.area);
        // 1. stress points
        self.flux.par_iter_mut().enumerate().with_min_len(256).for_each(|(p, out)| {
            let es = &entries[start[p] as usize..start[p + 1] as usize];
            let k = interpolate(es, x, dir);
            let r = &reference[p];
            let l = r.lambda;
            let to_orth = |m: Matrix2<f64>| l * m * l;
            let e = to_orth(sym(&strain_membrane(&k.a)) - sym(&strain_membrane(&r.a)));
            let g = l
                * (Vector2::new(k.a[0].dot(&k.d), k.a[1].dot(&k.d)) - Vector2::new(r.a[0].dot(&r.d), r.a[1].dot(&r.d)));
            let kap = to_orth(sym(&strain_bending(&k.a, &k.da)) - sym(&strain_bending(&r.a, &r.da)));
            let plane = |m: &Matrix2<f64>| {
                Matrix2::new(
                    m[(0, 0)] + nu * m[(1, 1)],
                    (1.0 - nu) * m[(0, 1)],
                    (1.0 - nu) * m[(1, 0)],
                    m[(1, 1)] + nu * m[(0, 0)],
                ) * cm
            };
            let mut nn = plane(&e) * h0;
            let mut tt = g * (gs * h0);
            let mut mm = plane(&kap) * bend;
            let energy = [0.5 * nn.component_mul(&e).sum(), 0.5 * tt.dot(&g), 0.5 * mm.component_mul(&kap).sum()];
            let mut power = 0.0;
            if viscous {
                // rates from velocities and ω × d
                let mut kr = Kin { a: [Vec3::zeros(); 2], d: Vec3::zeros(), da: [Vec3::zeros(); 2] };
                for en in es {
                    let j = en.particle as usize;
                    let dd = omega[j].cross(&dir[j]);
                    let s = en.shape;
                    kr.a[0] += v[j] * s.dphi[0];
                    kr.a[1] += v[j] * s.dphi[1];
                    kr.d += dd * s.phi;
                    kr.da[0] += dd * s.dphi[0];
                    kr.da[1] += dd * s.dphi[1];
                }
                let de = to_orth(sym(&rate_membrane(&k.a, &kr.a)));
                let dg = l * Vector2::new(kr.a[0].dot(&k.d) + k.a[0].dot(&kr.d), kr.a[1].dot(&k.d) + k.a[1].dot(&kr.d));
                let dk = to_orth(sym(&rate_bending(&k.a, &k.da, &kr.a, &kr.da)));
                let tau = |rate: f64| (alpha * ell * c + beta * ell * ell * rate) / (c * c);
                let (tm, ts, tb) = (tau(de.norm()), tau(dg.norm()), tau(0.5 * h0 * dk.norm()));
                let nv = plane(&de) * (h0 * tm);
                let tv = dg * (gs * h0 * ts);
                let mv = plane(&dk) * (bend * tb);
                power = area[p] * (nv.component_mul(&de).sum() + tv.dot(&dg) + mv.component_mul(&dk).sum());
                nn += nv;
                tt += tv;
                mm += mv;
            }
            // back to covariant components of the ξ chart
            let nc = l * nn * l;
            let tc = l * tt;
            let mc = l * mm * l;
            let w = area[p];
            let pa = |al: usize| {
                (k.a[0] * nc[(al, 0)]
                    + k.a[1] * nc[(al, 1)]
                    + k.d * tc[al]
                    + k.da[0] * mc[(al, 0)]
                    + k.da[1] * mc[(al, 1)])
                    * w
            };
            let q = (k.a[0] * tc[0] + k.a[1] * tc[1]) * w;
            let ra = |al: usize| (k.a[0] * mc[(al, 0)] + k.a[1] * mc[(al, 1)]) * w;
            *out = Flux {
                f: [pa(0), pa(1), q, ra(0), ra(1)],
                energy: energy.map(|en| en * w),
                power,
                e33: -nu / (1.0 - nu) * (e[(0, 0)] + e[(1, 1)]),
                curvature: {
                    let b = to_orth(sym(&strain_bending(&k.a, &k.da)));
                    let ev = b.symmetric_eigenvalues();
                    ev[0].abs().max(ev[1].abs())
                },
            };
        });
        // 2. hourglass residuals r_i = Q_i c_i − d^h(X_i)
        let khg = params.hourglass * cm * bend / (ell * ell);
        let pa_area = &data.area;
        let rot = &data.rotation;
        let cref = &self.node_reference;
        if khg > 0.0 {
            let (ns, ne) = (&self.node_start, &self.node_entries);
            self.residual.par_iter_mut().enumerate().with_min_len(256).for_each(|(i, r)| {
                let mut dh = Vec3::zeros();
                for &(j, phi) in &ne[ns[i] as usize..ns[i + 1] as usize] {
                    dh += dir[j as usize] * phi;
                }
                *r = rot[i] * cref[i] - dh;
            });
            let res = &self.residual;
            self.energy[3] = 0.5 * khg * reduce::sum(res.len(), |i| pa_area[i] * res[i].norm_squared());
        } else {
            self.energy[3] = 0.0;
        }
        let res = &self.residual;
        let (nas, na) = (&self.node_adj_start, &self.node_adj);
        // 3. gather at particles
        let flux = &self.flux;
        let (adj_start, adj) = (&self.adj_start, &self.adj);
        let mass = &body.particles.mass;
        let inertia = &data.inertia;
        let (acc, alpha_out, thick) =
            (&mut body.particles.acceleration, &mut data.angular_acceleration, &mut data.thickness);
        let fnorm2 = acc
            .par_iter_mut()
            .zip(alpha_out.par_iter_mut())
            .zip(thick.par_iter_mut())
            .enumerate()
            .with_min_len(256)
            .map(|(i, ((a, al), th))| {
                let (mut f, mut g) = (Vec3::zeros(), Vec3::zeros());
                let (mut ws, mut e33) = (0.0, 0.0);
                for &(p, e) in &adj[adj_start[i] as usize..adj_start[i + 1] as usize] {
                    let s = entries[e as usize].shape;
                    let fl = &flux[p as usize];
                    f -= fl.f[0] * s.dphi[0] + fl.f[1] * s.dphi[1];
                    g -= fl.f[2] * s.phi + fl.f[3] * s.dphi[0] + fl.f[4] * s.dphi[1];
                    let wt = s.phi.max(0.0) * area[p as usize];
                    ws += wt;
                    e33 += wt * fl.e33;
                }
                // the self term acts on the rotated reference e_i = Q_i c_i, which turns with particle i
                let mut torque_self = Vec3::zeros();
                if khg > 0.0 {
                    for &(k, phi) in &na[nas[i] as usize..nas[i + 1] as usize] {
                        g += res[k as usize] * (pa_area[k as usize] * phi * khg);
                    }
                    torque_self = (rot[i] * cref[i]).cross(&(res[i] * (-khg * pa_area[i])));
                }
                *a += f / mass[i];
                *al += (dir[i].cross(&g) + torque_self) / inertia[i];
                *th = h0 * (1.0 + if ws > 0.0 { e33 / ws } else { 0.0 });
                f.norm_squared()
            })
            .collect::<Vec<f64>>();
        data.internal_force_norm = reduce::sum(fnorm2.len(), |i| fnorm2[i]).sqrt();
        for c in 0..3 {
            self.energy[c] = reduce::sum(flux.len(), |p| flux[p].energy[c]);
        }
        // max is order independent: deterministic whatever the thread count
        self.current_curvature = flux.par_iter().map(|f| f.curvature).reduce(|| 0.0, f64::max);
        self.dissipated += dt * reduce::sum(flux.len(), |p| flux[p].power);
    }
}

fn interpolate(es: &[Entry], x: &[Vec3], dir: &[Vec3]) -> Kin {
    let mut k = Kin { a: [Vec3::zeros(); 2], d: Vec3::zeros(), da: [Vec3::zeros(); 2] };
    for e in es {
        let j = e.particle as usize;
        let s = e.shape;
        k.a[0] += x[j] * s.dphi[0];
        k.a[1] += x[j] * s.dphi[1];
        k.d += dir[j] * s.phi;
        k.da[0] += dir[j] * s.dphi[0];
        k.da[1] += dir[j] * s.dphi[1];
    }
    k
}

fn strain_membrane(a: &[Vec3; 2]) -> [[f64; 2]; 2] {
    let m = |i: usize, j: usize| 0.5 * a[i].dot(&a[j]);
    [[m(0, 0), m(0, 1)], [m(1, 0), m(1, 1)]]
}
fn strain_bending(a: &[Vec3; 2], da: &[Vec3; 2]) -> [[f64; 2]; 2] {
    let m = |i: usize, j: usize| 0.5 * (a[i].dot(&da[j]) + a[j].dot(&da[i]));
    [[m(0, 0), m(0, 1)], [m(1, 0), m(1, 1)]]
}
fn rate_membrane(a: &[Vec3; 2], ad: &[Vec3; 2]) -> [[f64; 2]; 2] {
    let m = |i: usize, j: usize| 0.5 * (ad[i].dot(&a[j]) + a[i].dot(&ad[j]));
    [[m(0, 0), m(0, 1)], [m(1, 0), m(1, 1)]]
}
fn rate_bending(a: &[Vec3; 2], da: &[Vec3; 2], ad: &[Vec3; 2], dad: &[Vec3; 2]) -> [[f64; 2]; 2] {
    let m = |i: usize, j: usize| 0.5 * (ad[i].dot(&da[j]) + a[i].dot(&dad[j]) + ad[j].dot(&da[i]) + a[j].dot(&dad[i]));
    [[m(0, 0), m(0, 1)], [m(1, 0), m(1, 1)]]
}

/// Rodrigues' formula: the rotation by angle |θ| about θ/|θ|.
pub fn rodrigues(theta: &Vec3) -> Mat3 {
    let t = theta.norm();
    let k = theta.cross_matrix();
    if t < 1e-8 {
        // series to second order: exact to rounding for such small angles
        return Mat3::identity() + k + k * k * 0.5;
    }
    Mat3::identity() + k * (t.sin() / t) + k * k * ((1.0 - t.cos()) / (t * t))
}

/// Gram–Schmidt on the columns: the nearest rotation for a matrix that has drifted by rounding.
pub(crate) fn orthonormalise(q: &mut Mat3) {
    let c0 = q.column(0).normalize();
    let c1 = (q.column(1) - c0 * c0.dot(&q.column(1))).normalize();
    let c2 = c0.cross(&c1);
    q.set_column(0, &c0);
    q.set_column(1, &c1);
    q.set_column(2, &c2);
}

fn shell_data(world: &mut World, body: BodyId) -> &mut ShellData {
    world.bodies[body].get_mut::<ShellData>().expect("a shell stage acts on a shell body")
}

impl Stage for ShellStage {
    fn name(&self) -> &str {
        &self.name
    }
    fn phase(&self) -> Phase {
        Phase::Internal
    }
    fn access(&self) -> Access {
        Access { reads: vec![self.body], writes: vec![self.body] }
    }
    fn init(&mut self, world: &mut World) -> Result<(), SimError> {
        let d = shell_data(world, self.body);
        let dirs = &mut d.director;
        let (q, n0) = (&d.rotation, &d.normal0);
        dirs.par_iter_mut().enumerate().for_each(|(i, di)| *di = q[i] * n0[i]);
        Ok(())
    }
    fn stable_dt(&self, world: &World) -> Option<StepLimit> {
        let p = &self.params;
        let ell = self.spacing;
        let cm = p.effective_membrane_speed(ell);
        let membrane = ell / cm;
        let s = p.inertia_factor(ell);
        let cs = p.shear_speed(ell);
        // the rotary equation sees the physical bending stiffness: its limit uses the physical membrane speed
        let rotation = (p.thickness * s.sqrt() / (3f64.sqrt() * cs)).min(ell * s.sqrt() / p.material.membrane_speed());
        // with fictitious in-plane masses, the normal translation (physical mass) still feels the membrane
        // stiffness through the curvature: ω = c_m κ
        let kappa = self.curvature.max(self.current_curvature);
        let curved = if p.relaxation_masses && kappa > 0.0 {
            1.0 / (p.material.membrane_speed() * kappa)
        } else {
            f64::INFINITY
        };
        let name = &world.bodies[self.body].name;
        let limits = [
            (membrane, "shell membrane"),
            (rotation, "shell rotation (shear)"),
            (curved, "shell membrane through curvature (relaxation masses)"),
        ];
        let (dt, what) = limits.into_iter().min_by(|a, b| a.0.total_cmp(&b.0)).expect("three limits");
        Some(StepLimit { dt, reason: format!("{what}, body {name}") })
    }
    fn after_drift(&mut self, world: &mut World, ctx: &StepCtx) -> Result<(), SimError> {
        let dt = ctx.dt;
        let b = &mut world.bodies[self.body];
        let x = &b.particles.position;
        let d = b.components.get_mut::<ShellData>().expect("shell data");
        let (n0, x0) = (&d.normal0, &d.initial_position);
        let alpha = &d.angular_acceleration;
        d.displacement.par_iter_mut().enumerate().for_each(|(i, u)| *u = x[i] - x0[i]);
        let err = d
            .angular_velocity
            .par_iter_mut()
            .zip(d.rotation.par_iter_mut())
            .zip(d.director.par_iter_mut())
            .enumerate()
            .with_min_len(1024)
            .map(|(i, ((w, q), di))| {
                *w += alpha[i] * (0.5 * dt);
                *w -= *di * w.dot(di);
                *q = rodrigues(&(*w * dt)) * *q;
                orthonormalise(q);
                *di = *q * n0[i];
                (q.transpose() * *q - Mat3::identity()).abs().max()
            })
            .reduce(|| 0.0, f64::max);
        self.orthonormality = self.orthonormality.max(err);
        Ok(())
    }
    fn forces(&mut self, world: &mut World, ctx: &StepCtx) -> Result<(), SimError> {
        self.evaluate(world, ctx.dt);
        Ok(())
    }
    fn after_kick(&mut self, world: &mut World, ctx: &StepCtx) -> Result<(), SimError> {
        let d = shell_data(world, self.body);
        let (alpha, dir) = (&d.angular_acceleration, &d.director);
        d.angular_velocity.par_iter_mut().enumerate().for_each(|(i, w)| {
            *w += alpha[i] * (0.5 * ctx.dt);
            *w -= dir[i] * w.dot(&dir[i]);
        });
        Ok(())
    }
    fn energy(&self, world: &World) -> EnergyShare {
        let d = world.bodies[self.body].get::<ShellData>().expect("shell data");
        let w = &d.angular_velocity;
        let kinetic = reduce::sum(w.len(), |i| 0.5 * d.inertia[i] * w[i].norm_squared());
        EnergyShare { kinetic, internal: self.energy.iter().sum(), dissipated: self.dissipated, external_work: 0.0 }
    }
    fn monitors(&self, _world: &World) -> Vec<(String, f64)> {
        let n = &self.name;
        vec![
            (format!("{n}:strain_membrane"), self.energy[0]),
            (format!("{n}:strain_shear"), self.energy[1]),
            (format!("{n}:strain_bending"), self.energy[2]),
            (format!("{n}:strain_hourglass"), self.energy[3]),
            (format!("{n}:viscous_dissipation"), self.dissipated),
            (format!("{n}:rotation_orthonormality_error"), self.orthonormality),
        ]
    }
}

/// Supports of a shell: chosen translation and rotation components of selected particles held at
/// prescribed rates (clamped edges, simple supports, symmetry planes, imposed displacement or rotation). Runs
/// after every force stage; reports the reaction force and moment it exerts.
#[derive(Debug)]
pub struct ShellSupport {
    pub name: String,
    pub body: BodyId,
    pub selection: Selection,
    /// Translation components held (x, y, z).
    pub translation: [bool; 3],
    /// Rotation components (about global x, y, z) held.
    pub rotation: [bool; 3],
    /// Prescribed velocity of the held translation components, times the ramp's rate (see `ramp`).
    pub velocity: Vec3,
    /// With a ramp, the held components move by `velocity × duration × ramp(t)` (a displacement-controlled
    /// load); without one, at the constant `velocity`.
    pub ramp: Option<Ramp>,
    /// Prescribed angular velocity (rad/s, global axes) of the held rotation components, with the same ramp
    /// as `velocity`: with a ramp the held components turn by `angular_velocity × duration × ramp(t)`. The
    /// rotation update keeps ω tangent to the shell, so a component along the normal (drilling) has no effect.
    pub angular_velocity: Vec3,
    /// In-plane mass factor of dynamic relaxation's fictitious masses (1 with physical masses): the
    /// reaction is computed from the force, m (a_n + f a_t).
    pub inplane_mass_factor: f64,
    reaction: Vec3,
    reaction_moment: Vec3,
}

impl ShellSupport {
    pub fn new(
        name: impl Into<String>,
        body: BodyId,
        selection: Selection,
        translation: [bool; 3],
        rotation: [bool; 3],
    ) -> Self {
        Self {
            name: name.into(),
            body,
            selection,
            translation,
            rotation,
            velocity: Vec3::zeros(),
            ramp: None,
            angular_velocity: Vec3::zeros(),
            inplane_mass_factor: 1.0,
            reaction: Vec3::zeros(),
            reaction_moment: Vec3::zeros(),
        }
    }
    /// The ramp's factor on the prescribed rates at `t`.
    fn rate_factor(&self, t: f64) -> f64 {
        match self.ramp {
            None | Some(Ramp::Step) => 1.0,
            Some(r) => r.duration() * r.rate(t),
        }
    }
    fn hold_velocities(&self, world: &mut World, t: f64) {
        let rate = self.rate_factor(t);
        let (vel, omega) = (self.velocity * rate, self.angular_velocity * rate);
        let n = world.bodies[self.body].particles.len();
        let idx = self.selection.indices(n);
        let b = &mut world.bodies[self.body];
        for &i in &idx {
            for c in 0..3 {
                if self.translation[c] {
                    b.particles.velocity[i][c] = vel[c];
                }
            }
        }
        let d = b.get_mut::<ShellData>().expect("shell data");
        for &i in &idx {
            for c in 0..3 {
                if self.rotation[c] {
                    d.angular_velocity[i][c] = omega[c];
                }
            }
        }
    }
    /// The reaction force of this support at the last evaluation, N.
    pub fn reaction(&self) -> Vec3 {
        self.reaction
    }
    /// The reaction moment (about each particle's own position, summed) on the held rotation components, N m.
    pub fn reaction_moment(&self) -> Vec3 {
        self.reaction_moment
    }
}

impl Stage for ShellSupport {
    fn name(&self) -> &str {
        &self.name
    }
    fn phase(&self) -> Phase {
        Phase::Constraints
    }
    fn access(&self) -> Access {
        Access { reads: vec![self.body], writes: vec![self.body] }
    }
    fn init(&mut self, world: &mut World) -> Result<(), SimError> {
        self.hold_velocities(world, world.time);
        Ok(())
    }
    fn forces(&mut self, world: &mut World, ctx: &StepCtx) -> Result<(), SimError> {
        let n = world.bodies[self.body].particles.len();
        let idx = self.selection.indices(n);
        let b = &mut world.bodies[self.body];
        let mut reaction = Vec3::zeros();
        let fs = self.inplane_mass_factor;
        let dir: Vec<Vec3> = {
            let d = b.get::<ShellData>().expect("shell data");
            idx.iter().map(|&i| d.director[i]).collect()
        };
        // the held particles move at a prescribed rate: what holds them balances the force on them (the
        // rate's own acceleration is neglected, as loads are applied slowly)
        for (k, &i) in idx.iter().enumerate() {
            let f = fictitious_force(&b.particles.acceleration[i], &dir[k], b.particles.mass[i], fs);
            for c in 0..3 {
                if self.translation[c] {
                    reaction[c] -= f[c];
                    b.particles.acceleration[i][c] = 0.0;
                }
            }
        }
        let d = b.get_mut::<ShellData>().expect("shell data");
        let mut moment = Vec3::zeros();
        for &i in &idx {
            for c in 0..3 {
                if self.rotation[c] {
                    // the torque on the particle, I α, is what the support balances
                    moment[c] -= d.inertia[i] * d.angular_acceleration[i][c];
                    d.angular_acceleration[i][c] = 0.0;
                }
            }
        }
        let _ = ctx;
        self.reaction = reaction;
        self.reaction_moment = moment;
        Ok(())
    }
    fn after_kick(&mut self, world: &mut World, ctx: &StepCtx) -> Result<(), SimError> {
        self.hold_velocities(world, ctx.time);
        Ok(())
    }
    fn monitors(&self, _world: &World) -> Vec<(String, f64)> {
        let n = &self.name;
        vec![
            (format!("{n}:reaction_x"), self.reaction.x),
            (format!("{n}:reaction_y"), self.reaction.y),
            (format!("{n}:reaction_z"), self.reaction.z),
            (format!("{n}:reaction_mx"), self.reaction_moment.x),
            (format!("{n}:reaction_my"), self.reaction_moment.y),
            (format!("{n}:reaction_mz"), self.reaction_moment.z),
        ]
    }
}

/// Consistent load weights: a load shared equally by the points X_q of a selection acts on the
/// interpolated fields there, u(X_q) = Σ_j Φ_j(X_q) u_j, so particle j receives the share Σ_q Φ_j(X_q)/n.
/// (MLS shape functions do not interpolate: putting the load on the selected particles alone excites an
/// oscillation of the director field near loaded edges, which grows with the load.)
pub fn load_weights(
    world: &World,
    body: BodyId,
    selection: &Selection,
    smoothing_ratio: f64,
) -> Result<Vec<(u32, f64)>, ShellError> {
    let b = &world.bodies[body];
    let d = b.get::<ShellData>().ok_or_else(|| ShellError::Invalid(format!("body `{}` is not a shell", b.name)))?;
    let x0 = &d.initial_position;
    let n = x0.len();
    let idx = selection.indices(n);
    let support = Support::new(x0, smoothing_ratio * b.spacing)?;
    let mut dense = vec![0.0; n];
    let share = 1.0 / idx.len().max(1) as f64;
    for &q in &idx {
        let (js, shapes) = support.at(x0[q], &d.normal0[q], q)?;
        for (j, s) in js.iter().zip(&shapes) {
            dense[*j as usize] += share * s.phi;
        }
    }
    Ok(dense.iter().enumerate().filter(|(_, w)| **w != 0.0).map(|(j, &w)| (j as u32, w)).collect())
}

/// A ramped total force (N) and moment (N·m) on a selection of a shell, spread by consistent weights
/// ([`load_weights`]). The moment's component along a particle's director is dropped: the shell has no
/// drilling rotation.
#[derive(Debug)]
pub struct ShellPointLoad {
    pub name: String,
    pub body: BodyId,
    pub force: Vec3,
    pub moment: Vec3,
    pub ramp: Ramp,
    weights: Vec<(u32, f64)>,
    work: f64,
}

impl ShellPointLoad {
    pub fn new(
        world: &World,
        name: impl Into<String>,
        body: BodyId,
        selection: &Selection,
        force: Vec3,
        moment: Vec3,
        ramp: Ramp,
        smoothing_ratio: f64,
    ) -> Result<Self, ShellError> {
        let weights = load_weights(world, body, selection, smoothing_ratio)?;
        Ok(Self { name: name.into(), body, force, moment, ramp, weights, work: 0.0 })
    }
}

impl Stage for ShellPointLoad {
    fn name(&self) -> &str {
        &self.name
    }
    fn phase(&self) -> Phase {
        Phase::Loads
    }
    fn access(&self) -> Access {
        Access { reads: vec![self.body], writes: vec![self.body] }
    }
    fn after_drift(&mut self, world: &mut World, ctx: &StepCtx) -> Result<(), SimError> {
        // velocities are v_{n+½} here: work of the load at t_{n+½} over the drift
        let s = self.ramp.factor(ctx.time - 0.5 * ctx.dt);
        let b = &world.bodies[self.body];
        let d = b.get::<ShellData>().expect("shell data");
        let p: f64 = self
            .weights
            .iter()
            .map(|&(j, w)| {
                let j = j as usize;
                let dj = d.director[j];
                let m = self.moment - dj * self.moment.dot(&dj);
                w * (self.force.dot(&b.particles.velocity[j]) + m.dot(&d.angular_velocity[j]))
            })
            .sum();
        self.work += ctx.dt * s * p;
        Ok(())
    }
    fn forces(&mut self, world: &mut World, ctx: &StepCtx) -> Result<(), SimError> {
        let s = self.ramp.factor(ctx.time);
        let b = &mut world.bodies[self.body];
        for &(j, w) in &self.weights {
            let j = j as usize;
            b.particles.acceleration[j] += self.force * (w * s / b.particles.mass[j]);
        }
        if self.moment != Vec3::zeros() {
            let d = b.get_mut::<ShellData>().expect("shell data");
            for &(j, w) in &self.weights {
                let j = j as usize;
                let dj = d.director[j];
                let m = (self.moment - dj * self.moment.dot(&dj)) * (w * s);
                d.angular_acceleration[j] += m / d.inertia[j];
            }
        }
        Ok(())
    }
    fn energy(&self, _world: &World) -> EnergyShare {
        EnergyShare { external_work: self.work, ..Default::default() }
    }
}

/// A ramped pressure on a shell's surface, following its current shape: the force on a particle is
/// p × a third of the current area vector of each triangle it belongs to. The area vector points along
/// the initial normal's side, so a positive pressure pushes the shell along +n.
#[derive(Debug)]
pub struct ShellPressure {
    pub name: String,
    pub body: BodyId,
    pub pressure: f64,
    pub ramp: Ramp,
    /// For each particle, its triangles (ascending), from the body's triangle list.
    tri_start: Vec<u32>,
    tri_adj: Vec<(u32, u32)>,
    force: Vec<Vec3>,
    last: Vec<Vec3>,
    work: f64,
}

impl ShellPressure {
    pub fn new(name: impl Into<String>, body: BodyId, pressure: f64, ramp: Ramp) -> Self {
        Self {
            name: name.into(),
            body,
            pressure,
            ramp,
            tri_start: Vec::new(),
            tri_adj: Vec::new(),
            force: Vec::new(),
            last: Vec::new(),
            work: 0.0,
        }
    }
}

impl Stage for ShellPressure {
    fn name(&self) -> &str {
        &self.name
    }
    fn phase(&self) -> Phase {
        Phase::Loads
    }
    fn access(&self) -> Access {
        Access { reads: vec![self.body], writes: vec![self.body] }
    }
    fn init(&mut self, world: &mut World) -> Result<(), SimError> {
        let b = &world.bodies[self.body];
        let tris = &b.get::<ShellData>().expect("shell data").triangles;
        let start: Vec<u32> = (0..=tris.len() as u32).map(|t| 3 * t).collect();
        (self.tri_start, self.tri_adj) = transpose(&start, |e| tris[e / 3][e % 3], b.particles.len());
        self.force = vec![Vec3::zeros(); b.particles.len()];
        self.last = vec![Vec3::zeros(); b.particles.len()];
        Ok(())
    }
    fn forces(&mut self, world: &mut World, ctx: &StepCtx) -> Result<(), SimError> {
        let p = self.pressure * self.ramp.factor(ctx.time);
        let b = &mut world.bodies[self.body];
        let tris = &b.get::<ShellData>().expect("shell data").triangles;
        let x = &b.particles.position;
        let (start, adj) = (&self.tri_start, &self.tri_adj);
        // each particle gathers a third of the current area vector of its triangles, in triangle order
        self.force.par_iter_mut().enumerate().with_min_len(1024).for_each(|(i, f)| {
            *f = Vec3::zeros();
            for &(t, _) in &adj[start[i] as usize..start[i + 1] as usize] {
                let [a, bb, c] = tris[t as usize].map(|q| q as usize);
                *f += (x[bb] - x[a]).cross(&(x[c] - x[a])) * (p / 6.0);
            }
        });
        // trapezoidal work over the last drift, velocities are v_{n+½} here
        let v = &b.particles.velocity;
        let (last, fo) = (&self.last, &self.force);
        self.work += ctx.dt * reduce::sum(fo.len(), |i| 0.5 * (last[i] + fo[i]).dot(&v[i]));
        let m = &b.particles.mass;
        b.particles.acceleration.par_iter_mut().enumerate().for_each(|(i, a)| *a += fo[i] / m[i]);
        std::mem::swap(&mut self.last, &mut self.force);
        Ok(())
    }
    fn energy(&self, _world: &World) -> EnergyShare {
        EnergyShare { external_work: self.work, ..Default::default() }
    }
}

/// The force behind acceleration `a` of a particle of mass m whose in-plane mass (across the director d) is
/// raised by `inplane`: m (a_n + inplane · a_t). With `inplane` = 1, simply m a.
fn fictitious_force(a: &Vec3, d: &Vec3, m: f64, inplane: f64) -> Vec3 {
    let an = d * a.dot(d);
    (an + (a - an) * inplane) * m
}

/// Dynamic relaxation for static answers.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Relaxation {
    /// Kinetic damping: whenever the body's kinetic energy (translation + rotation) passes a peak, every
    /// velocity is set to zero.
    Kinetic,
    /// Mass-proportional damping a −= c v, α −= c ω (c in 1/s).
    Viscous(f64),
}

/// Drives a shell body to static equilibrium and reports how far it is: the residual ‖f_int + f_ext‖ /
/// ‖f_int‖ over the free translation components. Runs after every load and before the supports (which
/// then zero the held components of the accelerations it has mapped through the fictitious masses).
#[derive(Debug)]
pub struct ShellRelaxation {
    pub body: BodyId,
    pub kind: Relaxation,
    /// In-plane mass factor of the fictitious relaxation masses (1: physical masses).
    inplane: f64,
    name: String,
    previous: f64,
    resets: u64,
    residual: f64,
    dissipated: f64,
}

impl ShellRelaxation {
    /// `params` are the body's shell parameters (for its fictitious masses).
    pub fn new(world: &World, body: BodyId, kind: Relaxation, params: &ShellParams) -> Self {
        let b = &world.bodies[body];
        Self {
            name: format!("relaxation:{}", b.name),
            body,
            kind,
            inplane: params.inplane_mass_factor(b.spacing),
            previous: 0.0,
            resets: 0,
            residual: f64::NAN,
            dissipated: 0.0,
        }
    }
    /// Forces from accelerations: m a with the in-plane part of a weighted by the fictitious factor.
    fn kinetic_scaled(&self, world: &World) -> f64 {
        let b = &world.bodies[self.body];
        let d = b.get::<ShellData>().expect("shell data");
        let p = &b.particles;
        reduce::sum(p.len(), |i| {
            let v = &p.velocity[i];
            let vn = d.director[i] * v.dot(&d.director[i]);
            0.5 * p.mass[i] * (vn.norm_squared() + self.inplane * (v - vn).norm_squared())
                + 0.5 * d.inertia[i] * d.angular_velocity[i].norm_squared()
        })
    }
}

impl Stage for ShellRelaxation {
    fn name(&self) -> &str {
        &self.name
    }
    fn phase(&self) -> Phase {
        Phase::Constraints
    }
    fn access(&self) -> Access {
        Access { reads: vec![self.body], writes: vec![self.body] }
    }
    fn forces(&mut self, world: &mut World, _ctx: &StepCtx) -> Result<(), SimError> {
        let b = &mut world.bodies[self.body];
        if self.inplane != 1.0 {
            let s = self.inplane;
            let d = b.components.get::<ShellData>().expect("shell data");
            let dir = &d.director;
            b.particles.acceleration.par_iter_mut().enumerate().for_each(|(i, a)| {
                let an = dir[i] * a.dot(&dir[i]);
                *a = an + (*a - an) / s;
            });
        }
        if let Relaxation::Viscous(c) = self.kind {
            let p = &mut b.particles;
            p.acceleration.par_iter_mut().zip(p.velocity.par_iter()).for_each(|(a, v)| *a -= v * c);
            let d = b.get_mut::<ShellData>().expect("shell data");
            let w = &d.angular_velocity;
            d.angular_acceleration.par_iter_mut().zip(w.par_iter()).for_each(|(a, w)| *a -= w * c);
        }
        Ok(())
    }
    fn after_drift(&mut self, world: &mut World, ctx: &StepCtx) -> Result<(), SimError> {
        if let Relaxation::Viscous(c) = self.kind {
            // power of the damping force at v_{n+½}
            self.dissipated += 2.0 * c * ctx.dt * self.kinetic_scaled(world);
        }
        Ok(())
    }
    fn after_kick(&mut self, world: &mut World, _ctx: &StepCtx) -> Result<(), SimError> {
        // the residual over the free components: the supports have zeroed the held ones
        let b = &world.bodies[self.body];
        let d = b.get::<ShellData>().expect("shell data");
        let p = &b.particles;
        let r2 = reduce::sum(p.len(), |i| {
            fictitious_force(&p.acceleration[i], &d.director[i], p.mass[i], self.inplane).norm_squared()
        });
        self.residual = if d.internal_force_norm > 0.0 { r2.sqrt() / d.internal_force_norm } else { 0.0 };
        if self.kind != Relaxation::Kinetic {
            return Ok(());
        }
        let ke = self.kinetic_scaled(world);
        if ke < self.previous {
            // the energy taken out is counted as dissipated
            self.dissipated += ke;
            self.resets += 1;
            let b = &mut world.bodies[self.body];
            b.particles.velocity.par_iter_mut().for_each(|v| *v = Vec3::zeros());
            let d = b.get_mut::<ShellData>().expect("shell data");
            d.angular_velocity.par_iter_mut().for_each(|w| *w = Vec3::zeros());
            self.previous = 0.0;
        } else {
            self.previous = ke;
        }
        Ok(())
    }
    fn energy(&self, world: &World) -> EnergyShare {
        // the fictitious in-plane mass carries kinetic energy beyond the physical ½ m v² the schedule counts
        let b = &world.bodies[self.body];
        let d = b.get::<ShellData>().expect("shell data");
        let p = &b.particles;
        let extra = (self.inplane - 1.0)
            * reduce::sum(p.len(), |i| {
                let v = &p.velocity[i];
                let vt = v - d.director[i] * v.dot(&d.director[i]);
                0.5 * p.mass[i] * vt.norm_squared()
            });
        EnergyShare { kinetic: extra, dissipated: self.dissipated, ..Default::default() }
    }
    fn monitors(&self, world: &World) -> Vec<(String, f64)> {
        let n = &self.name;
        vec![
            (format!("{n}:residual"), self.residual),
            (format!("{n}:kinetic_energy"), self.kinetic_scaled(world)),
            (format!("{n}:resets"), self.resets as f64),
        ]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::ShellMesh;

    fn setup(stress_points: bool) -> (World, ShellStage) {
        let mesh =
            ShellMesh::rectangle(Vec3::zeros(), Vec3::new(1.0, 0.0, 0.0), Vec3::new(0.0, 0.6, 0.0), 0.1).unwrap();
        let mat = ShellMaterial { density: 1000.0, young: 1e6, poisson: 0.3, shear_factor: 5.0 / 6.0 };
        let mut params = ShellParams::new(mat, 0.05);
        params.alpha = 0.0;
        params.stress_points = stress_points;
        params.hourglass = 0.5;
        let mut world = World::new(3);
        world.bodies.push(shell_body("s", &mesh, 0.1, &params).unwrap());
        let stage = ShellStage::new(&world, 0, params).unwrap();
        (world, stage)
    }

    fn energy_and_forces(world: &mut World, stage: &mut ShellStage) -> (f64, Vec<Vec3>, Vec<Vec3>) {
        for a in world.bodies[0].particles.acceleration.iter_mut() {
            *a = Vec3::zeros();
        }
        stage.forces(world, &StepCtx { time: 0.0, dt: 0.0, step: 0 }).unwrap();
        let b = &world.bodies[0];
        let d = b.get::<ShellData>().unwrap();
        let f = (0..b.particles.len()).map(|i| b.particles.acceleration[i] * b.particles.mass[i]).collect();
        let m = (0..b.particles.len()).map(|i| d.angular_acceleration[i] * d.inertia[i]).collect();
        (stage.energy.iter().sum(), f, m)
    }

    fn deform(world: &mut World, s: f64) {
        let b = &mut world.bodies[0];
        let d = b.components.get_mut::<ShellData>().unwrap();
        for i in 0..b.particles.len() {
            let x = d.initial_position[i];
            b.particles.position[i] =
                x + Vec3::new(0.01 * (3.0 * x.y).sin(), 0.02 * x.x * x.y, 0.05 * x.x * x.x + 0.01 * (5.0 * x.y).cos())
                    * s;
            d.rotation[i] = rodrigues(&(Vec3::new(0.1 * x.y, -0.2 * x.x, 0.0) * s));
            d.director[i] = d.rotation[i] * d.normal0[i];
        }
    }

    #[test]
    fn forces_and_torques_are_the_energy_gradient() {
        for sp in [true, false] {
            let (mut world, mut stage) = setup(sp);
            deform(&mut world, 1.0);
            let (_, f, m) = energy_and_forces(&mut world, &mut stage);
            let eps = 1e-6;
            for i in [0usize, 7, 30, 50] {
                for c in 0..3 {
                    let x0 = world.bodies[0].particles.position[i];
                    world.bodies[0].particles.position[i][c] = x0[c] + eps;
                    let (up, _, _) = energy_and_forces(&mut world, &mut stage);
                    world.bodies[0].particles.position[i][c] = x0[c] - eps;
                    let (um, _, _) = energy_and_forces(&mut world, &mut stage);
                    world.bodies[0].particles.position[i] = x0;
                    let fd = -(up - um) / (2.0 * eps);
                    assert!(
                        (fd - f[i][c]).abs() < 1e-5 * (1.0 + f[i].norm()),
                        "sp {sp} force {i} {c}: fd {fd} vs {}",
                        f[i][c]
                    );
                    // rotate the director of i by eps about axis c
                    let mut th = Vec3::zeros();
                    th[c] = eps;
                    let set = |world: &mut World, q: Mat3| {
                        let d = world.bodies[0].get_mut::<ShellData>().unwrap();
                        d.rotation[i] = q;
                        d.director[i] = q * d.normal0[i];
                    };
                    let q0 = world.bodies[0].get::<ShellData>().unwrap().rotation[i];
                    set(&mut world, rodrigues(&th) * q0);
                    let (up, _, _) = energy_and_forces(&mut world, &mut stage);
                    set(&mut world, rodrigues(&-th) * q0);
                    let (um, _, _) = energy_and_forces(&mut world, &mut stage);
                    set(&mut world, q0);
                    let fd = -(up - um) / (2.0 * eps);
                    assert!(
                        (fd - m[i][c]).abs() < 1e-5 * (1.0 + m[i].norm()),
                        "sp {sp} torque {i} {c}: fd {fd} vs {}",
                        m[i][c]
                    );
                }
            }
        }
    }

    #[test]
    fn rigid_motion_is_stress_free() {
        let (mut world, mut stage) = setup(true);
        let q = rodrigues(&Vec3::new(0.3, -0.7, 1.1));
        let b = &mut world.bodies[0];
        let d = b.components.get_mut::<ShellData>().unwrap();
        for i in 0..d.initial_position.len() {
            b.particles.position[i] = q * d.initial_position[i] + Vec3::new(1.0, 2.0, 3.0);
            d.rotation[i] = q;
            d.director[i] = q * d.normal0[i];
        }
        let (u, f, m) = energy_and_forces(&mut world, &mut stage);
        assert!(u.abs() < 1e-20, "{u}");
        let fmax = f.iter().chain(&m).map(|v| v.norm()).fold(0.0, f64::max);
        assert!(fmax < 1e-9, "{fmax}");
    }

    #[test]
    fn curved_shell_starts_unstressed_and_rotates_freely() {
        let mesh = ShellMesh::revolution(Vec3::zeros(), 2, (0.0, 1.5), 6, 0.1, |s| (0.5, 0.6 * s, 1.0, 0.0)).unwrap();
        let mat = ShellMaterial { density: 1000.0, young: 1e6, poisson: 0.3, shear_factor: 5.0 / 6.0 };
        let mut params = ShellParams::new(mat, 0.02);
        params.hourglass = 1.0;
        let mut world = World::new(3);
        world.bodies.push(shell_body("c", &mesh, 0.1, &params).unwrap());
        let mut stage = ShellStage::new(&world, 0, params).unwrap();
        let (u0, f0, m0) = energy_and_forces(&mut world, &mut stage);
        let q = rodrigues(&Vec3::new(0.4, 0.9, -0.3));
        let b = &mut world.bodies[0];
        let d = b.components.get_mut::<ShellData>().unwrap();
        for i in 0..d.initial_position.len() {
            b.particles.position[i] = q * d.initial_position[i];
            d.rotation[i] = q;
            d.director[i] = q * d.normal0[i];
        }
        let (u1, f1, m1) = energy_and_forces(&mut world, &mut stage);
        for (u, f, m) in [(u0, f0, m0), (u1, f1, m1)] {
            assert!(u.abs() < 1e-18, "{u}");
            let fmax = f.iter().chain(&m).map(|v| v.norm()).fold(0.0, f64::max);
            assert!(fmax < 1e-9, "{fmax}");
        }
    }

    #[test]
    fn consistent_load_weights_are_a_partition_of_unity() {
        let (world, _) = setup(true);
        let x0 = world.bodies[0].get::<ShellData>().unwrap().initial_position.clone();
        // the particles of the edge x = 1 (a loaded tip row): weights sum to 1 and reproduce its mean point
        let sel = Selection::Indices((0..x0.len() as u32).filter(|&i| (x0[i as usize].x - 1.0).abs() < 1e-9).collect());
        let w = load_weights(&world, 0, &sel, 1.0).unwrap();
        let total: f64 = w.iter().map(|&(_, v)| v).sum();
        assert!((total - 1.0).abs() < 1e-12, "{total}");
        let mean: Vec3 = w.iter().map(|&(j, v)| x0[j as usize] * v).sum();
        let Selection::Indices(idx) = &sel else { unreachable!() };
        let exact: Vec3 = idx.iter().map(|&i| x0[i as usize]).sum::<Vec3>() / idx.len() as f64;
        assert!((mean - exact).norm() < 1e-12, "{mean:?} vs {exact:?}");
    }
}
