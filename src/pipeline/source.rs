//! What the publisher streams: a table of raw samples (structure of arrays, sensor
//! units), generated before streaming starts so that the hot loop only copies.
//!
//! - [`SampleTable::simulated`]: the default MIMU ([`ImuTruth::default_unit`]) on the
//!   spinning-projectile trajectory, with the unit's noise, quantization and
//!   saturation, from a seed: the same seed gives the same stream, bit for bit.
//! - [`SampleTable::from_record`]: the raw columns `gx..az` of a turntable record
//!   (contracts.md §1), for replay, read with [`crate::record::RecordReader`] (every
//!   refusal of the contract, with its line and column).
//! - [`SampleTable::parse_record`]: the same columns read leniently — NaN and ±inf
//!   pass through — so that a replay can inject the faults the compensator must flag
//!   (`mimu publish --replay FILE --allow-non-finite`).

use crate::simulate::trajectory::ProjectileTrajectory;
use crate::simulate::ImuTruth;
use rand::SeedableRng;
use std::path::Path;
use thiserror::Error;

/// Raw samples in structure-of-arrays form, sensor units.
#[derive(Debug, Clone, PartialEq)]
pub struct SampleTable {
    /// Raw gyro x, y, z.
    pub gyro: [Vec<f32>; 3],
    /// Raw accel x, y, z.
    pub accel: [Vec<f32>; 3],
}

/// Errors reading a record for replay.
#[derive(Debug, Error)]
pub enum SourceError {
    /// The file could not be read.
    #[error("cannot read {path}")]
    Io {
        /// The file.
        path: String,
        /// The OS error.
        source: std::io::Error,
    },
    /// The first non-comment line is not the contract's header.
    #[error("line {line}: expected the header `{expected}`")]
    Header {
        /// 1-based line.
        line: usize,
        /// The header of contracts.md §1.
        expected: &'static str,
    },
    /// A row with the wrong number of fields.
    #[error("line {line}: expected 14 fields, found {found}")]
    Fields {
        /// 1-based line.
        line: usize,
        /// Fields found.
        found: usize,
    },
    /// A raw value that is not a number.
    #[error("line {line}, column {column}: `{text}` is not a number")]
    Number {
        /// 1-based line.
        line: usize,
        /// 1-based column.
        column: usize,
        /// The field.
        text: String,
    },
    /// The record has no samples.
    #[error("the record holds no samples")]
    Empty,
    /// The record breaks contracts.md §1 (as `mimu calibrate` reads it).
    #[error("{path}")]
    Record {
        /// The file.
        path: String,
        /// The reader's error, with line and column.
        source: crate::record::RecordError,
    },
}

/// The header line of a turntable record (contracts.md §1).
pub const RECORD_HEADER: &str =
    "point,kind,ref_wx,ref_wy,ref_wz,ref_fx,ref_fy,ref_fz,gx,gy,gz,ax,ay,az";

impl SampleTable {
    /// Number of samples.
    pub fn len(&self) -> usize {
        self.gyro[0].len()
    }

    /// Whether the table is empty.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// `len` samples of the default unit on the default trajectory, sampled at
    /// `rate_hz` (the trajectory's time base; 10 kHz when 0 is given), from `seed`.
    pub fn simulated(len: usize, rate_hz: f64, seed: u64) -> Self {
        let truth = ImuTruth::default_unit();
        let trajectory = ProjectileTrajectory::default();
        let dt = 1.0 / if rate_hz > 0.0 { rate_hz } else { 10_000.0 };
        let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
        let mut table = Self {
            gyro: std::array::from_fn(|_| Vec::with_capacity(len)),
            accel: std::array::from_fn(|_| Vec::with_capacity(len)),
        };
        for i in 0..len {
            let (rate, force) = trajectory.at(i as f64 * dt);
            let g = truth.gyro.measure(&rate, &mut rng);
            let a = truth.accel.measure(&force, &mut rng);
            for k in 0..3 {
                table.gyro[k].push(g[k] as f32);
                table.accel[k].push(a[k] as f32);
            }
        }
        table
    }

    /// The raw columns of a turntable record, in file order, read as the contract
    /// says (non-finite values are refused).
    pub fn from_record(path: &Path) -> Result<Self, SourceError> {
        let file = std::fs::File::open(path).map_err(|source| SourceError::Io {
            path: path.display().to_string(),
            source,
        })?;
        let mut reader =
            crate::record::RecordReader::new(std::io::BufReader::with_capacity(1 << 18, file));
        let mut table = Self {
            gyro: Default::default(),
            accel: Default::default(),
        };
        loop {
            let row = reader.next_row().map_err(|source| SourceError::Record {
                path: path.display().to_string(),
                source,
            })?;
            let Some(row) = row else {
                break;
            };
            for k in 0..3 {
                table.gyro[k].push(row.gyro_raw[k] as f32);
                table.accel[k].push(row.accel_raw[k] as f32);
            }
        }
        if table.is_empty() {
            return Err(SourceError::Empty);
        }
        Ok(table)
    }

    /// The raw columns of a record file read leniently ([`SampleTable::parse_record`]).
    pub fn from_record_lenient(path: &Path) -> Result<Self, SourceError> {
        let text = std::fs::read_to_string(path).map_err(|source| SourceError::Io {
            path: path.display().to_string(),
            source,
        })?;
        Self::parse_record(&text)
    }

    /// The raw columns of a record's text, leniently: header and field count are
    /// checked, numbers must parse, but NaN and ±inf are kept (fault injection).
    pub fn parse_record(text: &str) -> Result<Self, SourceError> {
        let mut table = Self {
            gyro: Default::default(),
            accel: Default::default(),
        };
        let mut header_seen = false;
        for (i, line) in text.lines().enumerate() {
            let line_no = i + 1;
            let line = line.trim_end_matches('\r');
            if line.starts_with('#') || line.trim().is_empty() {
                continue;
            }
            if !header_seen {
                if line.trim() != RECORD_HEADER {
                    return Err(SourceError::Header {
                        line: line_no,
                        expected: RECORD_HEADER,
                    });
                }
                header_seen = true;
                continue;
            }
            let fields: Vec<&str> = line.split(',').collect();
            if fields.len() != 14 {
                return Err(SourceError::Fields {
                    line: line_no,
                    found: fields.len(),
                });
            }
            for (k, field) in fields[8..].iter().enumerate() {
                let v: f64 = field.trim().parse().map_err(|_| SourceError::Number {
                    line: line_no,
                    column: 9 + k,
                    text: field.to_string(),
                })?;
                // Replay passes non-finite values on: the compensator flags them.
                let v = v as f32;
                if k < 3 {
                    table.gyro[k].push(v);
                } else {
                    table.accel[k - 3].push(v);
                }
            }
        }
        if !header_seen {
            return Err(SourceError::Header {
                line: text.lines().count() + 1,
                expected: RECORD_HEADER,
            });
        }
        if table.is_empty() {
            return Err(SourceError::Empty);
        }
        Ok(table)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn simulated_tables_repeat_with_the_seed() {
        let a = SampleTable::simulated(500, 10_000.0, 7);
        let b = SampleTable::simulated(500, 10_000.0, 7);
        let c = SampleTable::simulated(500, 10_000.0, 8);
        assert_eq!(a, b);
        assert_ne!(a, c);
        assert_eq!(a.len(), 500);
    }

    #[test]
    fn record_rows_become_samples_and_bad_rows_name_their_line() {
        let text = format!(
            "# comment\n{RECORD_HEADER}\np1,static,0,0,0,0,0,1,0.5,-0.4,0.6,0.02,-0.01,1.01\n\
             # another\np1,static,0,0,0,0,0,1,0.6,-0.5,0.7,0.03,-0.02,1.02\n"
        );
        let t = SampleTable::parse_record(&text).unwrap();
        assert_eq!(t.len(), 2);
        assert_eq!(t.gyro[2], vec![0.6, 0.7]);
        assert_eq!(t.accel[2], vec![1.01, 1.02]);
        let bad = format!("{RECORD_HEADER}\np1,static,0,0,0,0,0,1,0.5,x,0.6,0.02,-0.01,1.01\n");
        match SampleTable::parse_record(&bad) {
            Err(SourceError::Number { line, column, .. }) => assert_eq!((line, column), (2, 10)),
            other => panic!("{other:?}"),
        }
        assert!(matches!(
            SampleTable::parse_record("a,b\n"),
            Err(SourceError::Header { line: 1, .. })
        ));
    }
}
