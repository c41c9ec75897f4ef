//! A shell body's material and settings: the isotropic elastic material ([`ShellMaterial`]), how the rotary
//! inertia is set ([`RotaryInertia`]), and the numerical and physical settings of one body ([`ShellParams`]),
//! with the wave speeds and stiffness factors derived from them (used by the time-step limits, the fictitious
//! masses and the elastic law of [`crate::constitutive`]).

/// An isotropic linear-elastic shell material.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ShellMaterial {
    /// kg/m³.
    pub density: f64,
    /// Young's modulus, Pa.
    pub young: f64,
    pub poisson: f64,
    /// Transverse shear correction factor k (5/6 by default).
    pub shear_factor: f64,
}

impl ShellMaterial {
    /// Plane-stress modulus E/(1 − ν²).
    pub fn plane_modulus(&self) -> f64 {
        self.young / (1.0 - self.poisson * self.poisson)
    }
    pub fn shear_modulus(&self) -> f64 {
        self.young / (2.0 * (1.0 + self.poisson))
    }
    /// Membrane wave speed √(E/(ρ(1 − ν²))).
    pub fn membrane_speed(&self) -> f64 {
        (self.plane_modulus() / self.density).sqrt()
    }
}

/// Rate hardening of the Cowper–Symonds form: the yield stress is multiplied by 1 + (ε̇/D)^(1/q), with ε̇
/// the equivalent strain rate.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CowperSymonds {
    /// D, 1/s.
    pub d: f64,
    /// q (dimensionless).
    pub q: f64,
}

/// How the plastic flow is integrated over the thickness.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum PlasticModel {
    /// Ilyushin's yield function of the membrane and bending resultants (the paper's eq. 22, with the
    /// absolute value on the coupling term): one return per stress point. `alpha` is the paper's α (2/3:
    /// the section yields at the fully plastic moment M₀ = σy h²/4; 1: at the elastic-limit moment σy h²/6).
    Ilyushin { alpha: f64 },
    /// Plane-stress J2 plasticity at `points` points through the thickness (Gauss–Lobatto), resultants
    /// integrated.
    Layered { points: usize },
}

/// An elastoplastic shell material: isotropic J2 (von Mises) plasticity with linear isotropic hardening
/// σy(p) = σy0 + H p and optional rate hardening.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Plasticity {
    pub model: PlasticModel,
    /// Initial yield stress σy0, Pa.
    pub yield_stress: f64,
    /// Linear isotropic hardening modulus H, Pa (0: perfect plasticity).
    pub hardening: f64,
    pub rate: Option<CowperSymonds>,
}

/// Fracture of a shell material by link breaking (`docs/theory/shell.md`, "Fracture"). The link between two
/// neighbouring particles (an edge of the particle mesh) breaks, for good, once its length exceeds (1 + ε_R)
/// times its initial length (the paper's eq. 23), or, with a plastic law and ε_f, once the cumulated plastic
/// strain averaged over its two particles reaches ε_f. At least one criterion is set.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Fracture {
    /// The failure strain ε_R of a link's length (> 0; the paper uses 0.3); +∞ without it.
    pub strain: f64,
    /// The cumulated equivalent plastic strain ε_f at which a link fails (> 0), if set.
    pub plastic_strain: Option<f64>,
}

/// How the rotary inertia is set.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum RotaryInertia {
    /// I = ρ h³/12 per unit area: the physical value.
    Physical,
    /// The physical value times a factor ≥ 1.
    Scaled(f64),
    /// The smallest factor that makes the rotational time-step limit no tighter than the membrane one
    /// (for thin shells this can be large; it slows the rotational dynamics, which is harmless for static
    /// answers and changes the highest frequencies of dynamic ones).
    Auto,
}

/// Numerical and physical settings of one shell body.
#[derive(Clone, Debug, PartialEq)]
pub struct ShellParams {
    pub material: ShellMaterial,
    /// Initial thickness, m.
    pub thickness: f64,
    /// Stress points at triangle barycentres (true, the paper's choice) or nodal integration (false).
    pub stress_points: bool,
    /// Smoothing length over spacing (MLS support radius 2h).
    pub smoothing_ratio: f64,
    /// Monaghan-type viscosity on membrane, shear and bending resultants: linear (α) and quadratic (β).
    pub alpha: f64,
    pub beta: f64,
    pub rotary_inertia: RotaryInertia,
    /// Shear stabilisation c: the transverse shear stiffness is k G h · h²/(h² + c ℓ²) (ℓ = spacing), which
    /// removes shear locking of thin shells and tends to the exact value as ℓ → 0. 0 switches it off.
    pub shear_stabilisation: f64,
    /// Fictitious masses for dynamic relaxation (static answers only): the in-plane translational mass is
    /// raised so that in-plane waves travel at the transverse shear speed, and the rotary inertia so that
    /// rotations do not limit the step further (for thick shells, h > Δx, the bending–rotation limit can
    /// still be the tighter one).
    /// The path to equilibrium is then not physical; the equilibrium is unchanged.
    pub relaxation_masses: bool,
    /// Director hourglass control c: a penalty ½ c (D/ℓ²) Σ_i A_i |Q_i c_i − d^h(X_i)|² on the difference
    /// between each particle's (rotated) director and the MLS-interpolated director field at that particle. It vanishes for
    /// fields the interpolation reproduces (O(ℓ²) for smooth ones) and stiffens the sawtooth director modes
    /// that the smoothing of the MLS fit hides from the stress points. 0 (the default) switches it off.
    /// The residual is measured against the rotated interpolant of the initial normals, so curved shells
    /// start unstressed and rigid rotations cost nothing.
    pub hourglass: f64,
    /// The plastic behaviour of the material (`None`: linear elastic).
    pub plasticity: Option<Plasticity>,
    /// With a layered plastic law: write each layer's cumulated plastic strain as a frame field.
    pub plastic_layer_output: bool,
    /// Link breaking (`None`: the material never breaks, and no link set is built).
    pub fracture: Option<Fracture>,
}

impl ShellParams {
    /// Defaults for a material and thickness (see `docs/scenarios.md` for why these values).
    pub fn new(material: ShellMaterial, thickness: f64) -> Self {
        Self {
            material,
            thickness,
            stress_points: true,
            smoothing_ratio: 1.0,
            alpha: 0.1,
            beta: 0.0,
            rotary_inertia: RotaryInertia::Physical,
            shear_stabilisation: 0.1,
            relaxation_masses: false,
            hourglass: 0.0,
            plasticity: None,
            plastic_layer_output: false,
            fracture: None,
        }
    }
    /// Transverse shear wave speed with the stabilised modulus.
    pub fn shear_speed(&self, spacing: f64) -> f64 {
        (self.shear_stiffness(spacing) / self.material.density).sqrt()
    }
    /// Factor on the in-plane translational mass (1 unless `relaxation_masses`).
    pub fn inplane_mass_factor(&self, spacing: f64) -> f64 {
        if self.relaxation_masses {
            (self.material.membrane_speed() / self.shear_speed(spacing)).powi(2).max(1.0)
        } else {
            1.0
        }
    }
    /// The fastest in-plane wave speed the integrator sees.
    pub fn effective_membrane_speed(&self, spacing: f64) -> f64 {
        self.material.membrane_speed() / self.inplane_mass_factor(spacing).sqrt()
    }
    /// Effective transverse shear modulus k G · h²/(h² + c ℓ²).
    pub fn shear_stiffness(&self, spacing: f64) -> f64 {
        let h = self.thickness;
        self.material.shear_factor * self.material.shear_modulus() * h * h
            / (h * h + self.shear_stabilisation * spacing * spacing)
    }
    /// The rotary-inertia factor s for a spacing.
    pub fn inertia_factor(&self, spacing: f64) -> f64 {
        let auto = || {
            let cs2 = self.shear_speed(spacing).powi(2);
            let c2 = self.effective_membrane_speed(spacing).powi(2);
            // shear-rotation limit h√s/(√3 c_s) and bending-rotation limit ℓ√s/c_m both ≥ ℓ/c
            let shear = 3.0 * cs2 * spacing * spacing / (self.thickness * self.thickness * c2);
            let bending = self.material.membrane_speed().powi(2) / c2;
            shear.max(bending).max(1.0)
        };
        if self.relaxation_masses {
            return auto();
        }
        match self.rotary_inertia {
            RotaryInertia::Physical => 1.0,
            RotaryInertia::Scaled(s) => s,
            RotaryInertia::Auto => auto(),
        }
    }
}
