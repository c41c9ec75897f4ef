//! The two exceptions of the module, built from the root crate's errors so that their text is the one the
//! CLI prints.

use fissure::run::RunError;
use fissure::scenario::ScenarioError as RustScenarioError;
use pyo3::exceptions::{PyOSError, PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use sph_core::stage::SimError;

pyo3::create_exception!(
    fissure,
    ScenarioError,
    PyValueError,
    "A scenario that cannot be run. `str(err)` is the text `fissure check` prints; `path`, `line`, `column` and \
     `key` locate the first problem, `diagnostics` lists all of them."
);

pyo3::create_exception!(
    fissure,
    SimulationError,
    PyRuntimeError,
    "A step or a run that failed (the state went non-finite, a stage refused, output could not be written). \
     `str(err)` is the CLI's message; `time`, `body`, `particle`, `field`, `stage` and `output` say where."
);

/// A Python `ScenarioError` carrying the rendered text and the location of every diagnostic.
pub fn scenario_error(py: Python<'_>, e: &RustScenarioError) -> PyErr {
    match build_scenario_error(py, e) {
        Ok(err) => err,
        Err(err) => err,
    }
}

fn build_scenario_error(py: Python<'_>, e: &RustScenarioError) -> PyResult<PyErr> {
    let err = ScenarioError::new_err(e.to_string());
    let value = err.value(py);
    let locations = e.locations();
    let mut diagnostics = Vec::with_capacity(e.diagnostics.len());
    for (d, loc) in e.diagnostics.iter().zip(&locations) {
        let item = PyDict::new(py);
        item.set_item("message", &d.message)?;
        item.set_item("key", non_empty(&d.key))?;
        item.set_item("line", loc.as_ref().map(|l| l.line))?;
        item.set_item("column", loc.as_ref().map(|l| l.column))?;
        item.set_item("help", d.help.as_deref())?;
        diagnostics.push(item);
    }
    let first = e.diagnostics.first();
    let first_loc = locations.first().and_then(|l| l.as_ref());
    value.setattr("path", e.path.display().to_string())?;
    value.setattr("line", first_loc.map(|l| l.line))?;
    value.setattr("column", first_loc.map(|l| l.column))?;
    value.setattr("key", first.and_then(|d| non_empty(&d.key)))?;
    value.setattr("diagnostics", diagnostics)?;
    Ok(err)
}

/// A `ScenarioError` about a value that could not be turned into TOML (from `Scene.from_dict`).
pub fn dict_error(py: Python<'_>, key: &str, message: &str) -> PyErr {
    let text = if key.is_empty() {
        format!("error: {message}\n  --> <dict>")
    } else {
        format!("error: `{key}`: {message}\n  --> <dict>")
    };
    let err = ScenarioError::new_err(text);
    let value = err.value(py);
    let diag = PyDict::new(py);
    let filled = (|| -> PyResult<()> {
        diag.set_item("message", message)?;
        diag.set_item("key", non_empty(key))?;
        diag.set_item("line", py.None())?;
        diag.set_item("column", py.None())?;
        diag.set_item("help", py.None())?;
        value.setattr("path", "<dict>")?;
        value.setattr("line", py.None())?;
        value.setattr("column", py.None())?;
        value.setattr("key", non_empty(key))?;
        value.setattr("diagnostics", vec![diag])?;
        Ok(())
    })();
    match filled {
        Ok(()) => err,
        Err(e) => e,
    }
}

fn non_empty(s: &str) -> Option<&str> {
    (!s.is_empty()).then_some(s)
}

/// A Python `SimulationError` for a failed step; `output` names the result file of a failed run.
pub fn simulation_error(py: Python<'_>, e: &SimError, text: String, output: Option<String>) -> PyErr {
    let err = SimulationError::new_err(text);
    let value = err.value(py);
    let (time, body, particle, field, stage) = match e {
        SimError::NonFinite { time, body, particle, field } => {
            (*time, Some(body.clone()), Some(*particle), Some(field.clone()), None)
        }
        SimError::Stage { stage, time, body, particle, .. } => {
            (*time, body.clone(), *particle, None, Some(stage.clone()))
        }
        SimError::TimeStep { time, .. } => (*time, None, None, None, None),
    };
    let filled = (|| -> PyResult<()> {
        value.setattr("time", time)?;
        value.setattr("body", body)?;
        value.setattr("particle", particle)?;
        value.setattr("field", field)?;
        value.setattr("stage", stage)?;
        value.setattr("output", output)?;
        Ok(())
    })();
    match filled {
        Ok(()) => err,
        Err(e) => e,
    }
}

/// The Python exception for a failed `fissure::run::run`.
pub fn run_error(py: Python<'_>, e: &RunError) -> PyErr {
    match e {
        RunError::Simulation { error, output, .. } => {
            simulation_error(py, error, e.to_string(), Some(output.display().to_string()))
        }
        RunError::Output(o) => PyOSError::new_err(o.to_string()),
        RunError::Threads { .. } => PyValueError::new_err(e.to_string()),
        #[allow(unreachable_patterns)]
        _ => PyRuntimeError::new_err(e.to_string()),
    }
}
