//! The final report of each role, written as JSON when it stops (`--summary PATH`) and
//! read by the orchestrator. Counts are samples unless a name says messages.

use crate::pipeline::delivery::SubscriberDelivery;
use crate::pipeline::fault::{when, DeliveryFault, Fault, Reader, SequenceFault, ValueFault};
use crate::pipeline::histograms::Percentiles;
use crate::pipeline::stream_check::StreamFaultCounts;
use serde::{de::DeserializeOwned, Deserialize, Serialize};
use std::path::{Path, PathBuf};
use thiserror::Error;

/// What the publisher did.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct PublisherSummary {
    /// Stream identifier in every header.
    pub stream_id: u64,
    /// Samples handed to iceoryx2 without error.
    pub samples_published: u64,
    /// Messages handed to iceoryx2 without error.
    pub messages_published: u64,
    /// Sum over messages of the subscribers (counted when the message was sent) that did
    /// not get it because their queue was full: the publisher never blocks.
    pub undelivered_messages: u64,
    /// The same, per subscriber that missed a message (see [`crate::pipeline::delivery`]).
    #[serde(default)]
    pub undelivered_by_subscriber: Vec<SubscriberDelivery>,
    /// Messages that could not be loaned or sent (not published, not counted above).
    pub send_failures: u64,
    /// Batches published more than one batch period after their deadline.
    pub late_batches: u64,
    /// Largest lateness of a batch against its deadline, ns.
    pub max_late_ns: u64,
    /// Pauses taken while catching up after a stall (see `publisher::CatchUp`).
    #[serde(default)]
    pub catch_up_pauses: u64,
    /// Nominal rate, Hz (0: unpaced).
    #[serde(with = "crate::json_float")]
    pub rate_hz: f64,
    /// Samples per message.
    pub batch: usize,
    /// The resolved pacing (`sleep`, `spin`, `yield`, `burst`) or `unpaced`.
    pub pacing: String,
    /// Core the publisher was pinned to.
    pub core: Option<usize>,
    /// Nice value it ran at (`None`: not changed).
    #[serde(default)]
    pub nice: Option<i32>,
    /// First and last publish time, `CLOCK_MONOTONIC` ns.
    pub first_publish_ns: u64,
    /// See `first_publish_ns`.
    pub last_publish_ns: u64,
    /// Whether the end-of-stream marker reached every subscriber.
    pub end_of_stream_delivered: bool,
    /// Whether a signal stopped the stream early.
    pub stopped_by_signal: bool,
    /// A replayed raw log: its kind, samples, time span and gaps.
    #[serde(default)]
    pub replay_log: Option<crate::raw_log::LogReport>,
    /// Whether its process locked its memory (`memory::lock_all`; set by the `mimu`
    /// command, since locking is a decision for the whole process).
    #[serde(default)]
    pub memory_locked: bool,
    /// The wait for the mimu readers' ready before the first batch
    /// ([`crate::pipeline::ready`]).
    #[serde(default)]
    pub ready: crate::pipeline::ready::ReadyWaited,
}

impl PublisherSummary {
    /// Count a message of `samples` handed to iceoryx2 at `publish_ns` while
    /// `subscribers` were connected, of whom `delivered` got it.
    pub(crate) fn count_sent(
        &mut self,
        samples: u64,
        subscribers: usize,
        delivered: usize,
        publish_ns: u64,
    ) {
        self.undelivered_messages += subscribers.saturating_sub(delivered) as u64;
        self.samples_published += samples;
        self.messages_published += 1;
        if self.first_publish_ns == 0 {
            self.first_publish_ns = publish_ns;
        }
        self.last_publish_ns = publish_ns;
    }

    /// Count how late a message went out.
    pub(crate) fn count_lateness(&mut self, l: crate::pipeline::pacing::Lateness) {
        self.max_late_ns = self.max_late_ns.max(l.late_ns);
        self.late_batches += l.behind as u64;
        self.catch_up_pauses += l.paused as u64;
    }
}

/// A run of corrected samples made with one set of coefficients.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct CoeffsSpan {
    /// `Coefficients::id`, hex (0: a relay).
    pub id: String,
    /// The same, as a number (for comparisons; not written).
    #[serde(skip)]
    pub id_value: u64,
    /// Sequence number of the span's first sample.
    pub first_seq: u64,
    /// Samples in the span.
    pub samples: u64,
}

/// What the compensator did.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct CompensatorSummary {
    /// Method name.
    pub method: String,
    /// Id of the coefficients in use at the end (hex; `Coefficients::id`).
    #[serde(default)]
    pub coeffs_id: String,
    /// Coefficient reloads done (SIGHUP).
    #[serde(default)]
    pub reloads: u64,
    /// Coefficient reloads refused (the file was bad; the old coefficients kept).
    #[serde(default)]
    pub reloads_refused: u64,
    /// Instruction set of the kernel.
    pub isa: String,
    /// `tsc` or `clock_monotonic`.
    pub timer_source: String,
    /// Subtracted timer overhead per timed region, ns.
    pub timer_overhead_ns: u32,
    /// Raw samples received.
    pub samples_received: u64,
    /// Raw messages received.
    pub messages_received: u64,
    /// Corrected samples published.
    pub samples_published: u64,
    /// Raw samples missing in the sequence the compensator saw (after its first).
    pub raw_samples_lost: u64,
    /// Gaps in that sequence.
    pub raw_gaps: u64,
    /// Raw messages behind the sequence already received (not compensated twice).
    #[serde(default)]
    pub out_of_order_messages: u64,
    /// Times a new raw stream followed the end of the last one (a restarted
    /// publisher).
    #[serde(default)]
    pub stream_restarts: u64,
    /// Raw messages refused (malformed, interleaved, implausible) and raw streams cut
    /// short by a dead publisher (`pipeline::stream_check`); none was compensated.
    #[serde(flatten)]
    pub stream_faults: StreamFaultCounts,
    /// As `PublisherSummary::undelivered_messages`, for the corrected service.
    pub undelivered_messages: u64,
    /// The same, per subscriber that missed a message (see [`crate::pipeline::delivery`]).
    #[serde(default)]
    pub undelivered_by_subscriber: Vec<SubscriberDelivery>,
    /// Batches that could not be loaned or sent.
    pub send_failures: u64,
    /// Samples with a status bit set.
    pub flagged_samples: u64,
    /// Raw samples refused, not compensated, because their units (SI or the sensor's,
    /// `wire::FLAG_SI_UNITS`) are not those the coefficients take.
    #[serde(default)]
    pub units_refused_samples: u64,
    /// `spin`, `event` or `yield`.
    pub wait: String,
    /// Core it was pinned to.
    pub core: Option<usize>,
    /// Whether it saw the end of the stream.
    pub end_of_stream_seen: bool,
    /// Whether a signal stopped it.
    pub stopped_by_signal: bool,
    /// Whether its process locked its memory (`memory::lock_all`; set by the `mimu`
    /// command, since locking is a decision for the whole process).
    #[serde(default)]
    pub memory_locked: bool,
    /// Every method's kernel time on each message (`CompensatorConfig::paired`).
    #[serde(default)]
    pub paired: Option<crate::pipeline::paired::PairedTimes>,
    /// Scheduling gaps of the compensator's core while it busy-polled (`spin` only).
    #[serde(default)]
    pub idle_gaps: Option<crate::pipeline::paired::GapCounts>,
}

/// Largest differences of the corrected output from the f64 recomputation.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct MaxAbsError {
    /// Angular rate, rad/s.
    #[serde(with = "crate::json_float")]
    pub gyro_rad_s: f64,
    /// Specific force, m/s².
    #[serde(with = "crate::json_float")]
    pub accel_m_s2: f64,
}

/// Why corrected samples the monitor was asked to compare were not compared, in
/// samples. Each batch is counted under one reason, the first that applies in this
/// order.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct UnverifiedCounts {
    /// The batch was made with coefficients other than the monitor's (also counted in
    /// `foreign_coeffs_samples`).
    pub foreign_coefficients: u64,
    /// The corrected header names no method this monitor knows.
    pub unknown_method: u64,
    /// Its raw twin reached the monitor but was released before the corrected batch
    /// came: the monitor holds at most `monitor::RAW_HOLD` raw batches ahead of the
    /// corrected stream, and reads further ahead only when no compensator is alive
    /// (to see the raw end marker).
    pub raw_twin_released: u64,
    /// Its raw twin never reached the monitor: the monitor's raw queue was full (the
    /// raw publisher counts it as not delivered to `monitor (pid N)`), the monitor
    /// subscribed to the raw stream after it was sent, or it was refused (counted in
    /// `raw_stream_faults`).
    pub raw_twin_not_received: u64,
}

impl UnverifiedCounts {
    /// The reasons as `name count` pairs, the non-zero ones only.
    pub fn describe(&self) -> String {
        let parts = [
            ("raw twin not received", self.raw_twin_not_received),
            ("raw twin released early", self.raw_twin_released),
            ("foreign coefficients", self.foreign_coefficients),
            ("unknown method", self.unknown_method),
        ];
        parts
            .iter()
            .filter(|(_, n)| *n > 0)
            .map(|(what, n)| format!("{what} {n}"))
            .collect::<Vec<_>>()
            .join(", ")
    }
}

/// Samples per status bit.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct StatusCounts {
    /// Gyro saturated.
    pub saturated_gyro: u64,
    /// Accel saturated.
    pub saturated_accel: u64,
    /// Gyro not finite.
    pub non_finite_gyro: u64,
    /// Accel not finite.
    pub non_finite_accel: u64,
}

/// What the monitor saw.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct MonitorSummary {
    /// Method of the corrected stream (from the headers).
    pub method: Option<String>,
    /// Corrected samples received.
    pub samples_received: u64,
    /// Corrected messages received.
    pub messages_received: u64,
    /// Sequence numbers from 0 to the end of the stream that never arrived: gaps,
    /// samples before the first received and after the last (when the end of the
    /// stream was seen).
    pub samples_lost: u64,
    /// Separate runs of missing sequence numbers.
    pub gaps: u64,
    /// Largest single gap, samples.
    pub largest_gap: u64,
    /// Messages whose sequence went backwards (duplicates or reordering).
    pub out_of_order_messages: u64,
    /// Samples the stream published, from its end marker.
    pub stream_samples: Option<u64>,
    /// Raw samples received (for the reference).
    pub raw_samples_received: u64,
    /// Corrected samples compared with the f64 reference.
    pub verified_samples: u64,
    /// Corrected samples of batches `--verify-every` asked to compare that could not be
    /// compared (the sum of `unverified`).
    pub unverified_samples: u64,
    /// `unverified_samples` by reason.
    #[serde(default)]
    pub unverified: UnverifiedCounts,
    /// Corrected samples of the batches `--verify-every N` (N > 1) leaves out: in-order
    /// samples received = `verified_samples + unverified_samples + skipped_samples`.
    #[serde(default)]
    pub skipped_samples: u64,
    /// One batch in this many was to be compared (`--verify-every`; 0: none).
    #[serde(default)]
    pub verify_every: u64,
    /// Whether unverified samples are accepted (`--allow-unverified`): they are still
    /// counted, but are no fault.
    #[serde(default)]
    pub unverified_allowed: bool,
    /// Corrected samples whose values differ from their raw twin's recomputation by
    /// more than f32 precision allows.
    pub mismatched_samples: u64,
    /// Largest difference from the reference over good (unflagged) samples.
    pub max_abs_error_vs_reference: MaxAbsError,
    /// Largest error divided by f32 ε times the magnitude of the computation
    /// (`Σ |K_ij N_j| + |b_i|`): the condition-aware f32 rounding bound. Below ~10 is
    /// f32 rounding; above `monitor::MISMATCH_EPS` a sample counts as mismatched.
    #[serde(with = "crate::json_float")]
    pub max_error_f32_eps: f64,
    /// Samples per status bit.
    pub status: StatusCounts,
    /// Percentiles per histogram tag (ns; `kernel_ps_per_sample` in ps).
    pub histograms: std::collections::BTreeMap<String, Percentiles>,
    /// The compensator's busy and kernel time from the corrected headers.
    #[serde(default)]
    pub compensator_load: crate::pipeline::monitor::CompensatorLoad,
    /// Timer overhead the compensator subtracted, ns.
    pub timer_overhead_ns: u32,
    /// The interval log written.
    pub hlog: Option<PathBuf>,
    /// `spin`, `event` or `yield`.
    pub wait: String,
    /// Core it was pinned to.
    pub core: Option<usize>,
    /// Times a new stream id followed the end of the last one (a restarted
    /// publisher).
    pub stream_restarts: u64,
    /// Corrected messages refused (malformed, interleaved, implausible) and streams
    /// cut short by a dead publisher (`pipeline::stream_check`).
    #[serde(flatten)]
    pub stream_faults: StreamFaultCounts,
    /// Most raw publishers alive at once while the monitor ran (looked at every
    /// 200 ms, dead ones cleaned up first): more than 1 is two publishers on one
    /// instance, a fault even when their streams did not reach the monitor
    /// interleaved.
    #[serde(default)]
    pub concurrent_raw_publishers: u64,
    /// The same for the corrected service (two compensators).
    #[serde(default)]
    pub concurrent_corrected_publishers: u64,
    /// The same faults of the raw stream the monitor reads for its reference (its
    /// malformed raw messages are not counted in `raw_samples_received`).
    #[serde(default)]
    pub raw_stream_faults: StreamFaultCounts,
    /// The coefficients that made the stream, in order: one span per id (at most 16).
    #[serde(default)]
    pub coeffs: Vec<CoeffsSpan>,
    /// Changes of coefficients in the stream (a compensator reloading its file).
    #[serde(default)]
    pub coeffs_switches: u64,
    /// Samples made with coefficients the monitor's own source does not give (not
    /// checked; a fault: the two were given different coefficient files).
    #[serde(default)]
    pub foreign_coeffs_samples: u64,
    /// With `foreign_coeffs_samples`: the last such id, hex.
    #[serde(default)]
    pub foreign_coeffs_id: String,
    /// With `foreign_coeffs_samples`: the id of the monitor's coefficients, hex.
    #[serde(default)]
    pub monitor_coeffs_id: String,
    /// Whether the corrected end-of-stream marker arrived.
    pub end_of_stream_seen: bool,
    /// Whether a signal stopped it.
    pub stopped_by_signal: bool,
    /// Whether its process locked its memory (`memory::lock_all`; set by the `mimu`
    /// command, since locking is a decision for the whole process).
    #[serde(default)]
    pub memory_locked: bool,
    /// Scheduling gaps of the monitor's core: gaps in its busy-poll loop while idle
    /// (`wait` `spin` only; `None` otherwise).
    #[serde(default)]
    pub idle_gaps: Option<crate::pipeline::paired::GapCounts>,
}

/// Errors writing or reading a summary.
#[derive(Debug, Error)]
pub enum SummaryError {
    /// File I/O.
    #[error("{path}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// Not the expected JSON.
    #[error("{path}")]
    Json {
        /// The file.
        path: PathBuf,
        /// The parse error.
        source: serde_json::Error,
    },
}

/// Write a summary atomically (a reader never sees half a file).
pub fn write<T: Serialize>(path: &Path, value: &T) -> Result<(), SummaryError> {
    let text = serde_json::to_vec_pretty(value).map_err(|source| SummaryError::Json {
        path: path.to_path_buf(),
        source,
    })?;
    crate::atomic_file::write_atomic(path, &text).map_err(|source| SummaryError::Io {
        path: path.to_path_buf(),
        source,
    })
}

/// Read a summary.
pub fn read<T: DeserializeOwned>(path: &Path) -> Result<T, SummaryError> {
    let text = std::fs::read(path).map_err(|source| SummaryError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    serde_json::from_slice(&text).map_err(|source| SummaryError::Json {
        path: path.to_path_buf(),
        source,
    })
}

/// What went wrong in a stream, as faults a user can act on; empty for a clean stream.
/// The command line exits non-zero when a role's list is not empty (unless told to
/// allow loss, which does not excuse [`StreamFaults::untrusted`] streams).
pub trait StreamFaults {
    /// The faults, typed, in the order they are reported.
    fn fault_list(&self) -> Vec<Fault>;

    /// One sentence per fault ([`Fault`]'s `Display`).
    fn faults(&self) -> Vec<String> {
        self.fault_list().iter().map(Fault::to_string).collect()
    }

    /// Whether the stream was not what its publisher sent (messages refused as
    /// malformed, interleaved or implausible; a publisher lost; two publishers at
    /// once): a fault `--allow-loss` does not excuse.
    fn untrusted(&self) -> bool {
        false
    }
}

/// One fault per subscriber that missed `stream` messages (its queue was full), and
/// one for the misses iceoryx2 could not attribute.
pub(crate) fn undelivered_faults(
    stream: &str,
    total: u64,
    by_subscriber: &[SubscriberDelivery],
    f: &mut Vec<Fault>,
) {
    for s in by_subscriber {
        f.push(Fault::Delivery(DeliveryFault::Undelivered {
            stream: stream.to_string(),
            messages: s.undelivered_messages,
            subscriber: s.subscriber.clone(),
        }));
    }
    let rest = crate::pipeline::delivery::unattributed(total, by_subscriber);
    when(f, rest, |messages| DeliveryFault::UndeliveredUnattributed {
        stream: stream.to_string(),
        messages,
    });
}

/// The fault of `messages` that could not be loaned or sent, if any.
fn send_failures(messages: u64, f: &mut Vec<Fault>) {
    when(f, messages, |messages| DeliveryFault::SendFailures {
        messages,
    });
}

impl StreamFaults for PublisherSummary {
    fn fault_list(&self) -> Vec<Fault> {
        let mut f = Vec::new();
        undelivered_faults(
            "raw",
            self.undelivered_messages,
            &self.undelivered_by_subscriber,
            &mut f,
        );
        send_failures(self.send_failures, &mut f);
        f
    }
}

impl StreamFaults for CompensatorSummary {
    fn untrusted(&self) -> bool {
        self.stream_faults.any() || self.units_refused_samples > 0
    }

    fn fault_list(&self) -> Vec<Fault> {
        let mut f = Vec::new();
        let refused = self.units_refused_samples;
        when(&mut f, refused, |samples| ValueFault::UnitsRefused {
            samples,
        });
        when(&mut f, self.raw_samples_lost, |samples| {
            SequenceFault::RawLost {
                samples,
                gaps: self.raw_gaps,
            }
        });
        let behind = self.out_of_order_messages;
        when(&mut f, behind, |messages| SequenceFault::RawBehind {
            messages,
        });
        f.extend(self.stream_faults.fault_list(Reader::Compensator));
        undelivered_faults(
            "corrected",
            self.undelivered_messages,
            &self.undelivered_by_subscriber,
            &mut f,
        );
        send_failures(self.send_failures, &mut f);
        f
    }
}

/// Share of verified samples above which a mismatch means different coefficients,
/// not a numerical fault.
const SYSTEMATIC_MISMATCH: f64 = 0.9;

impl MonitorSummary {
    /// The fault of samples asked to be compared and not compared (foreign
    /// coefficients have their own fault), unless `--allow-unverified`.
    fn unverified_fault(&self) -> Option<Fault> {
        let u = &self.unverified;
        let others = u.unknown_method + u.raw_twin_released + u.raw_twin_not_received;
        if self.unverified_allowed || others == 0 {
            return None;
        }
        Some(Fault::Value(ValueFault::Unverified {
            samples: others,
            received: self.samples_received,
            verify_every: self.verify_every,
            reasons: *u,
        }))
    }

    /// Loss and order of the corrected stream, and the faults of both streams read.
    fn sequence_faults(&self, f: &mut Vec<Fault>) {
        when(f, self.samples_lost, |samples| SequenceFault::Lost {
            samples,
            gaps: self.gaps,
            largest: self.largest_gap,
        });
        when(f, self.out_of_order_messages, |messages| {
            SequenceFault::OutOfOrder {
                messages,
                raw: false,
            }
        });
        f.extend(self.stream_faults.fault_list(Reader::Monitor));
        f.extend(
            self.raw_stream_faults
                .fault_list(Reader::MonitorRawReference),
        );
        // One publisher alive is the normal case: a fault from two.
        let (raw, corrected) = (
            self.concurrent_raw_publishers,
            self.concurrent_corrected_publishers,
        );
        when(f, raw.saturating_sub(1), |_| {
            ValueFault::ConcurrentRawPublishers { alive: raw }
        });
        when(f, corrected.saturating_sub(1), |_| {
            ValueFault::ConcurrentCompensators { alive: corrected }
        });
    }

    /// The faults of the values: not verified, other coefficients, mismatched.
    fn value_faults(&self, f: &mut Vec<Fault>) {
        f.extend(self.unverified_fault());
        when(f, self.foreign_coeffs_samples, |samples| {
            ValueFault::ForeignCoefficients {
                samples,
                stream_coeffs: self.foreign_coeffs_id.clone(),
                monitor_coeffs: self.monitor_coeffs_id.clone(),
            }
        });
        if self.mismatched_samples > 0 {
            let (mismatched, verified) = (self.mismatched_samples, self.verified_samples);
            let share = mismatched as f64 / verified.max(1) as f64;
            f.push(Fault::Value(if share >= SYSTEMATIC_MISMATCH {
                ValueFault::CoefficientsDiffer {
                    mismatched,
                    verified,
                }
            } else {
                ValueFault::Mismatched {
                    mismatched,
                    verified,
                }
            }));
        }
    }
}

impl StreamFaults for MonitorSummary {
    /// Also samples asked to be verified and not verified: `--allow-loss` does not
    /// excuse a sample passed on unchecked, only `--allow-unverified` does.
    fn untrusted(&self) -> bool {
        self.unverified_fault().is_some()
            || self.stream_faults.any()
            || self.raw_stream_faults.any()
            || self.concurrent_raw_publishers > 1
            || self.concurrent_corrected_publishers > 1
    }

    fn fault_list(&self) -> Vec<Fault> {
        let mut f = Vec::new();
        self.sequence_faults(&mut f);
        self.value_faults(&mut f);
        f
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_clean_stream_has_no_faults_and_a_coefficient_mismatch_says_what_to_do() {
        assert!(MonitorSummary::default().fault_list().is_empty());
        let s = MonitorSummary {
            verified_samples: 1000,
            mismatched_samples: 1000,
            ..Default::default()
        };
        let f = s.fault_list();
        assert_eq!(
            f,
            [Fault::Value(ValueFault::CoefficientsDiffer {
                mismatched: 1000,
                verified: 1000
            })]
        );
        assert!(
            f[0].to_string().contains("give both the same --coeffs"),
            "{f:?}"
        );
        // Below the systematic share a mismatch is a numerical fault.
        let few = MonitorSummary {
            mismatched_samples: 899,
            ..s.clone()
        };
        assert!(matches!(
            few.fault_list().as_slice(),
            [Fault::Value(ValueFault::Mismatched {
                mismatched: 899,
                ..
            })]
        ));
        let lost = MonitorSummary {
            samples_lost: 5,
            gaps: 1,
            largest_gap: 5,
            ..Default::default()
        };
        let f = lost.fault_list();
        assert!(matches!(
            f.as_slice(),
            [Fault::Sequence(SequenceFault::Lost {
                samples: 5,
                gaps: 1,
                largest: 5
            })]
        ));
        assert_eq!(f[0].to_string(), "5 sample(s) lost in 1 gap(s) (largest 5)");
        let raw = CompensatorSummary {
            raw_samples_lost: 3,
            raw_gaps: 1,
            ..Default::default()
        };
        assert!(matches!(
            raw.fault_list().as_slice(),
            [Fault::Sequence(SequenceFault::RawLost {
                samples: 3,
                gaps: 1
            })]
        ));
    }

    #[test]
    fn samples_not_verified_are_a_fault_allow_loss_does_not_excuse() {
        let s = MonitorSummary {
            samples_received: 500,
            verified_samples: 380,
            unverified_samples: 120,
            unverified: UnverifiedCounts {
                raw_twin_not_received: 100,
                raw_twin_released: 20,
                ..Default::default()
            },
            verify_every: 1,
            ..Default::default()
        };
        let f = s.fault_list();
        assert!(
            matches!(
                f.as_slice(),
                [Fault::Value(ValueFault::Unverified {
                    samples: 120,
                    received: 500,
                    verify_every: 1,
                    ..
                })]
            ),
            "{f:?}"
        );
        let text = f[0].to_string();
        assert!(
            text.contains("raw twin not received 100, raw twin released early 20")
                && text.contains("--allow-unverified"),
            "{text}"
        );
        assert!(s.untrusted());
        let allowed = MonitorSummary {
            unverified_allowed: true,
            ..s.clone()
        };
        assert!(allowed.fault_list().is_empty() && !allowed.untrusted());
        // Foreign coefficients have their own fault (excused by neither flag).
        let foreign = MonitorSummary {
            unverified_samples: 7,
            unverified: UnverifiedCounts {
                foreign_coefficients: 7,
                ..Default::default()
            },
            foreign_coeffs_samples: 7,
            ..Default::default()
        };
        let f = foreign.fault_list();
        assert!(
            matches!(
                f.as_slice(),
                [Fault::Value(ValueFault::ForeignCoefficients {
                    samples: 7,
                    ..
                })]
            ),
            "{f:?}"
        );
        assert!(!foreign.untrusted());
    }

    #[test]
    fn undelivered_messages_are_one_fault_per_subscriber_and_one_for_the_rest() {
        let p = PublisherSummary {
            undelivered_messages: 5,
            undelivered_by_subscriber: vec![SubscriberDelivery {
                subscriber: "monitor (pid 7)".into(),
                undelivered_messages: 2,
            }],
            send_failures: 1,
            ..Default::default()
        };
        let f = p.fault_list();
        assert!(
            matches!(
                f.as_slice(),
                [
                    Fault::Delivery(DeliveryFault::Undelivered { messages: 2, .. }),
                    Fault::Delivery(DeliveryFault::UndeliveredUnattributed { messages: 3, .. }),
                    Fault::Delivery(DeliveryFault::SendFailures { messages: 1 }),
                ]
            ),
            "{f:?}"
        );
        assert_eq!(
            p.faults()[0],
            "2 raw message(s) not delivered to monitor (pid 7): its queue was full (it \
             reads too slowly or stopped reading)"
        );
    }
}
