//! Rigid bodies: a parry shape (sphere, box, cylinder, convex hull) with a mass (given, or the material's
//! density × the volume), placed by `position`, moving at `velocity` and `angular_velocity`, with held
//! components (`fix`). One body is one particle at its centre of mass plus [`RigidData`]; its rotation is
//! [`RigidStage`]'s (in the `Motion` slot: every later stage sees the body's pose at t_{n+1}), its held
//! translations a [`FixedComponents`] constraint. Two rigid bodies that overlap at t = 0 are refused.

use super::{BodyCx, BodyInput, Physics, Slot, StageCx};
use crate::scenario::check::{span, Checker};
use crate::scenario::keys::{with_defaults, KeyGroup};
use crate::scenario::schema::{BodySpec, MaterialSpec, Numbers, ShapeSpec, Spanned};
use crate::scenario::shapes::shape_keys;
use serde::Serialize;
use sph_core::ballistic::{FixedComponents, Selection};
use sph_core::rigid::{self, MassSpec, RigidData, RigidShape, RigidStage};
use sph_core::stage::Stage;
use sph_core::world::{Body, BodyKind};
use sph_core::Vec3;
use std::ops::Range;

crate::key_group! {
    /// The keys of rigid bodies in `[[body]]`.
    #[schemars(transform = with_defaults::<RigidBodyDefaults>)]
    pub struct RigidBodyKeys {
        /// Rigid only: the body's mass (kg), > 0; without it, the material's density × the shape's volume.
        pub mass: Option<Spanned<f64>>,
        /// Rigid only: where the centre of mass is at t = 0 (m); without it the shape stays where it is
        /// written (spheres, boxes and cylinders are centred at the origin).
        pub position: Option<Numbers>,
        /// Rigid only: the initial angular velocity (rad/s, world axes).
        pub angular_velocity: Option<Numbers>,
        /// Rigid only: held components, "x", "y", "z" (translation), "rx", "ry", "rz" (rotation about the
        /// world axes), "all"; each keeps its initial value.
        pub fix: Option<Spanned<Vec<Spanned<String>>>>,
    }
}

/// What the rigid keys default to (`mass`, `position`: from the material and the shape).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct RigidBodyDefaults {
    pub angular_velocity: [f64; 3],
    pub fix: Vec<String>,
}

impl Default for RigidBodyDefaults {
    fn default() -> Self {
        Self { angular_velocity: [0.0; 3], fix: Vec::new() }
    }
}

/// The rigid shape types.
pub const RIGID_SHAPES: &[&str] = &["sphere", "box", "cylinder", "convex"];

/// The rigid bodies of a scene: (body index, where its placement is written), in body order.
#[derive(Default)]
pub struct Rigid {
    bodies: Vec<(usize, Option<Range<usize>>)>,
}

impl<'s> Physics<'s> for Rigid {
    fn kind(&self) -> BodyKind {
        BodyKind::Rigid
    }

    fn needs_material(&self) -> bool {
        false
    }

    fn needs_spacing(&self) -> bool {
        false
    }

    fn refuse_on(&self, c: &mut Checker, body: &BodySpec, _: Option<&MaterialSpec>) {
        c.refuse_keys(body.rigid.given(), |key| format!("`{key}` applies to rigid bodies only"));
    }

    fn body(&mut self, cx: &mut BodyCx, input: BodyInput<'s, '_>) -> Option<Body> {
        let bs = input.spec.get_ref();
        let c = &mut *cx.c;
        if c.dim != 3 {
            c.err("rigid bodies exist in 3-D scenes only", span(&bs.kind));
            return None;
        }
        let help = "a rigid body moves as one: give it `velocity`, `angular_velocity` and `fix`";
        if let Some(i) = bs.initial.first() {
            c.err_help("a rigid body takes no `[[body.initial]]` velocities", span(i), help);
        }
        if let Some(b) = bs.boundary.first() {
            c.err_help("a rigid body takes no `[[body.boundary]]`", span(b), help);
        }
        let keys = &bs.rigid;
        let shape = shape(c, &bs.shape);
        let mass = match (&keys.mass, &bs.material) {
            (Some(m), Some(_)) => {
                c.err_help(
                    "a rigid body takes a `mass` or a `material`, not both",
                    span(m),
                    "the material's density gives the mass from the shape's volume",
                );
                None
            }
            (Some(m), None) => c.positive(m, "mass").map(MassSpec::Mass),
            (None, Some(_)) => input.density.map(MassSpec::Density),
            (None, None) => {
                c.err_help("a rigid body needs a `mass` or a `material`", span(input.spec), "add `mass = ...` (kg)");
                None
            }
        };
        let velocity = c.vector_or_zero(&bs.velocity, "velocity");
        let omega = c.vector_or_zero(&keys.angular_velocity, "angular_velocity");
        let position = match &keys.position {
            Some(p) => c.vector(p, "position").map(Some),
            None => Some(None),
        };
        let held = match &keys.fix {
            Some(f) => fix_mask(c, f),
            None => Some([false; 6]),
        };
        let (shape, mass, velocity, omega, position, held) = (shape?, mass?, velocity?, omega?, position?, held?);
        let (data, model) = match RigidData::new(shape, mass, omega, held) {
            Ok(d) => d,
            Err(e) => {
                let at = match (&e, &keys.mass) {
                    (rigid::RigidError::NotPositive { what: "the mass", .. }, Some(m)) => span(m),
                    _ => span(&bs.shape),
                };
                c.err(format!("body `{}`: {e}", bs.name.get_ref()), at);
                return None;
            }
        };
        let com = position.unwrap_or(model.body_in_model.translation.vector);
        let mut body = rigid::body(bs.name.get_ref().clone(), data, &model, com, velocity);
        body.fixed = bs.fixed;
        let mask = [held[0], held[1], held[2]];
        if mask.iter().any(|&h| h) && !body.fixed {
            cx.constraints.push(Box::new(FixedComponents::new(cx.id, Selection::All, mask, velocity)));
        }
        let at = keys.position.as_ref().map(|p| p.span()).or_else(|| span(&bs.shape));
        self.bodies.push((cx.id, at));
        Some(body)
    }

    fn stages(&mut self, slot: Slot, cx: &mut StageCx, stages: &mut Vec<Box<dyn Stage>>) {
        if slot != Slot::Motion {
            return;
        }
        for (k, (b, at)) in self.bodies.iter().enumerate() {
            for (a, _) in &self.bodies[..k] {
                let (first, second) = (&cx.world.bodies[*a], &cx.world.bodies[*b]);
                if rigid::overlap(first, second) {
                    cx.c.err_help(
                        format!("rigid bodies `{}` and `{}` overlap at t = 0", first.name, second.name),
                        at.clone(),
                        "move one of them (`position`) so that their shapes are apart",
                    );
                }
            }
            let name = format!("rigid:{}", cx.world.bodies[*b].name);
            stages.push(Box::new(RigidStage::new(*b, name)));
        }
    }
}

/// A rigid body's shape: the keys its type uses (the others are refused), checked where they are written.
fn shape(c: &mut Checker, s: &Spanned<ShapeSpec>) -> Option<RigidShape> {
    let spec = s.get_ref();
    let kind = c.one_of(&spec.kind, RIGID_SHAPES, "rigid shape type")?;
    let used: &[&str] = match kind {
        "sphere" => &["radius"],
        "box" => &["half_extents"],
        "cylinder" => &["radius", "length", "axis"],
        _ => &["points"],
    };
    for (key, sp) in shape_keys(spec) {
        if let Some(sp) = sp {
            if !used.contains(&key) {
                let help = "a rigid shape is written about the origin and placed by the body's `position`";
                c.err_help(format!("rigid shape type `{kind}` does not use `{key}`"), Some(sp), help);
            }
        }
    }
    let need = |c: &mut Checker, key: &str, present: bool| {
        if !present {
            c.err(format!("rigid shape type `{kind}` needs the key `{key}`"), span(s));
        }
        present
    };
    match kind {
        "sphere" => {
            need(c, "radius", spec.radius.is_some()).then_some(())?;
            Some(RigidShape::Sphere { radius: c.positive(spec.radius.as_ref()?, "radius")? })
        }
        "box" => {
            need(c, "half_extents", spec.half_extents.is_some()).then_some(())?;
            let h = spec.half_extents.as_ref()?;
            let v = c.vector(h, "half_extents")?;
            if !v.iter().all(|x| *x > 0.0 && x.is_finite()) {
                c.err(format!("every half-extent must be a positive number, got {:?}", h.get_ref()), span(h));
                return None;
            }
            Some(RigidShape::Box { half_extents: v })
        }
        "cylinder" => {
            let ok = need(c, "radius", spec.radius.is_some()) & need(c, "length", spec.length.is_some());
            ok.then_some(())?;
            let radius = c.positive(spec.radius.as_ref()?, "radius");
            let length = c.positive(spec.length.as_ref()?, "length");
            let axis = match &spec.axis {
                Some(a) => c.axis(a),
                None => Some(2),
            };
            Some(RigidShape::Cylinder { radius: radius?, half_height: 0.5 * length?, axis: axis? })
        }
        _ => {
            need(c, "points", spec.points.is_some()).then_some(())?;
            let list = spec.points.as_ref()?;
            let points: Option<Vec<Vec3>> = list.get_ref().iter().map(|p| c.vector(p, "point")).collect();
            let points = points?;
            if points.len() < 4 {
                c.err(
                    format!("a convex shape needs at least 4 points not in one plane, got {}", points.len()),
                    span(list),
                );
                return None;
            }
            // a degenerate hull is reported at the points
            let shape = RigidShape::Convex { points };
            if let Err(e) = shape.parry() {
                c.err(e.to_string(), span(list));
                return None;
            }
            Some(shape)
        }
    }
}

/// The components `fix` holds: translations x, y, z, then rotations rx, ry, rz.
fn fix_mask(c: &mut Checker, fix: &Spanned<Vec<Spanned<String>>>) -> Option<[bool; 6]> {
    let names = ["x", "y", "z", "rx", "ry", "rz"];
    let mut mask = [false; 6];
    let mut ok = true;
    for f in fix.get_ref() {
        match c.one_of(f, &["x", "y", "z", "rx", "ry", "rz", "all"], "held component") {
            Some("all") => mask = [true; 6],
            Some(n) => mask[names.iter().position(|m| *m == n).unwrap_or(0)] = true,
            None => ok = false,
        }
    }
    ok.then_some(mask)
}
