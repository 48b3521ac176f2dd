//! The turntable record reader (docs/formats.md §1): never panics; every refusal names
//! a line (or says the file is empty); a record it accepts, written back by
//! `RecordWriter`, reads back to the same rows.
#![no_main]

#[path = "common.rs"]
mod common;

use libfuzzer_sys::fuzz_target;
use mimu::record::{RecordError, RecordReader, RecordWriter, Row};

/// A row with its label owned, so that rows outlive the reader's line buffer.
struct Owned {
    point: String,
    row: Row<'static>,
}

fn read_all(data: &[u8]) -> Result<Vec<Owned>, RecordError> {
    let mut r = RecordReader::new(data);
    let mut rows = Vec::new();
    while let Some(row) = r.next_row()? {
        rows.push(Owned {
            point: row.point.to_string(),
            row: Row { point: "", ..row },
        });
    }
    Ok(rows)
}

fuzz_target!(|data: &[u8]| {
    let rows = match read_all(data) {
        Ok(rows) => rows,
        Err(e) => {
            common::assert_names_line(e.line(), &e.to_string());
            return;
        }
    };
    let mut w = RecordWriter::new(Vec::new(), &[]).expect("writing to memory");
    for o in &rows {
        w.write_row(&Row {
            point: &o.point,
            ..o.row
        })
        .expect("an accepted row can be written");
    }
    let text = w.into_inner();
    let back = read_all(&text).unwrap_or_else(|e| {
        panic!(
            "the written record is refused: {e}\n{}",
            String::from_utf8_lossy(&text)
        )
    });
    assert_eq!(back.len(), rows.len());
    for (a, b) in rows.iter().zip(&back) {
        assert_eq!(a.point, b.point);
        assert_eq!(Row { line: 0, ..a.row }, Row { line: 0, ..b.row });
    }
});
