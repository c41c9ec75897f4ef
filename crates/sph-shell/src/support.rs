//! Supports of a shell ([`ShellSupport`]): held translation and rotation components of selected particles
//! (clamped edges, simple supports, symmetry planes, imposed displacements and rotations) and the reaction
//! force and moment they exert (`docs/theory/shell.md` §11).

use crate::body::ShellData;
use crate::relaxation::fictitious_force;
use sph_core::ballistic::{Ramp, Selection};
use sph_core::stage::{Access, SimError, Stage, StepCtx};
use sph_core::world::{BodyId, World};
use sph_core::Vec3;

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
        let d = b.data_mut::<ShellData>().expect("shell data");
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
            let d = b.data::<ShellData>().expect("shell data");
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
        let d = b.data_mut::<ShellData>().expect("shell data");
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
