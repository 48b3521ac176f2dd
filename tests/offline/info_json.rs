//! `mimu info --json`: the facts of `mimu info` as one JSON object, the iceoryx2 root
//! among them with whether a role would accept it and, if not, the role's own reason.

use std::os::unix::fs::PermissionsExt;
use std::process::Command;

fn info_json(ipc_dir: &std::path::Path) -> serde_json::Value {
    let o = Command::new(env!("CARGO_BIN_EXE_mimu"))
        .args(["info", "--json"])
        .env("MIMU_IPC_DIR", ipc_dir)
        .env_remove("MIMU_SHARE_GROUP")
        .output()
        .expect("run mimu info --json");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    serde_json::from_slice(&o.stdout).expect("one JSON object")
}

#[test]
fn info_json_names_the_root_and_says_whether_a_role_would_take_it() {
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path().join("ipc");
    // Not made yet: usable (a role makes it 0700).
    let v = info_json(&root);
    assert_eq!(v["format"], "mimu-info/1");
    assert_eq!(v["iceoryx2"]["root"], root.display().to_string());
    assert_eq!(v["iceoryx2"]["access"], "private");
    assert_eq!(v["iceoryx2"]["exists"], false);
    assert_eq!(v["iceoryx2"]["usable"], true);
    assert_eq!(v["iceoryx2"]["prefix_format"], "mimu_<instance>_");
    assert!(v["shared_memory"]["instance_needs_bytes"].as_u64().unwrap() > 0);
    // Private and ours: usable, mode as on disk.
    std::fs::create_dir(&root).unwrap();
    std::fs::set_permissions(&root, std::fs::Permissions::from_mode(0o700)).unwrap();
    let v = info_json(&root);
    assert_eq!(v["iceoryx2"]["exists"], true);
    assert_eq!(v["iceoryx2"]["mode"], "0700");
    assert_eq!(v["iceoryx2"]["usable"], true);
    assert!(v["iceoryx2"]["problem"].is_null());
    // Open to others: refused, with the reason a role gives.
    std::fs::set_permissions(&root, std::fs::Permissions::from_mode(0o755)).unwrap();
    let v = info_json(&root);
    assert_eq!(v["iceoryx2"]["mode"], "0755");
    assert_eq!(v["iceoryx2"]["usable"], false);
    let problem = v["iceoryx2"]["problem"].as_str().unwrap();
    assert!(problem.contains(&root.display().to_string()), "{problem}");
    // The text form names the same root.
    let o = Command::new(env!("CARGO_BIN_EXE_mimu"))
        .arg("info")
        .env("MIMU_IPC_DIR", &root)
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(
        text.contains(&format!("iceoryx2 root: {}", root.display())),
        "{text}"
    );
}
