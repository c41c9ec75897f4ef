//! Particle storage: structure of arrays, one [`ParticleSet`] per body.
//!
//! A `ParticleSet` holds the kinematic fields every moving particle has (position, velocity, acceleration,
//! mass, volume). Physics-specific fields (density and pressure of a fluid, frames and resultants of a
//! shell…) live in the body's [`crate::world::BodyData`], allocated only for bodies of that physics.

use crate::{reduce, Mat3, Vec3};
use rayon::prelude::*;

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
    /// Index of the first non-finite entry, if any.
    pub fn first_non_finite(&self) -> Option<usize> {
        match self {
            FieldRef::Scalar(s) => first_bad(s, |x| x.is_finite()),
            FieldRef::Vector(v) => first_bad(v, |x| x.x.is_finite() && x.y.is_finite() && x.z.is_finite()),
            FieldRef::Int(_) => None,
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

/// The first index whose value is not `ok`: the common all-good case in parallel blocks (`position_first`
/// pays an atomic load per element), the position only when something is wrong.
pub fn first_bad<T: Sync>(v: &[T], ok: impl Fn(&T) -> bool + Sync) -> Option<usize> {
    if v.par_chunks(4096).all(|c| c.iter().all(&ok)) {
        return None;
    }
    v.par_iter().position_first(|x| !ok(x))
}

/// A per-particle array of a body, borrowed for a generic edit that must touch every field alike (removing
/// particles, reordering them).
pub enum FieldMut<'a> {
    Scalar(&'a mut Vec<f64>),
    Vector(&'a mut Vec<Vec3>),
    Matrix(&'a mut Vec<Mat3>),
    Int(&'a mut Vec<i64>),
    Flag(&'a mut Vec<bool>),
    /// Several values per particle, `stride` consecutive entries each (a particle's stress-point history…).
    Strided {
        data: &'a mut Vec<f64>,
        stride: usize,
    },
}

impl FieldMut<'_> {
    /// Keeps entry i where `keep[i]`.
    pub fn retain(self, keep: &[bool]) {
        match self {
            FieldMut::Scalar(v) => retain_vec(v, keep, 1),
            FieldMut::Vector(v) => retain_vec(v, keep, 1),
            FieldMut::Matrix(v) => retain_vec(v, keep, 1),
            FieldMut::Int(v) => retain_vec(v, keep, 1),
            FieldMut::Flag(v) => retain_vec(v, keep, 1),
            FieldMut::Strided { data, stride } => retain_vec(data, keep, stride),
        }
    }
    /// New entry k = old entry `order[k]`.
    pub fn permute(self, order: &[usize]) {
        match self {
            FieldMut::Scalar(v) => permute_vec(v, order, 1),
            FieldMut::Vector(v) => permute_vec(v, order, 1),
            FieldMut::Matrix(v) => permute_vec(v, order, 1),
            FieldMut::Int(v) => permute_vec(v, order, 1),
            FieldMut::Flag(v) => permute_vec(v, order, 1),
            FieldMut::Strided { data, stride } => permute_vec(data, order, stride),
        }
    }
}

fn retain_vec<T: Copy>(v: &mut Vec<T>, keep: &[bool], stride: usize) {
    assert_eq!(v.len(), keep.len() * stride, "a per-particle field of the wrong length");
    let mut k = 0;
    v.retain(|_| {
        k += 1;
        keep[(k - 1) / stride]
    });
}

fn permute_vec<T: Copy + Send + Sync>(v: &mut Vec<T>, order: &[usize], stride: usize) {
    assert_eq!(v.len(), order.len() * stride, "a per-particle field of the wrong length");
    let old = std::mem::take(v);
    *v = order.iter().flat_map(|&i| old[i * stride..(i + 1) * stride].iter().copied()).collect();
}

/// Whether `order` holds each of 0..len exactly once.
pub fn is_permutation(order: &[usize]) -> bool {
    let mut seen = vec![false; order.len()];
    order.iter().all(|&i| i < seen.len() && !std::mem::replace(&mut seen[i], true))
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

    /// Every per-particle array, for [`crate::world::Body::retain`] and [`crate::world::Body::permute`].
    pub fn per_particle(&mut self) -> Vec<FieldMut<'_>> {
        vec![
            FieldMut::Vector(&mut self.position),
            FieldMut::Vector(&mut self.velocity),
            FieldMut::Vector(&mut self.acceleration),
            FieldMut::Scalar(&mut self.mass),
            FieldMut::Scalar(&mut self.volume),
        ]
    }

    /// Index and name of the first non-finite kinematic value, if any.
    pub fn first_non_finite(&self) -> Option<(usize, &'static str)> {
        // causes first: a bad acceleration makes a bad velocity, which makes a bad position
        let fields: [(&'static str, &[Vec3]); 3] =
            [("acceleration", &self.acceleration), ("velocity", &self.velocity), ("position", &self.position)];
        fields
            .iter()
            .filter_map(|(name, f)| FieldRef::Vector(f).first_non_finite().map(|i| (i, *name)))
            .min_by_key(|(i, _)| *i)
    }
}
