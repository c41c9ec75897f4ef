//! Breakable links between the particles of one body (Combescure, Maurel & Potapov 2008, eq. 23): a link
//! (i, j) of initial length L₀ breaks, for good, once |x_i − x_j| > (1 + ε_R) L₀.
//!
//! A [`Links`] set is built once from the reference configuration and lives on the body as a component, so
//! that any physics (the shell stage today) reads the same state. [`Links::update`] checks every intact link
//! in parallel; each link writes only its own state, and the newly broken ones come back in link order, so
//! the result does not depend on the thread count. It also keeps, per particle, the damage (broken fraction
//! of its links, an output field) and, for the whole body, the number of fragments (connected parts of the
//! intact link graph, counting isolated particles).
//!
//! A body with links is not reordered or thinned ([`crate::world::Body::retain`], `permute`): the links
//! name particles by index. Only the damage is listed as a per-particle array, so that output lengths stay
//! right.

use crate::particles::{FieldMut, FieldRef};
use crate::world::BodyData;
use crate::Vec3;
use rayon::prelude::*;
use std::any::Any;

/// The breakable links of one body.
#[derive(Clone, Debug)]
pub struct Links {
    /// Each link's two particles, i < j, sorted by (i, j).
    pairs: Vec<[u32; 2]>,
    /// Initial length L₀ of each link, m.
    rest: Vec<f64>,
    /// Whether each link is broken.
    broken: Vec<bool>,
    /// When each link broke (s; +∞ while intact).
    break_time: Vec<f64>,
    /// The failure strain ε_R.
    strain: f64,
    /// Particle → its links, in CSR form (particle i's links are `adj[start[i]..start[i + 1]]`, ascending).
    start: Vec<u32>,
    adj: Vec<u32>,
    /// Broken fraction of each particle's links (0 for a particle without links).
    pub damage: Vec<f64>,
    broken_count: usize,
    fragments: usize,
}

impl Links {
    /// The links `pairs` (in any order and orientation; duplicates are merged) among the `x0.len()` particles
    /// at their reference positions `x0`, breaking at strain `strain` (> 0; +∞: never by length).
    pub fn new(pairs: impl IntoIterator<Item = [u32; 2]>, x0: &[Vec3], strain: f64) -> Self {
        assert!(strain > 0.0, "the failure strain must be positive");
        let n = x0.len();
        let mut pairs: Vec<[u32; 2]> = pairs
            .into_iter()
            .filter(|p| p[0] != p[1])
            .map(|[a, b]| [a.min(b), a.max(b)])
            .inspect(|p| assert!((p[1] as usize) < n, "link to a missing particle"))
            .collect();
        pairs.sort_unstable();
        pairs.dedup();
        let rest = pairs.iter().map(|&[i, j]| (x0[i as usize] - x0[j as usize]).norm()).collect();
        let mut count = vec![0u32; n + 1];
        for p in &pairs {
            count[p[0] as usize + 1] += 1;
            count[p[1] as usize + 1] += 1;
        }
        for i in 0..n {
            count[i + 1] += count[i];
        }
        let start = count.clone();
        let mut adj = vec![0u32; start[n] as usize];
        for (k, p) in pairs.iter().enumerate() {
            for &i in p {
                adj[count[i as usize] as usize] = k as u32;
                count[i as usize] += 1;
            }
        }
        let m = pairs.len();
        let mut links = Self {
            pairs,
            rest,
            broken: vec![false; m],
            break_time: vec![f64::INFINITY; m],
            strain,
            start,
            adj,
            damage: vec![0.0; n],
            broken_count: 0,
            fragments: 0,
        };
        links.fragments = links.count_fragments();
        links
    }

    /// The edges of a triangulation (each triangle's three sides) as links.
    pub fn from_triangles(triangles: &[[u32; 3]], x0: &[Vec3], strain: f64) -> Self {
        Self::new(triangles.iter().flat_map(|&[a, b, c]| [[a, b], [b, c], [c, a]]), x0, strain)
    }

    /// Checks every intact link against eq. 23 at the positions `x`: a link breaks when
    /// |x_i − x_j| > (1 + ε_R) L₀, and keeps `time` as its break time. Returns the links broken by this call,
    /// ascending, and updates the damage of their particles and the fragment count.
    pub fn update(&mut self, x: &[Vec3], time: f64) -> Vec<u32> {
        self.update_with(x, time, |_, _| false)
    }

    /// [`Links::update`] with a second criterion: an intact link (i, j) also breaks when `fails(i, j)` (a
    /// material's failure at its ends, e.g. their cumulated plastic strain).
    pub fn update_with(&mut self, x: &[Vec3], time: f64, fails: impl Fn(usize, usize) -> bool + Sync) -> Vec<u32> {
        let ratio = 1.0 + self.strain;
        let (pairs, rest) = (&self.pairs, &self.rest);
        let newly: Vec<u32> = self
            .broken
            .par_iter_mut()
            .zip(self.break_time.par_iter_mut())
            .enumerate()
            .with_min_len(1024)
            .filter_map(|(k, (b, t))| {
                let [i, j] = pairs[k];
                let (i, j) = (i as usize, j as usize);
                if !*b && ((x[i] - x[j]).norm() > ratio * rest[k] || fails(i, j)) {
                    *b = true;
                    *t = time;
                    Some(k as u32)
                } else {
                    None
                }
            })
            .collect();
        if !newly.is_empty() {
            self.broken_count += newly.len();
            for &k in &newly {
                for i in self.pairs[k as usize] {
                    let ls = self.links_of(i as usize);
                    let b = ls.iter().filter(|&&l| self.broken[l as usize]).count();
                    self.damage[i as usize] = b as f64 / ls.len() as f64;
                }
            }
            self.fragments = self.count_fragments();
        }
        newly
    }

    /// Connected parts of the intact link graph (union–find, serial: run only when links break).
    fn count_fragments(&self) -> usize {
        let n = self.damage.len();
        let mut parent: Vec<u32> = (0..n as u32).collect();
        fn root(parent: &mut [u32], mut i: u32) -> u32 {
            while parent[i as usize] != i {
                parent[i as usize] = parent[parent[i as usize] as usize];
                i = parent[i as usize];
            }
            i
        }
        let mut parts = n;
        for (k, &[i, j]) in self.pairs.iter().enumerate() {
            if self.broken[k] {
                continue;
            }
            let (ri, rj) = (root(&mut parent, i), root(&mut parent, j));
            if ri != rj {
                parent[ri.max(rj) as usize] = ri.min(rj);
                parts -= 1;
            }
        }
        parts
    }

    /// Number of links.
    pub fn len(&self) -> usize {
        self.pairs.len()
    }
    pub fn is_empty(&self) -> bool {
        self.pairs.is_empty()
    }
    /// The failure strain ε_R.
    pub fn strain(&self) -> f64 {
        self.strain
    }
    /// Link k's two particles (i < j).
    pub fn pair(&self, k: usize) -> [u32; 2] {
        self.pairs[k]
    }
    /// Link k's initial length, m.
    pub fn rest_length(&self, k: usize) -> f64 {
        self.rest[k]
    }
    pub fn is_broken(&self, k: usize) -> bool {
        self.broken[k]
    }
    /// When link k broke (+∞ while intact), s.
    pub fn break_time(&self, k: usize) -> f64 {
        self.break_time[k]
    }
    /// Particle i's links, ascending.
    pub fn links_of(&self, i: usize) -> &[u32] {
        &self.adj[self.start[i] as usize..self.start[i + 1] as usize]
    }
    /// Links broken so far.
    pub fn broken_count(&self) -> usize {
        self.broken_count
    }
    /// Connected parts of the intact link graph (isolated particles count one each).
    pub fn fragments(&self) -> usize {
        self.fragments
    }
}

impl BodyData for Links {
    fn fields(&self) -> Vec<(&'static str, FieldRef<'_>)> {
        vec![("damage", FieldRef::Scalar(&self.damage))]
    }
    fn per_particle(&mut self) -> Vec<FieldMut<'_>> {
        vec![FieldMut::Scalar(&mut self.damage)]
    }
    fn as_any(&self) -> &dyn Any {
        self
    }
    fn as_any_mut(&mut self) -> &mut dyn Any {
        self
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A row of `n` particles at unit spacing, linked to their neighbours and next neighbours.
    fn chain(n: usize) -> (Vec<Vec3>, Links) {
        let x0: Vec<Vec3> = (0..n).map(|i| Vec3::new(i as f64, 0.0, 0.0)).collect();
        let pairs = (0..n as u32 - 1).map(|i| [i + 1, i]).chain((0..n as u32 - 2).map(|i| [i, i + 2]));
        let links = Links::new(pairs.chain([[0, 1], [3, 3]]), &x0, 0.3);
        (x0, links)
    }

    #[test]
    fn pairs_are_merged_and_indexed() {
        let (_, l) = chain(5);
        assert_eq!(l.len(), 4 + 3);
        assert_eq!(l.pair(0), [0, 1]);
        assert_eq!(l.rest_length(1), 2.0);
        assert_eq!(l.links_of(2).len(), 4);
        assert_eq!(l.fragments(), 1);
        for i in 0..5 {
            for &k in l.links_of(i) {
                assert!(l.pair(k as usize).contains(&(i as u32)));
            }
        }
    }

    #[test]
    fn a_link_breaks_past_one_plus_the_failure_strain_and_stays_broken() {
        let x0 = vec![Vec3::zeros(), Vec3::new(0.1, 0.0, 0.0)];
        let mut l = Links::new([[0, 1]], &x0, 0.3);
        let at = |s: f64| vec![Vec3::zeros(), Vec3::new(0.1 * s, 0.0, 0.0)];
        assert!(l.update(&at(1.3 * (1.0 - 1e-12)), 1.0).is_empty());
        assert!(!l.is_broken(0) && l.break_time(0).is_infinite());
        assert_eq!(l.update(&at(1.3 * (1.0 + 1e-12)), 2.0), vec![0]);
        assert!(l.is_broken(0));
        assert_eq!((l.break_time(0), l.broken_count(), l.fragments()), (2.0, 1, 2));
        assert_eq!(l.damage, vec![1.0, 1.0]);
        // back to the initial length: broken for good, and not counted twice
        assert!(l.update(&x0, 3.0).is_empty());
        assert_eq!((l.break_time(0), l.broken_count()), (2.0, 1));
    }

    #[test]
    fn damage_and_fragments_follow_the_broken_links() {
        let (x0, mut l) = chain(6);
        // stretch the gap between particles 2 and 3 by 50 %: links (2,3), (1,3) and (2,4) break
        let x: Vec<Vec3> = x0.iter().map(|p| if p.x > 2.5 { p + Vec3::new(0.5 * 3.0, 0.0, 0.0) } else { *p }).collect();
        let newly = l.update(&x, 0.5);
        let broken: Vec<[u32; 2]> = newly.iter().map(|&k| l.pair(k as usize)).collect();
        assert_eq!(broken, vec![[1, 3], [2, 3], [2, 4]]);
        assert_eq!(l.fragments(), 2);
        assert_eq!(l.damage[0], 0.0);
        assert_eq!(l.damage[1], 1.0 / 3.0);
        assert_eq!(l.damage[2], 2.0 / 4.0);
    }

    #[test]
    fn breaking_does_not_depend_on_the_thread_count() {
        // 20 000 links on a jittered chain, stretched non-uniformly
        let n = 10_001;
        let x0: Vec<Vec3> = (0..n).map(|i| Vec3::new(i as f64 + 0.3 * ((i * 7) as f64).sin(), 0.0, 0.0)).collect();
        let pairs: Vec<[u32; 2]> =
            (0..n as u32 - 1).map(|i| [i, i + 1]).chain((0..n as u32 - 2).map(|i| [i, i + 2])).collect();
        let x: Vec<Vec3> = x0.iter().enumerate().map(|(i, p)| p * (1.0 + 0.2 * ((i as f64) * 0.013).sin())).collect();
        let run = |threads: usize| {
            rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap().install(|| {
                let mut l = Links::new(pairs.iter().copied(), &x0, 0.1);
                let mut log = Vec::new();
                for s in 1..=10 {
                    let xs: Vec<Vec3> = x0.iter().zip(&x).map(|(a, b)| a + (b - a) * (s as f64 / 5.0)).collect();
                    log.push(l.update(&xs, s as f64));
                }
                let times: Vec<u64> = (0..l.len()).map(|k| l.break_time(k).to_bits()).collect();
                (log, times, l.damage.iter().map(|d| d.to_bits()).collect::<Vec<_>>(), l.fragments())
            })
        };
        let one = run(1);
        assert!(one.0.iter().map(|v| v.len()).sum::<usize>() > 100, "the case breaks links");
        assert_eq!(one, run(2));
    }
}
