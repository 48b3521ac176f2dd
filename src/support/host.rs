//! Facts about the machine a pipeline runs on, read once at start-up (never on a hot
//! path): the CPU, its SIMD features, the locked-memory limit and the shared-memory
//! room, the iceoryx2 root directory. `mimu info` and `mimu bench` print them; nothing
//! here prints.

use std::path::Path;

/// Where iceoryx2 puts its shared-memory segments on Linux.
pub const SHM_DIR: &str = "/dev/shm";

/// The CPU's `model name` from the text of `/proc/cpuinfo` (the first one listed).
pub fn parse_cpu_model(cpuinfo: &str) -> Option<String> {
    cpuinfo
        .lines()
        .filter_map(|l| l.split_once(':'))
        .find(|(key, _)| key.trim() == "model name")
        .map(|(_, value)| value.trim().to_string())
        .filter(|m| !m.is_empty())
}

/// This machine's CPU model name, if the system says.
pub fn cpu_model() -> Option<String> {
    std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .as_deref()
        .and_then(parse_cpu_model)
}

/// Logical CPUs this process may use (at least 1).
pub fn logical_cpus() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

/// The SIMD features detected at run time that the kernels can use, in the order of
/// their width.
pub fn cpu_features() -> Vec<&'static str> {
    #[allow(unused_mut)]
    let mut found = Vec::new();
    #[cfg(target_arch = "x86_64")]
    {
        macro_rules! probe {
            ($($name:tt),*) => {$(
                if is_x86_feature_detected!($name) { found.push($name); }
            )*};
        }
        probe!("sse2", "sse4.2", "avx", "avx2", "fma", "avx512f", "avx512vl");
    }
    found
}

/// Whether this process runs as root (which may lock memory beyond `RLIMIT_MEMLOCK`).
pub fn is_root() -> bool {
    #[cfg(unix)]
    {
        // SAFETY: geteuid only reads process state.
        unsafe { libc::geteuid() == 0 }
    }
    #[cfg(not(unix))]
    {
        false
    }
}

/// A resource limit's value.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Limit {
    /// No limit (`RLIM_INFINITY`).
    Unlimited,
    /// At most this many bytes.
    Bytes(u64),
}

impl std::fmt::Display for Limit {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Limit::Unlimited => f.write_str("unlimited"),
            Limit::Bytes(b) => write!(f, "{}", human_bytes(*b)),
        }
    }
}

/// The locked-memory limit of this process (`RLIMIT_MEMLOCK`): soft (in force) and
/// hard (what the soft one may be raised to), or `None` where the system has none.
pub fn memlock_limit() -> Option<(Limit, Limit)> {
    #[cfg(unix)]
    {
        let mut limit = libc::rlimit {
            rlim_cur: 0,
            rlim_max: 0,
        };
        // SAFETY: getrlimit only reads process state; `limit` is a valid out-pointer.
        if unsafe { libc::getrlimit(libc::RLIMIT_MEMLOCK, &mut limit) } != 0 {
            return None;
        }
        // `rlim_t` is u64 on Linux, not on every Unix.
        #[allow(clippy::unnecessary_cast)]
        let to_limit = |v: libc::rlim_t| {
            if v == libc::RLIM_INFINITY {
                Limit::Unlimited
            } else {
                Limit::Bytes(v as u64)
            }
        };
        Some((to_limit(limit.rlim_cur), to_limit(limit.rlim_max)))
    }
    #[cfg(not(unix))]
    {
        None
    }
}

/// Room on a file system.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FsRoom {
    /// Bytes an unprivileged process may still allocate.
    pub free_bytes: u64,
    /// Size of the file system, bytes.
    pub total_bytes: u64,
}

/// The room on the file system holding `path`, or `None` when it cannot be read (no
/// such path, or not a Unix system).
pub fn fs_room(path: &Path) -> Option<FsRoom> {
    #[cfg(unix)]
    {
        use std::os::unix::ffi::OsStrExt;
        let c_path = std::ffi::CString::new(path.as_os_str().as_bytes()).ok()?;
        // SAFETY: statvfs writes into the zeroed struct we own; the path is
        // NUL-terminated.
        let mut st: libc::statvfs = unsafe { std::mem::zeroed() };
        if unsafe { libc::statvfs(c_path.as_ptr(), &mut st) } != 0 {
            return None;
        }
        // The field types differ between Unix systems.
        #[allow(clippy::unnecessary_cast)]
        let block = st.f_frsize as u64;
        #[allow(clippy::unnecessary_cast)]
        Some(FsRoom {
            free_bytes: st.f_bavail as u64 * block,
            total_bytes: st.f_blocks as u64 * block,
        })
    }
    #[cfg(not(unix))]
    {
        let _ = path;
        None
    }
}

/// The room in [`SHM_DIR`].
pub fn shm_room() -> Option<FsRoom> {
    fs_room(Path::new(SHM_DIR))
}

/// The iceoryx2 root directory this process would use (see
/// [`crate::pipeline::ipc_root`]) with its mode and owner, as one line: `/run/mimu
/// (mode 0700, owner uid 0 (root), group 0; private to this user)`, or what is wrong
/// with it. Nothing is created.
pub fn ipc_root_line() -> String {
    use crate::pipeline::ipc_root::{self, Access};
    let root = match ipc_root::choose() {
        Ok(r) => r,
        Err(e) => return format!("not usable: {e}"),
    };
    let who = match root.access {
        Access::Private => "private to this user".to_string(),
        Access::Group(gid) => format!("shared with group {gid}"),
    };
    let path = root.path.display();
    match ipc_root::dir_facts(&root.path) {
        None => format!("{path} (not created yet; {who}, made when a role starts)"),
        Some(f) if f.symlink => {
            format!(
                "{path} is a symbolic link: refused (remove it, or set {})",
                ipc_root::IPC_DIR_ENV
            )
        }
        Some(f) => format!(
            "{path} (mode {:04o}, owner {}, group {}; {who}){}",
            f.mode,
            ipc_root::describe_user(f.uid),
            f.gid,
            match root.access {
                Access::Private if f.uid != ipc_root::euid() => {
                    " — refused: another user's directory"
                }
                Access::Group(gid) if f.gid != gid => " — refused: not of that group",
                _ => "",
            }
        ),
    }
}

/// Bytes in binary units, one decimal: `512 B`, `1.5 KiB`, `64.0 MiB`, `2.0 GiB`.
pub fn human_bytes(bytes: u64) -> String {
    const UNITS: [&str; 5] = ["KiB", "MiB", "GiB", "TiB", "PiB"];
    if bytes < 1024 {
        return format!("{bytes} B");
    }
    let mut value = bytes as f64 / 1024.0;
    let mut unit = 0;
    while value >= 1024.0 && unit + 1 < UNITS.len() {
        value /= 1024.0;
        unit += 1;
    }
    format!("{value:.1} {}", UNITS[unit])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_cpu_model_is_the_first_model_name_line() {
        let text = "processor\t: 0\nvendor_id\t: GenuineIntel\nmodel name\t: Intel(R) Xeon(R) \
                    CPU @ 2.20GHz\nflags\t\t: fpu\n\nprocessor\t: 1\nmodel name\t: other\n";
        assert_eq!(
            parse_cpu_model(text).as_deref(),
            Some("Intel(R) Xeon(R) CPU @ 2.20GHz")
        );
        assert_eq!(parse_cpu_model("processor : 0\n"), None);
        assert_eq!(parse_cpu_model("model name :   \n"), None);
        // A key that only starts like it is another key.
        assert_eq!(parse_cpu_model("model name extra : x\n"), None);
    }

    #[test]
    fn bytes_read_in_binary_units() {
        assert_eq!(human_bytes(0), "0 B");
        assert_eq!(human_bytes(1023), "1023 B");
        assert_eq!(human_bytes(1536), "1.5 KiB");
        assert_eq!(human_bytes(64 << 20), "64.0 MiB");
        assert_eq!(human_bytes(3 << 30), "3.0 GiB");
        assert_eq!(Limit::Unlimited.to_string(), "unlimited");
        assert_eq!(Limit::Bytes(8 << 20).to_string(), "8.0 MiB");
    }

    #[test]
    fn this_machine_has_facts() {
        assert!(logical_cpus() >= 1);
        #[cfg(target_arch = "x86_64")]
        assert!(cpu_features().contains(&"sse2"), "x86-64 always has SSE2");
        #[cfg(target_os = "linux")]
        {
            let (soft, hard) = memlock_limit().expect("getrlimit works on Linux");
            if let (Limit::Bytes(s), Limit::Bytes(h)) = (soft, hard) {
                assert!(s <= h, "the soft limit never exceeds the hard one");
            }
        }
    }

    #[test]
    fn the_ipc_root_line_names_the_directory_in_use() {
        let line = ipc_root_line();
        match crate::pipeline::ipc_root::choose() {
            Ok(root) => assert!(line.starts_with(&root.path.display().to_string()), "{line}"),
            Err(_) => assert!(line.starts_with("not usable: "), "{line}"),
        }
    }

    #[test]
    fn room_of_a_real_and_a_missing_directory() {
        let tmp = std::env::temp_dir();
        let room = fs_room(&tmp).expect("the temporary directory has a file system");
        assert!(room.total_bytes > 0 && room.free_bytes <= room.total_bytes);
        assert_eq!(fs_room(Path::new("/no/such/directory/anywhere")), None);
        assert_eq!(fs_room(Path::new("nul\0byte")), None);
    }
}
