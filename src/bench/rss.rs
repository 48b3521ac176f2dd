//! Resident memory of a process, read from /proc (Linux).

/// Resident set size of process `pid` in KiB (`VmRSS` of /proc/PID/status), or `None`
/// when it cannot be read (process gone, not Linux).
pub fn rss_kib(pid: u32) -> Option<u64> {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    status
        .lines()
        .find(|l| l.starts_with("VmRSS:"))?
        .split_whitespace()
        .nth(1)?
        .parse()
        .ok()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_this_process() {
        if cfg!(target_os = "linux") {
            let kib = rss_kib(std::process::id()).unwrap();
            assert!(kib > 0);
        }
    }
}
