//! A run that goes unstable stops, says when, where and what (time, body, particle, field), and leaves a
//! readable result file marked as failed with every frame written before the failure.

mod common;
use common::try_run;

#[test]
fn overflow_stops_the_run_with_a_located_error_and_valid_output() {
    let text = std::fs::read_to_string(common::repo_path("tests/data/unstable_overflow.toml")).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let mut s = common::scene(&text);
    let err = try_run(&mut s, dir.path(), "wild", None).expect_err("the run must fail");
    let msg = err.to_string();
    assert!(msg.contains("non-finite"), "{msg}");
    // two particles share the force, mass 1e-3 kg each: the acceleration overflows once t/100 reaches 3.6e-3
    assert!(msg.contains("non-finite acceleration at t = 3.600000e-1 s in body `wild`, particle 1"), "{msg}");
    let f = hdf5::File::open(dir.path().join("wild.h5")).unwrap();
    let complete: u8 = f.attr("complete").unwrap().read_scalar().unwrap();
    assert_eq!(complete, 0);
    let status: hdf5::types::VarLenUnicode = f.attr("status").unwrap().read_scalar().unwrap();
    assert_eq!(status.as_str(), "failed");
    let error: hdf5::types::VarLenUnicode = f.attr("error").unwrap().read_scalar().unwrap();
    assert!(error.as_str().contains("wild"));
    let frames = f.group("frames").unwrap().member_names().unwrap();
    assert_eq!(frames.len(), 4, "frames at 0, 0.1, 0.2, 0.3 s");
    let pos: Vec<f64> = f.dataset(&format!("frames/{}/wild/position", frames[0])).unwrap().read_raw().unwrap();
    assert!(pos.iter().all(|x| x.is_finite()));
}
