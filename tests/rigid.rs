//! Rigid bodies through the whole pipeline (`scenarios/rigid_bodies.toml`): the exact parabola of a free
//! sphere, the tumbling box's energy and angular momentum, held components, the output fields and monitors,
//! and results independent of the thread count. The integrator's own tests are in `sph_core::rigid`.

mod common;

use sph_core::rigid::RigidData;
use sph_core::Vec3;

fn example() -> String {
    std::fs::read_to_string(common::repo_path("scenarios/rigid_bodies.toml")).unwrap()
}

#[test]
fn rigid_bodies_fly_spin_and_hold_through_the_pipeline() {
    let dir = tempfile::tempdir().unwrap();
    let mut s = common::scene(&example());
    assert_eq!(s.schedule.stage_names(), ["rigid:ball", "rigid:brick", "rigid:spinner", "gravity", "fixed_components"]);
    let ball = &s.world.bodies[0];
    let r = 0.05f64;
    let m = 7800.0 * 4.0 / 3.0 * std::f64::consts::PI * r.powi(3);
    assert!((ball.particles.mass[0] - m).abs() < 1e-12 * m, "mass = density × volume");
    let summary = common::run(&mut s, dir.path(), "rigid", Some(2));
    let t = s.world.time;
    assert!((t - 4.0).abs() < 1e-9);
    // the sphere: the exact parabola (velocity Verlet is exact under constant gravity)
    let g = Vec3::new(0.0, 0.0, -9.81);
    let (x0, v0) = (Vec3::new(0.0, 0.0, 1.0), Vec3::new(2.0, 0.0, 3.0));
    let p = &s.world.bodies[0].particles;
    let err = (p.position[0] - (x0 + v0 * t + g * (0.5 * t * t))).norm();
    assert!(err < 1e-9, "the sphere is {err:e} m off its parabola");
    // the spinner: x, y, rx, ry held
    let spinner = &s.world.bodies[2];
    let w = spinner.get::<RigidData>().unwrap().angular_velocity();
    assert!(w.x.abs() < 1e-12 && w.y.abs() < 1e-12 && (w.z - 10.0).abs() < 1e-9, "{w}");
    assert_eq!((spinner.particles.position[0].x, spinner.particles.position[0].y), (2.0, 0.0));
    // the brick: its monitors keep kinetic energy and angular momentum (no torque, gravity through the
    // centre); the series start at t = 0
    let mon = common::read_series(&dir.path().join("rigid.h5"), "monitors");
    let names: Vec<String> = s.monitors().into_iter().map(|(n, _)| n).collect();
    let col = |n: &str| 1 + names.iter().position(|k| k == n).unwrap_or_else(|| panic!("no monitor {n}: {names:?}"));
    let (rot, ly) = (col("brick.rotational_energy"), col("brick.angular_momentum_y"));
    let (e0, l0) = (mon[0][rot], mon[0][ly]);
    let worst_e = mon.iter().map(|r| (r[rot] - e0).abs() / e0).fold(0.0, f64::max);
    let worst_l = mon.iter().map(|r| (r[ly] - l0).abs() / l0).fold(0.0, f64::max);
    eprintln!("brick: max |ΔT|/T = {worst_e:.3e}, |ΔL_y|/L = {worst_l:.3e}, {} steps", summary.steps);
    assert!(worst_e < 1e-4 && worst_l < 1e-14, "{worst_e:e} {worst_l:e}");
    // the momentum monitor is m v
    let pz = col("ball.momentum_z");
    assert!((mon.last().unwrap()[pz] - m * (v0.z + g.z * t)).abs() < 1e-9 * m * 40.0);
    // the frames hold the pose and the angular velocity
    let file = hdf5::File::open(dir.path().join("rigid.h5")).unwrap();
    let last = file.group("frames").unwrap().member_names().unwrap().into_iter().max().unwrap();
    for field in ["position", "velocity", "angular_velocity", "angular_momentum", "rotation"] {
        let ds = file.dataset(&format!("frames/{last}/brick/{field}")).unwrap();
        assert_eq!(ds.shape(), [1, 3], "{field}");
    }
    // the balance closes (translation in the particles, rotation in the stages' share)
    let energy = common::read_series(&dir.path().join("rigid.h5"), "energy");
    let error = energy.iter().map(|r| r[5].abs()).fold(0.0, f64::max);
    assert!(error < 1e-6, "energy balance error {error:e}");
}

#[test]
fn a_rigid_scene_gives_the_same_bits_on_one_and_on_two_threads() {
    let dir = tempfile::tempdir().unwrap();
    let text = example().replace("end_time = 4.0", "end_time = 1.0");
    let mut results = Vec::new();
    for threads in [1, 2] {
        let mut s = common::scene(&text);
        common::run(&mut s, dir.path(), &format!("t{threads}"), Some(threads));
        let mut bits = Vec::new();
        for b in &s.world.bodies {
            let d = b.get::<RigidData>().unwrap();
            let v = [b.particles.position[0], b.particles.velocity[0], d.angular_momentum, d.orientation.coords.xyz()];
            bits.extend(v.iter().flat_map(|x| x.iter().map(|c| c.to_bits())));
        }
        let mon = common::read_series(&dir.path().join(format!("t{threads}.h5")), "monitors");
        bits.extend(mon.iter().flatten().map(|x| x.to_bits()));
        results.push(bits);
    }
    assert!(results[0] == results[1], "rigid bodies differ between 1 and 2 threads");
}
