//! Placeholder: implemented in the plasticity work (issue #15).

use crate::constitutive::{HistoryRef, LinearElastic, PointInput, Response, ShellLaw};
use crate::material::Plasticity;

#[derive(Clone, Debug)]
pub struct Layered {
    elastic: LinearElastic,
}

impl Layered {
    pub fn new(elastic: LinearElastic, _plasticity: &Plasticity, _points: usize) -> Self {
        Self { elastic }
    }
}

impl ShellLaw for Layered {
    fn evaluate(&self, input: &PointInput<'_>, committed: HistoryRef<'_>, trial: &mut [f64]) -> Response {
        let _ = (input, committed, trial, &self.elastic);
        unimplemented!("plasticity is not implemented yet")
    }
}
