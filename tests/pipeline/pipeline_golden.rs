//! Golden files: a small raw turntable record (tests/golden/raw_record.csv) replayed by
//! `mimu publish`, compensated by `mimu compensate` in its own process, received here
//! as a client of the corrected service, and compared with the checked-in expected
//! output (tests/golden/expected_<method>.csv): sequence numbers and status bits
//! exactly, values within f32 rounding of the computation.
//!
//! The expected files hold the f64 reference (`compensate_f64`) of the f32 raw values,
//! rounded to f32, and status bits from the rule |N| ≥ full scale / not finite.
//! `MIMU_REGENERATE_GOLDEN=1 cargo test --release --test pipeline_golden` rewrites
//! them (and the record and coefficients), which a change must justify.

use crate::pipeline_common;

use mimu::coeffs::Coefficients;
use mimu::kernel::reference::compensate_f64;
use mimu::kernel::Method;
use mimu::pipeline::service::Services;
use mimu::pipeline::source::{SampleTable, RECORD_HEADER};
use mimu::sensor::{PAPER_ACCEL_FULL_SCALE, PAPER_GYRO_FULL_SCALE};
use mimu::simulate::trajectory::ProjectileTrajectory;
use mimu::simulate::ImuTruth;
use mimu::units::{RAD_PER_DEG, STANDARD_GRAVITY_M_S2};
use mimu::wire::FLAG_END_OF_STREAM;
use pipeline_common::{assert_no_leftovers, golden, instance, Cleanup, Kid};
use rand::SeedableRng;
use std::fmt::Write;
use std::time::{Duration, Instant};

const METHODS: [Method; 2] = [Method::Direct, Method::InversePerSample];

#[derive(Debug, Clone, Copy, PartialEq)]
struct Row {
    seq: u64,
    status: u8,
    gyro: [f32; 3],
    accel: [f32; 3],
}

fn regenerate() {
    let truth = ImuTruth::default_unit();
    let coeffs = truth.exact_coefficients().unwrap();
    coeffs.write(&golden("coefficients.toml")).unwrap();
    let traj = ProjectileTrajectory::default();
    let mut rng = rand::rngs::StdRng::seed_from_u64(2024);
    let mut csv = String::from(
        "# Golden raw input of the pipeline tests: the default unit on the projectile\n\
         # trajectory every 0.137 s, then saturated and non-finite rows.\n",
    );
    csv.push_str(RECORD_HEADER);
    csv.push('\n');
    for i in 0..48 {
        let (w, f) = traj.at(i as f64 * 0.137);
        let g = truth.gyro.measure(&w, &mut rng);
        let a = truth.accel.measure(&f, &mut rng);
        let _ = writeln!(
            csv,
            "traj{i},rate,{},{},{},{},{},{},{},{},{},{},{},{}",
            w.x, w.y, w.z, f.x, f.y, f.z, g.x, g.y, g.z, a.x, a.y, a.z
        );
    }
    let specials = [
        "zsat,rate,0,0,4000,0,0,1,0.4,-0.3,3600,0.01,-0.02,1.01",
        "asat,position,0,0,0,-60,0,0,0.5,-0.4,0.6,-50,0.01,0.02",
        "gnan,static,0,0,0,0,0,1,NaN,-0.4,0.6,0.02,-0.01,1.02",
        "ainf,static,0,0,0,0,0,1,0.5,-0.4,0.6,0.02,inf,1.02",
    ];
    for s in specials {
        csv.push_str(s);
        csv.push('\n');
    }
    std::fs::write(golden("raw_record.csv"), &csv).unwrap();
    let table = SampleTable::parse_record(&csv).unwrap();
    for m in METHODS {
        let mut out =
            String::from("seq,status,gyro_x_rad_s,gyro_y_rad_s,gyro_z_rad_s,accel_x_m_s2,accel_y_m_s2,accel_z_m_s2\n");
        for i in 0..table.len() {
            let g: [f64; 3] = std::array::from_fn(|k| table.gyro[k][i] as f64);
            let a: [f64; 3] = std::array::from_fn(|k| table.accel[k][i] as f64);
            let (rg, ra) = compensate_f64(m, &coeffs, g, a, None);
            let _ = write!(out, "{i},{}", status_rule(&g, &a));
            for v in rg.iter().chain(ra.iter()) {
                let _ = write!(out, ",{}", *v as f32);
            }
            out.push('\n');
        }
        std::fs::write(golden(&format!("expected_{}.csv", m.as_str())), out).unwrap();
    }
}

/// The status rule of the wire: 1 gyro at/over full scale, 2 accel at/over full
/// scale, 4 gyro not finite, 8 accel not finite.
fn status_rule(g: &[f64; 3], a: &[f64; 3]) -> u8 {
    let mut s = 0;
    for k in 0..3 {
        if g[k].is_finite() && g[k].abs() >= PAPER_GYRO_FULL_SCALE[k] {
            s |= 1;
        }
        if a[k].is_finite() && a[k].abs() >= PAPER_ACCEL_FULL_SCALE[k] {
            s |= 2;
        }
        if !g[k].is_finite() {
            s |= 4;
        }
        if !a[k].is_finite() {
            s |= 8;
        }
    }
    s
}

fn read_expected(m: Method) -> Vec<Row> {
    let text = std::fs::read_to_string(golden(&format!("expected_{}.csv", m.as_str()))).unwrap();
    text.lines()
        .skip(1)
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            let v = |i: usize| f[i].parse::<f32>().unwrap();
            Row {
                seq: f[0].parse().unwrap(),
                status: f[1].parse().unwrap(),
                gyro: [v(2), v(3), v(4)],
                accel: [v(5), v(6), v(7)],
            }
        })
        .collect()
}

/// Publisher and compensator as processes, this test as the corrected stream's client.
fn run_pipeline(m: Method) -> Vec<Row> {
    let dir = tempfile::tempdir().unwrap();
    let inst = instance(&format!("golden-{}", m.code()));
    let _cleanup = Cleanup(inst.clone());
    let services = Services::open(&inst, "golden-client").unwrap();
    let sub = services.corrected_subscriber().unwrap();
    let coeffs = golden("coefficients.toml");
    let record = golden("raw_record.csv");
    let mut compensator = Kid::spawn(
        dir.path(),
        "compensator",
        &[
            "compensate",
            "--instance",
            &inst,
            "--method",
            m.as_str(),
            "--coeffs",
            coeffs.to_str().unwrap(),
            "--wait",
            "event",
            "--no-pin",
            "--quiet",
        ],
    );
    let mut publisher = Kid::spawn(
        dir.path(),
        "publisher",
        &[
            "publish",
            "--instance",
            &inst,
            "--replay",
            record.to_str().unwrap(),
            "--allow-non-finite",
            "--rate-hz",
            "1000",
            "--batch",
            "5",
            "--wait-subscribers",
            "1",
            "--wait-timeout",
            "30",
            "--no-pin",
            "--quiet",
        ],
    );
    let mut rows = Vec::new();
    let deadline = Instant::now() + Duration::from_secs(60);
    'recv: loop {
        while let Ok(Some(s)) = sub.receive() {
            let b = s.payload();
            let h = b.header;
            if h.flags & FLAG_END_OF_STREAM != 0 {
                assert_eq!(h.first_seq, rows.len() as u64);
                break 'recv;
            }
            assert_eq!(h.method, m.code());
            for i in 0..h.count as usize {
                rows.push(Row {
                    seq: h.first_seq + i as u64,
                    status: b.status[i],
                    gyro: std::array::from_fn(|k| b.gyro_rad_s[k][i]),
                    accel: std::array::from_fn(|k| b.accel_m_s2[k][i]),
                });
            }
        }
        assert!(Instant::now() < deadline, "no end of stream (watchdog)");
        std::thread::sleep(Duration::from_millis(1));
    }
    drop(sub);
    publisher.wait_ok(Duration::from_secs(30));
    compensator.wait_ok(Duration::from_secs(30));
    drop(services);
    assert_no_leftovers(&inst);
    rows
}

/// `Σ |K_ij N_j| + |b_i|` in wire units: the magnitude f32 rounding scales with.
fn magnitudes(c: &Coefficients, raw: &[f32; 3], gyro: bool) -> [f64; 3] {
    let (m, s) = if gyro {
        (&c.direct.gyro, RAD_PER_DEG)
    } else {
        (&c.direct.accel, STANDARD_GRAVITY_M_S2)
    };
    std::array::from_fn(|i| {
        (0..3)
            .map(|j| (m.k[(i, j)] * raw[j] as f64 * s).abs())
            .sum::<f64>()
            + (m.bias[i] * s).abs()
    })
}

#[test]
fn replayed_record_through_the_compensator_process_matches_the_golden_output() {
    let _serial = pipeline_common::serial();
    if std::env::var_os("MIMU_REGENERATE_GOLDEN").is_some() {
        regenerate();
    }
    let coeffs = Coefficients::read(&golden("coefficients.toml")).unwrap();
    let table = SampleTable::from_record_lenient(&golden("raw_record.csv")).unwrap();
    for m in METHODS {
        let expected = read_expected(m);
        assert_eq!(expected.len(), table.len());
        let got = run_pipeline(m);
        assert_eq!(got.len(), expected.len(), "{m}: samples");
        let eps = f32::EPSILON as f64;
        for ((g, e), i) in got.iter().zip(&expected).zip(0..) {
            assert_eq!(g.seq, e.seq);
            assert_eq!(g.status, e.status, "{m}: status of sample {i}");
            let raw_g: [f32; 3] = std::array::from_fn(|k| table.gyro[k][i]);
            let raw_a: [f32; 3] = std::array::from_fn(|k| table.accel[k][i]);
            let mg = magnitudes(&coeffs, &raw_g, true);
            let ma = magnitudes(&coeffs, &raw_a, false);
            for k in 0..3 {
                for (got, want, mag, what) in [
                    (g.gyro[k], e.gyro[k], mg[k], "gyro"),
                    (g.accel[k], e.accel[k], ma[k], "accel"),
                ] {
                    if !want.is_finite() {
                        // A flagged non-finite input: which non-finite value comes out
                        // (NaN or ±inf) depends on the order of operations.
                        assert!(!got.is_finite(), "{m}: sample {i} {what}[{k}] = {got}");
                        continue;
                    }
                    let tol = 8.0 * eps * mag.max(1e-30);
                    assert!(
                        ((got as f64) - (want as f64)).abs() <= tol,
                        "{m}: sample {i} {what}[{k}] = {got}, golden {want} (tolerance {tol:e})"
                    );
                }
            }
        }
        // The special rows are flagged, and the golden file says so too.
        let n = expected.len();
        assert_eq!(expected[n - 4].status, 1);
        assert_eq!(expected[n - 3].status, 2);
        assert_eq!(expected[n - 2].status, 4);
        assert_eq!(expected[n - 1].status, 8);
    }
}
