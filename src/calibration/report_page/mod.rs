//! The calibration report as one page a person keeps with the unit: HTML with the
//! plots inline as SVG (opens alone, no external reference), or Markdown with the
//! plots as SVG files beside it.
//!
//! Content: provenance of the record, both models of both triads with 1σ, the fit
//! diagnostics, the repeat spread, the residuals per rate (plots and tables), the
//! cubic scale-factor test, the points left out, and Table 3 when a verification is
//! given. [`Section`]s are built once and written by [`html`] or [`markdown`].

mod content;
mod svg;

use crate::atomic_file::write_atomic;
use crate::estimate::Calibration;
use crate::verify::Verification;
use std::path::{Path, PathBuf};
use std::time::SystemTime;
use thiserror::Error;

pub use content::{Block, Section};

/// Errors of writing a page.
#[derive(Debug, Error)]
pub enum PageError {
    /// The path's extension is neither `.html`/`.htm` nor `.md`.
    #[error("{path}: the report page must end in .html, .htm or .md")]
    Format {
        /// The path given.
        path: PathBuf,
    },
    /// A plot could not be drawn.
    #[error("cannot draw the {what} plot: {message}")]
    Plot {
        /// Which plot.
        what: String,
        /// The backend's message.
        message: String,
    },
    /// A file could not be written.
    #[error("cannot write {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
}

/// Where the calibration came from.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Provenance {
    /// The record's file name.
    pub record_name: String,
    /// The record's path as given.
    pub record_path: String,
    /// Rows read from the record.
    pub rows: u64,
    /// The record's modification time, UTC (`YYYY-MM-DD hh:mm:ss`), if known.
    pub record_modified_utc: Option<String>,
    /// When the page was made, UTC.
    pub created_utc: String,
    /// The coefficient file written with it.
    pub coefficients_path: Option<String>,
    /// A note shown under the provenance (e.g. which plateau of a thermal record).
    pub note: Option<String>,
}

/// What a page shows.
#[derive(Debug, Clone, Copy)]
pub struct PageInput<'a> {
    /// The calibration.
    pub calibration: &'a Calibration,
    /// Its provenance.
    pub provenance: &'a Provenance,
    /// Table 3 of a verification of the calibration, if one was run.
    pub verification: Option<&'a Verification>,
}

/// The page's format, from the path's extension.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PageFormat {
    /// `.html`, `.htm`: plots inline.
    Html,
    /// `.md`: plots as SVG files beside the page.
    Markdown,
}

impl PageFormat {
    /// The format a path asks for.
    pub fn of(path: &Path) -> Result<Self, PageError> {
        let ext = path
            .extension()
            .map(|e| e.to_string_lossy().to_ascii_lowercase());
        match ext.as_deref() {
            Some("html") | Some("htm") => Ok(Self::Html),
            Some("md") => Ok(Self::Markdown),
            _ => Err(PageError::Format {
                path: path.to_path_buf(),
            }),
        }
    }
}

/// `YYYY-MM-DD hh:mm:ss` (UTC) of a system time.
pub fn utc_text(t: SystemTime) -> String {
    let secs = match t.duration_since(SystemTime::UNIX_EPOCH) {
        Ok(d) => d.as_secs() as i64,
        Err(e) => -(e.duration().as_secs() as i64),
    };
    let (days, rem) = (secs.div_euclid(86_400), secs.rem_euclid(86_400));
    // Civil date from days since 1970-01-01 (proleptic Gregorian).
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!(
        "{y:04}-{m:02}-{d:02} {:02}:{:02}:{:02}",
        rem / 3600,
        rem / 60 % 60,
        rem % 60
    )
}

/// The page as self-contained HTML.
pub fn html(input: &PageInput<'_>) -> Result<String, PageError> {
    let sections = content::sections(input)?;
    Ok(content::to_html(input, &sections))
}

/// The page as Markdown; plots are returned as (file name, SVG) to write beside it,
/// named `<stem>-<plot>.svg`.
pub fn markdown(
    input: &PageInput<'_>,
    stem: &str,
) -> Result<(String, Vec<(String, String)>), PageError> {
    let sections = content::sections(input)?;
    Ok(content::to_markdown(input, &sections, stem))
}

/// Write the page to `path` (`.html`/`.htm` or `.md`), each file atomically. Returns
/// the files written (the page first).
pub fn write_page(path: &Path, input: &PageInput<'_>) -> Result<Vec<PathBuf>, PageError> {
    let io = |p: &Path| {
        let p = p.to_path_buf();
        move |source| PageError::Io { path: p, source }
    };
    match PageFormat::of(path)? {
        PageFormat::Html => {
            let text = html(input)?;
            write_atomic(path, text.as_bytes()).map_err(io(path))?;
            Ok(vec![path.to_path_buf()])
        }
        PageFormat::Markdown => {
            let stem = path
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_else(|| "report".into());
            let (text, plots) = markdown(input, &stem)?;
            let mut written = vec![path.to_path_buf()];
            for (name, svg) in plots {
                let p = path.with_file_name(name);
                write_atomic(&p, svg.as_bytes()).map_err(io(&p))?;
                written.push(p);
            }
            write_atomic(path, text.as_bytes()).map_err(io(path))?;
            Ok(written)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Duration;

    #[test]
    fn utc_dates_are_civil() {
        let at = |s: u64| utc_text(SystemTime::UNIX_EPOCH + Duration::from_secs(s));
        assert_eq!(at(0), "1970-01-01 00:00:00");
        // 2000-02-29 12:34:56 and 2026-12-19 21:40:00 UTC.
        assert_eq!(at(951_827_696), "2000-02-29 12:34:56");
        assert_eq!(at(1_797_716_400), "2026-12-19 21:40:00");
    }

    #[test]
    fn the_extension_chooses_the_format() {
        assert_eq!(
            PageFormat::of(Path::new("a/cal.HTML")).unwrap(),
            PageFormat::Html
        );
        assert_eq!(
            PageFormat::of(Path::new("cal.md")).unwrap(),
            PageFormat::Markdown
        );
        assert!(PageFormat::of(Path::new("cal.pdf")).is_err());
        assert!(PageFormat::of(Path::new("cal")).is_err());
    }
}
