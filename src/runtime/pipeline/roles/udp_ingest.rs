//! `mimu publish --udp ADDR:PORT`: a live sensor's datagrams ([`crate::io::udp`]) into
//! `mimu/<instance>/raw`.
//!
//! Each datagram becomes one raw batch (or several, beyond 1024 samples) that keeps the
//! sender's sample numbering (`first_seq` = the datagram's `first_sample`) and sample
//! times (`sample_ns` = its `t_ns`, flagged [`FLAG_FILE_TIME`]: the sender's clock, not
//! this host's). A lost datagram is therefore a gap the compensator and the monitor
//! see, and the datagram sequence numbers count it here too. The stream ends with the
//! sender's end datagram (its samples published first), after `idle_timeout` without
//! datagrams, or on Ctrl-C.
//!
//! What is not believed (each counted, and a fault of the stream that `--allow-loss`
//! does not excuse): datagrams from another address than the first sender's
//! ([`UdpReceiver`]), malformed ones, an end datagram whose total is behind the samples
//! already published (ignored: the stream goes on), and samples whose time is not
//! after the previous published sample's or whose index is not after the previous
//! one's (refused one by one: the raw stream's times increase strictly, as a replay of
//! its recording requires, and the refused samples are gaps downstream).

use crate::io::udp::{DatagramCounts, UdpError, UdpReceiver, UdpSample};
use crate::pipeline::clock;
use crate::pipeline::fault::{when, DeliveryFault, Fault, UdpFault};
use crate::pipeline::role::{self, SetupError};
use crate::pipeline::service::{RawPublisherPort, Services};
use crate::pipeline::signals;
use crate::wire::{RawBatch, RawHeader, BATCH_CAPACITY, FLAG_FILE_TIME};
use serde::{Deserialize, Serialize};
use std::ptr::addr_of_mut;
use std::time::Duration;
use thiserror::Error;

/// Configuration of a UDP ingest.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct UdpIngestConfig {
    /// Instance name.
    pub instance: String,
    /// `ADDR:PORT` to receive on.
    pub listen: String,
    /// Wait until the raw service has this many subscribers before receiving.
    pub wait_subscribers: usize,
    /// Give up waiting for subscribers after this long (`None`: wait).
    pub wait_timeout: Option<Duration>,
    /// End the stream after this long without a datagram, once one came (`None`: only
    /// the sender's end datagram or Ctrl-C ends it).
    pub idle_timeout: Option<Duration>,
    /// Core to pin to.
    pub core: Option<usize>,
}

/// What a UDP ingest did.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct UdpIngestSummary {
    /// Stream identifier in every header.
    pub stream_id: u64,
    /// The datagrams: received, lost (from their sequence numbers), late, malformed.
    pub datagrams: DatagramCounts,
    /// Samples handed to iceoryx2.
    pub samples_published: u64,
    /// Raw messages handed to iceoryx2.
    pub messages_published: u64,
    /// Sum over messages of the subscribers that did not get them (full queue).
    pub undelivered_messages: u64,
    /// The same, per subscriber that missed a message.
    #[serde(default)]
    pub undelivered_by_subscriber: Vec<crate::pipeline::delivery::SubscriberDelivery>,
    /// Messages that could not be loaned or sent.
    pub send_failures: u64,
    /// Samples the sender numbered in all (from its end datagram, or the last seen).
    pub stream_samples: u64,
    /// The stream's sender (`IP:PORT`, the first well-formed datagram's source); none
    /// if nothing arrived.
    #[serde(default)]
    pub sender: Option<String>,
    /// End datagrams whose total (`first_sample + count`) is behind the samples
    /// already published: not obeyed, the stream goes on.
    #[serde(default)]
    pub implausible_ends: u64,
    /// Samples refused because their `t_ns` is not after the previous published
    /// sample's (times going backwards or repeated).
    #[serde(default)]
    pub samples_time_not_increasing: u64,
    /// Samples refused because their index is not after the previous published
    /// sample's (a repeated or overlapping datagram under a new sequence number).
    #[serde(default)]
    pub samples_index_not_increasing: u64,
    /// Whether the sender's end datagram arrived.
    pub end_received: bool,
    /// Whether the end-of-stream marker reached every subscriber.
    pub end_of_stream_delivered: bool,
    /// Whether a signal stopped the stream.
    pub stopped_by_signal: bool,
    /// Whether its process locked its memory (set by the `mimu` command).
    #[serde(default)]
    pub memory_locked: bool,
}

impl UdpIngestSummary {
    /// The faults of the input that are not loss: refused datagrams and samples.
    fn refusals(&self, f: &mut Vec<Fault>) {
        let d = &self.datagrams;
        when(f, d.malformed, |datagrams| UdpFault::Malformed {
            datagrams,
        });
        when(f, d.foreign, |datagrams| UdpFault::Foreign {
            datagrams,
            sender: self.sender.clone(),
        });
        let ends = self.implausible_ends;
        when(f, ends, |datagrams| UdpFault::ImplausibleEnds { datagrams });
        let (time, index) = (
            self.samples_time_not_increasing,
            self.samples_index_not_increasing,
        );
        when(f, time + index, |_| UdpFault::SamplesNotIncreasing {
            time,
            index,
        });
    }
}

impl crate::pipeline::summary::StreamFaults for UdpIngestSummary {
    /// Refused input (malformed or foreign datagrams, implausible ends, samples out of
    /// order): `--allow-loss` does not excuse it, as a refused message elsewhere.
    fn untrusted(&self) -> bool {
        let d = &self.datagrams;
        d.malformed
            + d.foreign
            + self.implausible_ends
            + self.samples_time_not_increasing
            + self.samples_index_not_increasing
            > 0
    }

    fn fault_list(&self) -> Vec<Fault> {
        let (d, mut f) = (&self.datagrams, Vec::new());
        when(&mut f, d.lost, |datagrams| UdpFault::Lost {
            datagrams,
            gaps: d.gaps,
        });
        when(&mut f, d.late, |datagrams| UdpFault::Late { datagrams });
        self.refusals(&mut f);
        crate::pipeline::summary::undelivered_faults(
            "raw",
            self.undelivered_messages,
            &self.undelivered_by_subscriber,
            &mut f,
        );
        when(&mut f, self.send_failures, |messages| {
            DeliveryFault::NotSent { messages }
        });
        f
    }
}

/// Why an ingest failed.
#[derive(Debug, Error)]
pub enum UdpIngestError {
    /// The socket.
    #[error(transparent)]
    Udp(#[from] UdpError),
    /// Pinning or iceoryx2.
    #[error(transparent)]
    Setup(#[from] SetupError),
    /// Another publisher streams on the instance already.
    #[error(
        "another publisher already streams on {service}: stop it, or use another instance name"
    )]
    AlreadyPublishing {
        /// The raw service (`mimu/<instance>/raw`).
        service: String,
    },
    /// The subscribers did not come before `--wait-timeout`.
    #[error(transparent)]
    NoSubscribers(#[from] crate::pipeline::role::NoSubscribers),
}

/// Receive and publish until the sender's end, the idle timeout or a stop request.
pub fn ingest(cfg: &UdpIngestConfig) -> Result<UdpIngestSummary, UdpIngestError> {
    let mut rx = UdpReceiver::bind(&cfg.listen, Duration::from_millis(100))?;
    let instance = role::open(&cfg.instance, "publish-udp", cfg.core)?;
    let services = &instance.services;
    if services.raw_publishers() > 0 {
        return Err(UdpIngestError::AlreadyPublishing {
            service: crate::wire::raw_service_name(&cfg.instance),
        });
    }
    let publisher = services.raw_publisher().map_err(SetupError::from)?;
    let notifier = services.raw_notifier().map_err(SetupError::from)?;
    let wanted = cfg.wait_subscribers;
    role::wait_for_subscribers(services, &cfg.instance, wanted, 0, cfg.wait_timeout)?;
    tracing::info!("receiving datagrams on {}", cfg.listen);
    let header = RawHeader {
        stream_id: role::new_stream_id(),
        flags: FLAG_FILE_TIME,
        ..RawHeader::default()
    };
    let mut s = UdpIngestSummary {
        stream_id: header.stream_id,
        ..Default::default()
    };
    // A socket error ends the stream too, but only after the end marker went out, so
    // the compensator and the monitor still finish with the loss accounted.
    let out = RawOut {
        publisher: &publisher,
        notifier: &notifier,
        services,
        header,
    };
    let failure = receive_all(&mut rx, cfg, &out, &mut s).err();
    s.datagrams = rx.track.counts;
    s.sender = rx.sender().map(|a| a.to_string());
    s.stopped_by_signal = signals::stop_requested();
    s.undelivered_by_subscriber = services.raw_undelivered_by_subscriber();
    s.end_of_stream_delivered = role::deliver_to_all(
        services,
        || services.raw_subscribers(),
        || role::send_raw_end_marker(&publisher, header, s.stream_samples),
    );
    let _ = notifier.notify();
    role::linger(|| services.raw_subscribers());
    match failure {
        Some(e) => Err(e.into()),
        None => Ok(s),
    }
}

/// Where the ingest publishes: the raw service, its event, the stream's header.
struct RawOut<'a> {
    publisher: &'a RawPublisherPort,
    notifier: &'a iceoryx2::port::notifier::Notifier<crate::pipeline::service::Ipc>,
    services: &'a Services,
    header: RawHeader,
}

/// Receive datagrams and publish their samples until the sender's end, the idle
/// timeout, a stop request or a socket error.
fn receive_all(
    rx: &mut UdpReceiver,
    cfg: &UdpIngestConfig,
    out: &RawOut<'_>,
    s: &mut UdpIngestSummary,
) -> Result<(), UdpError> {
    let mut order = SampleOrder::default();
    let mut last_ns: Option<u64> = None;
    while !signals::stop_requested() {
        let Some((h, samples)) = rx.recv()? else {
            let idle = cfg.idle_timeout.map(|t| t.as_nanos() as u64);
            if let (Some(last), Some(idle)) = (last_ns, idle) {
                if clock::now_ns().saturating_sub(last) > idle {
                    break;
                }
            }
            continue;
        };
        last_ns = Some(clock::now_ns());
        let total = h.first_sample + h.count as u64;
        if h.is_end() && total < order.next_index {
            s.implausible_ends += 1;
            tracing::warn!(
                "end datagram {} says {total} samples, but {} were numbered already: ignored",
                h.datagram_seq,
                order.next_index
            );
            continue;
        }
        s.stream_samples = s.stream_samples.max(total);
        for run in order.runs(h.first_sample, samples, s) {
            for (i, chunk) in samples[run.clone()].chunks(BATCH_CAPACITY).enumerate() {
                let first = h.first_sample + (run.start + i * BATCH_CAPACITY) as u64;
                publish_chunk(out.publisher, out.services, out.header, first, chunk, s);
            }
        }
        let _ = out.notifier.notify();
        if h.is_end() {
            s.end_received = true;
            break;
        }
    }
    Ok(())
}

/// The order the raw stream keeps: every published sample's index and time after the
/// previous one's.
#[derive(Debug, Default)]
struct SampleOrder {
    /// The index after the last published sample's (0 before any).
    next_index: u64,
    /// The last published sample's `t_ns`.
    last_t_ns: Option<u64>,
}

impl SampleOrder {
    /// The runs of a datagram's samples (`first` the index of `samples[0]`) to publish:
    /// the samples whose index and time increase, in runs of consecutive ones; the
    /// others are counted in `s` and left out.
    fn runs(
        &mut self,
        first: u64,
        samples: &[UdpSample],
        s: &mut UdpIngestSummary,
    ) -> Vec<std::ops::Range<usize>> {
        let mut runs: Vec<std::ops::Range<usize>> = Vec::new();
        for (j, x) in samples.iter().enumerate() {
            let index = first + j as u64;
            if index < self.next_index {
                s.samples_index_not_increasing += 1;
                continue;
            }
            if self.last_t_ns.is_some_and(|t| x.t_ns <= t) {
                s.samples_time_not_increasing += 1;
                continue;
            }
            (self.next_index, self.last_t_ns) = (index + 1, Some(x.t_ns));
            match runs.last_mut() {
                Some(r) if r.end == j => r.end = j + 1,
                _ => runs.push(j..j + 1),
            }
        }
        runs
    }
}

fn publish_chunk(
    publisher: &RawPublisherPort,
    services: &Services,
    header: RawHeader,
    first: u64,
    chunk: &[UdpSample],
    s: &mut UdpIngestSummary,
) {
    let Ok(mut sample) = publisher.loan_uninit() else {
        s.send_failures += 1;
        return;
    };
    let n = chunk.len();
    let b: *mut RawBatch = sample.payload_mut().as_mut_ptr();
    // SAFETY: `b` points to a loaned, exclusively owned RawBatch; only the first `n`
    // (≤ BATCH_CAPACITY) elements of each array and the header are written, through
    // raw pointers. The segment's bytes are initialised (zero-filled shared memory,
    // only ever written with integers and floats, valid for any bit pattern), which
    // makes `assume_init` sound.
    let mut sample = unsafe {
        for (i, x) in chunk.iter().enumerate() {
            addr_of_mut!((*b).sample_ns[i]).write(x.t_ns);
            for k in 0..3 {
                addr_of_mut!((*b).gyro_raw[k][i]).write(x.gyro[k]);
                addr_of_mut!((*b).accel_raw[k][i]).write(x.accel[k]);
            }
        }
        addr_of_mut!((*b).header).write(RawHeader {
            first_seq: first,
            count: n as u32,
            ..header
        });
        sample.assume_init()
    };
    let subscribers = services.raw_subscribers();
    sample.payload_mut().header.publish_ns = clock::now_ns();
    match sample.send() {
        Ok(delivered) => {
            s.undelivered_messages += subscribers.saturating_sub(delivered) as u64;
            s.samples_published += n as u64;
            services.name_missed_subscribers();
            s.messages_published += 1;
        }
        Err(_) => s.send_failures += 1,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn at(times: &[u64]) -> Vec<UdpSample> {
        times
            .iter()
            .map(|&t_ns| UdpSample {
                t_ns,
                ..Default::default()
            })
            .collect()
    }

    #[test]
    fn samples_whose_time_or_index_does_not_increase_are_left_out_and_counted() {
        let mut order = SampleOrder::default();
        let mut s = UdpIngestSummary::default();
        // Sample 2 goes back in time, sample 4 repeats sample 3's time.
        let runs = order.runs(0, &at(&[10, 20, 15, 30, 30, 40]), &mut s);
        assert_eq!(runs, vec![0..2, 3..4, 5..6]);
        assert_eq!(s.samples_time_not_increasing, 2);
        // The next datagram overlaps the last two indexes (4 and 5).
        let runs = order.runs(4, &at(&[50, 60, 70, 80]), &mut s);
        assert_eq!(runs, vec![2..4]);
        assert_eq!(s.samples_index_not_increasing, 2);
        assert_eq!(order.next_index, 8);
        // A gap in the indexes is loss, not disorder: accepted.
        let runs = order.runs(20, &at(&[90]), &mut s);
        assert_eq!(
            (runs.len(), runs[0].clone(), order.next_index),
            (1, 0..1, 21)
        );
        use crate::pipeline::summary::StreamFaults;
        assert!(s.untrusted());
        let f = s.fault_list();
        assert!(
            matches!(
                f.as_slice(),
                [Fault::Udp(UdpFault::SamplesNotIncreasing {
                    time: 2,
                    index: 2
                })]
            ),
            "{f:?}"
        );
    }
}
