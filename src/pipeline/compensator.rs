//! `mimu compensate`: raw batches in, corrected batches out.
//!
//! Each raw batch is read in place from shared memory, the kernel writes its output
//! straight into the loaned corrected batch (no copy on either side), the per-sample
//! status flags saturated and non-finite inputs, and the header carries the receipt,
//! send and kernel times. The kernel time is measured around the kernel call alone
//! with the TSC ([`IntervalTimer`]); flush-to-zero is set on this thread. Batch
//! boundaries are kept: corrected batch `i` holds the samples of raw batch `i`.

use super::clock::{self, IntervalTimer, PinError};
use super::service::{CorrectedPublisher, IpcError, Services};
use super::signals;
use super::summary::CompensatorSummary;
use super::WaitMode;
use crate::coeffs::Coefficients;
use crate::kernel::status::{flag_batch, RawLimits};
use crate::kernel::{enable_flush_to_zero, Kernel, Method, TriadsIn, TriadsOut};
use crate::model::ModelError;
use crate::wire::{CorrectedBatch, CorrectedHeader, BATCH_CAPACITY, FLAG_END_OF_STREAM};
use std::ptr::addr_of_mut;
use std::time::Duration;
use thiserror::Error;

/// Configuration of a compensator.
#[derive(Debug, Clone)]
pub struct CompensatorConfig {
    /// Instance name.
    pub instance: String,
    /// Compensation method.
    pub method: Method,
    /// Coefficients (file units).
    pub coeffs: Coefficients,
    /// Saturation limits of the raw values.
    pub limits: RawLimits,
    /// Busy-poll or block on the raw event.
    pub wait: WaitMode,
    /// Core to pin to.
    pub core: Option<usize>,
    /// Stop after forwarding the end-of-stream marker (otherwise wait for the next
    /// stream until Ctrl-C).
    pub exit_on_end: bool,
}

/// Why a compensator failed.
#[derive(Debug, Error)]
pub enum CompensateError {
    /// The coefficients do not give a kernel (a singular `s`).
    #[error("coefficients")]
    Model(#[from] ModelError),
    /// iceoryx2.
    #[error(transparent)]
    Ipc(#[from] IpcError),
    /// Pinning.
    #[error(transparent)]
    Pin(#[from] PinError),
}

/// Run until the end of the stream (with `exit_on_end`) or a stop request.
pub fn compensate(cfg: &CompensatorConfig) -> Result<CompensatorSummary, CompensateError> {
    let kernel: Kernel<f32> = Kernel::new(cfg.method, &cfg.coeffs)?;
    if let Some(core) = cfg.core {
        clock::pin_to_core(core)?;
    }
    enable_flush_to_zero();
    let timer = IntervalTimer::calibrate();
    let _last_out = super::service::LastOut(cfg.instance.clone());
    let services = Services::open(&cfg.instance, "compensate")?;
    // Publisher before subscriber: once the publisher sees our subscription, the
    // corrected side is ready too.
    let publisher = services.corrected_publisher()?;
    let notifier = services.corrected_notifier()?;
    let subscriber = services.raw_subscriber()?;
    let listener = match cfg.wait {
        WaitMode::Event => Some(services.raw_listener()?),
        WaitMode::Spin | WaitMode::Yield => None,
    };
    let mut summary = CompensatorSummary {
        method: cfg.method.as_str().to_string(),
        isa: kernel.isa().to_string(),
        timer_source: timer.source().to_string(),
        timer_overhead_ns: timer.overhead_ns(),
        wait: cfg.wait.as_str().to_string(),
        core: cfg.core,
        ..Default::default()
    };
    let method_code = cfg.method.code();
    let prefetchw = has_prefetchw();
    let mut stream: u64 = 0;
    let mut expected: u64 = 0;

    let mut drain = signals::Drain::default();
    while drain.keep_going() {
        let raw = match subscriber.receive() {
            Ok(Some(raw)) => raw,
            Ok(None) | Err(_) => {
                match &listener {
                    Some(l) => {
                        let _ = l.timed_wait(|_| {}, Duration::from_millis(100));
                    }
                    None if cfg.wait == WaitMode::Yield => clock::yield_now(),
                    None => std::hint::spin_loop(),
                }
                continue;
            }
        };
        let receive_ns = clock::now_ns();
        let rb = raw.payload();
        prefetch_batch_start(rb);
        let h = rb.header;
        if h.flags & FLAG_END_OF_STREAM != 0 {
            if stream == h.stream_id && summary.end_of_stream_seen {
                continue; // a repeated marker
            }
            stream = h.stream_id;
            summary.end_of_stream_seen = true;
            forward_end_of_stream(&services, &publisher, &h);
            let _ = notifier.notify();
            if cfg.exit_on_end || signals::stop_requested() {
                drop(raw);
                // As the publisher: stay while subscribers may still read our batches.
                let linger_end = clock::now_ns() + super::publisher::LINGER.as_nanos() as u64;
                while services.corrected_subscribers() > 0 && clock::now_ns() < linger_end {
                    std::thread::sleep(Duration::from_millis(1));
                }
                break;
            }
            continue;
        }
        if h.stream_id != stream {
            stream = h.stream_id;
            expected = h.first_seq;
            summary.end_of_stream_seen = false;
        }
        if h.first_seq > expected {
            summary.raw_gaps += 1;
            summary.raw_samples_lost += h.first_seq - expected;
        }
        expected = expected.max(h.first_seq + h.count as u64);
        let n = (h.count as usize).min(BATCH_CAPACITY);
        summary.messages_received += 1;
        summary.samples_received += n as u64;

        let Ok(mut out) = publisher.loan_uninit() else {
            summary.send_failures += 1;
            continue;
        };
        let c: *mut CorrectedBatch = out.payload_mut().as_mut_ptr();
        prefetch_output_start(c, prefetchw);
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
        };
        // SAFETY: `c` points to a loaned, exclusively owned CorrectedBatch in the shared
        // segment; the slices cover its first `n` elements per array and do not
        // overlap each other or the raw batch (another segment). The bytes are
        // initialised (OS zero-filled shared memory, only ever written with
        // integers and floats, valid for any bit pattern), which also makes the
        // `assume_init` below sound.
        let (compute_ns, flagged) = unsafe {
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
            let t0 = timer.ticks();
            kernel.run(&input, &mut output);
            let t1 = timer.ticks();
            let status = std::slice::from_raw_parts_mut(addr_of_mut!((*c).status) as *mut u8, n);
            let flagged = flag_batch(&cfg.limits, &input, status) as u64;
            std::ptr::copy_nonoverlapping(
                rb.sample_ns.as_ptr(),
                addr_of_mut!((*c).sample_ns) as *mut u64,
                n,
            );
            (timer.elapsed_ns(t0, t1), flagged)
        };
        summary.flagged_samples += flagged;
        // SAFETY: the header is written whole; see above for the arrays.
        let mut out = unsafe {
            addr_of_mut!((*c).header).write(CorrectedHeader {
                first_seq: h.first_seq,
                raw_publish_ns: h.publish_ns,
                count: n as u32,
                flags: h.flags,
                receive_ns,
                done_ns: 0,
                compute_ns,
                method: method_code,
                timer_overhead_ns: timer.overhead_ns(),
                stream_id: h.stream_id,
            });
            out.assume_init()
        };
        drop(raw);
        let subscribers = services.corrected_subscribers();
        out.payload_mut().header.done_ns = clock::now_ns();
        match out.send() {
            Ok(delivered) => {
                summary.undelivered_messages += subscribers.saturating_sub(delivered) as u64;
                summary.samples_published += n as u64;
            }
            Err(_) => summary.send_failures += 1,
        }
        let _ = notifier.notify();
    }
    summary.stopped_by_signal = signals::stop_requested();
    Ok(summary)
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
        for p in lines {
            // SAFETY: a prefetch is a hint; the addresses are inside the batch.
            unsafe { _mm_prefetch::<_MM_HINT_T0>(p) };
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = rb;
}

/// Whether the CPU has `PREFETCHW` (prefetch for writing).
fn has_prefetchw() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        // CPUID 0x8000_0001, ECX bit 8: 3DNowPrefetch, i.e. PREFETCHW.
        let ext = std::arch::x86_64::__cpuid(0x8000_0000);
        ext.eax >= 0x8000_0001 && std::arch::x86_64::__cpuid(0x8000_0001).ecx & (1 << 8) != 0
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// Start fetching, for writing, the first line of every output array of a loaned
/// batch (last read by the monitor on the other core), so that the kernel's stores do
/// not wait for them one by one; outside the timed region, so the kernel time is the
/// kernel's.
#[inline(always)]
fn prefetch_output_start(c: *mut CorrectedBatch, prefetchw: bool) {
    #[cfg(target_arch = "x86_64")]
    if prefetchw {
        // SAFETY: only addresses are computed (no reference to the uninitialised
        // payload); `prefetchw` is a hint that never faults, and the CPU has it.
        unsafe {
            let lines = [
                std::ptr::addr_of!((*c).sample_ns) as *const u8,
                std::ptr::addr_of!((*c).gyro_rad_s[0]) as *const u8,
                std::ptr::addr_of!((*c).gyro_rad_s[1]) as *const u8,
                std::ptr::addr_of!((*c).gyro_rad_s[2]) as *const u8,
                std::ptr::addr_of!((*c).accel_m_s2[0]) as *const u8,
                std::ptr::addr_of!((*c).accel_m_s2[1]) as *const u8,
                std::ptr::addr_of!((*c).accel_m_s2[2]) as *const u8,
                std::ptr::addr_of!((*c).status) as *const u8,
            ];
            for p in lines {
                std::arch::asm!("prefetchw [{}]", in(reg) p, options(nostack, readonly, preserves_flags));
            }
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = (c, prefetchw);
}

/// Forward the end marker, retrying for up to 2 s while a subscriber's queue is full.
fn forward_end_of_stream(
    services: &Services,
    publisher: &CorrectedPublisher,
    h: &crate::wire::RawHeader,
) {
    let give_up = clock::now_ns() + 2_000_000_000;
    loop {
        let wanted = services.corrected_subscribers();
        if let Ok(mut out) = publisher.loan_uninit() {
            let c: *mut CorrectedBatch = out.payload_mut().as_mut_ptr();
            // SAFETY: header only, `count` 0; the arrays are initialised bytes (see
            // `compensate`).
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
                });
                out.assume_init()
            };
            out.payload_mut().header.done_ns = clock::now_ns();
            if matches!(out.send(), Ok(n) if n >= wanted) {
                return;
            }
        }
        if clock::now_ns() > give_up {
            return;
        }
        std::thread::sleep(Duration::from_millis(1));
    }
}
