//! `coeffs_id` as docs/formats.md ("Coefficient id") specifies it to the byte: each
//! test vector there (a TOML block whose first line is `# coeffs_id test vector:
//! <16 hex digits>`) is read by mimu and gives the stated id, and a recomputation from
//! the spec alone (the TOML read as plain values, FNV-1a written out here) gives it too.

use mimu::coeffs::Coefficients;
use toml::Value;

const MARK: &str = "# coeffs_id test vector: ";

/// The (stated id, TOML text) of every test vector in docs/formats.md.
fn vectors() -> Vec<(u64, String)> {
    let doc = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/docs/formats.md"))
        .expect("docs/formats.md");
    let mut out = Vec::new();
    let mut lines = doc.lines();
    while let Some(l) = lines.next() {
        if l.trim() != "```toml" {
            continue;
        }
        let block: Vec<&str> = lines.by_ref().take_while(|l| l.trim() != "```").collect();
        if let Some(hex) = block.first().and_then(|f| f.strip_prefix(MARK)) {
            let id = u64::from_str_radix(hex.trim(), 16).expect("16 hex digits");
            out.push((id, block.join("\n") + "\n"));
        }
    }
    out
}

/// FNV-1a, 64 bits, over `bytes`.
fn fnv1a(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x100_0000_01b3);
    }
    h
}

fn num(v: &Value) -> f64 {
    v.as_float()
        .or_else(|| v.as_integer().map(|i| i as f64))
        .expect("a number")
}

/// Append a matrix (row by row) or vector, each value 8 bytes little-endian binary64.
fn push(out: &mut Vec<u8>, v: &Value) {
    match v.as_array() {
        Some(items) => items.iter().for_each(|x| push(out, x)),
        None => out.extend_from_slice(&num(v).to_le_bytes()),
    }
}

fn table<'a>(doc: &'a Value, path: &[&str]) -> Option<&'a Value> {
    path.iter().try_fold(doc, |t, k| t.get(*k))
}

/// The id from the spec: the byte string, hashed, 0 made 1.
fn id_from_spec(text: &str) -> u64 {
    let doc: Value = toml::from_str(text).unwrap();
    let mut bytes = Vec::new();
    for (t, m, v) in [
        ("gyro", "k", "bias"),
        ("accel", "k", "bias"),
        ("traditional.gyro", "s", "c"),
        ("traditional.accel", "s", "c"),
    ] {
        let path: Vec<&str> = t.split('.').collect();
        let tab = table(&doc, &path).expect("the four tables");
        push(&mut bytes, &tab[m]);
        push(&mut bytes, &tab[v]);
    }
    for (t, m, v) in [
        ("gyro", "k", "bias"),
        ("traditional.gyro", "s", "c"),
        ("accel", "k", "bias"),
        ("traditional.accel", "s", "c"),
    ] {
        let mut path: Vec<&str> = t.split('.').collect();
        path.push("thermal");
        if let Some(th) = table(&doc, &path) {
            push(&mut bytes, &th["t_ref_c"]);
            let (ms, vs) = (th[m].as_array().unwrap(), th[v].as_array().unwrap());
            for (mj, vj) in ms.iter().zip(vs) {
                push(&mut bytes, mj);
                push(&mut bytes, vj);
            }
        }
    }
    if let Some(g) = table(&doc, &["gyro", "g_sensitivity"]) {
        push(&mut bytes, g);
        push(&mut bytes, &doc["traditional"]["gyro"]["g_sensitivity"]);
    }
    fnv1a(&bytes).max(1)
}

#[test]
fn the_documented_test_vectors_give_their_ids() {
    let v = vectors();
    assert!(v.len() >= 2, "docs/formats.md has {} test vectors", v.len());
    for (id, text) in &v {
        let c = Coefficients::parse(text).unwrap_or_else(|e| panic!("{e}\n{text}"));
        assert_eq!(c.id(), *id, "mimu: {:016x}, doc: {id:016x}\n{text}", c.id());
        assert_eq!(id_from_spec(text), *id, "the spec recomputed\n{text}");
    }
}

#[test]
fn fnv1a_matches_its_published_check_values() {
    // The FNV-1a 64 reference values for "" and "a".
    assert_eq!(fnv1a(b""), 0xcbf2_9ce4_8422_2325);
    assert_eq!(fnv1a(b"a"), 0xaf63_dc4c_8601_ec8c);
}

/// The same recomputation in Python (tomllib, struct), from the spec's words: the
/// output of the script for each vector, or `None` without python3 ≥ 3.11.
fn id_in_python(text: &str) -> Option<u64> {
    const SCRIPT: &str = r#"
import struct, sys, tomllib
d = tomllib.loads(sys.stdin.read())
out = bytearray()
def put(v):
    if isinstance(v, list):
        for x in v: put(x)
    else:
        out.extend(struct.pack("<d", float(v)))
tr = d["traditional"]
for t, m, v in ((d["gyro"], "k", "bias"), (d["accel"], "k", "bias"),
                (tr["gyro"], "s", "c"), (tr["accel"], "s", "c")):
    put(t[m]); put(t[v])
for t, m, v in ((d["gyro"], "k", "bias"), (tr["gyro"], "s", "c"),
                (d["accel"], "k", "bias"), (tr["accel"], "s", "c")):
    th = t.get("thermal")
    if th is not None:
        put(th["t_ref_c"])
        for mj, vj in zip(th[m], th[v]):
            put(mj); put(vj)
if "g_sensitivity" in d["gyro"]:
    put(d["gyro"]["g_sensitivity"]); put(tr["gyro"]["g_sensitivity"])
h = 0xcbf29ce484222325
for b in out:
    h = ((h ^ b) * 0x100000001b3) % 2**64
print("%016x" % max(h, 1))
"#;
    use std::io::Write;
    let mut child = std::process::Command::new("python3")
        .args(["-c", SCRIPT])
        .stdin(std::process::Stdio::piped())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .ok()?;
    child.stdin.take()?.write_all(text.as_bytes()).ok()?;
    let o = child.wait_with_output().ok()?;
    if !o.status.success() {
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains("tomllib"), "python3 failed: {err}");
        return None; // Python older than 3.11: no tomllib
    }
    u64::from_str_radix(String::from_utf8_lossy(&o.stdout).trim(), 16).ok()
}

#[test]
fn python_recomputes_the_documented_ids_from_the_spec() {
    for (id, text) in vectors() {
        match id_in_python(&text) {
            Some(got) => assert_eq!(got, id, "python: {got:016x}, doc: {id:016x}\n{text}"),
            None => {
                eprintln!("python3 >= 3.11 (tomllib) not found: the Python recomputation skipped");
                return;
            }
        }
    }
}
