//! # sph-shell — fissure's thin shells
//!
//! `sph-shell` owns the structural half of the paper (Combescure, Maurel & Potapov 2008, §1.3): one layer
//! of SPH particles on a shell's mid-surface, Mindlin–Reissner kinematics with five dof per particle (three
//! translations, two rotations of the pseudo-normal), total-Lagrangian MLS shape functions built once on the
//! initial configuration, stress points at the barycentres of the particle mesh's triangles, Monaghan-type
//! viscosity on membrane, shear and bending resultants, and Rodrigues rotation updates.
//!
//! - [`mesh`]: shell geometry (rectangles, twisted strips, surfaces of revolution, OBJ files);
//! - [`mls`]: linear-basis MLS shape functions and gradients in a tangent plane;
//! - [`shell`]: the shell body data, the internal-force stage, supports, consistent point loads (force and
//!   moment) and follower pressure, and dynamic relaxation for static answers.
//!
//! Its stages are scheduled only for scenes with shell bodies; nothing here runs for a fluid-only scene.
//! The derivation is in `docs/theory/shell.md`.

pub mod mesh;
pub mod mls;
pub mod newton;
pub mod shell;

pub use mesh::ShellMesh;
pub use newton::ShellNewton;
pub use shell::{
    shell_body, Relaxation, RotaryInertia, ShellData, ShellMaterial, ShellParams, ShellPointLoad, ShellPressure,
    ShellRelaxation, ShellStage, ShellSupport,
};
