//! The unit of physics: a [`Stage`] is one small piece of a step (a load, a force law, a contact, a boundary
//! condition) that says which bodies it reads and writes and hooks into the phases of a
//! kick–drift–kick step. A scene's [`crate::schedule::Schedule`] holds only the stages its bodies need.
//!
//! Rules for implementors: inside a hook, parallel loops write only their own particle's entries, and any
//! sum over particles goes through [`crate::reduce`], so results do not depend on the thread count.

use crate::world::{BodyId, World};

/// The bodies a stage reads and writes (for the schedule's consistency checks and for users reading a
/// scene's plan).
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Access {
    pub reads: Vec<BodyId>,
    pub writes: Vec<BodyId>,
}

/// Where a step is when a hook runs.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepCtx {
    /// Time at which the hook's state is (t_{n+1} after the drift).
    pub time: f64,
    /// Current step length.
    pub dt: f64,
    /// Step index (of the step being taken).
    pub step: u64,
}

/// A stage's bound on the time step.
#[derive(Clone, Debug, PartialEq)]
pub struct StepLimit {
    /// Largest stable step (before the Courant factor is applied).
    pub dt: f64,
    /// What limits it, for logs ("acoustic, body water").
    pub reason: String,
}

/// A stage's share of the energy balance, cumulative since t = 0.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct EnergyShare {
    /// Kinetic energy of degrees of freedom the schedule does not integrate (a shell's rotations).
    pub kinetic: f64,
    /// Stored energy (strain, compression, potential of internal springs).
    pub internal: f64,
    /// Energy removed irreversibly (viscosity, inelastic contact, plastic work).
    pub dissipated: f64,
    /// Work done on the system by external loads and gravity.
    pub external_work: f64,
}

impl std::ops::AddAssign for EnergyShare {
    fn add_assign(&mut self, o: Self) {
        self.kinetic += o.kinetic;
        self.internal += o.internal;
        self.dissipated += o.dissipated;
        self.external_work += o.external_work;
    }
}

/// What went wrong in a step; always says when, and where when it is known.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum SimError {
    #[error("non-finite {field} at t = {time:.6e} s in body `{body}`, particle {particle} (the run went unstable)")]
    NonFinite { time: f64, body: String, particle: usize, field: String },
    #[error("stage `{stage}` at t = {time:.6e} s: {message}")]
    Stage { stage: String, time: f64, body: Option<String>, particle: Option<usize>, message: String },
    #[error("time step {dt:.3e} s from `{reason}` at t = {time:.6e} s is not a usable step (minimum {min:.3e} s)")]
    TimeStep { time: f64, dt: f64, min: f64, reason: String },
}

/// One piece of physics in a step. Every hook has a do-nothing default.
///
/// A step from t_n to t_{n+1} = t_n + Δt, with accelerations a_n already known:
/// 1. v ← v + a Δt/2, x ← x + v Δt for every moving body (the schedule does this);
/// 2. [`Stage::after_drift`] in schedule order (position constraints, contacts, work of loads);
/// 3. the neighbour grid is rebuilt if any stage needs it;
/// 4. accelerations are zeroed and [`Stage::forces`] accumulates a_{n+1} in schedule order;
/// 5. v ← v + a Δt/2;
/// 6. [`Stage::after_kick`] (velocity constraints).
pub trait Stage: Send {
    fn name(&self) -> &str;
    fn access(&self) -> Access;
    /// Whether this stage reads the scene's neighbour grid (which then is built and kept fresh).
    fn needs_neighbours(&self) -> bool {
        false
    }
    /// Bodies whose particles must be in the neighbour grid.
    fn neighbour_bodies(&self) -> Vec<BodyId> {
        Vec::new()
    }
    /// Once, before the first force evaluation.
    fn init(&mut self, _world: &mut World) -> Result<(), SimError> {
        Ok(())
    }
    /// The largest stable step this stage allows at the current state.
    fn stable_dt(&self, _world: &World) -> Option<StepLimit> {
        None
    }
    fn after_drift(&mut self, _world: &mut World, _ctx: &StepCtx) -> Result<(), SimError> {
        Ok(())
    }
    fn forces(&mut self, _world: &mut World, _ctx: &StepCtx) -> Result<(), SimError> {
        Ok(())
    }
    fn after_kick(&mut self, _world: &mut World, _ctx: &StepCtx) -> Result<(), SimError> {
        Ok(())
    }
    /// This stage's cumulative share of the energy balance.
    fn energy(&self, _world: &World) -> EnergyShare {
        EnergyShare::default()
    }
    /// Named scalar diagnostics written at every series time (`/series/monitors`), e.g. the mass that left
    /// an open domain. The names must not change during a run.
    fn monitors(&self, _world: &World) -> Vec<(String, f64)> {
        Vec::new()
    }
    /// For stages that solve for a static state: `Some(true)` once converged, `Some(false)` before; `None`
    /// (the default) for stages with no opinion. The run ends early, right after the step at which at least
    /// one stage says `Some(true)` and none says `Some(false)`.
    fn converged(&self) -> Option<bool> {
        None
    }
}
