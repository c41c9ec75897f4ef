//! Laminar (Morris) viscosity against exact solutions: shear waves decay at ν k², between fluid particles
//! (a doubly periodic box) and with no-slip walls (a channel, periodic along it); the step obeys the viscous
//! limit, and the kinetic energy lost is counted as dissipated.

mod common;
use common::*;
use sph_core::grid::{Aabb, GridConfig, NeighborGrid};
use sph_core::Vec3;
use std::f64::consts::PI;

const L: f64 = 0.1;
const DX: f64 = 0.0025;

/// A 2-D oil box L × `height` (ρ₀ = 1000, linear EOS, negative pressures kept, no artificial viscosity) with
/// the material line `viscosity` and the lines `body_keys` on the oil body; with `open`, a container wall
/// around it open on those faces (a TOML list).
fn oil_text(viscosity: &str, height: f64, body_keys: &str, open: Option<&str>) -> String {
    let wall = match open {
        Some(open) => format!(
            r#"
[[body]]
name = "wall"
kind = "wall"
spacing = {DX}
shape = {{ type = "container", min = [0.0, 0.0], max = [{L}, {height}], open = {open} }}
"#
        ),
        None => String::new(),
    };
    format!(
        r#"
[simulation]
dimension = 2
end_time = 1.0
output_interval = 0.01

[[material]]
name = "oil"
density = 1000.0
sound_speed = 10.0
eos = "linear"
tension = "allow"
alpha = 0.0
{viscosity}

[[body]]
name = "oil"
kind = "fluid"
material = "oil"
spacing = {DX}
shape = {{ type = "box", min = [0.0, 0.0], max = [{L}, {height}] }}
{body_keys}
{wall}"#
    )
}

/// The oil box L × L; with `walls`, no-slip walls above and below (open along x).
fn shear_text(viscosity: &str, walls: bool) -> String {
    if walls {
        oil_text(viscosity, L, "no_slip = true", Some(r#"["-x", "+x"]"#))
    } else {
        oil_text(viscosity, L, "", None)
    }
}

/// [`shear_text`] with dynamic viscosity `mu` (none when 0), loaded.
fn shear_scene(mu: f64, walls: bool) -> fissure::scene::Scene {
    let viscosity = if mu > 0.0 { format!("viscosity = {mu}") } else { String::new() };
    let mut s = scene(&shear_text(&viscosity, walls));
    // periodic along x (and along y without walls): the loader builds open grids only
    let radius = s.world.neighbourhoods[0].grid.config().radius;
    let pad = if walls { 4.0 * DX } else { 0.0 };
    let domain = Aabb::new(Vec3::new(0.0, -pad, -1.0), Vec3::new(L, L + pad, 1.0));
    let config = GridConfig { radius, dim: 2, domain: Some(domain), periodic: [true, !walls, false] };
    s.world.neighbourhoods[0].grid = NeighborGrid::new(config).unwrap();
    s
}

/// Runs a shear wave u_x = U f(y) for `t` seconds; returns the measured decay rate of the velocity amplitude
/// (from the kinetic energy, which decays at twice it), and the energy balance error relative to KE₀.
fn decay_rate(s: &mut fissure::scene::Scene, profile: impl Fn(f64) -> f64, t: f64) -> (f64, f64) {
    let u = 0.01;
    let p = &mut s.world.bodies[0].particles;
    for (v, x) in p.velocity.iter_mut().zip(&p.position) {
        *v = Vec3::new(u * profile(x.y), 0.0, 0.0);
    }
    s.init().unwrap();
    let e0 = s.energies();
    while s.time() < t {
        s.step_until(t).unwrap();
    }
    let e = s.energies();
    let rate = -(e.kinetic / e0.kinetic).ln() / (2.0 * t);
    let balance = (e.kinetic + e.internal + e.dissipated) - (e0.kinetic + e0.internal + e0.dissipated);
    (rate, balance.abs() / e0.kinetic)
}

#[test]
fn shear_wave_decays_at_the_viscous_rate() {
    // ν = 0.01 m²/s, k = 2π/L: exact amplitude decay rate ν k² = 39.5 /s; over 0.02 s the energy falls by 79 %
    // (measured within 0.3 % at L/40)
    let (mu, t) = (10.0, 0.02);
    let k = 2.0 * PI / L;
    let exact = mu / 1000.0 * k * k;
    let mut s = shear_scene(mu, false);
    let (rate, balance) = decay_rate(&mut s, |y| (k * y).sin(), t);
    assert!((rate - exact).abs() <= 0.02 * exact, "decay rate {rate:.2} /s against ν k² = {exact:.2} /s");
    assert!(balance <= 0.01, "energy balance off by {:.2} % of the initial kinetic energy", balance * 100.0);
    // without viscosity (and without artificial viscosity) the wave keeps its energy
    let mut s = shear_scene(0.0, false);
    let (rate, _) = decay_rate(&mut s, |y| (k * y).sin(), t);
    assert!(rate.abs() <= 0.05 * exact, "inviscid decay rate {rate:.2} /s");
}

#[test]
fn shear_wave_between_no_slip_walls_decays_at_the_viscous_rate() {
    // u = U sin(π y / L) vanishes on both walls; exact decay rate ν (π/L)² = 9.87 /s (measured within 0.2 %;
    // free-slip walls, i.e. no wall term, give 4.1 /s)
    let (mu, t) = (10.0, 0.05);
    let k = PI / L;
    let exact = mu / 1000.0 * k * k;
    let mut s = shear_scene(mu, true);
    let (rate, balance) = decay_rate(&mut s, |y| (k * y).sin(), t);
    assert!((rate - exact).abs() <= 0.02 * exact, "decay rate {rate:.3} /s against ν (π/L)² = {exact:.3} /s");
    assert!(balance <= 0.01, "energy balance off by {:.2} % of the initial kinetic energy", balance * 100.0);
}

#[test]
fn the_step_obeys_the_viscous_limit() {
    // μ = 1000 Pa·s: 0.125 h² ρ/μ = 1.3e-6 s, far below the acoustic h/c₀ = 3.3e-4 s
    let s = shear_scene(1000.0, false);
    let limit = s.schedule.stages().iter().filter_map(|st| st.stable_dt(&s.world)).next().unwrap();
    let h = 1.3 * DX;
    assert!(limit.reason.starts_with("viscous"), "{}", limit.reason);
    assert!((limit.dt - 0.125 * h * h * 1000.0 / 1000.0).abs() <= 1e-9 * limit.dt, "dt = {:e}", limit.dt);
}

#[test]
fn a_negative_viscosity_is_refused_with_its_location() {
    let text = shear_text("viscosity = -1e-3", false);
    let err = fissure::scenario::load_str(&text, std::path::Path::new("bad.toml")).err().expect("refused");
    let loc = err.locations()[0].clone().expect("located");
    assert_eq!(loc.key, "material[0].viscosity", "{err}");
    assert!(err.to_string().contains("viscosity must be ≥ 0"), "{err}");
}

/// A fluid layer L long and 8 particles deep on a floor (periodic along x, free surface on top) with
/// `body_keys` on the fluid body; returns the scene with u_x = G y set.
fn couette_layer(body_keys: &str, grad: f64) -> fissure::scene::Scene {
    let depth = 8.0 * DX;
    let text = oil_text("viscosity = 1.0", depth, body_keys, Some(r#"["-x", "+x", "+y"]"#));
    let mut s = scene(&text);
    let radius = s.world.neighbourhoods[0].grid.config().radius;
    let domain = Aabb::new(Vec3::new(0.0, -4.0 * DX, -1.0), Vec3::new(L, 2.0 * depth, 1.0));
    let config = GridConfig { radius, dim: 2, domain: Some(domain), periodic: [true, false, false] };
    s.world.neighbourhoods[0].grid = NeighborGrid::new(config).unwrap();
    let p = &mut s.world.bodies[0].particles;
    for (v, x) in p.velocity.iter_mut().zip(&p.position) {
        *v = Vec3::new(grad * x.y, 0.0, 0.0);
    }
    s
}

/// Σ m a_x over the fluid after the first force evaluation.
fn total_force_x(s: &mut fissure::scene::Scene) -> f64 {
    s.init().unwrap();
    let p = &s.world.bodies[0].particles;
    p.mass.iter().zip(&p.acceleration).map(|(m, a)| m * a.x).sum()
}

#[test]
fn wall_function_traction_is_the_wall_shear_stress_times_the_area() {
    // Couette profile u = G y over the floor, ν = 1e-3 m²/s, G = 1 /s: y⁺ ≤ 0.2 at every particle the wall
    // kernel reaches, so the law of the wall is the laminar τ_w = μ G for each of them, and the traction the
    // layer feels from the floor is −μ G L per unit depth. The difference with a free-slip floor isolates it
    // (the fluid pairs' terms cancel in the sum). Measured: −0.10105 N/m (+1.05 %), the quadrature of the
    // surface kernel ∫W dS over the near-wall layers.
    let grad = 1.0;
    let exact = -(grad * L);
    let with = total_force_x(&mut couette_layer("wall_function = true", grad));
    let without = total_force_x(&mut couette_layer("", grad));
    let traction = with - without;
    assert!(
        (traction - exact).abs() <= 0.03 * exact.abs(),
        "wall traction {traction:.5} N/m against −μ G L = {exact:.5} N/m"
    );
}

#[test]
fn wall_function_needs_a_viscosity_and_excludes_no_slip() {
    let text = shear_text("", true).replace("no_slip = true", "wall_function = true");
    let err = fissure::scenario::load_str(&text, std::path::Path::new("bad.toml")).err().expect("refused");
    let loc = err.locations()[0].clone().expect("located");
    assert_eq!(loc.key, "body[0].wall_function", "{err}");
    assert!(err.to_string().contains("needs the fluid's viscosity"), "{err}");
    let text = shear_text("viscosity = 1e-3", true).replace("no_slip = true", "no_slip = true\nwall_function = true");
    let err = fissure::scenario::load_str(&text, std::path::Path::new("bad.toml")).err().expect("refused");
    assert!(err.to_string().contains("exclude each other"), "{err}");
}
