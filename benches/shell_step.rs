//! One shell step (stress-point strains and resultants, gather of forces and torques, rotation update,
//! supports) of a clamped steel plate under pressure, at several particle counts, on 1 and 2 threads.
//! Throughput is shell particles per second, i.e. particle-steps per second.
//! `FISSURE_BENCH_SIZES=10000,100000,1000000` picks the approximate particle counts (default 10⁴, 10⁵ and 10⁶; a few minutes at 10⁶).

#[path = "common/mod.rs"]
mod common;

use criterion::{criterion_group, criterion_main, Criterion};

/// A clamped 1 m plate of about `n` particles under a uniform pressure, with viscosity on.
fn scenario(n: usize) -> String {
    let side = (n as f64).sqrt().round() - 1.0;
    let dx = 1.0 / side;
    format!(
        r#"
[simulation]
end_time = 1.0
output_interval = 1.0
max_particles = 5000000

[[material]]
name = "steel"
density = 7800.0
young = 200e9
poisson = 0.3

[[body]]
name = "plate"
kind = "shell"
material = "steel"
spacing = {dx}
shape = {{ type = "rectangle", corner = [0.0, 0.0, 0.0], edges = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]] }}
[body.shell]
thickness = 0.01
[[body.boundary]]
region = {{ min = [-0.001, -0.001, -1.0], max = [0.001, 1.001, 1.0] }}
fix = ["clamped"]
[[body.boundary]]
region = {{ min = [0.999, -0.001, -1.0], max = [1.001, 1.001, 1.0] }}
fix = ["clamped"]

[[load]]
body = "plate"
kind = "pressure"
pressure = 1e5
"#
    )
}

fn bench(c: &mut Criterion) {
    common::step_bench(c, "shell_step", &common::sizes(&[10_000, 100_000, 1_000_000]), scenario);
}

criterion_group!(benches, bench);
criterion_main!(benches);
