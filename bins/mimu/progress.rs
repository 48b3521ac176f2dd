//! One line per stage of long offline work (a full `mimu bench`, calibrating a large
//! record), on stderr and only when stderr is a terminal: piped or captured output
//! stays exactly the results.

use std::io::IsTerminal;
use std::time::Instant;

/// Where stage lines go.
pub struct Progress {
    enabled: bool,
    start: Instant,
}

impl Progress {
    /// Lines on stderr if it is a terminal; none otherwise.
    pub fn on_terminal() -> Self {
        Self {
            enabled: std::io::stderr().is_terminal(),
            start: Instant::now(),
        }
    }

    /// Say what just finished or starts, with the time since the work began.
    pub fn stage(&self, what: impl std::fmt::Display) {
        if self.enabled {
            eprintln!("[{:>7.1} s] {what}", self.start.elapsed().as_secs_f64());
        }
    }
}
