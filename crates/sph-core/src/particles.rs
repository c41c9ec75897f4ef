//! Particle storage: structure of arrays, one [`ParticleSet`] per body.
//!
//! A `ParticleSet` holds the kinematic fields every moving particle has (position, velocity, acceleration,
//! mass, volume). Physics-specific fields (density and pressure of a fluid, frames and resultants of a
//! shell…) live in the body's [`crate::world::BodyData`], allocated only for bodies of that physics.

use crate::{reduce, Vec3};

/// A read-only view of one field, as written to output and read by probes.
#[derive(Clone, Copy, Debug)]
pub enum FieldRef<'a> {
    Scalar(&'a [f64]),
    Vector(&'a [Vec3]),
    Int(&'a [i64]),
}

impl FieldRef<'_> {
    pub fn len(&self) -> usize {
        match self {
            FieldRef::Scalar(s) => s.len(),
            FieldRef::Vector(v) => v.len(),
            FieldRef::Int(v) => v.len(),
        }
    }
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// Number of components (1 or 3).
    pub fn components(&self) -> usize {
        match self {
            FieldRef::Vector(_) => 3,
            _ => 1,
        }
    }
    /// Component `c` of entry `i` as f64.
    #[inline]
    pub fn get(&self, i: usize, c: usize) -> f64 {
        match self {
            FieldRef::Scalar(s) => s[i],
            FieldRef::Vector(v) => v[i][c],
            FieldRef::Int(v) => v[i] as f64,
        }
    }
}

/// The kinematic fields of one body's particles.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ParticleSet {
    pub position: Vec<Vec3>,
    pub velocity: Vec<Vec3>,
    pub acceleration: Vec<Vec3>,
    pub mass: Vec<f64>,
    pub volume: Vec<f64>,
}

impl ParticleSet {
    /// Particles at `positions`, at rest, each with the given volume and density.
    pub fn new(positions: Vec<Vec3>, volume: f64, density: f64) -> Self {
        let n = positions.len();
        Self {
            position: positions,
            velocity: vec![Vec3::zeros(); n],
            acceleration: vec![Vec3::zeros(); n],
            mass: vec![volume * density; n],
            volume: vec![volume; n],
        }
    }

    pub fn len(&self) -> usize {
        self.position.len()
    }
    pub fn is_empty(&self) -> bool {
        self.position.is_empty()
    }

    /// Σ ½ m |v|², summed in a thread-count-independent order.
    pub fn kinetic_energy(&self) -> f64 {
        reduce::sum(self.len(), |i| 0.5 * self.mass[i] * self.velocity[i].norm_squared())
    }
    /// Σ m.
    pub fn total_mass(&self) -> f64 {
        reduce::sum(self.len(), |i| self.mass[i])
    }
    /// Σ m v.
    pub fn momentum(&self) -> Vec3 {
        Vec3::new(
            reduce::sum(self.len(), |i| self.mass[i] * self.velocity[i].x),
            reduce::sum(self.len(), |i| self.mass[i] * self.velocity[i].y),
            reduce::sum(self.len(), |i| self.mass[i] * self.velocity[i].z),
        )
    }

    /// The fields of this set, by output name.
    pub fn fields(&self) -> Vec<(&'static str, FieldRef<'_>)> {
        vec![
            ("position", FieldRef::Vector(&self.position)),
            ("velocity", FieldRef::Vector(&self.velocity)),
            ("acceleration", FieldRef::Vector(&self.acceleration)),
            ("mass", FieldRef::Scalar(&self.mass)),
            ("volume", FieldRef::Scalar(&self.volume)),
        ]
    }

    /// Index and name of the first non-finite kinematic value, if any.
    pub fn first_non_finite(&self) -> Option<(usize, &'static str)> {
        use rayon::prelude::*;
        let bad = |v: &Vec3| !(v.x.is_finite() && v.y.is_finite() && v.z.is_finite());
        // causes first: a bad acceleration makes a bad velocity, which makes a bad position
        let fields: [(&'static str, &[Vec3]); 3] =
            [("acceleration", &self.acceleration), ("velocity", &self.velocity), ("position", &self.position)];
        // the common case, everything finite, in blocks (`position_first` pays an atomic load per element)
        if fields.iter().all(|(_, f)| f.par_chunks(4096).all(|c| c.iter().all(|v| !bad(v)))) {
            return None;
        }
        fields
            .iter()
            .filter_map(|(name, f)| f.par_iter().position_first(bad).map(|i| (i, *name)))
            .min_by_key(|(i, _)| *i)
    }
}
