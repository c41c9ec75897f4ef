//! The `[material.fracture]` table of a shell material: link breaking at a failure strain of a link's length
//! (the paper's eq. 23) and/or at a cumulated plastic strain.

use crate::scenario::check::{span, Checker};
use crate::scenario::schema::Spanned;
use serde::Deserialize;
use sph_shell::material::Fracture;

/// `[material.fracture]`: the link between two neighbouring particles of a shell (an edge of its particle
/// mesh) breaks, for good, once its length exceeds (1 + strain) times its initial length, or once the
/// cumulated plastic strain averaged over its two particles reaches `plastic_strain`. One of them at least.
#[derive(Debug, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct FractureSpec {
    /// Failure strain ε_R of a link's length, > 0 (the paper: 0.3).
    pub strain: Option<Spanned<f64>>,
    /// Cumulated equivalent plastic strain ε_f at which a link fails, > 0 (needs `[material.plasticity]`).
    pub plastic_strain: Option<Spanned<f64>>,
}

fn positive(c: &mut Checker, v: &Spanned<f64>, what: &str, help: &str) -> Option<f64> {
    let x = *v.get_ref();
    if x.is_finite() && x > 0.0 {
        Some(x)
    } else {
        c.err_help(format!("the {what} must be a positive number, got {x}"), span(v), help);
        None
    }
}

/// The checked fracture of a material table (`plastic`: whether the material has a plasticity table).
pub(super) fn fracture(c: &mut Checker, spec: &Spanned<FractureSpec>, plastic: bool) -> Option<Fracture> {
    let s = spec.get_ref();
    if s.strain.is_none() && s.plastic_strain.is_none() {
        c.err_help(
            "`[material.fracture]` needs a failure criterion",
            span(spec),
            "give `strain` (a link's failure strain, the paper's 0.3) and/or `plastic_strain`",
        );
        return None;
    }
    let strain = match &s.strain {
        None => Some(f64::INFINITY),
        Some(v) => positive(
            c,
            v,
            "fracture strain",
            "a link breaks once stretched by (1 + strain) times its initial length; the paper uses 0.3",
        ),
    };
    let plastic_strain = match &s.plastic_strain {
        None => Some(None),
        Some(v) if !plastic => {
            c.err_help(
                "`plastic_strain` failure needs a plastic material",
                span(v),
                "add [material.plasticity], or break by `strain` alone",
            );
            None
        }
        Some(v) => {
            positive(c, v, "failure plastic strain", "the cumulated equivalent plastic strain at failure").map(Some)
        }
    };
    Some(Fracture { strain: strain?, plastic_strain: plastic_strain? })
}
