//! The raw log reader (docs/formats.md §6, EuRoC included) and the kind sniffer: never
//! panic; every refusal names a line (or says the file is empty); accepted sample times
//! increase strictly and the gap report stays within the samples read.
#![no_main]

#[path = "common.rs"]
mod common;

use libfuzzer_sys::fuzz_target;
use mimu::raw_log::{sniff, RawLogReader};

fuzz_target!(|data: &[u8]| {
    let _ = sniff(data);
    let mut r = RawLogReader::new(data);
    let mut previous: Option<u64> = None;
    loop {
        match r.next_sample() {
            Ok(Some(s)) => {
                assert!(previous.is_none_or(|p| s.t_ns > p), "times increase");
                assert!(s.gyro_raw.iter().chain(&s.accel_raw).all(|x| x.is_finite()));
                previous = Some(s.t_ns);
            }
            Ok(None) => break,
            Err(e) => {
                common::assert_names_line(e.line(), &e.to_string());
                return;
            }
        }
    }
    let report = r.report();
    assert!(report.gaps.gaps < report.samples.max(1));
    assert!(report.first_t_ns <= report.last_t_ns);
});
