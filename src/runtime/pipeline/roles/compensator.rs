//! `mimu compensate`: raw batches in, corrected batches out.
//!
//! Each raw batch is read in place from shared memory, the kernel writes its output
//! straight into the loaned corrected batch (no copy on either side), the per-sample
//! status flags saturated and non-finite inputs (against the full scale of the unit
//! the coefficients belong to), and the header carries the receipt, send and kernel
//! times. The kernel time is measured around the kernel call alone with the TSC
//! (`IntervalTimer`); flush-to-zero is set on this thread. Batch boundaries are
//! kept: corrected batch `i` holds the samples of raw batch `i`.
//!
//! Every raw header goes through [`StreamCheck`] first: malformed, interleaved (a
//! second publisher's stream) and implausible messages are counted and never
//! compensated. While the raw stream is open and nothing arrives, the compensator
//! looks every 200 ms (`role::LIVENESS_PERIOD_NS`) for its publisher: iceoryx2's
//! dead-node clean-up, then the raw service's publisher count. A publisher gone without
//! its end marker (SIGKILL) ends the stream: the compensator forwards an end marker
//! flagged [`FLAG_SOURCE_LOST`] with the samples it accounted, so the monitor and the
//! clients finish too, and both report the stream as cut short (exit 3). The same
//! happens when another stream's messages arrive after 250 ms of silence and at most
//! one raw publisher is alive: a new publisher took the dead one's place.

use crate::kernel::status::RawLimits;
use crate::kernel::{enable_flush_to_zero, Kernel, Method, TriadsIn, TriadsOut};
use crate::model::ModelError;
use crate::pipeline::clock::{self, IntervalTimer};
use crate::pipeline::coeffs_source::{CoeffsSource, CoeffsSourceError};
use crate::pipeline::ready::ReadySignal;
use crate::pipeline::role::{self, SetupError};
use crate::pipeline::service::{CorrectedPublisherPort, Ipc, RawSubscriberPort, Services};
use crate::pipeline::signals;
use crate::pipeline::source::RawUnits;
use crate::pipeline::stream_check::{Refusal, StreamCheck, StreamCounts, Verdict};
use crate::pipeline::summary::CompensatorSummary;
use crate::pipeline::wait::{WaitMode, Waiter};
use crate::wire::{
    CorrectedBatch, CorrectedHeader, RawBatch, RawHeader, FLAG_END_OF_STREAM, FLAG_RAW_UNITS,
    FLAG_SOURCE_LOST, FLAG_TEMPERATURE,
};
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::update_connections::UpdateConnections;
use serde::{Deserialize, Serialize};
use std::ptr::addr_of_mut;
use thiserror::Error;

/// Configuration of a compensator: what `mimu compensate` fills from its flags, and
/// what `mimu run` hands to its compensator child (as JSON).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CompensatorConfig {
    /// Instance name.
    pub instance: String,
    /// Compensation method.
    #[serde(with = "crate::pipeline::method_name")]
    pub method: Method,
    /// Coefficients (file units); their `[sensor]` full scale (or the paper unit's)
    /// sets the saturation flags.
    pub coeffs: CoeffsSource,
    /// Busy-poll, yield, or block on the raw event.
    pub wait: WaitMode,
    /// Core to pin to.
    pub core: Option<usize>,
    /// Stop after forwarding the end-of-stream marker (otherwise wait for the next
    /// stream until Ctrl-C).
    pub exit_on_end: bool,
    /// After each served batch is sent, also run every method on it into scratch and
    /// time each ([`crate::pipeline::paired`]; `mimu run` sets it).
    #[serde(default)]
    pub paired: bool,
}

/// Why a compensator failed.
#[derive(Debug, Error)]
pub enum CompensateError {
    /// The coefficients could not be read.
    #[error(transparent)]
    Coeffs(#[from] CoeffsSourceError),
    /// The coefficients do not give a kernel (a singular `s`).
    #[error("the coefficients give no kernel")]
    Model(#[from] ModelError),
    /// The coefficient file's `[input] units` is not a known value.
    #[error("the coefficient file: {0}")]
    InputUnits(crate::pipeline::source::InputUnitsError),
    /// Pinning or iceoryx2.
    #[error(transparent)]
    Setup(#[from] SetupError),
    /// Another compensator publishes on the instance already.
    #[error(
        "another compensator already publishes on {service}: every sample would reach the \
         monitor twice; stop it, or use another instance name"
    )]
    AlreadyRunning {
        /// The corrected service.
        service: String,
    },
}

/// The compensator's ports on its instance.
struct Ports {
    publisher: CorrectedPublisherPort,
    notifier: Notifier<Ipc>,
    subscriber: RawSubscriberPort,
    waiter: Waiter,
    ready: ReadySignal,
}

impl Ports {
    /// Publisher before subscriber: once the raw publisher sees our subscription, the
    /// corrected side is ready too.
    fn open(cfg: &CompensatorConfig, services: &Services) -> Result<Self, SetupError> {
        let publisher = services.corrected_publisher()?;
        let notifier = services.corrected_notifier()?;
        let subscriber = services.raw_subscriber()?;
        let waiter = Waiter::new(cfg.wait, || services.raw_listener())?;
        let ready = ReadySignal::new(services, "compensate", false)?;
        if services.raw_publishers() == 0 {
            tracing::info!(
                "waiting for the raw stream on {}",
                crate::wire::raw_service_name(&cfg.instance)
            );
        }
        Ok(Self {
            publisher,
            notifier,
            subscriber,
            waiter,
            ready,
        })
    }
}

/// Run until the end of the stream (with `exit_on_end`) or a stop request.
pub fn compensate(cfg: &CompensatorConfig) -> Result<CompensatorSummary, CompensateError> {
    let mut stage = Stage::new(cfg)?;
    let instance = role::open(&cfg.instance, "compensate", cfg.core)?;
    let services = &instance.services;
    enable_flush_to_zero();
    if services.corrected_publishers() > 0 {
        return Err(CompensateError::AlreadyRunning {
            service: crate::wire::corrected_service_name(&cfg.instance),
        });
    }
    let Ports {
        publisher,
        notifier,
        subscriber,
        waiter,
        mut ready,
    } = Ports::open(cfg, services)?;
    let mut summary = stage.summary(cfg);
    let mut check = StreamCheck::default();
    let (mut liveness, mut successor) = (role::Liveness::default(), role::Liveness::default());
    let mut drain = signals::Drain::default();
    let mut paired = paired_timer(cfg)?;
    let mut gaps = crate::pipeline::paired::GapProbe::default();
    // The corrected chunk the next batch goes into, loaned and taken for writing while
    // the compensator waits (`take_next_output`).
    let mut next_out: Option<CorrectedUninit> = None;
    while drain.keep_going() {
        if signals::take_reload_request() {
            stage.reload(cfg, &mut summary);
        }
        let Ok(Some(mut raw)) = subscriber.receive() else {
            if check.is_open()
                && liveness.at_most(services, clock::now_ns(), 0, Services::raw_publishers)
            {
                // SIGKILLed: no end marker will come. End the stream for the readers.
                check.end_without_marker();
                end_lost_stream(services, &publisher, &notifier, &check);
                if stop_after_end(cfg, services, ()).is_none() {
                    break;
                }
            }
            ready.poll(services, || subscriber.update_connections().is_ok());
            gaps.idle_if(cfg.wait == WaitMode::Spin && check.is_open());
            waiter.idle();
            continue;
        };
        gaps.busy();
        let receive_ns = clock::now_ns();
        prefetch_batch_start(raw.payload());
        let h = raw.payload().header;
        if check.is_open()
            && h.stream_id != check.counts().stream_id
            && check.silent_ns(receive_ns) > SUCCESSOR_SILENCE_NS
            && successor.at_most(services, receive_ns, 1, Services::raw_publishers)
        {
            // A new publisher took the place of one that died without its marker.
            check.end_for_successor(h.stream_id);
            end_lost_stream(services, &publisher, &notifier, &check);
            let Some(kept) = stop_after_end(cfg, services, raw) else {
                break;
            };
            raw = kept;
        }
        let rb = raw.payload();
        let n = match check.raw(&h, receive_ns) {
            Verdict::InOrder(n) | Verdict::Late(n) => n,
            Verdict::End => {
                role::deliver_to_all(
                    services,
                    || services.corrected_subscribers(),
                    || forward_end_marker(&publisher, &h),
                );
                let _ = notifier.notify();
                if stop_after_end(cfg, services, raw).is_none() {
                    break;
                }
                continue;
            }
            Verdict::RepeatedEnd => continue,
            Verdict::Refused(why) => {
                warn_refused(&why, &h);
                continue;
            }
        };
        let Some(out) = next_out.take().or_else(|| publisher.loan_uninit().ok()) else {
            summary.send_failures += 1;
            continue;
        };
        if let Some(units) = stage.units_mismatch(h.flags) {
            // Compensating SI values with coefficients for sensor units (or the
            // reverse) gives wrong values that look good: refused, counted.
            if summary.units_refused_samples == 0 {
                tracing::error!("{}", units_mismatch_text(units, &cfg.coeffs.describe()));
            }
            summary.units_refused_samples += n as u64;
            next_out = Some(out);
            continue;
        }
        let (out, flagged) = stage.correct(out, rb, n, receive_ns);
        summary.flagged_samples += flagged;
        send_corrected(services, &mut summary, out, n);
        let _ = notifier.notify();
        // After the send: the served message's latency does not include it.
        if let Some(p) = paired.as_mut() {
            p.time(rb, n);
        }
        drop(raw);
        next_out = take_next_output(&publisher, n);
    }
    summary.paired = paired.as_ref().map(|p| p.times().clone());
    summary.idle_gaps = (cfg.wait == WaitMode::Spin).then(|| gaps.counts().clone());
    fill_summary(&mut summary, check.counts());
    summary.stopped_by_signal = signals::stop_requested();
    summary.undelivered_by_subscriber = services.corrected_undelivered_by_subscriber();
    Ok(summary)
}

/// Why a stream in `raw` units is refused by coefficients for the other units.
fn units_mismatch_text(raw: RawUnits, coeffs: &str) -> String {
    let (fix, other) = match raw {
        RawUnits::Si => (
            "compensate it with coefficients for SI input, such as assets/identity-si.toml \
             (docs/calibration.md, \"SI input\")",
            RawUnits::Sensor,
        ),
        RawUnits::Sensor => (
            "give coefficients calibrated for the sensor's units",
            RawUnits::Si,
        ),
    };
    format!(
        "the raw stream is in {} but the coefficients ({coeffs}) take {}: its samples are \
         refused, not compensated; {fix}",
        raw.describe(),
        other.describe()
    )
}

/// The paired timer of `cfg` (`None` unless asked for).
fn paired_timer(
    cfg: &CompensatorConfig,
) -> Result<Option<crate::pipeline::paired::PairedTimer>, CompensateError> {
    match cfg.paired {
        true => Ok(Some(crate::pipeline::paired::PairedTimer::new(
            &cfg.coeffs.load()?,
        )?)),
        false => Ok(None),
    }
}

/// After the end of a stream: `None` when the compensator stops (`exit_on_end`, or a
/// stop request), once `held` (the raw sample in hand, if any) is released and the
/// readers had [`role::linger`]'s time to take the end marker; `Some(held)` when it
/// goes on to the next stream.
fn stop_after_end<T>(cfg: &CompensatorConfig, services: &Services, held: T) -> Option<T> {
    if !(cfg.exit_on_end || signals::stop_requested()) {
        return Some(held);
    }
    drop(held);
    role::linger(|| services.corrected_subscribers());
    None
}

/// Loan the corrected chunk the next batch will go into and take the lines its first
/// `n` samples use for writing ([`own_output_lines`]), while the compensator waits
/// for that batch. The chunk iceoryx2 hands out is one the monitor, on the other core, has just
/// read: without this the kernel's stores wait for every line to come back from that
/// core (docs/pipeline.md, "What the kernel time includes"). `None` when no chunk can
/// be loaned (the next batch then tries again and counts a failure).
fn take_next_output(publisher: &CorrectedPublisherPort, n: usize) -> Option<CorrectedUninit> {
    let mut out = publisher.loan_uninit().ok()?;
    own_output_lines(out.payload_mut().as_mut_ptr(), n);
    Some(out)
}

/// Silence of the followed stream after which another stream's messages may come
/// from its successor (checked against the publishers alive), ns.
const SUCCESSOR_SILENCE_NS: u64 = 250_000_000;

/// Tell the readers that the followed stream (ended by `check` already) lost its
/// publisher: every corrected subscriber gets an end marker flagged
/// [`FLAG_SOURCE_LOST`] with the samples accounted.
fn end_lost_stream(
    services: &Services,
    publisher: &CorrectedPublisherPort,
    notifier: &iceoryx2::port::notifier::Notifier<crate::pipeline::service::Ipc>,
    check: &StreamCheck,
) {
    let total = check.counts().next_seq;
    let stream_id = check.counts().stream_id;
    tracing::warn!(
        "the raw publisher of stream {stream_id:016x} died without an end marker; \
         ending the stream at sequence {total}"
    );
    let h = RawHeader {
        first_seq: total,
        publish_ns: clock::now_ns(),
        flags: FLAG_END_OF_STREAM | FLAG_SOURCE_LOST,
        stream_id,
        ..Default::default()
    };
    role::deliver_to_all(
        services,
        || services.corrected_subscribers(),
        || forward_end_marker(publisher, &h),
    );
    let _ = notifier.notify();
}

/// Log a refused raw message (at debug level after the first of its kind would
/// flood; the summary counts them all).
fn warn_refused(why: &Refusal, h: &RawHeader) {
    tracing::debug!(
        "raw message refused ({why:?}): stream {:016x}, first_seq {}, count {}, flags {:#x}",
        h.stream_id,
        h.first_seq,
        h.count,
        h.flags
    );
}

/// The raw stream's accounting into the summary.
fn fill_summary(s: &mut CompensatorSummary, c: &StreamCounts) {
    s.samples_received = c.samples_received;
    s.messages_received = c.messages_received;
    s.raw_samples_lost = c.samples_lost;
    s.raw_gaps = c.gaps;
    s.out_of_order_messages = c.out_of_order_messages;
    s.stream_restarts = c.stream_restarts;
    s.end_of_stream_seen = c.end_of_stream_seen;
    s.stream_faults = c.faults.clone();
}

/// The compensation of one batch: the kernel, the saturation limits, the kernel
/// timer and what the header says about them.
struct Stage {
    kernel: Kernel<f32>,
    limits: RawLimits,
    /// Written into every header: which coefficients (0 for a relay).
    coeffs_id: u64,
    /// Header flags added to the raw batch's ([`FLAG_RAW_UNITS`] for a relay).
    flags: u32,
    /// The raw units the coefficients take (a relay takes any).
    units: RawUnits,
    timer: IntervalTimer,
    method: Method,
}

type CorrectedUninit = iceoryx2::sample_mut_uninit::SampleMutUninit<
    crate::pipeline::service::Ipc,
    std::mem::MaybeUninit<CorrectedBatch>,
    (),
>;
type CorrectedInit =
    iceoryx2::sample_mut::SampleMut<crate::pipeline::service::Ipc, CorrectedBatch, ()>;

impl Stage {
    fn new(cfg: &CompensatorConfig) -> Result<Self, CompensateError> {
        let coeffs = cfg.coeffs.load()?;
        let relay = cfg.method == Method::Relay;
        let units = RawUnits::of_coefficients(&coeffs).map_err(CompensateError::InputUnits)?;
        Ok(Self {
            units,
            kernel: Kernel::new(cfg.method, &coeffs)?,
            limits: RawLimits::from_full_scale(&coeffs.full_scale_or_default()),
            coeffs_id: if relay { 0 } else { coeffs.id() },
            flags: if relay { FLAG_RAW_UNITS } else { 0 },
            timer: IntervalTimer::calibrate(),
            method: cfg.method,
        })
    }

    /// Read the coefficients again and switch to them (between two batches); a file
    /// that does not give a kernel is refused and the current coefficients kept.
    fn reload(&mut self, cfg: &CompensatorConfig, s: &mut CompensatorSummary) {
        let next = cfg
            .coeffs
            .load()
            .map_err(CompensateError::from)
            .and_then(|c| {
                let kernel = Kernel::new(cfg.method, &c)?;
                let units = RawUnits::of_coefficients(&c).map_err(CompensateError::InputUnits)?;
                Ok((c, kernel, units))
            });
        match next {
            Ok((coeffs, kernel, units)) => {
                self.kernel = kernel;
                self.units = units;
                self.limits = RawLimits::from_full_scale(&coeffs.full_scale_or_default());
                if self.method != Method::Relay {
                    self.coeffs_id = coeffs.id();
                }
                s.reloads += 1;
                s.coeffs_id = format!("{:016x}", self.coeffs_id);
                tracing::info!(
                    "coefficients reloaded from {}: id {:016x}",
                    cfg.coeffs.describe(),
                    self.coeffs_id
                );
            }
            Err(e) => {
                s.reloads_refused += 1;
                tracing::warn!(
                    "coefficient reload refused, keeping id {:016x}: {}",
                    self.coeffs_id,
                    role::error_text(&e)
                );
            }
        }
    }

    /// The raw units of a batch with `flags`, if the coefficients take the others (a
    /// relay copies any).
    fn units_mismatch(&self, flags: u32) -> Option<RawUnits> {
        let raw = RawUnits::of_flags(flags);
        (self.method != Method::Relay && raw != self.units).then_some(raw)
    }

    fn summary(&self, cfg: &CompensatorConfig) -> CompensatorSummary {
        CompensatorSummary {
            method: cfg.method.as_str().to_string(),
            coeffs_id: format!("{:016x}", self.coeffs_id),
            isa: self.kernel.isa().to_string(),
            timer_source: self.timer.source().to_string(),
            timer_overhead_ns: self.timer.overhead_ns(),
            wait: cfg.wait.as_str().to_string(),
            core: cfg.core,
            ..Default::default()
        }
    }

    /// Correct the first `n` samples of `rb` into the loaned batch `out`; the number
    /// of flagged samples.
    #[inline]
    fn correct(
        &self,
        mut out: CorrectedUninit,
        rb: &RawBatch,
        n: usize,
        receive_ns: u64,
    ) -> (CorrectedInit, u64) {
        let c: *mut CorrectedBatch = out.payload_mut().as_mut_ptr();
        let h = rb.header;
        let input = TriadsIn {
            gyro: [
                &rb.gyro_raw[0][..n],
                &rb.gyro_raw[1][..n],
                &rb.gyro_raw[2][..n],
            ],
            accel: [
                &rb.accel_raw[0][..n],
                &rb.accel_raw[1][..n],
                &rb.accel_raw[2][..n],
            ],
            temp_c: if h.flags & FLAG_TEMPERATURE != 0 {
                &rb.temp_c[..n]
            } else {
                &[]
            },
        };
        // SAFETY: `c` points to a loaned, exclusively owned CorrectedBatch in the shared
        // segment; the slices cover its first `n` elements per array and do not
        // overlap each other or the raw batch (another segment). The bytes are
        // initialised (OS zero-filled shared memory, only ever written with
        // integers and floats, valid for any bit pattern), which also makes the
        // `assume_init` below sound.
        unsafe {
            let g = |k: usize| {
                std::slice::from_raw_parts_mut(addr_of_mut!((*c).gyro_rad_s[k]) as *mut f32, n)
            };
            let a = |k: usize| {
                std::slice::from_raw_parts_mut(addr_of_mut!((*c).accel_m_s2[k]) as *mut f32, n)
            };
            let mut output = TriadsOut {
                gyro: [g(0), g(1), g(2)],
                accel: [a(0), a(1), a(2)],
            };
            let t0 = self.timer.ticks();
            self.kernel.run(&input, &mut output);
            let t1 = self.timer.ticks();
            let status = std::slice::from_raw_parts_mut(addr_of_mut!((*c).status) as *mut u8, n);
            // Saturation, non-finite inputs and outputs and, for thermal coefficients,
            // samples without a usable temperature or outside the calibrated range.
            let flagged = self.kernel.flag(&self.limits, &input, &output, status) as u64;
            std::ptr::copy_nonoverlapping(
                rb.sample_ns.as_ptr(),
                addr_of_mut!((*c).sample_ns) as *mut u64,
                n,
            );
            addr_of_mut!((*c).header).write(CorrectedHeader {
                first_seq: h.first_seq,
                raw_publish_ns: h.publish_ns,
                count: n as u32,
                // The temperature stays on the raw side; the kernel's status bits say
                // where it was missing.
                flags: (h.flags & !FLAG_TEMPERATURE) | self.flags,
                receive_ns,
                done_ns: 0,
                compute_ns: self.timer.elapsed_ns(t0, t1),
                method: self.method.code(),
                timer_overhead_ns: self.timer.overhead_ns(),
                stream_id: h.stream_id,
                coeffs_id: self.coeffs_id,
                reserved: [0; 7],
            });
            (out.assume_init(), flagged)
        }
    }
}

/// Stamp and send a corrected batch of `n` samples, counting who missed it.
#[inline]
fn send_corrected(
    services: &Services,
    summary: &mut CompensatorSummary,
    mut out: CorrectedInit,
    n: usize,
) {
    let subscribers = services.corrected_subscribers();
    out.payload_mut().header.done_ns = clock::now_ns();
    match out.send() {
        Ok(delivered) => {
            summary.undelivered_messages += subscribers.saturating_sub(delivered) as u64;
            summary.samples_published += n as u64;
        }
        Err(_) => summary.send_failures += 1,
    }
    services.name_missed_subscribers();
}

/// Start fetching the cache lines the batch's first samples live in: at small batches
/// every axis array is its own line, written moments ago by another core, and the
/// loads overlap instead of queueing behind each other.
#[inline(always)]
fn prefetch_batch_start(rb: &crate::wire::RawBatch) {
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::x86_64::{_mm_prefetch, _MM_HINT_T0};
        let lines = [
            rb.sample_ns.as_ptr() as *const i8,
            rb.gyro_raw[0].as_ptr() as *const i8,
            rb.gyro_raw[1].as_ptr() as *const i8,
            rb.gyro_raw[2].as_ptr() as *const i8,
            rb.accel_raw[0].as_ptr() as *const i8,
            rb.accel_raw[1].as_ptr() as *const i8,
            rb.accel_raw[2].as_ptr() as *const i8,
        ];
        let temp =
            (rb.header.flags & FLAG_TEMPERATURE != 0).then_some(rb.temp_c.as_ptr() as *const i8);
        for p in lines.into_iter().chain(temp) {
            // SAFETY: a prefetch is a hint; the addresses are inside the batch.
            unsafe { _mm_prefetch::<_MM_HINT_T0>(p) };
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = rb;
}

/// The byte ranges `(offset, length)` of a corrected batch that a batch of `n`
/// samples writes: the header and the first `n` elements of every array.
fn output_spans(n: usize) -> [(usize, usize); 9] {
    use std::mem::offset_of;
    let n = n.min(crate::wire::BATCH_CAPACITY);
    let column = 4 * crate::wire::BATCH_CAPACITY;
    let gyro = offset_of!(CorrectedBatch, gyro_rad_s);
    let accel = offset_of!(CorrectedBatch, accel_m_s2);
    [
        (
            offset_of!(CorrectedBatch, header),
            size_of::<CorrectedHeader>(),
        ),
        (offset_of!(CorrectedBatch, sample_ns), 8 * n),
        (gyro, 4 * n),
        (gyro + column, 4 * n),
        (gyro + 2 * column, 4 * n),
        (accel, 4 * n),
        (accel + column, 4 * n),
        (accel + 2 * column, 4 * n),
        (offset_of!(CorrectedBatch, status), n),
    ]
}

/// Store a zero byte into every cache line a batch of `n` samples writes in the
/// loaned batch `c` ([`output_spans`]): the lines become this core's, the other
/// cores' copies invalidated, before the kernel's stores come. A store, not
/// `prefetchw`: a prefetch finds the line still present here (written by this core,
/// then only read by the monitor) and does not take it back.
fn own_output_lines(c: *mut CorrectedBatch, n: usize) {
    for (offset, bytes) in output_spans(n) {
        for line in (offset..offset + bytes).step_by(64) {
            // SAFETY: a byte inside the loaned, exclusively owned batch; any bit
            // pattern is valid there, and the batch's writer overwrites it.
            unsafe { (c as *mut u8).add(line).write_volatile(0) };
        }
    }
}

/// Loan, write and send one copy of the end marker of raw header `h` (header only,
/// `count` 0); to how many subscribers it went.
fn forward_end_marker(publisher: &CorrectedPublisherPort, h: &RawHeader) -> Option<usize> {
    let mut out = publisher.loan_uninit().ok()?;
    let c: *mut CorrectedBatch = out.payload_mut().as_mut_ptr();
    // SAFETY: header only, `count` 0; the arrays are initialised bytes (see
    // `Stage::correct`).
    let mut out = unsafe {
        addr_of_mut!((*c).header).write(CorrectedHeader {
            first_seq: h.first_seq,
            raw_publish_ns: h.publish_ns,
            count: 0,
            flags: h.flags,
            receive_ns: clock::now_ns(),
            done_ns: 0,
            compute_ns: 0,
            method: 0,
            timer_overhead_ns: 0,
            stream_id: h.stream_id,
            coeffs_id: 0,
            reserved: [0; 7],
        });
        out.assume_init()
    };
    out.payload_mut().header.done_ns = clock::now_ns();
    out.send().ok()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::wire::BATCH_CAPACITY;

    /// Every byte a batch of `n` samples writes lies in a line `own_output_lines` takes,
    /// no span leaves the batch, and the spans start on a line (so stepping by 64
    /// reaches every line of each).
    #[test]
    fn the_output_spans_cover_what_a_batch_writes() {
        for n in [
            1,
            2,
            15,
            16,
            17,
            100,
            1023,
            BATCH_CAPACITY,
            BATCH_CAPACITY + 5,
        ] {
            let spans = output_spans(n);
            let m = n.min(BATCH_CAPACITY);
            let mut lines = std::collections::BTreeSet::new();
            for (offset, bytes) in spans {
                assert_eq!(offset % 64, 0, "n {n}: span at {offset}");
                assert!(offset + bytes <= size_of::<CorrectedBatch>(), "n {n}");
                lines.extend((offset..offset + bytes).step_by(64).map(|b| b / 64));
            }
            let base = std::mem::offset_of!(CorrectedBatch, gyro_rad_s);
            for k in 0..6 {
                let last = base + k * 4 * BATCH_CAPACITY + 4 * (m - 1);
                assert!(lines.contains(&(last / 64)), "n {n}: column {k}");
            }
            let status_last = std::mem::offset_of!(CorrectedBatch, status) + m - 1;
            assert!(lines.contains(&(status_last / 64)), "n {n}: status");
            let ns_last = std::mem::offset_of!(CorrectedBatch, sample_ns) + 8 * m - 8;
            assert!(lines.contains(&(ns_last / 64)), "n {n}: sample_ns");
            // Header (2 lines), sample_ns, six columns, status: nothing else.
            let per = |bytes: usize| bytes.div_ceil(64);
            assert_eq!(
                lines.len(),
                2 + per(8 * m) + 6 * per(4 * m) + per(m),
                "n {n}"
            );
        }
    }
}
