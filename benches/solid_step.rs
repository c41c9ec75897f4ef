//! One solid step (stress-point deformation gradients, Saint Venant–Kirchhoff stresses and the viscosity, the
//! gather of forces, the clamp) of a clamped 3-D steel block loaded at its free end, at several particle
//! counts, on 1 and 2 threads. Throughput is solid particles per second, i.e. particle-steps per second.
//! `FISSURE_BENCH_SIZES=10000,100000` picks the approximate particle counts (default 10⁴ and 10⁵; the stress
//! points' supports take about 4 kB per particle).

#[path = "common/mod.rs"]
mod common;

use criterion::{criterion_group, criterion_main, Criterion};

/// A 4 × 1 × 1 block of about `n` particles, clamped at x = 0, a total force on its far end, viscosity on.
fn scenario(n: usize) -> String {
    let across = ((n as f64) / 4.0).cbrt().round().max(2.0);
    let dx = 0.1 / across;
    format!(
        r#"
[simulation]
end_time = 1.0
output_interval = 1.0
courant = 0.9
max_particles = 5000000

[[material]]
name = "steel"
density = 7800.0
young = 200e9
poisson = 0.3

[[body]]
name = "block"
kind = "solid"
material = "steel"
spacing = {dx}
shape = {{ type = "box", min = [0.0, 0.0, 0.0], max = [0.4, 0.1, 0.1] }}
[[body.boundary]]
region = {{ min = [-1.0, -1.0, -1.0], max = [{dx}, 1.0, 1.0] }}
fix = ["all"]

[[load]]
body = "block"
kind = "force"
value = [0.0, 0.0, -1e5]
region = {{ min = [{end}, -1.0, -1.0], max = [1.0, 1.0, 1.0] }}
"#,
        end = 0.4 - dx
    )
}

fn bench(c: &mut Criterion) {
    common::step_bench(c, "solid_step", &common::sizes(&[10_000, 100_000]), scenario);
}

criterion_group!(benches, bench);
criterion_main!(benches);
