//! Placeholder: implemented in the plasticity work (issue #15).

use crate::constitutive::{HistoryRef, LinearElastic, PointInput, Response, ShellLaw};
use crate::material::Plasticity;

#[derive(Clone, Debug)]
pub struct Ilyushin {
    elastic: LinearElastic,
}

impl Ilyushin {
    pub fn new(elastic: LinearElastic, _plasticity: &Plasticity, _alpha: f64) -> Self {
        Self { elastic }
    }
}

impl ShellLaw for Ilyushin {
    fn evaluate(&self, input: &PointInput<'_>, committed: HistoryRef<'_>, trial: &mut [f64]) -> Response {
        let _ = (input, committed, trial, &self.elastic);
        unimplemented!("plasticity is not implemented yet")
    }
}
