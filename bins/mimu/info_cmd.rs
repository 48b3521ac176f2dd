//! `mimu info`: what this build and this machine offer the pipeline.

use clap::Args;
use mimu::host::{self, human_bytes, Limit};
use std::fmt::Write as _;

/// `mimu info` (no options).
#[derive(Args)]
#[command(after_help = "Examples:\n  mimu info\n  mimu info | grep '^kernel'")]
pub struct InfoArgs {}

/// Print the facts, one `key: value` line each.
pub fn run(_: InfoArgs) -> anyhow::Result<()> {
    print!("{}", text());
    Ok(())
}

fn text() -> String {
    let mut s = String::new();
    let _ = writeln!(s, "mimu {}", env!("CARGO_PKG_VERSION"));
    let _ = writeln!(
        s,
        "cpu: {} ({} logical CPUs usable)",
        host::cpu_model().unwrap_or_else(|| "unknown".into()),
        host::logical_cpus()
    );
    let features = host::cpu_features();
    let _ = writeln!(
        s,
        "cpu features: {}",
        if features.is_empty() {
            "none detected".to_string()
        } else {
            features.join(" ")
        }
    );
    let _ = writeln!(
        s,
        "kernel build: {} (dispatched at run time)",
        mimu::kernel::Isa::detect().as_str()
    );
    let _ = writeln!(s, "memory lock limit: {}", memlock_line());
    let _ = writeln!(s, "iceoryx2 root: {}", host::ipc_root_line());
    let need = mimu::pipeline::service::instance_shm_bytes();
    let _ = match host::shm_room() {
        Some(room) => writeln!(
            s,
            "shared memory ({}): {} free of {}; one pipeline instance needs {}{}",
            host::SHM_DIR,
            human_bytes(room.free_bytes),
            human_bytes(room.total_bytes),
            human_bytes(need),
            if room.free_bytes < need {
                " — too little room: enlarge /dev/shm (in a container: --shm-size)"
            } else {
                ""
            }
        ),
        None => writeln!(
            s,
            "shared memory ({}): not readable; one pipeline instance needs {}",
            host::SHM_DIR,
            human_bytes(need)
        ),
    };
    s
}

fn memlock_line() -> String {
    match host::memlock_limit() {
        None => "unknown on this system".into(),
        Some((soft, hard)) => {
            let effect = match (soft, host::is_root()) {
                (Limit::Unlimited, _) => "the roles lock their memory",
                (Limit::Bytes(_), true) => "the roles lock their memory (running as root)",
                (Limit::Bytes(_), false) => {
                    "the roles run unlocked (`ulimit -l unlimited` to lock)"
                }
            };
            format!("{soft} (hard limit {hard}); {effect}")
        }
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn every_promised_line_is_there() {
        let t = super::text();
        for key in [
            "mimu ",
            "cpu: ",
            "cpu features: ",
            "kernel build: ",
            "memory lock limit: ",
            "shared memory (/dev/shm): ",
        ] {
            assert!(
                t.lines().any(|l| l.starts_with(key)),
                "no `{key}` line in\n{t}"
            );
        }
    }
}
