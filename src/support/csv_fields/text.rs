//! The file-level errors a CSV reader with a header meets before its fields: a read
//! error, an empty file, no header line, a wrong header, a NUL byte. Each names the
//! file it expected ([`Expected`]), so a record's and a raw log's say which header
//! was wanted.

use std::fmt;
use std::io;
use thiserror::Error;

/// The file a reader expects, as its errors name it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Expected {
    /// The file in a sentence: `a record`, `a raw log`.
    pub name: &'static str,
    /// Its header line.
    pub header: &'static str,
    /// Optional columns written after the header (`[,temp_c]`), or empty.
    pub optional: &'static str,
    /// Another header it also reads, as a sentence names it
    /// (`` or the EuRoC IMU header `#timestamp [ns],…` ``), or empty.
    pub or: &'static str,
}

impl fmt::Display for Expected {
    /// The header as an error names it: `` `point,kind,…` `` with its options.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "`{}{}`{}", self.header, self.optional, self.or)
    }
}

/// An error of a CSV file as a text file: every variant names its line (0 for an
/// empty file) and the file it expected.
#[derive(Debug, Error)]
pub enum TextError {
    /// Reading failed.
    #[error("line {line}: read error")]
    Io {
        /// Line being read (0: opening the file).
        line: u64,
        /// The OS error.
        #[source]
        source: io::Error,
    },
    /// The file has no bytes at all.
    #[error("the file is empty: {} starts with the header {file}", file.name)]
    Empty {
        /// The file expected.
        file: &'static Expected,
    },
    /// The file ends before a header (it holds only comments and blank lines).
    #[error("line {line}: the file ends without a header line (only comments and blank lines; expected {file})")]
    MissingHeader {
        /// Last line read.
        line: u64,
        /// The file expected.
        file: &'static Expected,
    },
    /// The header is not the one expected.
    #[error("line {line}, column {column}: wrong header: expected `{column_name}`, found `{found}` ({}'s header is {file})", file.name)]
    Header {
        /// Header's line.
        line: u64,
        /// First column that differs, 1-based.
        column: usize,
        /// What the column should be called (`<end of line>` past the last column).
        column_name: &'static str,
        /// What it is called (`<end of line>` if the header is too short).
        found: String,
        /// The file expected.
        file: &'static Expected,
    },
    /// A line holds a NUL byte: the file is not text (binary, or UTF-16).
    #[error("line {line}, column {column}: a NUL byte ({} is UTF-8 text; is the file binary or UTF-16?)", file.name)]
    Nul {
        /// The line.
        line: u64,
        /// 1-based column (comma-separated field) of the first NUL byte.
        column: usize,
        /// The file expected.
        file: &'static Expected,
    },
}

impl TextError {
    /// The line at fault (0 for an empty file).
    pub fn line(&self) -> u64 {
        match self {
            TextError::Empty { .. } => 0,
            TextError::Io { line, .. }
            | TextError::MissingHeader { line, .. }
            | TextError::Header { line, .. }
            | TextError::Nul { line, .. } => *line,
        }
    }

    /// The 1-based column at fault, if the error is about one column.
    pub fn column(&self) -> Option<usize> {
        match self {
            TextError::Nul { column, .. } | TextError::Header { column, .. } => Some(*column),
            _ => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const RAW: Expected = Expected {
        name: "a raw log",
        header: "t_ns,gx",
        optional: "[,temp_c]",
        or: " or the EuRoC IMU header",
    };

    #[test]
    fn each_error_names_its_line_and_the_file_expected() {
        let e = TextError::MissingHeader {
            line: 3,
            file: &RAW,
        };
        assert_eq!(
            e.to_string(),
            "line 3: the file ends without a header line (only comments and blank lines; \
             expected `t_ns,gx[,temp_c]` or the EuRoC IMU header)"
        );
        let empty = TextError::Empty { file: &RAW };
        assert_eq!(
            empty.to_string(),
            "the file is empty: a raw log starts with the header `t_ns,gx[,temp_c]` or the \
             EuRoC IMU header"
        );
        assert_eq!((empty.line(), empty.column()), (0, None));
        let nul = TextError::Nul {
            line: 2,
            column: 4,
            file: &RAW,
        };
        assert_eq!((nul.line(), nul.column()), (2, Some(4)));
        assert!(
            nul.to_string().contains("(a raw log is UTF-8 text;"),
            "{nul}"
        );
    }
}
