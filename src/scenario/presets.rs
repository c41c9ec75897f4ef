//! The `quality` presets of `[simulation]`: a spacing multiplier and the accuracy knobs, per physics family.
//!
//! The values live in `presets.toml` beside this file, written by the speed/accuracy study
//! (`python3 benches/study.py`, docs/speed-accuracy.md) from its measured Pareto fronts, and compiled in. A
//! preset only supplies defaults: a key the scenario sets itself always wins. A scenario without `quality`
//! uses the built-in defaults and its own spacing.

use serde::Deserialize;
use std::sync::OnceLock;

/// The knobs a preset may set for fluid bodies.
#[derive(Clone, Debug, Default, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FluidPreset {
    pub courant: Option<f64>,
    pub kernel: Option<String>,
    pub density_diffusion: Option<f64>,
    pub gradient_correction: Option<bool>,
}

/// The knobs a preset may set for shell bodies.
#[derive(Clone, Debug, Default, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ShellPreset {
    pub courant: Option<f64>,
    pub stress_points: Option<bool>,
    pub smoothing_ratio: Option<f64>,
}

/// The knobs a preset may set for plastic shell materials (when the material's table does not).
#[derive(Clone, Debug, Default, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlasticPreset {
    /// `ilyushin` or `layered`.
    pub model: Option<String>,
    /// Points through the thickness of the layered model.
    pub points: Option<usize>,
}

/// One preset.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Preset {
    /// Multiplies every body's `spacing`.
    pub spacing_factor: f64,
    #[serde(default)]
    pub fluid: FluidPreset,
    #[serde(default)]
    pub shell: ShellPreset,
    #[serde(default)]
    pub plastic: PlasticPreset,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct Presets {
    draft: Preset,
    standard: Preset,
    fine: Preset,
}

/// The text of the compiled-in presets.
pub const PRESETS_TOML: &str = include_str!("presets.toml");

fn all() -> &'static Presets {
    static P: OnceLock<Presets> = OnceLock::new();
    // the file is checked by a unit test, so a bad study output fails the tests, not a user's run
    P.get_or_init(|| toml::from_str(PRESETS_TOML).expect("src/scenario/presets.toml is not a valid preset table"))
}

/// The preset named `draft`, `standard` or `fine`.
pub fn preset(name: &str) -> Option<&'static Preset> {
    let p = all();
    match name {
        "draft" => Some(&p.draft),
        "standard" => Some(&p.standard),
        "fine" => Some(&p.fine),
        _ => None,
    }
}

impl Preset {
    /// The Courant factor for a scene with these families: the smallest a present family's preset asks for.
    pub fn courant(&self, fluid: bool, shell: bool) -> Option<f64> {
        let c = [fluid.then_some(self.fluid.courant).flatten(), shell.then_some(self.shell.courant).flatten()];
        c.into_iter().flatten().reduce(f64::min)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_compiled_presets_parse_and_are_sane() {
        for (name, factor) in [("draft", 2.0), ("standard", 1.0), ("fine", 0.5)] {
            let p = preset(name).expect(name);
            assert_eq!(p.spacing_factor, factor, "{name}");
            for c in [p.fluid.courant, p.shell.courant].into_iter().flatten() {
                assert!(c > 0.0 && c <= 1.0, "{name}: courant {c}");
            }
            if let Some(k) = &p.fluid.kernel {
                assert!(sph_core::kernel::KernelKind::from_name(k).is_some(), "{name}: kernel {k}");
            }
            if let Some(d) = p.fluid.density_diffusion {
                assert!((0.0..=1.0).contains(&d), "{name}: density_diffusion {d}");
            }
            if let Some(r) = p.shell.smoothing_ratio {
                assert!((0.9..=3.0).contains(&r), "{name}: smoothing_ratio {r}");
            }
            if let Some(m) = &p.plastic.model {
                assert!(["ilyushin", "layered"].contains(&m.as_str()), "{name}: plasticity model {m}");
            }
            if let Some(n) = p.plastic.points {
                assert!((2..=15).contains(&n), "{name}: plasticity points {n}");
            }
        }
        assert!(preset("best").is_none());
    }

    #[test]
    fn courant_is_the_smallest_of_the_present_families() {
        let p = Preset {
            spacing_factor: 1.0,
            fluid: FluidPreset { courant: Some(0.3), ..Default::default() },
            shell: ShellPreset { courant: Some(0.25), ..Default::default() },
            plastic: PlasticPreset::default(),
        };
        assert_eq!(p.courant(true, false), Some(0.3));
        assert_eq!(p.courant(false, true), Some(0.25));
        assert_eq!(p.courant(true, true), Some(0.25));
        assert_eq!(p.courant(false, false), None);
    }
}
