//! What went wrong in a stream, typed: every role's summary (publisher, compensator,
//! monitor, UDP ingest, recorder, bridge, probe) lists its faults as [`Fault`]s
//! carrying the counts, and [`Fault`]'s `Display` is the one place their sentences
//! are worded (`StreamFaults::faults` maps the list to text for the command line).
//!
//! The variants are grouped by what failed: the stream's content as a reader checked
//! it ([`StreamFault`], seen by a [`Reader`]), its sequence ([`SequenceFault`]), its
//! delivery ([`DeliveryFault`]), its values ([`ValueFault`]), a UDP sender's input
//! ([`UdpFault`]) and the Zenoh transport ([`BridgeFault`]).

use crate::pipeline::summary::UnverifiedCounts;
use std::fmt;

/// One fault of a stream, with its counts.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Fault {
    /// Messages a reader refused, or a stream cut short, as every reader counts them
    /// (`pipeline::stream_check`).
    Stream {
        /// Who saw it.
        reader: Reader,
        /// What it saw.
        fault: StreamFault,
    },
    /// Samples or messages missing or out of order.
    Sequence(SequenceFault),
    /// Messages a publisher did not get to a subscriber, or could not send.
    Delivery(DeliveryFault),
    /// Samples whose values cannot be trusted or were not checked.
    Value(ValueFault),
    /// Datagrams of a UDP sender lost or refused.
    Udp(UdpFault),
    /// Messages the Zenoh bridge or its probe refused, and peers it lost.
    Bridge(BridgeFault),
}

impl fmt::Display for Fault {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Fault::Stream { reader, fault } => fault.write(reader, f),
            Fault::Sequence(x) => x.fmt(f),
            Fault::Delivery(x) => x.fmt(f),
            Fault::Value(x) => x.fmt(f),
            Fault::Udp(x) => x.fmt(f),
            Fault::Bridge(x) => x.fmt(f),
        }
    }
}

/// The reader of a stream that saw a [`StreamFault`], as its sentence names it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Reader {
    /// The compensator, of the raw stream.
    Compensator,
    /// The monitor, of the corrected stream.
    Monitor,
    /// The monitor, of the raw stream it reads for its reference.
    MonitorRawReference,
    /// The MCAP recorder, of the corrected stream.
    Recorder,
    /// The MCAP recorder, of the raw stream (`--raw`).
    RecorderRaw,
    /// A bridge, of one of its streams.
    Bridge {
        /// `export` or `import`.
        direction: String,
        /// `corrected` or `raw`.
        stream: String,
    },
    /// The receiving end of the bridge's probe.
    ProbeReceiver,
}

impl fmt::Display for Reader {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Reader::Compensator => f.write_str("compensator"),
            Reader::Monitor => f.write_str("monitor"),
            Reader::MonitorRawReference => f.write_str("monitor's raw reference"),
            Reader::Recorder => f.write_str("recorder"),
            Reader::RecorderRaw => f.write_str("recorder (raw stream)"),
            Reader::Bridge { direction, stream } => write!(f, "bridge {direction} of {stream}"),
            Reader::ProbeReceiver => f.write_str("probe receiver"),
        }
    }
}

/// A fault of a stream other than loss and reordering (`StreamFaultCounts`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum StreamFault {
    /// Messages whose header broke the wire contract; refused.
    Malformed {
        /// Messages.
        messages: u64,
    },
    /// Messages of a second stream while the followed one had not ended; refused.
    Interleaved {
        /// Messages.
        messages: u64,
        /// Their samples.
        samples: u64,
        /// The last foreign `stream_id`.
        stream_id: u64,
    },
    /// Messages whose sequence jumped further than the stream could have sent.
    ImplausibleJumps {
        /// Messages.
        messages: u64,
    },
    /// End markers with an implausible total; ignored.
    ImplausibleEndMarkers {
        /// End markers.
        markers: u64,
    },
    /// Streams that ended without their publisher's end marker.
    PublishersLost {
        /// Streams.
        streams: u64,
    },
}

impl StreamFault {
    fn write(&self, who: &Reader, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            StreamFault::Malformed { messages } => write!(
                f,
                "{messages} malformed message(s) reached the {who} (a header breaking the \
                 wire contract: count, flags or sequence range); refused, not counted as loss"
            ),
            StreamFault::Interleaved {
                messages,
                samples,
                stream_id,
            } => write!(
                f,
                "{messages} message(s) ({samples} samples) of a second stream \
                 {stream_id:016x} interleaved with the stream followed at the {who}: two \
                 publishers on one instance; refused"
            ),
            StreamFault::ImplausibleJumps { messages } => write!(
                f,
                "{messages} message(s) jumped further ahead in the sequence than the stream \
                 can have sent (a faulty or hostile publisher); refused, not counted as loss"
            ),
            StreamFault::ImplausibleEndMarkers { markers } => write!(
                f,
                "{markers} end marker(s) with an implausible total (behind the samples \
                 received or impossibly far ahead); ignored"
            ),
            StreamFault::PublishersLost { streams } => write!(
                f,
                "{streams} stream(s) ended without an end marker: the publisher died; what \
                 it sent after the last sample the {who} accounted for is unknown"
            ),
        }
    }
}

/// Samples or messages missing from a stream or out of its order.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum SequenceFault {
    /// Raw samples missing before the compensator.
    RawLost {
        /// Samples.
        samples: u64,
        /// Gaps.
        gaps: u64,
    },
    /// Raw messages behind the sequence the compensator received.
    RawBehind {
        /// Messages.
        messages: u64,
    },
    /// Corrected samples missing at the monitor.
    Lost {
        /// Samples.
        samples: u64,
        /// Gaps.
        gaps: u64,
        /// The largest gap, samples.
        largest: u64,
    },
    /// Messages out of order at the monitor or the recorder.
    OutOfOrder {
        /// Messages.
        messages: u64,
        /// Whether of the raw stream (the recorder's `--raw` channel).
        raw: bool,
    },
    /// Samples missing before the recorder.
    RecorderLost {
        /// Samples.
        samples: u64,
        /// Gaps.
        gaps: u64,
        /// Whether of the raw stream.
        raw: bool,
    },
    /// Samples the bridge's exporter never got from its local subscriber.
    BridgeExportLost {
        /// `corrected` or `raw`.
        stream: String,
        /// Samples.
        samples: u64,
        /// Gaps.
        gaps: u64,
        /// The bridge's process id (its subscriber's name is `bridge (pid N)`).
        pid: u32,
    },
    /// Samples that did not arrive over Zenoh at the importer.
    BridgeImportLost {
        /// `corrected` or `raw`.
        stream: String,
        /// Samples.
        samples: u64,
        /// Gaps.
        gaps: u64,
        /// The largest gap, samples.
        largest: u64,
    },
    /// Messages out of order at a bridge.
    BridgeOutOfOrder {
        /// Who saw them.
        reader: Reader,
        /// `corrected` or `raw`.
        stream: String,
        /// Messages.
        messages: u64,
    },
}

/// `"raw "` for the raw stream, `""` for the corrected one: how the recorder's
/// sentences name the stream.
fn raw_prefix(raw: bool) -> &'static str {
    if raw {
        "raw "
    } else {
        ""
    }
}

impl fmt::Display for SequenceFault {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        use SequenceFault as S;
        match self {
            S::RawLost { samples, gaps } => write!(
                f,
                "{samples} raw sample(s) lost in {gaps} gap(s) before the compensator"
            ),
            S::RawBehind { messages } => write!(
                f,
                "{messages} raw message(s) out of order (behind the sequence received)"
            ),
            S::Lost {
                samples,
                gaps,
                largest,
            } => write!(
                f,
                "{samples} sample(s) lost in {gaps} gap(s) (largest {largest})"
            ),
            S::OutOfOrder { messages, raw } => write!(
                f,
                "{messages} {}message(s) out of order (two compensators on one instance?)",
                raw_prefix(*raw)
            ),
            S::RecorderLost { samples, gaps, raw } => write!(
                f,
                "{samples} {}sample(s) lost in {gaps} gap(s) before they reached the recorder",
                raw_prefix(*raw)
            ),
            S::BridgeExportLost {
                stream,
                samples,
                gaps,
                pid,
            } => write!(
                f,
                "{samples} {stream} sample(s) in {gaps} gap(s) never reached the bridge's own \
                 subscriber (its queue was full: the local sender counts them as not \
                 delivered to bridge (pid {pid}))"
            ),
            S::BridgeImportLost {
                stream,
                samples,
                gaps,
                largest,
            } => write!(
                f,
                "{samples} {stream} sample(s) in {gaps} gap(s) did not arrive over Zenoh \
                 (largest gap {largest})"
            ),
            S::BridgeOutOfOrder {
                reader,
                stream,
                messages,
            } => out_of_order_at(f, reader, stream, *messages),
        }
    }
}

fn out_of_order_at(
    f: &mut fmt::Formatter<'_>,
    reader: &Reader,
    stream: &str,
    messages: u64,
) -> fmt::Result {
    write!(
        f,
        "{messages} {stream} message(s) arrived out of order at the {reader} (late or \
         duplicated)"
    )
}

/// Messages a publisher did not get to its subscribers, or could not send.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum DeliveryFault {
    /// Messages one subscriber missed (its queue was full).
    Undelivered {
        /// The stream: `raw`, `corrected`.
        stream: String,
        /// Messages.
        messages: u64,
        /// The subscriber, as `pipeline::delivery` names it.
        subscriber: String,
    },
    /// Messages missed by a subscriber iceoryx2 could not name.
    UndeliveredUnattributed {
        /// The stream: `raw`, `corrected`.
        stream: String,
        /// Messages.
        messages: u64,
    },
    /// Messages that could not be loaned or sent (publisher, compensator).
    SendFailures {
        /// Messages.
        messages: u64,
    },
    /// Messages the UDP ingest could not loan or send.
    NotSent {
        /// Messages.
        messages: u64,
    },
    /// Batches the bridge's importer could not publish locally.
    PublishFailures {
        /// `corrected` or `raw`.
        stream: String,
        /// Batches.
        batches: u64,
        /// The local service.
        service: String,
    },
    /// The importer's end marker did not reach every local subscriber.
    EndNotDelivered {
        /// `corrected` or `raw`.
        stream: String,
        /// The local service.
        service: String,
    },
    /// Messages Zenoh's put refused (the exporter's).
    PutErrors {
        /// `corrected` or `raw`.
        stream: String,
        /// Messages.
        messages: u64,
    },
    /// Messages put while no remote subscriber matched the key.
    PutsWithoutSubscriber {
        /// `corrected` or `raw`.
        stream: String,
        /// Messages.
        messages: u64,
        /// The key expression.
        key_expr: String,
    },
}

impl fmt::Display for DeliveryFault {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        use DeliveryFault as D;
        match self {
            D::Undelivered {
                stream,
                messages,
                subscriber,
            } => write!(
                f,
                "{messages} {stream} message(s) not delivered to {subscriber}: its queue was \
                 full (it reads too slowly or stopped reading)"
            ),
            D::UndeliveredUnattributed { stream, messages } => write!(
                f,
                "{messages} {stream} message(s) not delivered to a subscriber whose queue was \
                 full (one that joined before the publisher and never read)"
            ),
            D::SendFailures { messages } => write!(f, "{messages} message(s) could not be sent"),
            D::NotSent { messages } => write!(f, "{messages} message(s) not sent"),
            D::PublishFailures {
                stream,
                batches,
                service,
            } => write!(
                f,
                "{batches} {stream} batch(es) could not be published on {service}"
            ),
            D::EndNotDelivered { stream, service } => write!(
                f,
                "the {stream} end marker did not reach every local subscriber of {service}"
            ),
            D::PutErrors { stream, messages } => write!(
                f,
                "{messages} {stream} message(s) refused by Zenoh's put (not sent)"
            ),
            D::PutsWithoutSubscriber {
                stream,
                messages,
                key_expr,
            } => write!(
                f,
                "{messages} {stream} message(s) put while no remote subscriber matched \
                 {key_expr} (they reached nobody)"
            ),
        }
    }
}

/// Samples whose values cannot be trusted, or were not checked.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum ValueFault {
    /// Raw samples the compensator refused for their units.
    UnitsRefused {
        /// Samples.
        samples: u64,
    },
    /// More than one raw publisher alive on the instance at once.
    ConcurrentRawPublishers {
        /// Most alive at once.
        alive: u64,
    },
    /// More than one compensator alive on the instance at once.
    ConcurrentCompensators {
        /// Most alive at once.
        alive: u64,
    },
    /// Samples `--verify-every` asked the monitor to compare and it could not.
    Unverified {
        /// Samples not verified (foreign coefficients not counted: their own fault).
        samples: u64,
        /// Samples the monitor received.
        received: u64,
        /// One batch in this many was to be compared.
        verify_every: u64,
        /// Why, by reason.
        reasons: UnverifiedCounts,
    },
    /// Samples made with coefficients other than the monitor's.
    ForeignCoefficients {
        /// Samples.
        samples: u64,
        /// The last such id, hex.
        stream_coeffs: String,
        /// The monitor's id, hex.
        monitor_coeffs: String,
    },
    /// Nearly every verified sample differs from the reference: other coefficients.
    CoefficientsDiffer {
        /// Samples that differ.
        mismatched: u64,
        /// Samples verified.
        verified: u64,
    },
    /// Verified samples that differ from the reference beyond f32 rounding.
    Mismatched {
        /// Samples that differ.
        mismatched: u64,
        /// Samples verified.
        verified: u64,
    },
    /// Samples from a relay in raw sensor units, recorded as SI.
    RelayUnits {
        /// Samples.
        samples: u64,
    },
}

impl fmt::Display for ValueFault {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        use ValueFault as V;
        match self {
            V::UnitsRefused { samples } => write!(
                f,
                "{samples} raw sample(s) refused: their units are not those the coefficients \
                 take"
            ),
            V::ConcurrentRawPublishers { alive } => write_concurrent(f, *alive, "raw publishers"),
            V::ConcurrentCompensators { alive } => write_concurrent(f, *alive, "compensators"),
            V::Unverified {
                samples,
                received,
                verify_every,
                reasons,
            } => write!(
                f,
                "{samples} of {received} sample(s) received were not verified against the f64 \
                 reference although --verify-every {verify_every} asked for them ({}); \
                 --allow-unverified accepts that",
                reasons.describe()
            ),
            V::ForeignCoefficients {
                samples,
                stream_coeffs,
                monitor_coeffs,
            } => write!(
                f,
                "{samples} sample(s) were made with coefficients {stream_coeffs} but the \
                 monitor's are {monitor_coeffs}: the compensator and the monitor use \
                 different coefficients; give both the same --coeffs"
            ),
            V::CoefficientsDiffer {
                mismatched,
                verified,
            } => write!(
                f,
                "{mismatched} of {verified} verified samples differ from the f64 reference: \
                 the compensator and the monitor use different coefficients; give both the \
                 same --coeffs"
            ),
            V::Mismatched {
                mismatched,
                verified,
            } => write!(
                f,
                "{mismatched} of {verified} verified samples differ from the f64 reference by \
                 more than {} f32 ε",
                crate::pipeline::monitor::MISMATCH_EPS
            ),
            V::RelayUnits { samples } => write!(
                f,
                "{samples} sample(s) came from a relay in raw sensor units; the file calls \
                 them rad/s and m/s²"
            ),
        }
    }
}

fn write_concurrent(f: &mut fmt::Formatter<'_>, alive: u64, what: &str) -> fmt::Result {
    write!(
        f,
        "{alive} {what} were alive on the instance at once: two streams were published \
         into one; stop the extra one"
    )
}

/// Datagrams of a UDP sender lost or refused, and samples refused.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum UdpFault {
    /// Datagrams missing from the sender's sequence.
    Lost {
        /// Datagrams.
        datagrams: u64,
        /// Gaps.
        gaps: u64,
    },
    /// Late or repeated datagrams; dropped.
    Late {
        /// Datagrams.
        datagrams: u64,
    },
    /// Datagrams that are not the wire format; refused.
    Malformed {
        /// Datagrams.
        datagrams: u64,
    },
    /// Datagrams from another address than the sender's; refused.
    Foreign {
        /// Datagrams.
        datagrams: u64,
        /// The sender (`IP:PORT`), if any arrived.
        sender: Option<String>,
    },
    /// End datagrams behind the samples already published; ignored.
    ImplausibleEnds {
        /// Datagrams.
        datagrams: u64,
    },
    /// Samples whose time or index did not increase; refused.
    SamplesNotIncreasing {
        /// Samples whose `t_ns` did not increase.
        time: u64,
        /// Samples whose index did not increase.
        index: u64,
    },
}

impl fmt::Display for UdpFault {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            UdpFault::Lost { datagrams, gaps } => {
                write!(f, "{datagrams} UDP datagram(s) lost in {gaps} gap(s)")
            }
            UdpFault::Late { datagrams } => {
                write!(f, "{datagrams} late or repeated UDP datagram(s) dropped")
            }
            UdpFault::Malformed { datagrams } => {
                write!(f, "{datagrams} malformed UDP datagram(s) refused")
            }
            UdpFault::Foreign { datagrams, sender } => write!(
                f,
                "{datagrams} UDP datagram(s) from another address than the sender {} refused",
                sender.as_deref().unwrap_or("(none)")
            ),
            UdpFault::ImplausibleEnds { datagrams } => write!(
                f,
                "{datagrams} end datagram(s) behind the samples already published ignored"
            ),
            UdpFault::SamplesNotIncreasing { time, index } => write!(
                f,
                "{time} sample(s) whose time and {index} whose index did not increase refused"
            ),
        }
    }
}

/// Messages the Zenoh bridge or its probe refused, and peers it lost.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum BridgeFault {
    /// Messages whose length is not their header's packed length; refused.
    WrongSize {
        /// Messages.
        messages: u64,
        /// The key expression they came on.
        key_expr: String,
    },
    /// Probe messages of the wrong size.
    ProbeWrongSize {
        /// Messages.
        messages: u64,
    },
    /// Messages on a key under the remote instance that is not an imported stream.
    UnknownKey {
        /// Messages.
        messages: u64,
        /// The remote instance.
        remote_instance: String,
    },
    /// Times the remote exporter went away before its end markers.
    ExportersLost {
        /// Times.
        times: u64,
        /// The remote instance.
        remote_instance: String,
    },
    /// Local publishers of an exported stream that died before their end marker.
    LocalPublishersLost {
        /// Publishers.
        publishers: u64,
        /// The local instance.
        instance: String,
    },
    /// Probe samples missing.
    ProbeLost {
        /// Samples.
        samples: u64,
        /// Gaps.
        gaps: u64,
    },
    /// Probe messages out of order.
    ProbeOutOfOrder {
        /// Messages.
        messages: u64,
    },
    /// The probe's puts Zenoh refused.
    ProbePutErrors {
        /// Puts.
        puts: u64,
    },
    /// Deletions (not puts) on the imported keys; refused.
    Deletions {
        /// Messages.
        messages: u64,
    },
}

impl fmt::Display for BridgeFault {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        use BridgeFault as B;
        match self {
            B::WrongSize { messages, key_expr } => write!(
                f,
                "{messages} message(s) on {key_expr} whose length is not the packed length of \
                 their header's count (or shorter than a header); refused"
            ),
            B::ProbeWrongSize { messages } => {
                write!(f, "{messages} message(s) of the wrong size")
            }
            B::UnknownKey {
                messages,
                remote_instance,
            } => write!(
                f,
                "{messages} message(s) on a key under mimu/{remote_instance}/ that is not an \
                 imported stream; refused"
            ),
            B::ExportersLost {
                times,
                remote_instance,
            } => write!(
                f,
                "the exporter of mimu/{remote_instance}/ went away {times} time(s) before its \
                 end markers (its Zenoh session ended); the streams were ended here as cut short"
            ),
            B::LocalPublishersLost {
                publishers,
                instance,
            } => write!(
                f,
                "{publishers} local publisher(s) of mimu/{instance}/ died before their end \
                 marker (dead node, no publisher left); their streams were ended on Zenoh as \
                 cut short"
            ),
            B::ProbeLost { samples, gaps } => {
                write!(f, "{samples} probe sample(s) lost in {gaps} gap(s)")
            }
            B::ProbeOutOfOrder { messages } => {
                write!(f, "{messages} probe message(s) out of order")
            }
            B::ProbePutErrors { puts } => write!(f, "{puts} put(s) refused by Zenoh"),
            B::Deletions { messages } => {
                write!(f, "{messages} deletion(s) on the imported keys; refused")
            }
        }
    }
}

impl From<SequenceFault> for Fault {
    fn from(x: SequenceFault) -> Self {
        Fault::Sequence(x)
    }
}

impl From<DeliveryFault> for Fault {
    fn from(x: DeliveryFault) -> Self {
        Fault::Delivery(x)
    }
}

impl From<ValueFault> for Fault {
    fn from(x: ValueFault) -> Self {
        Fault::Value(x)
    }
}

impl From<UdpFault> for Fault {
    fn from(x: UdpFault) -> Self {
        Fault::Udp(x)
    }
}

impl From<BridgeFault> for Fault {
    fn from(x: BridgeFault) -> Self {
        Fault::Bridge(x)
    }
}

/// Add the fault `make(n)` to `list` when the count `n` is not 0: how every summary
/// collects its faults.
pub(crate) fn when<F: Into<Fault>>(list: &mut Vec<Fault>, n: u64, make: impl FnOnce(u64) -> F) {
    if n > 0 {
        list.push(make(n).into());
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_count_of_zero_is_no_fault_and_a_stream_fault_names_its_reader() {
        let mut f = Vec::new();
        when(&mut f, 0, |datagrams| UdpFault::Late { datagrams });
        assert!(f.is_empty());
        when(&mut f, 2, |datagrams| UdpFault::Late { datagrams });
        assert_eq!(f, [Fault::Udp(UdpFault::Late { datagrams: 2 })]);
        let lost = Fault::Stream {
            reader: Reader::Bridge {
                direction: "import".into(),
                stream: "raw".into(),
            },
            fault: StreamFault::PublishersLost { streams: 1 },
        };
        assert!(
            lost.to_string()
                .contains("after the last sample the bridge import of raw accounted for"),
            "{lost}"
        );
    }
}
