//! [`Target`]: the result file of a run, checked and taken before anything is written to it.
//!
//! A run must not destroy what it may not replace. Before the HDF5 file is created (which truncates it),
//! [`Target::claim`] refuses:
//!
//! * an output that *is* the input scenario: the same file, whatever path names it (symbolic or hard link,
//!   `./`, `..`), compared by device and inode; likewise its XDMF sidecar. Refused even with `force`;
//! * an existing path that is not a regular file (a directory, a device such as `/dev/null`);
//! * an existing file that is not an HDF5 file written by fissure (no HDF5 signature, or no root attribute
//!   `fissure_version`), and a sidecar that is not fissure's XDMF, unless `force`;
//! * a file another process holds: a run writing it, or a reader with it open under HDF5's file lock.
//!
//! The claim opens the file without truncating it and takes an exclusive, non-blocking `flock` on it, which
//! it holds for as long as the [`super::OutputWriter`] lives; HDF5's own locking is switched off for the
//! writer (it would conflict with ours), while readers keep theirs: HDF5's shared lock of a reader and our
//! exclusive one exclude each other, as HDF5's did. A second run on the same output is therefore refused
//! before it truncates anything, and the first run's file stays intact. The lock is released when the
//! process ends, however it ends, so a killed run never blocks the next one.

use std::fs;
use std::io::Read;
use std::path::{Path, PathBuf};

use super::{xdmf_path, OutputError};

/// The 8-byte signature an HDF5 file starts with (at offset 0 without a user block, as fissure writes).
const HDF5_SIGNATURE: &[u8; 8] = b"\x89HDF\r\n\x1a\n";

/// The output of one run: checked against the input and what exists there, and locked.
#[derive(Debug)]
pub struct Target {
    path: PathBuf,
    /// The file, held open for its exclusive lock (released on drop).
    _lock: fs::File,
}

impl Target {
    /// Checks that `path` may be written by a run of the scenario `input` and takes it (module docs).
    /// `force` allows replacing an existing file that fissure did not write. Nothing is written or truncated;
    /// a file that did not exist is created empty (and removed again if the claim is refused after that).
    pub fn claim(path: &Path, input: Option<&Path>, force: bool) -> Result<Self, OutputError> {
        let xmf = xdmf_path(path);
        if xmf == path {
            return Err(OutputError::invalid(
                path,
                "the HDF5 file must not have the extension .xmf of its XDMF sidecar",
            ));
        }
        if path.file_name().is_none() {
            return Err(OutputError::invalid(path, "output path has no file name"));
        }
        if let Some(input) = input {
            for (p, what) in [(path, "the output"), (xmf.as_path(), "the output's XDMF sidecar")] {
                if same_file(p, input) {
                    return Err(refused(
                        path,
                        format!(
                            "{what} {} is the scenario file {} itself; writing would destroy the scenario \
                             (refused even with --force): choose another output with -o",
                            p.display(),
                            input.display()
                        ),
                    ));
                }
            }
        }
        for p in [path, xmf.as_path()] {
            if let Ok(m) = fs::metadata(p) {
                if !m.is_file() {
                    return Err(refused(
                        path,
                        format!("{} exists and is not a regular file; it is never replaced", p.display()),
                    ));
                }
            }
        }
        let existed = path.exists();
        let file = fs::OpenOptions::new().read(true).write(true).create(true).truncate(false).open(path).map_err(
            |source| OutputError::Io { path: path.to_path_buf(), what: "cannot open the output".into(), source },
        )?;
        let release = |file: fs::File| {
            drop(file);
            if !existed {
                let _ = fs::remove_file(path);
            }
        };
        if let Err(e) = lock_exclusive(&file) {
            release(file);
            return Err(match e {
                Some(source) => {
                    OutputError::Io { path: path.to_path_buf(), what: "cannot lock the output".into(), source }
                }
                None => refused(
                    path,
                    "another process has it open (a run writing it, or a reader holding its HDF5 lock); \
                     nothing was written",
                ),
            });
        }
        if !force {
            let result =
                existed.then(|| not_fissure_result(path, &file)).flatten().map(|why| (path.to_path_buf(), why));
            let sidecar = || fs::read(&xmf).ok().and_then(|text| not_fissure_xdmf(&text)).map(|why| (xmf.clone(), why));
            if let Some((p, why)) = result.or_else(sidecar) {
                release(file);
                return Err(refused(
                    path,
                    format!(
                        "{} exists and is not {why}; it is left as it is (pass --force to replace it)",
                        p.display()
                    ),
                ));
            }
        }
        Ok(Self { path: path.to_path_buf(), _lock: file })
    }

    /// The output path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Makes sure the file's blocks reach at least `len` bytes (`posix_fallocate`), so that HDF5's writes
    /// below `len` cannot fail for want of space: a full disk (or the size limit) is met here, before a
    /// frame is started, and not in the middle of HDF5's writes. HDF5 accepts a file longer than its
    /// allocation and trims it when it flushes or closes.
    pub(crate) fn reserve(&self, len: u64) -> std::io::Result<()> {
        let have = self._lock.metadata()?.len();
        if have >= len {
            return Ok(());
        }
        allocate(&self._lock, have, len - have)
    }
}

#[cfg(unix)]
fn allocate(file: &fs::File, offset: u64, len: u64) -> std::io::Result<()> {
    use std::os::unix::io::AsRawFd;
    let (Ok(offset), Ok(len)) = (libc::off_t::try_from(offset), libc::off_t::try_from(len)) else {
        return Err(std::io::Error::from_raw_os_error(libc::EFBIG));
    };
    // SAFETY: posix_fallocate on a descriptor borrowed open; it touches no memory of ours.
    match unsafe { libc::posix_fallocate(file.as_raw_fd(), offset, len) } {
        0 => Ok(()),
        // file systems without fallocate: nothing to reserve with
        libc::EOPNOTSUPP | libc::EINVAL => Ok(()),
        e => Err(std::io::Error::from_raw_os_error(e)),
    }
}

#[cfg(not(unix))]
fn allocate(_file: &fs::File, _offset: u64, _len: u64) -> std::io::Result<()> {
    Ok(())
}

fn refused(path: &Path, what: impl Into<String>) -> OutputError {
    OutputError::Refused { path: path.to_path_buf(), what: what.into() }
}

/// Whether `a` and `b` name one existing file (device and inode on Unix, canonical paths elsewhere).
fn same_file(a: &Path, b: &Path) -> bool {
    #[cfg(unix)]
    {
        use std::os::unix::fs::MetadataExt;
        match (fs::metadata(a), fs::metadata(b)) {
            (Ok(x), Ok(y)) => x.dev() == y.dev() && x.ino() == y.ino(),
            _ => false,
        }
    }
    #[cfg(not(unix))]
    {
        match (fs::canonicalize(a), fs::canonicalize(b)) {
            (Ok(x), Ok(y)) => x == y,
            _ => false,
        }
    }
}

/// Why the existing `file` at `path` is not a result fissure wrote (`None` when it is one, or is empty).
fn not_fissure_result(path: &Path, mut file: &fs::File) -> Option<String> {
    let mut head = [0u8; 8];
    let mut n = 0;
    while n < head.len() {
        match file.read(&mut head[n..]) {
            Ok(0) => break,
            Ok(k) => n += k,
            Err(_) => return Some("a readable file".into()),
        }
    }
    if n == 0 {
        return None;
    }
    if n < head.len() || &head != HDF5_SIGNATURE {
        return Some("an HDF5 file".into());
    }
    let opened = hdf5::File::with_options().with_fapl(|fapl| fapl.file_locking(false)).open(path);
    match opened {
        Err(_) => Some("an HDF5 file that can be read".into()),
        Ok(f) if f.attr("fissure_version").is_err() => {
            Some("a fissure result (an HDF5 file without the root attribute `fissure_version`)".into())
        }
        Ok(_) => None,
    }
}

/// Why `text` is not an XDMF sidecar fissure wrote (`None` when it is one, or is empty).
fn not_fissure_xdmf(text: &[u8]) -> Option<String> {
    if text.is_empty() {
        return None;
    }
    let text = String::from_utf8_lossy(text);
    let ours = text.starts_with("<?xml") && text.contains("<Xdmf") && text.contains(r#"<Grid Name="fissure""#);
    (!ours).then(|| "an XDMF sidecar written by fissure".into())
}

/// Takes an exclusive lock on `file` without waiting: `Err(None)` when another process holds a lock on it,
/// `Err(Some(e))` when locking itself failed.
#[cfg(unix)]
fn lock_exclusive(file: &fs::File) -> Result<(), Option<std::io::Error>> {
    use std::os::unix::io::AsRawFd;
    // SAFETY: flock on a descriptor this function borrows open; it touches no memory.
    let rc = unsafe { libc::flock(file.as_raw_fd(), libc::LOCK_EX | libc::LOCK_NB) };
    if rc == 0 {
        return Ok(());
    }
    let e = std::io::Error::last_os_error();
    if e.raw_os_error() == Some(libc::EWOULDBLOCK) {
        Err(None)
    } else {
        Err(Some(e))
    }
}

/// Without `flock`, HDF5's own file locking (kept on for the writer there) is the only guard.
#[cfg(not(unix))]
fn lock_exclusive(_file: &fs::File) -> Result<(), Option<std::io::Error>> {
    Ok(())
}
