//! Simulate what the calibration takes (`mimu simulate`): a turntable record of a
//! procedure (optionally over temperature), one continuous raw log of it, a hand-held
//! session, a free hand-held recording in counts, a static warm-up log, a static log
//! of known noise. The mode is one [`SimulateMode`]; what every mode shares (the unit,
//! the seed, the rate, Earth rate) is in [`SimulateConfig`].

use super::error::{Result, StepContext, WorkflowError};
use crate::atomic_file::write_atomic;
use crate::procedure::Procedure;
use crate::simulate::chamber::{write_thermal_record_file, Chamber};
use crate::simulate::truth::ImuTruth;
use crate::simulate::truth_file;
use crate::simulate::turntable::{write_record_file, TurntableConfig};
use crate::simulate::warm_up::WarmUp;
use crate::simulate::{TemperatureSensor, ThermalTruth};
use crate::verify::verification_procedure;
use std::io::Write;
use std::path::{Path, PathBuf};

/// Which procedure a turntable record or a continuous log runs.
#[derive(Clone, Debug)]
pub struct Schedule {
    /// A procedure file (TOML); `None`: the paper's calibration schedule, or the
    /// verification schedule if `verification`.
    pub procedure: Option<PathBuf>,
    /// The verification schedule (rate sweeps, positions) instead of the paper's.
    pub verification: bool,
    /// Raw samples per test point [`None`: the procedure's].
    pub samples_per_point: Option<usize>,
    /// Repeats of the whole procedure [`None`: the procedure's].
    pub repeats: Option<usize>,
}

/// The table's motion of a continuous log between its points.
#[derive(Clone, Debug)]
pub struct LogMotion {
    /// Sample rate of the log, Hz.
    pub rate_hz: f64,
    /// The set-up's heading about the vertical, degrees.
    pub heading_deg: f64,
    /// Plateau of a point at rest (and shortest of a rate point), s.
    pub hold_s: f64,
    /// 1σ offset of the table's true rate from the commanded one, °/s.
    pub table_rate_error_deg_s: f64,
}

/// The free hand-held recording's choices.
#[derive(Clone, Debug)]
pub struct FreeHandheldChoice {
    /// Holds after the still start.
    pub holds: usize,
    /// Hold a random face up, tilted by up to this many degrees, instead of
    /// arbitrary orientations.
    pub max_tilt_deg: Option<f64>,
    /// The die warms over the recording and both biases drift with it.
    pub temperature_drift: bool,
}

/// What to simulate, and where to write it.
#[derive(Clone, Debug)]
pub enum SimulateMode {
    /// A turntable record (docs/formats.md §1) of a procedure; over temperature (each
    /// chamber plateau in turn, with `t_ns` and `temp_c`) when `chamber` is given.
    Record {
        /// The record.
        output: PathBuf,
        /// The procedure run.
        schedule: Schedule,
        /// The thermal chamber of a thermal record; `None`: one temperature.
        chamber: Option<Chamber>,
        /// Also write the procedure used (TOML).
        write_procedure: Option<PathBuf>,
    },
    /// The procedure as one continuous raw log (§6), with its segments file if asked
    /// (the truth and procedure files are not written in this mode).
    Log {
        /// The log.
        log: PathBuf,
        /// Also its segments file.
        segments_out: Option<PathBuf>,
        /// The procedure run.
        schedule: Schedule,
        /// The table's motion.
        motion: LogMotion,
    },
    /// A hand-held session: six holds and one 360° turn per body axis (the truth file
    /// is not written in this mode).
    Handheld {
        /// The record.
        output: PathBuf,
        /// Repeats of the session.
        repeats: usize,
    },
    /// A free hand-held recording as a raw log in 16-bit offset-binary counts.
    FreeHandheld {
        /// The log.
        output: PathBuf,
        /// Its holds, orientations and temperature.
        choice: FreeHandheldChoice,
    },
    /// A static warm-up log of the thermal unit (its rate and latitude are the
    /// warm-up's own).
    WarmUp {
        /// The log.
        output: PathBuf,
        /// The temperature ramp, rate and position.
        warm: WarmUp,
    },
    /// A static raw log with known noise.
    StaticNoise {
        /// The log.
        output: PathBuf,
        /// Length of the log, s.
        duration_s: f64,
        /// Take the noise densities and random walks of a Kalibr imu.yaml.
        noise_from: Option<PathBuf>,
    },
}

/// What every mode shares.
#[derive(Clone, Debug)]
pub struct SimulateConfig {
    /// What to simulate.
    pub mode: SimulateMode,
    /// The unit's truth file (TOML) [`None`: the default unit, or the default thermal
    /// unit of `truth_degree` for a thermal record or a warm-up].
    pub truth: Option<PathBuf>,
    /// Degree (1 to 3) of the default thermal unit's temperature terms.
    pub truth_degree: u8,
    /// Also write the truth used (TOML).
    pub write_truth: Option<PathBuf>,
    /// Seed of the noise; the same seed gives the same file.
    pub seed: u64,
    /// Sample rate, Hz (the turntable record's, hand-held and static logs').
    pub rate_hz: f64,
    /// Latitude for Earth rate in the raw outputs, degrees north; `None`: none.
    pub latitude_deg: Option<f64>,
    /// Noise-free: no noise, quantization, saturation or Earth rate.
    pub exact: bool,
}

/// What a simulation wrote.
#[derive(Clone, Debug, PartialEq)]
pub struct Simulated {
    /// The record or log.
    pub output: PathBuf,
    /// Its rows (records) or samples (logs); `None` for a hand-held session.
    pub count: Option<usize>,
    /// Every file written, the output first.
    pub written: Vec<PathBuf>,
}

/// Simulate `config`; the files written are said on `out`.
pub fn run(config: &SimulateConfig, out: &mut dyn Write) -> Result<Simulated> {
    match &config.mode {
        SimulateMode::Record {
            output,
            schedule,
            chamber,
            write_procedure,
        } => {
            let files = RecordFiles {
                output,
                write_procedure: write_procedure.as_deref(),
            };
            record(config, schedule, chamber.as_ref(), &files, out)
        }
        SimulateMode::Log {
            log,
            segments_out,
            schedule,
            motion,
        } => continuous_log(config, schedule, motion, log, segments_out.as_deref(), out),
        SimulateMode::Handheld { output, repeats } => handheld(config, output, *repeats, out),
        SimulateMode::FreeHandheld { output, choice } => {
            super::simulate_other::free_handheld(config, output, choice, out)
        }
        SimulateMode::WarmUp { output, warm } => {
            super::simulate_other::warm_up(config, output, warm, out)
        }
        SimulateMode::StaticNoise {
            output,
            duration_s,
            noise_from,
        } => super::simulate_other::static_noise(
            config,
            output,
            *duration_s,
            noise_from.as_deref(),
            out,
        ),
    }
}

/// The truth of a file, or the default unit.
pub(super) fn load_truth(path: Option<&Path>) -> Result<ImuTruth> {
    match path {
        Some(p) => truth_file::load(p).input(p.display()),
        None => Ok(ImuTruth::default_unit()),
    }
}

/// The thermal truth of a file, or the default thermal unit of `degree` (1 to 3).
pub(super) fn load_thermal_truth(path: Option<&Path>, degree: u8) -> Result<ThermalTruth> {
    match path {
        Some(p) => truth_file::load_thermal(p).input(p.display()),
        None => {
            ThermalTruth::with_degree(degree.into()).ok_or(WorkflowError::TruthDegree { degree })
        }
    }
}

/// The procedure of `schedule`, its counts replaced as asked, validated.
fn load_procedure(schedule: &Schedule) -> Result<Procedure> {
    let mut procedure = match (&schedule.procedure, schedule.verification) {
        (Some(p), _) => Procedure::load(p).step()?,
        (None, true) => verification_procedure(500),
        (None, false) => Procedure::paper(),
    };
    if let Some(n) = schedule.samples_per_point {
        procedure.samples_per_point = n;
    }
    if let Some(r) = schedule.repeats {
        procedure.repeats = r;
    }
    procedure.validate().step()?;
    Ok(procedure)
}

/// The unit and the table of a record or a continuous log: the thermal unit for a
/// thermal record, without imperfections (and Earth rate) when exact.
fn unit_and_table(
    config: &SimulateConfig,
    thermal: bool,
) -> Result<(ThermalTruth, TurntableConfig)> {
    let mut truth = if thermal {
        load_thermal_truth(config.truth.as_deref(), config.truth_degree)?
    } else {
        ThermalTruth {
            base: load_truth(config.truth.as_deref())?,
            gyro: None,
            accel: None,
            sensor: TemperatureSensor::exact(),
        }
    };
    let mut table = TurntableConfig {
        latitude_deg: config.latitude_deg,
        sample_rate_hz: config.rate_hz,
    };
    if config.exact {
        truth = truth.without_imperfections();
        table.latitude_deg = None;
    }
    Ok((truth, table))
}

/// Where a record goes, with the procedure file written beside it if asked.
struct RecordFiles<'a> {
    output: &'a Path,
    write_procedure: Option<&'a Path>,
}

/// A turntable record, over temperature when `chamber` is given.
fn record(
    config: &SimulateConfig,
    schedule: &Schedule,
    chamber: Option<&Chamber>,
    files: &RecordFiles<'_>,
    out: &mut dyn Write,
) -> Result<Simulated> {
    let procedure = load_procedure(schedule)?;
    debug_simulating(&procedure, config.rate_hz, chamber.is_some());
    let (truth, table) = unit_and_table(config, chamber.is_some())?;
    if let Some(c) = chamber {
        c.validate().step()?;
    }
    let output = files.output;
    let mut comments = record_comments(config, &procedure, &table, chamber.is_some());
    let rows = match chamber {
        Some(c) => {
            comments.extend(chamber_comments(c, &truth));
            let seed = config.seed;
            write_thermal_record_file(output, &truth, &procedure, c, &table, seed, &comments)
                .writing(output)?;
            procedure.rows() * c.plateaus_c.len()
        }
        None => {
            write_record_file(
                output,
                &truth.base,
                &procedure,
                &table,
                config.seed,
                &comments,
            )
            .writing(output)?;
            procedure.rows()
        }
    };
    let mut written = vec![output.to_path_buf()];
    if let Some(p) = &config.write_truth {
        let text = match chamber {
            Some(_) => truth_file::thermal_to_toml(&truth),
            None => truth_file::to_toml(&truth.base),
        };
        write_atomic(p, text.as_bytes()).writing(p)?;
        written.push(p.clone());
    }
    if let Some(p) = files.write_procedure {
        write_atomic(p, procedure.to_toml().as_bytes()).writing(p)?;
        written.push(p.to_path_buf());
    }
    writeln!(out, "wrote {} ({rows} rows)", output.display())?;
    Ok(Simulated {
        output: output.to_path_buf(),
        count: Some(rows),
        written,
    })
}

/// The debug line of a record or a log about to be simulated.
fn debug_simulating(procedure: &Procedure, rate_hz: f64, thermal: bool) {
    tracing::debug!(
        points = procedure.points.len(),
        samples_per_point = procedure.samples_per_point,
        repeats = procedure.repeats,
        rate_hz,
        thermal,
        "simulating"
    );
}

/// The record's header comments: the unit, seed and counts; Earth rate.
fn record_comments(
    config: &SimulateConfig,
    procedure: &Procedure,
    table: &TurntableConfig,
    thermal: bool,
) -> Vec<String> {
    vec![
        format!(
            "mimu {} simulated turntable record: {}{}, seed {}, {} points x {} samples x {} repeats",
            env!("CARGO_PKG_VERSION"),
            match &config.truth {
                Some(p) => format!("unit of {}", p.display()),
                None if thermal => format!("default thermal unit of degree {}", config.truth_degree),
                None => "default unit".into(),
            },
            if config.exact { " (exact: no noise, quantization, saturation)" } else { "" },
            config.seed,
            procedure.points.len(),
            procedure.samples_per_point,
            procedure.repeats
        ),
        match table.latitude_deg {
            Some(l) => format!("Earth rate at latitude {l} deg included in the raw outputs, not in ref_w"),
            None => "no Earth rate".to_string(),
        },
    ]
}

/// The thermal record's header comments: the chamber and the temperature sensor.
fn chamber_comments(chamber: &Chamber, truth: &ThermalTruth) -> [String; 2] {
    let s = truth.sensor;
    [
        format!(
            "thermal chamber: plateaus {:?} degC, soak {} s each, die time constant {} s, from {} degC; labels p<k><T>C/<point>@<repeat>",
            chamber.plateaus_c, chamber.soak_s, chamber.die_time_constant_s, chamber.start_c
        ),
        format!(
            "temp_c: sensor with {} degC noise, {} s lag, {} degC quantum",
            s.noise_sigma_c, s.lag_s, s.quantum_c
        ),
    ]
}

/// The procedure as one continuous raw log (and its segments file).
fn continuous_log(
    config: &SimulateConfig,
    schedule: &Schedule,
    motion: &LogMotion,
    log: &Path,
    segments_out: Option<&Path>,
    out: &mut dyn Write,
) -> Result<Simulated> {
    use crate::simulate::continuous::{write_log_files, ContinuousConfig, ContinuousLog};
    let procedure = load_procedure(schedule)?;
    debug_simulating(&procedure, config.rate_hz, false);
    let (truth, table) = unit_and_table(config, false)?;
    let (latitude_deg, seed) = (table.latitude_deg, config.seed);
    let continuous = ContinuousConfig {
        sample_rate_hz: motion.rate_hz,
        latitude_deg,
        heading_deg: motion.heading_deg,
        hold_s: motion.hold_s,
        table_rate_error_deg_s: motion.table_rate_error_deg_s,
        ..ContinuousConfig::default()
    };
    let plan = ContinuousLog::plan(&procedure, &continuous, seed).step()?;
    let comments = vec![
        format!(
            "mimu {} simulated continuous log: {} points x {} repeats, seed {seed}, {} Hz, heading {} deg",
            env!("CARGO_PKG_VERSION"),
            procedure.points.len(),
            procedure.repeats,
            continuous.sample_rate_hz,
            continuous.heading_deg
        ),
        match latitude_deg {
            Some(l) => format!("Earth rate at latitude {l} deg in the gyro outputs"),
            None => "no Earth rate".into(),
        },
    ];
    write_log_files(&plan, &truth.base, seed, log, segments_out, &comments).writing(log)?;
    writeln!(out, "wrote {} ({} samples)", log.display(), plan.samples())?;
    let mut written = vec![log.to_path_buf()];
    if let Some(s) = segments_out {
        writeln!(
            out,
            "wrote {} ({} segments)",
            s.display(),
            plan.segments().len()
        )?;
        written.push(s.to_path_buf());
    }
    Ok(Simulated {
        output: log.to_path_buf(),
        count: Some(plan.samples() as usize),
        written,
    })
}

/// A hand-held session (holds and known-angle turns).
fn handheld(
    config: &SimulateConfig,
    output: &Path,
    repeats: usize,
    out: &mut dyn Write,
) -> Result<Simulated> {
    use crate::simulate::handheld::{self, HandheldConfig};
    let mut truth = load_truth(config.truth.as_deref())?;
    let mut session = HandheldConfig {
        sample_rate_hz: config.rate_hz,
        latitude_deg: config.latitude_deg,
        repeats,
        ..HandheldConfig::default()
    };
    if config.exact {
        truth = truth.without_imperfections();
        session.latitude_deg = None;
    }
    let comments = vec![format!(
        "mimu {} simulated hand-held session: six holds ({} s) and one {} deg turn per axis ({} s), {} Hz, seed {}, {}",
        env!("CARGO_PKG_VERSION"),
        session.hold_s,
        session.rotation_deg,
        session.rotation_s,
        session.sample_rate_hz,
        config.seed,
        match session.latitude_deg {
            Some(l) => format!("Earth rate at latitude {l} deg in the raw outputs"),
            None => "no Earth rate".into(),
        }
    )];
    handheld::write_record_file(output, &truth, &session, config.seed, &comments)
        .writing(output)?;
    writeln!(out, "wrote {} (hand-held session)", output.display())?;
    Ok(Simulated {
        output: output.to_path_buf(),
        count: None,
        written: vec![output.to_path_buf()],
    })
}
