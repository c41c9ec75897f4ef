//! Wall bodies: fixed boundary particles for the fluid, at rest or translating by a prescribed `motion`.
//! A wall filled from a shape that knows its faces (container, box, sphere, cylinder) gives each particle
//! its face normal and depth, for the fluid's wall treatment.

use super::{lattice, BodyCx, BodyInput, MovingWall, Physics, Slot, StageCx};
use crate::scenario::check::{span, Checker};
use crate::scenario::keys::with_defaults;
use crate::scenario::schema::{BodySpec, MaterialSpec, Numbers, Spanned};
use crate::scenario::shapes::{wall_faces, Shape};
use serde::{Deserialize, Serialize};
use sph_core::motion::PrescribedMotion;
use sph_core::stage::Stage;
use sph_core::world::{Body, BodyKind};
use sph_fsi::fluid::WallData;
use std::ops::Range;

crate::key_group! {
    /// The keys of wall bodies in `[[body]]`.
    pub struct WallBodyKeys {
        /// Wall only: translation at `velocity` from `start` to `stop`, at rest before and after.
        pub motion: Option<Spanned<MotionSpec>>,
    }
}

/// A wall body's `motion`: translation at `velocity` from `start` to `stop` (seconds), at rest otherwise.
#[derive(Debug, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
#[schemars(transform = with_defaults::<MotionDefaults>)]
pub struct MotionSpec {
    /// The wall's velocity while it moves (m/s); below the fluid's sound speed.
    pub velocity: Numbers,
    /// When it starts moving (s, ≥ 0).
    pub start: Option<Spanned<f64>>,
    /// When it stops (s, after `start`); it moves to the end of the run without it.
    pub stop: Option<Spanned<f64>>,
}

/// The defaults of `motion` (`stop`: never, not a number the schema can show).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct MotionDefaults {
    pub start: f64,
}

impl Default for MotionDefaults {
    fn default() -> Self {
        Self { start: 0.0 }
    }
}

/// The wall bodies of a scene and their prescribed motions (in body order).
#[derive(Default)]
pub struct Wall {
    motions: Vec<(PrescribedMotion, Range<usize>)>,
}

impl<'s> Physics<'s> for Wall {
    fn kind(&self) -> BodyKind {
        BodyKind::Wall
    }

    fn needs_material(&self) -> bool {
        false
    }

    fn refuse_on(&self, c: &mut Checker, body: &BodySpec, _: Option<&MaterialSpec>) {
        if let Some(m) = &body.wall.motion {
            c.err("`motion` applies to wall bodies only (other bodies move by their physics)", span(m));
        }
    }

    fn body(&mut self, cx: &mut BodyCx, input: BodyInput<'s, '_>) -> Option<Body> {
        let (mut body, shape) = lattice::body(cx, &input, BodyKind::Wall)?;
        let bs = input.spec.get_ref();
        let dim = cx.c.dim;
        let (normal, depth) = wall_faces(&shape, &body.particles.position, dim).into_iter().unzip();
        let mirror = matches!(shape, Shape::Container { .. });
        body.insert(WallData::new(normal, depth, mirror));
        body.fixed = true;
        if let Some(m) = motion(cx.c, bs, cx.id) {
            self.motions.push(m);
        }
        lattice::boundaries(cx, bs, &body);
        Some(body)
    }

    fn stages(&mut self, slot: Slot, cx: &mut StageCx, stages: &mut Vec<Box<dyn Stage>>) {
        if slot != Slot::Motion {
            return;
        }
        for (m, at) in self.motions.drain(..) {
            cx.moving_walls.push(MovingWall { body: m.body, speed: m.velocity.norm(), at });
            stages.push(Box::new(m));
        }
    }
}

/// A wall body's `motion` (None without one, or when it is invalid: reported). A wall is moved by its motion
/// only: an initial `velocity` or `[[body.initial]]` on a wall would be silently ignored, so they are refused.
fn motion(c: &mut Checker, bs: &BodySpec, id: usize) -> Option<(PrescribedMotion, Range<usize>)> {
    let help = "a wall stays where it is unless it has `motion = { velocity = [...], start = ..., stop = ... }`";
    if let Some(v) = &bs.velocity {
        c.err_help("a wall body does not move by an initial `velocity`", span(v), help);
    }
    if let Some(i) = bs.initial.first() {
        c.err_help("a wall body takes no `[[body.initial]]` velocities", span(i), help);
    }
    let spec = bs.wall.motion.as_ref()?;
    let m = spec.get_ref();
    let velocity = c.vector(&m.velocity, "motion velocity");
    let start = match &m.start {
        None => Some(MotionDefaults::default().start),
        Some(s) if s.get_ref().is_finite() && *s.get_ref() >= 0.0 => Some(*s.get_ref()),
        Some(s) => {
            c.err(format!("motion start must be a time ≥ 0, got {}", s.get_ref()), span(s));
            None
        }
    };
    let stop = match &m.stop {
        None => Some(f64::INFINITY),
        Some(s) => c.positive(s, "motion stop"),
    };
    let (velocity, start, stop) = (velocity?, start?, stop?);
    if stop <= start {
        c.err(format!("motion stop ({stop}) must come after its start ({start})"), m.stop.as_ref().and_then(span));
        return None;
    }
    let name = format!("motion:{}", bs.name.get_ref());
    Some((PrescribedMotion::new(id, velocity, start, stop, name), m.velocity.span()))
}
