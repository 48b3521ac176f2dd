//! `mimu info`: what this build and this machine offer the pipeline, as `key: value`
//! lines or (`--json`) as one JSON object (docs/pipeline.md, "`mimu info --json`").

use clap::Args;
use mimu::host::{self, human_bytes, Limit};
use mimu::pipeline::ipc_root::{self, Access};
use serde_json::{json, Value};
use std::fmt::Write as _;

/// `mimu info`.
#[derive(Args)]
#[command(
    after_help = "Examples:\n  mimu info\n  mimu info | grep '^kernel'\n  \
                        mimu info --json | jq -r .iceoryx2.root"
)]
pub struct InfoArgs {
    /// Print the facts as one JSON object (format mimu-info/1) instead of lines.
    #[arg(long)]
    json: bool,
}

/// Print the facts, one `key: value` line each, or as JSON.
pub fn run(args: InfoArgs) -> anyhow::Result<()> {
    if args.json {
        println!("{}", serde_json::to_string_pretty(&facts_json())?);
    } else {
        print!("{}", text());
    }
    Ok(())
}

/// The `format` of `mimu info --json`.
const FORMAT: &str = "mimu-info/1";

fn facts_json() -> Value {
    let features = host::cpu_features();
    json!({
        "format": FORMAT,
        "version": env!("CARGO_PKG_VERSION"),
        "cpu": {
            "model": host::cpu_model(),
            "logical_cpus": host::logical_cpus(),
            "features": features,
        },
        "kernel_build": mimu::kernel::Isa::detect().as_str(),
        "memory_lock": memlock_json(),
        "iceoryx2": iceoryx2_json(),
        "shared_memory": shm_json(),
    })
}

/// A limit in bytes, `null` for unlimited.
fn limit_bytes(l: Limit) -> Value {
    match l {
        Limit::Unlimited => Value::Null,
        Limit::Bytes(b) => json!(b),
    }
}

fn memlock_json() -> Value {
    match host::memlock_limit() {
        None => Value::Null,
        Some((soft, hard)) => json!({
            "soft_bytes": limit_bytes(soft),
            "hard_bytes": limit_bytes(hard),
            "roles_lock_memory": soft == Limit::Unlimited || host::is_root(),
        }),
    }
}

/// The iceoryx2 root this environment selects, whether a role would accept it (and
/// why not), and what a foreign client must configure to find an instance.
fn iceoryx2_json() -> Value {
    let base = json!({
        "prefix_format": mimu::wire::file_prefix("<instance>"),
        "shm_dir": ipc_root::SHM_DIR,
    });
    let root = match ipc_root::choose() {
        Ok(r) => r,
        Err(e) => {
            return merge(
                base,
                json!({ "root": null, "usable": false, "problem": e.to_string() }),
            )
        }
    };
    let (access, group) = match root.access {
        Access::Private => ("private", Value::Null),
        Access::Group(gid) => ("group", json!(gid)),
    };
    let facts = ipc_root::dir_facts(&root.path);
    let problem = facts
        .is_some()
        .then(|| ipc_root::check_existing(&root).err().map(|e| e.to_string()))
        .flatten();
    merge(
        base,
        json!({
            "root": root.path.display().to_string(),
            "access": access,
            "group_gid": group,
            "exists": facts.is_some(),
            "mode": facts.map(|f| format!("{:04o}", f.mode)),
            "owner_uid": facts.map(|f| f.uid),
            "group_id": facts.map(|f| f.gid),
            "usable": problem.is_none(),
            "problem": problem,
        }),
    )
}

fn merge(mut a: Value, b: Value) -> Value {
    if let (Some(a), Value::Object(b)) = (a.as_object_mut(), b) {
        a.extend(b);
    }
    a
}

fn shm_json() -> Value {
    let need = mimu::pipeline::service::instance_shm_bytes();
    let room = host::shm_room();
    json!({
        "dir": host::SHM_DIR,
        "free_bytes": room.map(|r| r.free_bytes),
        "total_bytes": room.map(|r| r.total_bytes),
        "instance_needs_bytes": need,
        "enough": room.map(|r| r.free_bytes >= need),
    })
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
    fn the_json_holds_every_fact_of_the_text() {
        let v = super::facts_json();
        assert_eq!(v["format"], "mimu-info/1");
        assert_eq!(v["version"], env!("CARGO_PKG_VERSION"));
        assert!(v["cpu"]["logical_cpus"].as_u64().unwrap() >= 1);
        assert!(v["cpu"]["features"].is_array());
        assert_eq!(v["kernel_build"], mimu::kernel::Isa::detect().as_str());
        assert_eq!(v["iceoryx2"]["prefix_format"], "mimu_<instance>_");
        assert_eq!(v["shared_memory"]["dir"], "/dev/shm");
        let need = v["shared_memory"]["instance_needs_bytes"].as_u64().unwrap();
        assert_eq!(need, mimu::pipeline::service::instance_shm_bytes());
        let root = mimu::pipeline::ipc_root::choose().unwrap();
        assert_eq!(v["iceoryx2"]["root"], root.path.display().to_string());
        assert!(super::text().contains(&format!("iceoryx2 root: {}", root.path.display())));
    }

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
