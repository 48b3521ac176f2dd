//! Write an output file so that a failed run never destroys the file already there:
//! write a sibling temporary file with a unique name, sync it, then rename it over the
//! target. Two writers of the same target never share a temporary file; the last
//! rename wins and the target always holds one complete content.

use std::fs::File;
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};
use tempfile::NamedTempFile;

/// Where the bytes go: a temporary file renamed over the target, or, for a target that
/// is a device or a FIFO (`/dev/null`, `/dev/stdout`), the target itself (renaming over
/// a device would replace the device node with a regular file).
pub enum Sink {
    /// A sibling temporary file, removed unless committed.
    Temp(NamedTempFile),
    /// The target, written in place.
    InPlace(File),
}

impl Write for Sink {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        match self {
            Sink::Temp(t) => t.write(buf),
            Sink::InPlace(f) => f.write(buf),
        }
    }
    fn flush(&mut self) -> io::Result<()> {
        match self {
            Sink::Temp(t) => t.flush(),
            Sink::InPlace(f) => f.flush(),
        }
    }
}

/// A file being written; it replaces `target` only on [`AtomicFile::commit`]. Dropped
/// without a commit, or when the commit fails, the temporary file is removed and
/// `target` is untouched.
pub struct AtomicFile {
    target: PathBuf,
    writer: BufWriter<Sink>,
}

impl AtomicFile {
    /// Start writing a replacement for `target`: a temporary `.NAME.XXXXXX.tmp` in the
    /// same directory (a rename does not cross file systems); a device or FIFO target
    /// is opened and written as it is.
    pub fn create(target: &Path) -> io::Result<Self> {
        let special = std::fs::metadata(target).is_ok_and(|m| !m.is_file() && !m.is_dir());
        if special {
            let file = std::fs::OpenOptions::new().write(true).open(target)?;
            return Ok(Self {
                target: target.to_path_buf(),
                writer: BufWriter::with_capacity(1 << 16, Sink::InPlace(file)),
            });
        }
        let name = target
            .file_name()
            .ok_or_else(|| io::Error::new(io::ErrorKind::InvalidInput, "no file name"))?;
        let dir = match target.parent() {
            Some(d) if !d.as_os_str().is_empty() => d,
            _ => Path::new("."),
        };
        let mut prefix = std::ffi::OsString::from(".");
        prefix.push(name);
        prefix.push(".");
        let temp = tempfile::Builder::new()
            .prefix(&prefix)
            .suffix(".tmp")
            .tempfile_in(dir)?;
        Ok(Self {
            target: target.to_path_buf(),
            writer: BufWriter::with_capacity(1 << 16, Sink::Temp(temp)),
        })
    }

    /// The buffered writer of the temporary file.
    pub fn writer(&mut self) -> &mut BufWriter<Sink> {
        &mut self.writer
    }

    /// Flush, sync and move the finished file over the target. On any failure (a full
    /// disk at the flush or the sync, a failed rename) the temporary file is removed.
    pub fn commit(self) -> io::Result<()> {
        let sink = self.writer.into_inner().map_err(|e| {
            let (error, writer) = e.into_parts();
            discard(writer.into_parts().0);
            error
        })?;
        let temp = match sink {
            Sink::Temp(temp) => temp,
            Sink::InPlace(mut file) => return file.flush(),
        };
        if let Err(e) = temp.as_file().sync_all() {
            let _ = temp.close();
            return Err(e);
        }
        temp.persist(&self.target).map_err(|e| {
            let _ = e.file.close();
            e.error
        })?;
        Ok(())
    }
}

/// Remove a failed write's temporary file now (not only when it is dropped).
fn discard(sink: Sink) {
    if let Sink::Temp(temp) = sink {
        let _ = temp.close();
    }
}

impl Write for AtomicFile {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        self.writer.write(buf)
    }
    fn flush(&mut self) -> io::Result<()> {
        self.writer.flush()
    }
}

/// Write `bytes` to `target` atomically.
pub fn write_atomic(target: &Path, bytes: &[u8]) -> io::Result<()> {
    let mut file = AtomicFile::create(target)?;
    file.write_all(bytes)?;
    file.commit()
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::fs;

    #[test]
    fn uncommitted_write_leaves_the_old_file() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("out.txt");
        fs::write(&path, "old").unwrap();
        {
            let mut f = AtomicFile::create(&path).unwrap();
            f.write_all(b"half-written").unwrap();
        }
        assert_eq!(fs::read_to_string(&path).unwrap(), "old");
        assert_eq!(fs::read_dir(dir.path()).unwrap().count(), 1);
        write_atomic(&path, b"new").unwrap();
        assert_eq!(fs::read_to_string(&path).unwrap(), "new");
    }

    #[test]
    fn two_writers_of_one_path_both_succeed_and_one_content_survives() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("out.txt");
        // Large enough that the two writes overlap in time.
        let contents: Vec<Vec<u8>> = [b'a', b'b'].iter().map(|&c| vec![c; 4 << 20]).collect();
        let barrier = std::sync::Barrier::new(2);
        std::thread::scope(|s| {
            let handles: Vec<_> = contents
                .iter()
                .map(|bytes| {
                    let (path, barrier) = (&path, &barrier);
                    s.spawn(move || {
                        barrier.wait();
                        write_atomic(path, bytes)
                    })
                })
                .collect();
            for h in handles {
                h.join().unwrap().unwrap();
            }
        });
        let back = fs::read(&path).unwrap();
        assert!(contents.contains(&back), "the file mixes both writes");
        assert_eq!(
            fs::read_dir(dir.path()).unwrap().count(),
            1,
            "no temporary left"
        );
    }

    /// A character device of its own in `dir` (root only): `/dev/full` is (1, 7),
    /// `/dev/null` (1, 3).
    fn device(dir: &Path, name: &str, minor: u32) -> Option<PathBuf> {
        use std::os::unix::ffi::OsStrExt;
        let path = dir.join(name);
        let c = std::ffi::CString::new(path.as_os_str().as_bytes()).unwrap();
        // SAFETY: mknod with a NUL-terminated path of our own temporary directory.
        let made =
            unsafe { libc::mknod(c.as_ptr(), libc::S_IFCHR | 0o666, libc::makedev(1, minor)) };
        if made != 0 {
            eprintln!("skipped: mknod needs root");
            return None;
        }
        Some(path)
    }

    fn is_char_device(path: &Path) -> bool {
        use std::os::unix::fs::FileTypeExt;
        fs::metadata(path).unwrap().file_type().is_char_device()
    }

    // Defect of issue 11 (found with it): `-o /dev/full` "succeeded" by renaming a
    // regular file over the device node. Now a device is written in place: ENOSPC is
    // reported, the device stays, and no temporary file is left.
    #[test]
    fn a_device_target_is_written_in_place_and_a_full_one_fails() {
        let dir = tempfile::tempdir().unwrap();
        let (Some(full), Some(null)) =
            (device(dir.path(), "full", 7), device(dir.path(), "null", 3))
        else {
            return;
        };
        let e = write_atomic(&full, &[b'x'; 100_000]).unwrap_err();
        assert_eq!(e.raw_os_error(), Some(libc::ENOSPC), "{e}");
        assert!(is_char_device(&full));
        write_atomic(&null, b"gone").unwrap();
        assert!(is_char_device(&null));
        assert_eq!(
            fs::read_dir(dir.path()).unwrap().count(),
            2,
            "no temporary left"
        );
    }
}
