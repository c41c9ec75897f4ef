//! Neighbour search: grid build and the two query styles (on-the-fly cell sweep, stored CSR lists) for
//! random clouds, at several sizes and on 1 and 2 threads. Memory per particle is printed once per size.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use sph_core::grid::{GridConfig, NeighborGrid};
use sph_core::Vec3;

/// n random points in a cube sized so the mean spacing is 1, searched at radius 2.6 (h = 1.3 Δx, 2h support).
fn cloud(n: usize) -> (Vec<Vec3>, f64) {
    let side = (n as f64).cbrt();
    let mut rng = ChaCha8Rng::seed_from_u64(42);
    let pts = (0..n).map(|_| Vec3::new(rng.random(), rng.random(), rng.random()) * side).collect();
    (pts, 2.6)
}

fn config(radius: f64) -> GridConfig {
    GridConfig { radius, dim: 3, domain: None, periodic: [false; 3] }
}

fn bench(c: &mut Criterion) {
    let sizes: Vec<usize> = std::env::var("FISSURE_BENCH_SIZES")
        .ok()
        .map(|s| s.split(',').filter_map(|x| x.trim().parse().ok()).collect())
        .unwrap_or_else(|| vec![10_000, 100_000, 1_000_000]);
    for &n in &sizes {
        let (pts, radius) = cloud(n);
        let mut group = c.benchmark_group(format!("neighbours/{n}"));
        group.throughput(Throughput::Elements(n as u64));
        group.sample_size(10);
        for threads in [1usize, 2] {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
            let mut grid = NeighborGrid::new(config(radius)).unwrap();
            pool.install(|| grid.update_single(&pts));
            group.bench_function(BenchmarkId::new("build", threads), |b| {
                b.iter(|| pool.install(|| grid.update_single(&pts)))
            });
            group.bench_function(BenchmarkId::new("sweep_count", threads), |b| {
                b.iter(|| {
                    pool.install(|| {
                        use rayon::prelude::*;
                        (0..n)
                            .into_par_iter()
                            .map(|i| {
                                let mut k = 0usize;
                                grid.for_each_neighbor(i, |_, _, _| k += 1);
                                k
                            })
                            .sum::<usize>()
                    })
                })
            });
            let list = pool.install(|| grid.neighbor_list());
            group.bench_function(BenchmarkId::new("csr_build", threads), |b| {
                b.iter(|| pool.install(|| grid.neighbor_list()))
            });
            group.bench_function(BenchmarkId::new("csr_read", threads), |b| {
                b.iter(|| {
                    pool.install(|| {
                        use rayon::prelude::*;
                        (0..n)
                            .into_par_iter()
                            .map(|i| {
                                let xi = pts[i];
                                list.of(i).iter().map(|&j| (pts[j as usize] - xi).norm()).sum::<f64>()
                            })
                            .sum::<f64>()
                    })
                })
            });
            if threads == 1 {
                let mean = list.neighbors.len() as f64 / n as f64;
                eprintln!(
                    "neighbours/{n}: grid {:.1} B/particle, CSR lists {:.1} B/particle ({mean:.1} neighbours each)",
                    grid.memory_bytes() as f64 / n as f64,
                    list.memory_bytes() as f64 / n as f64
                );
            }
        }
        group.finish();
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
