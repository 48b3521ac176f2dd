//! The fast raw-log reading (`raw_log::for_each_chunk`, the one-pass number parsing)
//! against the references: every number read is bit-for-bit what `str::parse` gives
//! and exactly the texts it refuses are refused (with `ReadOptions`' NaN/inf rule); the
//! block reader, serial or parallel, gives the samples, the first error (by its
//! message: line, column, text) and the report of the line-at-a-time `RawLogReader`;
//! the gap report is the median-and-threshold of all intervals.

use mimu::csv_fields::{FieldError, TextError};
use mimu::raw_log::{
    for_each_chunk, for_each_chunk_in_blocks, parse_sample, FileKind, Gap, GapReport, LogReport,
    RawLogError, RawLogReader, RawSample, EUROC_COLUMNS, GAPS_LISTED, GAP_FACTOR, HEADER,
    HEADER_TEMP,
};
use mimu::record::{parse_row_with, ReadOptions};
use proptest::prelude::*;

const LENIENT: ReadOptions = ReadOptions {
    allow_non_finite: true,
};

/// Texts a numeric field may hold: decimals of every shape, exponents, long
/// mantissas, shortest forms of any f64, the words std knows and near misses.
fn number_text() -> impl Strategy<Value = String> {
    prop_oneof![
        "[+-]?[0-9]{0,25}(\\.[0-9]{0,25})?([eE][+-]?[0-9]{0,4})?",
        "[+-]?[0-9]{1,3}\\.[0-9]{1,8}",
        any::<f64>().prop_map(|x| format!("{x}")),
        any::<f64>().prop_map(|x| format!("{x:e}")),
        (any::<f64>(), 0usize..20).prop_map(|(x, p)| format!("{x:.p$}")),
        (any::<u64>(), -330i32..330).prop_map(|(m, e)| format!("{m}e{e}")),
        "[+-]?(inf|Inf|INF|infinity|Infinity|nan|NaN|NAN|infinit|nana|in)",
        "[0-9eE.+ \t-]{0,12}",
        "[ \t]{0,2}[+-]?[0-9]{1,5}\\.[0-9]{0,5}[ \t]{0,2}",
        "[0-9a-zA-Z_.\u{a0}\u{660}-]{0,8}",
    ]
}

/// What the contract makes of a field: std's value of the text without the blanks
/// around it, NaN and ±inf refused unless allowed. `Err(true)`: not a number;
/// `Err(false)`: not finite.
fn expected(text: &str, options: ReadOptions) -> Result<u64, bool> {
    match text.trim_matches([' ', '\t']).parse::<f64>() {
        Err(_) => Err(true),
        Ok(x) if !x.is_finite() && !options.allow_non_finite => Err(false),
        Ok(x) => Ok(x.to_bits()),
    }
}

fn outcome(r: Result<RawSample, RawLogError>, column: usize) -> Result<u64, bool> {
    match r {
        Ok(s) => Ok(s.gyro_raw[column - 2].to_bits()),
        Err(RawLogError::Field(FieldError::Number { column: c, .. })) if c == column => Err(true),
        Err(RawLogError::Field(FieldError::NonFinite { column: c, .. })) if c == column => {
            Err(false)
        }
        Err(e) => panic!("unexpected error {e}"),
    }
}

/// A sample with its numbers as bits (NaN equal to itself when allowed).
type Bits = (u64, u64, [u64; 6], Option<u64>);

fn bits(s: &RawSample) -> Bits {
    let mut v = [0; 6];
    for (b, x) in v.iter_mut().zip(s.gyro_raw.iter().chain(&s.accel_raw)) {
        *b = x.to_bits();
    }
    (s.line, s.t_ns, v, s.temp_c.map(f64::to_bits))
}

/// Every sample and the end (report or error message) of a read.
type Read = (Vec<Bits>, Result<LogReport, String>);

fn serial(text: &[u8], options: ReadOptions) -> Read {
    let mut r = RawLogReader::with_options(text, options);
    let mut samples = Vec::new();
    loop {
        match r.next_sample() {
            Ok(Some(s)) => samples.push(bits(&s)),
            Ok(None) => return (samples, Ok(r.report())),
            Err(e) => return (samples, Err(e.to_string())),
        }
    }
}

fn chunked(text: &[u8], options: ReadOptions, threads: usize, block: usize) -> Read {
    let mut samples = Vec::new();
    let end = for_each_chunk_in_blocks(text, options, threads, block, |chunk| {
        assert!(!chunk.is_empty(), "no empty chunk is handed over");
        samples.extend(chunk.iter().map(bits));
        Ok::<(), RawLogError>(())
    });
    (samples, end.map_err(|e| e.to_string()))
}

/// The gap report of the old definition: all intervals, their upper median, the ones
/// beyond GAP_FACTOR × it, the first GAPS_LISTED in file order.
fn reference_gaps(samples: &[Bits]) -> GapReport {
    let intervals: Vec<(u64, u64)> = samples
        .windows(2)
        .map(|w| (w[1].1 - w[0].1, w[1].0))
        .collect();
    if intervals.is_empty() {
        return GapReport::default();
    }
    let mut sorted: Vec<u64> = intervals.iter().map(|i| i.0).collect();
    sorted.sort_unstable();
    let median = sorted[sorted.len() / 2];
    let limit = median as f64 * GAP_FACTOR;
    let gaps: Vec<Gap> = intervals
        .iter()
        .filter(|(i, _)| *i as f64 > limit)
        .map(|&(interval_ns, line)| Gap { line, interval_ns })
        .collect();
    GapReport {
        median_period_ns: median,
        gaps: gaps.len() as u64,
        first: gaps.into_iter().take(GAPS_LISTED).collect(),
    }
}

/// A raw log of `rows` samples in one of the three headers, with comments, blank
/// lines and CRLF as the flags say, then one byte perhaps replaced (a corruption).
fn log_text() -> impl Strategy<Value = (Vec<u8>, usize)> {
    (
        0usize..3,
        proptest::collection::vec(
            (
                // the step to the next time: mostly one period, sometimes a gap, a
                // repeat or a step back
                prop_oneof![
                    8 => Just(1000i64),
                    1 => 1i64..5000,
                    1 => -1500i64..=0,
                ],
                proptest::collection::vec(number_text(), 7),
                0u8..8,
            ),
            0..40,
        ),
        any::<bool>(),
        proptest::option::of((any::<prop::sample::Index>(), 0usize..9)),
        1usize..120,
    )
        .prop_map(|(header, rows, crlf, corrupt, block)| {
            let nl = if crlf { "\r\n" } else { "\n" };
            let (head, columns) = match header {
                0 => (HEADER.to_string(), 7),
                1 => (HEADER_TEMP.to_string(), 8),
                _ => (EUROC_COLUMNS.join(","), 7),
            };
            let mut text = format!("# a log{nl}{nl}{head}{nl}");
            let mut t: i64 = 1_000_000;
            for (step, values, extra) in rows {
                t = (t + step).max(0);
                match extra {
                    0 => text.push_str(&format!("# a comment, 1,2,3{nl}")),
                    1 => text.push_str(&format!("  \t{nl}")),
                    _ => {}
                }
                // Mostly plain numbers, now and then one from the wild strategy.
                let fields: Vec<String> = values
                    .iter()
                    .take(columns - 1)
                    .enumerate()
                    .map(|(i, v)| match (extra, i) {
                        (7, 2) => v.clone(),
                        _ => format!("{}", (t as f64 * 1e-7 + i as f64).sin()),
                    })
                    .collect();
                text.push_str(&format!("{t},{}{nl}", fields.join(",")));
            }
            let mut bytes = text.into_bytes();
            if let Some((at, what)) = corrupt {
                let i = at.index(bytes.len());
                bytes[i] = b"x,\0\n\xff #5."[what];
            }
            (bytes, block)
        })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]

    #[test]
    fn numbers_read_as_std_parses_them(text in number_text(), lenient in any::<bool>()) {
        prop_assume!(!text.contains([',', '\n', '\r', '#']));
        let options = if lenient { LENIENT } else { ReadOptions::default() };
        let want = expected(&text, options);
        let line = format!("1,{text},0,0,0,0,0");
        let got = outcome(parse_sample(&line, 2, FileKind::RawLog, options), 2);
        prop_assert_eq!(got, want, "parse_sample `{}`", text.escape_debug());
        // The readers: one line at a time, and in blocks.
        let log = format!("{HEADER}\n1,0,0,{text},0,0,0\n");
        let (samples, end) = serial(log.as_bytes(), options);
        let (blocks, block_end) = chunked(log.as_bytes(), options, 1, 1 << 20);
        prop_assert_eq!(&samples, &blocks);
        prop_assert_eq!(&end, &block_end);
        match want {
            Ok(want) => prop_assert_eq!(samples[0].2[2], want),
            Err(_) => prop_assert!(end.unwrap_err().contains("column 4 (gz)")),
        }
        // And the turntable record's numbers, through the same parsing.
        let row = format!("p,static,0,0,0,0,0,1,0,0,0,0,{text},0");
        let got = match parse_row_with(&row, 2, options) {
            Ok(r) => Ok(r.accel_raw.y.to_bits()),
            Err(mimu::record::RecordError::Field(FieldError::Number { column: 13, .. })) => Err(true),
            Err(mimu::record::RecordError::Field(FieldError::NonFinite { column: 13, .. })) => Err(false),
            Err(e) => panic!("unexpected error {e}"),
        };
        prop_assert_eq!(got, want, "parse_row `{}`", text.escape_debug());
    }

    #[test]
    fn times_read_as_std_parses_them(text in "[+-]?[0-9]{0,22}|[ \t]?[0-9]{1,20}[ \t]?|[0-9.e]{1,5}") {
        let line = format!("{text},0,0,0,0,0,0");
        let want = text.trim_matches([' ', '\t']).parse::<u64>().ok();
        let got = parse_sample(&line, 1, FileKind::RawLog, ReadOptions::default());
        match (want, got) {
            (Some(t), Ok(s)) => prop_assert_eq!(s.t_ns, t),
            (None, Err(RawLogError::Time { .. })) => {}
            (w, g) => prop_assert!(false, "`{}`: std {:?}, ours {:?}", text, w, g),
        }
    }

    #[test]
    fn blocks_serial_or_parallel_read_as_the_line_reader((text, block) in log_text(), lenient in any::<bool>()) {
        let options = if lenient { LENIENT } else { ReadOptions::default() };
        let reference = serial(&text, options);
        if let Ok(report) = &reference.1 {
            prop_assert_eq!(&report.gaps, &reference_gaps(&reference.0));
        }
        for threads in [1, 2, 3] {
            let got = chunked(&text, options, threads, block);
            prop_assert_eq!(&got.0, &reference.0, "threads {} block {}", threads, block);
            prop_assert_eq!(&got.1, &reference.1, "threads {} block {}", threads, block);
        }
    }
}

#[test]
fn a_long_log_in_default_blocks_reads_as_the_line_reader() {
    // Several default blocks, a gap, a CRLF stretch and comments between blocks.
    let mut text = format!("{HEADER_TEMP}\n");
    for i in 0..60_000u64 {
        let t = 5_000 + i * 1_000 + if i > 30_000 { 7_000 } else { 0 };
        let nl = if (20_000..20_100).contains(&i) {
            "\r\n"
        } else {
            "\n"
        };
        if i % 9_999 == 0 {
            text.push_str("# a comment\n\n");
        }
        text.push_str(&format!(
            "{t},{},{},-0.25,1e-3,{},0.98,25.{}{nl}",
            (i as f64).sin(),
            i as f64 / 3.0,
            i % 7,
            i % 10
        ));
    }
    assert!(text.len() > 3 * (1 << 20), "spans several blocks");
    let reference = serial(text.as_bytes(), ReadOptions::default());
    let report = reference.1.clone().expect("a valid log");
    assert_eq!((report.samples, report.gaps.gaps), (60_000, 1));
    assert_eq!(report.gaps.first[0].line, 1 + 30_001 + 1 + 2 * 4);
    for threads in [0, 1, 2] {
        let mut samples = Vec::new();
        let got = for_each_chunk(text.as_bytes(), ReadOptions::default(), threads, |c| {
            samples.extend(c.iter().map(bits));
            Ok::<(), RawLogError>(())
        })
        .expect("a valid log");
        assert_eq!(got, report, "threads {threads}");
        assert_eq!(samples, reference.0, "threads {threads}");
    }
}

#[test]
fn the_first_error_in_file_order_wins_and_the_sink_can_stop_the_read() {
    // Two bad lines in different blocks: the earlier one is named, whichever block
    // a worker finishes first.
    let mut text = format!("{HEADER}\n");
    for i in 1..=5_000u64 {
        match i {
            1_234 => text.push_str(&format!("{},0,0,oops,0,0,0\n", i * 10)),
            4_000 => text.push_str("5,0,0,0,0,0,0\n"),
            _ => text.push_str(&format!("{},0,0,0,0,0,0\n", i * 10)),
        }
    }
    for threads in [1, 2, 4] {
        let mut delivered = 0;
        let e =
            for_each_chunk_in_blocks(text.as_bytes(), ReadOptions::default(), threads, 512, |c| {
                delivered += c.len();
                Ok::<(), RawLogError>(())
            })
            .expect_err("a bad line");
        assert!(
            matches!(
                e,
                RawLogError::Field(FieldError::Number {
                    line: 1_235,
                    column: 4,
                    ..
                })
            ),
            "{e}"
        );
        assert_eq!(delivered, 1_233, "the samples before the error, no more");
    }
    // A sink's own error stops the read and comes back as it is.
    #[derive(Debug)]
    enum Stop {
        Enough,
        Log(RawLogError),
    }
    impl From<RawLogError> for Stop {
        fn from(e: RawLogError) -> Self {
            Stop::Log(e)
        }
    }
    let mut seen = 0;
    let r = for_each_chunk_in_blocks(text.as_bytes(), ReadOptions::default(), 2, 256, |c| {
        seen += c.len();
        if seen > 100 {
            return Err(Stop::Enough);
        }
        Ok(())
    });
    assert!(matches!(r, Err(Stop::Enough)), "{r:?}");
    let r = for_each_chunk(&b""[..], ReadOptions::default(), 2, |_| Ok::<(), Stop>(()));
    assert!(
        matches!(
            r,
            Err(Stop::Log(RawLogError::Text(TextError::Empty { .. })))
        ),
        "{r:?}"
    );
}

#[test]
fn a_read_error_names_the_line_after_the_last_whole_one() {
    /// Gives `good` then fails.
    struct Failing<'a>(&'a [u8]);
    impl std::io::Read for Failing<'_> {
        fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
            if self.0.is_empty() {
                return Err(std::io::Error::other("the disk went away"));
            }
            let n = buf.len().min(self.0.len()).min(7);
            buf[..n].copy_from_slice(&self.0[..n]);
            self.0 = &self.0[n..];
            Ok(n)
        }
    }
    let text = format!("{HEADER}\n1,0,0,0,0,0,0\n2,0,0,0,0,0,0\n3,0,0");
    let reference = {
        let mut r = RawLogReader::new(std::io::BufReader::new(Failing(text.as_bytes())));
        let mut n = 0;
        loop {
            match r.next_sample() {
                Ok(Some(_)) => n += 1,
                Ok(None) => panic!("the read fails"),
                Err(e) => break (n, e.to_string()),
            }
        }
    };
    assert_eq!(reference, (2, "line 4: read error".to_string()));
    for threads in [1, 2] {
        let mut n = 0;
        let e = for_each_chunk_in_blocks(
            std::io::BufReader::new(Failing(text.as_bytes())),
            ReadOptions::default(),
            threads,
            16,
            |c| {
                n += c.len();
                Ok::<(), RawLogError>(())
            },
        )
        .expect_err("the read fails");
        assert_eq!((n, e.to_string()), reference, "threads {threads}");
    }
}
