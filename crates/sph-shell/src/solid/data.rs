//! A solid body's per-particle state ([`SolidData`]): the reference positions its supports were built on,
//! and the fields it writes (displacement, von Mises stress, pressure).

use sph_core::particles::{FieldMut, FieldRef};
use sph_core::world::BodyData;
use sph_core::Vec3;
use std::any::Any;

/// What a solid body carries besides its particles (allocated only for solid bodies).
#[derive(Clone, Debug, Default)]
pub struct SolidData {
    /// The reference configuration X (the initial positions).
    pub initial_position: Vec<Vec3>,
    /// x − X at the last force evaluation, m.
    pub displacement: Vec<Vec3>,
    /// The von Mises equivalent of the Cauchy stress, averaged over the particle's own stress points, Pa.
    pub von_mises: Vec<f64>,
    /// −tr(σ)/3 of the Cauchy stress (positive in compression), averaged likewise, Pa.
    pub pressure: Vec<f64>,
}

impl SolidData {
    /// The state of particles at rest at `x0`.
    pub fn new(x0: &[Vec3]) -> Self {
        let n = x0.len();
        Self {
            initial_position: x0.to_vec(),
            displacement: vec![Vec3::zeros(); n],
            von_mises: vec![0.0; n],
            pressure: vec![0.0; n],
        }
    }
}

impl BodyData for SolidData {
    fn fields(&self) -> Vec<(&'static str, FieldRef<'_>)> {
        vec![
            ("displacement", FieldRef::Vector(&self.displacement)),
            ("von_mises", FieldRef::Scalar(&self.von_mises)),
            ("pressure", FieldRef::Scalar(&self.pressure)),
        ]
    }
    fn per_particle(&mut self) -> Vec<FieldMut<'_>> {
        vec![
            FieldMut::Vector(&mut self.initial_position),
            FieldMut::Vector(&mut self.displacement),
            FieldMut::Scalar(&mut self.von_mises),
            FieldMut::Scalar(&mut self.pressure),
        ]
    }
    fn as_any(&self) -> &dyn Any {
        self
    }
    fn as_any_mut(&mut self) -> &mut dyn Any {
        self
    }
}
