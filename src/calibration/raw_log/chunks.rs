//! Read a raw log fast: the data in blocks of about [`BLOCK_BYTES`] cut at line breaks,
//! parsed on worker threads, handed to the caller in file order, with a bounded number
//! of blocks in flight (memory bounded whatever the file's length). The validation, the
//! error (the first in file order) and the report are [`super::RawLogReader`]'s.

use super::block::{parse_block, Parsed};
use super::gaps::GapFinder;
use super::{read_header, FileKind, LogReport, RawLogError, RawSample};
use crate::csv_fields::TextError;
use crate::record::ReadOptions;
use crossbeam_channel::{bounded, Receiver, Sender};
use std::collections::BTreeMap;
use std::io::{self, BufRead};

/// Bytes read per block (each block then cut after its last line break).
pub const BLOCK_BYTES: usize = 1 << 20;

/// Blocks in flight per worker (read, queued or being parsed or delivered).
const SLOTS_PER_WORKER: usize = 3;

/// One block on its way: its bytes, where it is in the file, and what was made of it.
#[derive(Default)]
struct Slot {
    /// Position in the file's sequence of blocks.
    seq: u64,
    /// The block's whole lines.
    bytes: Vec<u8>,
    /// Line number of its first line.
    first_line: u64,
    /// Lines it holds.
    lines: u64,
    /// A read error met after these lines (the block is the last).
    io_error: Option<io::Error>,
    /// The parse.
    parsed: Parsed,
}

/// Read the raw log `reader` (either header, the EuRoC one included) and hand its
/// samples to `sink` in file order, a block's worth at a time; the same samples, the
/// same refusals and the same report as [`super::RawLogReader`] gives.
///
/// `threads` is the number of threads that parse: 1 reads and parses on the calling
/// thread; more start one thread that reads and that many that parse (0: one per
/// core). `sink` always runs on the calling thread. At most 3 blocks per parsing
/// thread are in memory at once.
///
/// The first error in file order is returned (the samples before it have been handed
/// to `sink`); an error of `sink` stops the reading and is returned as it is.
///
/// ```
/// use mimu::raw_log::for_each_chunk;
/// use mimu::record::ReadOptions;
/// let log = "t_ns,gx,gy,gz,ax,ay,az\n1000,0.1,0,0,0,0,1\n2000,0.2,0,0,0,0,1\n";
/// let mut gx_sum = 0.0;
/// let report = for_each_chunk(log.as_bytes(), ReadOptions::default(), 2, |chunk| {
///     gx_sum += chunk.iter().map(|s| s.gyro_raw[0]).sum::<f64>();
///     Ok::<(), mimu::raw_log::RawLogError>(())
/// })?;
/// assert_eq!((report.samples, report.gaps.median_period_ns), (2, 1000));
/// # assert!((gx_sum - 0.3).abs() < 1e-12);
/// # Ok::<(), mimu::raw_log::RawLogError>(())
/// ```
pub fn for_each_chunk<R, E, F>(
    reader: R,
    options: ReadOptions,
    threads: usize,
    sink: F,
) -> Result<LogReport, E>
where
    R: BufRead + Send,
    E: From<RawLogError>,
    F: FnMut(&[RawSample]) -> Result<(), E>,
{
    for_each_chunk_in_blocks(reader, options, threads, BLOCK_BYTES, sink)
}

/// [`for_each_chunk`] with blocks of about `block_bytes` (at least 1) instead of
/// [`BLOCK_BYTES`]: small blocks test the joins between blocks; large ones trade
/// memory (about `3 × threads × block_bytes`) for fewer hand-overs.
pub fn for_each_chunk_in_blocks<R, E, F>(
    mut reader: R,
    options: ReadOptions,
    threads: usize,
    block_bytes: usize,
    mut sink: F,
) -> Result<LogReport, E>
where
    R: BufRead + Send,
    E: From<RawLogError>,
    F: FnMut(&[RawSample]) -> Result<(), E>,
{
    let mut line = 0;
    let (kind, header_line) = read_header(&mut reader, &mut Vec::with_capacity(256), &mut line)?;
    if kind == FileKind::TurntableRecord {
        return Err(super::a_record_is_not_a_log(header_line).into());
    }
    let mut merge = Merge::new(kind, line);
    let threads = match threads {
        0 => std::thread::available_parallelism().map_or(1, |n| n.get()),
        n => n,
    };
    let mut blocks = Blocks {
        reader,
        carry: Vec::new(),
        next_line: line + 1,
        seq: 0,
        done: false,
        block_bytes: block_bytes.max(1),
    };
    if threads == 1 {
        let mut slot = Slot::default();
        while blocks.fill(&mut slot) {
            parse_block(
                &slot.bytes,
                slot.first_line,
                kind,
                options,
                &mut slot.parsed,
            );
            merge.take(&mut slot, &mut sink)?;
        }
    } else {
        parallel(blocks, kind, options, threads, &mut merge, &mut sink)?;
    }
    merge.finish().map_err(E::from)
}

/// Read on one thread, parse on `threads`, deliver in order on this one.
fn parallel<R, E, F>(
    mut blocks: Blocks<R>,
    kind: FileKind,
    options: ReadOptions,
    threads: usize,
    merge: &mut Merge,
    sink: &mut F,
) -> Result<(), E>
where
    R: BufRead + Send,
    E: From<RawLogError>,
    F: FnMut(&[RawSample]) -> Result<(), E>,
{
    std::thread::scope(|scope| {
        let slots = threads * SLOTS_PER_WORKER;
        // Every channel holds all the slots there are, so no send ever waits: only
        // the reader waits, for a free slot, which bounds the blocks in flight.
        let (free_tx, free_rx) = bounded::<Slot>(slots);
        let (work_tx, work_rx) = bounded::<Slot>(slots);
        let (done_tx, done_rx) = bounded::<Slot>(slots);
        for _ in 0..slots {
            let _ = free_tx.send(Slot::default());
        }
        scope.spawn(move || {
            while let Ok(mut slot) = free_rx.recv() {
                if !blocks.fill(&mut slot) || work_tx.send(slot).is_err() || blocks.done {
                    return;
                }
            }
        });
        for _ in 0..threads {
            let (work_rx, done_tx) = (work_rx.clone(), done_tx.clone());
            scope.spawn(move || parse_worker(work_rx, done_tx, kind, options));
        }
        drop((work_rx, done_tx));
        // Returning (at an error) drops free_tx and done_rx: the reader and the
        // workers then stop at their next block, and the scope joins them.
        deliver_in_order(&done_rx, &free_tx, merge, sink)
    })
}

/// A parsing thread: parse each block it is given and pass it on, until either
/// channel closes.
fn parse_worker(
    work_rx: Receiver<Slot>,
    done_tx: Sender<Slot>,
    kind: FileKind,
    options: ReadOptions,
) {
    for mut slot in work_rx {
        let Slot {
            bytes,
            first_line,
            parsed,
            ..
        } = &mut slot;
        parse_block(bytes, *first_line, kind, options, parsed);
        if done_tx.send(slot).is_err() {
            return;
        }
    }
}

/// Hand the parsed blocks to `merge` in their order (`seq`), returning each slot to
/// the reader; stops at the first error.
fn deliver_in_order<E, F>(
    done_rx: &Receiver<Slot>,
    free_tx: &Sender<Slot>,
    merge: &mut Merge,
    sink: &mut F,
) -> Result<(), E>
where
    E: From<RawLogError>,
    F: FnMut(&[RawSample]) -> Result<(), E>,
{
    let mut waiting = BTreeMap::new();
    let mut next = 0;
    for slot in done_rx {
        waiting.insert(slot.seq, slot);
        while let Some(mut slot) = waiting.remove(&next) {
            next += 1;
            merge.take(&mut slot, sink)?;
            let _ = free_tx.send(slot);
        }
    }
    Ok(())
}

/// Cuts the input into blocks of whole lines.
struct Blocks<R> {
    reader: R,
    /// The start of a line read past the previous block's last line break.
    carry: Vec<u8>,
    /// The line number of the next block's first line.
    next_line: u64,
    seq: u64,
    done: bool,
    /// Bytes read per block.
    block_bytes: usize,
}

impl<R: BufRead> Blocks<R> {
    /// Fill `slot` with the next block; `false` once the input is over (or has failed,
    /// the failure having been handed over in the last block).
    fn fill(&mut self, slot: &mut Slot) -> bool {
        if self.done {
            return false;
        }
        let bytes = &mut slot.bytes;
        bytes.clear();
        bytes.append(&mut self.carry);
        let mut want = self.block_bytes.max(bytes.len() + 1);
        let mut error = None;
        loop {
            if bytes.len() == want {
                if memchr::memrchr(b'\n', bytes).is_some() {
                    break;
                }
                // A line longer than a block: read on to its end.
                want *= 2;
            }
            let len = bytes.len();
            bytes.resize(want, 0);
            match self.reader.read(&mut bytes[len..]) {
                Ok(0) => {
                    bytes.truncate(len);
                    self.done = true;
                    break;
                }
                Ok(n) => bytes.truncate(len + n),
                Err(e) if e.kind() == io::ErrorKind::Interrupted => bytes.truncate(len),
                Err(e) => {
                    bytes.truncate(len);
                    error = Some(e);
                    self.done = true;
                    break;
                }
            }
        }
        // A block ends at its last line break, but the last block of the file (unless
        // a read failed: its unfinished line is not a line).
        let cut = match memchr::memrchr(b'\n', bytes) {
            Some(i) => i + 1,
            None => 0,
        };
        if !self.done || error.is_some() {
            self.carry.extend_from_slice(&bytes[cut..]);
            bytes.truncate(cut);
            if error.is_some() {
                self.carry.clear();
            }
        }
        let breaks = count_line_breaks(bytes);
        slot.lines = breaks + u64::from(bytes.last().is_some_and(|&b| b != b'\n'));
        slot.first_line = self.next_line;
        slot.io_error = error;
        slot.seq = self.seq;
        self.seq += 1;
        self.next_line += slot.lines;
        true
    }
}

/// The number of LF bytes in `bytes`, counted 32 bytes at a time in byte-wide
/// counters (which the compiler turns into vector compares; a plain filter-count is
/// several times slower and was a tenth of the serial read).
fn count_line_breaks(bytes: &[u8]) -> u64 {
    const LANES: usize = 32;
    let mut total = 0u64;
    // At most 255 rounds per batch: a byte counter cannot overflow.
    let mut batches = bytes.chunks_exact(LANES * 255);
    for batch in &mut batches {
        let mut counts = [0u8; LANES];
        for lane in batch.chunks_exact(LANES) {
            for (c, &b) in counts.iter_mut().zip(lane) {
                *c += u8::from(b == b'\n');
            }
        }
        total += counts.iter().map(|&c| c as u64).sum::<u64>();
    }
    let rest = batches.remainder();
    total + rest.iter().filter(|&&b| b == b'\n').count() as u64
}

/// Joins the blocks in file order: the checks across blocks, the counts, the gaps.
struct Merge {
    kind: FileKind,
    rows: u64,
    /// Last line read.
    line: u64,
    previous: Option<(u64, u64)>,
    first_ns: u64,
    gaps: GapFinder,
}

impl Merge {
    fn new(kind: FileKind, header_line: u64) -> Self {
        Self {
            kind,
            rows: 0,
            line: header_line,
            previous: None,
            first_ns: 0,
            gaps: GapFinder::default(),
        }
    }

    /// Take the next block: its first sample checked against the previous block's
    /// last, its samples handed to `sink`, then its error if it has one.
    fn take<E, F>(&mut self, slot: &mut Slot, sink: &mut F) -> Result<(), E>
    where
        E: From<RawLogError>,
        F: FnMut(&[RawSample]) -> Result<(), E>,
    {
        let samples = &slot.parsed.samples;
        if let (Some(first), Some(last)) = (samples.first(), samples.last()) {
            match self.previous {
                Some((previous_ns, previous_line)) => {
                    if first.t_ns <= previous_ns {
                        return Err(RawLogError::NotIncreasing {
                            line: first.line,
                            t_ns: first.t_ns,
                            previous_ns,
                            previous_line,
                        }
                        .into());
                    }
                    self.gaps.push(first.t_ns - previous_ns, first.line);
                }
                None => self.first_ns = first.t_ns,
            }
            self.previous = Some((last.t_ns, last.line));
            self.rows += samples.len() as u64;
            self.gaps.merge(&slot.parsed.gaps);
            sink(samples)?;
        }
        if let Some(e) = slot.parsed.error.take() {
            return Err(e.into());
        }
        self.line = slot.first_line + slot.lines - 1;
        if let Some(source) = slot.io_error.take() {
            return Err(RawLogError::from(TextError::Io {
                line: self.line + 1,
                source,
            })
            .into());
        }
        Ok(())
    }

    fn finish(self) -> Result<LogReport, RawLogError> {
        if self.rows == 0 {
            return Err(RawLogError::NoSamples { line: self.line });
        }
        Ok(LogReport {
            kind: self.kind,
            samples: self.rows,
            first_t_ns: self.first_ns,
            last_t_ns: self.previous.map_or(0, |(t, _)| t),
            gaps: self.gaps.report(),
        })
    }
}
