//! A paced sender of the simulated unit's raw samples (what `mimu send-udp` sends): a
//! stand-in for a sensor board on the other end of the cable, with deliberate
//! datagram loss to test the receiver's accounting.

use crate::io::udp::{UdpError, UdpSample, UdpSender};
use crate::pipeline::clock;
use crate::pipeline::pacing::SampleClock;
use crate::pipeline::signals;
use crate::pipeline::source::SampleTable;
use serde::{Deserialize, Serialize};

/// What to send.
#[derive(Debug, Clone, PartialEq)]
pub struct SendPlan {
    /// Samples per second (≥ 1); each datagram leaves when its last sample is due.
    pub rate_hz: f64,
    /// Samples in all.
    pub samples: u64,
    /// Samples per datagram, 1 ..= [`crate::io::udp::MAX_SAMPLES`].
    pub per_datagram: usize,
    /// Leave out every n-th datagram (numbered, not sent), to test loss accounting.
    pub drop_every: Option<u64>,
    /// Seed of the simulated noise.
    pub seed: u64,
}

/// What was sent.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct SendSummary {
    /// Datagrams sent (the end marker included).
    pub datagrams_sent: u64,
    /// Datagrams numbered but left out (`drop_every`).
    pub datagrams_dropped: u64,
    /// Samples in the sent datagrams.
    pub samples_sent: u64,
    /// Samples in the dropped ones.
    pub samples_dropped: u64,
}

/// Largest simulated table; longer streams loop over it.
const MAX_TABLE: usize = 1 << 18;

/// Send `plan` to `to` (`ADDR:PORT`), then the end-of-stream datagram. Stops early on
/// a stop request (Ctrl-C).
pub fn send_simulated(to: &str, plan: &SendPlan) -> Result<SendSummary, UdpError> {
    let len = plan.samples.clamp(1, MAX_TABLE as u64) as usize;
    let table = SampleTable::simulated(len, plan.rate_hz, plan.seed);
    let mut tx = UdpSender::connect(to)?;
    let times = SampleClock::new(clock::now_ns() + 1_000_000, plan.rate_hz.max(1.0));
    let per = plan.per_datagram.clamp(1, crate::io::udp::MAX_SAMPLES) as u64;
    let mut s = SendSummary::default();
    let mut batch = Vec::with_capacity(per as usize);
    let mut first = 0u64;
    let mut index = 0u64;
    while first < plan.samples && !signals::stop_requested() {
        let n = per.min(plan.samples - first);
        batch.clear();
        batch.extend((first..first + n).map(|k| {
            let i = (k % table.len() as u64) as usize;
            UdpSample {
                t_ns: times.at(k),
                gyro: std::array::from_fn(|a| table.gyro[a][i]),
                accel: std::array::from_fn(|a| table.accel[a][i]),
            }
        }));
        clock::sleep_until_ns(times.at(first + n - 1));
        let drop = plan.drop_every.is_some_and(|d| d > 0 && index % d == d - 1);
        tx.send(&batch, drop)?;
        if drop {
            s.datagrams_dropped += 1;
            s.samples_dropped += n;
        } else {
            s.samples_sent += n;
        }
        first += n;
        index += 1;
    }
    tx.finish()?;
    s.datagrams_sent = tx.sent;
    Ok(s)
}
