//! The cost of fracture and contact as a share of a shell step: one step of the perforation plate
//! (`scenarios/shell_perforation.toml`: steel, Ilyushin plasticity, 10⁴ particles by default) alone, with
//! its link set checked every step (`[material.fracture]`), and with the sphere pressing into it at 10 m/s
//! through Lagrange or penalty contact (kept in contact for the whole measurement). Throughput is shell
//! particles per second. `FISSURE_BENCH_SIZES` picks the approximate particle counts.

#[allow(dead_code)]
#[path = "common/mod.rs"]
mod common;

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use std::path::Path;

/// The perforation scenario at about `n` particles; `fracture`, `contact` ("" for none, or the method).
fn scenario(n: usize, fracture: bool, contact: &str) -> String {
    let text = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/shell_perforation.toml"))
        .expect("the perforation scenario");
    let dx = 1.0 / ((n as f64).sqrt().round() - 1.0);
    let mut text = text
        .replace("spacing = 0.01", &format!("spacing = {dx}"))
        .replace("end_time = 0.0004", "end_time = 1.0")
        .replace("velocity = [0.0, 0.0, -300.0]", "velocity = [0.0, 0.0, -10.0]")
        .replace("position = [0.0, 0.0, 0.0151]", &format!("position = [0.0, 0.0, {}]", 0.01 + 0.5 * dx.max(0.01)));
    if !fracture {
        text = text.replace("[material.fracture]\nstrain = 0.3\n", "");
    }
    if contact.is_empty() {
        let cut = text.find("[[body]]\nname = \"sphere\"").expect("the sphere");
        text.truncate(cut);
    } else {
        text = text.replace("method = \"lagrange\"", &format!("method = \"{contact}\""));
    }
    text
}

fn bench(c: &mut Criterion) {
    let variants =
        [("plate", false, ""), ("fracture", true, ""), ("lagrange", true, "lagrange"), ("penalty", true, "penalty")];
    for n in common::sizes(&[10_000]) {
        let mut group = c.benchmark_group(format!("impact/{n}"));
        group.sample_size(10);
        let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
        for (name, fracture, contact) in variants {
            let text = scenario(n, fracture, contact);
            let mut scene = fissure::scenario::load_str(&text, Path::new("bench.toml")).unwrap();
            pool.install(|| scene.init()).unwrap();
            // 20 steps: the sphere is in contact by then (0 to 1 µm from the balls at 10 m/s)
            for _ in 0..20 {
                pool.install(|| scene.step()).unwrap();
            }
            let shell = scene.world.bodies[0].particles.len();
            group.throughput(Throughput::Elements(shell as u64));
            group.bench_function(BenchmarkId::new(name, 1), |b| b.iter(|| pool.install(|| scene.step()).unwrap()));
        }
        group.finish();
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
