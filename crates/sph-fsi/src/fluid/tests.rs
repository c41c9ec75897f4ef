//! Tests of the gradient correction on a small 2-D block (they read the stage's private state).

use super::*;
use crate::eos::{Eos, EosKind, Tension};
use sph_core::kernel::KernelKind;
use sph_core::particles::ParticleSet;
use sph_core::world::{Body, BodyKind};
use sph_core::Vec3;

/// A jittered 2-D water block (free surface on top and at both sides) standing on three wall layers;
/// one force evaluation with the gradient correction on. Returns the world, the stage, h and the fluid
/// particles' volumes m/ρ at the evaluation (before it updated the densities).
fn block_on_a_wall() -> (World, FluidStage, f64, Vec<f64>) {
    let dx = 0.05;
    let jitter = |k: usize, s: f64| 0.2 * dx * (s * k as f64).sin();
    let mut fluid = Vec::new();
    for j in 0..6 {
        for i in 0..10 {
            let k = fluid.len();
            fluid.push(Vec3::new((i as f64 + 0.5) * dx + jitter(k, 1.7), (j as f64 + 0.5) * dx + jitter(k, 2.3), 0.0));
        }
    }
    let wall: Vec<Vec3> = (0..3)
        .flat_map(|j| (-3..13).map(move |i| Vec3::new((i as f64 + 0.5) * dx, -(j as f64 + 0.5) * dx, 0.0)))
        .collect();
    let rho0 = 1000.0;
    let mut world = World::new(2);
    let mut f = Body::new("water", BodyKind::Fluid, ParticleSet::new(fluid, dx * dx, rho0), dx);
    // a non-uniform density, so that V_j = m_j/ρ_j differs from particle to particle
    let mut data = FluidData::new(f.particles.len(), rho0);
    for (k, r) in data.density.iter_mut().enumerate() {
        *r = rho0 * (1.0 + 0.01 * (0.9 * k as f64).cos());
    }
    let volumes: Vec<f64> = data.density.iter().zip(&f.particles.mass).map(|(r, m)| m / r).collect();
    f.insert(data);
    let mut wb = Body::new("tank", BodyKind::Wall, ParticleSet::new(wall, dx * dx, rho0), dx);
    wb.fixed = true;
    world.bodies.push(f);
    world.bodies.push(wb);
    let h = 1.3 * dx;
    let kernel = Kernel::new(KernelKind::WendlandC2, 2);
    world.request_neighbours(&NeighbourRequest { bodies: vec![0, 1], radius: kernel.radius(h) }).unwrap();
    let params = FluidParams {
        eos: Eos { kind: EosKind::Tait { gamma: 7.0 }, rho0, c0: 20.0, background: 0.0 },
        tension: Tension::Cutoff { p_min: 0.0 },
        alpha: 0.02,
        beta: 0.0,
        viscosity: 0.0,
        delta: Some(0.1),
        no_slip: false,
        wall_function: false,
        wall_contact: false,
        gravity: Vec3::new(0.0, -9.81, 0.0),
        domain: None,
        gradient_correction: true,
    };
    let mut stage = FluidStage::new(0, vec![1], params, kernel, h, "fluid:water".into());
    stage.init(&mut world).unwrap();
    stage.forces(&mut world, &StepCtx { time: 0.0, dt: 1e-5, step: 0 }).unwrap();
    (world, stage, h, volumes)
}

#[test]
fn corrected_gradient_of_a_linear_field_is_exact_at_the_free_surface_and_the_wall() {
    let (world, stage, h, volumes) = block_on_a_wall();
    let grid = &world.neighbourhoods[0].grid;
    let nf = world.neighbourhoods[0].range(0).end;
    let a = Vec3::new(1.7, -0.4, 0.0);
    let f = |x: &Vec3| a.dot(x) + 0.9;
    let l = stage.correction_matrices();
    assert_eq!(l.len(), nf);
    assert_eq!(stage.correction_fallbacks(), 0, "every particle of the block has a well-posed neighbourhood");
    let (mut worst_plain, mut worst_corrected) = (0.0f64, 0.0f64);
    for (i, li) in l.iter().enumerate() {
        let xi = grid.position(i);
        let mut raw = Vec3::zeros();
        grid.for_each_neighbor(i, |j, d, r| {
            let v = if j < nf { volumes[j] } else { stage.walls.volume[j - nf] };
            raw += stage.kernel.grad_with_r(-d, r, h) * (v * (f(&(xi + d)) - f(&xi)));
        });
        worst_plain = worst_plain.max((raw - a).norm() / a.norm());
        worst_corrected = worst_corrected.max((li * raw - a).norm() / a.norm());
    }
    assert!(worst_corrected < 1e-10, "corrected gradient off by {worst_corrected:.2e} (relative)");
    assert!(worst_plain > 0.2, "the plain gradient is unexpectedly exact ({worst_plain:.3}): the test shows nothing");
}

#[test]
fn a_lone_particle_keeps_the_plain_gradient_and_is_counted() {
    let (mut world, mut stage, _, _) = block_on_a_wall();
    // a splash droplet far above the block: no neighbour at all
    let b = &mut world.bodies[0];
    b.particles.position[59] = Vec3::new(0.25, 2.0, 0.0);
    world.update_neighbourhoods();
    stage.forces(&mut world, &StepCtx { time: 0.0, dt: 1e-5, step: 1 }).unwrap();
    assert_eq!(stage.correction_fallbacks(), 1);
    assert_eq!(stage.correction_matrices()[59], Mat3::identity());
    assert!(stage.monitors(&world).iter().any(|(n, v)| n == "water.correction_fallbacks" && *v == 1.0));
}
