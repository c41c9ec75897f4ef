//! The `[material.plasticity]` table of a shell material: the model (Ilyushin's resultant yield function
//! or layers through the thickness), the yield stress, linear hardening and Cowper–Symonds rate hardening.

use crate::scenario::check::{span, Checker};
use crate::scenario::keys::with_defaults;
use crate::scenario::presets::PlasticPreset;
use crate::scenario::schema::Spanned;
use serde::{Deserialize, Serialize};
use sph_shell::material::{CowperSymonds, PlasticModel, Plasticity};

/// `[material.plasticity]`: J2 (von Mises) plasticity of a shell material.
#[derive(Debug, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
#[schemars(transform = with_defaults::<PlasticityDefaults>)]
pub struct PlasticitySpec {
    /// "ilyushin" (one yield function of the resultants per stress point) or "layered" (J2 at points
    /// through the thickness).
    pub model: Option<Spanned<String>>,
    /// Initial yield stress σy0 (Pa), > 0; required.
    pub yield_stress: Spanned<f64>,
    /// Linear isotropic hardening modulus H (Pa), ≥ 0: σy(p) = σy0 + H p.
    pub hardening: Option<Spanned<f64>>,
    /// Layered only: points through the thickness (Gauss–Lobatto), 2 … 15.
    pub points: Option<Spanned<i64>>,
    /// Layered only: also write each layer's cumulated plastic strain as frame fields `plastic_strain_l0` …
    /// (from the bottom face, ζ = −1, to the top, along the normal).
    pub layer_output: Option<Spanned<bool>>,
    /// Ilyushin only: the paper's α, in [2/3, 1] (2/3: the section yields at the fully plastic moment
    /// σy h²/4; 1: at the elastic-limit moment σy h²/6).
    pub ilyushin_alpha: Option<Spanned<f64>>,
    /// Cowper–Symonds rate hardening σy (1 + (ε̇/D)^(1/q)): D (1/s), > 0; with `cowper_symonds_q`.
    pub cowper_symonds_d: Option<Spanned<f64>>,
    /// Cowper–Symonds exponent q, > 0; with `cowper_symonds_d`.
    pub cowper_symonds_q: Option<Spanned<f64>>,
}

/// What the `[material.plasticity]` keys default to (no rate hardening unless both Cowper–Symonds keys are
/// given).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct PlasticityDefaults {
    pub model: String,
    pub hardening: f64,
    pub points: usize,
    pub ilyushin_alpha: f64,
}

impl Default for PlasticityDefaults {
    fn default() -> Self {
        Self { model: "ilyushin".into(), hardening: 0.0, points: 5, ilyushin_alpha: 2.0 / 3.0 }
    }
}

/// The checked plasticity of a material table (all errors reported at once); a `quality` preset's model and
/// point count apply where the table gives none.
/// Whether a layered material's table asks for each layer's plastic strain in the frames.
pub(super) fn layer_output(spec: &Spanned<PlasticitySpec>) -> bool {
    spec.get_ref().layer_output.as_ref().is_some_and(|l| *l.get_ref())
}

pub(super) fn plasticity(
    c: &mut Checker,
    spec: &Spanned<PlasticitySpec>,
    preset: Option<&PlasticPreset>,
) -> Option<Plasticity> {
    let s = spec.get_ref();
    let mut d = PlasticityDefaults::default();
    if let Some(p) = preset {
        d.model = p.model.clone().unwrap_or(d.model);
        d.points = p.points.unwrap_or(d.points);
    }
    let model = match &s.model {
        None if d.model == "layered" => Some("layered"),
        None => Some("ilyushin"),
        Some(m) => c.one_of(m, &["ilyushin", "layered"], "plasticity model"),
    };
    let yield_stress = c.positive(&s.yield_stress, "yield_stress");
    let hardening = match &s.hardening {
        None => Some(d.hardening),
        Some(h) if h.get_ref().is_finite() && *h.get_ref() >= 0.0 => Some(*h.get_ref()),
        Some(h) => {
            c.err(format!("hardening must be a number ≥ 0, got {}", h.get_ref()), span(h));
            None
        }
    };
    let layered = model == Some("layered");
    if !layered {
        if let Some(p) = &s.points {
            c.err("`points` goes with `model = \"layered\"`", span(p));
        }
    }
    if layered {
        if let Some(a) = &s.ilyushin_alpha {
            c.err("`ilyushin_alpha` goes with `model = \"ilyushin\"`", span(a));
        }
    } else if let Some(l) = &s.layer_output {
        c.err("`layer_output` goes with `model = \"layered\"` (Ilyushin's section has no layers)", span(l));
    }
    let points = match &s.points {
        None => Some(d.points),
        Some(p) => match *p.get_ref() {
            n if (2..=15).contains(&n) => Some(n as usize),
            n => {
                c.err_help(
                    format!("points must be in 2 … 15, got {n}"),
                    span(p),
                    "a layered section needs at least its two faces; 5 is the default",
                );
                None
            }
        },
    };
    let alpha = c.number(&s.ilyushin_alpha, d.ilyushin_alpha, 2.0 / 3.0, 1.0, "ilyushin_alpha");
    let rate = match (&s.cowper_symonds_d, &s.cowper_symonds_q) {
        (None, None) => Some(None),
        (Some(dd), Some(q)) => match (c.positive(dd, "cowper_symonds_d"), c.positive(q, "cowper_symonds_q")) {
            (Some(d), Some(q)) => Some(Some(CowperSymonds { d, q })),
            _ => None,
        },
        (Some(x), None) | (None, Some(x)) => {
            c.err("Cowper–Symonds rate hardening needs both `cowper_symonds_d` and `cowper_symonds_q`", span(x));
            None
        }
    };
    let model = match model? {
        "layered" => PlasticModel::Layered { points: points? },
        _ => PlasticModel::Ilyushin { alpha: alpha? },
    };
    Some(Plasticity { model, yield_stress: yield_stress?, hardening: hardening?, rate: rate? })
}
