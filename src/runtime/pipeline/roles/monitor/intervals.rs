//! The monitor's histograms: one set for the current interval (rotated into the
//! interval log once per interval) and one for the whole run.

use super::MonitorConfig;
use crate::pipeline::clock;
use crate::pipeline::histograms::{HistLogError, HistSet, IntervalLogger, Percentiles, TAGS};
use crate::pipeline::summary::MonitorSummary;
use std::time::Duration;

pub(crate) struct Intervals {
    logger: Option<IntervalLogger>,
    interval: HistSet,
    total: HistSet,
    origin_ns: u64,
    start_ns: u64,
    length_ns: u64,
}

impl Intervals {
    /// Empty histograms; the interval log started if `cfg.hlog` asks for one.
    pub fn start(cfg: &MonitorConfig) -> Result<Self, HistLogError> {
        let logger = match &cfg.hlog {
            Some(path) => Some(IntervalLogger::start(
                path,
                &format!("mimu monitor, instance {}", cfg.instance),
            )?),
            None => None,
        };
        let now = clock::now_ns();
        Ok(Self {
            logger,
            interval: HistSet::new(),
            total: HistSet::new(),
            origin_ns: now,
            start_ns: now,
            length_ns: cfg.interval.as_nanos().max(1) as u64,
        })
    }

    /// Record `value` `n` times in histogram `which` of both sets.
    #[inline]
    pub fn record(&mut self, which: usize, value: u64, n: u64) {
        self.interval.record(which, value, n);
        self.total.record(which, value, n);
    }

    /// Hand the current interval to the log (or drop it) once it is one interval long.
    pub fn rotate_if_due(&mut self, now: u64) {
        if now.saturating_sub(self.start_ns) < self.length_ns {
            return;
        }
        match self.logger.as_mut() {
            Some(l) => {
                let start = Duration::from_nanos(self.start_ns - self.origin_ns);
                let length = Duration::from_nanos(now - self.start_ns);
                if l.rotate(&mut self.interval, start, length) {
                    self.start_ns = now;
                }
            }
            None => {
                self.interval.reset();
                self.start_ns = now;
            }
        }
    }

    /// The whole run's percentiles into `s`, and the last interval into the log.
    pub fn finish(self, mut s: MonitorSummary) -> Result<MonitorSummary, HistLogError> {
        for (h, tag) in self.total.h.iter().zip(TAGS) {
            s.histograms.insert(tag.to_string(), Percentiles::of(h));
        }
        if let Some(l) = self.logger {
            let now = clock::now_ns();
            l.finish(
                self.interval,
                Duration::from_nanos(self.start_ns - self.origin_ns),
                Duration::from_nanos(now - self.start_ns),
            )?;
        }
        Ok(s)
    }
}
