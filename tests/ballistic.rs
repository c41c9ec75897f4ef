//! The foundation's physics check: free flight under gravity follows the exact parabola, and the energy
//! series of a bouncing run balances (kinetic + dissipated − work of gravity stays constant).

mod common;
use common::*;
use sph_core::Vec3;

const THROW: &str = r#"
[simulation]
end_time = 0.6
output_interval = 0.05
series_interval = 0.01
max_dt = 2e-3
gravity = [0.0, 0.0, -9.81]

[[material]]
name = "m"
density = 1000.0

[[body]]
name = "shot"
kind = "particles"
material = "m"
spacing = 0.1
shape = { type = "box", min = [0.0, 0.0, 2.0], max = [0.3, 0.2, 2.2] }
velocity = [1.5, -0.5, 4.0]

[[probe]]
name = "p0"
body = "shot"
kind = "particle"
index = 0
quantity = "position"
"#;

#[test]
fn free_flight_is_the_exact_parabola() {
    let mut s = scene(THROW);
    let x0 = s.world.bodies[0].particles.position.clone();
    let v0 = Vec3::new(1.5, -0.5, 4.0);
    let g = Vec3::new(0.0, 0.0, -9.81);
    let mut worst: f64 = 0.0;
    while s.time() < 0.6 - 1e-12 {
        s.step().unwrap();
        let t = s.time();
        for (i, x) in s.world.bodies[0].particles.position.iter().enumerate() {
            let exact = x0[i] + v0 * t + g * (0.5 * t * t);
            worst = worst.max((x - exact).norm());
        }
        let v = s.world.bodies[0].particles.velocity[3];
        assert!((v - (v0 + g * t)).norm() < 1e-12, "velocity at t={t}");
    }
    // velocity Verlet integrates constant accelerations exactly: only round-off remains
    assert!(worst < 1e-12, "largest deviation from the parabola {worst:e} m");
}

#[test]
fn probe_series_in_the_output_is_the_parabola_and_energy_balances() {
    let dir = tempfile::tempdir().unwrap();
    let mut s = scene(THROW);
    let x0 = s.world.bodies[0].particles.position[0];
    let summary = run(&mut s, dir.path(), "throw", None);
    assert_eq!(summary.steps, 300);
    let rows = read_series(&dir.path().join("throw.h5"), "p0");
    assert_eq!(rows.len(), 61);
    for r in &rows {
        let t = r[0];
        let exact = x0 + Vec3::new(1.5, -0.5, 4.0) * t + Vec3::new(0.0, 0.0, -9.81) * (0.5 * t * t);
        assert!((Vec3::new(r[1], r[2], r[3]) - exact).norm() < 1e-12, "t = {t}");
    }
    let energy = read_series(&dir.path().join("throw.h5"), "energy");
    let ke0 = energy[0][1];
    for r in &energy {
        // kinetic − work of gravity is conserved to round-off in free flight
        assert!((r[1] - r[4] - ke0).abs() < 1e-10 * ke0, "t = {}: {r:?}", r[0]);
        assert!(r[5].abs() < 1e-10 * ke0);
    }
}

fn bouncing(restitution: f64, dt: f64) -> String {
    format!(
        r#"
[simulation]
end_time = 2.0
output_interval = 0.1
dt = {dt}
gravity = [0.0, 0.0, -9.81]

[[material]]
name = "m"
density = 500.0

[[body]]
name = "balls"
kind = "particles"
material = "m"
spacing = 0.05
shape = {{ type = "box", min = [0.0, 0.0, 0.3], max = [0.2, 0.2, 1.0] }}
velocity = [0.3, 0.0, -1.0]

[[plane]]
name = "floor"
point = [0.0, 0.0, 0.0]
normal = [0.0, 0.0, 1.0]
restitution = {restitution}
"#
    )
}

#[test]
fn bouncing_balances_energy_and_never_crosses_the_floor() {
    for e in [1.0, 0.6] {
        let dir = tempfile::tempdir().unwrap();
        let mut s = scene(&bouncing(e, 1e-3));
        let summary = run(&mut s, dir.path(), "bounce", None);
        let energy = read_series(&dir.path().join("bounce.h5"), "energy");
        let scale = energy.iter().map(|r| r[1] + r[3] + r[4].abs()).fold(0.0, f64::max);
        let worst = energy.iter().map(|r| r[5].abs()).fold(0.0, f64::max) / scale;
        assert!(worst < 1e-3, "restitution {e}: balance error {worst:e} of the energy scale");
        if e < 1.0 {
            assert!(energy.last().unwrap()[3] > 0.1 * scale, "inelastic bounces dissipate energy");
        }
        assert!(s.world.bodies[0].particles.position.iter().all(|p| p.z >= 0.0));
        assert!(summary.balance_error_rel.abs() < 1e-3);
    }
}

#[test]
fn bounce_energy_error_shrinks_with_the_step() {
    let err = |dt: f64| {
        let mut s = scene(&bouncing(0.6, dt));
        let mut worst: f64 = 0.0;
        s.init().unwrap();
        let b0 = s.energies().balance();
        while s.time() < 2.0 - 1e-12 {
            s.step().unwrap();
            worst = worst.max((s.energies().balance() - b0).abs());
        }
        worst
    };
    let (coarse, fine) = (err(2e-3), err(5e-4));
    assert!(fine < 0.5 * coarse, "energy error does not converge: {coarse:e} at 2e-3 s, {fine:e} at 5e-4 s");
}
