//! The pipeline from the outside: a user's own process as the source of the raw
//! stream ([`RawPublisher`]) or as a consumer of the corrected one
//! ([`CorrectedSubscriber`]), without knowing iceoryx2's service settings.
//!
//! ```text
//! your sensor driver ──raw──▶ mimu compensate ──corrected──▶ your navigation process
//!   (RawPublisher)                                           (CorrectedSubscriber)
//! ```
//!
//! Both open an instance's services by name (`mimu/<instance>/raw`,
//! `mimu/<instance>/corrected`, [`crate::wire`]) with the settings every role uses, so
//! they may start before or after the pipeline's processes. When the last process of
//! an instance drops its client, the instance's last file in `/dev/shm` goes too
//! ([`crate::pipeline::service::close_instance_if_last`]).
//!
//! A navigation loop: take what has arrived, then block on the stream's event (no
//! spinning) until more comes. Here no compensator runs, so nothing arrives and the
//! loop gives up after three waits:
//!
//! ```
//! use mimu::client::CorrectedSubscriber;
//! use std::time::Duration;
//!
//! let instance = format!("doc-sub-{}", std::process::id());
//! let mut subscriber = CorrectedSubscriber::open(&instance)?;
//! let mut quiet_waits = 0;
//! while quiet_waits < 3 && !subscriber.stats().end_of_stream_seen {
//!     while let Some(batch) = subscriber.receive()? {
//!         // Relay output is in sensor units, not rad/s and m/s²: refuse it.
//!         assert!(!batch.raw_units());
//!         let [_wx, _wy, wz] = batch.gyro_rad_s();
//!         let [_fx, _fy, fz] = batch.accel_m_s2();
//!         for i in 0..batch.len() {
//!             let (seq, t_ns) = (batch.first_seq() + i as u64, batch.sample_ns()[i]);
//!             let good = batch.status()[i] == 0;
//!             # let _ = (seq, t_ns, wz[i], fz[i], good);
//!         }
//!         # let _ = (batch.method(), batch.coeffs_id());
//!     }
//!     if !subscriber.wait(Duration::from_millis(10))? {
//!         quiet_waits += 1;
//!     }
//! }
//! let stats = subscriber.stats();
//! assert_eq!((stats.samples_received, stats.samples_lost), (0, 0));
//! assert_eq!(stats.first_seq_seen, None); // nothing came
//! drop(subscriber); // the last one out removes the instance's files
//! mimu::pipeline::service::close_instance_if_last(&instance); // (a no-op by now)
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! A sensor driver publishing two batches (a loaned one filled in place, then one
//! from slices), read back here by a raw subscriber of the same instance:
//!
//! ```
//! use mimu::client::{RawPublisher, RawSamples};
//! use mimu::client::now_ns;
//! use mimu::pipeline::service::Services;
//!
//! let instance = format!("doc-pub-{}", std::process::id());
//! let services = Services::open(&instance, "doc-reader")?;
//! let reader = services.raw_subscriber()?;
//! let mut publisher = RawPublisher::open(&instance, 1000.0)?;
//!
//! // Batch 1: three samples pushed into shared memory.
//! let mut batch = publisher.loan()?;
//! for i in 0..3 {
//!     let t_ns = now_ns();
//!     batch.push(t_ns, [0.5, -0.4, 0.6 + i as f32], [0.02, -0.015, 1.037]);
//! }
//! batch.send()?;
//! // Batch 2: two samples from the driver's own buffers.
//! let t = [now_ns(), now_ns() + 1_000_000];
//! let (gz, az) = ([10.0f32, 11.0], [1.0f32, 1.0]);
//! let zero = [0.0f32; 2];
//! publisher.publish(&RawSamples {
//!     sample_ns: &t,
//!     gyro_raw: [&zero, &zero, &gz],
//!     accel_raw: [&zero, &zero, &az],
//!     temp_c: &[31.5, 31.5], // °C, or &[] for a sensor without a thermometer
//! })?;
//!
//! let first = reader.receive()?.expect("batch 1");
//! let second = reader.receive()?.expect("batch 2");
//! let (h1, h2) = (first.payload().header, second.payload().header);
//! assert_eq!((h1.first_seq, h1.count), (0, 3));
//! assert_eq!((h2.first_seq, h2.count), (3, 2)); // numbered on, without a gap
//! assert_eq!(h2.stream_id, publisher.stats().stream_id);
//! assert_eq!(second.payload().gyro_raw[2][1], 11.0);
//! drop((first, second, reader));
//!
//! let stats = publisher.finish(); // end marker, then linger while subscribers stay
//! assert_eq!((stats.batches_sent, stats.samples_sent), (2, 5));
//! assert_eq!(stats.undelivered_messages, 0);
//! drop(services);
//! mimu::pipeline::service::close_instance_if_last(&instance);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

mod accounting;
mod publisher;
mod subscriber;

pub use crate::pipeline::clock::now_ns;
pub use accounting::SubscriberStats;
pub use publisher::{
    OpenPublisherError, PublishError, PublisherStats, RawLoan, RawPublisher, RawSamples, END_RETRY,
};
pub use subscriber::{CorrectedBatchRef, CorrectedSubscriber, OpenSubscriberError, ReceiveError};

/// The pipeline's tidy-up guard: the last field of a client, so it runs after its
/// ports and node are gone.
use crate::pipeline::service::LastOut;
