//! Coarse, fast versions of the fluid validation cases (fluids.md), plus the fluid's bookkeeping: exact mass
//! conservation with outflow, thread-count independence, and a fluid scene scheduling fluid stages only.
//! The full studies (three resolutions and more) run with `python3 benches/validation/fluids.py`.

mod common;
use common::*;

fn scenario(name: &str, replacements: &[(&str, &str)]) -> String {
    let mut text = std::fs::read_to_string(repo_path(&format!("scenarios/{name}.toml"))).unwrap();
    for (from, to) in replacements {
        assert!(text.contains(from), "`{from}` not in {name}.toml");
        text = text.replace(from, to);
    }
    text
}

/// Time at which `p − p_b` first reaches half of `amp`, linearly interpolated.
fn arrival(rows: &[Vec<f64>], background: f64, amp: f64) -> f64 {
    let k = rows.iter().position(|r| r[1] - background > 0.5 * amp).expect("the pulse arrives");
    let (a, b) = (&rows[k - 1], &rows[k]);
    a[0] + (0.5 * amp - (a[1] - background)) / (b[1] - a[1]) * (b[0] - a[0])
}

#[test]
fn acoustic_pulse_travels_at_the_speed_of_sound() {
    let dir = tempfile::tempdir().unwrap();
    let mut s = scene(&scenario("acoustic_pulse_2d", &[("spacing = 0.005", "spacing = 0.01")]));
    run(&mut s, dir.path(), "pulse", None);
    let path = dir.path().join("pulse.h5");
    let amp = 1000.0 * 1482.0 * 0.1 / 2.0;
    let t1 = arrival(&read_series(&path, "p_near"), 1e5, amp);
    let t2 = arrival(&read_series(&path, "p_far"), 1e5, amp);
    let c = 0.4 / (t2 - t1);
    // fluids.md / issue: the pulse travels at c0 within 1 %
    assert!((c - 1482.0).abs() / 1482.0 < 0.01, "pulse speed {c:.1} m/s against 1482 m/s");
}

#[test]
fn hydrostatic_column_pressure_within_one_percent() {
    let dir = tempfile::tempdir().unwrap();
    let text = scenario("hydrostatic_2d", &[("spacing = 0.025", "spacing = 0.05"), ("end_time = 2.0", "end_time = 1.0")]);
    let mut s = scene(&text);
    run(&mut s, dir.path(), "column", None);
    let rows = read_series(&dir.path().join("column.h5"), "pressure_line");
    let last = rows.last().unwrap();
    let scale = 1000.0 * 9.81 * 1.0;
    let worst = (0..10)
        .map(|k| {
            let z = 0.05 + 0.1 * k as f64;
            (last[1 + k] - 1000.0 * 9.81 * (1.0 - z)).abs() / scale
        })
        .fold(0.0, f64::max);
    assert!(worst <= 0.01, "pressure error {:.2} % of rho0 g H", worst * 100.0);
}

#[test]
fn fluid_scene_schedules_fluid_stages_only_and_conserves_mass_with_outflow() {
    let text = r#"
[simulation]
dimension = 2
end_time = 0.3
output_interval = 0.1
series_interval = 0.01
gravity = [0.0, -9.81]

[[material]]
name = "water"
density = 1000.0
sound_speed = 20.0

[[body]]
name = "water"
kind = "fluid"
material = "water"
spacing = 0.01
shape = { type = "box", min = [0.0, 0.2], max = [0.1, 0.3] }
domain = { min = [-1.0, 0.0], max = [1.0, 1.0] }
"#;
    let dir = tempfile::tempdir().unwrap();
    let mut s = scene(text);
    assert_eq!(s.schedule.stage_names(), vec!["gravity", "fluid:water"]);
    assert!(s.world.bodies.iter().all(|b| b.kind == sph_core::world::BodyKind::Fluid));
    let m0 = s.world.bodies[0].particles.total_mass();
    run(&mut s, dir.path(), "drop", None);
    // free fall from 0.2 m takes 0.2 s: everything has left through the floor of the domain by 0.3 s
    let mass = read_series(&dir.path().join("drop.h5"), "mass");
    let mon = read_series(&dir.path().join("drop.h5"), "monitors");
    assert_eq!(mon.last().unwrap()[2], 100.0, "all 100 particles counted out");
    for (m, o) in mass.iter().zip(&mon) {
        assert!((m[1] + o[1] - m0).abs() <= 1e-12 * m0, "t = {}: {} + {} != {m0}", m[0], m[1], o[1]);
    }
}

#[test]
fn dam_break_is_thread_count_independent() {
    let text = scenario(
        "dam_break_mm_2d",
        &[("spacing = 0.0014288 ", "spacing = 0.0028576 "), ("spacing = 0.0014288\n", "spacing = 0.0028576\n"), ("end_time = 0.5 ", "end_time = 0.02 ")],
    );
    let dir = tempfile::tempdir().unwrap();
    let mut out = Vec::new();
    for threads in [1, 2] {
        let mut s = scene(&text);
        run(&mut s, dir.path(), &format!("t{threads}"), Some(threads));
        let p: Vec<u64> = s.world.bodies[0].particles.position.iter().flat_map(|v| [v.x.to_bits(), v.y.to_bits()]).collect();
        out.push(p);
    }
    assert!(out[0] == out[1], "positions differ between 1 and 2 threads");
}
