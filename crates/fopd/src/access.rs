//! Who can reach the daemon through iceoryx2, and what fopd checks before it trusts the
//! iceoryx2 directories.
//!
//! ## What iceoryx2 allows
//! iceoryx2 0.10 creates its shared-memory segments and its service files for their owner
//! only (segments 0600, static service files 0400, directories 0750 or 0755). Nothing in its
//! configuration changes that; the only other setting is the compile-time cargo feature
//! `dev_permissions` of `iceoryx2-cal`, which opens every segment and file to every user of
//! the machine. There is therefore **no way to share one daemon with a group**: a client
//! must run as the daemon's user (or as root). To serve several users, run a daemon per user
//! (each with its own `service` and `ipc_root`), or run the controllers under the daemon's
//! service account.
//!
//! ## What fopd checks
//! iceoryx2 keeps its service and node files under a root directory (default
//! `/tmp/iceoryx2/`, set with `ipc_root`). Whoever owns that directory, or can write into it,
//! can delete or replace the daemon's service files; if another user creates it first in
//! `/tmp`, it is theirs. Before it creates anything, the daemon ([`check_ipc_dirs`]) refuses a
//! root, `services/` or `nodes/` directory that belongs to another user than itself and root,
//! or that group or others may write; it creates a missing root itself (mode 0750, as
//! iceoryx2 would, owned by it) so that nobody can slip one in between.
//!
//! A client that cannot open the daemon's files gets iceoryx2's bare `InternalError` or
//! `InsufficientPermissions`; [`explain`] turns that into a message that says it is a
//! permission problem and names the uid that owns the directories.

use std::os::unix::ffi::OsStrExt;
use std::os::unix::fs::{DirBuilderExt, MetadataExt, PermissionsExt};
use std::path::{Path, PathBuf};

use iceoryx2::config::Config;
use iceoryx2::prelude::SemanticString;

/// The iceoryx2 configuration of a daemon or client: iceoryx2's defaults with the root
/// directory `root` (`None`: iceoryx2's own, `/tmp/iceoryx2/`).
pub fn ipc_config(root: Option<&Path>) -> Result<Config, String> {
    let mut cfg = Config::global_config().clone();
    if let Some(root) = root {
        let mut bytes = root.as_os_str().as_bytes().to_vec();
        if bytes.last() != Some(&b'/') {
            bytes.push(b'/');
        }
        let path = iceoryx2::prelude::Path::new(&bytes)
            .map_err(|e| format!("ipc_root {}: not an iceoryx2 path ({e:?})", root.display()))?;
        cfg.global.set_root_path(&path);
    }
    Ok(cfg)
}

fn std_path(p: &iceoryx2::prelude::Path) -> PathBuf {
    PathBuf::from(std::ffi::OsStr::from_bytes(p.as_bytes()))
}

/// The root, `services/` and `nodes/` directories of a configuration.
pub fn ipc_dirs(cfg: &Config) -> [PathBuf; 3] {
    [
        std_path(cfg.global.root_path()),
        std_path(&cfg.global.service_dir()),
        std_path(&cfg.global.node_dir()),
    ]
}

/// An iceoryx2 directory the daemon will not use.
#[derive(Debug, thiserror::Error)]
pub enum AccessError {
    /// It belongs to another user.
    #[error(
        "the iceoryx2 directory {path} belongs to uid {owner}, not to this user (uid {me}) or root: that user could delete or replace the daemon's service files. Remove it (as uid {owner} or root), or set ipc_root to a directory of your own"
    )]
    Owner {
        /// The directory.
        path: PathBuf,
        /// Its owner.
        owner: u32,
        /// The daemon's effective uid.
        me: u32,
    },
    /// Group or others may write into it.
    #[error(
        "the iceoryx2 directory {path} is writable by group or others (mode {mode:#o}): anyone could delete or replace the daemon's service files. chmod go-w it, or set ipc_root to a directory of your own"
    )]
    Writable {
        /// The directory.
        path: PathBuf,
        /// Its mode.
        mode: u32,
    },
    /// It is not a directory.
    #[error("the iceoryx2 root {0} exists and is not a directory")]
    NotADirectory(PathBuf),
    /// The file system said no.
    #[error("the iceoryx2 directory {path}: {source}")]
    Io {
        /// The directory.
        path: PathBuf,
        /// Cause.
        source: std::io::Error,
    },
}

/// The effective uid of this process.
pub fn euid() -> u32 {
    // SAFETY: geteuid has no preconditions and cannot fail.
    unsafe { libc::geteuid() }
}

/// Checks one existing directory: owned by us or root, not writable by group or others.
fn check_dir(path: &Path, me: u32) -> Result<(), AccessError> {
    let meta = std::fs::symlink_metadata(path).map_err(|source| AccessError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    if meta.uid() != me && meta.uid() != 0 {
        return Err(AccessError::Owner {
            path: path.to_path_buf(),
            owner: meta.uid(),
            me,
        });
    }
    if meta.file_type().is_symlink() {
        // A link of our own or root's: what it points to must pass too.
        let target = std::fs::canonicalize(path).map_err(|source| AccessError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        return check_dir(&target, me);
    }
    if !meta.is_dir() {
        return Err(AccessError::NotADirectory(path.to_path_buf()));
    }
    let mode = meta.permissions().mode() & 0o7777;
    if mode & 0o022 != 0 {
        return Err(AccessError::Writable {
            path: path.to_path_buf(),
            mode,
        });
    }
    Ok(())
}

/// Checks the iceoryx2 directories of `cfg` before the daemon uses them (see the module
/// docs); creates a missing root directory, mode 0750.
pub fn check_ipc_dirs(cfg: &Config) -> Result<(), AccessError> {
    let me = euid();
    let [root, services, nodes] = ipc_dirs(cfg);
    let root_trimmed = PathBuf::from(root.as_os_str().to_string_lossy().trim_end_matches('/'));
    if std::fs::symlink_metadata(&root_trimmed).is_err() {
        match std::fs::DirBuilder::new().mode(0o750).create(&root_trimmed) {
            Ok(()) => {
                // Exactly 0750 (as iceoryx2 makes it), whatever the umask.
                let _ =
                    std::fs::set_permissions(&root_trimmed, std::fs::Permissions::from_mode(0o750));
            }
            // Someone made it in the meantime: it is checked below like any other.
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {}
            Err(source) => {
                return Err(AccessError::Io {
                    path: root_trimmed,
                    source,
                });
            }
        }
    }
    check_dir(&root_trimmed, me)?;
    for dir in [services, nodes] {
        let dir = PathBuf::from(dir.as_os_str().to_string_lossy().trim_end_matches('/'));
        if std::fs::symlink_metadata(&dir).is_ok() {
            check_dir(&dir, me)?;
        }
    }
    Ok(())
}

/// The owner of the first iceoryx2 directory of `cfg` that is not ours, if any.
pub fn foreign_owner(cfg: &Config) -> Option<(PathBuf, u32)> {
    let me = euid();
    ipc_dirs(cfg).into_iter().find_map(|d| {
        let d = PathBuf::from(d.as_os_str().to_string_lossy().trim_end_matches('/'));
        let m = std::fs::metadata(&d).ok()?;
        (m.uid() != me).then_some((d, m.uid()))
    })
}

/// The message for a failed iceoryx2 call `what` (e.g. `create node`) with error `err`:
/// when the directories belong to another user, it says that this is a permission problem
/// and names the owner's uid; otherwise it is iceoryx2's own message.
pub fn explain(cfg: &Config, what: &str, err: &str) -> String {
    match foreign_owner(cfg) {
        Some((dir, owner)) if owner != 0 || euid() != 0 => format!(
            "{what}: {err}: permission denied: the iceoryx2 directory {} belongs to uid {owner}, and iceoryx2 shares its memory only with processes of the same user (this process is uid {}); run this client as uid {owner}, or start a daemon of your own (see the README's security section)",
            dir.display(),
            euid()
        ),
        _ => format!("{what}: {err}"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dir(tag: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("fopd-access-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        d
    }

    #[test]
    fn a_missing_root_is_created_ours_and_owner_only_writable() {
        let d = dir("missing");
        let cfg = ipc_config(Some(&d)).unwrap();
        check_ipc_dirs(&cfg).unwrap();
        let m = std::fs::metadata(&d).unwrap();
        assert_eq!(m.uid(), euid());
        assert_eq!(m.permissions().mode() & 0o777, 0o750);
        let _ = std::fs::remove_dir_all(&d);
    }

    #[test]
    fn a_world_writable_root_or_services_dir_is_refused() {
        let d = dir("writable");
        std::fs::create_dir_all(d.join("services")).unwrap();
        let cfg = ipc_config(Some(&d)).unwrap();
        std::fs::set_permissions(&d, std::fs::Permissions::from_mode(0o1777)).unwrap();
        let e = check_ipc_dirs(&cfg).unwrap_err().to_string();
        assert!(
            e.contains("writable by group or others") && e.contains("0o1777"),
            "{e}"
        );
        std::fs::set_permissions(&d, std::fs::Permissions::from_mode(0o755)).unwrap();
        std::fs::set_permissions(d.join("services"), std::fs::Permissions::from_mode(0o775))
            .unwrap();
        let e = check_ipc_dirs(&cfg).unwrap_err().to_string();
        assert!(e.contains("services"), "{e}");
        std::fs::set_permissions(d.join("services"), std::fs::Permissions::from_mode(0o750))
            .unwrap();
        check_ipc_dirs(&cfg).unwrap();
        let _ = std::fs::remove_dir_all(&d);
    }
}
