//! [`CorrectedSubscriber`]: a consumer of `mimu/<instance>/corrected`.

use super::accounting::{Accounting, SubscriberStats};
use super::LastOut;
use crate::kernel::Method;
use crate::pipeline::service::{self, Ipc, IpcError, Services};
use crate::pipeline::wait::EVENT_TIMEOUT;
use crate::wire::{
    CorrectedBatch, CorrectedHeader, BATCH_CAPACITY, FLAG_END_OF_STREAM, FLAG_FILE_TIME,
    FLAG_RAW_UNITS, FLAG_SOURCE_LOST,
};
use iceoryx2::port::listener::Listener;
use iceoryx2::sample::Sample;
use std::marker::PhantomData;
use std::time::Duration;
use thiserror::Error;

/// Why a [`CorrectedSubscriber`] could not be opened.
#[derive(Debug, Error)]
pub enum OpenSubscriberError {
    /// The instance name, the node, the services or the ports (iceoryx2); the
    /// message says which.
    #[error(transparent)]
    Ipc(#[from] IpcError),
    /// The corrected service has as many subscribers as it has room for already
    /// (the monitor, other clients, or dead ones not yet cleaned up).
    #[error(
        "{service} has its {max} subscribers already (monitor and clients); stop one, \
         or wait until a dead one is cleaned up"
    )]
    NoRoom {
        /// The corrected service.
        service: String,
        /// Subscribers the service admits.
        max: usize,
    },
}

/// Why receiving or waiting failed.
#[derive(Debug, Error)]
pub enum ReceiveError {
    /// iceoryx2 could not hand out a batch (a connection to a publisher failed).
    #[error("cannot receive a corrected batch")]
    Receive(#[source] IpcError),
    /// Blocking on the corrected service's event failed.
    #[error("cannot wait on the corrected stream's event")]
    Wait(#[source] IpcError),
}

/// A consumer of an instance's corrected stream, as a navigation filter or a recorder
/// would be one: it opens `mimu/<instance>/corrected` with the pipeline's settings,
/// hands out one batch at a time, and accounts for the sequence (see
/// [`SubscriberStats`]).
///
/// Its queue holds [`service::SUBSCRIBER_BUFFER`] messages; a client that falls
/// further behind loses messages (the compensator counts them, and this client sees
/// them as gaps). The instance has room for [`service::MAX_SUBSCRIBERS`] (or what
/// [`service::CLIENTS_ENV`] gave its creator)
/// subscribers in all (the monitor takes one).
pub struct CorrectedSubscriber {
    // Ports before the services, the services before the tidy-up (drop order).
    subscriber: service::CorrectedSubscriberPort,
    listener: Listener<Ipc>,
    services: Services,
    accounting: Accounting,
    _last_out: LastOut,
}

impl CorrectedSubscriber {
    /// Open the corrected stream of `instance` (creating the services if no role runs
    /// yet, so a client may start before the pipeline).
    pub fn open(instance: &str) -> Result<Self, OpenSubscriberError> {
        let last_out = LastOut::new(instance);
        let services = Services::open(instance, "client")?;
        if services.corrected_subscribers() >= services.corrected_room() {
            return Err(OpenSubscriberError::NoRoom {
                service: crate::wire::corrected_service_name(instance),
                max: services.corrected_room(),
            });
        }
        Ok(Self {
            subscriber: services.corrected_subscriber()?,
            listener: services.corrected_listener()?,
            services,
            accounting: Accounting::default(),
            _last_out: last_out,
        })
    }

    /// The next batch if one has arrived, without blocking. Every message is
    /// accounted in [`CorrectedSubscriber::stats`]; only batches in sequence and the
    /// end marker (once) are handed out: a repeated end marker, a batch behind the
    /// sequence (a duplicate), a malformed header, another stream's batch and an
    /// implausible sequence jump are counted and skipped, so what is handed out is
    /// always valid (`len() ≤ BATCH_CAPACITY`) and in order.
    pub fn receive(&mut self) -> Result<Option<CorrectedBatchRef<'_>>, ReceiveError> {
        loop {
            let received = self
                .subscriber
                .receive()
                .map_err(|e| ReceiveError::Receive(IpcError::new("receive", e)))?;
            let Some(sample) = received else {
                return Ok(None);
            };
            if self.accounting.note(&sample.payload().header) {
                return Ok(Some(CorrectedBatchRef {
                    sample,
                    _subscriber: PhantomData,
                }));
            }
        }
    }

    /// Block until a batch may have arrived or `timeout` passes (the compensator
    /// notifies the corrected event after each batch); whether something came.
    /// Returns at once when a batch is already waiting. A process that must not
    /// spin calls this between [`CorrectedSubscriber::receive`]s.
    ///
    /// It looks at the queue again at least every 10 ms while it waits: iceoryx2 0.10
    /// loses a notification now and then (see `pipeline::wait`), and a batch that came
    /// without one is then seen late by at most that.
    pub fn wait(&self, timeout: Duration) -> Result<bool, ReceiveError> {
        let deadline = std::time::Instant::now() + timeout;
        loop {
            let waiting = self
                .subscriber
                .has_samples()
                .map_err(|e| ReceiveError::Receive(IpcError::new("look for samples", e)))?;
            if waiting {
                return Ok(true);
            }
            let left = deadline.saturating_duration_since(std::time::Instant::now());
            if left.is_zero() {
                return Ok(false);
            }
            let events = self
                .listener
                .timed_wait(|_| {}, left.min(EVENT_TIMEOUT))
                .map_err(|e| ReceiveError::Wait(IpcError::new("timed wait", e)))?;
            if events > 0 {
                return Ok(true);
            }
        }
    }

    /// What was received and missed so far.
    pub fn stats(&self) -> &SubscriberStats {
        self.accounting.stats()
    }

    /// Publishers on the corrected service now (1 while a compensator runs).
    pub fn publishers(&self) -> usize {
        self.services.corrected_publishers()
    }
}

/// One received corrected batch, read in place in shared memory (no copy). Only the
/// first [`CorrectedBatchRef::len`] samples are returned by the accessors. While it
/// is held, the subscriber cannot receive; drop it to release the batch.
pub struct CorrectedBatchRef<'a> {
    sample: Sample<Ipc, CorrectedBatch, ()>,
    _subscriber: PhantomData<&'a mut CorrectedSubscriber>,
}

impl CorrectedBatchRef<'_> {
    /// The whole batch as it is on the wire.
    pub fn batch(&self) -> &CorrectedBatch {
        self.sample.payload()
    }

    /// Its header (sequence, timestamps, method, coefficient id, flags).
    pub fn header(&self) -> &CorrectedHeader {
        &self.batch().header
    }

    /// Valid samples (0 for an end marker).
    pub fn len(&self) -> usize {
        (self.header().count as usize).min(BATCH_CAPACITY)
    }

    /// Whether the batch holds no sample (an end marker).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Sequence number of the first sample (of an end marker: the stream's total).
    pub fn first_seq(&self) -> u64 {
        self.header().first_seq
    }

    /// The stream's identifier (new when the publisher restarts).
    pub fn stream_id(&self) -> u64 {
        self.header().stream_id
    }

    /// The compensation method, `None` for an end marker or an unknown code.
    pub fn method(&self) -> Option<Method> {
        Method::from_code(self.header().method)
    }

    /// Identifier of the coefficients that made the batch
    /// ([`crate::coeffs::Coefficients::id`]); 0 from a relay.
    pub fn coeffs_id(&self) -> u64 {
        self.header().coeffs_id
    }

    /// Whether the values are raw sensor outputs in sensor units (°/s and g for this
    /// MIMU) from `--method relay`, not rad/s and m/s²: never feed them to a filter
    /// as SI values.
    pub fn raw_units(&self) -> bool {
        self.header().flags & FLAG_RAW_UNITS != 0
    }

    /// Whether the sample times are a replayed recording's own time base rather than
    /// this host's `CLOCK_MONOTONIC`.
    pub fn file_time(&self) -> bool {
        self.header().flags & FLAG_FILE_TIME != 0
    }

    /// Whether this is the end marker of the stream (no samples; `first_seq` is the
    /// number of samples the stream published).
    pub fn is_end_of_stream(&self) -> bool {
        self.header().flags & FLAG_END_OF_STREAM != 0
    }

    /// Whether this end marker was written by the compensator because the raw
    /// publisher died without one ([`crate::wire::FLAG_SOURCE_LOST`]): the stream was
    /// cut short, what it sent after `first_seq` is unknown.
    pub fn source_lost(&self) -> bool {
        self.header().flags & FLAG_SOURCE_LOST != 0
    }

    /// Sample times, ns (`CLOCK_MONOTONIC` unless [`CorrectedBatchRef::file_time`]).
    pub fn sample_ns(&self) -> &[u64] {
        &self.batch().sample_ns[..self.len()]
    }

    /// Angular rate per axis (x, y, z), rad/s (sensor units if
    /// [`CorrectedBatchRef::raw_units`]).
    pub fn gyro_rad_s(&self) -> [&[f32]; 3] {
        let n = self.len();
        let g = &self.batch().gyro_rad_s;
        [&g[0][..n], &g[1][..n], &g[2][..n]]
    }

    /// Specific force per axis (x, y, z), m/s² (sensor units if
    /// [`CorrectedBatchRef::raw_units`]).
    pub fn accel_m_s2(&self) -> [&[f32]; 3] {
        let n = self.len();
        let a = &self.batch().accel_m_s2;
        [&a[0][..n], &a[1][..n], &a[2][..n]]
    }

    /// Per-sample status bits ([`crate::kernel::status`]); 0 is a good sample.
    pub fn status(&self) -> &[u8] {
        &self.batch().status[..self.len()]
    }
}
