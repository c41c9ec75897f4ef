//! The cost of plasticity per shell particle-step: one step of the clamped steel plate under a 16 MPa
//! pressure step (`scenarios/shell_plate_16MPa.toml`, `docs/validation/shells.md`) with the elastic law,
//! Ilyushin's resultant plasticity and the layered model (5 and 9 points), each stepped into the plastic
//! range before it is timed. Throughput is shell particles per second, i.e. particle-steps per second.
//! `FISSURE_BENCH_SIZES` picks the approximate particle counts (default 10⁴).

// only `sizes` is used here: the plastic runs step into the plastic range before they are timed
#[allow(dead_code)]
#[path = "common/mod.rs"]
mod common;

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use std::path::Path;

/// The plate of about `n` particles with a material table `plasticity` (empty: elastic).
fn scenario(n: usize, plasticity: &str) -> String {
    let side = (n as f64).sqrt().round() - 1.0;
    let dx = 1.0 / side;
    let boundary = |min: [f64; 2], max: [f64; 2]| {
        format!(
            "[[body.boundary]]\nregion = {{ min = [{}, {}, -1.0], max = [{}, {}, 1.0] }}\nfix = [\"clamped\"]\n",
            min[0], min[1], max[0], max[1]
        )
    };
    let e = 1e-3;
    format!(
        r#"
[simulation]
end_time = 1.0
output_interval = 1.0
courant = 0.5
max_particles = 5000000

[[material]]
name = "steel"
density = 7800.0
young = 200e9
poisson = 0.3
{plasticity}

[[body]]
name = "plate"
kind = "shell"
material = "steel"
spacing = {dx}
shape = {{ type = "rectangle", corner = [0.0, 0.0, 0.0], edges = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]] }}
[body.shell]
thickness = 0.01
{}{}{}{}
[[load]]
body = "plate"
kind = "pressure"
pressure = -16e6
"#,
        boundary([-e, -e], [e, 1.0 + e]),
        boundary([1.0 - e, -e], [1.0 + e, 1.0 + e]),
        boundary([-e, -e], [1.0 + e, e]),
        boundary([-e, 1.0 - e], [1.0 + e, 1.0 + e]),
    )
}

fn bench(c: &mut Criterion) {
    let laws = [
        ("elastic", String::new()),
        ("ilyushin", "[material.plasticity]\nyield_stress = 400e6\nmodel = \"ilyushin\"".to_string()),
        ("layered5", "[material.plasticity]\nyield_stress = 400e6\nmodel = \"layered\"\npoints = 5".to_string()),
        ("layered9", "[material.plasticity]\nyield_stress = 400e6\nmodel = \"layered\"\npoints = 9".to_string()),
    ];
    for n in common::sizes(&[10_000]) {
        let mut group = c.benchmark_group(format!("shell_plastic/{n}"));
        group.sample_size(10);
        let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
        for (name, plasticity) in &laws {
            let mut scene = fissure::scenario::load_str(&scenario(n, plasticity), Path::new("bench.toml")).unwrap();
            pool.install(|| scene.init()).unwrap();
            // 200 steps (≈ 0.2 ms): the plate's edges and centre are yielding by then
            for _ in 0..200 {
                pool.install(|| scene.step()).unwrap();
            }
            group.throughput(Throughput::Elements(scene.world.particle_count() as u64));
            group.bench_function(BenchmarkId::new(*name, 1), |b| b.iter(|| pool.install(|| scene.step()).unwrap()));
        }
        group.finish();
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
