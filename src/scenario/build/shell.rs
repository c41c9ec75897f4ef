//! Shell bodies from a scenario: the surface generators of `shape`, the `[body.shell]` table, supports
//! (`[[body.boundary]]` with rotation components), and the shell-only loads (`moment`, `pressure`).

use super::*;
use crate::scenario::presets::ShellPreset;
use sph_shell::mesh::ShellMesh;
use sph_shell::shell::{shell_body, Relaxation, RotaryInertia, ShellMaterial, ShellParams};
use sph_shell::{ShellNewton, ShellPointLoad, ShellPressure, ShellRelaxation, ShellStage, ShellSupport};
use std::f64::consts::PI;

/// Shape types of shell bodies.
pub(super) const SHELL_SHAPES: &[&str] = &["rectangle", "twisted_strip", "cylinder", "sphere", "hemisphere", "file"];

/// How a shell body is driven to a static answer.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Static {
    /// Dynamic relaxation (kinetic or viscous damping).
    Relax(Relaxation),
    /// Newton iterations with a finite-difference tangent, to a relative update ≤ `tolerance`; `stop`: the
    /// run ends once converged (`relaxation_tolerance` given).
    Newton { tolerance: f64, stop: bool, levels: u32 },
}

/// Default relative-update tolerance of Newton static solves.
const NEWTON_TOLERANCE: f64 = 1e-8;

/// What is left to schedule for one shell body once every body exists.
pub(super) struct ShellBuild {
    id: usize,
    params: ShellParams,
    relaxation: Option<Static>,
    supports: Vec<ShellSupport>,
    /// Where the body was declared (for errors found when its stages are built).
    at: Option<Range<usize>>,
}

fn axis_index(c: &mut Checker, a: &Spanned<String>) -> Option<usize> {
    c.one_of(a, &["x", "y", "z"], "axis").map(|a| match a {
        "x" => 0,
        "y" => 1,
        _ => 2,
    })
}

/// The surface of a shell body.
fn mesh(c: &mut Checker, s: &Spanned<ShapeSpec>, spacing: f64, max_particles: usize) -> Option<ShellMesh> {
    let spec = s.get_ref();
    let kind = c.one_of(&spec.kind, SHELL_SHAPES, "shell shape type")?;
    let used: &[&str] = match kind {
        "rectangle" => &["corner", "edges"],
        "twisted_strip" => &["length", "width", "twist"],
        "cylinder" => &["center", "radius", "axis", "length", "sector", "caps"],
        "sphere" => &["center", "radius"],
        "hemisphere" => &["center", "radius", "axis"],
        _ => &["path"],
    };
    let present = shape_keys(spec);
    let mut missing = false;
    for (key, sp) in &present {
        if sp.is_some() && !used.contains(key) {
            c.err(format!("shell shape type `{kind}` does not use `{key}`"), sp.clone());
        }
    }
    let optional = ["sector", "caps", "axis"];
    for key in used {
        let has = present.iter().any(|(k, sp)| k == key && sp.is_some());
        if !has && !(optional.contains(key) && kind != "hemisphere") {
            c.err(format!("shell shape type `{kind}` needs the key `{key}`"), span(s));
            missing = true;
        }
    }
    if missing {
        return None;
    }
    // refuse absurd resolutions before allocating: area / spacing²
    let num = |v: &Option<Spanned<f64>>| v.as_ref().map(|x| x.get_ref().abs()).unwrap_or(0.0);
    let area = match kind {
        "rectangle" => spec.edges.as_ref().map_or(0.0, |e| {
            let v: Vec<Vec3> = e
                .get_ref()
                .iter()
                .map(|n| {
                    let x = n.get_ref();
                    Vec3::new(*x.first().unwrap_or(&0.0), *x.get(1).unwrap_or(&0.0), *x.get(2).unwrap_or(&0.0))
                })
                .collect();
            if v.len() == 2 {
                v[0].cross(&v[1]).norm()
            } else {
                0.0
            }
        }),
        "twisted_strip" => num(&spec.length) * num(&spec.width),
        "cylinder" => 2.0 * PI * num(&spec.radius) * (num(&spec.length) + num(&spec.radius)),
        "sphere" => 4.0 * PI * num(&spec.radius).powi(2),
        "hemisphere" => 2.0 * PI * num(&spec.radius).powi(2),
        _ => 0.0,
    };
    let estimate = area / (spacing * spacing);
    if estimate > max_particles as f64 {
        c.err_help(
            format!(
                "this spacing would generate about {estimate:.2e} particles, beyond max_particles = {max_particles}"
            ),
            span(s),
            "raise the spacing, or raise [simulation] max_particles if the machine has the memory",
        );
        return None;
    }
    let result = match kind {
        "rectangle" => {
            let corner = c.vector(spec.corner.as_ref()?, "corner");
            let edges = spec.edges.as_ref()?;
            if edges.get_ref().len() != 2 {
                c.err("`edges` needs two edge vectors, e.g. [[1, 0, 0], [0, 1, 0]]", span(edges));
                return None;
            }
            let u = c.vector(&edges.get_ref()[0], "edge");
            let v = c.vector(&edges.get_ref()[1], "edge");
            ShellMesh::rectangle(corner?, u?, v?, spacing)
        }
        "twisted_strip" => {
            let length = c.positive(spec.length.as_ref()?, "length");
            let width = c.positive(spec.width.as_ref()?, "width");
            let twist = *spec.twist.as_ref()?.get_ref();
            ShellMesh::twisted_strip(length?, width?, twist.to_radians(), spacing)
        }
        "cylinder" => {
            let center = c.vector(spec.center.as_ref()?, "center");
            let radius = c.positive(spec.radius.as_ref()?, "radius");
            let length = c.positive(spec.length.as_ref()?, "length");
            let axis = match &spec.axis {
                Some(a) => axis_index(c, a),
                None => Some(2),
            };
            let sector = match &spec.sector {
                None => Some((0.0, 2.0 * PI)),
                Some(v) => {
                    let xs = v.get_ref();
                    if xs.len() != 2 || !(xs[1] > xs[0]) || xs[1] - xs[0] > 360.0 {
                        c.err("`sector` is [start, end] in degrees, with 0 < end − start ≤ 360", span(v));
                        None
                    } else {
                        Some((xs[0].to_radians(), xs[1].to_radians()))
                    }
                }
            };
            let caps = spec.caps.as_ref().is_some_and(|v| *v.get_ref());
            let (center, radius, length, axis, sector) = (center?, radius?, length?, axis?, sector?);
            if caps && (sector.1 - sector.0 - 2.0 * PI).abs() > 1e-9 {
                c.err("`caps` closes a full cylinder only (no `sector`)", spec.caps.as_ref().and_then(span));
                return None;
            }
            if caps {
                let n1 = ((radius / spacing).round() as usize).max(1);
                let n2 = ((length / spacing).round() as usize).max(1);
                let rings = 2 * n1 + n2;
                let r2 = std::f64::consts::FRAC_1_SQRT_2;
                ShellMesh::revolution(center, axis, sector, rings, spacing, move |s| {
                    let k = (s * rings as f64).round() as usize;
                    if k < n1 {
                        (radius * k as f64 / n1 as f64, 0.0, 0.0, -1.0)
                    } else if k == n1 {
                        (radius, 0.0, r2, -r2)
                    } else if k < n1 + n2 {
                        (radius, length * (k - n1) as f64 / n2 as f64, 1.0, 0.0)
                    } else if k == n1 + n2 {
                        (radius, length, r2, r2)
                    } else {
                        (radius * (rings - k) as f64 / n1 as f64, length, 0.0, 1.0)
                    }
                })
            } else {
                let rings = ((length / spacing).round() as usize).max(1);
                ShellMesh::revolution(center, axis, sector, rings, spacing, move |s| (radius, length * s, 1.0, 0.0))
            }
        }
        "sphere" => {
            let center = c.vector(spec.center.as_ref()?, "center");
            let radius = c.positive(spec.radius.as_ref()?, "radius");
            let (center, radius) = (center?, radius?);
            let rings = ((PI * radius / spacing).round() as usize).max(2);
            ShellMesh::revolution(center, 2, (0.0, 2.0 * PI), rings, spacing, move |s| {
                let ph = PI * s;
                (radius * ph.sin(), -radius * ph.cos(), ph.sin(), -ph.cos())
            })
        }
        "hemisphere" => {
            let center = c.vector(spec.center.as_ref()?, "center");
            let radius = c.positive(spec.radius.as_ref()?, "radius");
            let axis = axis_index(c, spec.axis.as_ref()?);
            let (center, radius, axis) = (center?, radius?, axis?);
            let rings = ((0.5 * PI * radius / spacing).round() as usize).max(1);
            ShellMesh::revolution(center, axis, (0.0, 2.0 * PI), rings, spacing, move |s| {
                let ph = 0.5 * PI * s;
                (radius * ph.cos(), radius * ph.sin(), ph.cos(), ph.sin())
            })
        }
        _ => {
            let p = spec.path.as_ref()?;
            let path = c.dir.join(p.get_ref());
            match std::fs::read_to_string(&path) {
                Err(e) => {
                    c.err(format!("cannot read mesh file `{}`: {e}", path.display()), span(p));
                    return None;
                }
                Ok(text) => ShellMesh::from_obj(&text).map_err(|e| match e {
                    sph_shell::mesh::MeshError::Parse { line, message } => {
                        sph_shell::mesh::MeshError::Invalid(format!("{}:{line}: {message}", path.display()))
                    }
                    other => other,
                }),
            }
        }
    };
    match result {
        Ok(m) => Some(m),
        Err(e) => {
            c.err(e.to_string(), span(s));
            None
        }
    }
}

fn number(c: &mut Checker, v: &Option<Spanned<f64>>, default: f64, lo: f64, hi: f64, what: &str) -> Option<f64> {
    match v {
        None => Some(default),
        Some(x) if x.get_ref().is_finite() && (lo..=hi).contains(x.get_ref()) => Some(*x.get_ref()),
        Some(x) => {
            c.err(format!("{what} must be in [{lo}, {hi}], got {}", x.get_ref()), span(x));
            None
        }
    }
}

/// The material and `[body.shell]` table of a shell body.
fn params(
    c: &mut Checker,
    b: &Spanned<BodySpec>,
    m: &MaterialSpec,
    density: f64,
    preset: Option<&ShellPreset>,
) -> Option<(ShellParams, Option<Static>)> {
    let bs = b.get_ref();
    let Some(shell) = &bs.shell else {
        c.err_help(
            format!("shell body `{}` needs a [body.shell] table", bs.name.get_ref()),
            span(b),
            "at least: [body.shell] thickness = 0.01",
        );
        return None;
    };
    let ss = shell.get_ref();
    let young = match &m.young {
        Some(e) => c.positive(e, "young"),
        None => {
            c.err(
                format!("material `{}` of a shell needs `young` (Young's modulus, Pa)", m.name.get_ref()),
                span(&m.name),
            );
            None
        }
    };
    let poisson = number(c, &m.poisson, 0.3, 0.0, 0.499, "poisson");
    let kappa = number(c, &m.shear_factor, 5.0 / 6.0, 1e-3, 1.0, "shear_factor");
    let thickness = c.positive(&ss.thickness, "thickness");
    let ratio = number(
        c,
        &ss.smoothing_ratio,
        preset.and_then(|p| p.smoothing_ratio).unwrap_or(1.0),
        0.9,
        3.0,
        "smoothing_ratio",
    );
    let alpha = number(c, &ss.alpha, 0.1, 0.0, 10.0, "alpha");
    let beta = number(c, &ss.beta, 0.0, 0.0, 10.0, "beta");
    let stab = number(c, &ss.shear_stabilisation, 0.1, 0.0, 10.0, "shear_stabilisation");
    let hourglass = number(c, &ss.hourglass, 0.0, 0.0, 10.0, "hourglass");
    let inertia = match (
        ss.rotary_inertia.as_ref().map(|r| c.one_of(r, &["physical", "auto"], "rotary_inertia")),
        &ss.rotary_inertia_scale,
    ) {
        (Some(None), _) => None,
        (Some(Some(_)), Some(s)) => {
            c.err("give either `rotary_inertia` or `rotary_inertia_scale`, not both", span(s));
            None
        }
        (_, Some(s)) => match *s.get_ref() {
            x if x.is_finite() && x >= 1.0 => Some(RotaryInertia::Scaled(x)),
            x => {
                c.err(format!("rotary_inertia_scale must be ≥ 1, got {x}"), span(s));
                None
            }
        },
        (Some(Some("auto")), None) => Some(RotaryInertia::Auto),
        _ => Some(RotaryInertia::Physical),
    };
    let kinds = ["none", "kinetic", "viscous", "newton"];
    let kind = ss.relaxation.as_ref().map(|r| c.one_of(r, &kinds, "relaxation"));
    if !matches!(kind, Some(Some("newton"))) {
        if let Some(t) = &ss.relaxation_tolerance {
            c.err("`relaxation_tolerance` goes with `relaxation = \"newton\"`", span(t));
        }
        if let Some(t) = &ss.relaxation_load_steps {
            c.err("`relaxation_load_steps` goes with `relaxation = \"newton\"`", span(t));
        }
    }
    let relaxation = match kind {
        None | Some(Some("none")) => {
            if let Some(k) = &ss.relaxation_coefficient {
                c.err("`relaxation_coefficient` needs `relaxation = \"viscous\"`", span(k));
            }
            Some(None)
        }
        Some(Some("kinetic")) => {
            if let Some(k) = &ss.relaxation_coefficient {
                c.err("kinetic relaxation takes no coefficient", span(k));
            }
            Some(Some(Static::Relax(Relaxation::Kinetic)))
        }
        Some(Some("newton")) => {
            if let Some(k) = &ss.relaxation_coefficient {
                c.err("newton relaxation takes no coefficient", span(k));
            }
            let levels = match &ss.relaxation_load_steps {
                None => Some(1),
                Some(k) => match *k.get_ref() {
                    x if (1..=10_000).contains(&x) => Some(x as u32),
                    x => {
                        c.err(format!("relaxation_load_steps must be in 1 … 10000, got {x}"), span(k));
                        None
                    }
                },
            };
            let tol = match &ss.relaxation_tolerance {
                None => Some((NEWTON_TOLERANCE, false)),
                Some(t) => match *t.get_ref() {
                    x if x > 0.0 && x < 1.0 => Some((x, true)),
                    x => {
                        c.err(format!("relaxation_tolerance must be in (0, 1), got {x}"), span(t));
                        None
                    }
                },
            };
            match (tol, levels) {
                (Some((tolerance, stop)), Some(levels)) => Some(Some(Static::Newton { tolerance, stop, levels })),
                _ => None,
            }
        }
        Some(Some(_)) => match &ss.relaxation_coefficient {
            Some(k) => c.positive(k, "relaxation_coefficient").map(|k| Some(Static::Relax(Relaxation::Viscous(k)))),
            None => {
                c.err("viscous relaxation needs `relaxation_coefficient` (1/s)", ss.relaxation.as_ref().and_then(span));
                None
            }
        },
        Some(None) => None,
    };
    let relaxation = relaxation?;
    let dynamic = matches!(relaxation, Some(Static::Relax(_)));
    let masses = match &ss.relaxation_masses {
        None => dynamic,
        Some(v) if *v.get_ref() && !dynamic => {
            c.err("`relaxation_masses` needs `relaxation = \"kinetic\"` or `\"viscous\"`", span(v));
            false
        }
        Some(v) => *v.get_ref(),
    };
    let material = ShellMaterial { density, young: young?, poisson: poisson?, shear_factor: kappa? };
    let mut p = ShellParams::new(material, thickness?);
    p.stress_points = match &ss.stress_points {
        Some(v) => *v.get_ref(),
        None => preset.and_then(|p| p.stress_points).unwrap_or(true),
    };
    p.smoothing_ratio = ratio?;
    p.alpha = alpha?;
    p.beta = beta?;
    p.shear_stabilisation = stab?;
    p.rotary_inertia = inertia?;
    p.relaxation_masses = masses;
    p.hourglass = hourglass?;
    Some((p, relaxation))
}

/// Components named in a shell boundary's `fix`: translations and rotations.
fn shell_fix(c: &mut Checker, fix: &Spanned<Vec<Spanned<String>>>) -> Option<([bool; 3], [bool; 3])> {
    const NAMES: &[&str] =
        &["x", "y", "z", "rx", "ry", "rz", "all", "clamped", "pinned", "symmetry_x", "symmetry_y", "symmetry_z"];
    if fix.get_ref().is_empty() {
        c.err(format!("`fix` needs at least one of {}", NAMES.join(", ")), span(fix));
        return None;
    }
    let (mut t, mut r) = ([false; 3], [false; 3]);
    for f in fix.get_ref() {
        match c.one_of(f, NAMES, "component")? {
            "x" => t[0] = true,
            "y" => t[1] = true,
            "z" => t[2] = true,
            "rx" => r[0] = true,
            "ry" => r[1] = true,
            "rz" => r[2] = true,
            "all" | "pinned" => t = [true; 3],
            "clamped" => {
                t = [true; 3];
                r = [true; 3];
            }
            sym => {
                // a symmetry plane normal to axis k: no motion across it, no rotation about the in-plane axes
                let k = match sym {
                    "symmetry_x" => 0,
                    "symmetry_y" => 1,
                    _ => 2,
                };
                t[k] = true;
                r[(k + 1) % 3] = true;
                r[(k + 2) % 3] = true;
            }
        }
    }
    Some((t, r))
}

/// Builds a shell body (particles, frames) and what its stages need.
pub(super) fn body(
    c: &mut Checker,
    b: &Spanned<BodySpec>,
    m: &MaterialSpec,
    density: f64,
    spacing: f64,
    id: usize,
    dim: usize,
    max_particles: usize,
    preset: Option<&ShellPreset>,
) -> Option<(Body, ShellBuild)> {
    let bs = b.get_ref();
    if dim != 3 {
        c.err("shell bodies exist in 3-D scenes only", span(&bs.kind));
        return None;
    }
    refuse_fluid_keys(c, bs);
    refuse_fluid_material_keys(c, m, bs);
    let p = params(c, b, m, density, preset);
    let mesh = mesh(c, &bs.shape, spacing, max_particles);
    let velocity = match &bs.velocity {
        Some(v) => c.vector(v, "velocity"),
        None => Some(Vec3::zeros()),
    };
    let ((params, relaxation), mesh, velocity) = (p?, mesh?, velocity?);
    let mut body = match shell_body(bs.name.get_ref(), &mesh, spacing, &params) {
        Ok(b) => b,
        Err(e) => {
            c.err(e.to_string(), span(&bs.shape));
            return None;
        }
    };
    body.fixed = bs.fixed;
    initial_velocities(c, bs, &mut body.particles, velocity, dim);
    let mut supports = Vec::new();
    for (k, bc) in bs.boundary.iter().enumerate() {
        let bcs = bc.get_ref();
        let Ok(region) = boundary_region(c, &bcs.region) else {
            continue;
        };
        let Some((t, r)) = shell_fix(c, &bcs.fix) else {
            continue;
        };
        let selection = select(&body.particles.position, region, dim);
        if selection.count(body.particles.len()) == 0 {
            c.err("this boundary region contains no particle of the body", bcs.region.as_ref().and_then(span));
            continue;
        }
        let mut s = ShellSupport::new(format!("support[{k}]:{}", bs.name.get_ref()), id, selection, t, r);
        match (&bcs.velocity, &bcs.displacement) {
            (Some(v), Some(d)) => {
                c.err("give a boundary either `velocity` or `displacement`, not both", span(d));
                let _ = v;
            }
            (Some(v), None) => {
                if let Some(v) = c.vector(v, "velocity") {
                    s.velocity = v;
                }
                if let Some(rv) = &bcs.rotation {
                    c.err(
                        "give a prescribed `rotation` with `displacement` (both ramped), not with `velocity`",
                        span(rv),
                    );
                } else if let Some(r) = &bcs.ramp {
                    c.err("`ramp` goes with `displacement` or `rotation`", span(r));
                }
            }
            (None, Some(d)) => {
                let ramp = ramp(c, &bcs.ramp, &bcs.ramp_time);
                match (c.vector(d, "displacement"), ramp) {
                    (Some(d), Some(Ramp::Linear { duration } | Ramp::Smooth { duration })) => {
                        s.velocity = d / duration;
                        s.ramp = ramp;
                    }
                    (Some(_), Some(Ramp::Step)) => {
                        c.err("a prescribed displacement needs a `linear` or `smooth` ramp and `ramp_time`", span(d))
                    }
                    _ => {}
                }
            }
            (None, None) => {}
        }
        if let Some(rv) = &bcs.rotation {
            let ramp = ramp(c, &bcs.ramp, &bcs.ramp_time);
            match (c.vector(rv, "rotation"), ramp) {
                (Some(th), Some(Ramp::Linear { duration } | Ramp::Smooth { duration })) => {
                    if let Some(a) = (0..3).find(|&a| th[a] != 0.0 && !r[a]) {
                        let axis = ["x", "y", "z"][a];
                        c.err_help(
                            format!("a prescribed rotation about {axis} needs that component held"),
                            span(rv),
                            format!("add \"r{axis}\" (or \"clamped\") to this boundary's `fix`"),
                        );
                    } else if let Some(i) = drilling(&body, &s.selection, th) {
                        c.err(
                            format!(
                                "the prescribed rotation is about the shell's normal at particle {i} (a drilling \
                                 rotation, not a degree of freedom of this shell)"
                            ),
                            span(rv),
                        );
                    } else {
                        s.angular_velocity = th / duration;
                        s.ramp = ramp;
                    }
                }
                (Some(_), Some(Ramp::Step)) => {
                    c.err("a prescribed rotation needs a `linear` or `smooth` ramp and `ramp_time`", span(rv))
                }
                _ => {}
            }
        }
        supports.push(s);
    }
    Some((body, ShellBuild { id, params, relaxation, supports, at: span(b) }))
}

impl ShellBuild {
    /// This body's entry of the per-body ramp end times.
    pub(super) fn ramp_end(&self, per_body: &[f64]) -> f64 {
        per_body[self.id]
    }
}

/// The first selected particle at which the rotation vector `th` lies along the shell's normal (within 1°).
fn drilling(body: &Body, sel: &Selection, th: Vec3) -> Option<usize> {
    let d = body.get::<sph_shell::shell::ShellData>()?;
    let t = th.try_normalize(0.0)?;
    sel.indices(body.particles.len()).into_iter().find(|&i| t.dot(&d.normal0[i]).abs() > (1f64.to_radians()).cos())
}

/// The internal-force stage of a shell body (scheduled before the loads).
pub(super) fn internal_stage(c: &mut Checker, world: &World, sb: &ShellBuild, stages: &mut Vec<Box<dyn Stage>>) {
    match ShellStage::new(world, sb.id, sb.params.clone()) {
        Ok(s) => stages.push(Box::new(s)),
        Err(e) => c.err(format!("shell body `{}`: {e}", world.bodies[sb.id].name), sb.at.clone()),
    }
}

/// Relaxation and supports of a shell body (scheduled after every load). `ramp_end`: the time at which every
/// load on the body has its final value (a Newton solve waits for it).
pub(super) fn support_stages(
    c: &mut Checker,
    world: &World,
    sb: ShellBuild,
    ramp_end: f64,
    stages: &mut Vec<Box<dyn Stage>>,
) {
    if let Some(Static::Relax(r)) = sb.relaxation {
        stages.push(Box::new(ShellRelaxation::new(world, sb.id, r, &sb.params)));
    }
    let factor = sb.params.inplane_mass_factor(world.bodies[sb.id].spacing);
    let dynamic = matches!(sb.relaxation, Some(Static::Relax(_)));
    let newton = match sb.relaxation {
        // after the supports: it reads the residual they leave
        Some(Static::Newton { tolerance, stop, levels }) => {
            match ShellNewton::new(world, sb.id, &sb.params, &sb.supports, ramp_end, tolerance, stop) {
                Ok(s) => Some(s.with_load_levels(levels)),
                Err(e) => {
                    c.err(format!("shell body `{}`: {e}", world.bodies[sb.id].name), sb.at.clone());
                    None
                }
            }
        }
        _ => None,
    };
    for mut s in sb.supports {
        s.inplane_mass_factor = if dynamic { factor } else { 1.0 };
        stages.push(Box::new(s));
    }
    if let Some(s) = newton {
        stages.push(Box::new(s));
    }
}

/// A `force`, `moment` or `pressure` load on a shell body, and the duration of its ramp.
pub(super) fn load(
    c: &mut Checker,
    world: &World,
    body: usize,
    ls: &LoadSpec,
    k: usize,
) -> Option<(Box<dyn Stage>, f64)> {
    let b = &world.bodies[body];
    let kind = ls.kind.get_ref().as_str();
    if b.kind != BodyKind::Shell {
        c.err(format!("`{kind}` loads act on shell bodies; `{}` is a {} body", b.name, b.kind.name()), span(&ls.kind));
        return None;
    }
    let name = ls.name.as_ref().map(|n| n.get_ref().clone()).unwrap_or_else(|| format!("load[{k}]"));
    let ramp = ramp(c, &ls.ramp, &ls.ramp_time);
    if kind == "pressure" {
        if let Some(v) = &ls.value {
            c.err("a pressure load takes `pressure` (Pa), not `value`", span(v));
        }
        if let Some(r) = &ls.region {
            c.err("a pressure load acts on the whole shell (no `region`)", span(r));
        }
        let Some(p) = &ls.pressure else {
            c.err("a pressure load needs `pressure` (Pa; positive pushes along the normal)", span(&ls.kind));
            return None;
        };
        let pv = *p.get_ref();
        if !pv.is_finite() {
            c.err("pressure must be finite", span(p));
            return None;
        }
        let ramp = ramp?;
        return Some((Box::new(ShellPressure::new(name, body, pv, ramp)), ramp.duration()));
    }
    if let Some(p) = &ls.pressure {
        c.err("`pressure` belongs to loads of kind \"pressure\"", span(p));
    }
    let Some(v) = &ls.value else {
        c.err(format!("a {kind} load needs `value` (the total {kind} vector)"), span(&ls.kind));
        return None;
    };
    let value = c.vector(v, "value");
    let region = match &ls.region {
        Some(r) => Some(c.region(r)?),
        None => None,
    };
    let selection = select(&b.particles.position, region, 3);
    if selection.count(b.particles.len()) == 0 {
        c.err("this load's region contains no particle of the body", ls.region.as_ref().and_then(span));
        return None;
    }
    let (value, ramp) = (value?, ramp?);
    let (force, moment) = if kind == "force" { (value, Vec3::zeros()) } else { (Vec3::zeros(), value) };
    let ratio = b.smoothing_length / b.spacing;
    match ShellPointLoad::new(world, name, body, &selection, force, moment, ramp, ratio) {
        Ok(l) => Some((Box::new(l), ramp.duration())),
        Err(e) => {
            c.err(e.to_string(), span(&ls.kind));
            None
        }
    }
}
