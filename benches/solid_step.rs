//! One solid step (stress-point deformation gradients, Saint Venant–Kirchhoff stresses and the viscosity, the
//! gather of forces, the clamp) of the clamped 3-D steel block of `scenarios/solid_block_3d.toml`, at several
//! particle counts, on 1 and 2 threads. Throughput is solid particles per second, i.e. particle-steps per second.
//! `FISSURE_BENCH_SIZES=10000,100000` picks the approximate particle counts (default 10⁴ and 10⁵; the stress
//! points' supports take about 4 kB per particle).

#[path = "common/mod.rs"]
mod common;

use criterion::{criterion_group, criterion_main, Criterion};

/// `scenarios/solid_block_3d.toml` (a clamped 4 × 1 × 1 block pushed at its far end, viscosity on) at the
/// spacing that gives about `n` particles.
fn scenario(n: usize) -> String {
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/scenarios/solid_block_3d.toml"))
        .expect("the example scenario");
    let across = ((n as f64) / 4.0).cbrt().round().max(2.0);
    let dx = 0.1 / across;
    assert!(text.contains("spacing = 0.01\n"), "the example's spacing line");
    text.replace("spacing = 0.01\n", &format!("spacing = {dx}\n"))
        .replace("[simulation]", "[simulation]\nmax_particles = 5000000")
}

fn bench(c: &mut Criterion) {
    common::step_bench(c, "solid_step", &common::sizes(&[10_000, 100_000]), scenario);
}

criterion_group!(benches, bench);
criterion_main!(benches);
