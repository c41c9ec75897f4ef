//! Every example in `scenarios/` must load (parse and pass every check); the small ones also run.

mod common;

#[test]
fn every_example_scenario_loads() {
    let dir = common::repo_path("scenarios");
    let mut n = 0;
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "toml") {
            if let Err(e) = fissure::scenario::load_file(&path) {
                panic!("{e}");
            }
            n += 1;
        }
    }
    assert!(n >= 2, "expected example scenarios in {}", dir.display());
}

#[test]
fn cli_runs_the_example_and_info_reads_it() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("ballistic.h5");
    let exe = env!("CARGO_BIN_EXE_fissure");
    let scen = common::repo_path("scenarios/ballistic.toml");
    let o = std::process::Command::new(exe)
        .args(["run", scen.to_str().unwrap(), "-o", out.to_str().unwrap(), "--threads", "2"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.contains("particle-steps/s") && stdout.contains("energy balance error"), "{stdout}");
    // not a terminal: plain progress lines
    assert!(String::from_utf8_lossy(&o.stderr).contains("100.0%"));
    assert!(dir.path().join("ballistic.xmf").exists());
    let o = std::process::Command::new(exe).args(["info", out.to_str().unwrap()]).output().unwrap();
    let info = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success());
    assert!(info.contains("complete") && info.contains("shot: 1000 particles"), "{info}");
    let rows = common::read_series(&out, "mass");
    assert!(rows.iter().all(|r| (r[1] - rows[0][1]).abs() == 0.0), "mass is conserved exactly");
}
