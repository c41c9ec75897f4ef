//! The `[material.fracture]` table of a shell material: link breaking at a failure strain (the paper's
//! eq. 23).

use crate::scenario::check::{span, Checker};
use crate::scenario::schema::Spanned;
use serde::Deserialize;
use sph_shell::material::Fracture;

/// `[material.fracture]`: the link between two neighbouring particles of a shell (an edge of its particle
/// mesh) breaks, for good, once its length exceeds (1 + strain) times its initial length.
#[derive(Debug, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct FractureSpec {
    /// Failure strain ε_R of a link, > 0 (the paper: 0.3); required.
    pub strain: Spanned<f64>,
}

/// The checked fracture of a material table.
pub(super) fn fracture(c: &mut Checker, spec: &Spanned<FractureSpec>) -> Option<Fracture> {
    let s = spec.get_ref();
    let x = *s.strain.get_ref();
    if x.is_finite() && x > 0.0 {
        Some(Fracture { strain: x })
    } else {
        c.err_help(
            format!("the fracture strain must be a positive number, got {x}"),
            span(&s.strain),
            "a link breaks once stretched by (1 + strain) times its initial length; the paper uses 0.3",
        );
        None
    }
}
