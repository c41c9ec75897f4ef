//! The `quality` presets: a scene with `quality = "..."` is exactly the scene with the preset's spacing factor
//! and knobs written out by hand, and a key the scenario sets itself wins over the preset.

mod common;

use fissure::scenario::presets::{preset, Preset};
use sph_core::schedule::TimeStepPolicy;

const FLUID: &str = r#"
[simulation]
name = "preset_fluid"
dimension = 2
end_time = 0.01
output_interval = 0.01
gravity = [0.0, -9.81]
QUALITY
[[material]]
name = "water"
density = 1000.0
sound_speed = 20.0
FLUID_KNOBS
[[body]]
name = "water"
kind = "fluid"
material = "water"
spacing = SPACING
shape = { type = "box", min = [0.0, 0.0], max = [0.1, 0.2] }
hydrostatic = true
[[body]]
name = "tank"
kind = "wall"
spacing = SPACING
shape = { type = "container", min = [0.0, 0.0], max = [0.4, 0.3], open = ["+y"] }
"#;

const SHELL: &str = r#"
[simulation]
name = "preset_shell"
end_time = 1e-3
output_interval = 1e-3
QUALITY
[[material]]
name = "steel"
density = 7800.0
young = 200e9
poisson = 0.3
[[body]]
name = "plate"
kind = "shell"
material = "steel"
spacing = SPACING
shape = { type = "rectangle", corner = [0.0, 0.0, 0.0], edges = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]] }
[body.shell]
thickness = 0.01
SHELL_KNOBS
[[body.boundary]]
region = { min = [-0.01, -0.01, -1.0], max = [0.01, 1.01, 1.0] }
fix = ["clamped"]
[[load]]
name = "pressure"
body = "plate"
kind = "pressure"
pressure = -1.0e5
"#;

fn courant(text: &str) -> f64 {
    match common::scene(text).schedule.policy() {
        TimeStepPolicy::Adaptive { courant, .. } => courant,
        p => panic!("not adaptive: {p:?}"),
    }
}

/// The scenario text with the preset applied by the loader (`quality`), and written out by hand.
fn both(template: &str, name: &str, p: &Preset, spacing: f64) -> (String, String) {
    let fill = |t: &str, quality: &str, knobs_fluid: &str, knobs_shell: &str, dx: f64| {
        t.replace("QUALITY", quality)
            .replace("FLUID_KNOBS", knobs_fluid)
            .replace("SHELL_KNOBS", knobs_shell)
            .replace("SPACING", &format!("{dx:?}"))
    };
    let with_preset = fill(template, &format!("quality = \"{name}\""), "", "", spacing);
    let fluid_scene = template.contains("kind = \"fluid\"");
    let shell_scene = template.contains("kind = \"shell\"");
    let mut sim = String::new();
    if let Some(c) = p.courant(fluid_scene, shell_scene) {
        sim += &format!("courant = {c:?}\n");
    }
    if let (true, Some(k)) = (fluid_scene, &p.fluid.kernel) {
        sim += &format!("kernel = \"{k}\"\n");
    }
    let mut fk = String::new();
    if let Some(d) = p.fluid.density_diffusion {
        fk += &format!("density_diffusion = {d:?}\n");
    }
    if let Some(g) = p.fluid.gradient_correction {
        fk += &format!("gradient_correction = {g}\n");
    }
    let mut sk = String::new();
    if let Some(s) = p.shell.stress_points {
        sk += &format!("stress_points = {s}\n");
    }
    if let Some(r) = p.shell.smoothing_ratio {
        sk += &format!("smoothing_ratio = {r:?}\n");
    }
    let by_hand = fill(template, &sim, &fk, &sk, spacing * p.spacing_factor);
    (with_preset, by_hand)
}

fn final_state(text: &str) -> Vec<u64> {
    let dir = tempfile::tempdir().unwrap();
    let mut s = common::scene(text);
    common::run(&mut s, dir.path(), "out", Some(1));
    let mut bits = vec![s.world.step];
    for b in &s.world.bodies {
        bits.extend(b.particles.position.iter().flat_map(|p| [p.x.to_bits(), p.y.to_bits(), p.z.to_bits()]));
    }
    bits
}

#[test]
fn a_preset_is_its_knobs_written_by_hand() {
    for name in ["draft", "standard", "fine"] {
        let p = preset(name).unwrap();
        for (template, dx) in [(FLUID, 0.02), (SHELL, 0.2)] {
            let (with_preset, by_hand) = both(template, name, p, dx);
            let (a, b) = (final_state(&with_preset), final_state(&by_hand));
            assert!(a.len() > 1);
            assert!(a == b, "`quality = \"{name}\"` differs from its knobs written out:\n{by_hand}");
        }
    }
}

#[test]
fn explicit_keys_win_over_the_preset() {
    let text = FLUID
        .replace("QUALITY", "quality = \"draft\"\ncourant = 0.15")
        .replace("FLUID_KNOBS", "")
        .replace("SPACING", "0.02");
    assert_eq!(courant(&text), 0.15);
    // the spacing factor still applies: draft doubles the spacing, so fewer particles
    let draft = common::scene(&text).world.particle_count();
    let plain = common::scene(&FLUID.replace("QUALITY", "").replace("FLUID_KNOBS", "").replace("SPACING", "0.02"))
        .world
        .particle_count();
    let factor = preset("draft").unwrap().spacing_factor;
    assert!(draft < plain, "{draft} vs {plain} particles with spacing × {factor}");
}

#[test]
fn no_quality_key_means_the_built_in_defaults() {
    let text = FLUID.replace("QUALITY", "").replace("FLUID_KNOBS", "").replace("SPACING", "0.02");
    assert_eq!(courant(&text), 0.2);
    assert!(common::scene(&text).settings.preset().is_none());
}

#[test]
fn a_preset_picks_the_plasticity_model_only_where_the_material_does_not() {
    // the 16 MPa plate (a/10) with the material's model line `model` and `quality`: the law's history width
    // after a step tells the model (Ilyushin 7 columns, layered 4 per point)
    let width = |quality: &str, model: &str| {
        let text = std::fs::read_to_string(common::repo_path("scenarios/shell_plate_16MPa.toml"))
            .unwrap()
            .replace("model = \"ilyushin\"\n", model)
            .replace("spacing = 0.05", "spacing = 0.1")
            .replace("index = 220", "index = 0")
            .replace("[simulation]\n", &format!("[simulation]\n{quality}"));
        let mut s = common::scene(&text);
        s.init().unwrap();
        s.step().unwrap();
        s.world.bodies[0].get::<sph_shell::ShellData>().unwrap().history.width()
    };
    let expected = |name: &str| {
        let p = preset(name).unwrap();
        match p.plastic.model.as_deref() {
            Some("layered") => 4 * p.plastic.points.unwrap_or(5),
            _ => 7,
        }
    };
    for name in ["draft", "standard", "fine"] {
        let q = format!("quality = \"{name}\"\n");
        assert_eq!(width(&q, ""), expected(name), "{name}, no model in the material");
        // the material's own model wins
        assert_eq!(width(&q, "model = \"ilyushin\"\n"), 7, "{name}, ilyushin given");
        assert_eq!(width(&q, "model = \"layered\"\npoints = 3\n"), 12, "{name}, layered 3 given");
    }
    assert_eq!(width("", ""), 7, "no preset: Ilyushin by default");
}
