//! Plane-stress J2 plasticity at Gauss–Lobatto points through the thickness, resultants integrated
//! (`docs/theory/shell.md`, "Plasticity"): layer strain E + zκ (E the logarithmic membrane strain,
//! z = ζh₀/2 on the initial thickness), the plane-stress return of Simo & Taylor (1986) per point, linear
//! isotropic and Cowper–Symonds hardening, and the membrane resultant converted to the Green–Lagrange
//! conjugate; bending and transverse shear stay linear in κ and γ.

use super::common::{
    equivalent_rate, from_modes, lobatto, mises, rate_factor, solve_multiplier, to_modes, Elastic, LogStrain,
    YieldStress, MISES,
};
use super::ilyushin::{put, sym};
use crate::constitutive::{HistoryRef, LinearElastic, PointInput, Response, Resultants, ShellLaw};
use crate::material::Plasticity;
use nalgebra::Matrix2;
use std::collections::HashMap;
use std::sync::{Mutex, OnceLock};

/// History columns per layer: plastic log strain (11, 22, 12) and p.
const PER_LAYER: usize = 4;

/// The history names of an n-point law ("l0_ep11", …, "l{n−1}_p"), made once per n and kept.
fn names(n: usize) -> &'static [&'static str] {
    static CACHE: OnceLock<Mutex<HashMap<usize, &'static [&'static str]>>> = OnceLock::new();
    let mut cache = CACHE.get_or_init(Default::default).lock().expect("names cache");
    cache.entry(n).or_insert_with(|| {
        let v: Vec<&'static str> = (0..n)
            .flat_map(|k| ["ep11", "ep22", "ep12", "p"].map(|s| &*Box::leak(format!("l{k}_{s}").into_boxed_str())))
            .collect();
        Box::leak(v.into_boxed_slice())
    })
}

#[derive(Clone, Debug)]
pub struct Layered {
    elastic: Elastic,
    plasticity: Plasticity,
    /// (ζ, w) on [−1, 1].
    rule: Vec<(f64, f64)>,
    names: &'static [&'static str],
}

/// One layer after its return.
struct Layer {
    tau: Matrix2<f64>,
    elastic_strain: Matrix2<f64>,
    plastic_strain: Matrix2<f64>,
    p: f64,
    /// Plastic work per unit volume in this step.
    work: f64,
    yielding: bool,
}

impl Layered {
    pub fn new(elastic: LinearElastic, plasticity: &Plasticity, points: usize) -> Self {
        Self { elastic: Elastic::new(elastic), plasticity: *plasticity, rule: lobatto(points), names: names(points) }
    }
    /// Layer strain E + ζ h₀/2 κ and its rate's von Mises equivalent at point k.
    fn layer_strain(&self, k: usize, big_e: &Matrix2<f64>, kappa: &Matrix2<f64>) -> Matrix2<f64> {
        big_e + kappa * (0.5 * self.rule[k].0 * self.elastic.thickness)
    }
    /// Plane-stress radial return at one point: τ_i = τ_i^tr/(1 + μ π_i c_i) on the von Mises modes (P and
    /// the elastic matrix share eigenvectors, so (I + μ C P)⁻¹ is diagonal there), with the scalar Newton
    /// for μ = 2Δλ Ē on √(τᵀPτ) = σy(μ).
    fn layer(&self, e: &Matrix2<f64>, ep: &Matrix2<f64>, p: f64, rate: f64) -> Layer {
        let el = &self.elastic;
        let tau_tr = el.plane(&(e - ep));
        let y = to_modes(&tau_tr);
        let ys = YieldStress::new(&self.plasticity, el.plane_modulus, p, rate_factor(&self.plasticity, rate));
        let s_tr = mises(&y, &y).sqrt();
        if s_tr <= ys.a * (1.0 + 1e-12) {
            let elastic_strain = e - ep;
            return Layer { tau: tau_tr, elastic_strain, plastic_strain: *ep, p, work: 0.0, yielding: false };
        }
        let k: [f64; 3] = std::array::from_fn(|i| MISES[i] * el.modes()[i]);
        let root = |mu: f64| {
            let (mut phi, mut dphi) = (0.0, 0.0);
            for i in 0..3 {
                let t = y[i] / (1.0 + mu * k[i]);
                phi += MISES[i] * t * t;
                dphi -= 2.0 * MISES[i] * k[i] * t * t / (1.0 + mu * k[i]);
            }
            let s: f64 = phi.sqrt();
            (s, 0.5 * dphi / s.max(1e-300))
        };
        let kmin = k.iter().fold(f64::INFINITY, |a, &b| a.min(b));
        let mu = solve_multiplier(root, &ys, (s_tr / ys.a - 1.0) / kmin);
        let tau = from_modes(&y.zip_map(&nalgebra::Vector3::from(k), |t, ki| t / (1.0 + mu * ki)));
        let sy = ys.at(mu).0;
        let elastic_strain = el.compliance(&tau);
        Layer {
            tau,
            elastic_strain,
            plastic_strain: e - elastic_strain,
            p: p + mu * sy / el.plane_modulus,
            work: mu * sy * sy / el.plane_modulus,
            yielding: true,
        }
    }
    /// All layers at a state, from a history slice (committed or trial).
    fn layers(&self, input: &PointInput<'_>, history: &[f64]) -> (LogStrain, Vec<Layer>) {
        let log = LogStrain::new(&input.strain.membrane);
        let big_e = log.strain();
        let rates = input.rate.map(|r| (log.rate(&r.membrane), r.bending));
        let layers = (0..self.rule.len())
            .map(|k| {
                let h = &history[PER_LAYER * k..PER_LAYER * (k + 1)];
                let rate = rates.map_or(0.0, |(de, dk)| equivalent_rate(&self.layer_strain(k, &de, &dk)));
                self.layer(&self.layer_strain(k, &big_e, &input.strain.bending), &sym(&h[0..3]), h[3], rate)
            })
            .collect();
        (log, layers)
    }
    /// The largest f = τᵀPτ/σy² − 1 over the layers at the state a trial history describes (for the tests).
    #[cfg(test)]
    pub(crate) fn yield_value(&self, input: &PointInput<'_>, trial: &[f64]) -> f64 {
        let log = LogStrain::new(&input.strain.membrane);
        let big_e = log.strain();
        let rates = input.rate.map(|r| (log.rate(&r.membrane), r.bending));
        (0..self.rule.len())
            .map(|k| {
                let h = &trial[PER_LAYER * k..PER_LAYER * (k + 1)];
                let e = self.layer_strain(k, &big_e, &input.strain.bending);
                let y = to_modes(&self.elastic.plane(&(e - sym(&h[0..3]))));
                let rate = rates.map_or(0.0, |(de, dk)| equivalent_rate(&self.layer_strain(k, &de, &dk)));
                let factor = rate_factor(&self.plasticity, rate);
                let ys = YieldStress::new(&self.plasticity, self.elastic.plane_modulus, h[3], factor);
                mises(&y, &y) / (ys.a * ys.a) - 1.0
            })
            .fold(f64::NEG_INFINITY, f64::max)
    }
}

impl ShellLaw for Layered {
    fn history(&self) -> &[&'static str] {
        self.names
    }
    fn needs_rates(&self) -> bool {
        self.plasticity.rate.is_some()
    }
    fn evaluate(&self, input: &PointInput<'_>, committed: HistoryRef<'_>, trial: &mut [f64]) -> Response {
        let el = &self.elastic;
        let h0 = el.thickness;
        let old: Vec<f64> = (0..committed.len()).map(|k| committed.get(k)).collect();
        let (log, layers) = self.layers(input, &old);
        let (mut n, mut m, mut mean_ee) = (Matrix2::zeros(), Matrix2::zeros(), Matrix2::zeros());
        let (mut energy, mut work, mut stretch, mut pmax, mut yielding) = (0.0, 0.0, 0.0, 0.0_f64, false);
        for (k, (layer, &(zeta, w))) in layers.iter().zip(&self.rule).enumerate() {
            // ∫ over the initial thickness: dz = h₀/2 dζ
            let wh = 0.5 * w * h0;
            n += layer.tau * wh;
            m += layer.tau * (wh * 0.5 * zeta * h0);
            energy += wh * 0.5 * layer.tau.component_mul(&layer.elastic_strain).sum();
            work += wh * layer.work;
            mean_ee += layer.elastic_strain * (0.5 * w);
            stretch += 0.5 * w * (el.thickness_strain(&layer.elastic_strain) - layer.plastic_strain.trace());
            pmax = pmax.max(layer.p);
            yielding |= layer.yielding;
            let h = &mut trial[PER_LAYER * k..PER_LAYER * (k + 1)];
            put(&layer.plastic_strain, &mut h[0..3]);
            h[3] = layer.p;
        }
        // membrane part of the stored energy: ½ N : (mean elastic strain); the bending part is the rest
        let membrane = 0.5 * n.component_mul(&mean_ee).sum();
        let gamma = &input.strain.shear;
        let shear = gamma * el.shear;
        Response {
            resultants: Resultants { membrane: log.green_lagrange_stress(&n), shear, bending: m },
            energy: [membrane, 0.5 * shear.dot(gamma), energy - membrane],
            plastic_work: work,
            thickness_stretch: stretch.exp(),
            plastic_strain: pmax,
            yielding,
        }
    }
}
