//! Writing an output file without ever destroying data: `fop replay --export`, `fop gen -o`.
//!
//! Two rules, both found the hard way (issue 19: `fop replay --export csv a.mcap b.mcap`, as
//! a shell expands `*.mcap`, turned the log `a.mcap` into CSV):
//! - [`check_output`] refuses an output that is one of the inputs (the same file, however it
//!   is spelled: hard links, `./`, symlinks) or an existing fopd log, unless forced;
//! - [`AtomicFile`] writes to a temporary file beside the output and renames it over the
//!   output only once everything is written and synced, so a failure (a full disk, a bad
//!   log, Ctrl-C) leaves the old file as it was, and a reader never sees half a file.
//!
//! Outputs are created with mode [`OUTPUT_MODE`] (0640), like the logs they come from: an
//! export holds every logged request and response.

use std::fs::{File, OpenOptions};
use std::io;
use std::os::unix::fs::{MetadataExt, OpenOptionsExt, PermissionsExt};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

/// Permissions of a new output file: the owner reads and writes, the group reads.
pub const OUTPUT_MODE: u32 = 0o640;

/// Why an output was refused.
#[derive(Debug, thiserror::Error)]
pub enum OutputError {
    /// The output is one of the inputs.
    #[error(
        "{out} is also an input ({input}); refusing to overwrite it (pass --force to replace it anyway)"
    )]
    IsInput {
        /// The output as given.
        out: PathBuf,
        /// The input it is.
        input: PathBuf,
    },
    /// The output is an existing fopd log.
    #[error(
        "{0} is an existing fopd log; refusing to overwrite it (did a shell glob such as *.mcap put it in the output's place?); pass --force to replace it"
    )]
    IsLog(PathBuf),
    /// The output is a directory or another non-regular file.
    #[error("{0} exists and is not a regular file")]
    NotAFile(PathBuf),
    /// The file system said no.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// Cause.
        source: io::Error,
    },
}

/// Checks that writing `out` destroys nothing: it must not be one of `inputs` (compared by
/// device and inode, not by name) nor an existing fopd log, unless `force`; it must not be a
/// directory even then. A missing `out` is fine.
pub fn check_output(out: &Path, inputs: &[PathBuf], force: bool) -> Result<(), OutputError> {
    let meta = match std::fs::metadata(out) {
        Ok(m) => m,
        Err(e) if e.kind() == io::ErrorKind::NotFound => return Ok(()),
        Err(source) => {
            return Err(OutputError::Io {
                path: out.to_path_buf(),
                source,
            });
        }
    };
    if !meta.is_file() {
        return Err(OutputError::NotAFile(out.to_path_buf()));
    }
    if force {
        return Ok(());
    }
    for input in inputs {
        if let Ok(m) = std::fs::metadata(input)
            && m.dev() == meta.dev()
            && m.ino() == meta.ino()
        {
            return Err(OutputError::IsInput {
                out: out.to_path_buf(),
                input: input.clone(),
            });
        }
    }
    if crate::read::is_fopd_log(out) {
        return Err(OutputError::IsLog(out.to_path_buf()));
    }
    Ok(())
}

/// A file being written beside its final path; [`AtomicFile::commit`] renames it into place,
/// dropping it uncommitted removes it.
#[derive(Debug)]
pub struct AtomicFile {
    path: PathBuf,
    tmp: PathBuf,
    committed: bool,
}

/// Distinguishes the temporary files of one process.
static NEXT: AtomicU64 = AtomicU64::new(0);

impl AtomicFile {
    /// Creates the temporary file `.<name>.tmp-<pid>-<n>` in `path`'s directory (exclusively,
    /// with mode [`OUTPUT_MODE`]) and returns the guard and the open file.
    pub fn create(path: &Path) -> Result<(AtomicFile, File), OutputError> {
        let io = |source| OutputError::Io {
            path: path.to_path_buf(),
            source,
        };
        let name = path
            .file_name()
            .ok_or_else(|| io(io::Error::other("not a file name")))?;
        let dir = match path.parent() {
            Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
            _ => PathBuf::from("."),
        };
        let tmp = dir.join(format!(
            ".{}.tmp-{}-{}",
            name.to_string_lossy(),
            std::process::id(),
            NEXT.fetch_add(1, Ordering::Relaxed)
        ));
        let file = OpenOptions::new()
            .write(true)
            .create_new(true)
            .mode(OUTPUT_MODE)
            .open(&tmp)
            .map_err(io)?;
        // Exactly OUTPUT_MODE, whatever the umask.
        file.set_permissions(std::fs::Permissions::from_mode(OUTPUT_MODE))
            .map_err(io)?;
        Ok((
            AtomicFile {
                path: path.to_path_buf(),
                tmp,
                committed: false,
            },
            file,
        ))
    }

    /// The final path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The temporary file's path.
    pub fn temp_path(&self) -> &Path {
        &self.tmp
    }

    /// Moves the finished file into place (the writer must have flushed and synced it).
    pub fn commit(mut self) -> Result<(), OutputError> {
        std::fs::rename(&self.tmp, &self.path).map_err(|source| OutputError::Io {
            path: self.path.clone(),
            source,
        })?;
        self.committed = true;
        // Make the rename durable too (best effort: some file systems refuse to sync a
        // directory).
        if let Some(dir) = self.path.parent().filter(|d| !d.as_os_str().is_empty())
            && let Ok(d) = File::open(dir)
        {
            let _ = d.sync_all();
        }
        Ok(())
    }
}

impl Drop for AtomicFile {
    fn drop(&mut self) {
        if !self.committed {
            let _ = std::fs::remove_file(&self.tmp);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Write;

    fn dir(tag: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("fop-log-output-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn an_uncommitted_file_leaves_the_old_one_alone() {
        let d = dir("uncommitted");
        let out = d.join("out.csv");
        std::fs::write(&out, "old").unwrap();
        {
            let (guard, mut f) = AtomicFile::create(&out).unwrap();
            f.write_all(b"half a new fi").unwrap();
            assert!(guard.temp_path().exists());
        }
        assert_eq!(std::fs::read_to_string(&out).unwrap(), "old");
        assert_eq!(
            std::fs::read_dir(&d).unwrap().count(),
            1,
            "the temporary file is gone"
        );
        let (guard, mut f) = AtomicFile::create(&out).unwrap();
        f.write_all(b"new").unwrap();
        f.sync_all().unwrap();
        drop(f);
        guard.commit().unwrap();
        assert_eq!(std::fs::read_to_string(&out).unwrap(), "new");
        let mode = std::fs::metadata(&out).unwrap().permissions().mode() & 0o777;
        assert_eq!(mode, OUTPUT_MODE);
        let _ = std::fs::remove_dir_all(&d);
    }

    #[test]
    fn an_input_is_recognised_however_it_is_spelled() {
        let d = dir("input");
        let a = d.join("a.txt");
        std::fs::write(&a, "x").unwrap();
        let link = d.join("b.txt");
        std::fs::hard_link(&a, &link).unwrap();
        let dotted = d.join(".").join("a.txt");
        for spelled in [&a, &link, &dotted] {
            let e = check_output(spelled, std::slice::from_ref(&a), false).unwrap_err();
            assert!(matches!(e, OutputError::IsInput { .. }), "{e}");
            assert!(e.to_string().contains("--force"), "{e}");
            check_output(spelled, std::slice::from_ref(&a), true).unwrap();
        }
        check_output(&d.join("new.csv"), std::slice::from_ref(&a), false).unwrap();
        assert!(matches!(
            check_output(&d, &[], true),
            Err(OutputError::NotAFile(_))
        ));
        let _ = std::fs::remove_dir_all(&d);
    }
}
