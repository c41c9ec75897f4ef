//! A scene's state: its bodies, the shared neighbour grid, and the clock.

use crate::grid::NeighborGrid;
use crate::particles::{FieldRef, ParticleSet};
use std::any::Any;

/// Index of a body in [`World::bodies`].
pub type BodyId = usize;

/// What a body is made of; decides which stages a scene schedules for it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum BodyKind {
    /// Free point masses (ballistic motion under loads, gravity and rigid planes).
    Particles,
    /// Weakly compressible SPH fluid.
    Fluid,
    /// Mindlin–Reissner SPH shell.
    Shell,
    /// Total-Lagrangian MLSPH solid.
    Solid,
    /// Rigid body.
    Rigid,
    /// Fixed boundary particles.
    Wall,
}

impl BodyKind {
    pub const ALL: [BodyKind; 6] = [Self::Particles, Self::Fluid, Self::Shell, Self::Solid, Self::Rigid, Self::Wall];
    pub fn name(self) -> &'static str {
        match self {
            Self::Particles => "particles",
            Self::Fluid => "fluid",
            Self::Shell => "shell",
            Self::Solid => "solid",
            Self::Rigid => "rigid",
            Self::Wall => "wall",
        }
    }
    pub fn from_name(s: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|k| k.name() == s)
    }
}

/// Physics-specific per-body data (a fluid's density, a shell's frames…), owned by the body and reached by
/// the stages of that physics through a typed downcast.
pub trait BodyData: Any + Send + Sync + std::fmt::Debug {
    /// The fields to write to output, by name.
    fn fields(&self) -> Vec<(&'static str, FieldRef<'_>)>;
    fn as_any(&self) -> &dyn Any;
    fn as_any_mut(&mut self) -> &mut dyn Any;
}

/// One body: a named particle set of one kind.
#[derive(Debug)]
pub struct Body {
    pub name: String,
    pub kind: BodyKind,
    pub particles: ParticleSet,
    /// Initial inter-particle spacing.
    pub spacing: f64,
    /// Smoothing length h (kernel support 2h).
    pub smoothing_length: f64,
    /// A fixed body is never moved by the integrator.
    pub fixed: bool,
    pub data: Option<Box<dyn BodyData>>,
}

impl Body {
    pub fn new(name: impl Into<String>, kind: BodyKind, particles: ParticleSet, spacing: f64) -> Self {
        Self { name: name.into(), kind, particles, spacing, smoothing_length: 1.3 * spacing, fixed: false, data: None }
    }

    /// Every field of this body (kinematic ones first), by output name.
    pub fn fields(&self) -> Vec<(&'static str, FieldRef<'_>)> {
        let mut f = self.particles.fields();
        if let Some(d) = &self.data {
            f.extend(d.fields());
        }
        f
    }

    /// Typed access to this body's physics data.
    pub fn data<T: BodyData>(&self) -> Option<&T> {
        self.data.as_deref().and_then(|d| d.as_any().downcast_ref())
    }
    pub fn data_mut<T: BodyData>(&mut self) -> Option<&mut T> {
        self.data.as_deref_mut().and_then(|d| d.as_any_mut().downcast_mut())
    }
}

/// Everything that evolves: bodies, the neighbour grid they share, time and step count.
#[derive(Debug)]
pub struct World {
    /// 2 or 3.
    pub dim: usize,
    pub time: f64,
    pub step: u64,
    pub bodies: Vec<Body>,
    /// The scene's one neighbour structure, present only if some stage needs neighbours; it indexes the
    /// bodies listed in `grid_bodies`, in that order.
    pub grid: Option<NeighborGrid>,
    pub grid_bodies: Vec<BodyId>,
}

impl World {
    pub fn new(dim: usize) -> Self {
        Self { dim, time: 0.0, step: 0, bodies: Vec::new(), grid: None, grid_bodies: Vec::new() }
    }

    pub fn body_id(&self, name: &str) -> Option<BodyId> {
        self.bodies.iter().position(|b| b.name == name)
    }

    /// Total particle count.
    pub fn particle_count(&self) -> usize {
        self.bodies.iter().map(|b| b.particles.len()).sum()
    }

    /// Rebuild the neighbour grid from the current positions of its bodies.
    pub fn update_grid(&mut self) {
        if let Some(grid) = &mut self.grid {
            let slices: Vec<&[crate::Vec3]> =
                self.grid_bodies.iter().map(|&b| self.bodies[b].particles.position.as_slice()).collect();
            grid.update(&slices);
        }
    }

    /// Kinetic energy of all bodies.
    pub fn kinetic_energy(&self) -> f64 {
        self.bodies.iter().map(|b| b.particles.kinetic_energy()).sum()
    }
}
