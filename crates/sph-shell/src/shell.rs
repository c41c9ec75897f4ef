//! The shell's public types under one path (re-exports; the modules that own them are listed in the
//! crate's documentation).

pub use crate::body::{shell_body, ShellData, ShellError};
pub use crate::constitutive::{LinearElastic, PointHistory, ShellLaw};
pub use crate::kinematics::rodrigues;
pub use crate::loads::{load_weights, ShellPointLoad, ShellPressure};
pub use crate::material::{Fracture, RotaryInertia, ShellMaterial, ShellParams};
pub use crate::relaxation::{Relaxation, ShellRelaxation};
pub use crate::stage::ShellStage;
pub use crate::support::ShellSupport;
