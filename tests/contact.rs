//! Pin-ball contact between a shell and a rigid body through the whole pipeline
//! (`scenarios/sphere_on_plate.toml`): a sphere dropped at 2 m/s on a clamped elastic plate bounces with no
//! ball of the plate inside it (Lagrange) or within the penalty's bound; on a free plate the momentum passes
//! exactly; the energy balance closes; the results do not depend on the thread count. The contact's own
//! tests (impacts with closed-form outcomes) are in `sph_core::contact`.

mod common;

use sph_core::Vec3;

fn example() -> String {
    std::fs::read_to_string(common::repo_path("scenarios/sphere_on_plate.toml")).unwrap()
}

/// The scenario with `method`, optionally without the plate's supports.
fn variant(method: &str, clamped: bool) -> String {
    let mut text = example().replace("method = \"lagrange\"", &format!("method = \"{method}\""));
    if !clamped {
        let start = text.find("[[body.boundary]]").unwrap();
        let end = text.find("[[body]]\nname = \"ball\"").unwrap();
        text.replace_range(start..end, "");
    }
    text
}

struct Outcome {
    /// Columns of the monitors series, and the rows.
    names: Vec<String>,
    rows: Vec<Vec<f64>>,
    energy: Vec<Vec<f64>>,
    momentum: Vec3,
    ball_velocity: Vec3,
}

impl Outcome {
    fn col(&self, n: &str) -> Vec<f64> {
        let k = 1 + self.names.iter().position(|x| x == n).unwrap_or_else(|| panic!("no monitor {n}"));
        self.rows.iter().map(|r| r[k]).collect()
    }
}

fn run(text: &str, threads: Option<usize>) -> Outcome {
    let dir = tempfile::tempdir().unwrap();
    let mut s = common::scene(text);
    common::run(&mut s, dir.path(), "c", threads);
    let path = dir.path().join("c.h5");
    let momentum = s.world.momentum();
    Outcome {
        names: s.monitors().into_iter().map(|(n, _)| n).collect(),
        rows: common::read_series(&path, "monitors"),
        energy: common::read_series(&path, "energy"),
        momentum,
        ball_velocity: s.world.bodies[1].particles.velocity[0],
    }
}

/// Largest |balance error| over the run, relative to the initial kinetic energy (0.1 J).
fn balance(o: &Outcome) -> f64 {
    o.energy.iter().map(|r| r[5].abs()).fold(0.0, f64::max) / 0.1
}

#[test]
fn lagrange_contact_stops_the_sphere_at_the_plate_and_it_bounces() {
    let o = run(&variant("lagrange", true), None);
    let pen = o.col("contact:impact:max_penetration").into_iter().fold(0.0, f64::max);
    let active = o.col("contact:impact:active").into_iter().fold(0.0, f64::max);
    let e = balance(&o);
    eprintln!(
        "lagrange: penetration {pen:.3e} m, up to {active} balls, rebound {:.4} m/s, balance {e:.2e}",
        o.ball_velocity.z
    );
    assert!(active >= 1.0, "the sphere reaches the plate");
    // non-penetration after every step, to the solver's tolerance (1e-9 of the 5 mm radius)
    assert!(pen <= 1e-9 * 0.005, "penetration {pen:e}");
    // the elastic plate throws the sphere back up (an inelastic contact on a stiff plate)
    assert!(o.ball_velocity.z > 0.2 && o.ball_velocity.z < 2.0, "{:?}", o.ball_velocity);
    assert!(e < 1e-3, "energy balance error {e:e} of the impact energy");
}

#[test]
fn penalty_contact_penetrates_less_than_its_bound_and_balances() {
    let o = run(&variant("penalty", true), None);
    let pen = o.col("contact:impact:max_penetration").into_iter().fold(0.0, f64::max);
    // no spring can hold more than the sphere's kinetic energy: ½ k δ² ≤ ½ M v², δ ≤ v √(M/k), k = E h
    let (m, k): (f64, f64) = (0.05, 200e9 * 0.002);
    let bound = 2.0 * (m / k).sqrt();
    let e = balance(&o);
    eprintln!(
        "penalty: penetration {pen:.3e} m (bound {bound:.3e}), rebound {:.4} m/s, balance {e:.2e}",
        o.ball_velocity.z
    );
    assert!(pen > 0.0 && pen <= bound, "penetration {pen:e} against the bound {bound:e}");
    assert!(o.ball_velocity.z > 0.2 && o.ball_velocity.z < 2.0, "{:?}", o.ball_velocity);
    assert!(e < 1e-3, "energy balance error {e:e}");
}

#[test]
fn on_a_free_plate_momentum_passes_exactly() {
    for method in ["lagrange", "penalty"] {
        let o = run(&variant(method, false), None);
        let p0 = 0.05 * 2.0;
        let err = (o.momentum - Vec3::new(0.0, 0.0, -p0)).norm() / p0;
        let plate = o.momentum.z - 0.05 * o.ball_velocity.z;
        eprintln!("{method}, free plate: |Δp|/p = {err:.2e}, plate momentum {plate:.4e} kg m/s");
        assert!(err < 1e-12, "{method}: momentum error {err:e}");
        assert!(plate < -0.5 * p0, "{method}: the plate took the sphere's momentum ({plate:e})");
        assert!(balance(&o) < 1e-3, "{method}: balance {:e}", balance(&o));
    }
}

#[test]
fn contact_results_do_not_depend_on_the_thread_count() {
    for method in ["lagrange", "penalty"] {
        let text = variant(method, true).replace("end_time = 0.002", "end_time = 0.0006");
        let [a, b] = [Some(1), Some(2)].map(|t| run(&text, t));
        let bits = |o: &Outcome| o.rows.iter().flatten().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert!(bits(&a) == bits(&b), "{method}: monitors differ between 1 and 2 threads");
        assert_eq!(a.ball_velocity, b.ball_velocity);
    }
}

/// `scenarios/shell_perforation.toml` coarsened to a 20 mm spacing (2601 particles, balls of 10 mm) over
/// 0.15 ms, with the sphere at `speed`.
fn coarse_perforation(speed: f64) -> String {
    let text = std::fs::read_to_string(common::repo_path("scenarios/shell_perforation.toml")).unwrap();
    let subs = [
        ("spacing = 0.01", "spacing = 0.02".to_string()),
        ("position = [0.0, 0.0, 0.0151]", "position = [0.0, 0.0, 0.0201]".to_string()),
        ("end_time = 0.0004", "end_time = 0.00015".to_string()),
        ("velocity = [0.0, 0.0, -300.0]", format!("velocity = [0.0, 0.0, {}]", -speed)),
    ];
    subs.iter().fold(text, |t, (a, b)| {
        assert!(t.contains(a), "`{a}` not in the scenario");
        t.replace(a, b)
    })
}

/// The coarse version of `benches/validation/perforation.py`: the sphere perforates the plate (it ends below
/// it, out of contact, the plate in two or more fragments), keeps most of its speed (the plate absorbs a few
/// kJ of the 90 kJ: 292 m/s remain at 3.3–10 mm), and the balance closes within 2 % of the plastic plus
/// fracture work (the measure the validation reports; 0.7 % here).
#[test]
fn a_sphere_at_300_m_s_perforates_the_coarse_plate_and_the_balance_closes() {
    let o = run(&coarse_perforation(300.0), None);
    let v = o.ball_velocity.z;
    let frag = *o.col("shell:plate:fragments").last().unwrap();
    let active = *o.col("contact:impact:active").last().unwrap();
    let work = o.col("shell:plate:plastic_work").last().unwrap() + o.col("shell:plate:fracture_energy").last().unwrap();
    let err = o.energy.last().unwrap()[5].abs() / work;
    eprintln!("coarse perforation: residual {v:.2} m/s, fragments {frag}, plastic + fracture {work:.4e} J, balance {err:.2e} of it");
    assert!(frag >= 2.0 && active == 0.0, "perforated: {frag} fragments, {active} balls in contact");
    assert!(-v > 270.0 && -v < 300.0, "residual velocity {v}");
    assert!(work > 1e3 && work < 0.5 * 0.5 * 2.0 * 300.0f64.powi(2), "plastic + fracture work {work:e}");
    assert!(err < 0.02, "balance error {err:e} of the plastic and fracture work");
}

/// An extreme: the sphere at 1000 m/s (1 MJ) runs stably (the contact's step limit and the Lagrange
/// correction keep every ball out of the sphere) and perforates.
#[test]
fn a_sphere_at_1000_m_s_perforates_stably() {
    let o = run(&coarse_perforation(1000.0), None);
    let pen = o.col("contact:impact:max_penetration").into_iter().fold(0.0, f64::max);
    let total = 0.5 * 2.0 * 1000.0f64.powi(2);
    let err = o.energy.last().unwrap()[5].abs() / total;
    eprintln!(
        "1000 m/s: residual {:.1} m/s, penetration {pen:.2e} m, balance {err:.2e} of the impact energy",
        o.ball_velocity.z
    );
    assert!(o.ball_velocity.z < -900.0 && pen <= 1e-9 * 0.01, "{:?} {pen:e}", o.ball_velocity);
    assert!(err < 2e-3, "balance {err:e}");
}

/// A sphere at 20 m/s hits a free steel block (a total-Lagrangian solid, 0.1 m cube at 10 mm): momentum passes
/// exactly, no ball of the block enters the sphere, and the balance closes.
#[test]
fn a_sphere_hits_a_free_solid_block() {
    let text = r#"
[simulation]
end_time = 1e-3
output_interval = 1e-3
series_interval = 1e-5

[[material]]
name = "steel"
density = 7800.0
young = 200e9
poisson = 0.3

[[body]]
name = "block"
kind = "solid"
material = "steel"
spacing = 0.01
shape = { type = "box", min = [-0.05, -0.05, -0.1], max = [0.05, 0.05, 0.0] }

[[body]]
name = "ball"
kind = "rigid"
mass = 0.5
shape = { type = "sphere", radius = 0.01 }
position = [0.0, 0.0, 0.0101]
velocity = [0.0, 0.0, -20.0]

[[contact]]
name = "impact"
bodies = ["block", "ball"]
"#;
    // the block's top particles sit at z = −5 mm with balls of 5 mm: the sphere starts 0.1 mm above them
    let o = run(text, None);
    let p0 = 0.5 * 20.0;
    let err = (o.momentum - Vec3::new(0.0, 0.0, -p0)).norm() / p0;
    let pen = o.col("contact:impact:max_penetration").into_iter().fold(0.0, f64::max);
    let bal = o.energy.iter().map(|r| r[5].abs()).fold(0.0, f64::max) / (0.5 * 0.5 * 400.0);
    eprintln!(
        "solid block: |Δp|/p = {err:.2e}, penetration {pen:.2e} m, sphere {:.3} m/s, balance {bal:.2e}",
        o.ball_velocity.z
    );
    assert!(err < 1e-12 && pen <= 1e-9 * 0.005, "{err:e} {pen:e}");
    assert!(o.ball_velocity.z > -20.0 + 1.0, "the block slowed the sphere: {:?}", o.ball_velocity);
    assert!(bal < 1e-2, "balance {bal:e}");
}
