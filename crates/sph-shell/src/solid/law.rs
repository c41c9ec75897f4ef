//! The solid's constitutive interface ([`SolidLaw`]: the first Piola–Kirchhoff stress and the stored energy
//! at a deformation gradient, with per-stress-point history for laws that need one) and its first law,
//! Saint Venant–Kirchhoff ([`SaintVenantKirchhoff`]), with the material it is built from ([`SolidMaterial`]).
//!
//! Saint Venant–Kirchhoff is linear elasticity written on the Green–Lagrange strain E = ½(FᵀF − I):
//! S = λ tr(E) I + 2μ E, P = F S, ψ = ½ λ (tr E)² + μ E:E. E does not change under a rigid rotation, so the
//! law is exact under large rotations with small strains (the regime of structures: beams, plates, bars),
//! and it has the small-strain moduli, wave speeds and beam stiffnesses of Hooke's law. Its weakness is large
//! compression (it softens and loses stability beyond about 40 % uniaxial shortening); a compressible
//! neo-Hookean law, or J2 plasticity on a multiplicative split, is another `impl SolidLaw` and needs no edit
//! of the stage (`docs/theory/solid.md` §3).

use sph_core::Mat3;

/// An isotropic elastic material of a solid.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SolidMaterial {
    /// kg/m³ (2-D: per unit depth).
    pub density: f64,
    /// Young's modulus E, Pa.
    pub young: f64,
    /// Poisson's ratio ν, in [0, 0.5).
    pub poisson: f64,
}

impl SolidMaterial {
    /// Lamé's (λ, μ).
    pub fn lame(&self) -> (f64, f64) {
        let (e, nu) = (self.young, self.poisson);
        (e * nu / ((1.0 + nu) * (1.0 - 2.0 * nu)), e / (2.0 * (1.0 + nu)))
    }
    /// The P-wave modulus λ + 2μ (3-D and plane strain).
    pub fn wave_modulus(&self) -> f64 {
        let (l, m) = self.lame();
        l + 2.0 * m
    }
    /// The dilatational wave speed √((λ + 2μ)/ρ); √(E/ρ) at ν = 0.
    pub fn dilatational_speed(&self) -> f64 {
        (self.wave_modulus() / self.density).sqrt()
    }
}

/// What a law gives at one stress point.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LawResponse {
    /// The first Piola–Kirchhoff stress P = ∂ψ/∂F, Pa.
    pub stress: Mat3,
    /// The stored (recoverable) energy per unit reference volume ψ, J/m³.
    pub energy: f64,
}

/// A solid's constitutive law, evaluated at every stress point.
///
/// The contract (the shell's [`crate::ShellLaw`] one): [`SolidLaw::evaluate`] is a pure function of F and
/// the *committed* history; it writes every column of the point's *trial* history (a slice of
/// [`SolidLaw::history`]'s length); the stage makes trial the committed state once per accepted step. The
/// internal forces are f_i = −Σ_p V_p P_p ∇Φ_i(X_p): exactly −∂/∂x_i of Σ_p V_p ψ_p when P = ∂ψ/∂F, which an
/// elastic law must honour for the energy balance to close.
pub trait SolidLaw: Send + Sync + std::fmt::Debug {
    /// Its name, for logs.
    fn name(&self) -> &'static str;
    /// Names of the scalar history columns each stress point carries (none for an elastic law).
    fn history(&self) -> &[&'static str] {
        &[]
    }
    /// Initial value of history column `column`.
    fn initial(&self, _column: usize) -> f64 {
        0.0
    }
    /// P and ψ at the deformation gradient `f` (plane strain: f's z row and column are those of I).
    fn evaluate(&self, f: &Mat3, committed: &[f64], trial: &mut [f64]) -> LawResponse;
    /// The modulus that sets the fastest wave at rest (λ + 2μ for an isotropic elastic law), Pa.
    fn wave_modulus(&self) -> f64;
    /// Lamé's (λ, μ) of the small-strain response (the artificial viscosity's moduli).
    fn lame(&self) -> (f64, f64);
}

/// Saint Venant–Kirchhoff: S = λ tr(E) I + 2μ E on the Green–Lagrange strain, P = F S.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SaintVenantKirchhoff {
    pub lambda: f64,
    pub mu: f64,
}

impl SaintVenantKirchhoff {
    pub fn new(material: &SolidMaterial) -> Self {
        let (lambda, mu) = material.lame();
        Self { lambda, mu }
    }

    /// S and ψ at the Green–Lagrange strain `e` (or, for the viscosity, a strain rate and its power density's
    /// half).
    #[inline]
    pub fn second_piola(&self, e: &Mat3) -> (Mat3, f64) {
        let tr = e.trace();
        let s = e * (2.0 * self.mu) + Mat3::identity() * (self.lambda * tr);
        (s, 0.5 * self.lambda * tr * tr + self.mu * e.component_mul(e).sum())
    }
}

/// The Green–Lagrange strain ½(FᵀF − I).
#[inline]
pub fn green_lagrange(f: &Mat3) -> Mat3 {
    (f.transpose() * f - Mat3::identity()) * 0.5
}

impl SolidLaw for SaintVenantKirchhoff {
    fn name(&self) -> &'static str {
        "saint_venant_kirchhoff"
    }
    #[inline]
    fn evaluate(&self, f: &Mat3, _committed: &[f64], _trial: &mut [f64]) -> LawResponse {
        let (s, energy) = self.second_piola(&green_lagrange(f));
        LawResponse { stress: f * s, energy }
    }
    fn wave_modulus(&self) -> f64 {
        self.lambda + 2.0 * self.mu
    }
    fn lame(&self) -> (f64, f64) {
        (self.lambda, self.mu)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Rotation3, Vector3};

    fn law() -> SaintVenantKirchhoff {
        SaintVenantKirchhoff::new(&SolidMaterial { density: 7800.0, young: 2e11, poisson: 0.3 })
    }

    #[test]
    fn the_stress_is_the_derivative_of_the_energy() {
        let l = law();
        let f = Mat3::new(1.02, 0.03, -0.01, 0.015, 0.97, 0.02, -0.02, 0.01, 1.05);
        let p = l.evaluate(&f, &[], &mut []).stress;
        let eps = 1e-7;
        for a in 0..3 {
            for b in 0..3 {
                let (mut fp, mut fm) = (f, f);
                fp[(a, b)] += eps;
                fm[(a, b)] -= eps;
                let fd = (l.evaluate(&fp, &[], &mut []).energy - l.evaluate(&fm, &[], &mut []).energy) / (2.0 * eps);
                assert!((fd - p[(a, b)]).abs() < 1e-6 * p.abs().max(), "P[{a}{b}] {} vs {fd}", p[(a, b)]);
            }
        }
    }

    #[test]
    fn a_rigid_rotation_is_free_and_small_strains_follow_hooke() {
        let l = law();
        let r = *Rotation3::from_axis_angle(&nalgebra::Unit::new_normalize(Vector3::new(1.0, 2.0, -0.5)), 1.1).matrix();
        let resp = l.evaluate(&r, &[], &mut []);
        assert!(resp.energy.abs() < 1e-3 && resp.stress.abs().max() < 1e-3 * l.mu, "{resp:?}");
        // a small uniaxial strain with the sides held (plane strain in both): σ_xx = (λ + 2μ) ε
        let e = 1e-6;
        let f = Mat3::new(1.0 + e, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0);
        let s = l.evaluate(&f, &[], &mut []).stress;
        assert!((s[(0, 0)] / (l.wave_modulus() * e) - 1.0).abs() < 1e-5);
        assert!((s[(1, 1)] / (l.lambda * e) - 1.0).abs() < 1e-5);
        // and a rotated state carries the rotated stress: P(RF) = R P(F)
        let rs = l.evaluate(&(r * f), &[], &mut []).stress;
        assert!((rs - r * s).abs().max() < 1e-9 * s.abs().max());
    }

    #[test]
    fn the_wave_speed_is_the_bar_speed_without_poisson_effect() {
        let m = SolidMaterial { density: 8000.0, young: 2e11, poisson: 0.0 };
        assert!((m.dilatational_speed() - 5000.0).abs() < 1e-9);
        let m = SolidMaterial { poisson: 0.25, ..m };
        let (l, mu) = m.lame();
        assert!((l - mu).abs() < 1e-6 * mu, "ν = 1/4 gives λ = μ");
    }
}
