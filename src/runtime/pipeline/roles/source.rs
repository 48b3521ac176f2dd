//! What the publisher streams: a table of raw samples (structure of arrays, sensor
//! units), generated before streaming starts so that the hot loop only copies.
//!
//! - [`SampleTable::simulated`]: the default MIMU ([`ImuTruth::default_unit`]) on the
//!   spinning-projectile trajectory, with the unit's noise, quantization and
//!   saturation, from a seed: the same seed gives the same stream, bit for bit.
//! - [`SampleTable::from_record`]: the raw columns `gx..az` of a turntable record
//!   (docs/formats.md §1), for replay, read with [`crate::record::RecordReader`] (every
//!   refusal of the contract, with its line and column).
//! - [`SampleTable::from_record_lenient`], [`SampleTable::parse_record`]: the same
//!   reader with [`ReadOptions::allow_non_finite`] — NaN and ±inf pass through, every
//!   other refusal stays — so that a replay can inject the faults the compensator must
//!   flag (`mimu publish --replay FILE --allow-non-finite`).
//! - [`SampleTable::from_raw_log`], [`SampleTable::parse_raw_log`]: a continuous raw
//!   log or an EuRoC IMU CSV (docs/formats.md §6) with its sample times
//!   ([`SampleTable::time_ns`]) and its [`LogReport`] (gaps), read with
//!   [`crate::raw_log::RawLogReader`].
//! - [`SampleTable::from_mcap`]: the `sensor_msgs/msg/Imu` messages of an MCAP file
//!   with their stamps as sample times, read with [`crate::io::mcap_replay`].

use crate::io::mcap_replay::{self, McapReplayError};
use crate::raw_log::{FileKind, LogReport, RawLogError, RawLogReader};
use crate::record::{ReadOptions, RecordError, RecordReader};
use crate::simulate::trajectory::ProjectileTrajectory;
use crate::simulate::ImuTruth;
use rand::SeedableRng;
use serde::{Deserialize, Serialize};
use std::io::BufRead;
use std::path::Path;
use thiserror::Error;

/// The units of a raw stream's values: the sensor's own, or SI (rad/s, m/s²). On the
/// wire [`crate::wire::FLAG_SI_UNITS`] says SI; in a coefficient file the top-level
/// table `[input]` with `units = "si"` says the coefficients take SI raw values
/// (`units = "sensor"`, or no `[input]` table: the sensor's own units).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum RawUnits {
    /// The sensor's own units (this MIMU: nominal °/s and g).
    #[default]
    Sensor,
    /// rad/s and m/s² (an EuRoC CSV, an MCAP file's `sensor_msgs/msg/Imu`).
    Si,
}

/// The key of a coefficient file that says which raw units its coefficients take.
pub const INPUT_UNITS_KEY: &str = "[input] units";

/// A coefficient file's [`INPUT_UNITS_KEY`] is neither `si` nor `sensor`.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error(
    "{INPUT_UNITS_KEY} must be \"si\" (raw rad/s and m/s²) or \"sensor\" (the sensor's own \
     units), found {}",
    found.as_deref().unwrap_or("nothing")
)]
pub struct InputUnitsError {
    /// The value found, as TOML (`None`: the table has no `units`).
    pub found: Option<String>,
}

impl RawUnits {
    /// The units a raw header's flags say.
    pub fn of_flags(flags: u32) -> Self {
        if flags & crate::wire::FLAG_SI_UNITS != 0 {
            Self::Si
        } else {
            Self::Sensor
        }
    }

    /// The header flag of these units.
    pub fn flag(self) -> u32 {
        match self {
            Self::Sensor => 0,
            Self::Si => crate::wire::FLAG_SI_UNITS,
        }
    }

    /// The raw units a coefficient file's models take (its `[input] units`); any
    /// other value than `si` or `sensor` is refused, naming the key.
    pub fn of_coefficients(c: &crate::coeffs::Coefficients) -> Result<Self, InputUnitsError> {
        let Some(input) = c.extra.get("input") else {
            return Ok(Self::Sensor);
        };
        let units = input.as_table().and_then(|t| t.get("units"));
        match units.and_then(|u| u.as_str()) {
            Some("si") => Ok(Self::Si),
            Some("sensor") => Ok(Self::Sensor),
            _ => Err(InputUnitsError {
                found: units.map(|u| u.to_string()),
            }),
        }
    }

    /// The units in words, for messages.
    pub fn describe(self) -> &'static str {
        match self {
            Self::Sensor => "the sensor's own units (°/s, g)",
            Self::Si => "SI (rad/s, m/s²)",
        }
    }
}

/// Raw samples in structure-of-arrays form, in [`SampleTable::units`].
#[derive(Debug, Clone, PartialEq)]
pub struct SampleTable {
    /// Raw gyro x, y, z.
    pub gyro: [Vec<f32>; 3],
    /// Raw accel x, y, z.
    pub accel: [Vec<f32>; 3],
    /// Each sample's time in the file's time base, ns, strictly increasing (a raw
    /// log); empty when the samples have no times of their own (then the publisher's
    /// schedule gives them theirs).
    pub time_ns: Vec<u64>,
    /// Each sample's sensor temperature, °C; empty when the source has none (then the
    /// batches go out without [`crate::wire::FLAG_TEMPERATURE`]).
    pub temp_c: Vec<f32>,
    /// The values' units: SI for an EuRoC CSV and an MCAP file (the batches carry
    /// [`crate::wire::FLAG_SI_UNITS`]), the sensor's own otherwise.
    pub units: RawUnits,
}

/// The temperature of a simulated unit over one pass of its table: from `start_c` to
/// `peak_c` and back (a warm-up and a cool-down, so a looped table has no jump), read by
/// a sensor with white noise and an output quantum.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TemperatureRamp {
    /// Temperature at the start (and end) of the table, °C.
    pub start_c: f64,
    /// Temperature in the middle of the table, °C.
    pub peak_c: f64,
    /// Standard deviation of the temperature sensor's noise, °C.
    pub noise_sigma_c: f64,
    /// The temperature sensor's LSB, °C (0: not quantized). MEMS IMUs read their die
    /// temperature in steps of 1/128 to 1/512 °C.
    #[serde(default)]
    pub quantum_c: f64,
}

impl TemperatureRamp {
    /// The die temperature at fraction `x` (0 ..= 1) of the table, °C: a smooth
    /// (raised-cosine) rise to the peak and fall back.
    pub fn die_c(&self, x: f64) -> f64 {
        let rise = 0.5 - 0.5 * (std::f64::consts::TAU * x).cos();
        self.start_c + (self.peak_c - self.start_c) * rise
    }
}

/// Errors reading a record for replay.
#[derive(Debug, Error)]
pub enum SourceError {
    /// The file could not be opened.
    #[error("cannot read {path}")]
    Io {
        /// The file.
        path: String,
        /// The OS error.
        #[source]
        source: std::io::Error,
    },
    /// The record breaks docs/formats.md §1 (the reader's error names line and column).
    #[error("{origin}")]
    Record {
        /// The file, or `<text>` for a record given as text.
        origin: String,
        /// The reader's error.
        #[source]
        source: RecordError,
    },
    /// The raw log breaks docs/formats.md §6 (the reader's error names line and column).
    #[error("{origin}")]
    RawLog {
        /// The file, or `<text>` for a log given as text.
        origin: String,
        /// The reader's error.
        #[source]
        source: RawLogError,
    },
    /// The MCAP file cannot be replayed (the reader's error names the message).
    #[error("{origin}")]
    Mcap {
        /// The file.
        origin: String,
        /// The reader's error.
        #[source]
        source: McapReplayError,
    },
}

/// The header line of a turntable record (docs/formats.md §1).
pub use crate::record::HEADER as RECORD_HEADER;

impl SampleTable {
    /// Number of samples.
    pub fn len(&self) -> usize {
        self.gyro[0].len()
    }

    /// Whether the table is empty.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// `len` samples of the default unit on the default trajectory, sampled at
    /// `rate_hz` (the trajectory's time base; 10 kHz when 0 is given), from `seed`.
    pub fn simulated(len: usize, rate_hz: f64, seed: u64) -> Self {
        let truth = ImuTruth::default_unit();
        Self::simulate(len, rate_hz, seed, |_, _| (truth, None))
    }

    /// `len` samples of a unit whose temperature follows `ramp` (°C, one cycle over
    /// the table, so a looped table stays continuous), on the default trajectory:
    /// `truth_at(T)` is the unit at temperature `T`; each sample carries the
    /// temperature its sensor reads (`ramp`'s noise added).
    pub fn simulated_thermal(
        len: usize,
        rate_hz: f64,
        seed: u64,
        ramp: &TemperatureRamp,
        truth_at: impl Fn(f64) -> ImuTruth,
    ) -> Self {
        let mut noise = rand::rngs::StdRng::seed_from_u64(seed ^ 0x7e39_ab1c);
        Self::simulate(len, rate_hz, seed, |i, _| {
            let t = ramp.die_c(i as f64 / len.max(1) as f64);
            let mut read = t + ramp.noise_sigma_c
                * rand_distr::Distribution::<f64>::sample(&rand_distr::StandardNormal, &mut noise);
            if ramp.quantum_c > 0.0 {
                read = (read / ramp.quantum_c).round() * ramp.quantum_c;
            }
            (truth_at(t), Some(read as f32))
        })
    }

    /// The table of `len` samples whose unit (and temperature reading) at sample `i`,
    /// time `t_s`, `unit_at` gives.
    fn simulate(
        len: usize,
        rate_hz: f64,
        seed: u64,
        mut unit_at: impl FnMut(usize, f64) -> (ImuTruth, Option<f32>),
    ) -> Self {
        let trajectory = ProjectileTrajectory::default();
        let dt = 1.0 / if rate_hz > 0.0 { rate_hz } else { 10_000.0 };
        let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
        let mut table = Self {
            gyro: std::array::from_fn(|_| Vec::with_capacity(len)),
            accel: std::array::from_fn(|_| Vec::with_capacity(len)),
            time_ns: Vec::new(),
            temp_c: Vec::new(),
            units: RawUnits::Sensor,
        };
        for i in 0..len {
            let t_s = i as f64 * dt;
            let (truth, temp_c) = unit_at(i, t_s);
            let (rate, force) = trajectory.at(t_s);
            let g = truth.gyro.measure(&rate, &mut rng);
            let a = truth.accel.measure(&force, &mut rng);
            for k in 0..3 {
                table.gyro[k].push(g[k] as f32);
                table.accel[k].push(a[k] as f32);
            }
            table.temp_c.extend(temp_c);
        }
        table
    }

    /// The raw columns of a turntable record, in file order, read as the contract
    /// says (non-finite values are refused).
    pub fn from_record(path: &Path) -> Result<Self, SourceError> {
        Self::from_file(path, ReadOptions::default())
    }

    /// The raw columns of a record file, NaN and ±inf kept (fault injection).
    pub fn from_record_lenient(path: &Path) -> Result<Self, SourceError> {
        Self::from_file(path, LENIENT)
    }

    /// The raw columns of a record's text, NaN and ±inf kept (fault injection).
    pub fn parse_record(text: &str) -> Result<Self, SourceError> {
        Self::read(text.as_bytes(), LENIENT, "<text>")
    }

    fn from_file(path: &Path, options: ReadOptions) -> Result<Self, SourceError> {
        let (reader, origin) = open(path)?;
        Self::read(reader, options, &origin)
    }

    /// The reader refuses a record without samples, so the table is never empty.
    fn read(reader: impl BufRead, options: ReadOptions, origin: &str) -> Result<Self, SourceError> {
        let mut reader = RecordReader::with_options(reader, options);
        let mut table = Self::empty();
        let refused = |source| SourceError::Record {
            origin: origin.into(),
            source,
        };
        while let Some(row) = reader.next_row().map_err(refused)? {
            for k in 0..3 {
                table.gyro[k].push(row.gyro_raw[k] as f32);
                table.accel[k].push(row.accel_raw[k] as f32);
            }
        }
        Ok(table)
    }

    fn empty() -> Self {
        Self {
            gyro: Default::default(),
            accel: Default::default(),
            time_ns: Vec::new(),
            temp_c: Vec::new(),
            units: RawUnits::Sensor,
        }
    }

    /// The samples of a raw log (or EuRoC IMU CSV) with their times, and what the log
    /// held; `lenient` keeps NaN and ±inf (fault injection).
    pub fn from_raw_log(path: &Path, lenient: bool) -> Result<(Self, LogReport), SourceError> {
        let (reader, origin) = open(path)?;
        let options = if lenient {
            LENIENT
        } else {
            ReadOptions::default()
        };
        Self::read_log(reader, options, &origin)
    }

    /// The samples of a raw log's text with their times (read as the contract says).
    pub fn parse_raw_log(text: &str) -> Result<(Self, LogReport), SourceError> {
        Self::read_log(text.as_bytes(), ReadOptions::default(), "<text>")
    }

    fn read_log(
        reader: impl BufRead,
        options: ReadOptions,
        origin: &str,
    ) -> Result<(Self, LogReport), SourceError> {
        let mut reader = RawLogReader::with_options(reader, options);
        let mut table = Self::empty();
        let refused = |source| SourceError::RawLog {
            origin: origin.into(),
            source,
        };
        while let Some(s) = reader.next_sample().map_err(refused)? {
            table.time_ns.push(s.t_ns);
            // The header decides whether every sample has a temperature or none has.
            if let Some(t) = s.temp_c {
                table.temp_c.push(t as f32);
            }
            for k in 0..3 {
                table.gyro[k].push(s.gyro_raw[k] as f32);
                table.accel[k].push(s.accel_raw[k] as f32);
            }
        }
        // The EuRoC header names its units: rad/s and m/s².
        if reader.kind() == Some(FileKind::Euroc) {
            table.units = RawUnits::Si;
        }
        Ok((table, reader.report()))
    }
}

impl SampleTable {
    /// The IMU messages of an MCAP file (the only `sensor_msgs/msg/Imu` channel, or
    /// the one on `topic`) with their stamps, and what the file held; `lenient` keeps
    /// NaN and ±inf (fault injection). rad/s and m/s² are the raw outputs, in
    /// [`RawUnits::Si`].
    pub fn from_mcap(
        path: &Path,
        topic: Option<&str>,
        lenient: bool,
    ) -> Result<(Self, LogReport), SourceError> {
        let log = mcap_replay::read_imu_file(path, topic, lenient).map_err(|source| {
            SourceError::Mcap {
                origin: path.display().to_string(),
                source,
            }
        })?;
        let table = Self {
            gyro: log
                .gyro_rad_s
                .map(|v| v.iter().map(|&x| x as f32).collect()),
            accel: log
                .accel_m_s2
                .map(|v| v.iter().map(|&x| x as f32).collect()),
            time_ns: log.time_ns,
            temp_c: Vec::new(),
            units: RawUnits::Si,
        };
        Ok((table, log.report))
    }
}

/// A file with a large read buffer, and its name for errors.
fn open(path: &Path) -> Result<(impl BufRead, String), SourceError> {
    let origin = path.display().to_string();
    match std::fs::File::open(path) {
        Ok(file) => Ok((std::io::BufReader::with_capacity(1 << 18, file), origin)),
        Err(source) => Err(SourceError::Io {
            path: origin,
            source,
        }),
    }
}

/// Replay keeps non-finite values: the compensator flags them.
const LENIENT: ReadOptions = ReadOptions {
    allow_non_finite: true,
};

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn simulated_tables_repeat_with_the_seed() {
        let a = SampleTable::simulated(500, 10_000.0, 7);
        let b = SampleTable::simulated(500, 10_000.0, 7);
        let c = SampleTable::simulated(500, 10_000.0, 8);
        assert_eq!(a, b);
        assert_ne!(a, c);
        assert_eq!(a.len(), 500);
        assert!(a.temp_c.is_empty());
    }

    #[test]
    fn a_thermal_table_carries_the_ramp_and_the_unit_at_each_temperature() {
        let ramp = TemperatureRamp {
            start_c: 20.0,
            peak_c: 60.0,
            noise_sigma_c: 0.0,
            quantum_c: 0.0,
        };
        let base = ImuTruth::default_unit().without_imperfections();
        // A unit whose gyro bias is the temperature: the raw output shows the ramp.
        let table = SampleTable::simulated_thermal(1000, 10_000.0, 3, &ramp, |t| {
            let mut u = base;
            u.gyro.model.c = nalgebra::Vector3::repeat(t);
            u
        });
        assert_eq!(table.temp_c.len(), 1000);
        assert_eq!(table.temp_c[0], 20.0);
        assert!((table.temp_c[500] - 60.0).abs() < 1e-3);
        let constant = SampleTable::simulate(1000, 10_000.0, 3, |_, _| (base, None));
        for i in [0, 250, 500, 999] {
            let d = table.gyro[0][i] - constant.gyro[0][i];
            let expected = table.temp_c[i] - base.gyro.model.c[0] as f32;
            assert!((d - expected).abs() < 1e-3, "sample {i}: {d}");
        }
    }

    #[test]
    fn record_rows_become_samples_and_bad_rows_name_their_line() {
        let text = format!(
            "# comment\n{RECORD_HEADER}\np1,static,0,0,0,0,0,1,0.5,-0.4,0.6,0.02,-0.01,1.01\n\
             # another\np1,static,0,0,0,0,0,1,0.6,-0.5,0.7,0.03,-0.02,1.02\n"
        );
        let t = SampleTable::parse_record(&text).unwrap();
        assert_eq!(t.len(), 2);
        assert_eq!(t.gyro[2], vec![0.6, 0.7]);
        assert_eq!(t.accel[2], vec![1.01, 1.02]);
        let bad = format!("{RECORD_HEADER}\np1,static,0,0,0,0,0,1,0.5,x,0.6,0.02,-0.01,1.01\n");
        match SampleTable::parse_record(&bad) {
            Err(SourceError::Record { source, .. }) => {
                assert_eq!((source.line(), source.column()), (2, Some(10)))
            }
            other => panic!("{other:?}"),
        }
        assert!(t.time_ns.is_empty());
        assert!(matches!(
            SampleTable::parse_record("a,b\n"),
            Err(SourceError::Record {
                source: RecordError::Text(crate::csv_fields::TextError::Header { line: 1, .. }),
                ..
            })
        ));
    }

    #[test]
    fn raw_log_rows_become_samples_with_their_times() {
        let text = "t_ns,gx,gy,gz,ax,ay,az\n100,0.5,-0.4,0.6,0.02,-0.01,1.01\n\
                    # c\n200,0.6,-0.5,0.7,0.03,-0.02,1.02\n";
        let (t, report) = SampleTable::parse_raw_log(text).unwrap();
        assert_eq!(t.units, RawUnits::Sensor);
        assert_eq!(t.time_ns, vec![100, 200]);
        assert_eq!(t.gyro[0], vec![0.5, 0.6]);
        assert_eq!(report.samples, 2);
        let bad = "t_ns,gx,gy,gz,ax,ay,az\n100,0,0,0,0,0,0\n100,0,0,0,0,0,0\n";
        match SampleTable::parse_raw_log(bad) {
            Err(SourceError::RawLog { source, .. }) => assert_eq!(source.line(), 3),
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn an_euroc_csv_is_si_and_a_coefficient_file_says_its_input_units() {
        let text = "#timestamp [ns],w_RS_S_x [rad s^-1],w_RS_S_y [rad s^-1],w_RS_S_z [rad s^-1],\
                    a_RS_S_x [m s^-2],a_RS_S_y [m s^-2],a_RS_S_z [m s^-2]\n100,0,0,0,0,0,9.8\n";
        let (t, _) = SampleTable::parse_raw_log(text).unwrap();
        assert_eq!(t.units, RawUnits::Si);
        assert_eq!(RawUnits::of_flags(t.units.flag()), RawUnits::Si);
        assert_eq!(RawUnits::of_flags(0), RawUnits::Sensor);
        let c = crate::pipeline::coeffs_source::CoeffsSource::SimulatedDefault
            .load()
            .unwrap();
        assert_eq!(RawUnits::of_coefficients(&c), Ok(RawUnits::Sensor));
        let with = |v: &str| {
            let mut c = c.clone();
            let table: toml::Table = toml::from_str(&format!("units = {v}")).unwrap();
            c.extra.insert("input".into(), toml::Value::Table(table));
            RawUnits::of_coefficients(&c)
        };
        assert_eq!(with("\"si\""), Ok(RawUnits::Si));
        assert_eq!(with("\"sensor\""), Ok(RawUnits::Sensor));
        let e = with("\"SI\"").unwrap_err();
        assert_eq!(e.found.as_deref(), Some("\"SI\""));
        let text = e.to_string();
        assert!(
            text.contains("[input] units") && text.contains("\"SI\""),
            "{text}"
        );
        assert_eq!(
            with("1"),
            Err(InputUnitsError {
                found: Some("1".into())
            })
        );
    }
}
