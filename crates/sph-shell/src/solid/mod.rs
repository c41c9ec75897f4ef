//! Total-Lagrangian MLS SPH solids (Combescure, Maurel & Potapov 2008, §1.2): a body of particles whose
//! internal forces come from a hyperelastic law evaluated at stress points, with MLS-corrected gradients
//! built once on the reference configuration. Plane strain in 2-D scenes, 3-D otherwise.
//!
//! It lives in `sph-shell` because this crate owns structure mechanics: the solid shares the shell's way of
//! building supports once on the initial configuration and gathering forces through a transposed adjacency
//! (`crate::shapes::transpose`), its law-with-history contract, and will share its plasticity and fracture.
//! Nothing here runs for a scene without solid bodies.
//!
//! - [`law`]: the constitutive interface ([`SolidLaw`]) and Saint Venant–Kirchhoff;
//! - [`support`]: stress-point placement and the MLS gradient weights of their supports;
//! - [`data`]: the body's per-particle state ([`SolidData`]);
//! - [`stage`]: the internal forces, energy and stable step ([`SolidStage`]).
//!
//! The derivation is in `docs/theory/solid.md`.

pub mod data;
pub mod law;
pub mod stage;
pub mod support;

pub use data::SolidData;
pub use law::{LawResponse, SaintVenantKirchhoff, SolidLaw, SolidMaterial};
pub use stage::{SolidParams, SolidStage};
pub use support::SolidError;
