//! Equations of state p(ρ) and their inverses, and what happens in tension.

/// p(ρ) laws.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum EosKind {
    /// p = B((ρ/ρ₀)^γ − 1) + p_b with B = ρ₀c₀²/γ (Tait, Monaghan 1994).
    Tait { gamma: f64 },
    /// p = c₀²(ρ − ρ₀) + p_b.
    Linear,
}

/// What the fluid does when the pressure falls below the cut-off.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Tension {
    /// Negative pressures are kept (the fluid can pull; risk of tensile instability).
    Allow,
    /// The pressure is clamped at `p_min` (e.g. 0 or a vapour pressure); every clamp is counted.
    Cutoff { p_min: f64 },
}

/// An equation of state with its reference density, sound speed and background pressure.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Eos {
    pub kind: EosKind,
    pub rho0: f64,
    pub c0: f64,
    pub background: f64,
}

impl Eos {
    /// Pressure at density ρ (before any tension cut-off).
    #[inline]
    pub fn pressure(&self, rho: f64) -> f64 {
        match self.kind {
            EosKind::Tait { gamma } => {
                let b = self.rho0 * self.c0 * self.c0 / gamma;
                b * ((rho / self.rho0).powf(gamma) - 1.0) + self.background
            }
            EosKind::Linear => self.c0 * self.c0 * (rho - self.rho0) + self.background,
        }
    }

    /// Density at pressure p (the inverse of [`Eos::pressure`]); clamped to stay positive.
    #[inline]
    pub fn density(&self, p: f64) -> f64 {
        match self.kind {
            EosKind::Tait { gamma } => {
                let b = self.rho0 * self.c0 * self.c0 / gamma;
                let x = ((p - self.background) / b + 1.0).max(1e-6);
                self.rho0 * x.powf(1.0 / gamma)
            }
            EosKind::Linear => (self.rho0 + (p - self.background) / (self.c0 * self.c0)).max(1e-6 * self.rho0),
        }
    }

    /// Compression energy per unit mass e(ρ) = ∫_{ρ₀}^{ρ} p/ρ² dρ (J/kg), so that de = (p/ρ²) dρ.
    pub fn energy_per_mass(&self, rho: f64) -> f64 {
        let r0 = self.rho0;
        let pb = self.background;
        match self.kind {
            EosKind::Tait { gamma } => {
                let b = r0 * self.c0 * self.c0 / gamma;
                b / r0.powf(gamma) * (rho.powf(gamma - 1.0) - r0.powf(gamma - 1.0)) / (gamma - 1.0)
                    + (pb - b) * (1.0 / r0 - 1.0 / rho)
            }
            EosKind::Linear => {
                let c2 = self.c0 * self.c0;
                c2 * ((rho / r0).ln() + r0 / rho - 1.0) + pb * (1.0 / r0 - 1.0 / rho)
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn inverse_and_energy_are_consistent() {
        for kind in [EosKind::Tait { gamma: 7.0 }, EosKind::Linear] {
            let e = Eos { kind, rho0: 1000.0, c0: 50.0, background: 10.0 };
            assert!((e.pressure(1000.0) - 10.0).abs() < 1e-9);
            for rho in [990.0, 1000.0, 1013.0] {
                assert!((e.density(e.pressure(rho)) - rho).abs() < 1e-9 * rho);
                // de/dρ = p/ρ²
                let d = 1e-4;
                let num = (e.energy_per_mass(rho + d) - e.energy_per_mass(rho - d)) / (2.0 * d);
                let p = e.pressure(rho);
                assert!((num - p / (rho * rho)).abs() < 1e-6 * (p / (rho * rho)).abs().max(1e-3), "{kind:?} {rho}");
            }
            assert_eq!(e.energy_per_mass(1000.0), 0.0);
        }
    }
}
