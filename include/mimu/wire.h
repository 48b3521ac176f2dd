/*
 * mimu/wire.h — the shared-memory payloads of a mimu pipeline, for C and C++ clients.
 *
 * The C twin of mimu's src/runtime/wire.rs (layouts, flags, type names) and of the
 * settings in src/runtime/pipeline/transport/service.rs (iceoryx2 service settings).
 * tests/pipeline/c_header.rs compiles this header as C and as C++ and compares every
 * size, offset, alignment and constant with the Rust definitions, so the two cannot
 * drift apart unnoticed.
 *
 * Two iceoryx2 publish-subscribe services per pipeline instance (service type `ipc`),
 * each with an event service of the same name that is notified after every send
 * (default event id) for blocking waits:
 *
 *   service                       payload               type name                 sent by
 *   mimu/<instance>/raw           mimu_raw_batch        "mimu::RawBatch/2"        mimu publish
 *   mimu/<instance>/corrected     mimu_corrected_batch  "mimu::CorrectedBatch/2"  mimu compensate
 *
 * To open a service a client must match mimu exactly, or iceoryx2 refuses it:
 *   - iceoryx2 configuration: the default one with global.prefix = "mimu_<instance>_"
 *     (MIMU_CONFIG_PREFIX) and global.root_path = the user's private directory that
 *     `mimu info` prints ("iceoryx2 root": /run/mimu for root, $XDG_RUNTIME_DIR/mimu or
 *     /tmp/mimu-<uid> otherwise, or $MIMU_IPC_DIR); without both the services are not
 *     found;
 *   - payload type details: fixed size, type name MIMU_*_BATCH_TYPE_NAME, size
 *     sizeof(mimu_*_batch), alignment 64; no user header;
 *   - publish-subscribe settings: MIMU_SUBSCRIBER_MAX_BUFFER_SIZE,
 *     MIMU_SUBSCRIBER_MAX_BORROWED_SAMPLES, MIMU_HISTORY_SIZE, safe overflow off
 *     (MIMU_SAFE_OVERFLOW), MIMU_MAX_PUBLISHERS, MIMU_MAX_SUBSCRIBERS, MIMU_MAX_NODES
 *     (an opening client may ask for less, never for more);
 *   - event settings: MIMU_EVENT_MAX_NOTIFIERS, MIMU_EVENT_MAX_LISTENERS,
 *     MIMU_EVENT_MAX_NODES;
 *   - a subscriber's buffer at most MIMU_SUBSCRIBER_MAX_BUFFER_SIZE.
 *
 * Every message is a batch of up to MIMU_BATCH_CAPACITY samples in structure-of-arrays
 * form: one array per axis, element i of every array belongs to sample first_seq + i,
 * only the first `count` elements are valid. Values are IEEE-754 float (f32), integers
 * little-endian (the host's order: iceoryx2 is same-host shared memory). Times are
 * CLOCK_MONOTONIC nanoseconds unless MIMU_FLAG_FILE_TIME says otherwise.
 *
 * Needs C11 (_Alignas, _Static_assert) or C++11 (alignas, static_assert).
 */
#ifndef MIMU_WIRE_H
#define MIMU_WIRE_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
#define MIMU_ALIGN64 alignas(64)
#define MIMU_STATIC_ASSERT(cond, msg) static_assert(cond, msg)
extern "C" {
#else
#define MIMU_ALIGN64 _Alignas(64)
#define MIMU_STATIC_ASSERT(cond, msg) _Static_assert(cond, msg)
#endif

/* ---- Batches ---------------------------------------------------------------- */

/** Samples a batch can hold (fixed: one layout for every client). */
#define MIMU_BATCH_CAPACITY 1024

/** Payload alignment of both batches, bytes (the arrays start on cache lines). */
#define MIMU_BATCH_ALIGNMENT 64

/* ---- Header flags (`flags` of both headers) ---------------------------------- */

/** The last message of a stream: `count` is 0 and `first_seq` is the number of samples
 *  the stream published (the sequence number the next sample would have had). */
#define MIMU_FLAG_END_OF_STREAM (UINT32_C(1) << 0)
/** Corrected header only: the values are the raw sensor outputs copied unchanged
 *  (`--method relay`), in the sensor's own units — NOT rad/s and m/s² as the field
 *  names say. A client must not take them for SI values. */
#define MIMU_FLAG_RAW_UNITS (UINT32_C(1) << 1)
/** `sample_ns` holds the sample times of a replayed recording (its own time base, e.g.
 *  a log's t_ns), not CLOCK_MONOTONIC times of this host. `publish_ns` and the other
 *  header times are always CLOCK_MONOTONIC. */
#define MIMU_FLAG_FILE_TIME (UINT32_C(1) << 2)
/** Corrected header only, with MIMU_FLAG_END_OF_STREAM: the compensator ended the
 *  stream itself because the raw publisher died without an end marker; `first_seq` is
 *  the samples it had accounted, what came after is unknown (the stream was cut short). */
#define MIMU_FLAG_SOURCE_LOST (UINT32_C(1) << 3)
/** Raw header only: `temp_c` holds the sensor's temperature at each sample, deg C.
 *  Without it the array's content is unspecified (the source has no temperature). */
#define MIMU_FLAG_TEMPERATURE (UINT32_C(1) << 4)
/** Both headers: the raw values are SI already (gyro rad/s, accelerometer m/s^2), not
 *  the sensor's own units: a replayed EuRoC CSV or MCAP file. A compensator takes such
 *  a stream only with coefficients for SI input (`[input] units = "si"`, e.g.
 *  assets/identity-si.toml) and refuses its samples otherwise; the corrected header
 *  keeps the flag. */
#define MIMU_FLAG_SI_UNITS (UINT32_C(1) << 5)

/* ---- Per-sample status bits (`status` of the corrected batch; 0 = good) ------- */

/** A gyro axis read at or beyond its full-scale range. */
#define MIMU_STATUS_SATURATED_GYRO (UINT8_C(1) << 0)
/** An accelerometer axis read at or beyond its full-scale range. */
#define MIMU_STATUS_SATURATED_ACCEL (UINT8_C(1) << 1)
/** A raw gyro axis was NaN or infinite, or an output angular rate axis is (a finite raw
 *  value overflowing f32 once scaled, or a non-finite force through g-sensitivity). */
#define MIMU_STATUS_NON_FINITE_GYRO (UINT8_C(1) << 2)
/** A raw accelerometer axis was NaN or infinite, or an output specific force axis is. */
#define MIMU_STATUS_NON_FINITE_ACCEL (UINT8_C(1) << 3)
/** The coefficients depend on temperature and the sample's temperature is unknown:
 *  missing (the raw batch has no MIMU_FLAG_TEMPERATURE; compensated at the reference
 *  temperature t_ref_c) or NaN/infinite (its outputs are then not finite, and both
 *  NON_FINITE bits are set too). */
#define MIMU_STATUS_TEMPERATURE_UNKNOWN (UINT8_C(1) << 4)
/** The coefficients depend on temperature and the sample's finite temperature is
 *  outside their valid range (the calibrated span t_range_c widened by 5 deg C, or
 *  -40 .. 85 deg C without one): compensated at the range's nearest edge. */
#define MIMU_STATUS_TEMPERATURE_OUT_OF_RANGE (UINT8_C(1) << 5)

/* ---- Method codes (`method` of the corrected header; stable, never renumbered) - */

/** The direct model x = K N + b. */
#define MIMU_METHOD_DIRECT UINT32_C(1)
/** The traditional model S^-1 (N - c), S inverted for every triad. */
#define MIMU_METHOD_INVERSE_PER_SAMPLE UINT32_C(2)
/** The traditional model with S^-1 and S^-1 c computed once. */
#define MIMU_METHOD_INVERSE_CACHED UINT32_C(3)
/** No compensation: the raw values copied (MIMU_FLAG_RAW_UNITS is set). */
#define MIMU_METHOD_RELAY UINT32_C(4)
/** The traditional model as usually written: S(T), c(T) and a general 3x3 inverse
 *  per sample, scalar f64 (the yardstick of `mimu run`, not a product kernel). */
#define MIMU_METHOD_INVERSE_TEXTBOOK UINT32_C(5)

/* ---- Type names (iceoryx2 type details; the number is the layout version) ----- */

#define MIMU_RAW_HEADER_TYPE_NAME "mimu::RawHeader/1"
#define MIMU_RAW_BATCH_TYPE_NAME "mimu::RawBatch/2"
#define MIMU_CORRECTED_HEADER_TYPE_NAME "mimu::CorrectedHeader/2"
#define MIMU_CORRECTED_BATCH_TYPE_NAME "mimu::CorrectedBatch/2"

/* ---- Sizes, bytes ------------------------------------------------------------- */

#define MIMU_RAW_HEADER_SIZE 64
#define MIMU_RAW_BATCH_SIZE 36928
#define MIMU_CORRECTED_HEADER_SIZE 128
#define MIMU_CORRECTED_BATCH_SIZE 33920

/* ---- Names of an instance's services and files -------------------------------- */

/** Longest instance name accepted; its characters are A-Z a-z 0-9 _ - only. */
#define MIMU_MAX_INSTANCE_LEN 40
/** Service names of an instance given as a string literal, e.g.
 *  MIMU_CORRECTED_SERVICE_NAME("lab") is "mimu/lab/corrected". */
#define MIMU_RAW_SERVICE_NAME(instance) "mimu/" instance "/raw"
#define MIMU_CORRECTED_SERVICE_NAME(instance) "mimu/" instance "/corrected"
/** The same as printf formats, for an instance known at run time. */
#define MIMU_RAW_SERVICE_NAME_FMT "mimu/%s/raw"
#define MIMU_CORRECTED_SERVICE_NAME_FMT "mimu/%s/corrected"
/** The iceoryx2 configuration prefix (global.prefix) of an instance. */
#define MIMU_CONFIG_PREFIX(instance) "mimu_" instance "_"
#define MIMU_CONFIG_PREFIX_FMT "mimu_%s_"

/* ---- iceoryx2 service settings (publish-subscribe, both services) ------------- */

/** Messages a subscriber's queue holds; a subscriber's buffer may not be larger. */
#define MIMU_SUBSCRIBER_MAX_BUFFER_SIZE 1024
/** Samples one subscriber may hold at once. */
#define MIMU_SUBSCRIBER_MAX_BORROWED_SAMPLES 40
/** No history: a late subscriber gets only what is sent after it joined. */
#define MIMU_HISTORY_SIZE 0
/** Safe overflow off (0): a full queue rejects the new message and the publisher
 *  counts the drop, so drops are never silent. */
#define MIMU_SAFE_OVERFLOW 0
#define MIMU_MAX_PUBLISHERS 3
/** Compensator, monitor, a restarted one while the dead one is cleaned up, one extra
 *  client. */
#define MIMU_MAX_SUBSCRIBERS 4
#define MIMU_MAX_NODES 16

/* ---- iceoryx2 service settings (the event service of each) -------------------- */

#define MIMU_EVENT_MAX_NOTIFIERS 8
#define MIMU_EVENT_MAX_LISTENERS 8
#define MIMU_EVENT_MAX_NODES 16

/* ---- Layouts ------------------------------------------------------------------ */

/** Header of a raw batch (64 bytes). */
typedef struct mimu_raw_header {
    /** Sequence number of the batch's first sample; samples are numbered 0, 1, 2, …
     *  over the whole stream without gaps at the source. Offset 0. */
    uint64_t first_seq;
    /** When the publisher handed the batch to iceoryx2, CLOCK_MONOTONIC ns. Offset 8. */
    uint64_t publish_ns;
    /** Valid samples in this batch, 0 ..= MIMU_BATCH_CAPACITY. Offset 16. */
    uint32_t count;
    /** Bit set of MIMU_FLAG_*. Offset 20. */
    uint32_t flags;
    /** Random id of the publisher's stream: a restarted publisher starts a new stream
     *  at sequence 0 with a new id. Offset 24. */
    uint64_t stream_id;
    /** Nominal sample rate of the stream, Hz; 0 for an unpaced stream. Offset 32. */
    double rate_hz;
    /** Zero. Offset 40, 24 bytes. */
    uint64_t reserved[3];
} mimu_raw_header;

/** Header of a corrected batch (128 bytes; version 2 added coeffs_id). */
typedef struct mimu_corrected_header {
    /** Sequence number of the first sample, copied from the raw batch. Offset 0. */
    uint64_t first_seq;
    /** publish_ns of the raw batch, CLOCK_MONOTONIC ns. Offset 8. */
    uint64_t raw_publish_ns;
    /** Valid samples, copied from the raw batch. Offset 16. */
    uint32_t count;
    /** Bit set of MIMU_FLAG_*: the raw batch's, plus MIMU_FLAG_RAW_UNITS from a relay.
     *  Offset 20. */
    uint32_t flags;
    /** When the compensator received the raw batch, CLOCK_MONOTONIC ns. Offset 24. */
    uint64_t receive_ns;
    /** When the compensator handed this batch to iceoryx2, CLOCK_MONOTONIC ns.
     *  Offset 32. */
    uint64_t done_ns;
    /** Time of the compensation kernel for the whole batch, ns (TSC, timer overhead
     *  subtracted). Offset 40. */
    uint64_t compute_ns;
    /** Method code, MIMU_METHOD_*. Offset 48. */
    uint32_t method;
    /** Overhead of one timed region that was subtracted from compute_ns, ns.
     *  Offset 52. */
    uint32_t timer_overhead_ns;
    /** stream_id of the raw batch. Offset 56. */
    uint64_t stream_id;
    /** Id of the coefficients that produced this batch (FNV-1a of their values); it
     *  changes when the compensator reloads its coefficient file; 0 from a relay.
     *  Offset 64. */
    uint64_t coeffs_id;
    /** Zero. Offset 72, 56 bytes. */
    uint64_t reserved[7];
} mimu_corrected_header;

/** A batch of raw samples in sensor units (this MIMU: nominal deg/s and nominal g).
 *  36 928 bytes, 64-byte aligned (version 2 added temp_c at the end). */
typedef struct mimu_raw_batch {
    /** Sequence, count, publish time. Offset 0. */
    MIMU_ALIGN64 mimu_raw_header header;
    /** Sampling time of each sample, CLOCK_MONOTONIC ns. Offset 64. */
    uint64_t sample_ns[MIMU_BATCH_CAPACITY];
    /** Raw gyro outputs per axis (x, y, z), sensor units. Offset 8256. */
    float gyro_raw[3][MIMU_BATCH_CAPACITY];
    /** Raw accelerometer outputs per axis (x, y, z), sensor units. Offset 20544. */
    float accel_raw[3][MIMU_BATCH_CAPACITY];
    /** The sensor's temperature at each sample, deg C, valid with MIMU_FLAG_TEMPERATURE.
     *  Offset 32832. */
    float temp_c[MIMU_BATCH_CAPACITY];
} mimu_raw_batch;

/** A batch of corrected samples: body-frame angular rate in rad/s and specific force
 *  in m/s² (ROS REP 145), unless MIMU_FLAG_RAW_UNITS is set. 33 920 bytes, 64-byte
 *  aligned. */
typedef struct mimu_corrected_batch {
    /** Sequence, count, timestamps, compute time, method, coefficient id. Offset 0. */
    MIMU_ALIGN64 mimu_corrected_header header;
    /** Sampling time of each sample (copied from the raw batch). Offset 128. */
    uint64_t sample_ns[MIMU_BATCH_CAPACITY];
    /** Corrected angular rate per axis (x, y, z), rad/s. Offset 8320. */
    float gyro_rad_s[3][MIMU_BATCH_CAPACITY];
    /** Corrected specific force per axis (x, y, z), m/s². Offset 20608. */
    float accel_m_s2[3][MIMU_BATCH_CAPACITY];
    /** Per-sample status, bit set of MIMU_STATUS_*; 0 is a good sample. Offset 32896. */
    uint8_t status[MIMU_BATCH_CAPACITY];
} mimu_corrected_batch;

/* ---- The documented layout, checked at compile time --------------------------- */

MIMU_STATIC_ASSERT(sizeof(float) == 4 && sizeof(double) == 8, "IEEE-754 f32 and f64");

MIMU_STATIC_ASSERT(sizeof(mimu_raw_header) == MIMU_RAW_HEADER_SIZE, "raw header size");
MIMU_STATIC_ASSERT(offsetof(mimu_raw_header, first_seq) == 0, "raw first_seq");
MIMU_STATIC_ASSERT(offsetof(mimu_raw_header, publish_ns) == 8, "raw publish_ns");
MIMU_STATIC_ASSERT(offsetof(mimu_raw_header, count) == 16, "raw count");
MIMU_STATIC_ASSERT(offsetof(mimu_raw_header, flags) == 20, "raw flags");
MIMU_STATIC_ASSERT(offsetof(mimu_raw_header, stream_id) == 24, "raw stream_id");
MIMU_STATIC_ASSERT(offsetof(mimu_raw_header, rate_hz) == 32, "raw rate_hz");
MIMU_STATIC_ASSERT(offsetof(mimu_raw_header, reserved) == 40, "raw reserved");

MIMU_STATIC_ASSERT(sizeof(mimu_raw_batch) == MIMU_RAW_BATCH_SIZE, "raw batch size");
MIMU_STATIC_ASSERT(offsetof(mimu_raw_batch, header) == 0, "raw header");
MIMU_STATIC_ASSERT(offsetof(mimu_raw_batch, sample_ns) == 64, "raw sample_ns");
MIMU_STATIC_ASSERT(offsetof(mimu_raw_batch, gyro_raw) == 8256, "raw gyro_raw");
MIMU_STATIC_ASSERT(offsetof(mimu_raw_batch, accel_raw) == 20544, "raw accel_raw");
MIMU_STATIC_ASSERT(offsetof(mimu_raw_batch, temp_c) == 32832, "raw temp_c");

MIMU_STATIC_ASSERT(sizeof(mimu_corrected_header) == MIMU_CORRECTED_HEADER_SIZE,
                   "corrected header size");
MIMU_STATIC_ASSERT(offsetof(mimu_corrected_header, first_seq) == 0, "first_seq");
MIMU_STATIC_ASSERT(offsetof(mimu_corrected_header, raw_publish_ns) == 8, "raw_publish_ns");
MIMU_STATIC_ASSERT(offsetof(mimu_corrected_header, count) == 16, "corrected count");
MIMU_STATIC_ASSERT(offsetof(mimu_corrected_header, flags) == 20, "corrected flags");
MIMU_STATIC_ASSERT(offsetof(mimu_corrected_header, receive_ns) == 24, "receive_ns");
MIMU_STATIC_ASSERT(offsetof(mimu_corrected_header, done_ns) == 32, "done_ns");
MIMU_STATIC_ASSERT(offsetof(mimu_corrected_header, compute_ns) == 40, "compute_ns");
MIMU_STATIC_ASSERT(offsetof(mimu_corrected_header, method) == 48, "method");
MIMU_STATIC_ASSERT(offsetof(mimu_corrected_header, timer_overhead_ns) == 52,
                   "timer_overhead_ns");
MIMU_STATIC_ASSERT(offsetof(mimu_corrected_header, stream_id) == 56, "corrected stream_id");
MIMU_STATIC_ASSERT(offsetof(mimu_corrected_header, coeffs_id) == 64, "coeffs_id");
MIMU_STATIC_ASSERT(offsetof(mimu_corrected_header, reserved) == 72, "corrected reserved");

MIMU_STATIC_ASSERT(sizeof(mimu_corrected_batch) == MIMU_CORRECTED_BATCH_SIZE,
                   "corrected batch size");
MIMU_STATIC_ASSERT(offsetof(mimu_corrected_batch, header) == 0, "corrected header");
MIMU_STATIC_ASSERT(offsetof(mimu_corrected_batch, sample_ns) == 128, "corrected sample_ns");
MIMU_STATIC_ASSERT(offsetof(mimu_corrected_batch, gyro_rad_s) == 8320, "gyro_rad_s");
MIMU_STATIC_ASSERT(offsetof(mimu_corrected_batch, accel_m_s2) == 20608, "accel_m_s2");
MIMU_STATIC_ASSERT(offsetof(mimu_corrected_batch, status) == 32896, "status");

#ifdef __cplusplus
MIMU_STATIC_ASSERT(alignof(mimu_raw_batch) == MIMU_BATCH_ALIGNMENT, "raw batch alignment");
MIMU_STATIC_ASSERT(alignof(mimu_corrected_batch) == MIMU_BATCH_ALIGNMENT,
                   "corrected batch alignment");
} /* extern "C" */
#else
MIMU_STATIC_ASSERT(_Alignof(mimu_raw_batch) == MIMU_BATCH_ALIGNMENT, "raw batch alignment");
MIMU_STATIC_ASSERT(_Alignof(mimu_corrected_batch) == MIMU_BATCH_ALIGNMENT,
                   "corrected batch alignment");
#endif

#endif /* MIMU_WIRE_H */
