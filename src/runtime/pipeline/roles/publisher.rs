//! `mimu publish`: streams raw batches into `mimu/<instance>/raw`.
//!
//! The samples come from a [`SampleTable`] prepared before streaming, so the loop only
//! copies into the loaned shared-memory batch. Paced streams wait for the absolute
//! deadline of each batch (the sampling time of its last sample) by sleeping
//! (`clock_nanosleep`, `CLOCK_MONOTONIC`) or spinning ([`Pacing`]); the publish time
//! is taken right before `send`. A subscriber whose queue is full does not get the
//! message and the publisher counts it: it never blocks.
//!
//! A replayed raw log (docs/formats.md §6, the EuRoC IMU CSV, or an MCAP file's
//! `sensor_msgs/msg/Imu` messages, timed by their `header.stamp`) brings its own
//! sample times: they go on the wire unchanged (`sample_ns` = the file's `t_ns`, with
//! [`FLAG_FILE_TIME`]), and the stream is paced by them — real time, `speed` times
//! faster, or unpaced (`speed` 0). A batch's deadline is then its last sample's file
//! time after the first sample's, over the speed, from the start on
//! `CLOCK_MONOTONIC`. The rate comes from the file (its median period): a configured
//! `rate_hz` other than 0 is refused for a log.

use crate::pipeline::clock;
use crate::pipeline::pacing::{Pacer, Pacing};
use crate::pipeline::ready::{ReadyWait, ReadyWaited};
use crate::pipeline::role::{self, SetupError};
use crate::pipeline::service::Services;
use crate::pipeline::signals;
use crate::pipeline::source::{SampleTable, SourceError, TemperatureRamp};
use crate::pipeline::summary::PublisherSummary;
use crate::raw_log::{sniff_path, FileKind, LogReport};
use crate::simulate::thermal::ThermalTruth;
use crate::wire::{RawBatch, RawHeader, BATCH_CAPACITY, FLAG_FILE_TIME, FLAG_TEMPERATURE};
use serde::{Deserialize, Serialize};
use std::path::PathBuf;
use std::ptr::addr_of_mut;
use std::time::Duration;
use thiserror::Error;

/// Where the raw samples come from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Source {
    /// The simulated unit on the projectile trajectory, from a seed.
    Simulated {
        /// RNG seed of the sensor noise.
        seed: u64,
        /// The default thermal unit ([`ThermalTruth::default_unit`]) following this
        /// temperature ramp, its batches carrying each sample's temperature; `None`:
        /// the default unit at a constant temperature, no temperature on the wire.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        thermal: Option<TemperatureRamp>,
    },
    /// A recorded file, its kind told by its header: the raw columns of a turntable
    /// record (docs/formats.md §1), played once in file order unless a sample count
    /// asks for more (then it loops) at `rate_hz`; or a raw log (§6), played as
    /// [`Source::ReplayLog`].
    Replay(PathBuf),
    /// As `Replay`, but NaN and ±inf values are streamed instead of refused (to
    /// inject faults).
    ReplayLenient(PathBuf),
    /// A continuous raw log or EuRoC IMU CSV (docs/formats.md §6), or an MCAP file's
    /// `sensor_msgs/msg/Imu` messages (§7), played once with its own sample times,
    /// paced by them at `speed`.
    ReplayLog {
        /// The log.
        path: PathBuf,
        /// Stream NaN and ±inf values instead of refusing the log.
        #[serde(default)]
        allow_non_finite: bool,
        /// The IMU channel's topic in an MCAP file with several (`None`: the only
        /// one); refused for a CSV log.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        topic: Option<String>,
    },
}

/// Configuration of a publisher: what `mimu publish` fills from its flags, and what
/// `mimu run` hands to its publisher child (as JSON).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PublisherConfig {
    /// Instance name (services `mimu/<instance>/…`).
    pub instance: String,
    /// Sample source.
    pub source: Source,
    /// Samples per second; 0 publishes as fast as possible. Must be 0 for a raw log
    /// (its rate is the file's).
    pub rate_hz: f64,
    /// Replay speed of a raw log: 1 real time, 10 ten times faster, 0 as fast as
    /// possible. Must be 1 for the other sources.
    #[serde(default = "real_time")]
    pub speed: f64,
    /// Samples per message, 1 ..= [`BATCH_CAPACITY`].
    pub batch: usize,
    /// Stop after this many samples.
    pub samples: Option<u64>,
    /// Stop after this long (whichever limit comes first; neither: until Ctrl-C, or the
    /// end of a replayed record).
    pub duration: Option<Duration>,
    /// Wait until the raw service has this many subscribers before streaming.
    pub wait_subscribers: usize,
    /// Wait also until the corrected service has this many subscribers (a monitor that
    /// verifies nothing subscribes to the corrected stream only; without this wait its
    /// late subscription would show as a gap at the start).
    #[serde(default)]
    pub wait_corrected_subscribers: usize,
    /// Give up waiting for subscribers after this long (`None`: wait forever).
    pub wait_timeout: Option<Duration>,
    /// Core to pin to.
    pub core: Option<usize>,
    /// How to keep the rate.
    pub pacing: Pacing,
    /// Nice value to run at (`None`: leave it). A sleeping publisher with a lower nice
    /// value preempts the monitor it shares a core with as soon as its deadline comes.
    pub nice: Option<i32>,
}

impl PublisherConfig {
    /// The defaults: simulated source seed 1, 10 kHz, batch 1, 10 s, waiting for two
    /// subscribers (compensator and monitor), pinned to core 0.
    pub fn new(instance: &str) -> Self {
        Self {
            instance: instance.to_string(),
            source: Source::Simulated {
                seed: 1,
                thermal: None,
            },
            rate_hz: 10_000.0,
            speed: 1.0,
            batch: 1,
            samples: None,
            duration: Some(Duration::from_secs(10)),
            wait_subscribers: 2,
            wait_corrected_subscribers: 0,
            wait_timeout: None,
            core: Some(0),
            pacing: Pacing::Auto,
            nice: Some(DEFAULT_NICE),
        }
    }
}

/// The default replay speed: the file's own timing.
fn real_time() -> f64 {
    1.0
}

/// Why a publisher failed.
#[derive(Debug, Error)]
pub enum PublishError {
    /// The instance name is not one iceoryx2 can name services with.
    #[error(transparent)]
    Instance(#[from] crate::wire::InstanceNameError),
    /// The batch size is outside 1 ..= [`BATCH_CAPACITY`].
    #[error("batch must be 1 ..= {BATCH_CAPACITY}, got {batch}")]
    Batch {
        /// The batch size asked for, samples.
        batch: usize,
    },
    /// The rate is negative or not finite.
    #[error("rate must be a finite number of Hz ≥ 0 (0: unpaced), got {rate_hz}")]
    Rate {
        /// The rate asked for, Hz.
        rate_hz: f64,
    },
    /// The rate is above 0 and below 1 Hz.
    #[error("rate below 1 Hz: {rate_hz}")]
    RateBelowOneHz {
        /// The rate asked for, Hz.
        rate_hz: f64,
    },
    /// The replay speed is negative or not finite.
    #[error("speed must be a finite number ≥ 0 (0: as fast as possible), got {speed}")]
    Speed {
        /// The speed asked for (1: the file's own timing).
        speed: f64,
    },
    /// A rate was given for a raw log, which its own sample times pace.
    #[error(
        "{} is a raw log: it is paced by its own sample times, so a rate ({rate_hz} Hz) \
         does not apply: set the replay speed instead",
        path.display()
    )]
    RateOnRawLog {
        /// The raw log.
        path: PathBuf,
        /// The rate asked for, Hz.
        rate_hz: f64,
    },
    /// An MCAP topic was given for a file that is not MCAP.
    #[error(
        "{} is not an MCAP file: a topic (`{topic}`) chooses an MCAP file's IMU channel only",
        path.display()
    )]
    TopicNotMcap {
        /// The replayed file.
        path: PathBuf,
        /// The topic asked for.
        topic: String,
    },
    /// A replay speed was given for a simulated stream.
    #[error("a speed ({speed}) applies to the replay of a raw log only; set the rate instead")]
    SpeedWithoutLog {
        /// The speed asked for.
        speed: f64,
    },
    /// The pacing timer could not be made.
    #[error("cannot create a timer (timerfd): {0}")]
    Timer(std::io::Error),
    /// The replayed record could not be read.
    #[error(transparent)]
    Source(#[from] SourceError),
    /// Pinning or iceoryx2.
    #[error(transparent)]
    Setup(#[from] SetupError),
    /// Another publisher streams on the instance already.
    #[error(
        "another publisher already streams on {service}: stop it, or use another instance name"
    )]
    AlreadyPublishing {
        /// The raw service.
        service: String,
    },
    /// The subscribers did not come before `--wait-timeout`.
    #[error(transparent)]
    NoSubscribers(#[from] crate::pipeline::role::NoSubscribers),
}

/// The publisher's default nice value: on time at 10 kHz next to a spinning monitor
/// (late batches here: ~1 000 of 30 000 at nice 0, ~300 at −10).
pub const DEFAULT_NICE: i32 = -10;

/// Largest simulated table: 2^18 samples (6 MiB); longer streams loop over it.
pub const MAX_TABLE: usize = 1 << 18;

/// Check a configuration without touching shared memory.
pub fn validate(cfg: &PublisherConfig) -> Result<(), PublishError> {
    crate::wire::validate_instance(&cfg.instance)?;
    if cfg.batch == 0 || cfg.batch > BATCH_CAPACITY {
        return Err(PublishError::Batch { batch: cfg.batch });
    }
    let rate_hz = cfg.rate_hz;
    if !rate_hz.is_finite() || rate_hz < 0.0 {
        return Err(PublishError::Rate { rate_hz });
    }
    if !cfg.speed.is_finite() || cfg.speed < 0.0 {
        return Err(PublishError::Speed { speed: cfg.speed });
    }
    if rate_hz > 0.0 && rate_hz < 1.0 {
        return Err(PublishError::RateBelowOneHz { rate_hz });
    }
    Ok(())
}

/// The samples to stream and how many: the configured count, or a replayed record
/// once (`u64::MAX`: until the duration or a stop request); and a replayed log's
/// report.
fn build_table(
    cfg: &PublisherConfig,
) -> Result<(SampleTable, u64, Option<LogReport>), PublishError> {
    if let Some((path, lenient, topic)) = raw_log_source(&cfg.source) {
        if cfg.rate_hz != 0.0 {
            return Err(PublishError::RateOnRawLog {
                path: path.to_path_buf(),
                rate_hz: cfg.rate_hz,
            });
        }
        let (table, report) = match (sniff_path(path), topic) {
            (Ok(FileKind::Mcap), topic) => SampleTable::from_mcap(path, topic, lenient)?,
            (_, Some(topic)) => {
                return Err(PublishError::TopicNotMcap {
                    path: path.to_path_buf(),
                    topic: topic.to_string(),
                })
            }
            (_, None) => SampleTable::from_raw_log(path, lenient)?,
        };
        let limit = cfg.samples.unwrap_or(u64::MAX).min(table.len() as u64);
        return Ok((table, limit, Some(report)));
    }
    if cfg.speed != 1.0 {
        return Err(PublishError::SpeedWithoutLog { speed: cfg.speed });
    }
    let (table, table_limit) = source_table(cfg)?;
    Ok((
        table,
        cfg.samples.unwrap_or(u64::MAX).min(table_limit),
        None,
    ))
}

/// The log, whether it is read leniently and the MCAP topic asked for, if the source
/// is a raw log: a [`Source::ReplayLog`], or a [`Source::Replay`] whose header is a raw
/// log's (a file that cannot be sniffed is left to the record reader, which names its
/// fault).
fn raw_log_source(source: &Source) -> Option<(&std::path::Path, bool, Option<&str>)> {
    match source {
        Source::ReplayLog {
            path,
            allow_non_finite,
            topic,
        } => Some((path, *allow_non_finite, topic.as_deref())),
        Source::Replay(path) | Source::ReplayLenient(path) => {
            let kind = sniff_path(path).ok()?;
            let lenient = matches!(source, Source::ReplayLenient(_));
            kind.is_raw_log().then_some((path.as_path(), lenient, None))
        }
        Source::Simulated { .. } => None,
    }
}

/// A file's kind by its header (`None`: it cannot be read or its header is none of
/// the known ones), for a command line that must know before it configures.
pub fn replay_kind(path: &std::path::Path) -> Option<FileKind> {
    sniff_path(path).ok()
}

fn source_table(cfg: &PublisherConfig) -> Result<(SampleTable, u64), PublishError> {
    match &cfg.source {
        Source::Simulated { seed, thermal } => {
            let by_time = cfg
                .duration
                .filter(|_| cfg.rate_hz > 0.0)
                .map(|d| (d.as_secs_f64() * cfg.rate_hz).ceil() as u64);
            let total = match (cfg.samples, by_time) {
                (Some(a), Some(b)) => a.min(b),
                (Some(a), None) => a,
                (None, Some(b)) => b,
                (None, None) => u64::MAX,
            };
            let len = total.clamp(BATCH_CAPACITY as u64, MAX_TABLE as u64) as usize;
            let table = match thermal {
                None => SampleTable::simulated(len, cfg.rate_hz, *seed),
                Some(ramp) => {
                    let unit = ThermalTruth::default_unit();
                    SampleTable::simulated_thermal(len, cfg.rate_hz, *seed, ramp, |t| unit.at(t))
                }
            };
            Ok((table, u64::MAX))
        }
        Source::ReplayLog { path, .. } | Source::Replay(path) | Source::ReplayLenient(path) => {
            let table = if matches!(cfg.source, Source::Replay(_)) {
                SampleTable::from_record(path)?
            } else {
                SampleTable::from_record_lenient(path)?
            };
            let once = table.len() as u64;
            Ok((
                table,
                if cfg.samples.is_some() {
                    u64::MAX
                } else {
                    once
                },
            ))
        }
    }
}

/// Stream until a limit, the end of a replay, or a stop request; then send the
/// end-of-stream marker and return what was done.
pub fn publish(cfg: &PublisherConfig) -> Result<PublisherSummary, PublishError> {
    validate(cfg)?;
    let (table, limit, log) = build_table(cfg)?;
    if let Some(report) = &log {
        warn_of_gaps(report);
    }
    let instance = role::open(&cfg.instance, "publish", cfg.core)?;
    let services = &instance.services;
    clock::tighten_timer_slack();
    let nice = cfg.nice.map(clock::set_nice);
    refuse_second_publisher(cfg, services)?;
    // Listening before the port exists: no reader can say ready unheard.
    let ready = ReadyWait::open(services).map_err(SetupError::from)?;
    let publisher = services.raw_publisher().map_err(SetupError::from)?;
    let notifier = services.raw_notifier().map_err(SetupError::from)?;
    wait_for_subscribers(cfg, services)?;
    let ready = ready.wait(services, READY_TIMEOUT);
    warn_not_ready(&ready);

    // Lead time so that the first deadline is not already late.
    let start_ns = clock::now_ns() + 1_000_000;
    let end_ns = cfg
        .duration
        .map_or(u64::MAX, |d| start_ns.saturating_add(d.as_nanos() as u64));
    let (mut pacer, header) = schedule(cfg, &table, log.as_ref(), start_ns)?;
    let rate_hz = header.rate_hz;
    let mut summary = PublisherSummary {
        stream_id: header.stream_id,
        rate_hz,
        replay_log: log,
        batch: cfg.batch,
        pacing: pacer.name().to_string(),
        core: cfg.core,
        nice,
        ready,
        ..Default::default()
    };
    let batch = cfg.batch as u64;
    let mut seq: u64 = 0;
    while seq < limit && !signals::stop_requested() {
        let n = batch.min(limit - seq);
        // The duration bounds the wall time too: a publisher behind its schedule
        // stops at the end instead of publishing the rest late.
        let now = clock::now_ns();
        if pacer.deadline(seq, n) >= end_ns || now >= end_ns {
            break;
        }
        let next_n = batch.min(limit.saturating_sub(seq + n)).max(1);
        let slot = pacer.wait(seq, n, next_n, now);
        if signals::stop_requested() {
            break;
        }
        let Ok(sample) = publisher.loan_uninit() else {
            summary.send_failures += 1;
            continue;
        };
        let mut sample = fill_batch(sample, &table, &pacer, seq, n as usize, header);
        let subscribers = services.raw_subscribers();
        let publish_ns = clock::now_ns();
        sample.payload_mut().header.publish_ns = publish_ns;
        match sample.send() {
            Ok(delivered) => summary.count_sent(n, subscribers, delivered, publish_ns),
            Err(_) => summary.send_failures += 1,
        }
        services.name_missed_subscribers();
        let _ = notifier.notify();
        summary.count_lateness(pacer.after_send(slot, publish_ns));
        seq += n;
    }
    summary.stopped_by_signal = signals::stop_requested();
    summary.undelivered_by_subscriber = services.raw_undelivered_by_subscriber();
    summary.end_of_stream_delivered = role::deliver_to_all(
        services,
        || services.raw_subscribers(),
        || role::send_raw_end_marker(&publisher, header, seq),
    );
    let _ = notifier.notify();
    role::linger(|| services.raw_subscribers());
    Ok(summary)
}

/// The pacer of the stream (the file's times for a raw log, the rate otherwise) and
/// the header every batch starts from.
fn schedule(
    cfg: &PublisherConfig,
    table: &SampleTable,
    log: Option<&LogReport>,
    start_ns: u64,
) -> Result<(Pacer, RawHeader), PublishError> {
    let (pacer, rate_hz, flags) = match log {
        Some(report) => (
            Pacer::for_times(
                cfg.pacing,
                &table.time_ns,
                cfg.speed,
                report.rate_hz(),
                cfg.batch,
                start_ns,
            ),
            report.rate_hz() * cfg.speed,
            FLAG_FILE_TIME,
        ),
        None => (
            Pacer::new(cfg.pacing, cfg.rate_hz, cfg.batch, start_ns),
            cfg.rate_hz,
            0,
        ),
    };
    let pacer = pacer.map_err(PublishError::Timer)?;
    let header = RawHeader {
        stream_id: role::new_stream_id(),
        rate_hz,
        // The values' units travel with them (SI from an EuRoC CSV or MCAP file).
        flags: flags | table.units.flag(),
        ..RawHeader::default()
    };
    Ok((pacer, header))
}

/// Say where a replayed log has gaps (the summary lists them too).
fn warn_of_gaps(report: &LogReport) {
    let gaps = &report.gaps;
    if gaps.gaps == 0 {
        return;
    }
    // An MCAP gap is placed by its message's index, a CSV one by its line.
    let place = match report.kind {
        FileKind::Mcap => "message",
        _ => "line",
    };
    let first: Vec<String> = gaps
        .first
        .iter()
        .map(|g| format!("{place} {} ({} ns)", g.line, g.interval_ns))
        .collect();
    tracing::warn!(
        "the log has {} gap(s) longer than {} median periods of {} ns; the first at {}",
        gaps.gaps,
        crate::raw_log::GAP_FACTOR,
        gaps.median_period_ns,
        first.join(", ")
    );
}

/// Longest wait for the mimu readers' ready after they subscribed ([`crate::pipeline::ready`]):
/// mapping a segment takes ~130 ms on this machine, seconds on a loaded one.
pub const READY_TIMEOUT: Duration = Duration::from_secs(3);

/// Say which readers the stream starts without.
fn warn_not_ready(ready: &ReadyWaited) {
    if !ready.not_ready.is_empty() {
        tracing::warn!(
            "streaming without the ready of {} after {:.0} ms: its first messages may \
             wait while it maps the stream's shared memory",
            ready.not_ready.join(", "),
            ready.waited_ms
        );
    }
}

/// One publisher per instance: a second one would interleave two streams.
fn refuse_second_publisher(cfg: &PublisherConfig, services: &Services) -> Result<(), PublishError> {
    match services.raw_publishers() {
        0 => Ok(()),
        _ => Err(PublishError::AlreadyPublishing {
            service: crate::wire::raw_service_name(&cfg.instance),
        }),
    }
}

/// Wait until the subscribers `cfg` asks for are there ([`role::wait_for_subscribers`]).
fn wait_for_subscribers(cfg: &PublisherConfig, services: &Services) -> Result<(), PublishError> {
    Ok(role::wait_for_subscribers(
        services,
        &cfg.instance,
        cfg.wait_subscribers,
        cfg.wait_corrected_subscribers,
        cfg.wait_timeout,
    )?)
}

type RawUninit = iceoryx2::sample_mut_uninit::SampleMutUninit<
    crate::pipeline::service::Ipc,
    std::mem::MaybeUninit<RawBatch>,
    (),
>;
type RawInit = iceoryx2::sample_mut::SampleMut<crate::pipeline::service::Ipc, RawBatch, ()>;

/// Samples `seq .. seq + n` of the stream (the table, looped) and their sampling
/// times in a loaned batch, with `header` completed by sequence and count.
fn fill_batch(
    mut sample: RawUninit,
    table: &SampleTable,
    pacer: &Pacer,
    seq: u64,
    n: usize,
    header: RawHeader,
) -> RawInit {
    let b: *mut RawBatch = sample.payload_mut().as_mut_ptr();
    // SAFETY: `b` points to a loaned, exclusively owned RawBatch in the shared
    // segment. Writes go through raw pointers to the first `n` elements only.
    // `assume_init` below is sound because every field is an integer or float
    // array (valid for any bit pattern) and the segment's bytes are initialised:
    // the OS zero-fills the shared memory and it is only ever written with such
    // values.
    unsafe {
        let times = addr_of_mut!((*b).sample_ns) as *mut u64;
        let first = (seq % table.len() as u64) as usize;
        if table.time_ns.is_empty() {
            // Read only here: an unpaced stream stamps its samples with the fill time.
            pacer.fill_times(
                seq,
                std::slice::from_raw_parts_mut(times, n),
                clock::now_ns(),
            );
        } else {
            copy_looped(&table.time_ns, first, times, n);
        }
        for k in 0..3 {
            copy_looped(
                &table.gyro[k],
                first,
                addr_of_mut!((*b).gyro_raw[k]) as *mut f32,
                n,
            );
            copy_looped(
                &table.accel[k],
                first,
                addr_of_mut!((*b).accel_raw[k]) as *mut f32,
                n,
            );
        }
        let mut flags = header.flags;
        if !table.temp_c.is_empty() {
            copy_looped(
                &table.temp_c,
                first,
                addr_of_mut!((*b).temp_c) as *mut f32,
                n,
            );
            flags |= FLAG_TEMPERATURE;
        }
        addr_of_mut!((*b).header).write(RawHeader {
            first_seq: seq,
            count: n as u32,
            flags,
            ..header
        });
        sample.assume_init()
    }
}

/// Copy `n` values of `column` from index `first` on, wrapping around to its start.
///
/// # Safety
/// `out` must be valid for `n` writes and not overlap `column`.
unsafe fn copy_looped<T: Copy>(column: &[T], first: usize, out: *mut T, n: usize) {
    let head = n.min(column.len() - first);
    // SAFETY: the caller's contract; the reads stay inside `column`.
    unsafe {
        std::ptr::copy_nonoverlapping(column[first..].as_ptr(), out, head);
        let mut done = head;
        while done < n {
            let m = (n - done).min(column.len());
            std::ptr::copy_nonoverlapping(column.as_ptr(), out.add(done), m);
            done += m;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn jobs_without_a_speed_keep_working_and_a_log_job_round_trips() {
        // A job as `mimu run` wrote it before the speed existed: real time.
        let mut old = serde_json::to_value(PublisherConfig::new("a")).unwrap();
        old.as_object_mut().unwrap().remove("speed");
        let back: PublisherConfig = serde_json::from_value(old).unwrap();
        assert_eq!(back, PublisherConfig::new("a"));
        let log = PublisherConfig {
            source: Source::ReplayLog {
                path: "imu.csv".into(),
                allow_non_finite: false,
                topic: None,
            },
            rate_hz: 0.0,
            speed: 10.0,
            ..PublisherConfig::new("a")
        };
        let text = serde_json::to_string(&log).unwrap();
        assert!(text.contains(r#""replay-log":{"path":"imu.csv""#), "{text}");
        assert_eq!(serde_json::from_str::<PublisherConfig>(&text).unwrap(), log);
    }

    #[test]
    fn a_speed_must_be_finite_and_not_negative() {
        for speed in [-1.0, f64::NAN, f64::INFINITY] {
            let cfg = PublisherConfig {
                speed,
                ..PublisherConfig::new("a")
            };
            assert!(
                matches!(validate(&cfg), Err(PublishError::Speed { .. })),
                "{speed}"
            );
        }
        let unpaced = PublisherConfig {
            speed: 0.0,
            ..PublisherConfig::new("a")
        };
        assert!(validate(&unpaced).is_ok());
    }
}
