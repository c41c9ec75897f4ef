//! Probes: quantities sampled at every series time and written as `/series/<name>`.
//!
//! - `particle`: a field of one particle;
//! - `point`: a field interpolated at a point (Shepard-normalised kernel sum over the body's particles within
//!   2h; NaN when none is that close);
//! - `line`: the same at evenly spaced points of a segment (scalars or one component);
//! - `region`: a reduction (sum, mean, min, max) of a field over the particles inside a box, or their count.

use sph_core::kernel::Kernel;
use sph_core::particles::FieldRef;
use sph_core::world::{BodyId, World};
use sph_core::Vec3;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Reduction {
    Sum,
    Mean,
    Min,
    Max,
}

#[derive(Clone, Debug, PartialEq)]
pub enum ProbeKind {
    Particle { index: usize },
    Point { point: Vec3 },
    Line { start: Vec3, end: Vec3, samples: usize },
    Region { min: Vec3, max: Vec3, reduce: Reduction },
}

/// A checked probe.
#[derive(Clone, Debug, PartialEq)]
pub struct Probe {
    pub name: String,
    pub body: BodyId,
    /// Field name, or `count` for a region count.
    pub field: String,
    /// Whether the field is a 3-vector.
    pub vector: bool,
    /// 0..2: one component; 3: the norm; None: all components of a vector (or the scalar).
    pub component: Option<usize>,
    pub kind: ProbeKind,
    dim: usize,
}

const AXES: [&str; 3] = ["x", "y", "z"];

impl Probe {
    pub fn new(
        name: String,
        body: BodyId,
        field: String,
        vector: bool,
        component: Option<usize>,
        kind: ProbeKind,
        dim: usize,
    ) -> Self {
        Self { name, body, field, vector, component, kind, dim }
    }

    /// Column names of the series, starting with `time`.
    pub fn columns(&self) -> Vec<String> {
        let mut cols = vec!["time".to_string()];
        let value_names: Vec<String> = if self.field == "count" {
            vec!["count".into()]
        } else if self.vector && self.component.is_none() {
            (0..self.dim).map(|a| format!("{}.{}", self.field, AXES[a])).collect()
        } else {
            match self.component {
                Some(3) => vec![format!("{}.norm", self.field)],
                Some(c) => vec![format!("{}.{}", self.field, AXES[c])],
                None => vec![self.field.clone()],
            }
        };
        match &self.kind {
            ProbeKind::Line { samples, .. } => {
                for k in 0..*samples {
                    cols.push(format!("{}@{k}", value_names[0]));
                }
            }
            _ => cols.extend(value_names),
        }
        cols
    }

    /// The values at the current state (without the time column).
    pub fn sample(&self, world: &World, kernel: &Kernel) -> Vec<f64> {
        let body = &world.bodies[self.body];
        let fields = body.fields();
        let field = fields.iter().find(|(n, _)| *n == self.field).map(|(_, f)| *f);
        let ncomp = if self.vector && self.component.is_none() { self.dim } else { 1 };
        let value = |f: &FieldRef, i: usize, k: usize| -> f64 {
            match (self.vector, self.component) {
                (true, Some(3)) => (0..3).map(|c| f.get(i, c).powi(2)).sum::<f64>().sqrt(),
                (true, Some(c)) => f.get(i, c),
                (true, None) => f.get(i, k),
                (false, _) => f.get(i, 0),
            }
        };
        let pos = &body.particles.position;
        let interp = |x: &Vec3, f: &FieldRef| -> Vec<f64> {
            let h = body.smoothing_length;
            let reach = kernel.radius(h);
            let (mut wsum, mut acc) = (0.0, vec![0.0; ncomp]);
            for (i, p) in pos.iter().enumerate() {
                let r = (p - x).norm();
                if r < reach {
                    let w = body.particles.volume[i] * kernel.w(r, h);
                    wsum += w;
                    for (k, a) in acc.iter_mut().enumerate() {
                        *a += w * value(f, i, k);
                    }
                }
            }
            acc.iter().map(|a| if wsum > 0.0 { a / wsum } else { f64::NAN }).collect()
        };
        match &self.kind {
            ProbeKind::Particle { index } => {
                let f = field.expect("probe fields are checked at load");
                (0..ncomp).map(|k| value(&f, *index, k)).collect()
            }
            ProbeKind::Point { point } => interp(point, &field.expect("checked")),
            ProbeKind::Line { start, end, samples } => {
                let f = field.expect("checked");
                (0..*samples)
                    .map(|k| {
                        let s = k as f64 / (*samples - 1) as f64;
                        interp(&(start + (end - start) * s), &f)[0]
                    })
                    .collect()
            }
            ProbeKind::Region { min, max, reduce } => {
                let inside: Vec<usize> = (0..pos.len())
                    .filter(|&i| (0..self.dim).all(|a| pos[i][a] >= min[a] && pos[i][a] <= max[a]))
                    .collect();
                if self.field == "count" {
                    return vec![inside.len() as f64];
                }
                let f = field.expect("checked");
                (0..ncomp)
                    .map(|k| {
                        let vals = inside.iter().map(|&i| value(&f, i, k));
                        match reduce {
                            Reduction::Sum => vals.sum(),
                            Reduction::Mean if inside.is_empty() => f64::NAN,
                            Reduction::Mean => vals.sum::<f64>() / inside.len() as f64,
                            Reduction::Min => vals.fold(f64::NAN, f64::min),
                            Reduction::Max => vals.fold(f64::NAN, f64::max),
                        }
                    })
                    .collect()
            }
        }
    }
}
