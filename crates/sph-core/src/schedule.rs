//! The schedule: a scene's stages in order, the time-step policy, and the kick–drift–kick step
//! (explicit central differences, i.e. velocity Verlet) that runs them. See [`crate::stage::Stage`] for the
//! phases of a step.

use crate::stage::{EnergyShare, SimError, Stage, StepCtx, StepLimit};
use crate::world::World;
use rayon::prelude::*;
use std::time::{Duration, Instant};

/// How Δt is chosen.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum TimeStepPolicy {
    /// Δt = min(courant × min over stages of their stable step, max_dt); a step below `min_dt` stops the
    /// run (it means the state has gone bad).
    Adaptive { courant: f64, max_dt: f64, min_dt: f64 },
    /// A fixed Δt, refused if it exceeds any stage's stable step.
    Fixed { dt: f64 },
}

impl TimeStepPolicy {
    /// One line for logs and output metadata.
    pub fn describe(&self) -> String {
        match self {
            Self::Adaptive { courant, max_dt, min_dt } => {
                format!("adaptive: dt = min({courant} x stable limit, {max_dt:e} s), stop below {min_dt:e} s")
            }
            Self::Fixed { dt } => format!("fixed: dt = {dt:e} s"),
        }
    }
}

/// Totals of the energy balance at one instant.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Energies {
    pub kinetic: f64,
    pub internal: f64,
    pub dissipated: f64,
    pub external_work: f64,
}

impl Energies {
    /// kinetic + internal + dissipated − external work: constant for a consistent scheme.
    pub fn balance(&self) -> f64 {
        self.kinetic + self.internal + self.dissipated - self.external_work
    }
}

/// Wall time spent in each stage (and in the integrator and grid), for profiles.
#[derive(Clone, Debug, Default)]
pub struct Timings {
    pub integrate: Duration,
    pub grid: Duration,
    pub stages: Vec<(String, Duration)>,
}

/// The ordered stages of a scene and how they are stepped.
pub struct Schedule {
    stages: Vec<Box<dyn Stage>>,
    policy: TimeStepPolicy,
    needs_grid: bool,
    timings: Timings,
    initialised: bool,
}

impl Schedule {
    pub fn new(stages: Vec<Box<dyn Stage>>, policy: TimeStepPolicy) -> Self {
        let needs_grid = stages.iter().any(|s| s.needs_neighbours());
        let timings = Timings {
            stages: stages.iter().map(|s| (s.name().to_string(), Duration::ZERO)).collect(),
            ..Default::default()
        };
        Self { stages, policy, needs_grid, timings, initialised: false }
    }

    pub fn policy(&self) -> TimeStepPolicy {
        self.policy
    }
    /// Names of the scheduled stages, in order.
    pub fn stage_names(&self) -> Vec<&str> {
        self.stages.iter().map(|s| s.name()).collect()
    }
    pub fn stages(&self) -> &[Box<dyn Stage>] {
        &self.stages
    }
    /// Whether a neighbour grid is needed.
    pub fn needs_grid(&self) -> bool {
        self.needs_grid
    }
    pub fn timings(&self) -> &Timings {
        &self.timings
    }

    /// Initialises every stage and evaluates the accelerations at t = 0. Called by the first
    /// [`Schedule::step`] if not called before.
    pub fn init(&mut self, world: &mut World) -> Result<(), SimError> {
        if self.initialised {
            return Ok(());
        }
        for s in &mut self.stages {
            s.init(world)?;
        }
        let ctx = StepCtx { time: world.time, dt: 0.0, step: world.step };
        self.refresh_grid(world);
        self.evaluate_forces(world, &ctx)?;
        self.initialised = true;
        check_finite(world)
    }

    /// The smallest stage limit, if any stage has one.
    pub fn stable_limit(&self, world: &World) -> Option<StepLimit> {
        self.stages.iter().filter_map(|s| s.stable_dt(world)).min_by(|a, b| a.dt.total_cmp(&b.dt))
    }

    /// The step to take now, and what bounds it.
    pub fn next_dt(&self, world: &World) -> Result<(f64, String), SimError> {
        let limit = self.stable_limit(world);
        match self.policy {
            TimeStepPolicy::Fixed { dt } => {
                if let Some(l) = limit {
                    if dt > l.dt || !l.dt.is_finite() {
                        return Err(SimError::TimeStep {
                            time: world.time,
                            dt,
                            min: 0.0,
                            reason: format!(
                                "the fixed step exceeds the stable limit {:.3e} s of {}; lower `dt` or use the adaptive policy",
                                l.dt, l.reason
                            ),
                        });
                    }
                }
                Ok((dt, "fixed".into()))
            }
            TimeStepPolicy::Adaptive { courant, max_dt, min_dt } => {
                let (dt, reason) = match limit {
                    Some(l) if courant * l.dt < max_dt => (courant * l.dt, l.reason),
                    _ => (max_dt, "max_dt".to_string()),
                };
                if dt.is_nan() || dt < min_dt {
                    return Err(SimError::TimeStep { time: world.time, dt, min: min_dt, reason });
                }
                Ok((dt, reason))
            }
        }
    }

    /// Advances the world by `dt`.
    pub fn step(&mut self, world: &mut World, dt: f64) -> Result<(), SimError> {
        self.init(world)?;
        let t0 = Instant::now();
        kick(world, 0.5 * dt);
        drift(world, dt);
        world.time += dt;
        self.timings.integrate += t0.elapsed();
        let ctx = StepCtx { time: world.time, dt, step: world.step };
        for (k, s) in self.stages.iter_mut().enumerate() {
            let t = Instant::now();
            s.after_drift(world, &ctx)?;
            self.timings.stages[k].1 += t.elapsed();
        }
        self.refresh_grid(world);
        self.evaluate_forces(world, &ctx)?;
        let t0 = Instant::now();
        kick(world, 0.5 * dt);
        self.timings.integrate += t0.elapsed();
        for (k, s) in self.stages.iter_mut().enumerate() {
            let t = Instant::now();
            s.after_kick(world, &ctx)?;
            self.timings.stages[k].1 += t.elapsed();
        }
        world.step += 1;
        check_finite(world)
    }

    fn refresh_grid(&mut self, world: &mut World) {
        if self.needs_grid {
            let t = Instant::now();
            world.update_grid();
            self.timings.grid += t.elapsed();
        }
    }

    fn evaluate_forces(&mut self, world: &mut World, ctx: &StepCtx) -> Result<(), SimError> {
        for b in &mut world.bodies {
            b.particles.acceleration.par_iter_mut().for_each(|a| *a = crate::Vec3::zeros());
        }
        for (k, s) in self.stages.iter_mut().enumerate() {
            let t = Instant::now();
            s.forces(world, ctx)?;
            self.timings.stages[k].1 += t.elapsed();
        }
        Ok(())
    }

    /// The energy balance now.
    pub fn energies(&self, world: &World) -> Energies {
        let mut share = EnergyShare::default();
        for s in &self.stages {
            share += s.energy(world);
        }
        Energies {
            kinetic: world.kinetic_energy() + share.kinetic,
            internal: share.internal,
            dissipated: share.dissipated,
            external_work: share.external_work,
        }
    }
}

fn kick(world: &mut World, h: f64) {
    for b in world.bodies.iter_mut().filter(|b| !b.fixed) {
        let p = &mut b.particles;
        p.velocity.par_iter_mut().zip(p.acceleration.par_iter()).with_min_len(4096).for_each(|(v, a)| *v += a * h);
    }
}

fn drift(world: &mut World, dt: f64) {
    for b in world.bodies.iter_mut().filter(|b| !b.fixed) {
        let p = &mut b.particles;
        p.position.par_iter_mut().zip(p.velocity.par_iter()).with_min_len(4096).for_each(|(x, v)| *x += v * dt);
    }
}

/// Stops a run on the first non-finite kinematic value, naming body, particle and field.
pub fn check_finite(world: &World) -> Result<(), SimError> {
    for b in &world.bodies {
        if let Some((particle, field)) = b.particles.first_non_finite() {
            return Err(SimError::NonFinite { time: world.time, body: b.name.clone(), particle, field: field.into() });
        }
    }
    Ok(())
}
