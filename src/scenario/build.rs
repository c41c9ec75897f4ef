//! Semantic checks and construction: from a parsed [`ScenarioSpec`] to a runnable scene. Diagnostics are
//! collected (not only the first) and each points at its key.

use super::diag::{Diagnostic, ScenarioError};
use super::schema::*;
use super::shapes::{Shape, SHAPE_TYPES};
use crate::probe::{Probe, ProbeKind, Reduction};
use crate::scene::Scene;
use sph_core::ballistic::{Damping, FixedComponents, Gravity, Load, LoadKind, Plane, Ramp, Selection};
use sph_core::kernel::{Kernel, KernelKind};
use sph_core::motion::PrescribedMotion;
use sph_core::particles::ParticleSet;
use sph_core::schedule::{Schedule, TimeStepPolicy};
use sph_core::stage::Stage;
use sph_core::world::{Body, BodyKind, World};
use sph_core::Vec3;
use sph_fsi::eos::{Eos, EosKind, Tension};
use sph_fsi::fluid::{FluidData, FluidParams, FluidStage, WallData};
use std::ops::Range;
use std::path::{Path, PathBuf};
use toml::Spanned;

mod shell;

use super::presets::{self, Preset};

/// The `quality` presets (see [`super::presets`]): a spacing multiplier and knob defaults from the
/// speed/accuracy study.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Quality {
    Draft,
    Standard,
    Fine,
}

impl Quality {
    /// The preset's values (compiled in from `src/scenario/presets.toml`).
    pub fn preset(self) -> &'static Preset {
        presets::preset(self.name()).expect("every quality has a preset")
    }
    pub fn name(self) -> &'static str {
        match self {
            Quality::Draft => "draft",
            Quality::Standard => "standard",
            Quality::Fine => "fine",
        }
    }
}

impl Settings {
    /// The preset the scenario's `quality` names, if it names one.
    pub fn preset(&self) -> Option<&'static Preset> {
        self.quality.map(Quality::preset)
    }
}

/// The largest Courant factor a scene with shell bodies accepts (measured: 0.7 stable on every shell case of the
/// speed/accuracy study, 0.8 unstable on the cantilever under kinetic relaxation, which hid the growth).
pub const SHELL_MAX_COURANT: f64 = 0.7;

/// The `[simulation]` table, checked.
#[derive(Clone, Debug, PartialEq)]
pub struct Settings {
    pub name: String,
    pub dim: usize,
    pub end_time: f64,
    pub output_interval: f64,
    pub series_interval: f64,
    pub policy: TimeStepPolicy,
    /// 0 = all cores.
    pub threads: usize,
    /// The scenario's `quality`; without one the built-in defaults hold and no preset applies.
    pub quality: Option<Quality>,
    pub gravity: Vec3,
    pub kernel: KernelKind,
    pub smoothing_ratio: f64,
    pub max_particles: usize,
}

/// Bodies kinds this version can simulate.
const IMPLEMENTED_KINDS: &[BodyKind] = &[BodyKind::Particles, BodyKind::Fluid, BodyKind::Wall, BodyKind::Shell];

struct Checker<'a> {
    diags: Vec<Diagnostic>,
    dim: usize,
    dir: &'a Path,
}

fn span<T>(s: &Spanned<T>) -> Option<Range<usize>> {
    Some(s.span())
}

impl Checker<'_> {
    fn err(&mut self, msg: impl Into<String>, at: Option<Range<usize>>) {
        self.diags.push(Diagnostic::new(msg, at));
    }
    fn err_help(&mut self, msg: impl Into<String>, at: Option<Range<usize>>, help: impl Into<String>) {
        self.diags.push(Diagnostic::new(msg, at).with_help(help));
    }

    /// A finite number > 0.
    fn positive(&mut self, v: &Spanned<f64>, what: &str) -> Option<f64> {
        let x = *v.get_ref();
        if x.is_finite() && x > 0.0 {
            Some(x)
        } else {
            self.err(format!("{what} must be a positive number, got {x}"), span(v));
            None
        }
    }

    /// A vector of exactly `dim` finite numbers (z = 0 in 2-D).
    fn vector(&mut self, v: &Numbers, what: &str) -> Option<Vec3> {
        let xs = v.get_ref();
        if xs.len() != self.dim {
            self.err(
                format!("{what} needs {} components in a {}-D scene, got {}", self.dim, self.dim, xs.len()),
                span(v),
            );
            return None;
        }
        if xs.iter().any(|x| !x.is_finite()) {
            self.err(format!("{what} must be finite"), span(v));
            return None;
        }
        Some(Vec3::new(xs[0], xs[1], if self.dim == 3 { xs[2] } else { 0.0 }))
    }

    fn region(&mut self, r: &Spanned<RegionSpec>) -> Option<(Vec3, Vec3)> {
        let spec = r.get_ref();
        let (lo, hi) = (self.vector(&spec.min, "region min"), self.vector(&spec.max, "region max"));
        let (lo, hi) = (lo?, hi?);
        if (0..self.dim).any(|a| hi[a] < lo[a]) {
            self.err("region max must not be below min on any axis", span(r));
            return None;
        }
        Some((lo, hi))
    }

    fn one_of<'n>(&mut self, v: &Spanned<String>, names: &[&'n str], what: &str) -> Option<&'n str> {
        match names.iter().find(|n| **n == v.get_ref().as_str()) {
            Some(n) => Some(*n),
            None => {
                self.err_help(
                    format!("unknown {what} `{}`", v.get_ref()),
                    span(v),
                    format!("expected one of: {}", names.join(", ")),
                );
                None
            }
        }
    }
}

/// `fluid` / `shell`: whether the scene has bodies of that family (a preset's knobs apply per family).
fn settings(c: &mut Checker, s: &Spanned<SimulationSpec>, fluid: bool, shell: bool) -> Option<Settings> {
    let s = s.get_ref();
    let quality = match &s.quality {
        None => None,
        Some(q) => match c.one_of(q, &["draft", "standard", "fine"], "quality preset") {
            Some("draft") => Some(Quality::Draft),
            Some("fine") => Some(Quality::Fine),
            Some(_) => Some(Quality::Standard),
            None => None,
        },
    };
    let preset = quality.map(Quality::preset);
    let dim = match &s.dimension {
        None => 3,
        Some(d) if *d.get_ref() == 2 || *d.get_ref() == 3 => *d.get_ref() as usize,
        Some(d) => {
            c.err(format!("dimension must be 2 or 3, got {}", d.get_ref()), span(d));
            3
        }
    };
    c.dim = dim;
    let end_time = c.positive(&s.end_time, "end_time");
    let output_interval = c.positive(&s.output_interval, "output_interval");
    let series_interval = match &s.series_interval {
        Some(v) => c.positive(v, "series_interval"),
        None => output_interval,
    };
    if let (Some(e), Some(o)) = (end_time, output_interval) {
        if o > e {
            c.err(format!("output_interval ({o}) is longer than end_time ({e})"), span(&s.output_interval));
        }
        if e / o > 1e7 {
            c.err(format!("{:.0} output frames requested; raise output_interval", e / o), span(&s.output_interval));
        }
    }
    let courant = match &s.courant {
        None => preset.and_then(|p| p.courant(fluid, shell)).unwrap_or(0.2),
        Some(v) => {
            let x = *v.get_ref();
            if !(x > 0.0 && x <= 1.0) {
                c.err(format!("courant must be in (0, 1], got {x}"), span(v));
            } else if shell && x > SHELL_MAX_COURANT {
                c.err_help(
                    format!("courant {x} is above {SHELL_MAX_COURANT}, the largest a scene with shells accepts"),
                    span(v),
                    "the shell's step limits are wave-speed estimates: 0.7 ran stably on every shell benchmark, \
                     0.8 went unstable on the cantilever (docs/speed-accuracy.md)",
                );
            }
            x
        }
    };
    let max_dt = match &s.max_dt {
        Some(v) => c.positive(v, "max_dt"),
        None => match (output_interval, series_interval) {
            (Some(o), Some(si)) => Some(o.min(si)),
            _ => None,
        },
    };
    let min_dt = match &s.min_dt {
        Some(v) => c.positive(v, "min_dt"),
        None => end_time.map(|e| e * 1e-12),
    };
    let policy = match &s.dt {
        Some(v) => {
            if s.courant.is_some() {
                c.err("give either a fixed `dt` or a `courant` factor, not both", span(v));
            }
            c.positive(v, "dt").map(|dt| TimeStepPolicy::Fixed { dt })
        }
        None => {
            Some(TimeStepPolicy::Adaptive { courant, max_dt: max_dt.unwrap_or(1.0), min_dt: min_dt.unwrap_or(0.0) })
        }
    };
    if let (Some(TimeStepPolicy::Fixed { dt }), Some(e)) = (&policy, end_time) {
        if e / dt > 1e10 {
            c.err(
                format!("a fixed dt of {dt:e} s means {:.1e} steps to end_time", e / dt),
                s.dt.as_ref().and_then(span),
            );
        }
    }
    let threads = match &s.threads {
        None => 0,
        Some(t) if (0..=4096).contains(t.get_ref()) => *t.get_ref() as usize,
        Some(t) => {
            c.err(format!("threads must be between 0 (all cores) and 4096, got {}", t.get_ref()), span(t));
            0
        }
    };
    let gravity = match &s.gravity {
        None => Some(Vec3::zeros()),
        Some(g) => c.vector(g, "gravity"),
    };
    let kernel = match &s.kernel {
        None => preset
            .filter(|_| fluid)
            .and_then(|p| p.fluid.kernel.as_deref())
            .and_then(KernelKind::from_name)
            .unwrap_or(KernelKind::CubicSpline),
        Some(k) => c
            .one_of(k, &["cubic_spline", "wendland_c2"], "kernel")
            .and_then(KernelKind::from_name)
            .unwrap_or(KernelKind::CubicSpline),
    };
    let smoothing_ratio = match &s.smoothing_ratio {
        None => Some(1.3),
        Some(v) => {
            let x = *v.get_ref();
            if !(0.5..=4.0).contains(&x) {
                c.err(format!("smoothing_ratio (h / spacing) must be in [0.5, 4], got {x}"), span(v));
                None
            } else {
                Some(x)
            }
        }
    };
    let max_particles = match &s.max_particles {
        None => 50_000_000,
        Some(v) if *v.get_ref() > 0 => *v.get_ref() as usize,
        Some(v) => {
            c.err("max_particles must be positive", span(v));
            1
        }
    };
    Some(Settings {
        name: s.name.as_ref().map(|n| n.get_ref().clone()).unwrap_or_default(),
        dim,
        end_time: end_time?,
        output_interval: output_interval?,
        series_interval: series_interval?,
        policy: policy?,
        threads,
        quality,
        gravity: gravity?,
        kernel,
        smoothing_ratio: smoothing_ratio?,
        max_particles,
    })
}

/// The keys of a shape table that are present, with their spans.
fn shape_keys(spec: &ShapeSpec) -> [(&'static str, Option<Range<usize>>); 16] {
    [
        ("min", spec.min.as_ref().map(|v| v.span())),
        ("max", spec.max.as_ref().map(|v| v.span())),
        ("center", spec.center.as_ref().map(|v| v.span())),
        ("radius", spec.radius.as_ref().map(|v| v.span())),
        ("axis", spec.axis.as_ref().map(|v| v.span())),
        ("length", spec.length.as_ref().map(|v| v.span())),
        ("position", spec.position.as_ref().map(|v| v.span())),
        ("path", spec.path.as_ref().map(|v| v.span())),
        ("layers", spec.layers.as_ref().map(|v| v.span())),
        ("open", spec.open.as_ref().map(|v| v.span())),
        ("corner", spec.corner.as_ref().map(|v| v.span())),
        ("edges", spec.edges.as_ref().map(|v| v.span())),
        ("width", spec.width.as_ref().map(|v| v.span())),
        ("twist", spec.twist.as_ref().map(|v| v.span())),
        ("sector", spec.sector.as_ref().map(|v| v.span())),
        ("caps", spec.caps.as_ref().map(|v| v.span())),
    ]
}

fn shape(c: &mut Checker, s: &Spanned<ShapeSpec>) -> Option<Shape> {
    let spec = s.get_ref();
    let kind = c.one_of(&spec.kind, SHAPE_TYPES, "shape type")?;
    let need = |c: &mut Checker, key: &str, present: bool| {
        if !present {
            c.err(format!("shape type `{kind}` needs the key `{key}`"), span(s));
        }
        present
    };
    // keys that this type does not use are refused, so a typo'd combination is not silently ignored
    let used: &[&str] = match kind {
        "box" => &["min", "max"],
        "sphere" => &["center", "radius"],
        "cylinder" => &["center", "radius", "axis", "length"],
        "point" => &["position"],
        "container" => &["min", "max", "layers", "open"],
        _ => &["path"],
    };
    let present = shape_keys(spec);
    for (key, sp) in present {
        if let Some(sp) = sp {
            if !used.contains(&key) {
                c.err(format!("shape type `{kind}` does not use `{key}`"), Some(sp));
            }
        }
    }
    match kind {
        "box" => {
            if !(need(c, "min", spec.min.is_some()) & need(c, "max", spec.max.is_some())) {
                return None;
            }
            let min = c.vector(spec.min.as_ref()?, "min");
            let max = c.vector(spec.max.as_ref()?, "max");
            let (min, max) = (min?, max?);
            if (0..c.dim).any(|a| max[a] <= min[a]) {
                c.err("box max must exceed min on every axis", span(s));
                return None;
            }
            Some(Shape::Box { min, max })
        }
        "sphere" => {
            if !(need(c, "center", spec.center.is_some()) & need(c, "radius", spec.radius.is_some())) {
                return None;
            }
            let center = c.vector(spec.center.as_ref()?, "center");
            let radius = c.positive(spec.radius.as_ref()?, "radius");
            Some(Shape::Sphere { center: center?, radius: radius? })
        }
        "cylinder" => {
            if c.dim == 2 {
                c.err("cylinders exist in 3-D scenes only (use a box in 2-D)", span(&spec.kind));
                return None;
            }
            let ok = need(c, "center", spec.center.is_some())
                & need(c, "radius", spec.radius.is_some())
                & need(c, "axis", spec.axis.is_some())
                & need(c, "length", spec.length.is_some());
            if !ok {
                return None;
            }
            let center = c.vector(spec.center.as_ref()?, "center");
            let radius = c.positive(spec.radius.as_ref()?, "radius");
            let length = c.positive(spec.length.as_ref()?, "length");
            let axis = c.one_of(spec.axis.as_ref()?, &["x", "y", "z"], "axis").map(|a| match a {
                "x" => 0,
                "y" => 1,
                _ => 2,
            });
            Some(Shape::Cylinder { center: center?, axis: axis?, radius: radius?, length: length? })
        }
        "point" => {
            if !need(c, "position", spec.position.is_some()) {
                return None;
            }
            Some(Shape::Point { position: c.vector(spec.position.as_ref()?, "position")? })
        }
        "container" => {
            if !(need(c, "min", spec.min.is_some()) & need(c, "max", spec.max.is_some())) {
                return None;
            }
            let min = c.vector(spec.min.as_ref()?, "min");
            let max = c.vector(spec.max.as_ref()?, "max");
            let layers = match &spec.layers {
                None => Some(3),
                Some(l) if (1..=20).contains(l.get_ref()) => Some(*l.get_ref() as usize),
                Some(l) => {
                    c.err("layers must be between 1 and 20", span(l));
                    None
                }
            };
            let mut open = [[false; 2]; 3];
            let faces = ["-x", "+x", "-y", "+y", "-z", "+z"];
            for f in spec.open.as_ref().map(|o| o.get_ref().as_slice()).unwrap_or(&[]) {
                if let Some(face) = c.one_of(f, &faces[..2 * c.dim], "face") {
                    let k = faces.iter().position(|x| *x == face).unwrap_or(0);
                    open[k / 2][k % 2] = true;
                }
            }
            let (min, max) = (min?, max?);
            if (0..c.dim).any(|a| max[a] <= min[a]) {
                c.err("container max must exceed min on every axis", span(s));
                return None;
            }
            Some(Shape::Container { min, max, layers: layers?, open })
        }
        _ => {
            if !need(c, "path", spec.path.is_some()) {
                return None;
            }
            let p = spec.path.as_ref()?;
            let path = c.dir.join(p.get_ref());
            if !path.is_file() {
                c.err(format!("point file `{}` not found", path.display()), span(p));
                return None;
            }
            Some(Shape::File { path })
        }
    }
}

fn fix_mask(c: &mut Checker, fix: &Spanned<Vec<Spanned<String>>>) -> Option<[bool; 3]> {
    let mut mask = [false; 3];
    if fix.get_ref().is_empty() {
        c.err("`fix` needs at least one of \"x\", \"y\", \"z\", \"all\"", span(fix));
        return None;
    }
    for f in fix.get_ref() {
        match c.one_of(f, &["x", "y", "z", "all"], "component")? {
            "x" => mask[0] = true,
            "y" => mask[1] = true,
            "z" => mask[2] = true,
            _ => mask = [true; 3],
        }
    }
    if c.dim == 2 {
        mask[2] = false;
    }
    Some(mask)
}

/// A load's time ramp from its `ramp` and `ramp_time` keys (a step when absent).
fn ramp(c: &mut Checker, ramp: &Option<Spanned<String>>, ramp_time: &Option<Spanned<f64>>) -> Option<Ramp> {
    match ramp.as_ref().map(|r| c.one_of(r, &["step", "linear", "smooth"], "ramp")) {
        None | Some(Some("step")) => Some(Ramp::Step),
        Some(None) => None,
        Some(Some(shape)) => match ramp_time {
            None => {
                c.err(format!("a `{shape}` ramp needs `ramp_time`"), ramp.as_ref().and_then(span));
                None
            }
            Some(t) => c.positive(t, "ramp_time").map(|duration| {
                if shape == "linear" {
                    Ramp::Linear { duration }
                } else {
                    Ramp::Smooth { duration }
                }
            }),
        },
    }
}

/// Every particle at `velocity`, then the `[[body.initial]]` velocities of the particles in their regions.
fn initial_velocities(c: &mut Checker, bs: &BodySpec, particles: &mut ParticleSet, velocity: Vec3, dim: usize) {
    particles.velocity.iter_mut().for_each(|v| *v = velocity);
    for init in &bs.initial {
        let (Some(region), Some(v)) =
            (c.region(&init.get_ref().region), c.vector(&init.get_ref().velocity, "velocity"))
        else {
            continue;
        };
        match select(&particles.position, Some(region), dim) {
            Selection::Indices(idx) if !idx.is_empty() => idx.iter().for_each(|&i| particles.velocity[i as usize] = v),
            _ => c.err("this region contains no particle of the body", span(&init.get_ref().region)),
        }
    }
}

/// An error `message(key)` at each of `keys` the scenario gave (keys that do not apply where they stand).
fn refuse_keys<const N: usize>(
    c: &mut Checker,
    keys: [(&str, Option<Range<usize>>); N],
    message: impl Fn(&str) -> String,
) {
    for (key, sp) in keys {
        if sp.is_some() {
            c.err(message(key), sp);
        }
    }
}

/// A wall body's `motion` (None without one, or when it is invalid: reported). A wall is moved by its motion
/// only: an initial `velocity` or `[[body.initial]]` on a wall would be silently ignored, so they are refused.
fn wall_motion(c: &mut Checker, bs: &BodySpec, id: usize) -> Option<(PrescribedMotion, Range<usize>)> {
    let help = "a wall stays where it is unless it has `motion = { velocity = [...], start = ..., stop = ... }`";
    if let Some(v) = &bs.velocity {
        c.err_help("a wall body does not move by an initial `velocity`", span(v), help);
    }
    if let Some(i) = bs.initial.first() {
        c.err_help("a wall body takes no `[[body.initial]]` velocities", span(i), help);
    }
    let spec = bs.motion.as_ref()?;
    let m = spec.get_ref();
    let velocity = c.vector(&m.velocity, "motion velocity");
    let start = match &m.start {
        None => Some(0.0),
        Some(s) if s.get_ref().is_finite() && *s.get_ref() >= 0.0 => Some(*s.get_ref()),
        Some(s) => {
            c.err(format!("motion start must be a time ≥ 0, got {}", s.get_ref()), span(s));
            None
        }
    };
    let stop = match &m.stop {
        None => Some(f64::INFINITY),
        Some(s) => c.positive(s, "motion stop"),
    };
    let (velocity, start, stop) = (velocity?, start?, stop?);
    if stop <= start {
        c.err(format!("motion stop ({stop}) must come after its start ({start})"), m.stop.as_ref().and_then(span));
        return None;
    }
    let name = format!("motion:{}", bs.name.get_ref());
    Some((PrescribedMotion::new(id, velocity, start, stop, name), m.velocity.span()))
}

/// Errors for the fluid-only keys on a body of another kind.
fn refuse_fluid_keys(c: &mut Checker, bs: &BodySpec) {
    let keys = [
        ("walls", bs.walls.as_ref().map(|v| v.span())),
        ("no_slip", bs.no_slip.as_ref().map(|v| v.span())),
        ("wall_function", bs.wall_function.as_ref().map(|v| v.span())),
        ("wall_contact", bs.wall_contact.as_ref().map(|v| v.span())),
        ("domain", bs.domain.as_ref().map(|v| v.span())),
        ("hydrostatic", bs.hydrostatic.as_ref().map(|v| v.span())),
    ];
    refuse_keys(c, keys, |key| format!("`{key}` applies to fluid bodies only"));
}

/// Errors for the fluid-only numerical switches of a material used by a body of another kind (physical
/// properties such as `sound_speed` may be shared; a switch that would silently do nothing may not).
fn refuse_fluid_material_keys(c: &mut Checker, m: &MaterialSpec, bs: &BodySpec) {
    if let Some(v) = &m.gradient_correction {
        c.err_help(
            format!(
                "`gradient_correction` of material `{}` applies to fluids only, and body `{}` is a {}",
                m.name.get_ref(),
                bs.name.get_ref(),
                bs.kind.get_ref()
            ),
            span(v),
            "give the fluid its own material",
        );
    }
}

/// A boundary's optional `region`: `Ok(None)` for the whole body, `Err` when it is invalid (already reported).
fn boundary_region(c: &mut Checker, region: &Option<Spanned<RegionSpec>>) -> Result<Option<(Vec3, Vec3)>, ()> {
    match region {
        Some(r) => c.region(r).map(Some).ok_or(()),
        None => Ok(None),
    }
}

fn select(positions: &[Vec3], region: Option<(Vec3, Vec3)>, dim: usize) -> Selection {
    match region {
        None => Selection::All,
        Some((lo, hi)) => Selection::Indices(
            positions
                .iter()
                .enumerate()
                .filter(|(_, p)| (0..dim).all(|a| p[a] >= lo[a] && p[a] <= hi[a]))
                .map(|(i, _)| i as u32)
                .collect(),
        ),
    }
}

/// Checks everything and builds the scene. Nothing is written anywhere.
pub fn build(spec: ScenarioSpec, text: &str, path: &Path) -> Result<Scene, ScenarioError> {
    let dir = path.parent().map(Path::to_path_buf).unwrap_or_else(|| PathBuf::from("."));
    let mut c = Checker { diags: Vec::new(), dim: 3, dir: &dir };
    let fail = |c: Checker| ScenarioError::new(path, text, c.diags);

    let has = |k: &str| spec.body.iter().any(|b| b.get_ref().kind.get_ref() == k);
    let settings = settings(&mut c, &spec.simulation, has("fluid"), has("shell"));

    // materials
    let mut materials: Vec<(String, f64, &MaterialSpec)> = Vec::new();
    for m in &spec.material {
        let m = m.get_ref();
        if materials.iter().any(|(n, _, _)| n == m.name.get_ref()) {
            c.err(format!("material `{}` is defined twice", m.name.get_ref()), span(&m.name));
        }
        let d = c.positive(&m.density, "density").unwrap_or(1.0);
        materials.push((m.name.get_ref().clone(), d, m));
    }

    if spec.body.is_empty() {
        c.err_help("the scenario has no body", span(&spec.simulation), "add a [[body]] table");
    }
    let Some(settings) = settings else {
        return Err(fail(c));
    };
    let dim = settings.dim;

    // bodies
    let mut world = World::new(dim);
    let mut stages_bc: Vec<Box<dyn Stage>> = Vec::new();
    let mut fluids: Vec<(usize, FluidParams, &BodySpec)> = Vec::new();
    // wall bodies with a prescribed motion: (stage, span of its velocity)
    let mut motions: Vec<(PrescribedMotion, Range<usize>)> = Vec::new();
    let mut shells: Vec<shell::ShellBuild> = Vec::new();
    let no_mat = no_material();
    let mut total = 0usize;
    for b in &spec.body {
        let bs = b.get_ref();
        let name = bs.name.get_ref().clone();
        if name.is_empty() || name.contains('/') {
            c.err("body names must be non-empty and contain no `/`", span(&bs.name));
        }
        if world.body_id(&name).is_some() {
            c.err(format!("body `{name}` is defined twice"), span(&bs.name));
            continue;
        }
        let kind_names: Vec<&str> = BodyKind::ALL.iter().map(|k| k.name()).collect();
        let kind = c.one_of(&bs.kind, &kind_names, "body kind").and_then(BodyKind::from_name);
        if let Some(k) = kind {
            if !IMPLEMENTED_KINDS.contains(&k) {
                c.err_help(
                    format!("body kind `{}` is not available in this version of fissure", k.name()),
                    span(&bs.kind),
                    "available kinds: particles, fluid, wall, shell",
                );
            }
        }
        if let (Some(k), Some(m)) = (kind, &bs.motion) {
            if k != BodyKind::Wall {
                c.err("`motion` applies to wall bodies only (other bodies move by their physics)", span(m));
            }
        }
        let material = match &bs.material {
            Some(m) => materials.iter().find(|(n, _, _)| n == m.get_ref()).map(|(_, d, spec)| (*d, *spec)).ok_or(m),
            None if kind == Some(BodyKind::Wall) => Ok((1.0, &no_mat)),
            None => {
                c.err(format!("a `{}` body needs a `material`", bs.kind.get_ref()), span(b));
                continue;
            }
        };
        let density = match material {
            Ok((d, _)) => Some(d),
            Err(m) => {
                let known: Vec<&str> = materials.iter().map(|(n, _, _)| n.as_str()).collect();
                c.err_help(
                    format!("no [[material]] named `{}`", m.get_ref()),
                    span(m),
                    if known.is_empty() {
                        "no materials are defined".to_string()
                    } else {
                        format!("defined materials: {}", known.join(", "))
                    },
                );
                None
            }
        };
        let spacing =
            c.positive(&bs.spacing, "spacing").map(|s| s * settings.preset().map_or(1.0, |p| p.spacing_factor));
        if kind == Some(BodyKind::Shell) || bs.shell.is_some() {
            if let (Some(BodyKind::Shell), Some(density), Some(spacing), Ok((_, mspec))) =
                (kind, density, spacing, material)
            {
                if let Some((body, build)) = shell::body(
                    &mut c,
                    b,
                    mspec,
                    density,
                    spacing,
                    world.bodies.len(),
                    dim,
                    settings.max_particles.saturating_sub(total),
                    settings.preset().map(|p| &p.shell),
                ) {
                    total += body.particles.len();
                    world.bodies.push(body);
                    shells.push(build);
                }
            } else if kind.is_some() && kind != Some(BodyKind::Shell) {
                c.err("a `[body.shell]` table belongs to shell bodies only", bs.shell.as_ref().and_then(span));
            }
            continue;
        }
        let shape = shape(&mut c, &bs.shape);
        let velocity = match &bs.velocity {
            Some(v) => c.vector(v, "velocity"),
            None => Some(Vec3::zeros()),
        };
        let (Some(kind), Some(density), Some(spacing), Some(shape), Some(velocity)) =
            (kind, density, spacing, shape, velocity)
        else {
            continue;
        };
        let estimate = shape.estimate(spacing, dim);
        if estimate + total as f64 > settings.max_particles as f64 {
            c.err_help(
                format!(
                    "this spacing would generate about {estimate:.2e} particles, beyond max_particles = {}",
                    settings.max_particles
                ),
                span(&bs.spacing),
                "raise the spacing, or raise [simulation] max_particles if the machine has the memory",
            );
            continue;
        }
        let (positions, volume) = match shape.generate(spacing, dim) {
            Ok(p) => p,
            Err(e) => {
                c.err(e, span(&bs.shape));
                continue;
            }
        };
        if positions.is_empty() {
            c.err_help(
                format!("body `{name}` generates no particles at spacing {spacing}"),
                span(&bs.shape),
                "the shape is smaller than half a spacing along some axis",
            );
            continue;
        }
        total += positions.len();
        let faces = (kind == BodyKind::Wall).then(|| super::shapes::wall_faces(&shape, &positions, dim));
        let mut particles = ParticleSet::new(positions, volume, density);
        initial_velocities(&mut c, bs, &mut particles, velocity, dim);
        let mut body = Body::new(name, kind, particles, spacing);
        body.smoothing_length = settings.smoothing_ratio * spacing;
        body.fixed = bs.fixed || kind == BodyKind::Wall;
        if let Some(faces) = faces {
            let (normal, depth) = faces.into_iter().unzip();
            let mirror = matches!(shape, Shape::Container { .. });
            body.insert(WallData::new(normal, depth, mirror));
        }
        let id = world.bodies.len();
        if kind == BodyKind::Wall {
            if let Some(m) = wall_motion(&mut c, bs, id) {
                motions.push(m);
            }
        }
        if kind == BodyKind::Fluid {
            let mspec = material.map(|(_, m)| m).unwrap_or(&no_mat);
            if let Some(params) = fluid_params(&mut c, mspec, bs, &settings) {
                if !fluids.is_empty() {
                    c.err("this version runs one fluid body per scene", span(&bs.kind));
                }
                fluid_init(&mut body, &params, bs.hydrostatic.as_ref().is_some_and(|h| *h.get_ref()));
                fluids.push((id, params, bs));
            }
        } else {
            refuse_fluid_keys(&mut c, bs);
            if let Ok((_, m)) = material {
                refuse_fluid_material_keys(&mut c, m, bs);
            }
        }
        for bc in &bs.boundary {
            let bcs = bc.get_ref();
            let shell_keys = [
                ("displacement", bcs.displacement.as_ref().map(|v| v.span())),
                ("rotation", bcs.rotation.as_ref().map(|v| v.span())),
                ("ramp", bcs.ramp.as_ref().map(|v| v.span())),
                ("ramp_time", bcs.ramp_time.as_ref().map(|v| v.span())),
            ];
            refuse_keys(&mut c, shell_keys, |key| {
                format!("a boundary's `{key}` applies to shell bodies only (use `velocity`)")
            });
            let Ok(region) = boundary_region(&mut c, &bcs.region) else {
                continue;
            };
            let mask = fix_mask(&mut c, &bcs.fix);
            let vel = match &bcs.velocity {
                Some(v) => c.vector(v, "velocity"),
                None => Some(Vec3::zeros()),
            };
            let (Some(mask), Some(vel)) = (mask, vel) else {
                continue;
            };
            let selection = select(&body.particles.position, region, dim);
            if selection.count(body.particles.len()) == 0 {
                c.err("this boundary region contains no particle of the body", bcs.region.as_ref().and_then(span));
                continue;
            }
            stages_bc.push(Box::new(FixedComponents::new(id, selection, mask, vel)));
        }
        world.bodies.push(body);
    }

    // names of bodies that were declared but failed their checks: references to them are not errors again
    let declared: Vec<String> = spec.body.iter().map(|b| b.get_ref().name.get_ref().clone()).collect();
    let moving: Vec<usize> = (0..world.bodies.len()).filter(|&b| !world.bodies[b].fixed).collect();
    let body_ref = |c: &mut Checker, world: &World, n: &Spanned<String>| -> Option<usize> {
        let id = world.body_id(n.get_ref());
        if id.is_none() && !declared.contains(n.get_ref()) {
            let known: Vec<&str> = world.bodies.iter().map(|b| b.name.as_str()).collect();
            c.err_help(format!("no body named `{}`", n.get_ref()), span(n), format!("bodies: {}", known.join(", ")));
        }
        id
    };

    let kernel = Kernel::new(settings.kernel, dim);
    // stages: loads and gravity first, then the fluid, contacts, boundary conditions last
    let mut stages: Vec<Box<dyn Stage>> = Vec::new();
    // prescribed motions first: the walls are where they are at t_{n+1} before any other stage looks
    let moving_walls: Vec<(usize, f64, Range<usize>)> =
        motions.iter().map(|(m, at)| (m.body, m.velocity.norm(), at.clone())).collect();
    for (m, _) in motions {
        stages.push(Box::new(m));
    }
    if settings.gravity.norm() > 0.0 && !moving.is_empty() {
        stages.push(Box::new(Gravity::new(settings.gravity, moving.clone())));
    }
    for sb in &shells {
        shell::internal_stage(&mut c, &world, sb, &mut stages);
    }
    // per body, the time at which every load on it has its final value
    let mut ramp_end = vec![0.0f64; world.bodies.len()];
    for (k, l) in spec.load.iter().enumerate() {
        let ls = l.get_ref();
        let body = body_ref(&mut c, &world, &ls.body);
        let kind = c.one_of(&ls.kind, &["acceleration", "force", "moment", "pressure"], "load kind");
        let on_shell = body.is_some_and(|b| world.bodies[b].kind == BodyKind::Shell);
        if matches!(kind, Some("moment" | "pressure")) || (on_shell && kind == Some("force")) {
            if let Some(body) = body {
                if let Some((stage, duration)) = shell::load(&mut c, &world, body, ls, k) {
                    ramp_end[body] = ramp_end[body].max(duration);
                    stages.push(stage);
                }
            }
            continue;
        }
        let Some(value) = &ls.value else {
            c.err("a load needs `value`", span(l));
            continue;
        };
        if let Some(p) = &ls.pressure {
            c.err("`pressure` belongs to loads of kind \"pressure\"", span(p));
        }
        let value = c.vector(value, "value");
        let region = ls.region.as_ref().and_then(|r| c.region(r));
        let ramp = ramp(&mut c, &ls.ramp, &ls.ramp_time);
        let (Some(body), Some(kind), Some(value), Some(ramp)) = (body, kind, value, ramp) else {
            continue;
        };
        if ls.region.is_some() && region.is_none() {
            continue;
        }
        let selection = select(&world.bodies[body].particles.position, region, dim);
        if selection.count(world.bodies[body].particles.len()) == 0 {
            c.err("this load's region contains no particle of the body", ls.region.as_ref().and_then(span));
            continue;
        }
        ramp_end[body] = ramp_end[body].max(ramp.duration());
        let kind = if kind == "force" { LoadKind::TotalForce(value) } else { LoadKind::Acceleration(value) };
        let name = ls.name.as_ref().map(|n| n.get_ref().clone()).unwrap_or_else(|| format!("load[{k}]"));
        stages.push(Box::new(Load::new(name, body, selection, kind, ramp)));
    }
    for (k, p) in spec.plane.iter().enumerate() {
        let ps = p.get_ref();
        let point = c.vector(&ps.point, "point");
        let normal = c.vector(&ps.normal, "normal");
        if let Some(n) = normal {
            if n.norm() == 0.0 {
                c.err("normal must not be zero", span(&ps.normal));
            }
        }
        let e = match &ps.restitution {
            None => Some(1.0),
            Some(v) if (0.0..=1.0).contains(v.get_ref()) => Some(*v.get_ref()),
            Some(v) => {
                c.err(format!("restitution must be in [0, 1], got {}", v.get_ref()), span(v));
                None
            }
        };
        let bodies = match &ps.bodies {
            None => Some(moving.clone()),
            Some(list) => list.get_ref().iter().map(|n| body_ref(&mut c, &world, n)).collect::<Option<Vec<_>>>(),
        };
        let (Some(point), Some(normal), Some(e), Some(bodies)) = (point, normal, e, bodies) else {
            continue;
        };
        if normal.norm() == 0.0 {
            continue;
        }
        let name = ps.name.as_ref().map(|n| n.get_ref().clone()).unwrap_or_else(|| format!("plane[{k}]"));
        stages.push(Box::new(Plane::new(name, point, normal, e, bodies)));
    }
    for d in &spec.damping {
        let ds = d.get_ref();
        let body = body_ref(&mut c, &world, &ds.body);
        let coef = c.positive(&ds.coefficient, "coefficient");
        let until = match &ds.until {
            None => Some(None),
            Some(u) => c.positive(u, "until").map(Some),
        };
        if let (Some(body), Some(coef), Some(until)) = (body, coef, until) {
            stages.push(Box::new(Damping::new(body, coef, until)));
        }
    }
    for (id, params, bs) in fluids {
        let walls: Vec<usize> = match &bs.walls {
            None => (0..world.bodies.len()).filter(|&b| world.bodies[b].kind == BodyKind::Wall).collect(),
            Some(list) => {
                let mut v = Vec::new();
                for n in list.get_ref() {
                    if let Some(w) = body_ref(&mut c, &world, n) {
                        if world.bodies[w].kind != BodyKind::Wall {
                            c.err(format!("`{}` is not a wall body", n.get_ref()), span(n));
                        } else {
                            v.push(w);
                        }
                    }
                }
                v
            }
        };
        let h =
            walls.iter().map(|&w| world.bodies[w].smoothing_length).fold(world.bodies[id].smoothing_length, f64::max);
        let name = format!("fluid:{}", world.bodies[id].name);
        let c0 = params.eos.c0;
        let mut moving = false;
        for (w, speed, at) in moving_walls.iter().filter(|m| walls.contains(&m.0)) {
            moving = true;
            if *speed >= c0 {
                c.err_help(
                    format!(
                        "wall `{}` moves at {speed} m/s, not below the sound speed {c0} m/s of fluid `{}`",
                        world.bodies[*w].name, world.bodies[id].name
                    ),
                    Some(at.clone()),
                    "a weakly compressible fluid cannot follow a supersonic piston; slow the wall or raise the \
                     material's `sound_speed`",
                );
            }
        }
        stages.push(Box::new(FluidStage::new(id, walls, params, kernel, h, name).with_moving_walls(moving)));
    }
    for sb in shells {
        let end = sb.ramp_end(&ramp_end);
        shell::support_stages(&mut c, &world, sb, end, &mut stages);
    }
    stages.extend(stages_bc);

    // probes
    let mut probes: Vec<Probe> = Vec::new();
    for p in &spec.probe {
        let ps = p.get_ref();
        if probes.iter().any(|q| q.name == *ps.name.get_ref())
            || ["energy", "mass", "timestep", "monitors"].contains(&ps.name.get_ref().as_str())
        {
            c.err(
                format!("probe name `{}` is already used (energy, mass and timestep are reserved)", ps.name.get_ref()),
                span(&ps.name),
            );
            continue;
        }
        let Some(body) = body_ref(&mut c, &world, &ps.body) else {
            continue;
        };
        let Some(kind) = c.one_of(&ps.kind, &["particle", "point", "line", "region"], "probe kind") else {
            continue;
        };
        let fields: Vec<&str> = world.bodies[body].fields().iter().map(|(n, _)| *n).collect();
        let (qname, component) = match ps.quantity.get_ref().split_once('.') {
            Some((f, comp)) => (f.to_string(), Some(comp.to_string())),
            None => (ps.quantity.get_ref().clone(), None),
        };
        let is_count = qname == "count" && kind == "region";
        if !is_count && !fields.contains(&qname.as_str()) {
            c.err_help(
                format!("body `{}` has no field `{qname}`", ps.body.get_ref()),
                span(&ps.quantity),
                format!("fields: {}{}", fields.join(", "), if kind == "region" { ", count" } else { "" }),
            );
            continue;
        }
        let comp = match component.as_deref() {
            None => None,
            Some("x") => Some(0),
            Some("y") => Some(1),
            Some("z") => Some(2),
            Some("norm") => Some(3),
            Some(other) => {
                c.err_help(format!("unknown component `{other}`"), span(&ps.quantity), "use .x, .y, .z or .norm");
                continue;
            }
        };
        let pkind = match kind {
            "particle" => {
                let Some(i) = &ps.index else {
                    c.err("a particle probe needs `index`", span(p));
                    continue;
                };
                let n = world.bodies[body].particles.len() as i64;
                if !(0..n).contains(i.get_ref()) {
                    c.err(
                        format!(
                            "index {} is out of range: body `{}` has {n} particles",
                            i.get_ref(),
                            ps.body.get_ref()
                        ),
                        span(i),
                    );
                    continue;
                }
                ProbeKind::Particle { index: *i.get_ref() as usize }
            }
            "point" => {
                let Some(pt) = &ps.point else {
                    c.err("a point probe needs `point`", span(p));
                    continue;
                };
                let Some(point) = c.vector(pt, "point") else {
                    continue;
                };
                ProbeKind::Point { point }
            }
            "line" => {
                let (Some(a), Some(b)) = (&ps.start, &ps.end) else {
                    c.err("a line probe needs `start` and `end`", span(p));
                    continue;
                };
                let (a, b) = (c.vector(a, "start"), c.vector(b, "end"));
                let samples = match &ps.samples {
                    None => 11,
                    Some(s) if (2..=100_000).contains(s.get_ref()) => *s.get_ref() as usize,
                    Some(s) => {
                        c.err("samples must be between 2 and 100000", span(s));
                        continue;
                    }
                };
                let (Some(a), Some(b)) = (a, b) else { continue };
                ProbeKind::Line { start: a, end: b, samples }
            }
            _ => {
                let Some(r) = &ps.region else {
                    c.err("a region probe needs `region`", span(p));
                    continue;
                };
                let Some((lo, hi)) = c.region(r) else {
                    continue;
                };
                let reduce = match ps.reduce.as_ref().map(|r| c.one_of(r, &["sum", "mean", "min", "max"], "reduction"))
                {
                    None => Reduction::Mean,
                    Some(Some("sum")) => Reduction::Sum,
                    Some(Some("mean")) => Reduction::Mean,
                    Some(Some("min")) => Reduction::Min,
                    Some(Some("max")) => Reduction::Max,
                    _ => continue,
                };
                ProbeKind::Region { min: lo, max: hi, reduce }
            }
        };
        let unused: Vec<(&str, bool)> = vec![
            ("index", ps.index.is_some() && kind != "particle"),
            ("point", ps.point.is_some() && kind != "point"),
            ("start", ps.start.is_some() && kind != "line"),
            ("end", ps.end.is_some() && kind != "line"),
            ("samples", ps.samples.is_some() && kind != "line"),
            ("region", ps.region.is_some() && kind != "region"),
            ("reduce", ps.reduce.is_some() && kind != "region"),
        ];
        for (key, bad) in unused {
            if bad {
                c.err(format!("a `{kind}` probe does not use `{key}`"), span(p));
            }
        }
        let vector_field =
            !is_count && world.bodies[body].fields().iter().any(|(n, f)| *n == qname && f.components() == 3);
        if kind == "line" && vector_field && comp.is_none() {
            c.err_help(
                "a line probe samples a scalar",
                span(&ps.quantity),
                format!("use {qname}.x, {qname}.y, {qname}.z or {qname}.norm"),
            );
            continue;
        }
        let component = if vector_field {
            comp
        } else {
            if comp.is_some() {
                c.err(format!("`{qname}` is a scalar field and has no components"), span(&ps.quantity));
                continue;
            }
            None
        };
        probes.push(Probe::new(ps.name.get_ref().clone(), body, qname, vector_field, component, pkind, dim));
    }

    if !c.diags.is_empty() {
        return Err(fail(c));
    }
    let schedule = match Schedule::new(stages, settings.policy) {
        Ok(s) => s,
        Err(e) => {
            c.err(format!("the scene's stages cannot be scheduled: {e}"), None);
            return Err(fail(c));
        }
    };
    match Scene::new(settings, world, schedule, probes, kernel, text.to_string(), path.to_path_buf()) {
        Ok(scene) => Ok(scene),
        Err(e) => {
            c.err(format!("the scene cannot be set up: {e}"), None);
            Err(fail(c))
        }
    }
}

/// The material of a wall body given without one.
fn no_material() -> MaterialSpec {
    MaterialSpec {
        name: Spanned::new(0..0, String::new()),
        density: Spanned::new(0..0, 1.0),
        sound_speed: None,
        eos: None,
        gamma: None,
        background_pressure: None,
        tension: None,
        tension_pressure: None,
        alpha: None,
        beta: None,
        density_diffusion: None,
        gradient_correction: None,
        viscosity: None,
        young: None,
        poisson: None,
        shear_factor: None,
    }
}

/// The fluid model of a fluid body, from its material and body keys.
fn fluid_params(c: &mut Checker, m: &MaterialSpec, bs: &BodySpec, settings: &Settings) -> Option<FluidParams> {
    let Some(c0) = &m.sound_speed else {
        c.err_help(
            format!("material `{}` of fluid body `{}` needs `sound_speed`", m.name.get_ref(), bs.name.get_ref()),
            bs.material.as_ref().and_then(span),
            "c0 ≥ 10 × the largest expected flow speed for slow flows; 1482 m/s for real water",
        );
        return None;
    };
    let c0 = c.positive(c0, "sound_speed");
    let kind = match &m.eos {
        None => Some("tait"),
        Some(e) => c.one_of(e, &["tait", "linear"], "equation of state"),
    };
    let gamma = match &m.gamma {
        None => Some(7.0),
        Some(g) if *g.get_ref() > 1.0 && g.get_ref().is_finite() => Some(*g.get_ref()),
        Some(g) => {
            c.err(format!("gamma must be > 1, got {}", g.get_ref()), span(g));
            None
        }
    };
    let background = match &m.background_pressure {
        None => Some(0.0),
        Some(p) if p.get_ref().is_finite() && *p.get_ref() >= 0.0 => Some(*p.get_ref()),
        Some(p) => {
            c.err("background_pressure must be ≥ 0", span(p));
            None
        }
    };
    let tension = match m.tension.as_ref().map(|t| c.one_of(t, &["allow", "cutoff"], "tension policy")) {
        Some(Some("allow")) => {
            if let Some(p) = &m.tension_pressure {
                c.err("`tension_pressure` needs `tension = \"cutoff\"`", span(p));
            }
            Some(Tension::Allow)
        }
        None | Some(Some(_)) => match &m.tension_pressure {
            None => Some(Tension::Cutoff { p_min: 0.0 }),
            Some(p) if p.get_ref().is_finite() => Some(Tension::Cutoff { p_min: *p.get_ref() }),
            Some(p) => {
                c.err("tension_pressure must be finite", span(p));
                None
            }
        },
        Some(None) => None,
    };
    let coef = |c: &mut Checker, v: &Option<Spanned<f64>>, default: f64, what: &str, max: f64| match v {
        None => Some(default),
        Some(x) if (0.0..=max).contains(x.get_ref()) => Some(*x.get_ref()),
        Some(x) => {
            c.err(format!("{what} must be in [0, {max}], got {}", x.get_ref()), span(x));
            None
        }
    };
    let alpha = coef(c, &m.alpha, 0.02, "alpha", 10.0);
    let beta = coef(c, &m.beta, 0.0, "beta", 10.0);
    let preset = settings.preset().map(|p| &p.fluid);
    let delta = coef(
        c,
        &m.density_diffusion,
        preset.and_then(|p| p.density_diffusion).unwrap_or(0.1),
        "density_diffusion",
        1.0,
    );
    let viscosity = match &m.viscosity {
        None => Some(0.0),
        Some(v) if v.get_ref().is_finite() && *v.get_ref() >= 0.0 => Some(*v.get_ref()),
        Some(v) => {
            c.err_help(
                format!("viscosity must be ≥ 0 (Pa·s), got {}", v.get_ref()),
                span(v),
                "water at 20 °C: 1.0e-3 Pa·s",
            );
            None
        }
    };
    let domain = match &bs.domain {
        None => Some(None),
        Some(r) => c.region(r).map(|(lo, hi)| Some(sph_core::grid::Aabb::new(lo, hi))),
    };
    let eos_kind = match kind? {
        "linear" => EosKind::Linear,
        _ => EosKind::Tait { gamma: gamma? },
    };
    let delta = delta?;
    let no_slip = bs.no_slip.as_ref().is_some_and(|v| *v.get_ref());
    let wall_function = match &bs.wall_function {
        Some(w) if *w.get_ref() => {
            if no_slip {
                c.err_help(
                    "`wall_function` and `no_slip` exclude each other",
                    span(w),
                    "the wall function replaces the resolved no-slip layer: keep one of them",
                );
                None
            } else if viscosity.is_some_and(|v| v <= 0.0) {
                c.err_help(
                    format!("`wall_function` needs the fluid's viscosity: material `{}` has none", m.name.get_ref()),
                    span(w),
                    "set `viscosity` in the material (water at 20 °C: 1.0e-3 Pa·s)",
                );
                None
            } else {
                Some(true)
            }
        }
        _ => Some(false),
    };
    Some(FluidParams {
        eos: Eos { kind: eos_kind, rho0: *m.density.get_ref(), c0: c0?, background: background? },
        tension: tension?,
        alpha: alpha?,
        beta: beta?,
        viscosity: viscosity?,
        delta: (delta > 0.0).then_some(delta),
        no_slip,
        wall_function: wall_function?,
        wall_contact: bs.wall_contact.as_ref().is_none_or(|v| *v.get_ref()),
        gravity: settings.gravity,
        domain: domain?,
        gradient_correction: match &m.gradient_correction {
            Some(v) => *v.get_ref(),
            None => preset.and_then(|p| p.gradient_correction).unwrap_or(false),
        },
    })
}

/// Attaches the fluid data; with `hydrostatic`, densities (and masses) follow ρ₀ g depth below the body's top.
fn fluid_init(body: &mut Body, params: &FluidParams, hydrostatic: bool) {
    let n = body.particles.len();
    let mut data = FluidData::new(n, params.eos.rho0);
    let g = params.gravity.norm();
    if hydrostatic && g > 0.0 {
        let up = -params.gravity / g;
        let top = body.particles.position.iter().map(|p| up.dot(p)).fold(f64::MIN, f64::max) + 0.5 * body.spacing;
        for i in 0..n {
            let depth = top - up.dot(&body.particles.position[i]);
            let rho = params.eos.density(params.eos.background + params.eos.rho0 * g * depth);
            data.density[i] = rho;
            body.particles.mass[i] = rho * body.particles.volume[i];
        }
    }
    body.insert(data);
}
