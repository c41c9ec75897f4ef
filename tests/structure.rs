//! The structure for coupled physics: a scene that holds a fluid and a shell (uncoupled for now) builds and
//! runs, each body evolving exactly as it does alone, and the plan names every stage in its phase.

mod common;
use common::scene;

const SIM: &str = r#"
[simulation]
name = "two_physics"
end_time = 0.01
dt = 3e-6
output_interval = 0.01
gravity = [0.0, 0.0, -9.81]
"#;

const FLUID: &str = r#"
[[material]]
name = "water"
density = 1000.0
sound_speed = 20.0

[[body]]
name = "water"
kind = "fluid"
material = "water"
spacing = 0.02
shape = { type = "box", min = [0.0, 0.0, 0.0], max = [0.1, 0.1, 0.1] }
hydrostatic = true

[[body]]
name = "tank"
kind = "wall"
spacing = 0.02
shape = { type = "container", min = [0.0, 0.0, 0.0], max = [0.2, 0.1, 0.2], open = ["+z"] }
"#;

const SHELL: &str = r#"
[[material]]
name = "steel"
density = 7800.0
young = 200e9
poisson = 0.3

[[body]]
name = "plate"
kind = "shell"
material = "steel"
spacing = 0.05
shape = { type = "rectangle", corner = [1.0, 0.0, 0.5], edges = [[0.5, 0.0, 0.0], [0.0, 0.5, 0.0]] }
[body.shell]
thickness = 0.01
[[body.boundary]]
region = { min = [0.999, -0.001, 0.0], max = [1.001, 0.501, 1.0] }
fix = ["clamped"]

[[load]]
name = "pressure"
body = "plate"
kind = "pressure"
pressure = -1000.0
"#;

fn run(text: &str, steps: usize) -> fissure::scene::Scene {
    let mut s = scene(text);
    s.init().unwrap();
    for _ in 0..steps {
        s.step().unwrap();
    }
    s
}

#[test]
fn a_fluid_and_a_shell_in_one_scene_each_evolve_as_alone() {
    let both = run(&format!("{SIM}{FLUID}{SHELL}"), 100);
    let fluid = run(&format!("{SIM}{FLUID}"), 100);
    let shell = run(&format!("{SIM}{SHELL}"), 100);
    let body = |s: &fissure::scene::Scene, name: &str| {
        let b = &s.world.bodies[s.world.body_id(name).unwrap()];
        (b.particles.position.clone(), b.particles.velocity.clone())
    };
    assert_eq!(body(&both, "water"), body(&fluid, "water"), "the shell changed the fluid");
    assert_eq!(body(&both, "plate"), body(&shell, "plate"), "the fluid changed the shell");
    // the plate moved (the test would pass on a frozen scene otherwise)
    let (x, _) = body(&both, "plate");
    let sag = x.iter().map(|p| 0.5 - p.z).fold(0.0, f64::max);
    assert!(sag > 1e-7, "the plate did not move under its load: sag {sag:e}");
    // one neighbourhood (the fluid and its walls): the shell's reference supports need no grid
    assert_eq!(both.world.neighbourhoods.len(), 1);
    assert_eq!(both.world.neighbourhoods[0].bodies(), [0, 1]);
    let names = both.schedule.stage_names();
    let at = |n: &str| names.iter().position(|s| s.starts_with(n)).unwrap_or_else(|| panic!("no stage {n}: {names:?}"));
    assert!(at("gravity") < at("fluid:") && at("pressure") < at("shell:") && at("shell:") < at("support"), "{names:?}");
}

/// The shell scene of [`SHELL`], under gravity: single rate at a step below the shell's own limit, and
/// sub-cycled under a main step five times longer.
fn shell_scene(dt: f64, subcycle: bool) -> String {
    let sim = SIM.replace("dt = 3e-6", &format!("dt = {dt:e}"));
    let shell = if subcycle { SHELL.replace("[body.shell]", "subcycle = true\n[body.shell]") } else { SHELL.into() };
    format!("{sim}{shell}")
}

fn run_until(text: &str, until: f64) -> fissure::scene::Scene {
    let mut s = scene(text);
    s.init().unwrap();
    while s.time() < until {
        s.step_until(until).unwrap();
    }
    s
}

#[test]
fn a_subcycled_shell_matches_the_single_rate_run_and_keeps_its_energy_balance() {
    // the shell's own limit is 3.8e-6 s: sub-cycling at the default Courant factor 0.2 takes k = 20
    // sub-steps of 7.5e-7 s in each 1.5e-5 s step; the single-rate run takes the same step, the reference a
    // quarter of it
    let reference = run_until(&shell_scene(1.875e-7, false), 2e-3);
    let single = run_until(&shell_scene(7.5e-7, false), 2e-3);
    let sub = run_until(&shell_scene(1.5e-5, true), 2e-3);
    let groups = sub.schedule.groups();
    assert_eq!(groups.len(), 2);
    assert_eq!(groups[1].name, "plate");
    assert!(groups[1].steps >= 5 * groups[0].steps, "{groups:?}");
    // gravity (scene-wide) is the held force; the pressure and the clamp are the shell's own stages
    let x = |s: &fissure::scene::Scene| s.world.bodies[0].particles.position.clone();
    let err =
        |s: &fissure::scene::Scene| x(s).iter().zip(x(&reference)).map(|(a, b)| (a - b).norm()).fold(0.0, f64::max);
    let sag = x(&reference).iter().map(|p| 0.5 - p.z).fold(0.0, f64::max);
    let (e_single, e_sub) = (err(&single), err(&sub));
    assert!(sag > 1e-6, "the plate barely moved ({sag:e} m)");
    assert!(
        e_sub < 2.0 * e_single.max(1e-6 * sag),
        "sub-cycled {e_sub:e} m from the reference (single rate {e_single:e}, sag {sag:e})"
    );
    let e0 = run_until(&shell_scene(1.5e-5, true), 0.0).energies().balance();
    let e = sub.energies();
    let scale = e.kinetic.abs() + e.internal.abs() + e.external_work.abs();
    assert!((e.balance() - e0).abs() < 1e-3 * scale, "balance moved by {:e} of {scale:e}", e.balance() - e0);
    // the same shell under the same main step, single rate, is refused: the step exceeds its limit
    let mut refused = scene(&shell_scene(1.5e-5, false));
    assert!(refused.step_until(2e-3).is_err());
}
