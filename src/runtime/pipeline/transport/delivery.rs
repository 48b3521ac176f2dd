//! Who missed which messages: the per-subscriber side of a publisher's
//! `undelivered_messages`.
//!
//! iceoryx2 calls a publisher's backpressure handler once for each subscriber whose
//! queue is full when a message goes out (mimu's handler discards, so the publisher
//! never blocks). The ledger counts those calls per subscriber port and names each
//! port from the service's subscriber list: every mimu role and client names its
//! subscriber port `<role> (pid N)`.
//!
//! One case escapes the handler: a subscriber created before the publisher that has
//! never received (so never took its side of the connection) is skipped by iceoryx2
//! without a call. The publisher's total (subscribers − recipients of each message)
//! still counts it; the summaries show the difference as unattributed.

use iceoryx2::port::{BackpressureAction, BackpressureInfo};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, PoisonError};

/// Messages one subscriber did not get because its queue was full.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct SubscriberDelivery {
    /// The subscriber's port name (`<role> (pid N)`), or its port id in hex when it
    /// left before it could be named or gave no name.
    pub subscriber: String,
    /// Messages it missed.
    pub undelivered_messages: u64,
}

/// Per-subscriber miss counts of one publisher, shared with its backpressure handler.
#[derive(Debug, Clone, Default)]
pub struct DeliveryLedger {
    inner: Arc<Inner>,
}

#[derive(Debug, Default)]
struct Inner {
    misses: Mutex<BTreeMap<u128, Misses>>,
    /// Set when a subscriber without a name missed a message, so the sender looks
    /// the names up (one atomic load per message otherwise).
    unnamed: AtomicBool,
    /// Set while end markers are resent until every subscriber has one: those
    /// retries are not messages a subscriber missed.
    paused: AtomicBool,
}

#[derive(Debug, Default)]
struct Misses {
    messages: u64,
    name: Option<String>,
}

impl DeliveryLedger {
    /// The handler for `publisher_builder().set_backpressure_handler`: count the miss
    /// against the subscriber's port and discard the message for it. It runs on the
    /// sending thread and only for a full queue, so the lock is never contended.
    pub(crate) fn handler(&self) -> impl Fn(&BackpressureInfo) -> BackpressureAction + Send {
        let inner = Arc::clone(&self.inner);
        move |info: &BackpressureInfo| {
            if inner.paused.load(Ordering::Relaxed) {
                return BackpressureAction::DiscardData;
            }
            let mut misses = inner.misses.lock().unwrap_or_else(PoisonError::into_inner);
            let entry = misses.entry(info.receiver_port_id).or_default();
            entry.messages += 1;
            if entry.name.is_none() {
                inner.unnamed.store(true, Ordering::Relaxed);
            }
            BackpressureAction::DiscardData
        }
    }

    /// Stop (`true`) or resume counting misses.
    pub(crate) fn pause(&self, paused: bool) {
        self.inner.paused.store(paused, Ordering::Relaxed);
    }

    /// Whether a subscriber that missed a message still needs its name.
    #[inline]
    pub(crate) fn needs_names(&self) -> bool {
        self.inner.unnamed.load(Ordering::Relaxed)
    }

    /// Name the subscribers that missed messages from `(port id, port name)` pairs of
    /// the subscribers connected now.
    pub(crate) fn name_from(&self, connected: &[(u128, String)]) {
        let mut misses = self.lock();
        for (id, name) in connected {
            if let Some(m) = misses.get_mut(id) {
                if m.name.is_none() && !name.is_empty() {
                    m.name = Some(name.clone());
                }
            }
        }
        self.inner.unnamed.store(false, Ordering::Relaxed);
    }

    /// Every subscriber that missed a message, by name.
    pub fn by_subscriber(&self) -> Vec<SubscriberDelivery> {
        self.lock()
            .iter()
            .map(|(id, m)| SubscriberDelivery {
                subscriber: m
                    .name
                    .clone()
                    .unwrap_or_else(|| format!("subscriber {id:032x}")),
                undelivered_messages: m.messages,
            })
            .collect()
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, BTreeMap<u128, Misses>> {
        self.inner
            .misses
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
    }
}

/// The port name a role gives its subscribers: `<role> (pid N)`, cut to iceoryx2's
/// 64 bytes.
pub(crate) fn subscriber_port_name(role: &str) -> String {
    let pid = std::process::id();
    let mut name = format!("{role} (pid {pid})");
    if name.len() > 64 {
        let tail = format!(" (pid {pid})");
        let mut cut = 64 - tail.len();
        while !role.is_char_boundary(cut) {
            cut -= 1;
        }
        name = format!("{}{tail}", &role[..cut]);
    }
    name
}

/// The misses of `by_subscriber` that the total does not cover: the subscribers
/// iceoryx2 skipped without calling the handler (see the module's note).
pub fn unattributed(total: u64, by_subscriber: &[SubscriberDelivery]) -> u64 {
    let attributed: u64 = by_subscriber.iter().map(|s| s.undelivered_messages).sum();
    total.saturating_sub(attributed)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn misses_are_named_once_the_sender_looks_them_up() {
        let ledger = DeliveryLedger::default();
        let info = |port| BackpressureInfo {
            service_id: 1,
            sender_port_id: 2,
            receiver_port_id: port,
            retries: 0,
            elapsed_time: std::time::Duration::ZERO,
        };
        let handler = ledger.handler();
        for _ in 0..3 {
            assert!(matches!(handler(&info(7)), BackpressureAction::DiscardData));
        }
        handler(&info(9));
        ledger.pause(true);
        handler(&info(9));
        ledger.pause(false);
        assert!(ledger.needs_names());
        ledger.name_from(&[(7, "monitor (pid 12)".into())]);
        assert!(!ledger.needs_names());
        let by = ledger.by_subscriber();
        assert_eq!(by[0].subscriber, "monitor (pid 12)");
        assert_eq!(by[0].undelivered_messages, 3);
        assert_eq!(by[1].subscriber, format!("subscriber {:032x}", 9));
        assert_eq!(unattributed(10, &by), 6);
        assert_eq!(unattributed(2, &by), 0);
    }

    #[test]
    fn long_role_names_fit_a_port_name() {
        let name = subscriber_port_name(&"é".repeat(60));
        assert!(name.len() <= 64, "{name}");
        assert!(name.ends_with(&format!("(pid {})", std::process::id())));
    }
}
