//! Shared by the step benches: one criterion group per size, one step of a scenario on 1 and 2 threads.

use criterion::{BenchmarkId, Criterion, Throughput};
use std::path::Path;

/// Sizes from `FISSURE_BENCH_SIZES` (comma-separated), or the defaults.
pub fn sizes(default: &[usize]) -> Vec<usize> {
    std::env::var("FISSURE_BENCH_SIZES")
        .ok()
        .map(|s| s.split(',').filter_map(|x| x.trim().parse().ok()).collect())
        .unwrap_or_else(|| default.to_vec())
}

/// For each size n, times one step of `scenario(n)` on 1 and 2 threads in group `<name>/<n>`; throughput is
/// particles per step, i.e. particle-steps per second.
pub fn step_bench(c: &mut Criterion, name: &str, sizes: &[usize], scenario: impl Fn(usize) -> String) {
    for &n in sizes {
        let text = scenario(n);
        let mut group = c.benchmark_group(format!("{name}/{n}"));
        group.sample_size(10);
        for threads in [1usize, 2] {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
            let mut scene = fissure::scenario::load_str(&text, Path::new("bench.toml")).unwrap();
            pool.install(|| scene.init()).unwrap();
            let particles = scene.world.particle_count();
            group.throughput(Throughput::Elements(particles as u64));
            group.bench_function(BenchmarkId::new("step", threads), |b| {
                b.iter(|| pool.install(|| scene.step()).unwrap())
            });
        }
        group.finish();
    }
}
