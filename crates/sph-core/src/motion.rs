//! Prescribed motion of a fixed body: a wall that translates at a given velocity over a time window (a gate
//! lifted from a dam, a piston driven into a column). The integrator never moves a fixed body; this stage
//! does, exactly: over a step from t_n to t_{n+1} the body moves by `velocity` × the part of the step inside
//! the window, and its particles carry `velocity` while the window is open (zero before and after), so the
//! stages that read a wall's velocity (the fluid's wall conditions) see the motion.

use crate::stage::{Access, EnergyShare, Phase, SimError, Stage, StepCtx};
use crate::world::{BodyId, World};
use crate::Vec3;
use rayon::prelude::*;

/// Translation of one fixed body at `velocity` from `start` to `stop` (seconds), at rest otherwise.
#[derive(Clone, Debug)]
pub struct PrescribedMotion {
    pub body: BodyId,
    pub velocity: Vec3,
    pub start: f64,
    pub stop: f64,
    name: String,
}

impl PrescribedMotion {
    pub fn new(body: BodyId, velocity: Vec3, start: f64, stop: f64, name: String) -> Self {
        Self { body, velocity, start, stop, name }
    }

    /// The velocity at time t (the window is closed at its start and open at its stop).
    pub fn velocity_at(&self, t: f64) -> Vec3 {
        if t >= self.start && t < self.stop {
            self.velocity
        } else {
            Vec3::zeros()
        }
    }

    /// The displacement over [t0, t1]: the velocity times the part of the step inside the window.
    pub fn displacement(&self, t0: f64, t1: f64) -> Vec3 {
        let inside = (t1.min(self.stop) - t0.max(self.start)).max(0.0);
        self.velocity * inside
    }
}

impl Stage for PrescribedMotion {
    fn name(&self) -> &str {
        &self.name
    }
    fn phase(&self) -> Phase {
        Phase::Motion
    }
    fn access(&self) -> Access {
        Access { reads: vec![self.body], writes: vec![self.body] }
    }
    fn owns(&self) -> Vec<(BodyId, &'static str)> {
        vec![(self.body, "position")]
    }
    fn init(&mut self, world: &mut World) -> Result<(), SimError> {
        let v = self.velocity_at(world.time);
        world.bodies[self.body].particles.velocity.par_iter_mut().for_each(|u| *u = v);
        Ok(())
    }
    fn after_drift(&mut self, world: &mut World, ctx: &StepCtx) -> Result<(), SimError> {
        let d = self.displacement(ctx.time - ctx.dt, ctx.time);
        let v = self.velocity_at(ctx.time);
        let p = &mut world.bodies[self.body].particles;
        if d.norm_squared() > 0.0 {
            p.position.par_iter_mut().for_each(|x| *x += d);
        }
        p.velocity.par_iter_mut().for_each(|u| *u = v);
        Ok(())
    }
    /// The work that sets the body in motion and stops it: its kinetic energy now, so that the wall's own
    /// kinetic energy (counted with every body's) leaves the energy balance closed.
    fn energy(&self, world: &World) -> EnergyShare {
        EnergyShare { external_work: world.bodies[self.body].particles.kinetic_energy(), ..Default::default() }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn displacement_counts_only_the_part_of_a_step_inside_the_window() {
        let m = PrescribedMotion::new(0, Vec3::new(0.0, 2.0, 0.0), 1.0, 2.0, "m".into());
        assert_eq!(m.displacement(0.0, 0.5), Vec3::zeros());
        assert!((m.displacement(0.5, 1.5).y - 1.0).abs() < 1e-15);
        assert!((m.displacement(1.2, 1.7).y - 1.0).abs() < 1e-15);
        assert!((m.displacement(1.8, 2.6).y - 0.4).abs() < 1e-15);
        assert_eq!(m.velocity_at(0.999), Vec3::zeros());
        assert_eq!(m.velocity_at(1.0).y, 2.0);
        assert_eq!(m.velocity_at(2.0), Vec3::zeros());
    }
}
