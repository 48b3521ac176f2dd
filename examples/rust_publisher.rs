//! A sensor driver as the pipeline's source: publish raw samples into an instance
//! with `mimu::client::RawPublisher` — a 1 Hz sine of 100 °/s on the z gyro, the
//! unit level (+1 g on z) — at a given rate for a given time, 100 batches a second.
//!
//! ```text
//! terminal 1: mimu compensate --wait event --no-pin
//! terminal 2: cargo run --release --example rust_subscriber -- mimu
//! terminal 3: cargo run --release --example rust_publisher -- mimu 1000 5
//!             (instance, rate Hz, seconds)
//! ```
//!
//! It waits up to 30 s for a subscriber (the compensator) before streaming; Ctrl-C
//! stops early. Either way it ends the stream with the end-of-stream marker.

use mimu::client::RawPublisher;
use mimu::pipeline::{clock, signals};
use std::time::Duration;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let instance = args.next().unwrap_or_else(|| "mimu".to_string());
    let rate_hz: f64 = args.next().map_or(Ok(1000.0), |a| a.parse())?;
    let seconds: f64 = args.next().map_or(Ok(5.0), |a| a.parse())?;
    if !(rate_hz >= 1.0 && rate_hz.is_finite() && seconds > 0.0 && seconds.is_finite()) {
        return Err("usage: rust_publisher [INSTANCE] [RATE_HZ ≥ 1] [SECONDS > 0]".into());
    }
    signals::install();
    let mut publisher = RawPublisher::open(&instance, rate_hz)?;
    if !publisher.wait_for_subscribers(1, Duration::from_secs(30)) {
        return Err(format!("no subscriber on mimu/{instance}/raw within 30 s").into());
    }
    let period_ns = 1e9 / rate_hz;
    let batch = ((rate_hz / 100.0).round() as usize).clamp(1, mimu::wire::BATCH_CAPACITY);
    let total = (rate_hz * seconds).round() as u64;
    let start_ns = clock::now_ns() + 1_000_000;
    let mut seq = 0u64;
    while seq < total && !signals::stop_requested() {
        let n = (batch as u64).min(total - seq);
        // A batch leaves when its last sample has been taken.
        let deadline_ns = start_ns + ((seq + n - 1) as f64 * period_ns) as u64;
        while clock::now_ns() < deadline_ns && !signals::stop_requested() {
            let left = deadline_ns.saturating_sub(clock::now_ns());
            std::thread::sleep(Duration::from_nanos(left));
        }
        let mut loan = publisher.loan()?;
        for i in seq..seq + n {
            let t_ns = start_ns + (i as f64 * period_ns) as u64;
            let t_s = i as f64 / rate_hz;
            let wz_dps = 100.0 * (std::f64::consts::TAU * t_s).sin();
            loan.push(t_ns, [0.0, 0.0, wz_dps as f32], [0.0, 0.0, 1.0]);
        }
        loan.send()?;
        seq += n;
    }
    let stats = publisher.finish();
    println!(
        "published {} samples in {} batches (stream {:016x}), {} undelivered messages, \
         end of stream delivered: {}",
        stats.samples_sent,
        stats.batches_sent,
        stats.stream_id,
        stats.undelivered_messages,
        stats.end_of_stream_delivered
    );
    Ok(())
}
