//! What a bridge reports at its end (`--report PATH` writes it as JSON).

use crate::pipeline::delivery::SubscriberDelivery;
use crate::pipeline::fault::{when, BridgeFault, DeliveryFault, Fault, Reader, SequenceFault};
use crate::pipeline::stream_check::StreamCounts;
use crate::pipeline::summary::{undelivered_faults, StreamFaults};
use serde::{Deserialize, Serialize};

/// One stream through the bridge.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct StreamSummary {
    /// `corrected` or `raw`.
    pub stream: String,
    /// The Zenoh key expression it travels on.
    pub key_expr: String,
    /// The local iceoryx2 service (`mimu/<instance>/<stream>`).
    pub service: String,
    /// Export: batches put on Zenoh (end markers not counted).
    pub messages_forwarded: u64,
    /// Export: samples of those batches.
    pub samples_forwarded: u64,
    /// Export: end markers put on Zenoh.
    pub end_markers_forwarded: u64,
    /// Export: puts Zenoh refused with an error (the message did not leave).
    pub put_errors: u64,
    /// Export: messages put while no subscriber on the Zenoh network matched the key
    /// (they reached nobody; the far side sees them as a gap).
    pub puts_without_subscriber: u64,
    /// Import: messages that arrived on the key (every one, refused or not).
    pub messages_arrived: u64,
    /// Import: messages whose payload was not the batch type's size; refused.
    pub wrong_size_messages: u64,
    /// Import: batches published on the local instance (end markers not counted).
    pub messages_published: u64,
    /// Import: samples of those batches.
    pub samples_published: u64,
    /// Import: batches that could not be published (no shared-memory sample to loan,
    /// or iceoryx2 refused the send).
    pub publish_failures: u64,
    /// Import: messages a local subscriber did not get (its queue was full).
    pub undelivered_messages: u64,
    /// Import: the same per subscriber port.
    pub undelivered_by_subscriber: Vec<SubscriberDelivery>,
    /// Import: whether every local subscriber got the end marker.
    pub end_of_stream_delivered: bool,
    /// The sequence accounting of what this side received (export: from the local
    /// iceoryx2 subscriber; import: from Zenoh): in order, lost (gaps), out of order
    /// (late), malformed, interleaved, implausible.
    pub accounting: StreamCounts,
}

impl StreamSummary {
    /// Import: a raw stream ended as cut short (its publisher on the exporting host
    /// died, or the exporter went): no raw end marker can say so, so none was published
    /// and its local readers find the importer's publisher gone when it exits.
    pub fn end_withheld(&self) -> bool {
        self.stream == "raw"
            && self.accounting.faults.publishers_lost > 0
            && !self.end_of_stream_delivered
    }
}

/// A bridge's final report.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct BridgeSummary {
    /// `export`, `import`.
    pub direction: String,
    /// The local instance.
    pub instance: String,
    /// The instance in the key expressions (import: `--remote-instance`; export: the
    /// local one).
    pub remote_instance: String,
    /// Mode, endpoints and scouting of the Zenoh session.
    pub zenoh: String,
    /// This session's Zenoh id.
    pub zenoh_id: String,
    /// Congestion control of the puts (`block`).
    pub congestion_control: String,
    /// Per stream, corrected first.
    pub streams: Vec<StreamSummary>,
    /// Import: messages on a key under `mimu/<remote>/` that is not an imported
    /// stream; refused.
    pub unknown_key_messages: u64,
    /// Import: deletions (not puts) on the keys; refused.
    pub not_put_messages: u64,
    /// Import: times the last exporter's liveliness token went (its session ended:
    /// killed, or the link down longer than Zenoh's lease) while a stream was open;
    /// the streams were ended as cut short.
    pub exporters_lost: u64,
    /// Export: times an exported stream's local publisher (the compensator for
    /// `corrected`, the raw publisher for `raw`) died without its end marker while the
    /// stream was open; each such stream was ended on Zenoh as cut short.
    pub local_publishers_lost: u64,
    /// Seconds from the first message to the end.
    pub elapsed_s: f64,
    /// Whether SIGINT/SIGTERM ended it.
    pub stopped_by_signal: bool,
    /// Core pinned to.
    pub core: Option<usize>,
    /// Whether its process locked its memory (`memory::lock_all`; set by the `mimu`
    /// command, since locking is a decision for the whole process).
    pub memory_locked: bool,
}

impl BridgeSummary {
    /// Messages refused for their key, kind or size (the header refusals are in each
    /// stream's `accounting.faults`).
    pub fn refused_outright(&self) -> u64 {
        self.unknown_key_messages
            .saturating_add(self.not_put_messages)
            .saturating_add(
                self.streams
                    .iter()
                    .map(|s| s.wrong_size_messages)
                    .sum::<u64>(),
            )
    }

    /// One line per stream for the terminal.
    pub fn text(&self) -> String {
        let mut out = String::new();
        for s in &self.streams {
            let a = &s.accounting;
            let refused = a
                .faults
                .refused_messages()
                .saturating_add(s.wrong_size_messages);
            if self.direction == "export" {
                out += &format!(
                    "bridge export {} -> {}: forwarded {} samples ({} messages, {} end marker(s)); \
                     local subscriber missed {} in {} gaps; put errors {}, puts with no remote \
                     subscriber {}; refused {}\n",
                    s.service,
                    s.key_expr,
                    s.samples_forwarded,
                    s.messages_forwarded,
                    s.end_markers_forwarded,
                    a.samples_lost,
                    a.gaps,
                    s.put_errors,
                    s.puts_without_subscriber,
                    refused
                );
            } else {
                out += &format!(
                    "bridge import {} -> {}: arrived {} messages; published {} samples ({} messages); \
                     lost {} in {} gaps, late {}, refused {} (wrong size {}, malformed {}, \
                     interleaved {}); undelivered locally {}; end {}\n",
                    s.key_expr,
                    s.service,
                    s.messages_arrived,
                    s.samples_published,
                    s.messages_published,
                    a.samples_lost,
                    a.gaps,
                    a.out_of_order_messages,
                    refused,
                    s.wrong_size_messages,
                    a.faults.malformed_messages,
                    a.faults.interleaved_messages,
                    s.undelivered_messages,
                    match (a.end_of_stream_seen, s.end_of_stream_delivered) {
                        (false, _) => "not received",
                        (true, true) => "delivered",
                        (true, false) if s.end_withheld() => "cut short (its publisher died)",
                        (true, false) => "received, not delivered to every subscriber",
                    }
                );
            }
        }
        if self.unknown_key_messages + self.not_put_messages > 0 {
            out += &format!(
                "refused {} message(s) on unknown keys and {} deletion(s)\n",
                self.unknown_key_messages, self.not_put_messages
            );
        }
        out
    }
}

impl StreamSummary {
    /// The stream's loss and order as `direction`'s side saw them.
    fn sequence_faults(&self, direction: &str, f: &mut Vec<Fault>) {
        let (a, stream) = (&self.accounting, self.stream.clone());
        if a.samples_lost > 0 {
            f.push(Fault::Sequence(if direction == "export" {
                SequenceFault::BridgeExportLost {
                    stream: stream.clone(),
                    samples: a.samples_lost,
                    gaps: a.gaps,
                    pid: std::process::id(),
                }
            } else {
                SequenceFault::BridgeImportLost {
                    stream: stream.clone(),
                    samples: a.samples_lost,
                    gaps: a.gaps,
                    largest: a.largest_gap,
                }
            }));
        }
        when(f, a.out_of_order_messages, |messages| {
            SequenceFault::BridgeOutOfOrder {
                reader: self.reader(direction),
                stream,
                messages,
            }
        });
    }

    /// The bridge side that reads this stream, as its faults name it.
    fn reader(&self, direction: &str) -> Reader {
        Reader::Bridge {
            direction: direction.to_string(),
            stream: self.stream.clone(),
        }
    }

    /// The puts, sizes and local publishing of the stream.
    fn transport_faults(&self, f: &mut Vec<Fault>) {
        let stream = || self.stream.clone();
        let key_expr = || self.key_expr.clone();
        when(f, self.put_errors, |messages| DeliveryFault::PutErrors {
            stream: stream(),
            messages,
        });
        let unmatched = self.puts_without_subscriber;
        when(f, unmatched, |messages| {
            DeliveryFault::PutsWithoutSubscriber {
                stream: stream(),
                messages,
                key_expr: key_expr(),
            }
        });
        when(f, self.wrong_size_messages, |messages| {
            BridgeFault::WrongSize {
                messages,
                key_expr: key_expr(),
            }
        });
        when(f, self.publish_failures, |batches| {
            DeliveryFault::PublishFailures {
                stream: stream(),
                batches,
                service: self.service.clone(),
            }
        });
    }

    /// The importer's delivery to its local subscribers.
    fn local_delivery_faults(&self, f: &mut Vec<Fault>) {
        undelivered_faults(
            &self.stream,
            self.undelivered_messages,
            &self.undelivered_by_subscriber,
            f,
        );
        let a = &self.accounting;
        if a.end_of_stream_seen && !self.end_of_stream_delivered && !self.end_withheld() {
            f.push(Fault::Delivery(DeliveryFault::EndNotDelivered {
                stream: self.stream.clone(),
                service: self.service.clone(),
            }));
        }
    }

    /// Every fault of the stream, in the order they are reported.
    fn fault_list(&self, direction: &str, f: &mut Vec<Fault>) {
        self.sequence_faults(direction, f);
        self.transport_faults(f);
        if direction == "import" {
            self.local_delivery_faults(f);
        }
        f.extend(self.accounting.faults.fault_list(self.reader(direction)));
    }
}

impl BridgeSummary {
    /// The faults of the bridge as a whole: keys, peers, deletions.
    fn session_faults(&self, f: &mut Vec<Fault>) {
        let remote_instance = || self.remote_instance.clone();
        when(f, self.unknown_key_messages, |messages| {
            BridgeFault::UnknownKey {
                messages,
                remote_instance: remote_instance(),
            }
        });
        when(f, self.exporters_lost, |times| BridgeFault::ExportersLost {
            times,
            remote_instance: remote_instance(),
        });
        when(f, self.local_publishers_lost, |publishers| {
            BridgeFault::LocalPublishersLost {
                publishers,
                instance: self.instance.clone(),
            }
        });
        let deletions = self.not_put_messages;
        when(f, deletions, |messages| BridgeFault::Deletions { messages });
    }
}

impl StreamFaults for BridgeSummary {
    fn fault_list(&self) -> Vec<Fault> {
        let mut f = Vec::new();
        for s in &self.streams {
            s.fault_list(&self.direction, &mut f);
        }
        self.session_faults(&mut f);
        f
    }

    fn untrusted(&self) -> bool {
        self.refused_outright() > 0
            || self.local_publishers_lost > 0
            || self.streams.iter().any(|s| s.accounting.faults.any())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pipeline::fault::StreamFault;

    fn ended_raw(publishers_lost: u64) -> StreamSummary {
        let mut raw = StreamSummary {
            stream: "raw".into(),
            ..Default::default()
        };
        raw.accounting.end_of_stream_seen = true;
        raw.accounting.faults.publishers_lost = publishers_lost;
        raw
    }

    #[test]
    fn a_raw_stream_cut_short_is_a_lost_publisher_not_an_undelivered_end() {
        let mut s = BridgeSummary {
            direction: "import".into(),
            remote_instance: "a".into(),
            streams: vec![ended_raw(1)],
            ..Default::default()
        };
        let f = s.fault_list();
        assert!(s.untrusted());
        assert!(
            matches!(
                f.as_slice(),
                [Fault::Stream {
                    fault: StreamFault::PublishersLost { streams: 1 },
                    ..
                }]
            ),
            "{f:?}"
        );
        assert!(f[0].to_string().contains("the publisher died"), "{f:?}");
        assert!(s.text().contains("end cut short"), "{}", s.text());
        // An end marker that came normally and was not delivered still is a fault.
        s.streams = vec![ended_raw(0)];
        let f = s.fault_list();
        assert!(
            matches!(
                f.as_slice(),
                [Fault::Delivery(DeliveryFault::EndNotDelivered { stream, .. })] if stream == "raw"
            ),
            "{f:?}"
        );
        assert!(f[0].to_string().contains("did not reach"));
        assert!(s.text().contains("not delivered to every subscriber"));
    }

    #[test]
    fn a_lost_local_publisher_makes_the_export_untrusted() {
        let s = BridgeSummary {
            direction: "export".into(),
            instance: "a".into(),
            local_publishers_lost: 1,
            ..Default::default()
        };
        assert!(s.untrusted());
        let f = s.fault_list();
        assert!(
            matches!(
                f.as_slice(),
                [Fault::Bridge(BridgeFault::LocalPublishersLost { publishers: 1, instance })]
                    if instance == "a"
            ),
            "{f:?}"
        );
        assert!(f[0]
            .to_string()
            .starts_with("1 local publisher(s) of mimu/a/"));
        assert!(!BridgeSummary::default().untrusted());
    }
}
