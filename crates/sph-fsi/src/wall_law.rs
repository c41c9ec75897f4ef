//! The law of the wall: the shear stress a smooth wall exerts on a flow whose speed U is known at a distance
//! y from it, for walls too coarsely resolved to carry their own boundary layer.
//!
//! Spalding's (1961) single formula covers the viscous sublayer, the buffer layer and the logarithmic layer:
//!
//!   y⁺ = u⁺ + e^{−κB} (e^{κu⁺} − 1 − κu⁺ − (κu⁺)²/2 − (κu⁺)³/6),   u⁺ = U/u_τ,   y⁺ = y u_τ/ν,
//!
//! with von Kármán's κ = 0.41 and B = 5.2; u⁺ = y⁺ below y⁺ ≈ 5 and u⁺ = ln(y⁺)/κ + B above y⁺ ≈ 30.
//! Given U, y and ν the friction velocity u_τ solves u⁺·F(u⁺) = yU/ν (the right-hand side of Spalding's
//! formula is F); the wall shear stress is τ_w = ρ u_τ².

/// von Kármán's constant.
pub const KAPPA: f64 = 0.41;
/// The additive constant of the smooth-wall logarithmic law.
pub const B: f64 = 5.2;

/// Spalding's y⁺ as a function of u⁺, and its derivative.
#[inline]
fn spalding(up: f64) -> (f64, f64) {
    let k = KAPPA * up;
    let c = (-KAPPA * B).exp();
    let e = k.exp();
    let f = up + c * (e - 1.0 - k - 0.5 * k * k - k * k * k / 6.0);
    let df = 1.0 + c * KAPPA * (e - 1.0 - k - 0.5 * k * k);
    (f, df)
}

/// u⁺ = U/u_τ at the local Reynolds number `re_y` = yU/ν ≥ 0: the root of h(u⁺) = u⁺·F(u⁺) = re_y. h rises
/// from 0 and is never below u⁺², so the root lies in (0, √re_y]. Newton's method on ln h − ln re_y (nearly
/// linear in u⁺ in the logarithmic layer, where h grows like e^{κu⁺}), kept inside that bracket by bisection,
/// converges in a few steps from the log-law estimate at any re_y (a plain Newton iteration on h from √re_y
/// creeps down the exponential by about 1/κ a step).
pub fn u_plus(re_y: f64) -> f64 {
    u_plus_counted(re_y).0
}

/// [`u_plus`] and the number of evaluations of Spalding's law it took.
fn u_plus_counted(re_y: f64) -> (f64, usize) {
    // NaN as well as re_y ≤ 0: no shear
    if re_y.is_nan() || re_y <= 0.0 {
        return (0.0, 0);
    }
    let target = re_y.ln();
    let (mut lo, mut hi) = (0.0, re_y.sqrt());
    let mut up = if re_y > 1.0 { hi.min(re_y.ln() / KAPPA + B) } else { hi };
    for n in 1..=200 {
        let (f, df) = spalding(up);
        let g = (up * f).ln() - target;
        if g == 0.0 {
            return (up, n);
        }
        if !g.is_finite() || g > 0.0 {
            hi = up;
        } else {
            lo = up;
        }
        // d ln h / du⁺ = 1/u⁺ + F'/F; a converged step ends the iteration before the bracket is consulted
        // (a zero-length step sits on the bracket's end and would otherwise be taken for a failed one)
        let next = up - g / (1.0 / up + df / f);
        if next.is_finite() && (next - up).abs() <= 1e-13 * up {
            return (next, n);
        }
        up = if next.is_finite() && next > lo && next < hi { next } else { 0.5 * (lo + hi) };
        if hi - lo <= 1e-13 * hi {
            return (up, n);
        }
    }
    (up, 200)
}

/// The wall shear stress over density, τ_w/ρ = u_τ² [m²/s²], for a tangential speed `u` ≥ 0 at a distance `y` > 0
/// from a smooth wall, in a fluid of kinematic viscosity `nu` > 0.
pub fn shear_over_density(u: f64, y: f64, nu: f64) -> f64 {
    let up = u_plus(y * u / nu);
    if up > 0.0 {
        (u / up) * (u / up)
    } else {
        0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn viscous_sublayer_is_the_laminar_stress() {
        // y⁺ ≈ 0.5: τ_w = μ U / y to within Spalding's departure there, e^{−κB}(κu⁺)⁴/24 / u⁺ ≈ 2.3e-5
        let (u, y, nu) = (1e-4, 3e-3, 1e-6);
        let tau = shear_over_density(u, y, nu);
        let laminar = nu * u / y;
        assert!((tau / laminar - 1.0).abs() < 5e-5, "τ/ρ = {tau:e}, laminar {laminar:e}");
    }

    #[test]
    fn log_layer_is_the_log_law() {
        // y⁺ ≈ 1000: u⁺ = ln(y⁺)/κ + B within the formula's 1e-3 of the log law there
        let (u, y, nu) = (2.0, 0.01, 1e-6);
        let ut = shear_over_density(u, y, nu).sqrt();
        let yp = y * ut / nu;
        assert!(yp > 500.0, "y⁺ = {yp}");
        let log = yp.ln() / KAPPA + B;
        assert!(((u / ut) / log - 1.0).abs() < 2e-3, "u⁺ = {}, log law {log}", u / ut);
    }

    #[test]
    fn newton_converges_in_a_few_steps() {
        // the Reynolds numbers of a near-wall particle (1e-1 to 1e6): at most 8 evaluations of Spalding's law
        // (a bisection fallback after convergence costs tens of them: see docs/validation/notes.md)
        for k in -4..=24 {
            let re = 10f64.powf(0.25 * k as f64);
            let (_, n) = u_plus_counted(re);
            assert!(n <= 8, "Re_y = {re:.3e}: {n} evaluations");
        }
    }

    #[test]
    fn the_solution_satisfies_spalding_everywhere() {
        for &re in &[1e-8, 1e-3, 1.0, 30.0, 900.0, 1e5, 1e9, 1e15] {
            let up = u_plus(re);
            let (f, _) = spalding(up);
            assert!(((up * f) / re - 1.0).abs() < 1e-10, "Re_y = {re}: u⁺ = {up}");
        }
        assert_eq!(u_plus(0.0), 0.0);
        assert_eq!(shear_over_density(0.0, 1e-3, 1e-6), 0.0);
    }
}
