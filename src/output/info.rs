//! [`describe`]: the human-readable summary printed by `fissure info out.h5`.
//!
//! The file is opened read-only; when a running simulation holds the HDF5
//! file lock, it is reopened without locking, so a result file can be
//! inspected while its run is still writing it (the summary then reflects
//! the last flush).

use std::fmt::Write as _;
use std::path::Path;

use hdf5::types::VarLenUnicode;
use hdf5::{File, Group, H5Type, IndexType, IterationOrder, Location};

use super::{Context, OutputError, BROKEN_LINKS, BROKEN_LINK_TIME, POSITION_FIELD};

/// Summarises the fissure result file at `path`: run metadata, completion
/// status, frames, bodies of the last frame and series.
pub fn describe(path: &Path) -> Result<String, OutputError> {
    let file = open_read_only(path)?;
    if read_str(&file, "fissure_version").is_none() {
        return Err(OutputError::format(path, "root attribute \"fissure_version\" is missing"));
    }
    let mut out = String::new();
    describe_run(&mut out, &file, path);
    describe_frames(&mut out, &file, path)?;
    describe_series(&mut out, &file, path)?;
    Ok(out)
}

/// Opens `path` read-only. If the file is locked by a writer in another
/// process (a running simulation), retries without HDF5 file locking.
fn open_read_only(path: &Path) -> Result<File, OutputError> {
    File::open(path)
        .or_else(|_| File::with_options().with_fapl(|fapl| fapl.file_locking(false)).open(path))
        .ctx(path, || "cannot open HDF5 file")
}

fn describe_run(out: &mut String, file: &File, path: &Path) {
    let text = |key: &str| read_str(file, key).unwrap_or_else(|| "-".to_owned());
    let number = |key: &str| read_scalar::<u64>(file, key).map_or_else(|| "-".to_owned(), |v| v.to_string());
    let status = text("status");
    let _ = writeln!(out, "fissure result file {}", path.display());
    if read_scalar::<u8>(file, "complete") == Some(1) {
        let _ = writeln!(out, "  status          {status} (run finished)");
    } else {
        let _ = writeln!(out, "  status          INCOMPLETE: run did not finish (status: {status})");
        if let Some(error) = read_str(file, "error") {
            let _ = writeln!(out, "  error           {error}");
        }
    }
    let rows = [
        ("fissure version", text("fissure_version")),
        ("scenario", text("scenario_path")),
        ("start time", text("start_time")),
        ("end time", text("end_time")),
        ("threads", number("threads")),
        ("dimension", number("dimension")),
        ("dt policy", text("dt_policy")),
        ("units", text("units")),
    ];
    for (label, value) in rows {
        let _ = writeln!(out, "  {label:<15} {value}");
    }
}

fn describe_frames(out: &mut String, file: &File, path: &Path) -> Result<(), OutputError> {
    let Ok(frames) = file.group("frames") else {
        let _ = writeln!(out, "frames: none (no /frames group)");
        return Ok(());
    };
    let names = sorted_frame_names(&frames, path)?;
    let (Some(first), Some(last)) = (names.first(), names.last()) else {
        let _ = writeln!(out, "frames: 0");
        return Ok(());
    };
    let open = |name: &str| frames.group(name).ctx(path, || format!("cannot open /frames/{name}"));
    let (first_group, last_group) = (open(first)?, open(last)?);
    let t0 = frame_time(&first_group);
    let t1 = frame_time(&last_group);
    let _ = writeln!(out, "frames: {} (time {t0} s .. {t1} s)", names.len());
    let step = read_scalar::<u64>(&last_group, "step").map_or_else(|| "?".to_owned(), |s| s.to_string());
    let _ = writeln!(out, "bodies in last frame {last} (time {t1} s, step {step}):");
    for name in sorted_names(&last_group, path)? {
        let body = last_group.group(&name).ctx(path, || format!("cannot open /frames/{last}/{name}"))?;
        describe_body(out, &name, &body, path)?;
    }
    Ok(())
}

/// Frame group names, ordered by index (names may exceed six digits).
fn sorted_frame_names(frames: &Group, path: &Path) -> Result<Vec<String>, OutputError> {
    let mut names = sorted_names(frames, path)?;
    names.sort_by_key(String::len);
    Ok(names)
}

/// Member names of `group` in increasing name order.
fn sorted_names(group: &Group, path: &Path) -> Result<Vec<String>, OutputError> {
    group
        .member_names_by(IndexType::Name, IterationOrder::Increasing)
        .ctx(path, || format!("cannot list {}", group.name()))
}

fn frame_time(frame: &Group) -> String {
    read_scalar::<f64>(frame, "time").map_or_else(|| "?".to_owned(), |t| format!("{t:?}"))
}

fn describe_body(out: &mut String, name: &str, body: &Group, path: &Path) -> Result<(), OutputError> {
    let mut fields = sorted_names(body, path)?;
    let rows = |dataset: &str| body.dataset(dataset).ok().and_then(|d| d.shape().first().copied());
    let particles = rows(POSITION_FIELD).map_or_else(|| "?".to_owned(), |n| n.to_string());
    let broken = rows(BROKEN_LINKS).map(|m| format!("; broken links: {m}")).unwrap_or_default();
    fields.retain(|f| f != BROKEN_LINKS && f != BROKEN_LINK_TIME);
    let _ = writeln!(out, "  {name}: {particles} particles; fields: {}{broken}", fields.join(", "));
    Ok(())
}

fn describe_series(out: &mut String, file: &File, path: &Path) -> Result<(), OutputError> {
    let Ok(group) = file.group("series") else {
        let _ = writeln!(out, "series: none (no /series group)");
        return Ok(());
    };
    let names = sorted_names(&group, path)?;
    let _ = writeln!(out, "series: {}", names.len());
    for name in names {
        let dataset = group.dataset(&name).ctx(path, || format!("cannot open /series/{name}"))?;
        let rows = dataset.shape().first().copied().unwrap_or(0);
        let columns = dataset
            .attr("columns")
            .and_then(|a| a.read_raw::<VarLenUnicode>())
            .map_or_else(|_| "?".to_owned(), |c| c.iter().map(VarLenUnicode::as_str).collect::<Vec<_>>().join(", "));
        let _ = writeln!(out, "  {name}: {rows} rows; columns: {columns}");
    }
    Ok(())
}

fn read_str(loc: &Location, key: &str) -> Option<String> {
    read_scalar::<VarLenUnicode>(loc, key).map(|s| s.as_str().to_owned())
}

/// Reads scalar attribute `key`, or `None` if it is missing or of another type.
fn read_scalar<T: H5Type>(loc: &Location, key: &str) -> Option<T> {
    loc.attr(key).and_then(|a| a.read_scalar::<T>()).ok()
}
