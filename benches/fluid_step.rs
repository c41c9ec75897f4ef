//! One fluid step (continuity, wall extrapolation, momentum, grid rebuild, integration) of a 3-D water
//! block resting in a container, at several particle counts, on 1 and 2 threads. Throughput is particles per
//! second (fluid + walls), i.e. particle-steps per second.
//! `FISSURE_BENCH_SIZES=10000,100000` picks the approximate fluid particle counts (default 10⁴, 10⁵ and 10⁶; a few minutes at 10⁶).

#[path = "common/mod.rs"]
mod common;

use criterion::{criterion_group, criterion_main, Criterion};

/// A cube of water of about `n` particles in a closed container with 3 wall layers.
fn scenario(n: usize) -> String {
    let side = (n as f64).cbrt().round();
    let dx = 1.0 / side;
    format!(
        r#"
[simulation]
end_time = 100.0
output_interval = 100.0
gravity = [0.0, 0.0, -9.81]

[[material]]
name = "water"
density = 1000.0
sound_speed = 40.0

[[body]]
name = "water"
kind = "fluid"
material = "water"
spacing = {dx}
shape = {{ type = "box", min = [0.0, 0.0, 0.0], max = [1.0, 1.0, 1.0] }}
hydrostatic = true

[[body]]
name = "tank"
kind = "wall"
spacing = {dx}
shape = {{ type = "container", min = [0.0, 0.0, 0.0], max = [1.0, 1.0, 1.2], open = ["+z"] }}
"#
    )
}

fn bench(c: &mut Criterion) {
    common::step_bench(c, "fluid_step", &common::sizes(&[10_000, 100_000, 1_000_000]), scenario);
}

criterion_group!(benches, bench);
criterion_main!(benches);
