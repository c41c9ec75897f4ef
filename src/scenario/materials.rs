//! The `[[material]]` tables: names and densities checked here; each physics reads its own properties from
//! the material of its bodies.

use super::check::{span, Checker};
use super::schema::{MaterialSpec, Spanned};

/// The largest density a material may have, kg/m³: the densest solids are about 2.3e4 kg/m³, and this leaves
/// room for mass scaling; far above it masses, pressures and energies lose their meaning (and overflow).
pub const MAX_DENSITY: f64 = 1e6;
const MAX_DENSITY_HELP: &str =
    "the densest materials are about 2.3e4 kg/m³ (osmium); fissure accepts up to 1e6 kg/m³ (mass scaling included)";

/// One material: its density (1 where the given one is invalid, already reported) and its table.
pub struct Material<'s> {
    pub density: f64,
    pub spec: &'s MaterialSpec,
}

/// The scenario's materials, in order.
pub struct Materials<'s>(Vec<Material<'s>>);

impl<'s> Materials<'s> {
    pub fn check(c: &mut Checker, specs: &'s [Spanned<MaterialSpec>]) -> Self {
        let mut list: Vec<Material<'s>> = Vec::new();
        for m in specs {
            let m = m.get_ref();
            if list.iter().any(|k| k.spec.name.get_ref() == m.name.get_ref()) {
                c.err(format!("material `{}` is defined twice", m.name.get_ref()), span(&m.name));
            }
            let density = c.positive_at_most(&m.density, "density", MAX_DENSITY, MAX_DENSITY_HELP).unwrap_or(1.0);
            list.push(Material { density, spec: m });
        }
        Self(list)
    }

    /// The material a body names; an unknown name is reported and gives `None`.
    pub fn find(&self, c: &mut Checker, name: &Spanned<String>) -> Option<&Material<'s>> {
        let found = self.0.iter().find(|m| m.spec.name.get_ref() == name.get_ref());
        if found.is_none() {
            let known: Vec<&str> = self.0.iter().map(|m| m.spec.name.get_ref().as_str()).collect();
            c.err_help(
                format!("no [[material]] named `{}`", name.get_ref()),
                span(name),
                if known.is_empty() {
                    "no materials are defined".to_string()
                } else {
                    format!("defined materials: {}", known.join(", "))
                },
            );
        }
        found
    }
}
