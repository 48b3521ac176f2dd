//! `mimu bridge` over TLS, mutual TLS and Zenoh's user/password authentication on the
//! loopback interface, with certificates made at test time (a CA, a server certificate
//! for 127.0.0.1 and localhost, a client certificate, and a client certificate of
//! another CA): the right credentials carry every sample of a chain publisher →
//! compensator → exporter ══ importer → monitor; the wrong ones get nothing published
//! on the far instance, and the importer exits 1 at its --connect-timeout saying what to
//! check; a configuration naming a missing certificate is refused naming the key.
//! The Zenoh configurations are the shapes docs/pipeline.md, "TLS and authentication",
//! shows.

#![cfg(feature = "bridge")]

use crate::bridge_common;
use crate::pipeline_common;

use bridge_common::{free_port, spawn_exporter, spawn_importer, stream, Across, Crossed, Crossing};
use mimu::pipeline::service::Services;
use pipeline_common::{assert_no_leftovers, instance, spawn_role, Cleanup, Kid, ERROR};
use rcgen::{
    BasicConstraints, CertificateParams, DnType, ExtendedKeyUsagePurpose, IsCa, Issuer, KeyPair,
    KeyUsagePurpose,
};
use std::path::{Path, PathBuf};
use std::time::Duration;

const WATCHDOG: Duration = Duration::from_secs(90);
/// The importer's --connect-timeout in the refusal tests, s.
const CONNECT_TIMEOUT_S: &str = "4";

/// A certificate and its key, as PEM files.
struct Pem {
    cert: PathBuf,
    key: PathBuf,
}

/// The test's certificates, written in `dir`.
struct Pki {
    ca: PathBuf,
    /// For 127.0.0.1 and localhost, signed by `ca`.
    server: Pem,
    /// Signed by `ca`.
    client: Pem,
    /// Signed by another CA, for 127.0.0.1 and localhost too.
    rogue: Pem,
}

fn ca(name: &str) -> (rcgen::Certificate, Issuer<'static, KeyPair>) {
    let key = KeyPair::generate().unwrap();
    let mut p = CertificateParams::new(Vec::<String>::new()).unwrap();
    p.is_ca = IsCa::Ca(BasicConstraints::Unconstrained);
    p.distinguished_name.push(DnType::CommonName, name);
    p.key_usages = vec![
        KeyUsagePurpose::KeyCertSign,
        KeyUsagePurpose::CrlSign,
        KeyUsagePurpose::DigitalSignature,
    ];
    let cert = p.self_signed(&key).unwrap();
    (cert, Issuer::new(p, key))
}

/// A host's certificate for 127.0.0.1 and localhost, for both ends of a link (server
/// and client authentication), signed by `issuer`; written as `<name>.pem`/`.key`.
fn leaf(dir: &Path, name: &str, issuer: &Issuer<'_, KeyPair>) -> Pem {
    let key = KeyPair::generate().unwrap();
    let mut p =
        CertificateParams::new(vec!["localhost".to_string(), "127.0.0.1".to_string()]).unwrap();
    p.distinguished_name.push(DnType::CommonName, name);
    p.key_usages = vec![KeyUsagePurpose::DigitalSignature];
    p.extended_key_usages = vec![
        ExtendedKeyUsagePurpose::ServerAuth,
        ExtendedKeyUsagePurpose::ClientAuth,
    ];
    let cert = p.signed_by(&key, issuer).unwrap();
    let pem = Pem {
        cert: dir.join(format!("{name}.pem")),
        key: dir.join(format!("{name}.key")),
    };
    std::fs::write(&pem.cert, cert.pem()).unwrap();
    std::fs::write(&pem.key, key.serialize_pem()).unwrap();
    pem
}

impl Pki {
    fn new(dir: &Path) -> Pki {
        let (ca_cert, issuer) = ca("mimu test CA");
        let (_, rogue) = ca("another CA");
        let ca = dir.join("ca.pem");
        std::fs::write(&ca, ca_cert.pem()).unwrap();
        Pki {
            ca,
            server: leaf(dir, "server", &issuer),
            client: leaf(dir, "client", &issuer),
            rogue: leaf(dir, "rogue", &rogue),
        }
    }
}

impl Pki {
    /// An importer trusting our CA, with no certificate of its own.
    fn trusting(&self) -> Tls<'_> {
        Tls {
            ca: &self.ca,
            listen: None,
            connect: None,
            mtls: false,
        }
    }

    /// An exporter presenting `pem`, no client certificates asked.
    fn serving<'a>(&'a self, pem: &'a Pem) -> Tls<'a> {
        Tls {
            listen: Some(pem),
            ..self.trusting()
        }
    }

    /// An end of a mutual-TLS link presenting `pem` both ways.
    fn mutual<'a>(&'a self, pem: &'a Pem) -> Tls<'a> {
        Tls {
            ca: &self.ca,
            listen: Some(pem),
            connect: Some(pem),
            mtls: true,
        }
    }
}

/// `transport/link/tls` of a Zenoh configuration, the keys docs/pipeline.md shows.
struct Tls<'a> {
    ca: &'a Path,
    listen: Option<&'a Pem>,
    connect: Option<&'a Pem>,
    mtls: bool,
}

impl Tls<'_> {
    fn json5(&self) -> String {
        let mut lines = vec![format!("root_ca_certificate: {:?},", self.ca)];
        if let Some(p) = self.listen {
            lines.push(format!("listen_certificate: {:?},", p.cert));
            lines.push(format!("listen_private_key: {:?},", p.key));
        }
        if let Some(p) = self.connect {
            lines.push(format!("connect_certificate: {:?},", p.cert));
            lines.push(format!("connect_private_key: {:?},", p.key));
        }
        lines.push(format!("enable_mtls: {},", self.mtls));
        lines.push("verify_name_on_connect: true,".into());
        format!("link: {{ tls: {{ {} }} }},", lines.join(" "))
    }
}

/// A Zenoh configuration file `name` in `dir` with this `transport` content.
fn zenoh_file(dir: &Path, name: &str, transport: &str) -> PathBuf {
    let path = dir.join(name);
    std::fs::write(&path, format!("{{\n  transport: {{ {transport} }},\n}}\n")).unwrap();
    path
}

/// `transport/auth/usrpwd`: this end's user and password, and the file of the
/// user:password lines it accepts.
fn usrpwd(user: &str, password: &str, dictionary: Option<&Path>) -> String {
    let dict = dictionary.map_or(String::new(), |d| format!(" dictionary_file: {d:?},"));
    format!("auth: {{ usrpwd: {{ user: {user:?}, password: {password:?},{dict} }} }},")
}

/// The two ends of a link: the exporter listens, the importer connects.
struct Link {
    endpoint: String,
    exporter: PathBuf,
    importer: PathBuf,
}

/// A chain across the link: instance `a` (publisher, compensator, exporter of
/// corrected and raw) into instance `b` (importer, monitor); every sample arrives and
/// is accounted for.
fn every_sample_crosses(link: &Link, tag: &str) {
    let _one_at_a_time = pipeline_common::serial();
    let mut x = Across::new(tag);
    x.endpoint = link.endpoint.clone();
    const SAMPLES: u64 = 3_000;
    let (exporter_config, importer_config) = (
        link.exporter.display().to_string(),
        link.importer.display().to_string(),
    );
    let Crossed {
        monitor: m,
        export: e,
        import: i,
        ..
    } = Crossing {
        across: &x,
        streams: "corrected,raw",
        exporter_extra: &["--zenoh-config", &exporter_config],
        importer_extra: &["--zenoh-config", &importer_config],
        samples: SAMPLES,
        batch: "5",
    }
    .run(WATCHDOG);
    assert_eq!(m["stream_samples"], SAMPLES, "{m}");
    assert_eq!(m["samples_received"], SAMPLES, "{m}");
    assert_eq!(m["samples_lost"], 0, "{m}");
    assert_eq!(m["verified_samples"], SAMPLES, "{m}");
    assert_eq!(m["mismatched_samples"], 0, "{m}");
    for kind in ["corrected", "raw"] {
        assert_eq!(stream(&e, kind)["samples_forwarded"], SAMPLES, "{e}");
        assert_eq!(stream(&i, kind)["samples_published"], SAMPLES, "{i}");
        assert_eq!(stream(&i, kind)["accounting"]["samples_lost"], 0, "{i}");
    }
    // The link was the one asked for.
    assert!(e["zenoh"].as_str().unwrap().contains(&link.endpoint), "{e}");
    assert_no_leftovers(&x.a);
    assert_no_leftovers(&x.b);
}

/// The same chain, but the exporter refuses the importer: nothing is published on
/// `b`, the importer exits 1 after its --connect-timeout with a message that says
/// what to check, and the exporter never sees a subscriber (it is still waiting).
fn importer_is_refused(link: &Link, d: &Path, tag: &str) {
    let _one_at_a_time = pipeline_common::serial();
    let (a, b) = (instance(&format!("{tag}a")), instance(&format!("{tag}b")));
    let (_clean_a, _clean_b) = (Cleanup(a.clone()), Cleanup(b.clone()));
    // The importer's local subscribers: this test's readers, which must get nothing.
    let services = Services::open(&b, "tls-test").unwrap();
    let corrected = services.corrected_subscriber().unwrap();
    let raw = services.raw_subscriber().unwrap();
    let mut exporter = spawn_exporter(
        d,
        &a,
        "corrected,raw",
        &link.endpoint,
        &["--zenoh-config", &link.exporter.display().to_string()],
    );
    // A stream ready to go: it starts as soon as the exporter subscribes locally,
    // which it does only once the importer matched.
    let mut compensator = spawn_role(d, "compensator", "compensate", &a, &[]);
    let mut publisher = spawn_role(
        d,
        "publisher",
        "publish",
        &a,
        &["--rate-hz", "3000", "--batch", "5", "--samples", "3000"],
    );
    let mut importer = spawn_importer(
        d,
        &a,
        &b,
        "corrected,raw",
        &link.endpoint,
        &[
            "--zenoh-config",
            &link.importer.display().to_string(),
            "--connect-timeout",
            CONNECT_TIMEOUT_S,
        ],
    );
    importer.wait_exit(WATCHDOG, ERROR);
    let stderr = importer.stderr_text();
    for fragment in [
        "open the session",
        &link.endpoint,
        &format!("--connect-timeout {CONNECT_TIMEOUT_S} s"),
        "root_ca_certificate",
        "dictionary_file",
    ] {
        assert!(stderr.contains(fragment), "no {fragment:?} in:\n{stderr}");
    }
    assert!(!stderr.contains("panicked"), "{stderr}");
    let mut got = 0;
    while let Ok(Some(_)) = corrected.receive() {
        got += 1;
    }
    while let Ok(Some(_)) = raw.receive() {
        got += 1;
    }
    assert_eq!(got, 0, "messages published on {b} by a refused importer");
    assert!(
        exporter.running(),
        "the exporter ended: {}",
        exporter.stderr_text()
    );
    assert!(
        publisher.running(),
        "the publisher never waits: it streamed"
    );
    drop((corrected, raw, services));
    exporter.kill();
    publisher.kill();
    compensator.kill();
    drop((importer, exporter, compensator, publisher));
    assert_no_leftovers(&a);
    assert_no_leftovers(&b);
}

fn tls_endpoint() -> String {
    format!("tls/127.0.0.1:{}", free_port())
}

/// A TLS link whose exporter is configured by `exporter`, its importer by `importer`.
fn tls_link(d: &Path, exporter: &Tls, importer: &Tls) -> Link {
    Link {
        endpoint: tls_endpoint(),
        exporter: zenoh_file(d, "export.json5", &exporter.json5()),
        importer: zenoh_file(d, "import.json5", &importer.json5()),
    }
}

#[test]
fn server_authenticated_tls_carries_every_sample() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let pki = Pki::new(d);
    every_sample_crosses(
        &tls_link(d, &pki.serving(&pki.server), &pki.trusting()),
        "tls",
    );
}

#[test]
fn tls_refuses_a_server_certificate_of_another_ca() {
    // The exporter presents the other CA's certificate; the importer trusts ours.
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let pki = Pki::new(d);
    importer_is_refused(
        &tls_link(d, &pki.serving(&pki.rogue), &pki.trusting()),
        d,
        "tlsr",
    );
}

#[test]
fn mutual_tls_carries_every_sample_with_a_client_certificate() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let pki = Pki::new(d);
    every_sample_crosses(
        &tls_link(d, &pki.mutual(&pki.server), &pki.mutual(&pki.client)),
        "mtls",
    );
}

#[test]
fn mutual_tls_refuses_a_client_certificate_of_another_ca() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let pki = Pki::new(d);
    importer_is_refused(
        &tls_link(d, &pki.mutual(&pki.server), &pki.mutual(&pki.rogue)),
        d,
        "mtlsr",
    );
}

#[test]
fn mutual_tls_refuses_an_importer_without_a_client_certificate() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let pki = Pki::new(d);
    importer_is_refused(
        &tls_link(d, &pki.mutual(&pki.server), &pki.trusting()),
        d,
        "mtlsn",
    );
}

/// The exporter's usrpwd: its own user and the dictionary that admits rig-b.
fn usrpwd_link(d: &Path, importer_password: &str) -> Link {
    let dictionary = d.join("zenoh-users.txt");
    std::fs::write(&dictionary, "rig-a:secret-a\nrig-b:secret-b\n").unwrap();
    Link {
        endpoint: format!("tcp/127.0.0.1:{}", free_port()),
        exporter: zenoh_file(
            d,
            "export.json5",
            &usrpwd("rig-a", "secret-a", Some(&dictionary)),
        ),
        importer: zenoh_file(
            d,
            "import.json5",
            &usrpwd("rig-b", importer_password, Some(&dictionary)),
        ),
    }
}

#[test]
fn user_and_password_admit_the_importer() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    every_sample_crosses(&usrpwd_link(d, "secret-b"), "pw");
}

#[test]
fn mutual_tls_with_a_password_carries_every_sample() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let pki = Pki::new(d);
    let dictionary = d.join("zenoh-users.txt");
    std::fs::write(&dictionary, "rig-a:secret-a\nrig-b:secret-b\n").unwrap();
    let client = pki.mutual(&pki.client);
    let both = |tls: &Tls, user: &str, password: &str| {
        format!(
            "{} {}",
            tls.json5(),
            usrpwd(user, password, Some(&dictionary))
        )
    };
    let link = Link {
        endpoint: tls_endpoint(),
        exporter: zenoh_file(
            d,
            "export.json5",
            &both(&pki.mutual(&pki.server), "rig-a", "secret-a"),
        ),
        importer: zenoh_file(d, "import.json5", &both(&client, "rig-b", "secret-b")),
    };
    every_sample_crosses(&link, "mpw");
}

#[test]
fn a_wrong_password_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    importer_is_refused(&usrpwd_link(d, "not-secret-b"), d, "pwr");
}

#[test]
fn a_missing_certificate_file_is_refused_naming_the_key() {
    let _serial = pipeline_common::serial();
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let pki = Pki::new(d);
    let gone = d.join("gone.pem");
    let missing_cert = Pem {
        cert: gone.clone(),
        key: pki.server.key.clone(),
    };
    let missing_ca = Tls {
        ca: &gone,
        listen: Some(&pki.server),
        connect: None,
        mtls: false,
    };
    let missing_listen = Tls {
        ca: &pki.ca,
        listen: Some(&missing_cert),
        connect: None,
        mtls: false,
    };
    let ca_file = zenoh_file(d, "no-ca.json5", &missing_ca.json5());
    let cert_file = zenoh_file(d, "no-cert.json5", &missing_listen.json5());
    let dict_file = zenoh_file(d, "no-dict.json5", &usrpwd("u", "p", Some(&gone)));
    let x = instance("tlsm");
    let _clean = Cleanup(x.clone());
    let endpoint = tls_endpoint();
    let gone = gone.display().to_string();
    let rows = [
        (
            "--export",
            &ca_file,
            "--listen",
            "transport/link/tls/root_ca_certificate",
        ),
        (
            "--export",
            &cert_file,
            "--listen",
            "transport/link/tls/listen_certificate",
        ),
        (
            "--import",
            &cert_file,
            "--connect",
            "transport/link/tls/listen_certificate",
        ),
        (
            "--export",
            &dict_file,
            "--listen",
            "transport/auth/usrpwd/dictionary_file",
        ),
    ];
    let mut failures = Vec::new();
    for (n, (direction, file, side, key)) in rows.into_iter().enumerate() {
        let file = file.display().to_string();
        let args = [
            "bridge",
            "--instance",
            &x,
            direction,
            "corrected",
            "--no-scouting",
            "--zenoh-config",
            &file,
            side,
            &endpoint,
        ];
        // A watchdog, not a speed check: a bridge that accepts the file waits for its
        // other end for ever.
        let mut kid = Kid::spawn(d, &format!("row{n}"), &args);
        kid.wait_exit(Duration::from_secs(30), ERROR);
        let err = kid.stderr_text();
        for fragment in [key, gone.as_str(), file.as_str()] {
            if err.matches(fragment).count() != 1 {
                failures.push(format!("{args:?}: `{fragment}` not once in:\n{err}"));
            }
        }
        if err.contains("panicked") || err.contains("waiting for") {
            failures.push(format!("{args:?}: panicked or waited:\n{err}"));
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
    assert_no_leftovers(&x);
}
