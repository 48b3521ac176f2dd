//! The calibration half of the command line: `simulate`, `calibrate`, `verify`.
//! Each parses its arguments and calls the library.

use crate::progress::Progress;
use crate::{outputs, values};
use anyhow::{Context, Result};
use clap::{Args, Subcommand};
use mimu::coeffs::Coefficients;
use mimu::estimate::gyro::DEFAULT_PAIR_TOLERANCE;
use mimu::estimate::thermal::DEFAULT_PLATEAU_TOLERANCE_C;
use mimu::estimate::GSensitivityMode;
use mimu::estimate::{calibrate_any, Accumulator, EstimateOptions, PointMean, ThermalOptions};
use mimu::procedure::Procedure;
use mimu::record::RecordReader;
use mimu::sensor::FullScale;
use mimu::simulate::chamber::{write_thermal_record_file, Chamber};
use mimu::simulate::handheld::{self, HandheldConfig};
use mimu::simulate::truth::ImuTruth;
use mimu::simulate::truth_file;
use mimu::simulate::turntable::{write_record_file, TurntableConfig, DEFAULT_LATITUDE_DEG};
use mimu::simulate::warm_up::{write_warm_up_file, WarmUp};
use mimu::simulate::{TemperatureSensor, ThermalTruth};
use mimu::verify::calibrate_simulated;
use mimu::verify::thermal::{verify_over_temperature, ThermalVerifyConfig};
use mimu::verify::{
    verification_procedure, verify_record_with, verify_simulated_with, NominalScale,
};
use nalgebra::Vector3;
use std::fs::File;
use std::io::BufReader;
use std::path::PathBuf;

/// Calibration subcommands.
#[derive(Subcommand)]
pub enum CalibCommand {
    /// Write a simulated turntable record (docs/formats.md §1) of the default unit or of
    /// a truth file.
    #[command(after_help = SIMULATE_EXAMPLES)]
    Simulate(Box<SimulateArgs>),
    /// Estimate both models from a turntable record and write the coefficient TOML.
    #[command(after_help = CALIBRATE_EXAMPLES)]
    Calibrate(Box<CalibrateArgs>),
    /// The paper's Table 3 and Figures 4–6: errors before/after both compensations.
    /// With no arguments: simulate the default unit, calibrate it, verify, print.
    #[command(after_help = VERIFY_EXAMPLES)]
    Verify(Box<VerifyArgs>),
}

const SIMULATE_EXAMPLES: &str = "\
Examples:
  mimu simulate -o cal.csv                               # the paper's procedure, default unit
  mimu simulate -o quick.csv --samples-per-point 50 --repeats 1 --seed 7
  mimu simulate -o ver.csv --verification                # the verification schedule
  mimu simulate -o cal.csv --write-truth truth.toml --write-procedure proc.toml
  mimu simulate -o mine.csv --truth truth.toml --procedure proc.toml --rate-hz 200
  mimu simulate -o thermal.csv --thermal --plateaus-c -20,5,30,55 --write-truth thermal.toml
  mimu simulate -o thermal3.csv --thermal --truth-degree 3 --soak-s 1800
  mimu simulate -o warm.csv --warm-up --warm-from-c -10 --warm-to-c 60 --warm-duration-s 600
  mimu simulate -o static.csv --static-noise --duration-s 7200 --rate-hz 200 --no-earth-rate
  mimu simulate -o static.csv --static-noise --noise-from imu.yaml   # Kalibr's noise figures
  mimu simulate --log log.csv --segments-out segs.csv      # one continuous 1 kHz log, table motion
  mimu simulate --log log.csv --repeats 1 --log-rate-hz 200 --heading-deg 75
  mimu simulate --handheld -o hand.csv --rate-hz 200      # six holds + one 360° turn per axis
  mimu simulate --free-handheld -o free.csv --write-truth free.toml   # 36 holds anywhere, counts
  mimu simulate -o g.csv --truth g_unit.toml   # a unit with [gyro] g_sensitivity (raw per g)";

const CALIBRATE_EXAMPLES: &str = "\
Examples:
  mimu calibrate cal.csv -o coeffs.toml
  mimu calibrate cal.csv -o coeffs.toml --latitude 45.5   # remove the vertical Earth rate
  mimu calibrate cal.csv -o coeffs.toml --gyro-full-scale 300,300,3600 --accel-full-scale 50
  mimu calibrate counts.csv -o coeffs.toml --gyro-full-scale 5658,5658,67896 --accel-full-scale 235520
  mimu calibrate thermal.csv -o coeffs.toml                      # temp_c, 2+ plateaus: format /2
  mimu calibrate thermal.csv -o coeffs.toml --thermal-degree 2 --plateau-tolerance-c 1.5
  mimu calibrate --warm-up warm.csv --base coeffs.toml -o warm.toml  # bias-only terms, static warm-up log
  mimu calibrate cal.csv -o coeffs.toml --report-page cal.html    # also the report as one HTML page
  mimu calibrate cal.csv -o coeffs.toml --report-page cal.md --verification-record ver.csv
  mimu calibrate --log log.csv -o coeffs.toml --points-out pts.csv     # find the paper's points in a raw log
  mimu calibrate --log log.csv --procedure proc.toml --repeats 2 -o coeffs.toml
  mimu calibrate --log log.csv --segments segs.csv -o coeffs.toml      # placed points, measured rates
  mimu calibrate --log counts.csv --gyro-raw-per-deg-s 16.4 --accel-raw-per-g 4096 -o coeffs.toml
  mimu calibrate --log free.csv --free --raw-range 0:65535 --gyro-raw-per-deg-s 81.92 --accel-raw-per-g 8192 -o coeffs.toml
  mimu calibrate hand.csv -o coeffs.toml     # hand-held: holds + rotation points (t_ns, ref_rot_*)
  mimu calibrate cal.csv -o coeffs.toml --no-g-sensitivity        # the paper's model, no G
  mimu calibrate cal.csv -o coeffs.toml --g-sensitivity always    # write G even if not significant
  mimu calibrate enc.csv -o coeffs.toml --pair-tolerance 1e-2     # encoder rates: pair within 1 %

Gyro g-sensitivity G (deg/s per g, omega = K N + G f + b) is estimated from the rest
points (static and position) when their forces span 3 dimensions, tested against G = 0
(Wald chi2, p < 0.001) and written only when significant (--g-sensitivity always:
always; --no-g-sensitivity: never). Thermal calibrations are estimated without G.

A record with a temp_c column whose points form two or more temperature plateaus
(neighbouring point temperatures within --plateau-tolerance-c) is calibrated over
temperature: each plateau alone, then K(T), b(T), S(T), c(T) as polynomials in
T - t_ref (t_ref = the plateau nearest 25 °C), written as mimu-coefficients/2.
Without temp_c, or with one plateau, the output is the ordinary /1 file.
With --log, steady intervals of a continuous raw log are matched in order to the
procedure's points (rate points averaged over whole table turns); a missing, extra or
unfitting plateau is refused with its log time and the point (docs/calibration.md).

The full scales are in raw units (where the output clamps); the defaults are the
simulated default unit's (nominal +15 %). Raw outputs in counts need them in counts:
the range times the LSB per unit (345 deg/s x 16.4 LSB per deg/s = 5658).

With --warm-up, a static warm-up log (the unit still while it warms, ArduPilot style)
gives the bias against temperature only: the --base coefficients with bias terms of
--thermal-degree (default 2), zero k and s terms, written as /2.
--report-page writes the report as a page to keep with the unit: .html (plots inline
as SVG, opens alone) or .md (plots as SVG files beside it); over temperature it shows
the reference plateau's calibration.";

const VERIFY_EXAMPLES: &str = "\
Examples:
  mimu verify                                            # simulate, calibrate, verify, print
  mimu verify --coeffs coeffs.toml --out-dir out/verify  # the simulated unit against a file
  mimu verify --coeffs coeffs.toml --record ver.csv      # a recorded verification run
  mimu verify --no-files --samples-per-point 100 --seed 3
  mimu verify --coeffs c.toml --record ver.csv --gyro-nominal-scale 16.4 --accel-nominal-scale 4096 \
      --gyro-full-scale 5658,5658,67896 --accel-full-scale 235520   # raw outputs in counts
  mimu verify --thermal                                  # over temperature, default thermal unit
  mimu verify --thermal --plateaus-c=-20,0,25,50 --truth-degree 3 --no-files
  mimu verify --thermal --truth thermal.toml --thermal-degree 2

--thermal: simulate a thermal record (the paper's procedure at each chamber plateau),
calibrate it over temperature (/2) and at the plateau nearest 25 °C only (/1), then
run the verification schedule at each plateau and halfway between them and print the
largest |error| of both. Files: thermal_table.csv, thermal_coeffs.toml,
single_coeffs.toml, thermal_gyro.png and thermal_accel.png (residual vs temperature).

Before compensation is the raw output divided by the nominal scale, minus the
reference: --gyro-nominal-scale and --accel-nominal-scale (raw units per deg/s and per
g) if given; else 1 for the simulated default unit (its raw outputs are in deg/s and g);
else the diagonal of the traditional s of the coefficients verified.";

/// `mimu simulate`.
#[derive(Args)]
pub struct SimulateArgs {
    /// Output record (CSV); replaced only if the whole simulation succeeds.
    #[arg(short, long, value_name = "RECORD", value_parser = outputs::output_file,
          required_unless_present = "log")]
    output: Option<PathBuf>,
    #[command(flatten)]
    sim_log: crate::log_calib_cmd::SimLogArgs,
    /// Raw samples per test point (≥ 1) [default: the procedure's, 500 for the paper's].
    #[arg(long, value_name = "N", value_parser = values::count_at_least_1,
          allow_negative_numbers = true)]
    samples_per_point: Option<usize>,
    /// Repeats of the whole procedure (≥ 1) [default: the procedure's, 5 for the paper's].
    #[arg(long, value_name = "N", value_parser = values::count_at_least_1,
          allow_negative_numbers = true)]
    repeats: Option<usize>,
    /// Seed of the noise; the same seed gives the same file.
    #[arg(long, default_value_t = 1, value_parser = values::seed, allow_negative_numbers = true)]
    seed: u64,
    /// Noise-free: no noise, quantization, saturation or Earth rate.
    #[arg(long)]
    exact: bool,
    /// Procedure file (TOML) instead of the paper's schedule.
    #[arg(long, value_name = "TOML")]
    procedure: Option<PathBuf>,
    /// Write the verification schedule (rate sweeps, positions) instead.
    #[arg(long, conflicts_with = "procedure")]
    verification: bool,
    /// Latitude of the turntable, degrees north, -90 ..= 90 (Earth rate).
    #[arg(long, value_name = "DEG", default_value_t = DEFAULT_LATITUDE_DEG,
          value_parser = values::latitude_deg, allow_negative_numbers = true)]
    latitude: f64,
    /// Leave Earth rate out.
    #[arg(long)]
    no_earth_rate: bool,
    /// A hand-held session instead (docs/calibration.md): six holds with a known axis
    /// up and one 360° turn per body axis at a varying rate, with t_ns and ref_rot_*
    /// (--rate-hz, --repeats, --truth, --latitude apply).
    #[arg(long, conflicts_with_all = ["thermal", "verification", "procedure", "warm_up"])]
    handheld: bool,
    /// A free hand-held recording instead (docs/calibration.md, "A free recording"): a
    /// 50 s still start, then --holds holds at arbitrary orientations joined by hand
    /// turns of unknown angle, as a raw log (§6) in 16-bit offset-binary counts
    /// (81.92 counts per °/s, 8192 per g, 0..65535); --write-truth writes the unit in
    /// counts (--rate-hz, --truth, --latitude, --no-earth-rate, --exact apply).
    #[arg(long, conflicts_with_all = ["thermal", "verification", "procedure", "warm_up", "handheld"])]
    free_handheld: bool,
    /// With --free-handheld: holds after the still start.
    #[arg(long, value_name = "N", default_value_t = 36, requires = "free_handheld",
          value_parser = values::count_at_least_1)]
    holds: usize,
    /// With --free-handheld: hold a random face up, tilted by up to this many degrees,
    /// instead of arbitrary orientations.
    #[arg(long, value_name = "DEG", requires = "free_handheld", value_parser = values::non_negative_f64)]
    max_tilt_deg: Option<f64>,
    /// With --free-handheld: the die warms 25 → 35 °C over the recording and both
    /// biases drift with it (temp_c written).
    #[arg(long, requires = "free_handheld")]
    temperature_drift: bool,
    /// Sample rate, Hz (> 0): how far the table turns between samples.
    #[arg(long, value_name = "HZ", default_value_t = 100.0,
          value_parser = values::positive_f64, allow_negative_numbers = true)]
    rate_hz: f64,
    /// Also write the procedure used, as an editable TOML file.
    #[arg(long, value_name = "TOML", value_parser = outputs::output_file)]
    write_procedure: Option<PathBuf>,
    /// The simulated unit's truth (TOML: s, c, noise, quantum, range per triad)
    /// instead of the default unit.
    #[arg(long, value_name = "TOML")]
    truth: Option<PathBuf>,
    /// Also write the truth used, as an editable TOML file.
    #[arg(long, value_name = "TOML", value_parser = outputs::output_file)]
    write_truth: Option<PathBuf>,
    /// A thermal record: the procedure at each chamber plateau, with t_ns and temp_c
    /// columns; the unit's coefficients move with temperature (--truth may hold
    /// [gyro.thermal] tables, see --write-truth).
    #[arg(long, conflicts_with = "verification")]
    thermal: bool,
    /// Chamber plateaus, °C, in the order run (with --thermal).
    #[arg(
        long,
        value_name = "C,C,..",
        value_delimiter = ',',
        requires = "thermal",
        default_value = "-20,5,30,55",
        allow_negative_numbers = true
    )]
    plateaus_c: Vec<f64>,
    /// Soak at each plateau before its procedure starts, s (with --thermal).
    #[arg(
        long,
        value_name = "S",
        default_value_t = 3600.0,
        requires = "thermal",
        allow_negative_numbers = true
    )]
    soak_s: f64,
    /// Time constant of the die temperature behind the chamber's, s (with --thermal).
    #[arg(
        long,
        value_name = "S",
        default_value_t = 300.0,
        requires = "thermal",
        allow_negative_numbers = true
    )]
    die_time_constant_s: f64,
    /// Degree (1 to 3) of the default thermal unit's temperature terms (with
    /// --thermal or --warm-up, without --truth).
    #[arg(long, value_name = "D", default_value_t = 2,
          conflicts_with = "truth", value_parser = clap::value_parser!(u8).range(1..=3))]
    truth_degree: u8,
    /// A static warm-up log instead (docs/formats.md §6, t_ns,gx..az,temp_c): the
    /// thermal unit still, z up, its die warming linearly over the range (--rate-hz
    /// sets the log's rate).
    #[arg(long, conflicts_with_all = ["thermal", "verification", "procedure"])]
    warm_up: bool,
    /// Die temperature at the start of the warm-up, °C.
    #[arg(long, value_name = "C", default_value_t = -10.0, requires = "warm_up",
          allow_negative_numbers = true)]
    warm_from_c: f64,
    /// Die temperature at the end of the warm-up, °C.
    #[arg(
        long,
        value_name = "C",
        default_value_t = 60.0,
        requires = "warm_up",
        allow_negative_numbers = true
    )]
    warm_to_c: f64,
    /// Length of the warm-up log, s.
    #[arg(
        long,
        value_name = "S",
        default_value_t = 600.0,
        requires = "warm_up",
        allow_negative_numbers = true
    )]
    warm_duration_s: f64,
    /// A static raw log with known noise instead (docs/formats.md §6): the unit still,
    /// z up, white noise, bias instability and rate random walk on every axis (for
    /// `mimu noise`; --rate-hz sets the log's rate).
    #[arg(long, conflicts_with_all = ["thermal", "verification", "procedure", "warm_up"])]
    static_noise: bool,
    /// Length of the static log, s (with --static-noise).
    #[arg(long, value_name = "S", default_value_t = 3600.0, requires = "static_noise",
          value_parser = values::positive_f64, allow_negative_numbers = true)]
    duration_s: f64,
    /// Take the noise densities and random walks of a Kalibr imu.yaml (with
    /// --static-noise; no bias instability, which Kalibr's model has not).
    #[arg(long, value_name = "YAML", requires = "static_noise")]
    noise_from: Option<PathBuf>,
}

/// `mimu calibrate`.
#[derive(Args)]
pub struct CalibrateArgs {
    /// Turntable record (CSV, docs/formats.md §1).
    #[arg(required_unless_present_any = ["warm_up", "log"])]
    record: Option<PathBuf>,
    #[command(flatten)]
    from_log: crate::log_calib_cmd::LogArgs,
    /// Instead of a record: a static warm-up log (raw log with temp_c, docs/formats.md
    /// §6) whose gyro and accelerometer bias against temperature become bias-only
    /// thermal terms of the --base coefficients.
    #[arg(long, value_name = "LOG", conflicts_with = "record", requires = "base")]
    warm_up: Option<PathBuf>,
    /// With --warm-up: the coefficients calibrated at one temperature (format /1).
    #[arg(long, value_name = "COEFFS", requires = "warm_up")]
    base: Option<PathBuf>,
    /// With --warm-up: the temperature the --base coefficients were calibrated at, °C.
    #[arg(long, value_name = "DEG_C", default_value = "25", requires = "warm_up",
          value_parser = values::finite_f64, allow_negative_numbers = true)]
    base_temp_c: f64,
    /// With --warm-up: lag of the temperature reading behind the die, s (≥ 0).
    #[arg(long, value_name = "S", default_value = "2", requires = "warm_up",
          value_parser = values::non_negative_f64)]
    sensor_lag_s: f64,
    /// Coefficient file to write (TOML, docs/formats.md §2); replaced only on success.
    #[arg(short, long, value_name = "COEFFS", value_parser = outputs::output_file)]
    output: PathBuf,
    /// Latitude, degrees north, -90 ..= 90: remove the vertical Earth rate from the
    /// gyro bias [default: Earth rate neglected].
    #[arg(long, value_name = "DEG", value_parser = values::latitude_deg,
          allow_negative_numbers = true)]
    latitude: Option<f64>,
    /// Gyro full scale in raw units (> 0, `inf`: none), `x,y,z` or one value: points
    /// with a sample at or beyond it are left out as saturated. Counts need it in
    /// counts [default: the simulated default unit's range, nominal + 15 %].
    #[arg(long, value_name = "X,Y,Z", value_parser = values::full_scale_triple,
          default_value = "345,345,4140", allow_negative_numbers = true)]
    gyro_full_scale: Vector3<f64>,
    /// Accelerometer full scale in raw units (> 0, `inf`: none), `x,y,z` or one value.
    #[arg(long, value_name = "X,Y,Z", value_parser = values::full_scale_triple,
          default_value = "57.5", allow_negative_numbers = true)]
    accel_full_scale: Vector3<f64>,
    /// Polynomial degree of the temperature terms, 1 ..= 3 (needs degree + 1
    /// plateaus) [default: chosen per model and triad by a χ² test at p < 0.001].
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u8).range(1..=3))]
    thermal_degree: Option<u8>,
    /// Largest temperature gap between neighbouring points of one plateau, °C (> 0).
    #[arg(long, value_name = "DEG_C", default_value_t = DEFAULT_PLATEAU_TOLERANCE_C,
          value_parser = values::positive_f64, allow_negative_numbers = true)]
    plateau_tolerance_c: f64,
    /// Also write the report as a page: PATH.html (self-contained, plots inline as
    /// SVG) or PATH.md (plots as SVG files beside it); replaced only on success.
    #[arg(long, value_name = "PATH.html|PATH.md", value_parser = report_page_path,
          conflicts_with = "warm_up")]
    report_page: Option<PathBuf>,
    /// With --report-page: a verification record (CSV, same format) whose Table 3
    /// of the new coefficients goes on the page (full scales as for the calibration).
    #[arg(long, value_name = "CSV", requires = "report_page")]
    verification_record: Option<PathBuf>,
    /// Relative tolerance of ±Ω rate pairing (> 0): |w+ + w-| <= tolerance * |w|.
    #[arg(long, value_name = "REL", default_value_t = DEFAULT_PAIR_TOLERANCE,
          value_parser = values::positive_f64)]
    pair_tolerance: f64,
    /// Gyro g-sensitivity: auto (estimate, apply when significant), always, off.
    #[arg(long, value_name = "MODE", default_value = "auto",
          value_parser = ["auto", "always", "off"], conflicts_with = "no_g_sensitivity")]
    g_sensitivity: String,
    /// No gyro g-sensitivity (the paper's model); the same as --g-sensitivity off.
    #[arg(long)]
    no_g_sensitivity: bool,
}

/// `--report-page`: a writable file path ending in .html, .htm or .md.
fn report_page_path(s: &str) -> Result<PathBuf, String> {
    let path = outputs::output_file(s)?;
    mimu::report_page::PageFormat::of(&path).map_err(|e| e.to_string())?;
    Ok(path)
}

/// `mimu verify`.
#[derive(Args)]
pub struct VerifyArgs {
    /// Coefficients to verify [default: calibrate the simulated default unit first].
    #[arg(long, value_name = "TOML")]
    coeffs: Option<PathBuf>,
    /// Verification record (CSV, same format) [default: simulate the default unit].
    #[arg(long, requires = "coeffs", value_name = "CSV")]
    record: Option<PathBuf>,
    /// Directory for table3.csv, points.csv and one PNG per sweep.
    #[arg(long, default_value = "out/verify", value_name = "DIR")]
    out_dir: PathBuf,
    /// Seed of the simulated calibration (the verification uses seed + 1).
    #[arg(long, default_value_t = 1, value_parser = values::seed, allow_negative_numbers = true)]
    seed: u64,
    /// Raw samples per verification point when simulating (≥ 1).
    #[arg(long, value_name = "N", default_value_t = 500,
          value_parser = values::count_at_least_1, allow_negative_numbers = true)]
    samples_per_point: usize,
    /// Do not write files, only print.
    #[arg(long)]
    no_files: bool,
    /// Truth of the simulated unit (TOML, see `mimu simulate --write-truth`)
    /// [default: the default unit].
    #[arg(long, value_name = "TOML")]
    truth: Option<PathBuf>,
    /// Gyro full scale for a verification record (saturation flag), raw units (> 0,
    /// `inf`: none), `x,y,z` or one value [default: the coefficient file's `[sensor]`
    /// table, else the simulated default unit's 345,345,4140].
    #[arg(long, value_name = "X,Y,Z", value_parser = values::full_scale_triple,
          allow_negative_numbers = true)]
    gyro_full_scale: Option<Vector3<f64>>,
    /// Accelerometer full scale for a verification record, raw units (> 0, `inf`:
    /// none), `x,y,z` or one value [default: the coefficient file's `[sensor]` table,
    /// else 57.5].
    #[arg(long, value_name = "X,Y,Z", value_parser = values::full_scale_triple,
          allow_negative_numbers = true)]
    accel_full_scale: Option<Vector3<f64>>,
    /// Gyro nominal scale for "before compensation", raw units per deg/s (> 0, e.g.
    /// 16.4 for counts), `x,y,z` or one value [default: 1 for the simulated default
    /// unit, else the diagonal of the traditional s verified].
    #[arg(long, value_name = "LSB_PER_DEG_S", value_parser = nominal_scale_triple,
          conflicts_with = "thermal")]
    gyro_nominal_scale: Option<Vector3<f64>>,
    /// Accelerometer nominal scale for "before compensation", raw units per g (> 0,
    /// e.g. 4096 for counts), `x,y,z` or one value [default: as for the gyro].
    #[arg(long, value_name = "LSB_PER_G", value_parser = nominal_scale_triple,
          conflicts_with = "thermal")]
    accel_nominal_scale: Option<Vector3<f64>>,
    /// Verify over temperature on a simulated thermal unit (--truth: a thermal truth
    /// file; default: the default thermal unit of --truth-degree).
    #[arg(long, conflicts_with_all = ["coeffs", "record"])]
    thermal: bool,
    /// Chamber plateaus of the thermal calibration record, °C (with --thermal; write
    /// `--plateaus-c=-20,0,25` when the first is negative) [default: -20,5,30,55].
    #[arg(
        long,
        value_name = "C,C,..",
        value_delimiter = ',',
        requires = "thermal",
        allow_negative_numbers = true
    )]
    plateaus_c: Option<Vec<f64>>,
    /// Degree (1 to 3) of the default thermal unit's terms (with --thermal).
    #[arg(long, value_name = "D", default_value_t = 2, requires = "thermal",
          value_parser = clap::value_parser!(u8).range(1..=3))]
    truth_degree: u8,
    /// Degree of the calibration's temperature terms, 1 to 3 (with --thermal)
    /// [default: chosen by the χ² test].
    #[arg(long, value_name = "N", requires = "thermal",
          value_parser = clap::value_parser!(u8).range(1..=3))]
    thermal_degree: Option<u8>,
    /// Raw samples per calibration point at each plateau (with --thermal; ≥ 1)
    /// [default: the paper's 500].
    #[arg(long, value_name = "N", requires = "thermal",
          value_parser = values::count_at_least_1, allow_negative_numbers = true)]
    cal_samples_per_point: Option<usize>,
    /// Repeats of the procedure at each plateau (with --thermal; ≥ 1) [default: 5].
    #[arg(long, value_name = "N", requires = "thermal",
          value_parser = values::count_at_least_1, allow_negative_numbers = true)]
    repeats: Option<usize>,
}

/// Run a calibration subcommand.
pub fn run(cmd: CalibCommand) -> Result<()> {
    match cmd {
        CalibCommand::Simulate(a) => simulate(*a),
        CalibCommand::Calibrate(a) => calibrate(*a),
        CalibCommand::Verify(a) => verify(*a),
    }
}

fn simulate(a: SimulateArgs) -> Result<()> {
    if a.warm_up {
        return simulate_warm_up(&a);
    }
    if a.handheld {
        return simulate_handheld(&a);
    }
    if a.free_handheld {
        return simulate_free_handheld(&a);
    }
    if a.static_noise {
        let output = a.output.clone().context("give -o LOG.csv")?;
        return crate::noise_cmd::simulate_static(crate::noise_cmd::StaticArgs {
            output: &output,
            truth: load_truth(a.truth.as_deref())?,
            truth_name: match &a.truth {
                Some(p) => format!("unit of {}", p.display()),
                None => "default unit".into(),
            },
            seed: a.seed,
            rate_hz: a.rate_hz,
            duration_s: a.duration_s,
            noise_from: a.noise_from.as_deref(),
            latitude_deg: (!a.no_earth_rate).then_some(a.latitude),
        });
    }
    let mut procedure = match (&a.procedure, a.verification) {
        (Some(p), _) => Procedure::load(p)?,
        (None, true) => verification_procedure(500),
        (None, false) => Procedure::paper(),
    };
    if let Some(n) = a.samples_per_point {
        procedure.samples_per_point = n;
    }
    if let Some(r) = a.repeats {
        procedure.repeats = r;
    }
    procedure.validate()?;
    tracing::debug!(
        points = procedure.points.len(),
        samples_per_point = procedure.samples_per_point,
        repeats = procedure.repeats,
        rate_hz = a.rate_hz,
        thermal = a.thermal,
        "simulating"
    );
    let mut truth = if a.thermal {
        load_thermal_truth(a.truth.as_deref(), a.truth_degree)?
    } else {
        ThermalTruth {
            base: load_truth(a.truth.as_deref())?,
            gyro: None,
            accel: None,
            sensor: TemperatureSensor::exact(),
        }
    };
    let mut config = TurntableConfig {
        latitude_deg: (!a.no_earth_rate).then_some(a.latitude),
        sample_rate_hz: a.rate_hz,
    };
    if a.exact {
        truth = truth.without_imperfections();
        config.latitude_deg = None;
    }
    if let Some(log) = &a.sim_log.log {
        let (base, lat) = (&truth.base, config.latitude_deg);
        return crate::log_calib_cmd::simulate_log(log, &a.sim_log, base, &procedure, lat, a.seed);
    }
    let output = a
        .output
        .clone()
        .context("give -o RECORD.csv or --log LOG.csv")?;
    let chamber = Chamber {
        plateaus_c: a.plateaus_c.clone(),
        soak_s: a.soak_s,
        die_time_constant_s: a.die_time_constant_s,
        ..Chamber::default()
    };
    if a.thermal {
        chamber.validate()?;
    }
    let mut comments = vec![
        format!(
            "mimu {} simulated turntable record: {}{}, seed {}, {} points x {} samples x {} repeats",
            env!("CARGO_PKG_VERSION"),
            match &a.truth {
                Some(p) => format!("unit of {}", p.display()),
                None if a.thermal => format!("default thermal unit of degree {}", a.truth_degree),
                None => "default unit".into(),
            },
            if a.exact { " (exact: no noise, quantization, saturation)" } else { "" },
            a.seed,
            procedure.points.len(),
            procedure.samples_per_point,
            procedure.repeats
        ),
        match config.latitude_deg {
            Some(l) => format!("Earth rate at latitude {l} deg included in the raw outputs, not in ref_w"),
            None => "no Earth rate".to_string(),
        },
    ];
    let rows = if a.thermal {
        comments.push(format!(
            "thermal chamber: plateaus {:?} degC, soak {} s each, die time constant {} s, from {} degC; labels p<k><T>C/<point>@<repeat>",
            chamber.plateaus_c, chamber.soak_s, chamber.die_time_constant_s, chamber.start_c
        ));
        let s = truth.sensor;
        comments.push(format!(
            "temp_c: sensor with {} degC noise, {} s lag, {} degC quantum",
            s.noise_sigma_c, s.lag_s, s.quantum_c
        ));
        write_thermal_record_file(
            &output, &truth, &procedure, &chamber, &config, a.seed, &comments,
        )
        .with_context(|| format!("cannot write {}", output.display()))?;
        procedure.rows() * chamber.plateaus_c.len()
    } else {
        write_record_file(&output, &truth.base, &procedure, &config, a.seed, &comments)
            .with_context(|| format!("cannot write {}", output.display()))?;
        procedure.rows()
    };
    if let Some(p) = &a.write_truth {
        let text = if a.thermal {
            truth_file::thermal_to_toml(&truth)
        } else {
            truth_file::to_toml(&truth.base)
        };
        mimu::atomic_file::write_atomic(p, text.as_bytes())
            .with_context(|| format!("cannot write {}", p.display()))?;
    }
    if let Some(p) = &a.write_procedure {
        mimu::atomic_file::write_atomic(p, procedure.to_toml().as_bytes())
            .with_context(|| format!("cannot write {}", p.display()))?;
    }
    println!("wrote {} ({rows} rows)", output.display());
    Ok(())
}

/// `mimu simulate --handheld`: a hand-held session (holds and known-angle turns).
fn simulate_handheld(a: &SimulateArgs) -> Result<()> {
    let mut truth = load_truth(a.truth.as_deref())?;
    let mut config = HandheldConfig {
        sample_rate_hz: a.rate_hz,
        latitude_deg: (!a.no_earth_rate).then_some(a.latitude),
        repeats: a.repeats.unwrap_or(1),
        ..HandheldConfig::default()
    };
    if a.exact {
        truth = truth.without_imperfections();
        config.latitude_deg = None;
    }
    let comments = vec![format!(
        "mimu {} simulated hand-held session: six holds ({} s) and one {} deg turn per axis ({} s), {} Hz, seed {}, {}",
        env!("CARGO_PKG_VERSION"),
        config.hold_s,
        config.rotation_deg,
        config.rotation_s,
        config.sample_rate_hz,
        a.seed,
        match config.latitude_deg {
            Some(l) => format!("Earth rate at latitude {l} deg in the raw outputs"),
            None => "no Earth rate".into(),
        }
    )];
    let output = a.output.clone().context("give -o RECORD.csv")?;
    handheld::write_record_file(&output, &truth, &config, a.seed, &comments)
        .with_context(|| format!("cannot write {}", output.display()))?;
    println!("wrote {} (hand-held session)", output.display());
    Ok(())
}

/// `mimu simulate --free-handheld -o LOG`: a free hand-held recording in counts.
fn simulate_free_handheld(a: &SimulateArgs) -> Result<()> {
    use mimu::simulate::free_handheld::{self as free, CountsScale, FreeHandheldConfig};
    let mut base = load_truth(a.truth.as_deref())?;
    let mut config = FreeHandheldConfig {
        sample_rate_hz: a.rate_hz,
        holds: a.holds,
        latitude_deg: (!a.no_earth_rate).then_some(a.latitude),
        temperature: a.temperature_drift.then(free::TemperatureDrift::default),
        ..FreeHandheldConfig::default()
    };
    if let Some(t) = a.max_tilt_deg {
        config.orientations = free::Orientations::Faces { max_tilt_deg: t };
    }
    if a.exact {
        base = base.without_imperfections();
        config.latitude_deg = None;
    }
    let scale = CountsScale::default();
    let unit = free::recording_unit(&base, &scale, config.temperature.as_ref());
    let plan = free::FreeHandheldLog::plan(&config, a.seed).map_err(anyhow::Error::msg)?;
    let comments = vec![format!(
        "mimu {} simulated free hand-held recording: {} s still, {} holds ({:?}), {} Hz, seed {}, 16-bit offset-binary counts ({} per deg/s, {} per g, 0..65535)",
        env!("CARGO_PKG_VERSION"),
        config.start_still_s,
        config.holds,
        config.orientations,
        config.sample_rate_hz,
        a.seed,
        scale.gyro_counts_per_deg_s,
        scale.accel_counts_per_g
    )];
    let output = a.output.clone().context("give -o LOG.csv")?;
    free::write_log_file(&output, &plan, &unit, scale.raw_range, a.seed, &comments)
        .with_context(|| format!("cannot write {}", output.display()))?;
    if let Some(p) = &a.write_truth {
        let text = if config.temperature.is_some() {
            truth_file::thermal_to_toml(&unit)
        } else {
            truth_file::to_toml(&unit.base)
        };
        mimu::atomic_file::write_atomic(p, text.as_bytes())
            .with_context(|| format!("cannot write {}", p.display()))?;
    }
    println!("wrote {} ({} samples)", output.display(), plan.samples);
    Ok(())
}

/// `mimu simulate --warm-up`: the static warm-up log of the thermal unit.
fn simulate_warm_up(a: &SimulateArgs) -> Result<()> {
    let output = a.output.clone().context("give -o LOG.csv")?;
    let mut truth = load_thermal_truth(a.truth.as_deref(), a.truth_degree)?;
    let mut warm = WarmUp {
        start_c: a.warm_from_c,
        end_c: a.warm_to_c,
        duration_s: a.warm_duration_s,
        rate_hz: a.rate_hz,
        latitude_deg: (!a.no_earth_rate).then_some(a.latitude),
        ..WarmUp::default()
    };
    if a.exact {
        truth = truth.without_imperfections();
        warm.latitude_deg = None;
    }
    warm.validate()?;
    let s = truth.sensor;
    let comments = vec![
        format!(
            "mimu {} simulated static warm-up: {}, seed {}, z up, die {} -> {} degC linearly over {} s at {} Hz",
            env!("CARGO_PKG_VERSION"),
            match &a.truth {
                Some(p) => format!("unit of {}", p.display()),
                None => format!("default thermal unit of degree {}", a.truth_degree),
            },
            a.seed, warm.start_c, warm.end_c, warm.duration_s, warm.rate_hz
        ),
        format!(
            "temp_c: sensor with {} degC noise, {} s lag, {} degC quantum; {}",
            s.noise_sigma_c,
            s.lag_s,
            s.quantum_c,
            match warm.latitude_deg {
                Some(l) => format!("Earth rate at latitude {l} deg in the gyro outputs"),
                None => "no Earth rate".into(),
            }
        ),
    ];
    write_warm_up_file(&output, &truth, &warm, a.seed, &comments)
        .with_context(|| format!("cannot write {}", output.display()))?;
    if let Some(p) = &a.write_truth {
        mimu::atomic_file::write_atomic(p, truth_file::thermal_to_toml(&truth).as_bytes())
            .with_context(|| format!("cannot write {}", p.display()))?;
    }
    println!("wrote {} ({} samples)", output.display(), warm.samples());
    Ok(())
}

/// The estimator's options of `mimu calibrate` (a record and a log alike).
fn estimate_options(a: &CalibrateArgs) -> EstimateOptions {
    EstimateOptions {
        latitude_deg: a.latitude,
        full_scale: FullScale {
            gyro: a.gyro_full_scale,
            accel: a.accel_full_scale,
        },
        pair_tolerance: a.pair_tolerance,
        g_sensitivity: match (a.no_g_sensitivity, a.g_sensitivity.as_str()) {
            (true, _) | (_, "off") => GSensitivityMode::Off,
            (_, "always") => GSensitivityMode::Always,
            _ => GSensitivityMode::Auto,
        },
    }
}

fn calibrate(a: CalibrateArgs) -> Result<()> {
    if let (Some(log), Some(base)) = (&a.warm_up, &a.base) {
        return crate::warm_up_cmd::calibrate_warm_up(
            log,
            &crate::warm_up_cmd::WarmUpArgs {
                base,
                output: &a.output,
                base_temp_c: a.base_temp_c,
                degree: a.thermal_degree.map_or(2, usize::from),
                sensor_lag_s: a.sensor_lag_s,
            },
        );
    }
    if let Some(log) = &a.from_log.log {
        let options = estimate_options(&a);
        let thermal = ThermalOptions {
            degree: a.thermal_degree.map(usize::from),
            plateau_tolerance_c: a.plateau_tolerance_c,
            ..ThermalOptions::default()
        };
        return crate::log_calib_cmd::calibrate_log(
            log,
            &a.from_log,
            &options,
            &thermal,
            &a.output,
        );
    }
    let options = estimate_options(&a);
    let Some(record) = a.record else {
        anyhow::bail!("give a turntable record, or --warm-up LOG --base COEFFS");
    };
    let progress = Progress::on_terminal();
    tracing::debug!(record = %record.display(), ?options, "calibrating");
    let file = File::open(&record).with_context(|| format!("cannot open {}", record.display()))?;
    progress.stage(format_args!("reading {}", record.display()));
    let points = read_points(BufReader::with_capacity(1 << 18, file), &progress)
        .with_context(|| format!("{}", record.display()))?;
    let thermal = ThermalOptions {
        degree: a.thermal_degree.map(usize::from),
        plateau_tolerance_c: a.plateau_tolerance_c,
        ..ThermalOptions::default()
    };
    let cal = calibrate_any(&points, &options, &thermal)
        .with_context(|| format!("{}", record.display()))?;
    progress.stage("estimated both models");
    print!("{}", cal.report());
    let coeffs = cal.coefficients();
    coeffs
        .write(&a.output)
        .with_context(|| format!("cannot write {}", a.output.display()))?;
    progress.stage(format_args!("wrote {}", a.output.display()));
    println!("\nwrote {}", a.output.display());
    if let Some(page) = &a.report_page {
        let verification = match &a.verification_record {
            Some(v) => {
                let file = File::open(v).with_context(|| format!("cannot open {}", v.display()))?;
                Some(
                    verify_record_with(
                        BufReader::with_capacity(1 << 18, file),
                        &coeffs,
                        &options,
                        &NominalScale::default(),
                    )
                    .with_context(|| format!("{}", v.display()))?,
                )
            }
            None => None,
        };
        let rows = points.iter().map(|p| p.samples).sum();
        let written =
            write_report_page(page, &record, &a.output, rows, &cal, verification.as_ref())?;
        for p in written {
            println!("wrote {}", p.display());
        }
    }
    Ok(())
}

/// `--report-page`: the page of a single-temperature calibration, or of the reference
/// plateau of one over temperature.
fn write_report_page(
    page: &std::path::Path,
    record: &std::path::Path,
    coeffs_path: &std::path::Path,
    rows: u64,
    cal: &mimu::estimate::AnyCalibration,
    verification: Option<&mimu::verify::Verification>,
) -> Result<Vec<PathBuf>> {
    use mimu::estimate::AnyCalibration;
    use mimu::report_page::{utc_text, write_page, PageInput, Provenance};
    let (single, note) = match cal {
        AnyCalibration::Single(c) => (c.as_ref(), None),
        AnyCalibration::Thermal(t) => (
            t.reference_calibration(),
            Some(format!(
                "Calibration over temperature: this page shows the reference plateau ({:.1} °C) calibrated alone; the temperature terms are in the coefficient file and the text report.",
                t.t_ref_c
            )),
        ),
    };
    let provenance = Provenance {
        record_name: record.file_name().map_or_else(
            || record.display().to_string(),
            |n| n.to_string_lossy().into_owned(),
        ),
        record_path: record.display().to_string(),
        rows,
        record_modified_utc: std::fs::metadata(record)
            .and_then(|m| m.modified())
            .ok()
            .map(utc_text),
        created_utc: utc_text(std::time::SystemTime::now()),
        coefficients_path: Some(coeffs_path.display().to_string()),
        note,
    };
    let input = PageInput {
        calibration: single,
        provenance: &provenance,
        verification,
    };
    write_page(page, &input).with_context(|| format!("--report-page {}", page.display()))
}

/// The rows of a record reduced to the means of its points, with a progress line per
/// million rows (a large record takes seconds to read).
fn read_points<R: std::io::BufRead>(reader: R, progress: &Progress) -> Result<Vec<PointMean>> {
    const ROWS_PER_LINE: u64 = 1_000_000;
    let mut rows = RecordReader::new(reader);
    let mut acc = Accumulator::new();
    while let Some(row) = rows.next_row()? {
        acc.add(&row)?;
        if rows.rows().is_multiple_of(ROWS_PER_LINE) {
            progress.stage(format_args!("read {} rows", rows.rows()));
        }
    }
    let points = acc.finish();
    progress.stage(format_args!(
        "read {} rows: {} points",
        rows.rows(),
        points.len()
    ));
    Ok(points)
}

fn load_truth(path: Option<&std::path::Path>) -> Result<ImuTruth> {
    match path {
        Some(p) => truth_file::load(p).with_context(|| format!("{}", p.display())),
        None => Ok(ImuTruth::default_unit()),
    }
}

/// The thermal truth of a file, or the default thermal unit of `degree` (1 to 3).
fn load_thermal_truth(path: Option<&std::path::Path>, degree: u8) -> Result<ThermalTruth> {
    match path {
        Some(p) => truth_file::load_thermal(p).with_context(|| format!("{}", p.display())),
        None => ThermalTruth::with_degree(degree.into())
            .ok_or_else(|| anyhow::anyhow!("--truth-degree {degree}: must be 1 to 3")),
    }
}

/// `mimu verify --thermal`.
fn verify_thermal(a: &VerifyArgs) -> Result<()> {
    let truth = load_thermal_truth(a.truth.as_deref(), a.truth_degree)?;
    let mut chamber = Chamber::default();
    if let Some(p) = &a.plateaus_c {
        chamber.plateaus_c = p.clone();
    }
    let mut procedure = Procedure::paper();
    if let Some(n) = a.cal_samples_per_point {
        procedure.samples_per_point = n;
    }
    if let Some(r) = a.repeats {
        procedure.repeats = r;
    }
    let config = ThermalVerifyConfig {
        chamber,
        procedure,
        verify_samples_per_point: a.samples_per_point,
        seed: a.seed,
        thermal: ThermalOptions {
            degree: a.thermal_degree.map(usize::from),
            ..ThermalOptions::default()
        },
    };
    let v = verify_over_temperature(&truth, &config)?;
    println!(
        "calibration over temperature of the simulated thermal unit (seed {}):",
        a.seed
    );
    print!("{}", v.calibration.report());
    println!();
    print!("{}", v.table_text());
    if !a.no_files {
        print_written(&v.write_outputs(&a.out_dir)?);
    }
    Ok(())
}

/// The files a verification wrote, after a blank line.
fn print_written(written: &[PathBuf]) {
    println!();
    for p in written {
        println!("wrote {}", p.display());
    }
}

fn verify(a: VerifyArgs) -> Result<()> {
    if !a.no_files {
        // Checked before the calibration and verification, not after them.
        outputs::check_output_dir(&a.out_dir)
            .map_err(|e| anyhow::anyhow!("--out-dir {}: {e}", a.out_dir.display()))?;
    }
    if a.thermal {
        return verify_thermal(&a);
    }
    let truth = load_truth(a.truth.as_deref())?;
    let coeffs = match &a.coeffs {
        Some(p) => Coefficients::read(p).with_context(|| format!("{}", p.display()))?,
        None => {
            let cal = calibrate_simulated(&truth, &Procedure::paper(), a.seed)?;
            println!(
                "calibration of the simulated default unit (seed {}):",
                a.seed
            );
            print!("{}", cal.report());
            println!();
            cal.coefficients()
        }
    };
    // The simulated default unit's raw outputs are in deg/s and g: its nominal scale
    // is 1. Any other unit's is given, or the traditional s diagonal.
    let default_unit = a.truth.is_none() && a.record.is_none();
    let fallback =
        |given: Option<Vector3<f64>>| given.or_else(|| default_unit.then(|| Vector3::repeat(1.0)));
    let nominal = NominalScale {
        gyro: fallback(a.gyro_nominal_scale),
        accel: fallback(a.accel_nominal_scale),
    };
    let verification = match &a.record {
        Some(p) => {
            let file = File::open(p).with_context(|| format!("cannot open {}", p.display()))?;
            let options = EstimateOptions {
                latitude_deg: None,
                full_scale: verify_full_scale(&a, &coeffs),
                ..EstimateOptions::default()
            };
            verify_record_with(
                BufReader::with_capacity(1 << 18, file),
                &coeffs,
                &options,
                &nominal,
            )
            .with_context(|| format!("{}", p.display()))?
        }
        None => verify_simulated_with(
            &truth,
            &coeffs,
            a.samples_per_point,
            a.seed.wrapping_add(1),
            &nominal,
        )?,
    };
    print!("{}", verification.table_text());
    if !a.no_files {
        print_written(&verification.write_outputs(&a.out_dir)?);
    }
    Ok(())
}

/// The full scale a verification record is checked against, per triad: the flag,
/// else the coefficient file's `[sensor]` table (the calibrated unit's range), else
/// the simulated default unit's.
fn verify_full_scale(a: &VerifyArgs, coeffs: &Coefficients) -> FullScale {
    let file = coeffs.full_scale.unwrap_or_else(FullScale::simulated_unit);
    FullScale {
        gyro: a.gyro_full_scale.unwrap_or(file.gyro),
        accel: a.accel_full_scale.unwrap_or(file.accel),
    }
}

/// A nominal scale, raw units per input unit: one finite value > 0 for all three axes,
/// or `x,y,z`.
fn nominal_scale_triple(s: &str) -> Result<Vector3<f64>, String> {
    let v = values::full_scale_triple(s)?;
    if v.iter().any(|x| !x.is_finite()) {
        return Err("a nominal scale must be finite (raw units per deg/s or per g)".into());
    }
    Ok(v)
}
