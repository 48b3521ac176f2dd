//! A navigation process's side of the pipeline: read an instance's corrected stream
//! with `mimu::client::CorrectedSubscriber`, blocking on its event between batches
//! (no spinning), and print once a second what arrived and what was missed.
//!
//! ```text
//! terminal 1: mimu compensate --wait event --no-pin --keep-running
//! terminal 2: cargo run --release --example rust_subscriber -- mimu
//! terminal 3: mimu publish --no-pin --wait-subscribers 1 --duration 5
//!             (or: cargo run --release --example rust_publisher -- mimu 1000 5)
//! ```
//!
//! Ctrl-C ends it with the final accounting.

use mimu::client::{CorrectedSubscriber, SubscriberStats};
use mimu::pipeline::signals;
use std::time::{Duration, Instant};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let instance = std::env::args()
        .nth(1)
        .unwrap_or_else(|| "mimu".to_string());
    signals::install();
    let mut subscriber = CorrectedSubscriber::open(&instance)?;
    println!("listening on mimu/{instance}/corrected (Ctrl-C ends)");
    let mut second = Instant::now();
    let mut samples_this_second = 0usize;
    let mut latest = String::new();
    let mut warned_raw_units = false;
    while !signals::stop_requested() {
        while let Some(batch) = subscriber.receive()? {
            if batch.is_end_of_stream() {
                println!("end of stream: {} samples published", batch.first_seq());
                continue;
            }
            if batch.raw_units() && !warned_raw_units {
                println!("note: relay stream, values in sensor units (°/s, g), not SI");
                warned_raw_units = true;
            }
            samples_this_second += batch.len();
            let last = batch.len() - 1;
            let ([_, _, wz], [_, _, fz]) = (batch.gyro_rad_s(), batch.accel_m_s2());
            latest = format!(
                "seq {} ω_z {:+.4} rad/s f_z {:+.3} m/s² ({}, coeffs {:016x})",
                batch.first_seq() + last as u64,
                wz[last],
                fz[last],
                batch.method().map_or("?", |m| m.as_str()),
                batch.coeffs_id()
            );
        }
        if second.elapsed() >= Duration::from_secs(1) {
            if samples_this_second > 0 {
                println!("{samples_this_second:>7} samples/s  {latest}");
                println!("         {}", accounting(subscriber.stats()));
            }
            samples_this_second = 0;
            second = Instant::now();
        }
        // A signal interrupts the wait; the loop condition then ends the program.
        if let Err(e) = subscriber.wait(Duration::from_millis(100)) {
            if !signals::stop_requested() {
                return Err(e.into());
            }
        }
    }
    println!("final: {}", accounting(subscriber.stats()));
    Ok(())
}

fn accounting(s: &SubscriberStats) -> String {
    format!(
        "received {} in {} messages, lost {} in {} gaps (largest {}), out of order {}, \
         first seq seen {}, stream {:016x}, restarts {}, end seen {}",
        s.samples_received,
        s.messages_received,
        s.samples_lost,
        s.gaps,
        s.largest_gap,
        s.out_of_order_messages,
        s.first_seq_seen
            .map_or_else(|| "-".to_string(), |q| q.to_string()),
        s.stream_id,
        s.stream_restarts,
        s.end_of_stream_seen
    )
}
