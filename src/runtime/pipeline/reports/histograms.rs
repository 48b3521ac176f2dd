//! The monitor's histograms: one per measured quantity, recorded on the hot path
//! without allocation, written once a second by a helper thread as an HdrHistogram
//! interval log (the standard `.hlog` text format: HdrHistogram's Java, C and Python
//! tools read it), and read back by the orchestrator.

use crossbeam_channel::{bounded, Receiver, Sender};
use hdrhistogram::serialization::interval_log::{
    IntervalLogIterator, IntervalLogWriterBuilder, LogEntry, Tag,
};
use hdrhistogram::serialization::{Deserializer, V2DeflateSerializer};
use hdrhistogram::Histogram;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Duration;
use thiserror::Error;

/// What each histogram measures, by index; the names are the tags in the log.
pub const TAGS: [&str; 5] = [
    "e2e_ns",
    "publish_to_compensator_ns",
    "compensator_ns",
    "compensator_to_monitor_ns",
    "kernel_ps_per_sample",
];
/// Raw publish → monitor receipt of the corrected sample, ns (one count per sample).
pub const E2E: usize = 0;
/// Raw publish → compensator receipt, ns (per sample).
pub const TO_COMPENSATOR: usize = 1;
/// Compensator receipt → corrected send, ns (per sample).
pub const IN_COMPENSATOR: usize = 2;
/// Corrected send → monitor receipt, ns (per sample).
pub const TO_MONITOR: usize = 3;
/// Kernel compute time per sample, picoseconds (one count per batch; ps because a
/// batch-1024 kernel takes well under 1 ns per sample).
pub const KERNEL_PS: usize = 4;

/// Largest value a histogram holds: 60 s in ns (larger values are clamped).
pub const MAX_VALUE: u64 = 60_000_000_000;

/// One histogram per tag.
#[derive(Debug, Clone)]
pub(crate) struct HistSet {
    /// Indexed by [`E2E`], [`TO_COMPENSATOR`], … .
    pub h: [Histogram<u64>; 5],
}

impl Default for HistSet {
    fn default() -> Self {
        Self::new()
    }
}

impl HistSet {
    /// Empty histograms, 1 ..= 60 s at 3 significant digits.
    pub fn new() -> Self {
        Self {
            h: std::array::from_fn(|_| {
                Histogram::new_with_bounds(1, MAX_VALUE, 3).expect("constant bounds are valid")
            }),
        }
    }

    /// Record `value` `n` times in histogram `which` (clamped into range; no allocation).
    #[inline]
    pub fn record(&mut self, which: usize, value: u64, n: u64) {
        self.h[which].saturating_record_n(value.clamp(1, MAX_VALUE), n);
    }

    /// Empty every histogram.
    pub fn reset(&mut self) {
        self.h.iter_mut().for_each(Histogram::reset);
    }

    /// Whether nothing was recorded.
    #[cfg(test)]
    pub fn is_empty(&self) -> bool {
        self.h.iter().all(|h| h.is_empty())
    }
}

/// Percentiles of one histogram, in its unit.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Percentiles {
    /// Values recorded.
    pub count: u64,
    /// Smallest.
    pub min: u64,
    /// Median.
    pub p50: u64,
    /// 90th percentile.
    pub p90: u64,
    /// 99th.
    pub p99: u64,
    /// 99.9th.
    pub p999: u64,
    /// Largest.
    pub max: u64,
    /// Mean.
    pub mean: f64,
}

impl Percentiles {
    /// The percentiles of `h` (all zero when it is empty).
    pub fn of(h: &Histogram<u64>) -> Self {
        if h.is_empty() {
            return Self::default();
        }
        Self {
            count: h.len(),
            min: h.min(),
            p50: h.value_at_quantile(0.5),
            p90: h.value_at_quantile(0.9),
            p99: h.value_at_quantile(0.99),
            p999: h.value_at_quantile(0.999),
            max: h.max(),
            mean: h.mean(),
        }
    }
}

/// The tail distribution of `h`: (value, fraction of the recorded values above it),
/// from the smallest value down to a fraction of `min_tail` (e.g. 10⁻⁴: p99.99),
/// HdrHistogram's percentile iteration (five steps per halving of the distance to
/// 100 %). Empty for an empty histogram; the fraction is never 0 (the last value
/// has none above it and is left out), so the points suit a log axis.
pub fn tail_points(h: &Histogram<u64>, min_tail: f64) -> Vec<(u64, f64)> {
    if h.is_empty() {
        return Vec::new();
    }
    let mut out: Vec<(u64, f64)> = Vec::new();
    for v in h.iter_quantiles(5) {
        let above = 1.0 - v.quantile_iterated_to();
        if above < min_tail || above <= 0.0 {
            break;
        }
        out.push((v.value_iterated_to(), above));
    }
    out
}

/// Errors writing or reading an interval log.
#[derive(Debug, Error)]
pub enum HistLogError {
    /// File I/O.
    #[error("{path}")]
    Io {
        /// The log.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// A histogram could not be encoded.
    #[error("{path}: cannot encode a histogram: {detail}")]
    Encode {
        /// The log.
        path: PathBuf,
        /// What failed.
        detail: String,
    },
    /// The log does not parse.
    #[error("{path}: not a valid interval log: {detail}")]
    Parse {
        /// The log.
        path: PathBuf,
        /// What failed.
        detail: String,
    },
    /// The writer thread panicked.
    #[error("the interval-log writer thread died")]
    WriterDied,
}

struct Interval {
    set: HistSet,
    start: Duration,
    length: Duration,
}

/// Nice value of the interval-log writer thread.
pub const WRITER_NICE: i32 = 10;

/// Writes interval histograms from a helper thread, so that serialising and file I/O
/// stay off the hot path. Histogram sets circulate between the two threads: the hot
/// path swaps its filled set for an empty one only if one is ready, never allocating.
pub(crate) struct IntervalLogger {
    to_writer: Option<Sender<Interval>>,
    spares: Receiver<HistSet>,
    handle: Option<std::thread::JoinHandle<Result<(), HistLogError>>>,
}

impl IntervalLogger {
    /// Start a log at `path` with a comment line (the thread inherits the caller's
    /// CPU affinity).
    pub fn start(path: &Path, comment: &str) -> Result<Self, HistLogError> {
        let io = |source| HistLogError::Io {
            path: path.to_path_buf(),
            source,
        };
        let file = std::fs::File::create(path).map_err(io)?;
        let (to_writer, from_hot) = bounded::<Interval>(4);
        let (to_hot, spares) = bounded::<HistSet>(4);
        for _ in 0..2 {
            let _ = to_hot.send(HistSet::new());
        }
        let path_buf = path.to_path_buf();
        let comment = comment.to_string();
        let handle = std::thread::Builder::new()
            .name("hlog-writer".into())
            .spawn(move || write_loop(file, path_buf, comment, from_hot, to_hot))
            .map_err(io)?;
        Ok(Self {
            to_writer: Some(to_writer),
            spares,
            handle: Some(handle),
        })
    }

    /// Hand the filled `current` (covering `start .. start + length` since the log's
    /// start) to the writer, leaving an empty set in its place. If no empty set is
    /// ready, `current` keeps accumulating and this returns false.
    pub fn rotate(&mut self, current: &mut HistSet, start: Duration, length: Duration) -> bool {
        let Ok(mut spare) = self.spares.try_recv() else {
            return false;
        };
        std::mem::swap(current, &mut spare);
        let Some(tx) = self.to_writer.as_ref() else {
            return false;
        };
        let interval = Interval {
            set: spare,
            start,
            length,
        };
        if let Err(e) = tx.try_send(interval) {
            // The writer is behind or gone: put the data back, nothing is lost.
            *current = e.into_inner().set;
            return false;
        }
        true
    }

    /// Write the last interval, close the log and wait for the writer.
    pub fn finish(
        mut self,
        last: HistSet,
        start: Duration,
        length: Duration,
    ) -> Result<(), HistLogError> {
        if let Some(tx) = self.to_writer.take() {
            let _ = tx.send(Interval {
                set: last,
                start,
                length,
            });
        }
        match self.handle.take().map(|h| h.join()) {
            Some(Ok(r)) => r,
            Some(Err(_)) => Err(HistLogError::WriterDied),
            None => Ok(()),
        }
    }
}

fn write_loop(
    file: std::fs::File,
    path: PathBuf,
    comment: String,
    from_hot: Receiver<Interval>,
    to_hot: Sender<HistSet>,
) -> Result<(), HistLogError> {
    let io = |source| HistLogError::Io {
        path: path.clone(),
        source,
    };
    // Serialising and compressing an interval takes milliseconds; at the default
    // weight this thread would take a third of the core from the polling monitor
    // meanwhile (and at 10^8 samples/s its queue overflows). At nice 10 it gets ~10 %
    // of what the monitor leaves, still far more than it needs per interval.
    crate::pipeline::clock::set_thread_nice(WRITER_NICE);
    // Written out line by line (one histogram a line), so that the log can be read
    // while the run goes on (`tail -f`, a test waiting for the first interval):
    // a dozen writes a second, off the hot path.
    let mut out = std::io::LineWriter::new(file);
    let mut serializer = V2DeflateSerializer::new();
    let now = std::time::SystemTime::now();
    {
        let mut log = IntervalLogWriterBuilder::new()
            .add_comment(&comment)
            .add_comment(&format!("tags: {}", TAGS.join(", ")))
            .with_start_time(now)
            .with_base_time(now)
            .begin_log_with(&mut out, &mut serializer)
            .map_err(io)?;
        while let Ok(mut interval) = from_hot.recv() {
            for (h, tag) in interval.set.h.iter().zip(TAGS) {
                if h.is_empty() {
                    continue;
                }
                log.write_histogram(h, interval.start, interval.length, Tag::new(tag))
                    .map_err(|e| HistLogError::Encode {
                        path: path.clone(),
                        detail: format!("{e:?}"),
                    })?;
            }
            interval.set.reset();
            let _ = to_hot.try_send(interval.set);
        }
    }
    out.flush().map_err(io)?;
    Ok(())
}

/// Read an interval log back: the sum of its intervals per tag.
pub(crate) fn read_interval_log(
    path: &Path,
) -> Result<BTreeMap<String, Histogram<u64>>, HistLogError> {
    let bytes = std::fs::read(path).map_err(|source| HistLogError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let parse = |detail: String| HistLogError::Parse {
        path: path.to_path_buf(),
        detail,
    };
    let mut sums: BTreeMap<String, Histogram<u64>> = BTreeMap::new();
    let mut deserializer = Deserializer::new();
    for entry in IntervalLogIterator::new(&bytes) {
        let entry = entry.map_err(|e| parse(format!("{e:?}")))?;
        let LogEntry::Interval(interval) = entry else {
            continue;
        };
        let tag = interval
            .tag()
            .map(|t| t.as_str().to_string())
            .unwrap_or_default();
        let raw = base64_decode(interval.encoded_histogram())
            .ok_or_else(|| parse("bad base64".into()))?;
        let h: Histogram<u64> = deserializer
            .deserialize(&mut raw.as_slice())
            .map_err(|e| parse(format!("{e:?}")))?;
        match sums.get_mut(&tag) {
            Some(sum) => sum.add(&h).map_err(|e| parse(format!("{e:?}")))?,
            None => {
                let mut sum =
                    Histogram::new_with_bounds(1, MAX_VALUE, 3).expect("constant bounds are valid");
                sum.add(&h).map_err(|e| parse(format!("{e:?}")))?;
                sums.insert(tag, sum);
            }
        }
    }
    Ok(sums)
}

/// Standard base64 (RFC 4648, with padding), as the interval log encodes histograms.
fn base64_decode(text: &str) -> Option<Vec<u8>> {
    fn value(c: u8) -> Option<u32> {
        Some(match c {
            b'A'..=b'Z' => c - b'A',
            b'a'..=b'z' => c - b'a' + 26,
            b'0'..=b'9' => c - b'0' + 52,
            b'+' => 62,
            b'/' => 63,
            _ => return None,
        } as u32)
    }
    let bytes = text.trim().as_bytes();
    if !bytes.len().is_multiple_of(4) {
        return None;
    }
    let mut out = Vec::with_capacity(bytes.len() / 4 * 3);
    for chunk in bytes.chunks(4) {
        let pad = chunk.iter().rev().take_while(|&&c| c == b'=').count();
        if pad > 2 {
            return None;
        }
        let mut n = 0u32;
        for &c in &chunk[..4 - pad] {
            n = (n << 6) | value(c)?;
        }
        n <<= 6 * pad as u32;
        let three = [(n >> 16) as u8, (n >> 8) as u8, n as u8];
        out.extend_from_slice(&three[..3 - pad]);
    }
    Some(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn base64_decodes_the_standard_alphabet() {
        assert_eq!(base64_decode("TWFu").unwrap(), b"Man");
        assert_eq!(base64_decode("TWE=").unwrap(), b"Ma");
        assert_eq!(base64_decode("TQ==").unwrap(), b"M");
        assert!(base64_decode("TQ=").is_none());
    }

    #[test]
    fn an_interval_log_reads_back_as_the_sum_of_its_intervals() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("t.hlog");
        let mut logger = IntervalLogger::start(&path, "test").unwrap();
        let mut set = HistSet::new();
        for v in 1..=1000u64 {
            set.record(E2E, v * 100, 1);
        }
        set.record(KERNEL_PS, 250, 3);
        assert!(logger.rotate(&mut set, Duration::ZERO, Duration::from_secs(1)));
        assert!(set.is_empty());
        set.record(E2E, 5_000_000, 2);
        logger
            .finish(set, Duration::from_secs(1), Duration::from_secs(1))
            .unwrap();
        let sums = read_interval_log(&path).unwrap();
        let e2e = &sums["e2e_ns"];
        assert_eq!(e2e.len(), 1002);
        assert!(e2e.max() >= 4_990_000);
        assert_eq!(sums["kernel_ps_per_sample"].len(), 3);
        assert!(!sums.contains_key("compensator_ns"));
    }

    #[test]
    fn the_tail_falls_from_one_to_the_floor_as_the_values_grow() {
        let mut set = HistSet::new();
        for v in 1..=100_000u64 {
            set.record(E2E, v, 1);
        }
        let tail = tail_points(&set.h[E2E], 1e-4);
        assert!(tail.len() > 20);
        assert!(tail
            .windows(2)
            .all(|w| w[0].0 <= w[1].0 && w[0].1 >= w[1].1));
        assert!(tail.first().unwrap().1 > 0.99);
        let last = tail.last().unwrap();
        // Near 10⁵ one bucket of the 3-digit histogram holds 64 values (6.4·10⁻⁴ of
        // them): the tail ends within that of the floor.
        assert!(last.1 >= 1e-4 && last.1 < 1e-4 + 6.4e-4, "{last:?}");
        assert!(last.0 >= 99_000, "{last:?}");
        assert!(tail_points(&HistSet::new().h[E2E], 1e-4).is_empty());
    }
}
