//! Deterministic parallel reductions.
//!
//! rayon's own `sum` splits work adaptively, so a floating-point sum can change with the number of threads.
//! These helpers cut the index range into fixed blocks, sum each block in order (in parallel), then add the
//! block sums in order: the result depends only on the data.

use rayon::prelude::*;

/// Block length of every deterministic reduction.
pub const BLOCK: usize = 4096;

/// Σ_{i < n} f(i), thread-count independent.
pub fn sum(n: usize, f: impl Fn(usize) -> f64 + Sync) -> f64 {
    if n <= BLOCK {
        return (0..n).map(f).sum();
    }
    let blocks: Vec<f64> =
        (0..n.div_ceil(BLOCK)).into_par_iter().map(|b| (b * BLOCK..((b + 1) * BLOCK).min(n)).map(&f).sum()).collect();
    blocks.iter().sum()
}

/// Applies `f(i, &mut a[i], &mut b[i])` to every index in parallel; `f` returns a scalar that is summed
/// deterministically (e.g. the energy a contact dissipates at that particle).
pub fn for_each_sum<A: Send, B: Send>(
    a: &mut [A],
    b: &mut [B],
    f: impl Fn(usize, &mut A, &mut B) -> f64 + Sync,
) -> f64 {
    assert_eq!(a.len(), b.len());
    let blocks: Vec<f64> = a
        .par_chunks_mut(BLOCK)
        .zip(b.par_chunks_mut(BLOCK))
        .enumerate()
        .map(|(k, (ca, cb))| {
            ca.iter_mut().zip(cb.iter_mut()).enumerate().map(|(j, (x, y))| f(k * BLOCK + j, x, y)).sum::<f64>()
        })
        .collect();
    blocks.iter().sum()
}

#[cfg(test)]
mod tests {
    #[test]
    fn sums_are_thread_count_independent() {
        let f = |i: usize| ((i as f64) * 0.37).sin() * 1e3 + 1e-7 * i as f64;
        let n = 1_000_003;
        let one = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap().install(|| super::sum(n, f));
        let two = rayon::ThreadPoolBuilder::new().num_threads(2).build().unwrap().install(|| super::sum(n, f));
        let three = rayon::ThreadPoolBuilder::new().num_threads(3).build().unwrap().install(|| super::sum(n, f));
        assert_eq!(one.to_bits(), two.to_bits());
        assert_eq!(one.to_bits(), three.to_bits());
    }
}
