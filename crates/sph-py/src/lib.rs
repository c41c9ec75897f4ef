//! `fissure._core`: the compiled part of the `fissure` Python package (see `python/fissure/` and
//! `docs/python.md`). Scenes are loaded by the root crate's one scenario loader, stepped by its `Scene`, and
//! written by its run driver, so a Python run and a `fissure run` of the same scenario give the same numbers.

mod convert;
mod errors;
mod scene;

use pyo3::prelude::*;

/// The compiled core of fissure; use the `fissure` package, which re-exports what is public.
#[pymodule]
mod _core {
    use super::*;

    #[pymodule_export]
    use crate::errors::ScenarioError;
    #[pymodule_export]
    use crate::errors::SimulationError;
    #[pymodule_export]
    use crate::scene::PyBody;
    #[pymodule_export]
    use crate::scene::PyScene;

    #[pymodule_init]
    fn init(m: &Bound<'_, PyModule>) -> PyResult<()> {
        m.add("__version__", env!("CARGO_PKG_VERSION"))
    }

    /// The `fissure` command line (`run`, `check`, `info`); `argv[0]` is the program name. Returns the exit
    /// code: 0 success, 1 the run failed, 2 bad input.
    #[pyfunction]
    fn cli(py: Python<'_>, argv: Vec<String>) -> i32 {
        py.detach(|| fissure::cli::main_with_args(argv))
    }

    /// The TOML text that `Scene.from_dict` loads for `scenario`.
    #[pyfunction]
    fn dict_to_toml(py: Python<'_>, scenario: &Bound<'_, PyAny>) -> PyResult<String> {
        crate::convert::dict_to_toml(scenario).map_err(|e| crate::errors::dict_error(py, &e.key, &e.message))
    }
}
