//! Particle bodies: free point masses moved by gravity, loads, planes and their velocity constraints only.
//! They have no keys of their own.

use super::{lattice, BodyCx, BodyInput, Physics};
use crate::scenario::check::Checker;
use crate::scenario::schema::{BodySpec, MaterialSpec};
use sph_core::world::{Body, BodyKind};

/// The particle bodies of a scene.
pub struct Ballistic;

impl<'s> Physics<'s> for Ballistic {
    fn kind(&self) -> BodyKind {
        BodyKind::Particles
    }

    fn refuse_on(&self, _: &mut Checker, _: &BodySpec, _: Option<&MaterialSpec>) {}

    fn body(&mut self, cx: &mut BodyCx, input: BodyInput<'s, '_>) -> Option<Body> {
        let (body, _) = lattice::body(cx, &input, BodyKind::Particles)?;
        lattice::boundaries(cx, input.spec.get_ref(), &body);
        Some(body)
    }
}
