//! Calibrate a turntable record (`mimu calibrate RECORD`): its rows reduced to point
//! means, both models estimated (over temperature when the record's points form two
//! or more temperature plateaus), the coefficient file written and, if asked, the
//! report as a page with a verification record's Table 3.

use super::error::{open, Result, StepContext};
use crate::coeffs::Coefficients;
use crate::estimate::{calibrate_any, Accumulator, AnyCalibration, EstimateOptions};
use crate::estimate::{PointMean, ThermalOptions};
use crate::record::RecordReader;
use crate::verify::{verify_record_with, NominalScale, Verification};
use std::fmt::Arguments;
use std::io::Write;
use std::path::{Path, PathBuf};

/// What `mimu calibrate RECORD` was asked.
#[derive(Clone, Debug)]
pub struct CalibrateConfig {
    /// The turntable record (CSV, docs/formats.md §1).
    pub record: PathBuf,
    /// The coefficient file to write (TOML, docs/formats.md §2).
    pub output: PathBuf,
    /// The estimator's options.
    pub estimate: EstimateOptions,
    /// The options of a calibration over temperature.
    pub thermal: ThermalOptions,
    /// Also write the report as a page (`.html` or `.md`).
    pub report_page: Option<PathBuf>,
    /// With the page: a verification record whose Table 3 goes on it.
    pub verification_record: Option<PathBuf>,
}

/// What a calibration estimated and wrote.
#[derive(Clone, Debug)]
pub struct Calibrated {
    /// The calibration (at one temperature or over temperature).
    pub calibration: AnyCalibration,
    /// The coefficients written.
    pub coefficients: Coefficients,
    /// Rows of the record used.
    pub rows: u64,
    /// Files written: the coefficients, then the page's.
    pub written: Vec<PathBuf>,
}

/// Calibrate the record of `config`; the report goes to `out`, one line per stage of
/// the work to `stage` (the command line shows them on a terminal).
pub fn run(
    config: &CalibrateConfig,
    out: &mut dyn Write,
    stage: &dyn Fn(Arguments<'_>),
) -> Result<Calibrated> {
    let (record, output) = (&config.record, &config.output);
    tracing::debug!(record = %record.display(), options = ?config.estimate, "calibrating");
    let reader = open(record)?;
    stage(format_args!("reading {}", record.display()));
    let points = read_points(reader, stage).input(record.display())?;
    let calibration =
        calibrate_any(&points, &config.estimate, &config.thermal).input(record.display())?;
    stage(format_args!("estimated both models"));
    write!(out, "{}", calibration.report())?;
    let coefficients = calibration.coefficients();
    coefficients.write(output).writing(output)?;
    stage(format_args!("wrote {}", output.display()));
    writeln!(out, "\nwrote {}", output.display())?;
    let rows = points.iter().map(|p| p.samples).sum();
    let mut written = vec![output.clone()];
    if let Some(page) = &config.report_page {
        let verification = match &config.verification_record {
            Some(v) => Some(verify_against(v, &coefficients, &config.estimate)?),
            None => None,
        };
        let page_files =
            write_report_page(page, config, rows, &calibration, verification.as_ref())?;
        for p in &page_files {
            writeln!(out, "wrote {}", p.display())?;
        }
        written.extend(page_files);
    }
    Ok(Calibrated {
        calibration,
        coefficients,
        rows,
        written,
    })
}

/// Table 3 of the new coefficients on a verification record (full scales as for the
/// calibration, the default nominal scale).
fn verify_against(
    record: &Path,
    coefficients: &Coefficients,
    estimate: &EstimateOptions,
) -> Result<Verification> {
    verify_record_with(
        open(record)?,
        coefficients,
        estimate,
        &NominalScale::default(),
    )
    .input(record.display())
}

/// The page of a single-temperature calibration, or of the reference plateau of one
/// over temperature.
fn write_report_page(
    page: &Path,
    config: &CalibrateConfig,
    rows: u64,
    cal: &AnyCalibration,
    verification: Option<&Verification>,
) -> Result<Vec<PathBuf>> {
    use crate::report_page::{utc_text, write_page, PageInput, Provenance};
    let (single, note) = match cal {
        AnyCalibration::Single(c) => (c.as_ref(), None),
        AnyCalibration::Thermal(t) => (
            t.reference_calibration(),
            Some(format!(
                "Calibration over temperature: this page shows the reference plateau ({:.1} °C) calibrated alone; the temperature terms are in the coefficient file and the text report.",
                t.t_ref_c
            )),
        ),
    };
    let record = &config.record;
    let provenance = Provenance {
        record_name: record.file_name().map_or_else(
            || record.display().to_string(),
            |n| n.to_string_lossy().into_owned(),
        ),
        record_path: record.display().to_string(),
        rows,
        record_modified_utc: std::fs::metadata(record)
            .and_then(|m| m.modified())
            .ok()
            .map(utc_text),
        created_utc: utc_text(std::time::SystemTime::now()),
        coefficients_path: Some(config.output.display().to_string()),
        note,
    };
    let input = PageInput {
        calibration: single,
        provenance: &provenance,
        verification,
    };
    write_page(page, &input).input(format_args!("--report-page {}", page.display()))
}

/// The rows of a record reduced to the means of its points, with a stage line per
/// million rows (a large record takes seconds to read).
fn read_points<R: std::io::BufRead>(
    reader: R,
    stage: &dyn Fn(Arguments<'_>),
) -> std::result::Result<Vec<PointMean>, crate::record::RecordError> {
    const ROWS_PER_LINE: u64 = 1_000_000;
    let mut rows = RecordReader::new(reader);
    let mut acc = Accumulator::new();
    while let Some(row) = rows.next_row()? {
        acc.add(&row)?;
        if rows.rows().is_multiple_of(ROWS_PER_LINE) {
            stage(format_args!("read {} rows", rows.rows()));
        }
    }
    let points = acc.finish();
    stage(format_args!(
        "read {} rows: {} points",
        rows.rows(),
        points.len()
    ));
    Ok(points)
}
