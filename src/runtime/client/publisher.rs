//! [`RawPublisher`]: a user's sensor driver as the publisher of `mimu/<instance>/raw`.

use super::LastOut;
use crate::pipeline::clock;
use crate::pipeline::delivery::SubscriberDelivery;
use crate::pipeline::role;
use crate::pipeline::service::{self, Ipc, IpcError, Services};
use crate::wire::{self, RawBatch, RawHeader, BATCH_CAPACITY, FLAG_TEMPERATURE};
use iceoryx2::port::notifier::Notifier;
use iceoryx2::sample_mut::SampleMut;
use std::time::Duration;
use thiserror::Error;

/// How long the end marker is retried while a subscriber's queue is full (as the
/// pipeline's roles do).
pub use crate::pipeline::role::END_RETRY;

/// Why a [`RawPublisher`] could not be opened.
#[derive(Debug, Error)]
pub enum OpenPublisherError {
    /// The instance name, the node, the services or the ports (iceoryx2); the
    /// message says which.
    #[error(transparent)]
    Ipc(#[from] IpcError),
    /// Another publisher (a `mimu publish` or another client) streams on the
    /// instance: two streams would interleave.
    #[error("another publisher already streams on {service}: stop it, or use another instance")]
    AlreadyPublishing {
        /// The raw service.
        service: String,
    },
    /// The nominal rate is negative, not finite, or below 1 Hz (0 means unpaced).
    #[error("rate must be 0 (unpaced) or a finite number of Hz ≥ 1, got {0}")]
    Rate(f64),
}

/// Why a batch was not published. The sequence numbers advance only for a batch
/// that was sent, so a caller may retry the same samples.
#[derive(Debug, Error)]
pub enum PublishError {
    /// A batch holds 1 to [`BATCH_CAPACITY`] samples.
    #[error("a batch holds 1 to {BATCH_CAPACITY} samples, got {0}")]
    Count(usize),
    /// The columns of [`RawSamples`] differ in length.
    #[error("column {column} has {len} values, sample_ns has {expected}")]
    Length {
        /// The column: `gyro_raw[0]` … `accel_raw[2]`, `temp_c`.
        column: &'static str,
        /// Its length.
        len: usize,
        /// The length of `sample_ns`.
        expected: usize,
    },
    /// No shared-memory batch could be loaned.
    #[error("cannot loan a raw batch")]
    Loan(#[source] IpcError),
    /// iceoryx2 refused to send the batch.
    #[error("cannot send a raw batch")]
    Send(#[source] IpcError),
}

/// Raw samples to publish as one batch: column `k` element `i` belongs to sample `i`.
/// Sensor units (this MIMU: nominal °/s and g).
#[derive(Debug, Clone, Copy)]
pub struct RawSamples<'a> {
    /// Sample times, `CLOCK_MONOTONIC` ns ([`crate::client::now_ns`]).
    pub sample_ns: &'a [u64],
    /// Raw gyro outputs per axis (x, y, z).
    pub gyro_raw: [&'a [f32]; 3],
    /// Raw accelerometer outputs per axis (x, y, z).
    pub accel_raw: [&'a [f32]; 3],
    /// The sensor's temperature at each sample, °C, or empty when the sensor gives
    /// none (the batch then goes out without [`crate::wire::FLAG_TEMPERATURE`]).
    pub temp_c: &'a [f32],
}

/// What a [`RawPublisher`] has sent.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct PublisherStats {
    /// The stream's identifier (random, never 0).
    pub stream_id: u64,
    /// Batches sent.
    pub batches_sent: u64,
    /// Samples sent; the `first_seq` of the next batch.
    pub samples_sent: u64,
    /// Messages a subscriber present at the send did not get (its queue was full).
    pub undelivered_messages: u64,
    /// The same per subscriber, up to the end marker (set by [`RawPublisher::finish`]).
    pub undelivered_by_subscriber: Vec<SubscriberDelivery>,
    /// Whether every subscriber got the end marker ([`RawPublisher::finish`]).
    pub end_of_stream_delivered: bool,
}

/// The publisher of an instance's raw stream, for a user's own sensor driver: it
/// opens `mimu/<instance>/raw` with the pipeline's settings, numbers the samples
/// 0, 1, 2, … over the stream, stamps each batch's publish time, stream id and rate,
/// notifies the raw event (so a `--wait event` compensator wakes), and never blocks
/// on a slow subscriber (the message is dropped for it and counted).
///
/// [`RawPublisher::finish`] (or dropping it) sends the end-of-stream marker and stays
/// until the subscribers have left, at most [`LINGER`](crate::pipeline::LINGER).
pub struct RawPublisher {
    // Ports before the services, the services before the tidy-up (drop order).
    notifier: Notifier<Ipc>,
    publisher: service::RawPublisherPort,
    services: Services,
    rate_hz: f64,
    /// Header flags of every batch ([`crate::wire::FLAG_FILE_TIME`] or none).
    flags: u32,
    stats: PublisherStats,
    finished: bool,
    _last_out: LastOut,
}

impl RawPublisher {
    /// Open the raw stream of `instance` as its only publisher; `rate_hz` is the
    /// stream's nominal sample rate (0: unpaced), written into every header.
    pub fn open(instance: &str, rate_hz: f64) -> Result<Self, OpenPublisherError> {
        if !(rate_hz == 0.0 || (rate_hz.is_finite() && rate_hz >= 1.0)) {
            return Err(OpenPublisherError::Rate(rate_hz));
        }
        let last_out = LastOut::new(instance);
        let services = Services::open(instance, "client-publisher")?;
        if services.raw_publishers() > 0 {
            return Err(OpenPublisherError::AlreadyPublishing {
                service: wire::raw_service_name(instance),
            });
        }
        Ok(Self {
            publisher: services.raw_publisher()?,
            notifier: services.raw_notifier()?,
            services,
            rate_hz,
            flags: 0,
            stats: PublisherStats {
                stream_id: role::new_stream_id(),
                ..Default::default()
            },
            finished: false,
            _last_out: last_out,
        })
    }

    /// Say on every following batch whether its sample times are a recording's own
    /// time base ([`crate::wire::FLAG_FILE_TIME`], a replay) rather than this host's
    /// `CLOCK_MONOTONIC` (the default).
    pub fn set_file_time(&mut self, file_time: bool) {
        self.flags = if file_time { wire::FLAG_FILE_TIME } else { 0 };
    }

    /// Subscribers on the raw service now (a compensator, a monitor).
    pub fn subscribers(&self) -> usize {
        self.services.raw_subscribers()
    }

    /// Wait until at least `n` subscribers are there, at most `timeout` (checking
    /// every millisecond, sleeping in between); whether they came. Samples sent
    /// before the compensator subscribes reach no one.
    pub fn wait_for_subscribers(&self, n: usize, timeout: Duration) -> bool {
        role::wait_for(Some(timeout), || self.subscribers() >= n)
    }

    /// Loan an empty batch to fill in place with [`RawLoan::push`] and send with
    /// [`RawLoan::send`] (no copy beyond the pushes).
    pub fn loan(&mut self) -> Result<RawLoan<'_>, PublishError> {
        let sample = self
            .publisher
            .loan_uninit()
            .map_err(|e| PublishError::Loan(IpcError::new("loan", e)))?;
        // SAFETY: as in the pipeline's publisher (`fill_batch`): every field of a
        // RawBatch is an integer or a float array, valid for any bit pattern, and the
        // loaned bytes are initialised (the OS zero-fills the shared segment and it is
        // only ever written with such values), so the batch may be taken as
        // initialised before it is written; only `count` values are read by anyone.
        let batch = unsafe { sample.assume_init() };
        Ok(RawLoan {
            batch,
            len: 0,
            with_temp: false,
            owner: self,
        })
    }

    /// Publish `samples` as one batch (1 to [`BATCH_CAPACITY`] samples, all columns
    /// of one length); to how many subscribers it went.
    pub fn publish(&mut self, samples: &RawSamples<'_>) -> Result<usize, PublishError> {
        let n = samples.sample_ns.len();
        if n == 0 || n > BATCH_CAPACITY {
            return Err(PublishError::Count(n));
        }
        check_lengths(samples)?;
        let mut loan = self.loan()?;
        let b = loan.batch.payload_mut();
        b.sample_ns[..n].copy_from_slice(samples.sample_ns);
        for k in 0..3 {
            b.gyro_raw[k][..n].copy_from_slice(samples.gyro_raw[k]);
            b.accel_raw[k][..n].copy_from_slice(samples.accel_raw[k]);
        }
        if !samples.temp_c.is_empty() {
            b.temp_c[..n].copy_from_slice(samples.temp_c);
            loan.with_temp = true;
        }
        loan.len = n;
        loan.send()
    }

    /// What was sent so far.
    pub fn stats(&self) -> &PublisherStats {
        &self.stats
    }

    /// Send the end-of-stream marker until every subscriber has it (at most
    /// [`END_RETRY`]), then stay until the subscribers have left (at most [`LINGER`](crate::pipeline::LINGER)):
    /// the samples queued for them live in this process's memory.
    pub fn finish(mut self) -> PublisherStats {
        self.end_stream();
        self.stats.clone()
    }

    fn end_stream(&mut self) {
        if self.finished {
            return;
        }
        self.finished = true;
        self.stats.undelivered_by_subscriber = self.services.raw_undelivered_by_subscriber();
        self.stats.end_of_stream_delivered = role::deliver_to_all(
            &self.services,
            || self.subscribers(),
            || {
                let header = RawHeader {
                    stream_id: self.stats.stream_id,
                    ..RawHeader::default()
                };
                role::send_raw_end_marker(&self.publisher, header, self.stats.samples_sent)
            },
        );
        let _ = self.notifier.notify();
        role::linger(|| self.subscribers());
    }
}

impl Drop for RawPublisher {
    /// Ends the stream as [`RawPublisher::finish`] does, if that was not called.
    fn drop(&mut self) {
        self.end_stream();
    }
}

fn check_lengths(samples: &RawSamples<'_>) -> Result<(), PublishError> {
    const NAMES: [&str; 6] = [
        "gyro_raw[0]",
        "gyro_raw[1]",
        "gyro_raw[2]",
        "accel_raw[0]",
        "accel_raw[1]",
        "accel_raw[2]",
    ];
    let expected = samples.sample_ns.len();
    if !samples.temp_c.is_empty() && samples.temp_c.len() != expected {
        return Err(PublishError::Length {
            column: "temp_c",
            len: samples.temp_c.len(),
            expected,
        });
    }
    let columns = samples.gyro_raw.iter().chain(samples.accel_raw.iter());
    for (column, values) in NAMES.into_iter().zip(columns) {
        if values.len() != expected {
            return Err(PublishError::Length {
                column,
                len: values.len(),
                expected,
            });
        }
    }
    Ok(())
}

/// A loaned raw batch being filled in shared memory; [`RawLoan::send`] publishes it,
/// dropping it unsent returns it unpublished (no sequence number is used).
pub struct RawLoan<'a> {
    batch: SampleMut<Ipc, RawBatch, ()>,
    len: usize,
    /// Whether the batch carries temperatures (a sample was pushed with one).
    with_temp: bool,
    owner: &'a mut RawPublisher,
}

impl RawLoan<'_> {
    /// Append one sample (time ns, raw gyro and accel triads x, y, z); false when the
    /// batch is full ([`BATCH_CAPACITY`] samples) and the sample was not taken.
    pub fn push(&mut self, sample_ns: u64, gyro_raw: [f32; 3], accel_raw: [f32; 3]) -> bool {
        let i = self.len;
        if i == BATCH_CAPACITY {
            return false;
        }
        let b = self.batch.payload_mut();
        b.sample_ns[i] = sample_ns;
        for k in 0..3 {
            b.gyro_raw[k][i] = gyro_raw[k];
            b.accel_raw[k][i] = accel_raw[k];
        }
        if self.with_temp {
            b.temp_c[i] = f32::NAN;
        }
        self.len += 1;
        true
    }

    /// [`RawLoan::push`] with the sensor's temperature at the sample, °C. A batch
    /// carries temperatures (and [`crate::wire::FLAG_TEMPERATURE`]) as soon as one
    /// sample has one; samples pushed without read NaN there, which a compensator with
    /// temperature-dependent coefficients flags.
    pub fn push_with_temp(
        &mut self,
        sample_ns: u64,
        gyro_raw: [f32; 3],
        accel_raw: [f32; 3],
        temp_c: f32,
    ) -> bool {
        if !self.push(sample_ns, gyro_raw, accel_raw) {
            return false;
        }
        let temps = &mut self.batch.payload_mut().temp_c[..self.len];
        if !self.with_temp {
            // The samples pushed before had no temperature.
            temps.fill(f32::NAN);
            self.with_temp = true;
        }
        temps[self.len - 1] = temp_c;
        true
    }

    /// Samples pushed so far.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether no sample was pushed.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Whether the batch holds [`BATCH_CAPACITY`] samples.
    pub fn is_full(&self) -> bool {
        self.len == BATCH_CAPACITY
    }

    /// Number the samples, stamp the header (publish time right before the send) and
    /// publish; to how many subscribers it went. An empty batch is refused.
    pub fn send(mut self) -> Result<usize, PublishError> {
        let n = self.len;
        if n == 0 {
            return Err(PublishError::Count(0));
        }
        let owner = self.owner;
        let subscribers = owner.subscribers();
        self.batch.payload_mut().header = RawHeader {
            first_seq: owner.stats.samples_sent,
            publish_ns: clock::now_ns(),
            count: n as u32,
            flags: if self.with_temp {
                owner.flags | FLAG_TEMPERATURE
            } else {
                owner.flags
            },
            stream_id: owner.stats.stream_id,
            rate_hz: owner.rate_hz,
            reserved: [0; 3],
        };
        let delivered = self
            .batch
            .send()
            .map_err(|e| PublishError::Send(IpcError::new("send", e)))?;
        let _ = owner.notifier.notify();
        let s = &mut owner.stats;
        s.batches_sent += 1;
        s.samples_sent += n as u64;
        s.undelivered_messages += subscribers.saturating_sub(delivered) as u64;
        owner.services.name_missed_subscribers();
        Ok(delivered)
    }
}
