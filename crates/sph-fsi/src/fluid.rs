//! The weakly compressible fluid stage.
//!
//! Per step (inside the kick–drift–kick of [`sph_core::schedule`]):
//! - after the drift: particles outside the open domain box are removed (mass and count recorded);
//! - forces, at x_{n+1} with the half-step velocities v_{n+½} the positions drifted with:
//!   1. continuity, ρ_{n+1} = ρ_n + Δt Dρ with
//!      Dρ_i = Σ_j m_j v_ij·∇_iW_ij + δ h c₀ Σ_j 2 ψ_ij (x_j − x_i)·∇_iW_ij / r_ij² · V_j,
//!      ψ_ij = (ρ_j − ρ_i) − ρ₀ g·(x_j − x_i)/c₀² (fluid pairs only; the hydrostatic part is not diffused).
//!      Density thus moves with the positions (a symplectic-Euler pairing with the velocity kicks); kicking
//!      density like velocity with an extrapolated predictor was measured unstable above Courant 0.25 in the
//!      dam break. Container walls show the continuity equation the fluid's extrapolated velocity with its
//!      normal part mirrored: with the walls' own zero velocity instead, acoustic fronts along the walls of a
//!      10-particle-high tube ran 4–10 % slow (first order in Δx). Other walls show zero: at a convex edge
//!      (a slot in a floor) the mirror would compress the flow turning past it ([`WallData::mirror`]);
//!   2. pressures from the equation of state; wall particles get a pressure, density and (no-slip) velocity
//!      extrapolated from the fluid (Adami et al. 2012);
//!   3. momentum a_i = −Σ_j m_j (p_i/ρ_i² + p_j/ρ_j² + Π_ij) ∇_iW_ij, with Monaghan's
//!      Π_ij = (−α c₀ μ_ij + β μ_ij²)/ρ̄_ij, μ_ij = h v_ij·x_ij/(r_ij² + 0.01h²) when v_ij·x_ij < 0 (between
//!      fluid particles, and with no-slip walls only), plus the laminar viscosity of Morris et al. (1997),
//!      a_i += Σ_j m_j 2μ/(ρ_i ρ_j) (x_ij·∇_iW_ij)/(r_ij² + 0.01h²) v_ij (dynamic viscosity μ; between fluid
//!      particles, and with no-slip walls through their ghost velocity −ṽ). Both dissipate what they remove
//!      from the kinetic energy (the `dissipated` share); the laminar term limits the step to
//!      Δt ≤ 0.125 h² ρ_min/μ;
//! - with `gradient_correction`, the continuity sweep also accumulates the moment matrix
//!   B_i = Σ_j V_j ∇_iW_ij ⊗ (x_j − x_i) over fluid and wall neighbours (V_j = m_j/ρ_j, walls their volume)
//!   and L_i = B_i⁻¹ (the identity, counted as a fallback, where the condition estimate of B_i exceeds
//!   [`CORRECTION_MAX_CONDITION`]). The velocity divergence of step 1 uses L_i∇_iW_ij (fluid and wall
//!   pairs) and the pressure term of step 3 between fluid particles becomes
//!   −Σ_j m_j (p_i/ρ_i² L_i + p_j/ρ_j² L_j)∇_iW_ij: antisymmetric in i, j, so momentum is conserved pairwise,
//!   and exactly the work of the corrected continuity equation, so the fluid's energy balance holds.
//!   The diffusion and viscous terms, and the wall pairs of step 3, keep the plain gradient;
//! - wall distance: for each fluid particle, the nearest wall face among its wall neighbours whose face is
//!   known, y_i = min (x_i − x_w)·n_w − d_w (d_w: the wall particle's depth below its face), over the wall
//!   particles the fluid particle lies outside of ((x_i − x_w)·n_w ≥ 0: the far face of a thin wall is not
//!   its face) and whose face patch it projects onto (|lateral offset| ≤ ½Δx_w √(d−1): the face of a floor
//!   does not extend into an opening beside it);
//! - with `wall_function`, the law of the wall ([`crate::wall_law`]): the walls stay free slip for the
//!   terms of step 3 and the particle feels a_i = −2 u_τ² |∇γ_i| û_i, where u_τ solves Spalding's law for
//!   the tangential speed |u_i| at y_i (floored at 0.1h), û_i = u_i/|u_i| and ∇γ_i = Σ_w V_w ∇_iW_iw, whose
//!   length is the surface kernel ∫W dS (its integral over the fluid side of a plane wall is ½: hence the
//!   factor 2, and the layer as a whole feels ∫τ_w dS). The drag is stable under the viscous step limit;
//! - with `wall_contact`, a particle past a wall face (y_i < 0) is pushed back along that face's normal by
//!   a_i = ω²(−y_i) n + 2ω max(−v_i·n, 0) n, ω = ½ c₀/h (the fluid's acoustic stiffness; ω Δt ≤ ½ × the
//!   Courant factor); the damping share counts as dissipated. Adami walls otherwise hold fluid by pressure
//!   only, and a thin spreading layer, whose compression the density diffusion spreads away, sinks slowly
//!   into the floor;
//!
//! Every loop writes only its own particle's entry (the one shared write, the continuity sweep marking the
//! walls that have a fluid neighbour, only ever sets a flag, so its outcome is order-free); neighbours come
//! from the scene's grid in a fixed order, so results do not depend on the thread count. The continuity
//! sweep records the fluid particles' neighbour pairs and the momentum pass reads them back; wall particles
//! without a fluid neighbour skip the extrapolation sweep (its result there is the background state).

use crate::eos::{Eos, Tension};
use crate::wall_law;
use rayon::prelude::*;
use sph_core::correction::MomentMatrix;
use sph_core::grid::{Aabb, NeighborGrid};
use sph_core::kernel::{Kernel, ScaledKernel};
use sph_core::particles::{FieldMut, FieldRef};
use sph_core::reduce;
use sph_core::stage::{Access, EnergyShare, Phase, SimError, Stage, StepCtx, StepLimit};
use sph_core::world::{BodyData, BodyId, NeighbourRequest, NeighbourhoodId, World};
use sph_core::{Mat3, Vec3};
use std::any::Any;
use std::sync::atomic::{AtomicBool, Ordering};

/// The fluid's own fields.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct FluidData {
    pub density: Vec<f64>,
    pub pressure: Vec<f64>,
    /// Dρ/dt from the last force evaluation.
    pub density_rate: Vec<f64>,
    /// Initial index of each particle (stays with it when others leave the domain).
    pub id: Vec<i64>,
}

impl FluidData {
    pub fn new(n: usize, rho0: f64) -> Self {
        Self { density: vec![rho0; n], pressure: vec![0.0; n], density_rate: vec![0.0; n], id: (0..n as i64).collect() }
    }
}

impl BodyData for FluidData {
    fn fields(&self) -> Vec<(&'static str, FieldRef<'_>)> {
        vec![
            ("density", FieldRef::Scalar(&self.density)),
            ("pressure", FieldRef::Scalar(&self.pressure)),
            ("density_rate", FieldRef::Scalar(&self.density_rate)),
            ("id", FieldRef::Int(&self.id)),
        ]
    }
    fn per_particle(&mut self) -> Vec<FieldMut<'_>> {
        vec![
            FieldMut::Scalar(&mut self.density),
            FieldMut::Scalar(&mut self.pressure),
            FieldMut::Scalar(&mut self.density_rate),
            FieldMut::Int(&mut self.id),
        ]
    }
    fn as_any(&self) -> &dyn Any {
        self
    }
    fn as_any_mut(&mut self) -> &mut dyn Any {
        self
    }
}

/// A wall body's own fields: each particle's face, as the unit normal pointing out of the wall into the fluid
/// side (zero where unknown) and the particle's depth below that face, and the pressure the fluid
/// extrapolates onto each wall particle (what a pressure sensor in the wall reads).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct WallData {
    pub normal: Vec<Vec3>,
    pub depth: Vec<f64>,
    pub pressure: Vec<f64>,
    /// Whether the continuity equation sees the fluid's velocity with its normal part mirrored at this wall.
    /// Right for faces that are planar across the kernel and meet at concave corners only (a container seen
    /// from inside). Wrong at a convex edge, where the fluid turns around the wall: the edge's particles
    /// mirror the flow going past them, as if it ran into the wall. A floor slot's Cd fell from 0.638 to 0.58
    /// at b/16 that way.
    pub mirror: bool,
}

impl WallData {
    pub fn new(normal: Vec<Vec3>, depth: Vec<f64>, mirror: bool) -> Self {
        let n = normal.len();
        assert_eq!(depth.len(), n, "one depth per wall particle");
        Self { normal, depth, pressure: vec![0.0; n], mirror }
    }
}

impl BodyData for WallData {
    fn fields(&self) -> Vec<(&'static str, FieldRef<'_>)> {
        vec![
            ("normal", FieldRef::Vector(&self.normal)),
            ("depth", FieldRef::Scalar(&self.depth)),
            ("pressure", FieldRef::Scalar(&self.pressure)),
        ]
    }
    fn per_particle(&mut self) -> Vec<FieldMut<'_>> {
        vec![
            FieldMut::Vector(&mut self.normal),
            FieldMut::Scalar(&mut self.depth),
            FieldMut::Scalar(&mut self.pressure),
        ]
    }
    fn as_any(&self) -> &dyn Any {
        self
    }
    fn as_any_mut(&mut self) -> &mut dyn Any {
        self
    }
}

/// Physical and numerical parameters of one fluid body.
#[derive(Clone, Debug, PartialEq)]
pub struct FluidParams {
    pub eos: Eos,
    pub tension: Tension,
    /// Monaghan artificial viscosity (linear and quadratic).
    pub alpha: f64,
    pub beta: f64,
    /// Dynamic viscosity μ [Pa·s] of the laminar (Morris) term; 0: off.
    pub viscosity: f64,
    /// δ-SPH density diffusion coefficient (None: off).
    pub delta: Option<f64>,
    /// No-slip walls (else free slip).
    pub no_slip: bool,
    /// Wall friction from the law of the wall ([`crate::wall_law`]) instead of a resolved no-slip layer: the
    /// walls stay free slip for the particle terms and add a traction −2 τ_w/ρ |∇γ_i| û_i (needs `viscosity`).
    pub wall_function: bool,
    /// Wall contact: a fluid particle found past a wall face (where the walls' normals are known) is pushed
    /// back out by a critically damped spring of the fluid's acoustic stiffness (ω = ½ c₀/h).
    pub wall_contact: bool,
    /// Gravity, for the hydrostatic parts of the wall pressure and of the density diffusion.
    pub gravity: Vec3,
    /// Open domain: particles leaving this box are removed.
    pub domain: Option<Aabb>,
    /// First-order kernel gradient correction (see [`CORRECTION_MAX_CONDITION`]) in the continuity equation
    /// and the momentum pressure term.
    pub gradient_correction: bool,
}

/// With the gradient correction on, a particle whose moment matrix B_i has a condition estimate
/// (‖B‖₁‖B⁻¹‖₁) above this keeps the plain kernel gradient. A particle inside a full, regular neighbourhood
/// has a condition near 1 and one at a flat free surface or a wall about 3–6; a fragment of a splash with a
/// handful of neighbours in a line lies far beyond.
pub const CORRECTION_MAX_CONDITION: f64 = 50.0;

/// Fluid particles per chunk of the recorded neighbour pairs (fixed: results do not depend on it or on the
/// thread count, only the parallel granularity does).
const PAIR_CHUNK: usize = 128;

/// One neighbour pair as the continuity sweep saw it: the neighbour's global (grid) index only. The momentum
/// pass recomputes x_j − x_i from the grid's stored positions exactly as the sweep did (the same minimum
/// image, bitwise the same numbers), so a pair costs 4 bytes (≈ 300 B per particle in 3-D) instead of the
/// 48 of a stored displacement, length and kernel factor (3.5 KB per particle), while the momentum pass
/// still skips the grid's cell scan and its candidates outside the support.
type Pair = u32;

/// The pairs of PAIR_CHUNK consecutive fluid particles: particle k's are pairs[start[k]..start[k + 1]].
/// The buffers are kept from step to step, so a step allocates nothing here once they have grown.
#[derive(Clone, Debug, Default)]
struct PairChunk {
    start: Vec<u32>,
    pairs: Vec<Pair>,
    /// In 2-D only, each pair's (dW/dr)/r as the sweep computed it (8 B more a pair; ≈ 20 neighbours in 2-D,
    /// so ≈ 170 B a particle, against ≈ 600 B for the ≈ 74 neighbours of 3-D, which recompute it instead).
    factor: Vec<f64>,
}

/// One neighbour's state as a sweep reads it, fluid and wall particles alike (one cache line instead of
/// several arrays, and no branch on the particle's body): velocity, mass, density, and a sweep-specific
/// scalar (the volume for continuity, p/ρ² for momentum).
#[derive(Clone, Copy, Debug, Default)]
struct Gather {
    v: Vec3,
    m: f64,
    rho: f64,
    x: f64,
    /// The position the grid stored at its last update (momentum pass only: the recorded pairs' x_j).
    pos: Vec3,
}

impl PairChunk {
    fn clear(&mut self) {
        self.start.clear();
        self.pairs.clear();
        self.factor.clear();
    }
    /// Closes the last particle's range.
    fn seal(&mut self) {
        self.start.push(self.pairs.len() as u32);
    }
}

/// The δ-SPH diffusion of fluid pair i–j with its sign for `Dρ_i -= …`: δ ψ_ij (dW/dr)/r V_j, where
/// ψ_ij = (ρ_j − ρ_i) − (hydrostatic part `hydro` = ρ₀ g·(x_j − x_i)/c₀²) and (x_j − x_i)·∇_iW_ij / r² =
/// −(dW/dr)/r = −`f`. One expression for the plain and the corrected continuity sweeps.
#[inline]
fn diffusion(dc: f64, sj: &Gather, ri: f64, hydro: f64, f: f64) -> f64 {
    let psi = (sj.rho - ri) - hydro;
    dc * psi * f * sj.x
}

/// Sweeps particle `i`'s neighbours, appends them to `chunk` as the next particle's pairs, and calls
/// `each(j, x_j − x_i, (dW/dr)/r, ∇_iW_ij)` for each.
#[inline]
fn record(
    grid: &NeighborGrid,
    kernel: &ScaledKernel,
    chunk: &mut PairChunk,
    i: usize,
    mut each: impl FnMut(usize, Vec3, f64, Vec3),
) {
    chunk.start.push(chunk.pairs.len() as u32);
    let keep = grid.config().dim == 2;
    grid.for_each_neighbor(i, |j, d, r| {
        let f = kernel.grad_factor(r);
        chunk.pairs.push(j as Pair);
        if keep {
            chunk.factor.push(f);
        }
        each(j, d, f, (-d) * f);
    });
}

/// The fluid stage of one fluid body and the wall bodies that bound it.
pub struct FluidStage {
    fluid: BodyId,
    walls: Vec<BodyId>,
    params: FluidParams,
    kernel: Kernel,
    h: f64,
    wall_volume: Vec<f64>,
    wall_normal: Vec<Vec3>,
    /// The normal the continuity equation mirrors the fluid's velocity about (zero where it does not).
    wall_mirror: Vec<Vec3>,
    /// Half each wall particle's spacing (V^{1/d}/2): the radius of its patch of the face.
    wall_half: Vec<f64>,
    /// Each wall particle's depth below its face (0 where the face is unknown).
    wall_depth: Vec<f64>,
    /// Velocity the walls show the fluid's continuity equation: the fluid's, with the normal part relative
    /// to the wall mirrored (container walls), or the wall's own.
    wall_vc: Vec<Vec3>,
    /// Whether any of the walls has a prescribed motion (then the wall conditions read their velocities).
    moving_walls: bool,
    /// Work done on the fluid by moving walls since t = 0.
    wall_work: f64,
    wall_p: Vec<f64>,
    wall_rho: Vec<f64>,
    dissipated: f64,
    tension_clamps: u64,
    /// Particle-steps in which the wall contact pushed a particle back out of a wall.
    wall_contacts: u64,
    outflow_mass: f64,
    outflow_count: u64,
    /// The correction matrices L_i of the last force evaluation (gradient correction only; identity where
    /// the particle fell back to the plain gradient).
    correction: Vec<Mat3>,
    correction_fallbacks: u64,
    pairs: Vec<PairChunk>,
    /// Neighbour state packed for the continuity and momentum sweeps (buffers kept between steps).
    gather_c: Vec<Gather>,
    gather_m: Vec<Gather>,
    /// Per wall particle: has it a fluid neighbour this step (set by the continuity sweep).
    wet: Vec<AtomicBool>,
    /// The grid over the fluid and its walls (see [`Stage::neighbourhoods`]).
    neighbourhood: NeighbourhoodId,
    name: String,
}

impl FluidStage {
    pub fn new(fluid: BodyId, walls: Vec<BodyId>, params: FluidParams, kernel: Kernel, h: f64, name: String) -> Self {
        Self {
            fluid,
            walls,
            params,
            kernel,
            h,
            wall_volume: Vec::new(),
            wall_normal: Vec::new(),
            wall_mirror: Vec::new(),
            wall_half: Vec::new(),
            wall_depth: Vec::new(),
            wall_vc: Vec::new(),
            moving_walls: false,
            wall_work: 0.0,
            wall_p: Vec::new(),
            wall_rho: Vec::new(),
            dissipated: 0.0,
            tension_clamps: 0,
            wall_contacts: 0,
            outflow_mass: 0.0,
            outflow_count: 0,
            correction: Vec::new(),
            correction_fallbacks: 0,
            pairs: Vec::new(),
            gather_c: Vec::new(),
            gather_m: Vec::new(),
            wet: Vec::new(),
            neighbourhood: 0,
            name,
        }
    }

    /// Walls that move (a prescribed motion): the wall conditions then take each wall particle's velocity,
    /// for the no-slip ghost velocity, the continuity equation's mirror, the wall contact's damper and the
    /// law of the wall, and the work the walls do on the fluid enters the energy balance. A wall's
    /// acceleration is not part of the pressure extrapolation (exact for walls moving at a constant velocity).
    pub fn with_moving_walls(mut self, moving: bool) -> Self {
        self.moving_walls = moving;
        self
    }

    /// The bodies of the stage's neighbour grid, in grid order: the fluid, then its walls.
    fn grid_bodies(&self) -> Vec<BodyId> {
        let mut b = vec![self.fluid];
        b.extend(&self.walls);
        b
    }

    /// Every wall particle's velocity, in the stage's wall order.
    fn wall_velocities(&self, world: &World) -> Vec<Vec3> {
        self.walls.iter().flat_map(|&w| world.bodies[w].particles.velocity.iter().copied()).collect()
    }

    /// Total mass of the particles that left the open domain so far.
    pub fn outflow_mass(&self) -> f64 {
        self.outflow_mass
    }
    pub fn outflow_count(&self) -> u64 {
        self.outflow_count
    }
    /// How many times a pressure was clamped by the tension cut-off.
    pub fn tension_clamps(&self) -> u64 {
        self.tension_clamps
    }
    /// With the gradient correction: the matrices L_i of the last force evaluation, one per fluid particle
    /// (the identity where the particle kept the plain gradient); empty without it.
    pub fn correction_matrices(&self) -> &[Mat3] {
        &self.correction
    }
    /// With the gradient correction: how many times, summed over steps and particles, a particle kept the
    /// plain gradient because its moment matrix was ill-conditioned.
    pub fn correction_fallbacks(&self) -> u64 {
        self.correction_fallbacks
    }

    fn data<'w>(&self, world: &'w World) -> &'w FluidData {
        world.bodies[self.fluid].get::<FluidData>().expect("fluid body carries FluidData")
    }

    fn remove_outside(&mut self, world: &mut World) {
        let Some(dom) = self.params.domain else { return };
        let dim = world.dim;
        let body = &mut world.bodies[self.fluid];
        let keep: Vec<bool> = body
            .particles
            .position
            .par_iter()
            .map(|p| (0..dim).all(|a| p[a] >= dom.min[a] && p[a] <= dom.max[a]))
            .collect();
        if keep.iter().all(|&k| k) {
            return;
        }
        let p = &body.particles;
        self.outflow_mass += reduce::sum(keep.len(), |i| if keep[i] { 0.0 } else { p.mass[i] });
        self.outflow_count += keep.iter().filter(|&&k| !k).count() as u64;
        body.retain(&keep);
    }

    #[inline]
    fn clamp(&self, p: f64) -> (f64, bool) {
        match self.params.tension {
            Tension::Cutoff { p_min } if p < p_min => (p_min, true),
            _ => (p, false),
        }
    }
}

impl Stage for FluidStage {
    fn name(&self) -> &str {
        &self.name
    }
    fn phase(&self) -> Phase {
        Phase::Internal
    }
    fn access(&self) -> Access {
        let mut bodies = vec![self.fluid];
        bodies.extend(&self.walls);
        Access { reads: bodies.clone(), writes: bodies }
    }
    fn owns(&self) -> Vec<(BodyId, &'static str)> {
        vec![(self.fluid, "density")]
    }
    /// The fluid and its walls in one grid, the fluid first: the sweeps tell a wall neighbour by its index.
    fn neighbourhoods(&self) -> Vec<NeighbourRequest> {
        vec![NeighbourRequest { bodies: self.grid_bodies(), radius: self.kernel.radius(self.h) }]
    }

    fn init(&mut self, world: &mut World) -> Result<(), SimError> {
        self.wall_volume = self.walls.iter().flat_map(|&w| world.bodies[w].particles.volume.iter().copied()).collect();
        let n = self.wall_volume.len();
        self.wall_normal = Vec::with_capacity(n);
        self.wall_mirror = Vec::with_capacity(n);
        self.wall_depth = Vec::with_capacity(n);
        for &w in &self.walls {
            let b = &world.bodies[w];
            let m = b.particles.len();
            // a wall without faces: zero normals (no mirror, no contact, no wall function there)
            let (normal, depth, mirror) = match b.get::<WallData>() {
                Some(d) => (d.normal.clone(), d.depth.clone(), d.mirror),
                None => (vec![Vec3::zeros(); m], vec![0.0; m], false),
            };
            self.wall_mirror.extend(normal.iter().map(|&v| if mirror { v } else { Vec3::zeros() }));
            self.wall_normal.extend(normal);
            self.wall_depth.extend(depth);
        }
        let dim = world.dim as f64;
        self.wall_half = self.wall_volume.iter().map(|v| 0.5 * v.powf(1.0 / dim)).collect();
        self.wall_vc = if self.moving_walls { self.wall_velocities(world) } else { vec![Vec3::zeros(); n] };
        self.wet = (0..n).map(|_| AtomicBool::new(false)).collect();
        self.wall_p = vec![0.0; n];
        self.wall_rho = vec![self.params.eos.rho0; n];
        self.neighbourhood = world.neighbourhood(&self.grid_bodies()).ok_or_else(|| SimError::Stage {
            stage: self.name.clone(),
            time: world.time,
            body: None,
            particle: None,
            message: "the neighbourhood of the fluid and its walls was not built".into(),
        })?;
        Ok(())
    }

    fn stable_dt(&self, world: &World) -> Option<StepLimit> {
        let p = &world.bodies[self.fluid].particles;
        if p.is_empty() {
            return None;
        }
        let mut vmax = p.velocity.par_iter().map(|v| v.norm()).reduce(|| 0.0, f64::max);
        if self.moving_walls {
            for &w in &self.walls {
                vmax = world.bodies[w].particles.velocity.iter().map(|v| v.norm()).fold(vmax, f64::max);
            }
        }
        let amax = p.acceleration.par_iter().map(|a| a.norm()).reduce(|| 0.0, f64::max);
        let name = &world.bodies[self.fluid].name;
        let acoustic = self.h / (self.params.eos.c0 + vmax);
        let force = if amax > 0.0 { (self.h / amax).sqrt() } else { f64::INFINITY };
        let viscous = if self.params.viscosity > 0.0 {
            let rho_min = self.data(world).density.par_iter().copied().reduce(|| f64::INFINITY, f64::min);
            0.125 * self.h * self.h * rho_min / self.params.viscosity
        } else {
            f64::INFINITY
        };
        let limits = [(acoustic, "acoustic"), (force, "force"), (viscous, "viscous")];
        let (dt, kind) = limits.into_iter().fold(limits[0], |a, b| if b.0 < a.0 { b } else { a });
        Some(StepLimit { dt, reason: format!("{kind}, body {name}") })
    }

    fn after_drift(&mut self, world: &mut World, _ctx: &StepCtx) -> Result<(), SimError> {
        self.remove_outside(world);
        Ok(())
    }

    fn forces(&mut self, world: &mut World, ctx: &StepCtx) -> Result<(), SimError> {
        let w: &World = world;
        let nb = &w.neighbourhoods[self.neighbourhood];
        let grid = &nb.grid;
        let nf = nb.range(self.fluid).end;
        let fl = &w.bodies[self.fluid].particles;
        let data = self.data(w);
        let eos = self.params.eos;
        let (h, g) = (self.h, self.params.gravity);
        let kh = self.kernel.at(h);
        let c0 = eos.c0;
        let delta = self.params.delta.map(|d| 2.0 * d * h * c0);
        let wall_volume = &self.wall_volume;
        let wall_rho = &self.wall_rho;
        let wall_vc = &self.wall_vc;
        let moving = self.moving_walls;
        let wall_v = if moving { self.wall_velocities(w) } else { Vec::new() };
        let wall_v = &wall_v;
        let wall_velocity = |k: usize| if moving { wall_v[k] } else { Vec3::zeros() };

        // 1. continuity with the velocities the positions just drifted with: ρ_{n+1} = ρ_n + Δt Dρ. The sweep
        // also records each fluid particle's neighbour pairs (index, x_j − x_i, r, (dW/dr)/r), which the
        // momentum pass reads back instead of sweeping the grid again.
        let correct = self.params.gradient_correction;
        let dim = w.dim;
        let mut pairs = std::mem::take(&mut self.pairs);
        pairs.resize_with(nf.div_ceil(PAIR_CHUNK), PairChunk::default);
        pairs.truncate(nf.div_ceil(PAIR_CHUNK));
        let mut rate = vec![0.0; nf];
        let kg = eos.rho0 / (c0 * c0);
        // what the continuity sweep reads of a neighbour, packed by grid index (fluid, then walls): the
        // velocity it shows, its mass, density and volume
        let mut cs = std::mem::take(&mut self.gather_c);
        cs.resize(nf + wall_volume.len(), Gather::default());
        {
            let (csf, csw) = cs.split_at_mut(nf);
            csf.par_iter_mut().enumerate().with_min_len(1024).for_each(|(j, s)| {
                let (m, r) = (fl.mass[j], data.density[j]);
                *s = Gather { v: fl.velocity[j], m, rho: r, x: m / r, pos: Vec3::zeros() };
            });
            csw.par_iter_mut().enumerate().with_min_len(1024).for_each(|(k, s)| {
                let (r, v) = (wall_rho[k], wall_volume[k]);
                *s = Gather { v: wall_vc[k], m: r * v, rho: r, x: v, pos: Vec3::zeros() };
            });
        }
        let cs = cs;
        // walls with a fluid neighbour (the neighbour relation is symmetric): the others need no sweep
        let wet = &self.wet;
        wet.par_iter().for_each(|f| f.store(false, Ordering::Relaxed));
        let mut lmat = if correct { vec![Mat3::identity(); nf] } else { Vec::new() };
        let mut fallback = if correct { vec![false; nf] } else { Vec::new() };
        if correct {
            // With the gradient correction, the same sweep accumulates B_i = Σ_j V_j ∇_iW_ij ⊗ (x_j − x_i) and
            // T_i = Σ_j m_j (v_i − v_j) ⊗ ∇_iW_ij, and Dρ_i = L_i : T_i = Σ_j m_j v_ij·(L_i ∇_iW_ij), L_i = B_i⁻¹.
            pairs
                .par_iter_mut()
                .zip(rate.par_chunks_mut(PAIR_CHUNK))
                .zip(lmat.par_chunks_mut(PAIR_CHUNK))
                .zip(fallback.par_chunks_mut(PAIR_CHUNK))
                .enumerate()
                .for_each(|(c, (((chunk, rates), ls), fbs))| {
                    let first = c * PAIR_CHUNK;
                    chunk.clear();
                    for k in 0..rates.len() {
                        let i = first + k;
                        let (vi, ri) = (fl.velocity[i], data.density[i]);
                        let mut b = MomentMatrix::new(dim);
                        let mut t = Mat3::zeros();
                        let mut diff = 0.0;
                        record(grid, &kh, chunk, i, |j, d, f, gw| {
                            let sj = &cs[j];
                            b.add(sj.x, &gw, &d);
                            t += (vi - sj.v) * (gw * sj.m).transpose();
                            if j < nf {
                                if let Some(dc) = delta {
                                    diff -= diffusion(dc, sj, ri, kg * g.dot(&d), f);
                                }
                            } else {
                                wet[j - nf].store(true, Ordering::Relaxed);
                            }
                        });
                        let (l, ok) = match b.inverse(CORRECTION_MAX_CONDITION) {
                            Ok(l) => (l, true),
                            Err(_) => (Mat3::identity(), false),
                        };
                        rates[k] = l.component_mul(&t).sum() + diff;
                        ls[k] = l;
                        fbs[k] = !ok;
                    }
                    chunk.seal();
                });
        } else {
            pairs.par_iter_mut().zip(rate.par_chunks_mut(PAIR_CHUNK)).enumerate().for_each(|(c, (chunk, rates))| {
                let first = c * PAIR_CHUNK;
                chunk.clear();
                for (k, rate) in rates.iter_mut().enumerate() {
                    let i = first + k;
                    let (vi, ri) = (fl.velocity[i], data.density[i]);
                    let mut drho = 0.0;
                    record(grid, &kh, chunk, i, |j, d, f, gw| {
                        // walls show the fluid's velocity with its normal part mirrored: impermeable, and
                        // consistent for the tangential divergence near the wall
                        let sj = &cs[j];
                        drho += sj.m * (vi - sj.v).dot(&gw);
                        if j < nf {
                            if let Some(dc) = delta {
                                drho -= diffusion(dc, sj, ri, kg * g.dot(&d), f);
                            }
                        } else {
                            wet[j - nf].store(true, Ordering::Relaxed);
                        }
                    });
                    *rate = drho;
                }
                chunk.seal();
            });
        }
        let fallbacks = fallback.iter().filter(|&&f| f).count() as u64;
        // with a tension cut-off, a density below the cut-off's is a separated fluid: it is held there
        let rho_min = match self.params.tension {
            Tension::Cutoff { p_min } => eos.density(p_min),
            Tension::Allow => 0.0,
        };
        let rho: Vec<f64> =
            data.density.par_iter().zip(rate.par_iter()).map(|(r, dr)| (r + dr * ctx.dt).max(rho_min)).collect();
        let pc: Vec<(f64, bool)> = rho.par_iter().map(|&r| self.clamp(eos.pressure(r))).collect();
        let clamps = pc.iter().filter(|(_, c)| *c).count() as u64;
        let pressure: Vec<f64> = pc.into_iter().map(|(p, _)| p).collect();

        // 2. walls: pressure, density and velocity extrapolated from the fluid
        let no_slip = self.params.no_slip;
        let (wall_normal, wall_mirror) = (&self.wall_normal, &self.wall_mirror);
        let wall_state: Vec<(f64, f64, Vec3, bool, Vec3)> = (0..wall_volume.len())
            .into_par_iter()
            .with_min_len(256)
            .map(|k| {
                let vw = wall_velocity(k);
                if !wet[k].load(Ordering::Relaxed) {
                    return (eos.background, eos.rho0, vw, false, vw);
                }
                let (mut wsum, mut psum, mut hyd, mut vsum) = (0.0, 0.0, 0.0, Vec3::zeros());
                grid.for_each_neighbor_below(nf + k, nf, |j, d, r| {
                    let wk = kh.w(r);
                    wsum += wk;
                    psum += pressure[j] * wk;
                    hyd += rho[j] * g.dot(&(-d)) * wk;
                    vsum += fl.velocity[j] * wk;
                });
                if wsum <= 0.0 {
                    return (eos.background, eos.rho0, vw, false, vw);
                }
                let (p, clamped) = self.clamp((psum + hyd) / wsum);
                let vf = vsum / wsum;
                // relative to the wall (at rest unless it moves): the no-slip ghost 2v_w − v_f, the mirror
                // about the wall's own normal velocity
                let n = wall_mirror[k];
                let v = if no_slip { vw * 2.0 - vf } else { vw };
                let vc = if n.norm_squared() > 0.0 { vf - n * (2.0 * (vf - vw).dot(&n)) } else { vw };
                (p, eos.density(p), v, clamped, vc)
            })
            .collect();
        let wall_clamps = wall_state.iter().filter(|s| s.3).count() as u64;
        let (alpha, beta) = (self.params.alpha, self.params.beta);
        let two_mu = 2.0 * self.params.viscosity;
        let eps = 0.01 * h * h;
        // the law of the wall: kinematic viscosity, and the floor of a particle's wall distance (one that has
        // sunk to the face keeps a finite laminar stress)
        let wall_fn = self.params.wall_function.then(|| self.params.viscosity / eos.rho0);
        let (wall_half, wall_depth) = (&self.wall_half, &self.wall_depth);
        let y_floor = 0.1 * h;
        // wall contact: a particle past a wall face is pushed back by a critically damped spring of the
        // fluid's own acoustic stiffness, ω = ½ c₀/h (ω Δt ≤ ½ × the Courant factor)
        let contact = self.params.wall_contact;
        let omega = 0.5 * c0 / h;
        let track = wall_fn.is_some() || contact;
        let lateral_max = ((dim as f64) - 1.0).max(1.0).sqrt();

        // 3. momentum, over the pairs recorded by the continuity sweep (the same neighbours in the same order)
        // what the momentum pass reads of a neighbour, packed by grid index: velocity, mass, density, p/ρ²
        let mut ms = std::mem::take(&mut self.gather_m);
        ms.resize(nf + wall_volume.len(), Gather::default());
        {
            let (msf, msw) = ms.split_at_mut(nf);
            msf.par_iter_mut().enumerate().with_min_len(1024).for_each(|(j, s)| {
                let r = rho[j];
                *s = Gather {
                    v: fl.velocity[j],
                    m: fl.mass[j],
                    rho: r,
                    x: pressure[j] / (r * r),
                    pos: grid.position(j),
                };
            });
            msw.par_iter_mut().enumerate().with_min_len(1024).for_each(|(k, s)| {
                let (p, r, v, _, _) = wall_state[k];
                *s = Gather { v, m: r * wall_volume[k], rho: r, x: p / (r * r), pos: grid.position(nf + k) };
            });
        }
        let ms = ms;
        // per fluid particle: acceleration, dissipated power, pushed by the contact, power of moving walls
        let mut out: Vec<(Vec3, f64, bool, f64)> = vec![(Vec3::zeros(), 0.0, false, 0.0); nf];
        pairs.par_iter().zip(out.par_chunks_mut(PAIR_CHUNK)).enumerate().for_each(|(c, (chunk, outs))| {
            for (k, o) in outs.iter_mut().enumerate() {
                let i = c * PAIR_CHUNK + k;
                let (vi, ri, pri) = (fl.velocity[i], rho[i], ms[i].x);
                let li = if correct { lmat[i] } else { Mat3::identity() };
                let (mut acc, mut visc_acc) = (Vec3::zeros(), Vec3::zeros());
                // wall function: ∇γ_i = Σ_w V_w ∇_iW_iw (its length is the kernel-weighted wall area, ∫W dS) and
                // the distance to the nearest wall face
                let (mut ggam, mut y_wall, mut n_wall) = (Vec3::zeros(), f64::INFINITY, Vec3::zeros());
                // moving walls: the nearest face's velocity, and the power of the wall pairs' forces at the
                // walls' velocities (all of it, and its viscous part)
                let (mut v_wall, mut wall_power, mut wall_visc_power) = (Vec3::zeros(), 0.0, 0.0);
                let xi = ms[i].pos;
                let range = chunk.start[k] as usize..chunk.start[k + 1] as usize;
                let kept = if chunk.factor.is_empty() { None } else { Some(&chunk.factor[range.clone()]) };
                for (n, &pair) in chunk.pairs[range].iter().enumerate() {
                    let j = pair as usize;
                    let sj = &ms[j];
                    // the sweep's own arithmetic: displacement to the grid's stored position, then its length
                    let d = grid.displacement(&xi, &sj.pos);
                    let r = d.norm_squared().sqrt();
                    let f = match kept {
                        Some(fs) => fs[n],
                        None => kh.grad_factor(r),
                    };
                    let gw = (-d) * f;
                    let (vj, rj, prj, mj) = (sj.v, sj.rho, sj.x, sj.m);
                    let vr = -(vi - vj).dot(&d);
                    // free-slip walls exert no viscous force (Adami et al. 2012)
                    let pi_ij = if vr < 0.0 && (j < nf || no_slip) {
                        let mu = h * vr / (r * r + eps);
                        (-alpha * c0 * mu + beta * mu * mu) / (0.5 * (ri + rj))
                    } else {
                        0.0
                    };
                    if correct && j < nf {
                        // p_i/ρ_i² L_i∇W_ij + p_j/ρ_j² L_j∇W_ij: antisymmetric in i, j (momentum), and the
                        // work of the corrected continuity equation (energy). Wall pairs keep the plain
                        // gradient: a near-wall particle's L_i in an impact must not turn the wall's push
                        let lgi = li * gw;
                        let lgj = lmat[j] * gw;
                        acc -= lgi * (mj * pri) + lgj * (mj * prj) + gw * (mj * pi_ij);
                    } else {
                        acc -= gw * (mj * (pri + prj + pi_ij));
                    }
                    visc_acc -= gw * (mj * pi_ij);
                    if track && j >= nf {
                        let k = j - nf;
                        if wall_fn.is_some() {
                            ggam += gw * wall_volume[k];
                        }
                        let n = wall_normal[k];
                        if n.norm_squared() > 0.0 {
                            // the distance to this wall particle's patch of its face: only where the particle
                            // lies on the outer side of the wall particle (s ≥ 0: the far face of a thin wall
                            // is not this particle's) and projects onto the face within the patch (the face
                            // of a floor does not reach into an opening beside it)
                            let s = (-d).dot(&n);
                            let y = s - wall_depth[k];
                            if s >= 0.0 && y < y_wall {
                                let reach = lateral_max * wall_half[k];
                                if (-d - n * s).norm_squared() <= reach * reach {
                                    y_wall = y;
                                    n_wall = n;
                                    v_wall = wall_velocity(k);
                                }
                            }
                        }
                    }
                    let mut lam = Vec3::zeros();
                    if two_mu > 0.0 && (j < nf || no_slip) {
                        // Morris et al. (1997): x_ij·∇_iW_ij < 0, so this damps v_ij = v_i − v_j
                        lam = (vi - vj) * (mj * two_mu / (ri * rj) * (-d).dot(&gw) / (r * r + eps));
                        acc += lam;
                        visc_acc += lam;
                    }
                    if moving && j >= nf {
                        // a wall pair's force (the plain-gradient branch above) at the wall's velocity
                        let vw = wall_v[j - nf];
                        let visc = lam - gw * (mj * pi_ij);
                        wall_power += (visc - gw * (mj * (pri + prj))).dot(&vw);
                        wall_visc_power += visc.dot(&vw);
                    }
                }
                if let Some(nu) = wall_fn {
                    // τ_w/ρ from the tangential speed at the particle's wall distance, spread over the wall
                    // area its kernel sees: |∇γ| at a distance y from a plane wall is the surface kernel
                    // ∫W dS, whose integral over the fluid side (y > 0) is ½, so Σ_i m_i 2|∇γ_i| ≈ ρ × the
                    // wetted area and the total traction is ∫τ_w dS
                    // (tangential to the nearest face: at a corner ∇γ points along the diagonal, and the
                    // part of the velocity normal to it would push the particle into the other wall)
                    let area = 2.0 * ggam.norm();
                    if area > 0.0 && y_wall.is_finite() {
                        let vrel = vi - v_wall;
                        let ut = vrel - n_wall * vrel.dot(&n_wall);
                        let u = ut.norm();
                        if u > 0.0 {
                            let tau = wall_law::shear_over_density(u, y_wall.max(y_floor), nu);
                            let fr = ut * (-tau * area / u);
                            acc += fr;
                            visc_acc += fr;
                            wall_power += fr.dot(&v_wall);
                            wall_visc_power += fr.dot(&v_wall);
                        }
                    }
                }
                let pushed = contact && y_wall < 0.0;
                if pushed {
                    let vn = (vi - v_wall).dot(&n_wall);
                    let spring = n_wall * (omega * omega * -y_wall);
                    let damper = n_wall * (2.0 * omega * (-vn).max(0.0));
                    acc += spring + damper;
                    visc_acc += damper;
                    wall_power += (spring + damper).dot(&v_wall);
                    wall_visc_power += damper.dot(&v_wall);
                }
                // dissipation is the viscous forces' power relative to the walls they act with
                let m = fl.mass[i];
                *o = (acc, m * (visc_acc.dot(&vi) - wall_visc_power), pushed, m * wall_power);
            }
        });
        self.pairs = pairs;
        self.gather_c = cs;
        self.gather_m = ms;

        let power = reduce::sum(out.len(), |i| out[i].1);
        self.wall_contacts += out.iter().filter(|o| o.2).count() as u64;
        self.dissipated -= power * ctx.dt;
        if moving {
            self.wall_work += reduce::sum(out.len(), |i| out[i].3) * ctx.dt;
        }
        self.tension_clamps += clamps + wall_clamps;
        self.correction_fallbacks += fallbacks;
        self.correction = lmat;
        for (k, s) in wall_state.iter().enumerate() {
            self.wall_p[k] = s.0;
            self.wall_rho[k] = s.1;
            self.wall_vc[k] = s.4;
        }
        let mut first = 0;
        for &wb in &self.walls {
            let n = world.bodies[wb].particles.len();
            if let Some(d) = world.bodies[wb].get_mut::<WallData>() {
                d.pressure.copy_from_slice(&self.wall_p[first..first + n]);
            }
            first += n;
        }
        let name = world.bodies[self.fluid].name.clone();
        let bad = |r: &f64| !(r.is_finite() && *r > 0.0);
        let all_good = rho.par_chunks(4096).all(|c| !c.iter().any(bad));
        if let Some(i) = (!all_good).then(|| rho.par_iter().position_first(bad)).flatten() {
            return Err(SimError::NonFinite { time: ctx.time, body: name, particle: i, field: "density".into() });
        }
        let body = &mut world.bodies[self.fluid];
        body.particles.acceleration.par_iter_mut().zip(out.par_iter()).for_each(|(a, o)| *a += o.0);
        let d = body.get_mut::<FluidData>().expect("fluid data");
        d.density = rho;
        d.density_rate = rate;
        d.pressure = pressure;
        Ok(())
    }

    fn monitors(&self, world: &World) -> Vec<(String, f64)> {
        let name = &world.bodies[self.fluid].name;
        let mut m = vec![
            (format!("{name}.outflow_mass"), self.outflow_mass),
            (format!("{name}.outflow_count"), self.outflow_count as f64),
            (format!("{name}.tension_clamps"), self.tension_clamps as f64),
            (format!("{name}.wall_contacts"), self.wall_contacts as f64),
            (format!("{name}.max_pressure"), self.data(world).pressure.iter().copied().fold(f64::NAN, f64::max)),
        ];
        if self.params.gradient_correction {
            m.push((format!("{name}.correction_fallbacks"), self.correction_fallbacks as f64));
        }
        m
    }

    fn energy(&self, world: &World) -> EnergyShare {
        let p = &world.bodies[self.fluid].particles;
        let d = self.data(world);
        let internal = reduce::sum(p.len(), |i| p.mass[i] * self.params.eos.energy_per_mass(d.density[i]));
        EnergyShare { internal, dissipated: self.dissipated, external_work: self.wall_work, ..Default::default() }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::eos::EosKind;
    use sph_core::kernel::KernelKind;
    use sph_core::particles::ParticleSet;
    use sph_core::world::{Body, BodyKind};

    /// A jittered 2-D water block (free surface on top and at both sides) standing on three wall layers;
    /// one force evaluation with the gradient correction on. Returns the world, the stage, h and the fluid
    /// particles' volumes m/ρ at the evaluation (before it updated the densities).
    fn block_on_a_wall() -> (World, FluidStage, f64, Vec<f64>) {
        let dx = 0.05;
        let jitter = |k: usize, s: f64| 0.2 * dx * (s * k as f64).sin();
        let mut fluid = Vec::new();
        for j in 0..6 {
            for i in 0..10 {
                let k = fluid.len();
                fluid.push(Vec3::new(
                    (i as f64 + 0.5) * dx + jitter(k, 1.7),
                    (j as f64 + 0.5) * dx + jitter(k, 2.3),
                    0.0,
                ));
            }
        }
        let wall: Vec<Vec3> = (0..3)
            .flat_map(|j| (-3..13).map(move |i| Vec3::new((i as f64 + 0.5) * dx, -(j as f64 + 0.5) * dx, 0.0)))
            .collect();
        let rho0 = 1000.0;
        let mut world = World::new(2);
        let mut f = Body::new("water", BodyKind::Fluid, ParticleSet::new(fluid, dx * dx, rho0), dx);
        // a non-uniform density, so that V_j = m_j/ρ_j differs from particle to particle
        let mut data = FluidData::new(f.particles.len(), rho0);
        for (k, r) in data.density.iter_mut().enumerate() {
            *r = rho0 * (1.0 + 0.01 * (0.9 * k as f64).cos());
        }
        let volumes: Vec<f64> = data.density.iter().zip(&f.particles.mass).map(|(r, m)| m / r).collect();
        f.insert(data);
        let mut wb = Body::new("tank", BodyKind::Wall, ParticleSet::new(wall, dx * dx, rho0), dx);
        wb.fixed = true;
        world.bodies.push(f);
        world.bodies.push(wb);
        let h = 1.3 * dx;
        let kernel = Kernel::new(KernelKind::WendlandC2, 2);
        world.request_neighbours(&NeighbourRequest { bodies: vec![0, 1], radius: kernel.radius(h) }).unwrap();
        let params = FluidParams {
            eos: Eos { kind: EosKind::Tait { gamma: 7.0 }, rho0, c0: 20.0, background: 0.0 },
            tension: Tension::Cutoff { p_min: 0.0 },
            alpha: 0.02,
            beta: 0.0,
            viscosity: 0.0,
            delta: Some(0.1),
            no_slip: false,
            wall_function: false,
            wall_contact: false,
            gravity: Vec3::new(0.0, -9.81, 0.0),
            domain: None,
            gradient_correction: true,
        };
        let mut stage = FluidStage::new(0, vec![1], params, kernel, h, "fluid:water".into());
        stage.init(&mut world).unwrap();
        stage.forces(&mut world, &StepCtx { time: 0.0, dt: 1e-5, step: 0 }).unwrap();
        (world, stage, h, volumes)
    }

    #[test]
    fn corrected_gradient_of_a_linear_field_is_exact_at_the_free_surface_and_the_wall() {
        let (world, stage, h, volumes) = block_on_a_wall();
        let grid = &world.neighbourhoods[0].grid;
        let nf = world.neighbourhoods[0].range(0).end;
        let a = Vec3::new(1.7, -0.4, 0.0);
        let f = |x: &Vec3| a.dot(x) + 0.9;
        let l = stage.correction_matrices();
        assert_eq!(l.len(), nf);
        assert_eq!(stage.correction_fallbacks(), 0, "every particle of the block has a well-posed neighbourhood");
        let (mut worst_plain, mut worst_corrected) = (0.0f64, 0.0f64);
        for (i, li) in l.iter().enumerate() {
            let xi = grid.position(i);
            let mut raw = Vec3::zeros();
            grid.for_each_neighbor(i, |j, d, r| {
                let v = if j < nf { volumes[j] } else { stage.wall_volume[j - nf] };
                raw += stage.kernel.grad_with_r(-d, r, h) * (v * (f(&(xi + d)) - f(&xi)));
            });
            worst_plain = worst_plain.max((raw - a).norm() / a.norm());
            worst_corrected = worst_corrected.max((li * raw - a).norm() / a.norm());
        }
        assert!(worst_corrected < 1e-10, "corrected gradient off by {worst_corrected:.2e} (relative)");
        assert!(
            worst_plain > 0.2,
            "the plain gradient is unexpectedly exact ({worst_plain:.3}): the test shows nothing"
        );
    }

    #[test]
    fn a_lone_particle_keeps_the_plain_gradient_and_is_counted() {
        let (mut world, mut stage, _, _) = block_on_a_wall();
        // a splash droplet far above the block: no neighbour at all
        let b = &mut world.bodies[0];
        b.particles.position[59] = Vec3::new(0.25, 2.0, 0.0);
        world.update_neighbourhoods();
        stage.forces(&mut world, &StepCtx { time: 0.0, dt: 1e-5, step: 1 }).unwrap();
        assert_eq!(stage.correction_fallbacks(), 1);
        assert_eq!(stage.correction_matrices()[59], Mat3::identity());
        assert!(stage.monitors(&world).iter().any(|(n, v)| n == "water.correction_fallbacks" && *v == 1.0));
    }
}
