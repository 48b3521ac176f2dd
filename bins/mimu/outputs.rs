//! Output paths checked while the command line is parsed (or, for those with defaults,
//! before any work starts): a missing or read-only directory is refused at once, not
//! after minutes of calibration, measurement or streaming.

use std::path::{Path, PathBuf};

/// An output file (`-o`, `--report`, `--summary`, …), checked before any work starts:
/// its directory exists and this user may create files there (a device or FIFO target
/// must itself be writable; it is written in place).
pub fn output_file(s: &str) -> Result<PathBuf, String> {
    let path = PathBuf::from(s);
    check_output_file(&path)?;
    Ok(path)
}

/// An output directory (`--out-dir`), checked before any work starts: an existing one
/// must be a writable directory, a new one must be creatable (its nearest existing
/// ancestor a writable directory).
pub fn output_dir(s: &str) -> Result<PathBuf, String> {
    let path = PathBuf::from(s);
    check_output_dir(&path)?;
    Ok(path)
}

/// See [`output_file`].
pub fn check_output_file(path: &Path) -> Result<(), String> {
    if path.as_os_str().is_empty() {
        return Err("an empty path: give a file name".into());
    }
    if let Ok(meta) = std::fs::metadata(path) {
        if meta.is_dir() {
            return Err(format!(
                "{} is a directory: give a file name",
                path.display()
            ));
        }
        if !meta.is_file() {
            return writable(path, "");
        }
    }
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    match std::fs::metadata(dir) {
        Err(_) => Err(format!(
            "directory {} does not exist: create it first",
            dir.display()
        )),
        Ok(m) if !m.is_dir() => Err(format!("{} is not a directory", dir.display())),
        Ok(_) => writable(dir, "directory "),
    }
}

/// See [`output_dir`].
pub fn check_output_dir(path: &Path) -> Result<(), String> {
    if path.as_os_str().is_empty() {
        return Err("an empty path: give a directory".into());
    }
    let existing = path
        .ancestors()
        .map(|a| {
            if a.as_os_str().is_empty() {
                Path::new(".")
            } else {
                a
            }
        })
        .find(|a| std::fs::symlink_metadata(a).is_ok())
        .unwrap_or(Path::new("."));
    match std::fs::metadata(existing) {
        Ok(m) if m.is_dir() => writable(existing, "directory "),
        _ => Err(format!(
            "{} is not a directory, so {} cannot be one",
            existing.display(),
            path.display()
        )),
    }
}

/// Whether this user may write `path` (create files in it, for a directory).
fn writable(path: &Path, what: &str) -> Result<(), String> {
    use std::os::unix::ffi::OsStrExt;
    let c = std::ffi::CString::new(path.as_os_str().as_bytes())
        .map_err(|_| format!("{} holds a NUL byte", path.display()))?;
    // SAFETY: access(2) reads the NUL-terminated path we own.
    if unsafe { libc::access(c.as_ptr(), libc::W_OK) } != 0 {
        return Err(format!(
            "{what}{} is not writable: {}",
            path.display(),
            std::io::Error::last_os_error()
        ));
    }
    Ok(())
}
