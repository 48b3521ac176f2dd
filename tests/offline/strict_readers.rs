//! Leniency that the strict contracts of docs/formats.md §1, §6 and §8 refuse (issue
//! 11, "Leniency that a strict contract should refuse"), and the inputs the fuzz
//! targets of fuzz/ found (docs/fuzzing.md). Each test names the defect it reproduces;
//! each failed on the readers as they were.

use mimu::csv_fields::{FieldError, TextError};
use mimu::io::cdr::{decode_imu, encode_imu, CdrError, ImuMessage};
use mimu::io::udp::{
    decode, encode, DatagramError, DatagramHeader, DatagramTrack, UdpSample, MAX_SAMPLES,
};
use mimu::procedure::Procedure;
use mimu::raw_log::{RawLogError, RawLogReader};
use mimu::record::{RecordError, RecordReader, HEADER};

const GOOD: &str = "p1,static,0,0,0,0,0,1,0.5,-0.4,0.6,0.02,-0.01,1.01";

/// A record: a comment (line 1), the header (line 2), then `rows` from line 3.
fn record(rows: &[&str]) -> String {
    let mut s = format!("# comment\n{HEADER}\n");
    for r in rows {
        s.push_str(r);
        s.push('\n');
    }
    s
}

fn read_record(text: &[u8]) -> Result<u64, RecordError> {
    let mut r = RecordReader::new(text);
    while r.next_row()?.is_some() {}
    Ok(r.rows())
}

fn refuse_record(text: &str) -> RecordError {
    read_record(text.as_bytes()).expect_err("the record should be refused")
}

const LOG_HEADER: &str = "t_ns,gx,gy,gz,ax,ay,az";

fn read_log(text: &[u8]) -> Result<u64, RawLogError> {
    let mut r = RawLogReader::new(text);
    while r.next_sample()?.is_some() {}
    Ok(r.rows())
}

fn refuse_log(text: &str) -> RawLogError {
    read_log(text.as_bytes()).expect_err("the log should be refused")
}

// Defect: `kind` was trimmed of any white space, so `static ` was read as `static`.
#[test]
fn a_kind_with_white_space_around_it_is_refused_naming_line_and_column() {
    for kind in ["static ", "static\t", " static", "static\u{a0}", "static\r"] {
        let row = GOOD.replacen("static", kind, 1);
        let e = refuse_record(&record(&[GOOD, &row]));
        assert!(
            matches!(e, RecordError::Kind { line: 4, .. }),
            "{kind:?}: {e}"
        );
        assert_eq!(e.column(), Some(2));
        assert!(e.to_string().starts_with("line 4, column 2 (kind)"), "{e}");
    }
}

// Defect: numbers were trimmed of Unicode white space, so `1.01\u{a0}` was 1.01.
#[test]
fn a_number_ending_in_a_non_breaking_space_is_refused_in_a_record() {
    let e = refuse_record(&record(&[&format!("{GOOD}\u{a0}")]));
    assert!(
        matches!(
            e,
            RecordError::Field(FieldError::Number {
                line: 3,
                column: 14,
                name: "az",
                ..
            })
        ),
        "{e}"
    );
    // The message shows the invisible character.
    assert!(e.to_string().contains(r"1.01\u{a0}"), "{e}");
    let row = GOOD.replacen(",0.5,", ",0.5\u{2007},", 1);
    let e = refuse_record(&record(&[&row]));
    assert!(
        matches!(e, RecordError::Field(FieldError::Number { column: 9, .. })),
        "{e}"
    );
}

// Defect: a NUL byte in a label was taken as part of the label.
#[test]
fn a_nul_byte_in_a_record_label_is_refused_naming_line_and_column() {
    let row = GOOD.replacen("p1", "p\u{0}1", 1);
    let e = refuse_record(&record(&[GOOD, &row]));
    assert!(
        matches!(
            e,
            RecordError::Text(TextError::Nul {
                line: 4,
                column: 1,
                ..
            })
        ),
        "{e}"
    );
    assert!(e.to_string().starts_with("line 4, column 1"), "{e}");
    // On a comment line as well: a file with NUL bytes is not text.
    let e = refuse_record(&record(&["# a\0comment", GOOD]));
    assert!(
        matches!(e, RecordError::Text(TextError::Nul { line: 3, .. })),
        "{e}"
    );
}

// Defect: labels with other control characters or surrounding white space were read
// (trimmed), though a procedure may not define them.
#[test]
fn a_label_with_a_control_character_or_white_space_around_it_is_refused() {
    for label in ["p\u{1}1", "p\t1", " p1", "p1 ", "p1\u{a0}", "p\u{85}1"] {
        let row = GOOD.replacen("p1", label, 1);
        let e = refuse_record(&record(&[&row]));
        assert!(
            matches!(e, RecordError::Label { line: 3, .. }),
            "{label:?}: {e}"
        );
        assert_eq!(e.column(), Some(1));
    }
}

// Defect: an empty file was reported as "line 0: no header line".
#[test]
fn an_empty_record_says_the_file_is_empty() {
    let e = refuse_record("");
    assert!(
        matches!(e, RecordError::Text(TextError::Empty { .. })),
        "{e}"
    );
    let message = e.to_string();
    assert!(message.contains("the file is empty"), "{message}");
    assert!(!message.contains("line 0"), "{message}");
    // Only comments: the last line is named and the message says there is no header.
    let e = refuse_record("# only\n\n");
    assert!(
        matches!(
            e,
            RecordError::Text(TextError::MissingHeader { line: 2, .. })
        ),
        "{e}"
    );
    assert!(e.to_string().contains("without a header"), "{e}");
}

// The documented leniency stays: spaces and tabs around a number, CRLF.
#[test]
fn spaces_and_tabs_around_numbers_are_still_read() {
    let row = "p1,static, 0,\t0 ,0,0,0,1,0.5,-0.4,0.6,0.02,-0.01,1.01\r";
    assert_eq!(read_record(record(&[row]).as_bytes()).unwrap(), 1);
    let log = format!("{LOG_HEADER}\r\n 10 ,\t0.5, -0.4,0.6,0.02,-0.01,1.01\r\n");
    assert_eq!(read_log(log.as_bytes()).unwrap(), 1);
}

// Defect: the raw log trimmed Unicode white space from numbers and times.
#[test]
fn a_raw_log_number_or_time_ending_in_a_non_breaking_space_is_refused() {
    let e = refuse_log(&format!(
        "{LOG_HEADER}\n10,0.5,-0.4,0.6,0.02,-0.01,1.01\u{a0}\n"
    ));
    assert!(
        matches!(
            e,
            RawLogError::Field(FieldError::Number {
                line: 2,
                column: 7,
                ..
            })
        ),
        "{e}"
    );
    let e = refuse_log(&format!(
        "{LOG_HEADER}\n10\u{a0},0.5,-0.4,0.6,0.02,-0.01,1.01\n"
    ));
    assert!(matches!(e, RawLogError::Time { line: 2, .. }), "{e}");
    // A header field with a non-breaking space is a wrong header.
    let e = refuse_log("t_ns,gx\u{a0},gy,gz,ax,ay,az\n10,0,0,0,0,0,0\n");
    assert!(
        matches!(
            e,
            RawLogError::Text(TextError::Header {
                line: 1,
                column: 2,
                ..
            })
        ),
        "{e}"
    );
}

// Defect: NUL bytes in a raw log's comments (and before its EuRoC header) were read.
#[test]
fn a_nul_byte_in_a_raw_log_is_refused_naming_line_and_column() {
    let e = refuse_log(&format!("# a\0b\n{LOG_HEADER}\n10,0,0,0,0,0,0\n"));
    assert!(
        matches!(
            e,
            RawLogError::Text(TextError::Nul {
                line: 1,
                column: 1,
                ..
            })
        ),
        "{e}"
    );
    let e = refuse_log(&format!(
        "{LOG_HEADER}\n10,0,0,0,0,0,0\n#\0\n20,0,0,0,0,0,0\n"
    ));
    assert!(
        matches!(e, RawLogError::Text(TextError::Nul { line: 3, .. })),
        "{e}"
    );
    let e = refuse_log(&format!("{LOG_HEADER}\n10,0,0\0,0,0,0,0\n"));
    assert!(
        matches!(
            e,
            RawLogError::Text(TextError::Nul {
                line: 2,
                column: 3,
                ..
            })
        ),
        "{e}"
    );
    assert!(e.to_string().starts_with("line 2, column 3"), "{e}");
}

// Defect: an empty raw log was reported as "line 0: no header line".
#[test]
fn an_empty_raw_log_says_the_file_is_empty() {
    let e = refuse_log("");
    assert!(
        matches!(e, RawLogError::Text(TextError::Empty { .. })),
        "{e}"
    );
    assert!(e.to_string().contains("the file is empty"), "{e}");
    assert!(!e.to_string().contains("line 0"), "{e}");
}

fn datagram(flags: u8, count: usize, first_sample: u64) -> Vec<u8> {
    let h = DatagramHeader {
        flags,
        count,
        datagram_seq: 0,
        first_sample,
    };
    let mut bytes = Vec::new();
    encode(&h, &vec![UdpSample::default(); count], &mut bytes);
    bytes
}

// Defect: a datagram announcing more than MAX_SAMPLES (2046) with the bytes to match
// was decoded, though §8 allows 0 ..= 2046.
#[test]
fn a_datagram_count_beyond_the_maximum_is_refused() {
    let mut out = Vec::new();
    assert!(decode(&datagram(0, MAX_SAMPLES, 0), &mut out).is_ok());
    let bytes = datagram(0, MAX_SAMPLES + 1, 0);
    assert_eq!(
        decode(&bytes, &mut out),
        Err(DatagramError::Count(MAX_SAMPLES + 1))
    );
    assert!(out.is_empty());
}

// Defect: undefined flag bits and sample indices that wrap u64 were accepted.
#[test]
fn a_datagram_with_undefined_flags_or_wrapping_sample_indices_is_refused() {
    let mut out = Vec::new();
    assert_eq!(
        decode(&datagram(0x82, 1, 0), &mut out),
        Err(DatagramError::Flags(0x82))
    );
    assert!(decode(&datagram(1, 0, 0), &mut out).unwrap().is_end());
    assert_eq!(
        decode(&datagram(0, 2, u64::MAX), &mut out),
        Err(DatagramError::SampleIndex {
            first_sample: u64::MAX
        })
    );
    assert!(decode(&datagram(0, 1, u64::MAX - 1), &mut out).is_ok());
}

// Defect: after datagram_seq u64::MAX the next expected number saturated at u64::MAX,
// so the same datagram repeated was accepted (and its samples published) again.
#[test]
fn a_repeated_last_sequence_number_is_late() {
    let h = |datagram_seq| DatagramHeader {
        flags: 0,
        count: 1,
        datagram_seq,
        first_sample: 0,
    };
    let mut t = DatagramTrack::default();
    assert!(t.accept(&h(u64::MAX - 1)));
    assert!(t.accept(&h(u64::MAX)));
    assert!(!t.accept(&h(u64::MAX)));
    assert_eq!((t.counts.received, t.counts.late), (2, 1));
    assert_eq!(t.counts.lost, u64::MAX - 1);
}

// Defect: a CDR frame id with a NUL inside (`a\0b\0`) was decoded as "a\0b".
#[test]
fn a_cdr_frame_id_with_an_inner_nul_is_refused() {
    let msg = ImuMessage {
        stamp_ns: 1_500_000_000,
        frame_id: "a\0b",
        angular_velocity_rad_s: [0.1, 0.2, 0.3],
        linear_acceleration_m_s2: [0.0, 0.0, 9.8],
        angular_velocity_invalid: false,
        linear_acceleration_invalid: false,
    };
    let mut bytes = Vec::new();
    encode_imu(&msg, &mut bytes);
    assert_eq!(
        decode_imu(&bytes),
        Err(CdrError::FrameIdInteriorNul { at: 16 })
    );
    encode_imu(
        &ImuMessage {
            frame_id: "ab",
            ..msg
        },
        &mut bytes,
    );
    assert_eq!(decode_imu(&bytes).unwrap().frame_id, "ab");
}

// Found while writing the `procedure` fuzz target and confirmed through it (its
// round-trip assertion fails on this input; 10 min of fuzzing from ASCII seeds did not
// reach it): a label starting with a combining accent, or holding a soft hyphen or a
// zero-width space, was written with Rust's `{:?}` escapes (`"\u{301}x"`), which TOML
// refuses, so `to_toml` wrote a procedure that `parse` could not read back.
#[test]
fn a_procedure_with_any_valid_label_reads_back_from_its_own_text() {
    for label in [
        "\u{301}x",
        "a\u{ad}b",
        "a\u{200b}b",
        "quote\"and\\backslash",
        "ü/30",
    ] {
        let mut p = Procedure::paper();
        p.points[0].label = label.into();
        p.validate().unwrap();
        let text = p.to_toml();
        let back = Procedure::parse(&text).unwrap_or_else(|e| panic!("{label:?}: {e}\n{text}"));
        assert_eq!(back, p);
    }
}
