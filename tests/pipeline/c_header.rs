//! `include/mimu/wire.h` against the Rust definitions: a small program compiled with the
//! system's C compiler (and its C++ compiler, if there is one) prints the size, offset
//! and alignment of every field of the four structs and every constant of the header,
//! and each is compared with `offset_of!`, `size_of`, `align_of`, the Rust constants and
//! the iceoryx2 type names; the header's service settings then open the services a
//! pipeline role creates and are compared with the settings iceoryx2 recorded.

use crate::pipeline_common;

use iceoryx2::prelude::*;
use iceoryx2::service::static_config::publish_subscribe::StaticConfig as PubSubConfig;
use mimu::kernel::{status, Method};
use mimu::pipeline::service::{self as svc, Services};
use mimu::wire::{self, CorrectedBatch, CorrectedHeader, RawBatch, RawHeader};
use std::collections::BTreeMap;
use std::mem::{align_of, offset_of, size_of};
use std::path::{Path, PathBuf};
use std::process::Command;

/// The header, from the crate root.
fn header_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("include")
}

/// The probe: prints `name value` per line. Valid C11 and C++11, so the same text
/// checks both languages. `argv[1]` is an instance name for the run-time formats.
const PROBE: &str = r#"
#include <mimu/wire.h>
#include <stdio.h>

#ifdef __cplusplus
#define ALIGNOF(T) alignof(T)
#else
#define ALIGNOF(T) _Alignof(T)
#endif

#define STRUCT(T) \
    printf(#T ".size %zu\n", sizeof(T)); \
    printf(#T ".align %zu\n", (size_t)ALIGNOF(T))
#define FIELD(T, f) \
    printf(#T "." #f ".offset %zu\n", offsetof(T, f)); \
    printf(#T "." #f ".size %zu\n", sizeof(((T *)0)->f))
#define INT(c) printf(#c " %llu\n", (unsigned long long)(c))
#define STR(c) printf(#c " %s\n", c)

int main(int argc, char **argv) {
    char buf[256];
    const char *instance = argc > 1 ? argv[1] : "lab";

    STRUCT(mimu_raw_header);
    FIELD(mimu_raw_header, first_seq);
    FIELD(mimu_raw_header, publish_ns);
    FIELD(mimu_raw_header, count);
    FIELD(mimu_raw_header, flags);
    FIELD(mimu_raw_header, stream_id);
    FIELD(mimu_raw_header, rate_hz);
    FIELD(mimu_raw_header, reserved);

    STRUCT(mimu_corrected_header);
    FIELD(mimu_corrected_header, first_seq);
    FIELD(mimu_corrected_header, raw_publish_ns);
    FIELD(mimu_corrected_header, count);
    FIELD(mimu_corrected_header, flags);
    FIELD(mimu_corrected_header, receive_ns);
    FIELD(mimu_corrected_header, done_ns);
    FIELD(mimu_corrected_header, compute_ns);
    FIELD(mimu_corrected_header, method);
    FIELD(mimu_corrected_header, timer_overhead_ns);
    FIELD(mimu_corrected_header, stream_id);
    FIELD(mimu_corrected_header, coeffs_id);
    FIELD(mimu_corrected_header, reserved);

    STRUCT(mimu_raw_batch);
    FIELD(mimu_raw_batch, header);
    FIELD(mimu_raw_batch, sample_ns);
    FIELD(mimu_raw_batch, gyro_raw);
    FIELD(mimu_raw_batch, accel_raw);
    FIELD(mimu_raw_batch, temp_c);

    STRUCT(mimu_corrected_batch);
    FIELD(mimu_corrected_batch, header);
    FIELD(mimu_corrected_batch, sample_ns);
    FIELD(mimu_corrected_batch, gyro_rad_s);
    FIELD(mimu_corrected_batch, accel_m_s2);
    FIELD(mimu_corrected_batch, status);

    INT(MIMU_BATCH_CAPACITY);
    INT(MIMU_BATCH_ALIGNMENT);
    INT(MIMU_FLAG_END_OF_STREAM);
    INT(MIMU_FLAG_RAW_UNITS);
    INT(MIMU_FLAG_FILE_TIME);
    INT(MIMU_FLAG_SOURCE_LOST);
    INT(MIMU_FLAG_TEMPERATURE);
    INT(MIMU_FLAG_SI_UNITS);
    INT(MIMU_STATUS_SATURATED_GYRO);
    INT(MIMU_STATUS_SATURATED_ACCEL);
    INT(MIMU_STATUS_NON_FINITE_GYRO);
    INT(MIMU_STATUS_NON_FINITE_ACCEL);
    INT(MIMU_STATUS_TEMPERATURE_UNKNOWN);
    INT(MIMU_STATUS_TEMPERATURE_OUT_OF_RANGE);
    INT(MIMU_METHOD_DIRECT);
    INT(MIMU_METHOD_INVERSE_PER_SAMPLE);
    INT(MIMU_METHOD_INVERSE_CACHED);
    INT(MIMU_METHOD_RELAY);
    INT(MIMU_METHOD_INVERSE_TEXTBOOK);
    STR(MIMU_RAW_HEADER_TYPE_NAME);
    STR(MIMU_RAW_BATCH_TYPE_NAME);
    STR(MIMU_CORRECTED_HEADER_TYPE_NAME);
    STR(MIMU_CORRECTED_BATCH_TYPE_NAME);
    INT(MIMU_RAW_HEADER_SIZE);
    INT(MIMU_RAW_BATCH_SIZE);
    INT(MIMU_CORRECTED_HEADER_SIZE);
    INT(MIMU_CORRECTED_BATCH_SIZE);
    INT(MIMU_MAX_INSTANCE_LEN);
    INT(MIMU_SUBSCRIBER_MAX_BUFFER_SIZE);
    INT(MIMU_SUBSCRIBER_MAX_BORROWED_SAMPLES);
    INT(MIMU_HISTORY_SIZE);
    INT(MIMU_SAFE_OVERFLOW);
    INT(MIMU_MAX_PUBLISHERS);
    INT(MIMU_MAX_SUBSCRIBERS);
    INT(MIMU_MAX_NODES);
    INT(MIMU_EVENT_MAX_NOTIFIERS);
    INT(MIMU_EVENT_MAX_LISTENERS);
    INT(MIMU_EVENT_MAX_NODES);

    STR(MIMU_RAW_SERVICE_NAME("lab"));
    STR(MIMU_CORRECTED_SERVICE_NAME("lab"));
    STR(MIMU_CONFIG_PREFIX("lab"));
    snprintf(buf, sizeof buf, MIMU_RAW_SERVICE_NAME_FMT, instance);
    printf("raw_service %s\n", buf);
    snprintf(buf, sizeof buf, MIMU_CORRECTED_SERVICE_NAME_FMT, instance);
    printf("corrected_service %s\n", buf);
    snprintf(buf, sizeof buf, MIMU_CONFIG_PREFIX_FMT, instance);
    printf("config_prefix %s\n", buf);
    return 0;
}
"#;

/// A compiler from the environment variable `var` or the first of `names` on PATH.
fn find_compiler(var: &str, names: &[&str]) -> Option<String> {
    let candidates = std::env::var(var).ok().into_iter();
    candidates
        .chain(names.iter().map(|s| s.to_string()))
        .find(|cc| {
            Command::new(cc)
                .arg("--version")
                .output()
                .is_ok_and(|o| o.status.success())
        })
}

/// Compile `source` (written to `dir/name`) with `compiler` and `flags` against the
/// header in `include`; the executable's path, or the compiler's message.
fn compile(
    compiler: &str,
    flags: &[&str],
    include: &Path,
    dir: &Path,
    name: &str,
    source: &str,
) -> Result<PathBuf, String> {
    let src = dir.join(name);
    std::fs::write(&src, source).unwrap();
    let exe = dir.join(format!("{name}.out"));
    let out = Command::new(compiler)
        .args(flags)
        .args(["-Wall", "-Wextra", "-Werror", "-pedantic", "-I"])
        .arg(include)
        .arg(&src)
        .arg("-o")
        .arg(&exe)
        .output()
        .unwrap_or_else(|e| panic!("cannot run {compiler}: {e}"));
    if out.status.success() {
        Ok(exe)
    } else {
        Err(String::from_utf8_lossy(&out.stderr).into_owned())
    }
}

/// Run the probe with `instance` and read its `name value` lines.
fn run_probe(exe: &Path, instance: &str) -> BTreeMap<String, String> {
    let out = Command::new(exe).arg(instance).output().unwrap();
    assert!(out.status.success(), "probe failed: {out:?}");
    let text = String::from_utf8(out.stdout).unwrap();
    let mut map = BTreeMap::new();
    for (n, line) in text.lines().enumerate() {
        let (name, value) = line
            .split_once(' ')
            .unwrap_or_else(|| panic!("probe line {}: no value: {line:?}", n + 1));
        let old = map.insert(name.to_string(), value.to_string());
        assert!(old.is_none(), "probe line {}: {name} printed twice", n + 1);
    }
    map
}

/// Size of the field `f` selects, without a value of `T`.
fn field_size<T, F>(_f: fn(&T) -> &F) -> usize {
    size_of::<F>()
}

/// The Rust side of every probe line, and a check that each struct's listed fields
/// tile it without a gap (so a field added in Rust and missing here fails too).
fn expected(instance: &str) -> BTreeMap<String, String> {
    let mut want: Vec<(String, String)> = Vec::new();
    // (C struct, Rust size, Rust align, [(field, offset, size)])
    type Fields = Vec<(&'static str, usize, usize)>;
    macro_rules! fields {
        ($t:ty; $($f:ident),+) => {
            vec![$((stringify!($f), offset_of!($t, $f), field_size(|v: &$t| &v.$f))),+]
        };
    }
    let structs: [(&str, usize, usize, Fields); 4] = [
        (
            "mimu_raw_header",
            size_of::<RawHeader>(),
            align_of::<RawHeader>(),
            fields!(RawHeader; first_seq, publish_ns, count, flags, stream_id, rate_hz, reserved),
        ),
        (
            "mimu_corrected_header",
            size_of::<CorrectedHeader>(),
            align_of::<CorrectedHeader>(),
            fields!(CorrectedHeader; first_seq, raw_publish_ns, count, flags, receive_ns,
                done_ns, compute_ns, method, timer_overhead_ns, stream_id, coeffs_id, reserved),
        ),
        (
            "mimu_raw_batch",
            size_of::<RawBatch>(),
            align_of::<RawBatch>(),
            fields!(RawBatch; header, sample_ns, gyro_raw, accel_raw, temp_c),
        ),
        (
            "mimu_corrected_batch",
            size_of::<CorrectedBatch>(),
            align_of::<CorrectedBatch>(),
            fields!(CorrectedBatch; header, sample_ns, gyro_rad_s, accel_m_s2, status),
        ),
    ];
    for (name, size, align, fields) in &structs {
        want.push((format!("{name}.size"), size.to_string()));
        want.push((format!("{name}.align"), align.to_string()));
        let mut end = 0;
        for (field, offset, fsize) in fields {
            assert_eq!(
                *offset, end,
                "{name}.{field}: not where the previous field ends"
            );
            end = offset + fsize;
            want.push((format!("{name}.{field}.offset"), offset.to_string()));
            want.push((format!("{name}.{field}.size"), fsize.to_string()));
        }
        assert_eq!(
            end, *size,
            "{name}: the listed fields do not fill the struct"
        );
    }
    // SAFETY: `type_name` only returns the string given in the `#[type_name]` attribute.
    let names = unsafe {
        [
            ("RAW_HEADER", <RawHeader as ZeroCopySend>::type_name()),
            ("RAW_BATCH", <RawBatch as ZeroCopySend>::type_name()),
            (
                "CORRECTED_HEADER",
                <CorrectedHeader as ZeroCopySend>::type_name(),
            ),
            (
                "CORRECTED_BATCH",
                <CorrectedBatch as ZeroCopySend>::type_name(),
            ),
        ]
    };
    for (c, rust) in names {
        want.push((format!("MIMU_{c}_TYPE_NAME"), rust.to_string()));
    }
    let ints: &[(&str, u64)] = &[
        ("MIMU_BATCH_CAPACITY", wire::BATCH_CAPACITY as u64),
        ("MIMU_BATCH_ALIGNMENT", align_of::<CorrectedBatch>() as u64),
        ("MIMU_FLAG_END_OF_STREAM", wire::FLAG_END_OF_STREAM.into()),
        ("MIMU_FLAG_RAW_UNITS", wire::FLAG_RAW_UNITS.into()),
        ("MIMU_FLAG_FILE_TIME", wire::FLAG_FILE_TIME.into()),
        ("MIMU_FLAG_SOURCE_LOST", wire::FLAG_SOURCE_LOST.into()),
        ("MIMU_FLAG_TEMPERATURE", wire::FLAG_TEMPERATURE.into()),
        ("MIMU_FLAG_SI_UNITS", wire::FLAG_SI_UNITS.into()),
        ("MIMU_STATUS_SATURATED_GYRO", status::SATURATED_GYRO.into()),
        (
            "MIMU_STATUS_SATURATED_ACCEL",
            status::SATURATED_ACCEL.into(),
        ),
        (
            "MIMU_STATUS_NON_FINITE_GYRO",
            status::NON_FINITE_GYRO.into(),
        ),
        (
            "MIMU_STATUS_NON_FINITE_ACCEL",
            status::NON_FINITE_ACCEL.into(),
        ),
        (
            "MIMU_STATUS_TEMPERATURE_UNKNOWN",
            status::TEMPERATURE_UNKNOWN.into(),
        ),
        (
            "MIMU_STATUS_TEMPERATURE_OUT_OF_RANGE",
            status::TEMPERATURE_OUT_OF_RANGE.into(),
        ),
        ("MIMU_METHOD_DIRECT", Method::Direct.code().into()),
        (
            "MIMU_METHOD_INVERSE_PER_SAMPLE",
            Method::InversePerSample.code().into(),
        ),
        (
            "MIMU_METHOD_INVERSE_CACHED",
            Method::InverseCached.code().into(),
        ),
        ("MIMU_METHOD_RELAY", Method::Relay.code().into()),
        (
            "MIMU_METHOD_INVERSE_TEXTBOOK",
            Method::InverseTextbook.code().into(),
        ),
        ("MIMU_RAW_HEADER_SIZE", size_of::<RawHeader>() as u64),
        ("MIMU_RAW_BATCH_SIZE", size_of::<RawBatch>() as u64),
        (
            "MIMU_CORRECTED_HEADER_SIZE",
            size_of::<CorrectedHeader>() as u64,
        ),
        (
            "MIMU_CORRECTED_BATCH_SIZE",
            size_of::<CorrectedBatch>() as u64,
        ),
        ("MIMU_MAX_INSTANCE_LEN", wire::MAX_INSTANCE_LEN as u64),
        (
            "MIMU_SUBSCRIBER_MAX_BUFFER_SIZE",
            svc::SUBSCRIBER_BUFFER as u64,
        ),
        (
            "MIMU_SUBSCRIBER_MAX_BORROWED_SAMPLES",
            svc::MAX_BORROWED as u64,
        ),
        ("MIMU_MAX_PUBLISHERS", svc::MAX_PUBLISHERS as u64),
        ("MIMU_MAX_SUBSCRIBERS", svc::MAX_SUBSCRIBERS as u64),
        ("MIMU_MAX_NODES", svc::MAX_NODES as u64),
        // Settings with no Rust constant: checked against the live services in
        // `the_header_settings_open_the_services_a_role_creates`.
        ("MIMU_HISTORY_SIZE", 0),
        ("MIMU_SAFE_OVERFLOW", 0),
        ("MIMU_EVENT_MAX_NOTIFIERS", 8),
        ("MIMU_EVENT_MAX_LISTENERS", 8),
        ("MIMU_EVENT_MAX_NODES", 16),
        // The documented sizes (a second entry must agree with the Rust one above).
        ("MIMU_RAW_HEADER_SIZE", 64),
        ("MIMU_CORRECTED_HEADER_SIZE", 128),
        ("MIMU_BATCH_ALIGNMENT", 64),
    ];
    for &(c, v) in ints {
        want.push((c.to_string(), v.to_string()));
    }
    for (c, v) in [
        (
            "MIMU_RAW_SERVICE_NAME(\"lab\")",
            wire::raw_service_name("lab"),
        ),
        (
            "MIMU_CORRECTED_SERVICE_NAME(\"lab\")",
            wire::corrected_service_name("lab"),
        ),
        ("MIMU_CONFIG_PREFIX(\"lab\")", wire::file_prefix("lab")),
        ("raw_service", wire::raw_service_name(instance)),
        ("corrected_service", wire::corrected_service_name(instance)),
        ("config_prefix", wire::file_prefix(instance)),
    ] {
        want.push((c.to_string(), v));
    }
    let mut map = BTreeMap::new();
    for (k, v) in want {
        if let Some(old) = map.insert(k.clone(), v.clone()) {
            assert_eq!(old, v, "{k}: two different Rust values");
        }
    }
    map
}

/// Every probe line equals its Rust twin, and neither side has a name the other lacks.
fn assert_matches_rust(got: &BTreeMap<String, String>, instance: &str, language: &str) {
    let want = expected(instance);
    let mut drift = Vec::new();
    for (k, v) in &want {
        match got.get(k) {
            Some(g) if g == v => {}
            Some(g) => drift.push(format!("{k}: header {g}, Rust {v}")),
            None => drift.push(format!("{k}: not printed by the {language} probe")),
        }
    }
    for k in got.keys().filter(|k| !want.contains_key(*k)) {
        drift.push(format!(
            "{k}: printed by the probe, no Rust value to compare"
        ));
    }
    assert!(
        drift.is_empty(),
        "include/mimu/wire.h ({language}) differs from the Rust definitions:\n{}",
        drift.join("\n")
    );
}

fn c_compiler() -> String {
    find_compiler("CC", &["cc", "gcc"]).expect(
        "no C compiler: set CC or install cc/gcc (tests/c_header.rs compiles \
         include/mimu/wire.h with it)",
    )
}

/// Compile the probe as `file` with `compiler` under each of `standards`, run it and
/// compare every line with Rust.
fn probe_matches_rust(language: &str, compiler: &str, standards: &[&str], file: &str) {
    let dir = tempfile::tempdir().unwrap();
    for std in standards {
        let exe = compile(compiler, &[std], &header_dir(), dir.path(), file, PROBE)
            .unwrap_or_else(|e| panic!("{compiler} {std} refused the probe:\n{e}"));
        let got = run_probe(&exe, "bench-1");
        assert_matches_rust(&got, "bench-1", &format!("{language}, {compiler} {std}"));
    }
}

#[test]
fn c_header_layout_and_constants_match_rust() {
    probe_matches_rust("C", &c_compiler(), &["-std=c11", "-std=c17"], "probe.c");
}

#[test]
fn cpp_header_layout_and_constants_match_rust() {
    let Some(cxx) = find_compiler("CXX", &["c++", "g++", "clang++"]) else {
        eprintln!("note: no C++ compiler (CXX, c++, g++, clang++): C++ check skipped");
        return;
    };
    probe_matches_rust("C++", &cxx, &["-std=c++11", "-std=c++17"], "probe.cpp");
}

#[test]
fn the_flags_are_single_distinct_bits_and_the_method_codes_distinct() {
    let flags = [
        wire::FLAG_END_OF_STREAM,
        wire::FLAG_RAW_UNITS,
        wire::FLAG_FILE_TIME,
        wire::FLAG_SOURCE_LOST,
        wire::FLAG_TEMPERATURE,
        wire::FLAG_SI_UNITS,
    ];
    assert!(flags.iter().all(|f| f.count_ones() == 1));
    assert_eq!(flags.iter().fold(0, |a, f| a | f).count_ones(), 6);
    let bits = [
        status::SATURATED_GYRO,
        status::SATURATED_ACCEL,
        status::NON_FINITE_GYRO,
        status::NON_FINITE_ACCEL,
        status::TEMPERATURE_UNKNOWN,
        status::TEMPERATURE_OUT_OF_RANGE,
    ];
    assert_eq!(bits.iter().fold(0u8, |a, f| a | f).count_ones(), 6);
    assert_eq!(bits.iter().fold(0u8, |a, f| a | f), status::ALL);
    let mut codes: Vec<u32> = [
        Method::Direct,
        Method::InversePerSample,
        Method::InverseCached,
        Method::Relay,
    ]
    .map(Method::code)
    .to_vec();
    codes.sort_unstable();
    codes.dedup();
    assert_eq!(codes.len(), 4);
}

#[test]
fn the_header_refuses_to_compile_when_its_layout_drifts() {
    // The header's own static asserts are the C client's guard (the probe above guards
    // the header): a field widened in a copy of it must stop the build, naming it.
    let cc = c_compiler();
    let text = std::fs::read_to_string(header_dir().join("mimu/wire.h")).unwrap();
    let drifted = text.replacen("    uint32_t method;", "    uint64_t method;", 1);
    assert_ne!(drifted, text, "the edit did not apply");
    let dir = tempfile::tempdir().unwrap();
    std::fs::create_dir(dir.path().join("mimu")).unwrap();
    std::fs::write(dir.path().join("mimu/wire.h"), drifted).unwrap();
    let err = compile(&cc, &["-std=c11"], dir.path(), dir.path(), "probe.c", PROBE)
        .expect_err("a drifted header compiled");
    assert!(
        err.contains("timer_overhead_ns") || err.contains("stream_id"),
        "the refusal does not name the shifted field:\n{err}"
    );
}

/// The settings iceoryx2 recorded for the publish-subscribe service `name` of payload
/// `T`, opened without asking for any.
fn pubsub_settings<T: std::fmt::Debug + ZeroCopySend + 'static>(
    node: &Node<ipc::Service>,
    name: &ServiceName,
) -> PubSubConfig {
    let service = node
        .service_builder(name)
        .publish_subscribe::<T>()
        .open()
        .unwrap_or_else(|e| panic!("{name}: {e:?}"));
    *service.static_config()
}

/// Removes an instance's files when dropped (also when an assertion failed).
struct Cleanup(String);

impl Drop for Cleanup {
    fn drop(&mut self) {
        let _ = svc::cleanup_dead_nodes(&self.0);
        let _ = svc::remove_instance_domain(&self.0);
    }
}

#[test]
fn the_header_settings_open_the_services_a_role_creates() {
    // A role (here: this process) creates the services; a client that knows only the
    // header's names and prefix (printed by the C probe) finds them, and iceoryx2's
    // record of their settings is what the header says.
    let cc = c_compiler();
    let dir = tempfile::tempdir().unwrap();
    let exe = compile(
        &cc,
        &["-std=c11"],
        &header_dir(),
        dir.path(),
        "probe.c",
        PROBE,
    )
    .unwrap_or_else(|e| panic!("{cc} refused the probe:\n{e}"));
    let instance = pipeline_common::instance("ch");
    // Declared before the ports, so it runs after they are gone, failed test or not.
    let _cleanup = Cleanup(instance.clone());
    let c = run_probe(&exe, &instance);
    let num = |k: &str| -> usize { c[k].parse().unwrap_or_else(|e| panic!("{k}: {e}")) };
    {
        let _role = Services::open(&instance, "cheader").expect("open the instance");
        let mut config = svc::config(&instance).unwrap(); // this user's iceoryx2 root
        config.global.prefix = FileName::new(c["config_prefix"].as_bytes()).unwrap();
        let node = NodeBuilder::new()
            .config(&config)
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<ipc::Service>()
            .unwrap();
        for (key, size, type_key) in [
            (
                "raw_service",
                "MIMU_RAW_BATCH_SIZE",
                "MIMU_RAW_BATCH_TYPE_NAME",
            ),
            (
                "corrected_service",
                "MIMU_CORRECTED_BATCH_SIZE",
                "MIMU_CORRECTED_BATCH_TYPE_NAME",
            ),
        ] {
            let name = ServiceName::new(&c[key]).unwrap();
            let ps = if key == "raw_service" {
                pubsub_settings::<RawBatch>(&node, &name)
            } else {
                pubsub_settings::<CorrectedBatch>(&node, &name)
            };
            let what = &c[key];
            let payload = ps.message_type_details().payload;
            assert_eq!(
                String::from_utf8_lossy(payload.type_name()),
                c[type_key],
                "{what}"
            );
            assert_eq!(payload.size(), num(size), "{what}");
            assert_eq!(payload.alignment(), num("MIMU_BATCH_ALIGNMENT"), "{what}");
            assert_eq!(
                ps.subscriber_max_buffer_size(),
                num("MIMU_SUBSCRIBER_MAX_BUFFER_SIZE"),
                "{what}"
            );
            assert_eq!(
                ps.subscriber_max_borrowed_samples(),
                num("MIMU_SUBSCRIBER_MAX_BORROWED_SAMPLES"),
                "{what}"
            );
            assert_eq!(ps.history_size(), num("MIMU_HISTORY_SIZE"), "{what}");
            assert_eq!(
                ps.has_safe_overflow() as usize,
                num("MIMU_SAFE_OVERFLOW"),
                "{what}"
            );
            assert_eq!(ps.max_publishers(), num("MIMU_MAX_PUBLISHERS"), "{what}");
            assert_eq!(ps.max_subscribers(), num("MIMU_MAX_SUBSCRIBERS"), "{what}");
            assert_eq!(ps.max_nodes(), num("MIMU_MAX_NODES"), "{what}");

            let ev = node.service_builder(&name).event().open().unwrap();
            let ev = ev.static_config();
            assert_eq!(
                ev.max_notifiers(),
                num("MIMU_EVENT_MAX_NOTIFIERS"),
                "{what}"
            );
            assert_eq!(
                ev.max_listeners(),
                num("MIMU_EVENT_MAX_LISTENERS"),
                "{what}"
            );
            assert_eq!(ev.max_nodes(), num("MIMU_EVENT_MAX_NODES"), "{what}");
        }
    }
    pipeline_common::assert_no_leftovers(&instance);
}
