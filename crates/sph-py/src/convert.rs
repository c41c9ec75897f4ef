//! Nested Python dicts to TOML text, so that `Scene.from_dict` goes through the same loader (and the same
//! checks and messages) as a scenario file.

use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};

/// A value that cannot be written as TOML, and the key path where it sits.
pub struct ConvertError {
    pub key: String,
    pub message: String,
}

fn fail(key: &str, message: impl Into<String>) -> ConvertError {
    ConvertError { key: key.to_string(), message: message.into() }
}

/// The TOML document for a scenario given as a mapping of tables.
pub fn dict_to_toml(obj: &Bound<'_, PyAny>) -> Result<String, ConvertError> {
    let table = match value(obj, "")? {
        Some(toml::Value::Table(t)) => t,
        _ => return Err(fail("", format!("a scenario must be a dict of tables, got {}", type_name(obj)))),
    };
    toml::to_string(&toml::Value::Table(table)).map_err(|e| fail("", format!("cannot write the scenario as TOML: {e}")))
}

fn type_name(obj: &Bound<'_, PyAny>) -> String {
    obj.get_type().name().map(|n| n.to_string()).unwrap_or_else(|_| "an unknown type".into())
}

fn join(parent: &str, key: &str) -> String {
    if parent.is_empty() {
        key.to_string()
    } else {
        format!("{parent}.{key}")
    }
}

/// One value; `None` for a Python `None` (an absent key).
fn value(obj: &Bound<'_, PyAny>, key: &str) -> Result<Option<toml::Value>, ConvertError> {
    let py = obj.py();
    if obj.is_none() {
        return Ok(None);
    }
    if obj.is_instance_of::<PyBool>() {
        return Ok(Some(toml::Value::Boolean(obj.is_truthy().unwrap_or(false))));
    }
    if obj.is_instance_of::<PyInt>() {
        return match obj.extract::<i64>() {
            Ok(i) => Ok(Some(toml::Value::Integer(i))),
            Err(_) => Err(fail(key, "integer does not fit in 64 bits")),
        };
    }
    if obj.is_instance_of::<PyFloat>() {
        let f: f64 = obj.extract().map_err(|_| fail(key, "cannot read this float"))?;
        return Ok(Some(toml::Value::Float(f)));
    }
    if let Ok(s) = obj.cast::<PyString>() {
        let s = s.to_str().map_err(|_| fail(key, "string is not valid UTF-8"))?;
        return Ok(Some(toml::Value::String(s.to_string())));
    }
    if let Ok(d) = obj.cast::<PyDict>() {
        return table(d.iter(), key).map(Some);
    }
    if obj.is_instance_of::<PyList>() || obj.is_instance_of::<PyTuple>() {
        return array(obj, key).map(Some);
    }
    // numpy arrays and scalars: their Python equivalents
    if obj.hasattr("tolist").unwrap_or(false) && obj.hasattr("dtype").unwrap_or(false) {
        let plain = obj.call_method0("tolist").map_err(|e| fail(key, format!("cannot convert this array: {e}")))?;
        return value(&plain, key);
    }
    // paths (os.PathLike) as strings
    if obj.hasattr("__fspath__").unwrap_or(false) {
        let os = py.import("os").map_err(|e| fail(key, format!("cannot import os: {e}")))?;
        let s = os.call_method1("fspath", (obj,)).map_err(|e| fail(key, format!("cannot convert this path: {e}")))?;
        return value(&s, key);
    }
    // any other mapping
    if let Ok(items) = obj.call_method0("items") {
        if obj.hasattr("keys").unwrap_or(false) {
            let pairs: Vec<Bound<'_, PyAny>> = items
                .try_iter()
                .map_err(|e| fail(key, format!("cannot iterate over this mapping: {e}")))?
                .collect::<PyResult<_>>()
                .map_err(|e| fail(key, format!("cannot iterate over this mapping: {e}")))?;
            let mut kv = Vec::with_capacity(pairs.len());
            for p in pairs {
                let (k, v): (Bound<'_, PyAny>, Bound<'_, PyAny>) =
                    p.extract().map_err(|_| fail(key, "mapping items must be (key, value) pairs"))?;
                kv.push((k, v));
            }
            return table(kv.into_iter(), key).map(Some);
        }
    }
    Err(fail(
        key,
        format!("cannot write a value of type {} as TOML (use dicts, lists, str, int, float, bool)", type_name(obj)),
    ))
}

fn table<'py>(
    items: impl Iterator<Item = (Bound<'py, PyAny>, Bound<'py, PyAny>)>,
    key: &str,
) -> Result<toml::Value, ConvertError> {
    let mut t = toml::Table::new();
    for (k, v) in items {
        let name: String = match k.cast::<PyString>() {
            Ok(s) => s.to_str().map_err(|_| fail(key, "a key is not valid UTF-8"))?.to_string(),
            Err(_) => return Err(fail(key, format!("keys must be strings, got {}", type_name(&k)))),
        };
        let path = join(key, &name);
        if let Some(val) = value(&v, &path)? {
            t.insert(name, val);
        }
    }
    Ok(toml::Value::Table(t))
}

fn array(obj: &Bound<'_, PyAny>, key: &str) -> Result<toml::Value, ConvertError> {
    let items: Vec<Bound<'_, PyAny>> = obj
        .try_iter()
        .map_err(|e| fail(key, format!("cannot iterate: {e}")))?
        .collect::<PyResult<_>>()
        .map_err(|e| fail(key, format!("cannot iterate: {e}")))?;
    let mut out = Vec::with_capacity(items.len());
    for (i, item) in items.iter().enumerate() {
        let path = format!("{key}[{i}]");
        match value(item, &path)? {
            Some(v) => out.push(v),
            None => return Err(fail(&path, "None is not allowed in a list")),
        }
    }
    let tables = out.iter().filter(|v| v.is_table()).count();
    if tables != 0 && tables != out.len() {
        return Err(fail(key, "a list must hold either only tables (dicts) or no table at all"));
    }
    Ok(toml::Value::Array(out))
}
