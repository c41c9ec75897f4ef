//! Shared set-up for the shell tests: a world with one shell body and its stages.
#![allow(dead_code)]

use sph_core::ballistic::{Load, LoadKind, Ramp, Selection};
use sph_core::schedule::{Schedule, TimeStepPolicy};
use sph_core::stage::Stage;
use sph_core::world::World;
use sph_core::Vec3;
use sph_shell::*;

pub struct Rig {
    pub world: World,
    pub schedule: Schedule,
}

pub fn select(mesh: &ShellMesh, f: impl Fn(&Vec3) -> bool) -> Selection {
    Selection::Indices((0..mesh.len() as u32).filter(|&i| f(&mesh.position[i as usize])).collect())
}

/// A shell with the given supports, loads (force stages built by the caller) and relaxation.
pub fn rig(
    mesh: &ShellMesh,
    spacing: f64,
    params: ShellParams,
    loads: impl FnOnce(&World) -> Vec<Box<dyn Stage>>,
    supports: Vec<(Selection, [bool; 3], [bool; 3])>,
    relaxation: Option<Relaxation>,
    courant: f64,
) -> Rig {
    let mut world = World::new(3);
    world.bodies.push(shell_body("shell", mesh, spacing, &params).unwrap());
    let mut stages: Vec<Box<dyn Stage>> = vec![Box::new(ShellStage::new(&world, 0, params.clone()).unwrap())];
    stages.extend(loads(&world));
    if let Some(r) = relaxation {
        stages.push(Box::new(ShellRelaxation::new(&world, 0, r, &params)));
    }
    for (k, (sel, t, r)) in supports.into_iter().enumerate() {
        stages.push(Box::new(ShellSupport::new(format!("support{k}"), 0, sel, t, r)));
    }
    let schedule = Schedule::new(stages, TimeStepPolicy::Adaptive { courant, max_dt: 1.0, min_dt: 1e-14 });
    Rig { world, schedule }
}

pub fn force(sel: Selection, f: Vec3, ramp: Ramp) -> Box<dyn Stage> {
    Box::new(Load::new("tip", 0, sel, LoadKind::TotalForce(f), ramp))
}

impl Rig {
    /// Steps until `t`, returning the number of steps.
    pub fn run_until(&mut self, t: f64) -> u64 {
        let mut n = 0;
        while self.world.time < t {
            let (dt, _) = self.schedule.next_dt(&self.world).unwrap();
            self.schedule.step(&mut self.world, dt).unwrap();
            n += 1;
        }
        n
    }
    pub fn monitor(&self, name: &str) -> f64 {
        for s in self.schedule.stages() {
            for (n, v) in s.monitors(&self.world) {
                if n.ends_with(name) {
                    return v;
                }
            }
        }
        panic!("no monitor {name}")
    }
    /// Mean displacement of the selected particles.
    pub fn mean_displacement(&self, sel: &Selection) -> Vec3 {
        let d = self.world.bodies[0].data::<ShellData>().unwrap();
        let Selection::Indices(idx) = sel else { panic!() };
        idx.iter().map(|&i| d.displacement[i as usize]).sum::<Vec3>() / idx.len() as f64
    }
}
