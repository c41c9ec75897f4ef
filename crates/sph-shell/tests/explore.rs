mod common;
use common::*;
use sph_core::ballistic::Ramp;
use sph_core::Vec3;
use sph_shell::*;

#[test]
#[ignore]
fn explore_cantilever() {
    let (l, b, h) = (10.0, 1.0, 0.1);
    for &(dx, stab, sp) in &[(0.5, 0.1, true), (0.25, 0.1, true), (0.25, 0.0, true)] {
        let mesh =
            ShellMesh::rectangle(Vec3::new(0.0, -0.5 * b, 0.0), Vec3::new(l, 0.0, 0.0), Vec3::new(0.0, b, 0.0), dx)
                .unwrap();
        let mat = ShellMaterial { density: 1.0, young: 1.2e6, poisson: 0.0, shear_factor: 5.0 / 6.0 };
        let mut params = ShellParams::new(mat, h);
        params.rotary_inertia = RotaryInertia::Auto;
        params.shear_stabilisation = stab;
        params.stress_points = sp;
        params.alpha = 0.0;
        params.relaxation_masses = true;
        let tip = select(&mesh, |x| x.x > l - 1e-9);
        let root = select(&mesh, |x| x.x < 1e-9);
        let p = 1e-3;
        let tip2 = tip.clone();
        let mut rig = rig(
            &mesh,
            dx,
            params,
            move |_| vec![force(tip2, Vec3::new(0.0, 0.0, p), Ramp::Step)],
            vec![(root, [true; 3], [true; 3])],
            Some(Relaxation::Kinetic),
            0.5,
        );
        let t0 = std::time::Instant::now();
        let mut steps = 0;
        let mut t = 0.0;
        for _ in 0..30 {
            t += 2.0;
            steps += rig.run_until(t);
            if rig.monitor("residual") < 1e-7 {
                break;
            }
        }
        let w = rig.mean_displacement(&tip).z;
        let exact = p * l * l * l / (3.0 * 100.0);
        println!("dx {dx} stab {stab} sp {sp}: w {w:.5e} exact {exact:.5e} err {:+.3}% steps {steps} residual {:.2e} wall {:.2}s", 100.0 * (w / exact - 1.0), rig.monitor("residual"), t0.elapsed().as_secs_f64());
    }
}

#[test]
#[ignore]
fn explore_energy() {
    let (l, b, h) = (10.0, 1.0, 0.1);
    for &(dx, courant, inertia) in
        &[(0.5, 0.5, RotaryInertia::Auto), (0.5, 0.2, RotaryInertia::Auto), (0.5, 0.5, RotaryInertia::Physical)]
    {
        let mesh =
            ShellMesh::rectangle(Vec3::new(0.0, -0.5 * b, 0.0), Vec3::new(l, 0.0, 0.0), Vec3::new(0.0, b, 0.0), dx)
                .unwrap();
        let mat = ShellMaterial { density: 1.0, young: 1.2e6, poisson: 0.0, shear_factor: 5.0 / 6.0 };
        let mut params = ShellParams::new(mat, h);
        params.rotary_inertia = inertia;
        params.alpha = 0.0;
        let tip = select(&mesh, |x| x.x > l - 1e-9);
        let root = select(&mesh, |x| x.x < 1e-9);
        let tip2 = tip.clone();
        let mut rig = rig(
            &mesh,
            dx,
            params,
            move |_| vec![force(tip2, Vec3::new(0.0, 0.0, 1e-3), Ramp::Step)],
            vec![(root, [true; 3], [true; 3])],
            None,
            courant,
        );
        for k in 0..10 {
            let steps = rig.run_until(0.5 * (k + 1) as f64);
            let e = rig.schedule.energies(&rig.world);
            let w = rig.mean_displacement(&tip).z;
            println!("dx {dx} C {courant} {inertia:?} t {:.2} steps {steps} w {w:.4e} KE {:.3e} U {:.3e} W {:.3e} bal {:.3e}", rig.world.time, e.kinetic, e.internal, e.external_work, e.balance());
        }
    }
}

#[test]
#[ignore]
fn explore_arc_equilibrium() {
    let (l, b, h, dx) = (12.0, 1.0, 0.1, 0.25);
    let mesh = ShellMesh::rectangle(Vec3::new(0.0, -0.5 * b, 0.0), Vec3::new(l, 0.0, 0.0), Vec3::new(0.0, b, 0.0), dx)
        .unwrap();
    let mat = ShellMaterial { density: 1.0, young: 1.2e6, poisson: 0.0, shear_factor: 5.0 / 6.0 };
    let mut params = ShellParams::new(mat, h);
    params.alpha = 0.0;
    for frac in [0.01, 0.1, 0.25, 0.5] {
        let m = 2.0 * std::f64::consts::PI * 100.0 / l * frac;
        let rho = 100.0 / m;
        let mut rig = rig(&mesh, dx, params.clone(), |_| vec![], vec![], None, 0.5);
        {
            let bd = &mut rig.world.bodies[0];
            let x0: Vec<Vec3> = bd.particles.position.clone();
            let d = bd.data.as_deref_mut().and_then(|d| d.as_any_mut().downcast_mut::<ShellData>()).unwrap();
            for i in 0..x0.len() {
                let th = x0[i].x / rho;
                bd.particles.position[i] = Vec3::new(rho * th.sin(), x0[i].y, rho * (1.0 - th.cos()));
                d.rotation[i] = sph_shell::shell::rodrigues(&Vec3::new(0.0, -th, 0.0));
                d.director[i] = d.rotation[i] * d.normal0[i];
            }
        }
        rig.schedule.init(&mut rig.world).unwrap();
        let bd = &rig.world.bodies[0];
        let d = bd.data::<ShellData>().unwrap();
        let mut tip_torque = Vec3::zeros();
        let mut max_int_f: f64 = 0.0;
        let mut max_int_t: f64 = 0.0;
        for i in 0..bd.particles.len() {
            let x0 = d.initial_position[i];
            let f = bd.particles.acceleration[i] * bd.particles.mass[i];
            let t = d.angular_acceleration[i] * d.inertia[i];
            if x0.x > l - 1e-9 {
                tip_torque += t;
            } else if x0.x > 1e-9 && x0.x < l - 2.0 * dx {
                max_int_f = max_int_f.max(f.norm());
                max_int_t = max_int_t.max(t.norm());
            }
        }
        let e = rig.schedule.energies(&rig.world);
        println!("frac {frac}: M {m:.3} tip torque {:?} interior max |f| {max_int_f:.3e} |t| {max_int_t:.3e} U {:.4} exact U {:.4}", tip_torque, e.internal, 0.5 * m * m / 100.0 * l);
    }
}
