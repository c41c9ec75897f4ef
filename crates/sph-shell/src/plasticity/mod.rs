//! Elastoplastic shell laws (`docs/theory/shell.md`, "Plasticity"): Ilyushin's resultant yield function
//! (the paper's eq. 22) with a closest-point return ([`Ilyushin`]), and plane-stress J2 plasticity at points
//! through the thickness with the resultants integrated ([`Layered`]). Both use a logarithmic membrane
//! strain with isochoric plastic flow, linear isotropic hardening and optional Cowper–Symonds rate
//! hardening, and keep their state in the stress points' history ([`crate::constitutive::PointHistory`]).

mod common;
mod ilyushin;
mod layered;
#[cfg(test)]
mod tests;

pub use ilyushin::Ilyushin;
pub use layered::Layered;

use crate::constitutive::{LinearElastic, ShellLaw};
use crate::material::{PlasticModel, ShellParams};
use std::sync::Arc;

/// The constitutive law of a body's settings: linear elastic without plasticity, else the chosen model.
pub fn law(params: &ShellParams, spacing: f64) -> Arc<dyn ShellLaw> {
    let elastic = LinearElastic::new(params, spacing);
    match params.plasticity {
        None => Arc::new(elastic),
        Some(p) => match p.model {
            PlasticModel::Ilyushin { alpha } => Arc::new(Ilyushin::new(elastic, &p, alpha)),
            PlasticModel::Layered { points } => Arc::new(Layered::new(elastic, &p, points)),
        },
    }
}
