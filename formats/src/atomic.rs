//! Replace-on-success file writing shared by all writers.
//!
//! Output goes to a temporary file in the target's directory (so the final
//! rename stays on one file system and is atomic); the target is replaced
//! only once the new file is complete, so a failed write never destroys an
//! existing snapshot.

use std::ffi::OsString;
use std::fs::{self, File, OpenOptions};
use std::io;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

static COUNTER: AtomicU64 = AtomicU64::new(0);

/// A fresh temporary path next to `target`, hidden, unique per process
/// and call.
fn temp_path(target: &Path) -> PathBuf {
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    let name = target
        .file_name()
        .map(|s| s.to_os_string())
        .unwrap_or_else(|| OsString::from("out"));
    let mut tmp = OsString::from(".");
    tmp.push(name);
    tmp.push(format!(".tmp.{}.{n}", std::process::id()));
    target.with_file_name(tmp)
}

/// Creates a new, empty temporary file next to `target`.
pub(crate) fn create_temp(target: &Path) -> io::Result<(PathBuf, File)> {
    loop {
        let tmp = temp_path(target);
        match OpenOptions::new().write(true).create_new(true).open(&tmp) {
            Ok(f) => return Ok((tmp, f)),
            Err(e) if e.kind() == io::ErrorKind::AlreadyExists => continue,
            Err(e) => return Err(e),
        }
    }
}

/// Runs `write` on a temporary path next to `target`, then renames it over
/// `target`. On any error the temporary file is removed and `target` is
/// left as it was. `io_err` wraps the I/O errors of this function itself.
pub(crate) fn replace_with<E>(
    target: &Path,
    io_err: impl Fn(io::Error) -> E,
    write: impl FnOnce(&Path) -> Result<(), E>,
) -> Result<(), E> {
    let (tmp, file) = create_temp(target).map_err(&io_err)?;
    drop(file);
    let result = write(&tmp).and_then(|()| {
        // Data on disk before the name points at it.
        File::open(&tmp)
            .and_then(|f| f.sync_all())
            .and_then(|()| fs::rename(&tmp, target))
            .map_err(&io_err)
    });
    if result.is_err() {
        let _ = fs::remove_file(&tmp);
    }
    result
}

/// [`replace_with`] for writers that stream into a buffered `File`.
pub(crate) fn replace_streaming<E>(
    target: &Path,
    io_err: impl Fn(io::Error) -> E,
    write: impl FnOnce(&mut io::BufWriter<File>) -> Result<(), E>,
) -> Result<(), E> {
    replace_with(target, &io_err, |tmp| {
        let file = OpenOptions::new()
            .write(true)
            .truncate(true)
            .open(tmp)
            .map_err(&io_err)?;
        let mut w = io::BufWriter::new(file);
        write(&mut w)?;
        let file = w.into_inner().map_err(|e| io_err(e.into_error()))?;
        drop(file);
        Ok(())
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Write;

    #[test]
    fn failure_keeps_old_file_and_leaves_no_temp() {
        let dir = tempfile::tempdir().unwrap();
        let target = dir.path().join("snap.csv");
        fs::write(&target, "old").unwrap();
        let r: Result<(), io::Error> = replace_streaming(
            &target,
            |e| e,
            |w| {
                w.write_all(b"partial")?;
                Err(io::Error::other("boom"))
            },
        );
        assert!(r.is_err());
        assert_eq!(fs::read_to_string(&target).unwrap(), "old");
        assert_eq!(fs::read_dir(dir.path()).unwrap().count(), 1);

        replace_streaming(&target, |e| e, |w| w.write_all(b"new")).unwrap();
        assert_eq!(fs::read_to_string(&target).unwrap(), "new");
        assert_eq!(fs::read_dir(dir.path()).unwrap().count(), 1);
    }

    #[test]
    fn missing_directory_is_an_error() {
        let dir = tempfile::tempdir().unwrap();
        let target = dir.path().join("no/such/dir/snap.csv");
        let r = replace_streaming(&target, |e| e, |w| w.write_all(b"x"));
        assert!(r.is_err());
    }
}
