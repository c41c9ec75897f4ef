//! The JSON Schema of the scenario format (`fissure schema`): every key it knows is documented in
//! `docs/scenarios.md`, every example scenario validates against it, and it refuses what the loader refuses
//! at parse time (unknown keys, wrong types, missing required keys).

mod common;

use serde_json::Value;
use std::collections::BTreeSet;

fn schema() -> Value {
    serde_json::from_str(&fissure::scenario::schema_json()).expect("the schema is JSON")
}

/// Follows a local `$ref` (`#/$defs/Name`).
fn resolve<'a>(root: &'a Value, node: &'a Value) -> &'a Value {
    match node.get("$ref").and_then(Value::as_str) {
        Some(r) => {
            let name = r.strip_prefix("#/$defs/").unwrap_or_else(|| panic!("non-local $ref {r}"));
            resolve(root, &root["$defs"][name])
        }
        None => node,
    }
}

/// Every property name of the schema, with its dotted path, walking objects, array items and alternatives.
fn walk(root: &Value, node: &Value, path: &str, keys: &mut BTreeSet<(String, String)>, depth: usize) {
    assert!(depth < 32, "schema nests deeper than expected at {path}");
    let node = resolve(root, node);
    if let Some(props) = node.get("properties").and_then(Value::as_object) {
        for (key, sub) in props {
            let sub_path = if path.is_empty() { key.clone() } else { format!("{path}.{key}") };
            keys.insert((key.clone(), sub_path.clone()));
            walk(root, sub, &sub_path, keys, depth + 1);
        }
    }
    if let Some(items) = node.get("items") {
        walk(root, items, path, keys, depth + 1);
    }
    for alt in ["anyOf", "oneOf", "allOf"] {
        for sub in node.get(alt).and_then(Value::as_array).into_iter().flatten() {
            walk(root, sub, path, keys, depth + 1);
        }
    }
}

fn schema_keys() -> BTreeSet<(String, String)> {
    let root = schema();
    let mut keys = BTreeSet::new();
    walk(&root, &root, "", &mut keys, 0);
    keys
}

/// The keys of `keys` (key, dotted path) that `doc` does not name: as `` `key` ``, or a table as
/// `` `[key]` ``, `` `[[key]]` `` or `` `[[parent.key]]` ``.
fn undocumented(keys: &BTreeSet<(String, String)>, doc: &str) -> Vec<String> {
    let named = |key: &str, path: &str| {
        let parent = path.rsplit('.').nth(1).map(|p| format!("{p}.{key}"));
        let mut names = vec![format!("`{key}`"), format!("`[{key}]`"), format!("`[[{key}]]`")];
        names.extend(parent.map(|p| format!("`[[{p}]]`")));
        names.iter().any(|n| doc.contains(n.as_str()))
    };
    keys.iter().filter(|(key, path)| !named(key, path)).map(|(_, path)| path.clone()).collect()
}

#[test]
fn the_walk_reaches_every_table_of_every_physics() {
    let paths: BTreeSet<String> = schema_keys().into_iter().map(|(_, p)| p).collect();
    for p in [
        "simulation.end_time",
        "material.sound_speed",
        "material.young",
        "body.walls",
        "body.motion.start",
        "body.shell.relaxation_tolerance",
        "body.shape.type",
        "body.boundary.rotation",
        "body.initial.region.min",
        "load.pressure",
        "probe.reduce",
        "plane.restitution",
        "damping.until",
    ] {
        assert!(paths.contains(p), "the schema walk misses `{p}`: {paths:?}");
    }
}

#[test]
fn every_schema_key_is_documented() {
    let doc = std::fs::read_to_string(common::repo_path("docs/scenarios.md")).unwrap();
    let keys = schema_keys();
    let missing = undocumented(&keys, &doc);
    assert!(missing.is_empty(), "keys of the schema that docs/scenarios.md does not name: {missing:?}");
    // the check itself can fail: a doc without the shell table misses its keys
    let start = doc.find("`[body.shell]`:").expect("the shell table's heading");
    let end = start + doc[start..].find("\n\n").unwrap() + 2;
    let end = end + doc[end..].find("\n\n").unwrap();
    let cut = format!("{}{}", &doc[..start], &doc[end..]);
    assert!(undocumented(&keys, &cut).iter().any(|p| p == "body.shell.hourglass"));
}

/// The scenario text as JSON (TOML's own data model through serde).
fn as_json(text: &str) -> Value {
    toml::from_str(text).expect("valid TOML")
}

fn validator() -> jsonschema::Validator {
    jsonschema::validator_for(&schema()).expect("the schema is a valid JSON Schema")
}

fn errors(v: &jsonschema::Validator, instance: &Value) -> Vec<String> {
    v.iter_errors(instance).map(|e| format!("{}: {e}", e.instance_path())).collect()
}

#[test]
fn every_example_scenario_validates() {
    let v = validator();
    let mut n = 0;
    for entry in std::fs::read_dir(common::repo_path("scenarios")).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "toml") {
            let instance = as_json(&std::fs::read_to_string(&path).unwrap());
            let errs = errors(&v, &instance);
            assert!(errs.is_empty(), "{}: {errs:?}", path.display());
            n += 1;
        }
    }
    assert!(n >= 10, "expected the example scenarios, found {n}");
}

#[test]
fn the_schema_refuses_what_the_parser_refuses() {
    let v = validator();
    let good = std::fs::read_to_string(common::repo_path("scenarios/ballistic.toml")).unwrap();
    assert!(errors(&v, &as_json(&good)).is_empty());
    let mut bad = as_json(&good);
    bad["body"][0]["spaceing"] = Value::from(0.1);
    assert!(!errors(&v, &bad).is_empty(), "an unknown body key validates");
    let mut bad = as_json(&good);
    bad["simulation"]["end_time"] = Value::from("soon");
    assert!(!errors(&v, &bad).is_empty(), "a string end_time validates");
    let mut bad = as_json(&good);
    bad["simulation"].as_object_mut().unwrap().remove("end_time");
    assert!(!errors(&v, &bad).is_empty(), "a missing end_time validates");
    let mut bad = as_json(&good);
    bad["material"][0]["youngs"] = Value::from(1e9);
    assert!(!errors(&v, &bad).is_empty(), "an unknown material key validates");
}

#[test]
fn defaults_and_descriptions_are_in_the_schema() {
    let root = schema();
    let defs = &root["$defs"];
    assert_eq!(defs["SimulationSpec"]["properties"]["courant"]["default"], 0.2);
    assert_eq!(defs["MaterialSpec"]["properties"]["gamma"]["default"], 7.0);
    assert_eq!(defs["MaterialSpec"]["properties"]["poisson"]["default"], 0.3);
    assert_eq!(defs["BodySpec"]["properties"]["wall_contact"]["default"], true);
    assert_eq!(defs["ShellSpec"]["properties"]["alpha"]["default"], 0.1);
    assert_eq!(defs["ProbeSpec"]["properties"]["samples"]["default"], 11);
    let desc = defs["MaterialSpec"]["properties"]["sound_speed"]["description"].as_str().unwrap_or("");
    assert!(desc.contains("m/s"), "{desc}");
    // every property says what it is
    let keys = schema_keys();
    let mut bare = Vec::new();
    let mut check = |node: &Value, path: &str| {
        if node.get("description").is_none() {
            bare.push(path.to_string());
        }
    };
    for (_, path) in &keys {
        let mut node = &root;
        for part in path.split('.') {
            node = resolve(&root, node);
            node = node.get("items").map(|i| resolve(&root, i)).unwrap_or(node);
            node = &node["properties"][part];
        }
        check(node, path);
    }
    assert!(bare.is_empty(), "keys without a description: {bare:?}");
}

#[test]
fn cli_prints_the_schema() {
    let exe = env!("CARGO_BIN_EXE_fissure");
    let o = std::process::Command::new(exe).arg("schema").output().unwrap();
    assert!(o.status.success());
    let printed: Value = serde_json::from_slice(&o.stdout).expect("JSON on stdout");
    assert_eq!(printed, schema());
    assert_eq!(printed["$schema"], "https://json-schema.org/draft/2020-12/schema");
}
