//! Where an instance's iceoryx2 files live, and who may touch them: mimu's security
//! model against other local users (docs/pipeline.md, "Who can open an instance").
//!
//! - The iceoryx2 root (node and service files) is a directory private to the user:
//!   [`IPC_DIR_ENV`] if set, else `/run/mimu` for root, `$XDG_RUNTIME_DIR/mimu` for a
//!   user with a runtime directory, else `/tmp/mimu-<uid>`. It is created 0700; an
//!   existing one must be a real directory (never a symlink) owned by this user and
//!   closed to others (it is never changed in place).
//! - `/dev/shm` is flat and shared by every user, and iceoryx2 0.10 names its
//!   segments from the instance's prefix alone: before a node is created, a file there
//!   under the instance's name that is not this user's (another owner, a symlink, not
//!   a regular file) is removed when running as root and refused otherwise. The node
//!   counter, which iceoryx2 always makes 0666, is tightened to 0600 right after. The
//!   counter is never deleted by iceoryx2: the last mimu role out removes it
//!   (`service::close_instance_if_last`), but one a foreign node outlives stays until
//!   the instance's next start reuses it (documented in docs/pipeline.md).
//! - [`SHARE_GROUP_ENV`] names a group to share the root directory with on purpose
//!   (02770, that group); iceoryx2 0.10 still creates every segment and service file
//!   owner-only, so members of the group can list the instance but not open it.

use std::ffi::CString;
use std::os::unix::ffi::OsStrExt;
use std::os::unix::fs::{MetadataExt, PermissionsExt};
use std::path::{Path, PathBuf};
use thiserror::Error;

/// Environment variable naming the iceoryx2 root directory to use instead of the
/// default (an absolute path; created if missing, checked like the default one).
pub const IPC_DIR_ENV: &str = "MIMU_IPC_DIR";
/// Environment variable naming a group (name or number) to share the root directory
/// with: it is then `/tmp/mimu-g<gid>` (or [`IPC_DIR_ENV`]), mode 02770, that group.
pub const SHARE_GROUP_ENV: &str = "MIMU_SHARE_GROUP";
/// The directory of POSIX shared memory on Linux (flat: no directories inside).
pub const SHM_DIR: &str = "/dev/shm";

/// Who the root directory is for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Access {
    /// This user only (0700).
    Private,
    /// This user and the members of the group with this id (02770).
    Group(u32),
}

/// The iceoryx2 root directory this process uses.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct IpcRoot {
    /// The directory.
    pub path: PathBuf,
    /// Who it is for.
    pub access: Access,
}

/// The root directory cannot be chosen, made or trusted.
#[derive(Debug, Error)]
pub enum IpcRootError {
    /// [`IPC_DIR_ENV`] is not an absolute path.
    #[error(
        "{IPC_DIR_ENV}={:?} is not an absolute path: give the full path of a directory",
        path.display().to_string()
    )]
    NotAbsolute {
        /// The path the variable gives.
        path: PathBuf,
    },
    /// [`SHARE_GROUP_ENV`] names no group of this system.
    #[error("{SHARE_GROUP_ENV}={group:?} is no group of this system: give a group name or number")]
    UnknownGroup {
        /// The variable's value.
        group: String,
    },
    /// The path is a symbolic link (which another user may have planted).
    #[error(
        "{0} is a symbolic link: mimu never follows one for its iceoryx2 files; remove it \
         (`rm {0}`) or set {IPC_DIR_ENV} to a directory of your own"
    )]
    Symlink(PathBuf),
    /// The path exists and is not a directory.
    #[error("{0} is not a directory: remove it or set {IPC_DIR_ENV} to a directory of your own")]
    NotADirectory(PathBuf),
    /// The directory belongs to another user.
    #[error(
        "{path} belongs to {owner}, not to this user (uid {me}): another user may have \
         created it to read or redirect this user's iceoryx2 files; remove it as root, or \
         set {IPC_DIR_ENV} to a directory of your own"
    )]
    NotOurs {
        /// The directory.
        path: PathBuf,
        /// Its owner, `uid N (name)`.
        owner: String,
        /// This process's effective uid.
        me: u32,
    },
    /// A group directory has another group.
    #[error(
        "{path} has group {found}, not the group {wanted} of {SHARE_GROUP_ENV}: `chgrp \
         {wanted} {path}` as its owner, or remove it"
    )]
    WrongGroup {
        /// The directory.
        path: PathBuf,
        /// Its group id.
        found: u32,
        /// The group asked for.
        wanted: u32,
    },
    /// The directory is open to more users than it is for. It is never changed in
    /// place (it may be a directory like `/tmp` given by mistake).
    #[error(
        "{path} is open to other users (mode {mode:04o}, wanted {wanted:04o}): if it is a \
         directory for mimu alone, `chmod {wanted:o} {path}`; else set {IPC_DIR_ENV} to a \
         new directory"
    )]
    OpenToOthers {
        /// The directory.
        path: PathBuf,
        /// Its mode bits.
        mode: u32,
        /// The mode it must have.
        wanted: u32,
    },
    /// A file system call on the directory failed.
    #[error("cannot {what} {path}")]
    Io {
        /// What was being done.
        what: &'static str,
        /// The path.
        path: PathBuf,
        /// The system's error.
        #[source]
        source: std::io::Error,
    },
    /// A file in `/dev/shm` under the instance's name belongs to another user (not
    /// removable without root).
    #[error(
        "{path} belongs to {owner}, not to this user: another user has taken this \
         instance's name in {SHM_DIR} (to block or spy on it); ask its owner or root to \
         remove it, or use another --instance"
    )]
    ForeignFile {
        /// The file.
        path: PathBuf,
        /// Its owner, `uid N (name)`.
        owner: String,
    },
    /// With [`SHARE_GROUP_ENV`]: the instance was made by another user, whose
    /// segments iceoryx2 0.10 creates owner-only.
    #[error(
        "{path} belongs to {owner}: the instance was started by another user, and \
         iceoryx2 0.10 creates its segments for their owner only ({SHARE_GROUP_ENV} \
         shares the directory, not the segments); run every role of a shared instance \
         as one user"
    )]
    NotShareable {
        /// The file.
        path: PathBuf,
        /// Its owner, `uid N (name)`.
        owner: String,
    },
}

/// This process's effective user id.
pub fn euid() -> u32 {
    // SAFETY: geteuid only reads process state.
    unsafe { libc::geteuid() }
}

/// `uid N (name)`, or `uid N` when the system has no name for it.
pub fn describe_user(uid: u32) -> String {
    let mut buf = vec![0u8; 4096];
    // SAFETY: an all-zero passwd is a valid out-value; getpwuid_r writes the strings
    // into `buf`, whose length we pass, and sets `result` to null or to `pwd`.
    let mut pwd: libc::passwd = unsafe { std::mem::zeroed() };
    let mut result = std::ptr::null_mut();
    let rc = unsafe {
        libc::getpwuid_r(
            uid,
            &mut pwd,
            buf.as_mut_ptr().cast(),
            buf.len(),
            &mut result,
        )
    };
    if rc != 0 || result.is_null() {
        return format!("uid {uid}");
    }
    // SAFETY: on success pw_name points at a NUL-terminated string inside `buf`.
    let name = unsafe { std::ffi::CStr::from_ptr(pwd.pw_name) };
    format!("uid {uid} ({})", name.to_string_lossy())
}

/// The group id named by `spec` (a name, or a number).
fn group_id(spec: &str) -> Result<u32, IpcRootError> {
    let unknown = || IpcRootError::UnknownGroup {
        group: spec.to_string(),
    };
    if let Ok(gid) = spec.trim().parse::<u32>() {
        return Ok(gid);
    }
    let name = CString::new(spec.trim()).map_err(|_| unknown())?;
    let mut buf = vec![0u8; 16384];
    // SAFETY: as in describe_user, for getgrnam_r with a NUL-terminated name.
    let mut grp: libc::group = unsafe { std::mem::zeroed() };
    let mut result = std::ptr::null_mut();
    let rc = unsafe {
        libc::getgrnam_r(
            name.as_ptr(),
            &mut grp,
            buf.as_mut_ptr().cast(),
            buf.len(),
            &mut result,
        )
    };
    if rc != 0 || result.is_null() {
        return Err(unknown());
    }
    Ok(grp.gr_gid)
}

/// The root directory this process would use, from its environment (nothing is
/// created or checked: see [`ensure`]).
pub fn choose() -> Result<IpcRoot, IpcRootError> {
    let access = match std::env::var(SHARE_GROUP_ENV) {
        Ok(g) if !g.trim().is_empty() => Access::Group(group_id(&g)?),
        _ => Access::Private,
    };
    let uid = euid();
    let path = match std::env::var_os(IPC_DIR_ENV) {
        Some(dir) if !dir.is_empty() => {
            let dir = PathBuf::from(dir);
            if !dir.is_absolute() {
                return Err(IpcRootError::NotAbsolute { path: dir });
            }
            dir
        }
        _ => match access {
            Access::Group(gid) => PathBuf::from(format!("/tmp/mimu-g{gid}")),
            Access::Private if uid == 0 && trusted_parent(Path::new("/run"), 0) => {
                PathBuf::from("/run/mimu")
            }
            Access::Private => match std::env::var_os("XDG_RUNTIME_DIR") {
                Some(run) if trusted_parent(Path::new(&run), uid) => Path::new(&run).join("mimu"),
                _ => PathBuf::from(format!("/tmp/mimu-{uid}")),
            },
        },
    };
    Ok(IpcRoot { path, access })
}

/// Whether `dir` is a real directory owned by `uid` that nobody else may write to
/// (so nobody else can plant a name in it).
fn trusted_parent(dir: &Path, uid: u32) -> bool {
    dir.is_absolute()
        && std::fs::symlink_metadata(dir)
            .is_ok_and(|m| m.is_dir() && m.uid() == uid && m.mode() & 0o022 == 0)
}

/// Create the root directory if it is missing and check that it can be trusted: not
/// a symlink, a directory, ours (private) or of the group (shared), closed to
/// everyone else (refused, never changed in place, if it is not).
pub fn ensure(root: &IpcRoot) -> Result<(), IpcRootError> {
    let path = &root.path;
    let io = |what, source| IpcRootError::Io {
        what,
        path: path.clone(),
        source,
    };
    // mkdir never follows a symlink in the last component: one planted there makes it
    // fail with EEXIST and the lstat below refuses it.
    let wanted = match root.access {
        Access::Private => 0o700,
        Access::Group(_) => 0o2770,
    };
    match std::fs::create_dir(path) {
        Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {}
        Err(e) => return Err(io("create the iceoryx2 root directory", e)),
        Ok(()) => {
            // Ours, just made: give it its group and mode (mkdir applied the umask).
            if let Access::Group(gid) = root.access {
                chown_group(path, gid).map_err(|e| io("give the group of", e))?;
            }
            std::fs::set_permissions(path, std::fs::Permissions::from_mode(wanted))
                .map_err(|e| io("set the mode of", e))?;
        }
    }
    check_existing(root)
}

/// Whether the existing root directory can be trusted, changing nothing: what
/// [`ensure`] says of it once it exists (not a symlink, a directory, ours or of the
/// group, closed to everyone else). `mimu info --json` reports it as is.
pub fn check_existing(root: &IpcRoot) -> Result<(), IpcRootError> {
    let path = &root.path;
    let meta = std::fs::symlink_metadata(path).map_err(|source| IpcRootError::Io {
        what: "inspect",
        path: path.clone(),
        source,
    })?;
    if meta.file_type().is_symlink() {
        return Err(IpcRootError::Symlink(path.clone()));
    }
    if !meta.is_dir() {
        return Err(IpcRootError::NotADirectory(path.clone()));
    }
    let me = euid();
    let mode = meta.mode() & 0o7777;
    let (closed, wanted) = match root.access {
        Access::Private => {
            if meta.uid() != me {
                return Err(IpcRootError::NotOurs {
                    path: path.clone(),
                    owner: describe_user(meta.uid()),
                    me,
                });
            }
            (mode & 0o077 == 0, 0o700)
        }
        Access::Group(gid) => {
            // Only root or a member of the group can give a directory this group, so
            // its owner is one of the people it is shared with.
            if meta.gid() != gid {
                return Err(IpcRootError::WrongGroup {
                    path: path.clone(),
                    found: meta.gid(),
                    wanted: gid,
                });
            }
            (mode & 0o007 == 0, 0o2770)
        }
    };
    if !closed {
        return Err(IpcRootError::OpenToOthers {
            path: path.clone(),
            mode,
            wanted,
        });
    }
    Ok(())
}

fn chown_group(path: &Path, gid: u32) -> std::io::Result<()> {
    let c = CString::new(path.as_os_str().as_bytes())?;
    // SAFETY: lchown on a NUL-terminated path; uid -1 keeps the owner.
    if unsafe { libc::lchown(c.as_ptr(), u32::MAX, gid) } != 0 {
        return Err(std::io::Error::last_os_error());
    }
    Ok(())
}

/// Whether `name` (a file in [`SHM_DIR`]) is one of the instance with file prefix
/// `prefix`: iceoryx2 names every segment `<prefix><40 hex digits>_…`, so an instance
/// whose name merely starts the same (`a` and `a_b`) is not taken for it.
pub fn is_instance_shm_name(name: &str, prefix: &str) -> bool {
    let Some(rest) = name.strip_prefix(prefix) else {
        return false;
    };
    rest.len() > 41
        && rest.as_bytes()[..40].iter().all(u8::is_ascii_hexdigit)
        && rest.as_bytes()[40] == b'_'
}

/// Whether a file of [`SHM_DIR`] is this user's to use under `access`: a regular
/// file (not a symlink) owned by us, or by the sharing group.
fn is_ours(meta: &std::fs::Metadata, access: Access) -> bool {
    meta.file_type().is_file()
        && (meta.uid() == euid() || matches!(access, Access::Group(g) if meta.gid() == g))
}

/// Before a node of the instance is created: every file in [`SHM_DIR`] under the
/// instance's prefix that is not ours (another owner, a symlink, a directory) is
/// removed when running as root (which may delete it from the sticky directory) and
/// refused otherwise. Returns the files removed.
pub fn reclaim_shm_names(prefix: &str, access: Access) -> Result<Vec<PathBuf>, IpcRootError> {
    let mut removed = Vec::new();
    let Ok(entries) = std::fs::read_dir(SHM_DIR) else {
        return Ok(removed);
    };
    for entry in entries.flatten() {
        if !is_instance_shm_name(&entry.file_name().to_string_lossy(), prefix) {
            continue;
        }
        let path = entry.path();
        let Ok(meta) = std::fs::symlink_metadata(&path) else {
            continue; // gone meanwhile
        };
        if is_ours(&meta, access) {
            continue;
        }
        if euid() != 0 {
            let owner = describe_user(meta.uid());
            return Err(match access {
                Access::Group(_) if meta.file_type().is_file() => {
                    IpcRootError::NotShareable { path, owner }
                }
                _ => IpcRootError::ForeignFile { path, owner },
            });
        }
        match std::fs::remove_file(&path) {
            Ok(()) => removed.push(path),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
            Err(source) => {
                return Err(IpcRootError::Io {
                    what: "remove another user's file",
                    path,
                    source,
                })
            }
        }
    }
    Ok(removed)
}

/// Close a file of ours in [`SHM_DIR`] to everyone else: mode 0600 (private) or 0660
/// with the sharing group. iceoryx2 0.10 creates the node counter 0666 with `fchmod`
/// (the umask does not apply), so anyone could truncate it and block every new node
/// of the instance; it is tightened right after the node that made it exists. A
/// file that is not ours (a symlink included) is left alone.
pub fn tighten_shm_file(path: &Path, access: Access) -> Result<(), IpcRootError> {
    let Ok(meta) = std::fs::symlink_metadata(path) else {
        return Ok(());
    };
    if !meta.file_type().is_file() || meta.uid() != euid() {
        return Ok(());
    }
    let io = |what, source| IpcRootError::Io {
        what,
        path: path.to_path_buf(),
        source,
    };
    let wanted = match access {
        Access::Private => 0o600,
        Access::Group(gid) => {
            if meta.gid() != gid {
                chown_group(path, gid).map_err(|e| io("give the group of", e))?;
            }
            0o660
        }
    };
    if meta.mode() & 0o777 != wanted {
        std::fs::set_permissions(path, std::fs::Permissions::from_mode(wanted))
            .map_err(|e| io("restrict the mode of", e))?;
    }
    Ok(())
}

/// Remove a node counter of ours that is empty although initialised (readable: a
/// counter still being made is write-only): iceoryx2 0.10 waits forever on an empty
/// one (its open loop has no time limit for a zero-size mapping), so a counter
/// truncated before [`tighten_shm_file`] closed it would hang every new role.
/// Returns whether it was removed.
pub fn remove_empty_counter(path: &Path) -> Result<bool, IpcRootError> {
    let Ok(meta) = std::fs::symlink_metadata(path) else {
        return Ok(false);
    };
    if !meta.file_type().is_file()
        || meta.uid() != euid()
        || meta.len() != 0
        || meta.mode() & 0o444 == 0
    {
        return Ok(false);
    }
    match std::fs::remove_file(path) {
        Ok(()) => Ok(true),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(false),
        Err(source) => Err(IpcRootError::Io {
            what: "remove the empty node counter",
            path: path.to_path_buf(),
            source,
        }),
    }
}

/// Mode, owner and group of a directory (not following a symlink), for `mimu info`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct DirFacts {
    /// Permission bits (with setgid and sticky).
    pub mode: u32,
    /// Owner's user id.
    pub uid: u32,
    /// Group id.
    pub gid: u32,
    /// Whether the path is a symbolic link.
    pub symlink: bool,
}

/// [`DirFacts`] of `path`, or `None` when it does not exist.
pub fn dir_facts(path: &Path) -> Option<DirFacts> {
    let meta = std::fs::symlink_metadata(path).ok()?;
    Some(DirFacts {
        mode: meta.mode() & 0o7777,
        uid: meta.uid(),
        gid: meta.gid(),
        symlink: meta.file_type().is_symlink(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn private(path: &Path) -> IpcRoot {
        IpcRoot {
            path: path.to_path_buf(),
            access: Access::Private,
        }
    }

    #[test]
    fn a_missing_directory_is_made_private() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path().join("root");
        ensure(&private(&dir)).unwrap();
        let f = dir_facts(&dir).unwrap();
        assert_eq!(f.mode, 0o700);
        assert_eq!(f.uid, euid());
        // Again: it exists now and is accepted as it is.
        ensure(&private(&dir)).unwrap();
    }

    /// Never changed in place: `MIMU_IPC_DIR=/tmp` by mistake must not close /tmp.
    #[test]
    fn an_open_directory_of_ours_is_refused_not_changed() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path().join("root");
        std::fs::create_dir(&dir).unwrap();
        std::fs::set_permissions(&dir, std::fs::Permissions::from_mode(0o1777)).unwrap();
        let e = ensure(&private(&dir)).unwrap_err();
        assert!(matches!(e, IpcRootError::OpenToOthers { .. }), "{e}");
        assert!(e.to_string().contains("chmod 700"), "{e}");
        assert_eq!(dir_facts(&dir).unwrap().mode, 0o1777);
    }

    /// The defect: `/tmp/iceoryx2` planted as a symlink was followed.
    #[test]
    fn a_symlink_is_refused_and_not_followed() {
        let tmp = tempfile::tempdir().unwrap();
        let target = tmp.path().join("elsewhere");
        std::fs::create_dir(&target).unwrap();
        std::fs::set_permissions(&target, std::fs::Permissions::from_mode(0o777)).unwrap();
        let link = tmp.path().join("root");
        std::os::unix::fs::symlink(&target, &link).unwrap();
        let e = ensure(&private(&link)).unwrap_err();
        assert!(matches!(e, IpcRootError::Symlink(_)), "{e}");
        assert!(e.to_string().contains(&link.display().to_string()), "{e}");
        // The target was not touched through the link.
        assert_eq!(dir_facts(&target).unwrap().mode, 0o777);
    }

    #[test]
    fn a_file_in_its_place_is_refused() {
        let tmp = tempfile::tempdir().unwrap();
        let file = tmp.path().join("root");
        std::fs::write(&file, b"").unwrap();
        let e = ensure(&private(&file)).unwrap_err();
        assert!(matches!(e, IpcRootError::NotADirectory(_)), "{e}");
    }

    #[test]
    fn instance_names_in_shm_are_matched_exactly() {
        let hash = "9204dd183d1c4d8e1ff592a30766ffa6765aa8b5";
        assert!(is_instance_shm_name(
            &format!("mimu_a_{hash}_node.0_10_0.global_mgmt"),
            "mimu_a_"
        ));
        assert!(!is_instance_shm_name(
            &format!("mimu_a_b_{hash}_1.data"),
            "mimu_a_"
        ));
        assert!(is_instance_shm_name(
            &format!("mimu_a_b_{hash}_1.data"),
            "mimu_a_b_"
        ));
        assert!(!is_instance_shm_name("mimu_a_short_1.data", "mimu_a_"));
        assert!(!is_instance_shm_name("mimu_a_", "mimu_a_"));
    }

    #[test]
    fn groups_are_found_by_number_or_name() {
        assert_eq!(group_id("0").unwrap(), 0);
        assert_eq!(group_id("root").unwrap(), 0);
        assert!(matches!(
            group_id("no-such-group-anywhere"),
            Err(IpcRootError::UnknownGroup { group }) if group == "no-such-group-anywhere"
        ));
    }
}
