//! The calibration half of the command line: `simulate`, `calibrate`, `verify`.
//! Each parses its arguments and calls the library.

use crate::progress::Progress;
use crate::{outputs, values};
use anyhow::{Context, Result};
use clap::{Args, Subcommand};
use mimu::estimate::gyro::DEFAULT_PAIR_TOLERANCE;
use mimu::estimate::thermal::DEFAULT_PLATEAU_TOLERANCE_C;
use mimu::estimate::GSensitivityMode;
use mimu::estimate::{EstimateOptions, ThermalOptions};
use mimu::procedure::Procedure;
use mimu::sensor::FullScale;
use mimu::simulate::chamber::Chamber;
use mimu::simulate::turntable::DEFAULT_LATITUDE_DEG;
use mimu::simulate::warm_up::WarmUp;
use mimu::verify::thermal::ThermalVerifyConfig;
use mimu::verify::NominalScale;
use mimu::workflow::calibrate::{self, CalibrateConfig};
use mimu::workflow::simulate::{
    self, FreeHandheldChoice, LogMotion, Schedule, SimulateConfig, SimulateMode,
};
use mimu::workflow::verify::{self, ThermalVerifyRun, VerifyConfig};
use nalgebra::Vector3;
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
        CalibCommand::Simulate(args) => simulate(*args),
        CalibCommand::Calibrate(args) => calibrate(*args),
        CalibCommand::Verify(args) => verify(*args),
    }
}

fn simulate(args: SimulateArgs) -> Result<()> {
    let config = SimulateConfig {
        mode: simulate_mode(&args)?,
        truth: args.truth.clone(),
        truth_degree: args.truth_degree,
        write_truth: args.write_truth.clone(),
        seed: args.seed,
        rate_hz: args.rate_hz,
        latitude_deg: (!args.no_earth_rate).then_some(args.latitude),
        exact: args.exact,
    };
    simulate::run(&config, &mut std::io::stdout().lock())?;
    Ok(())
}

/// The one mode the flags choose (clap keeps the mode flags apart).
fn simulate_mode(args: &SimulateArgs) -> Result<SimulateMode> {
    let output = |hint: &str| args.output.clone().context(hint.to_string());
    if args.warm_up {
        let warm = WarmUp {
            start_c: args.warm_from_c,
            end_c: args.warm_to_c,
            duration_s: args.warm_duration_s,
            rate_hz: args.rate_hz,
            latitude_deg: (!args.no_earth_rate).then_some(args.latitude),
            ..WarmUp::default()
        };
        let output = output("give -o LOG.csv")?;
        return Ok(SimulateMode::WarmUp { output, warm });
    }
    if args.handheld {
        let (output, repeats) = (output("give -o RECORD.csv")?, args.repeats.unwrap_or(1));
        return Ok(SimulateMode::Handheld { output, repeats });
    }
    if args.free_handheld {
        let choice = FreeHandheldChoice {
            holds: args.holds,
            max_tilt_deg: args.max_tilt_deg,
            temperature_drift: args.temperature_drift,
        };
        let output = output("give -o LOG.csv")?;
        return Ok(SimulateMode::FreeHandheld { output, choice });
    }
    if args.static_noise {
        return Ok(SimulateMode::StaticNoise {
            output: output("give -o LOG.csv")?,
            duration_s: args.duration_s,
            noise_from: args.noise_from.clone(),
        });
    }
    procedure_mode(args)
}

/// A turntable record (over temperature with --thermal) or a continuous log of a
/// procedure.
fn procedure_mode(args: &SimulateArgs) -> Result<SimulateMode> {
    let schedule = Schedule {
        procedure: args.procedure.clone(),
        verification: args.verification,
        samples_per_point: args.samples_per_point,
        repeats: args.repeats,
    };
    if let Some(log) = &args.sim_log.log {
        let s = &args.sim_log;
        return Ok(SimulateMode::Log {
            log: log.clone(),
            segments_out: s.segments_out.clone(),
            schedule,
            motion: LogMotion {
                rate_hz: s.log_rate_hz,
                heading_deg: s.heading_deg,
                hold_s: s.hold_s,
                table_rate_error_deg_s: s.table_rate_error_deg_s,
            },
        });
    }
    let chamber = args.thermal.then(|| Chamber {
        plateaus_c: args.plateaus_c.clone(),
        soak_s: args.soak_s,
        die_time_constant_s: args.die_time_constant_s,
        ..Chamber::default()
    });
    Ok(SimulateMode::Record {
        output: args
            .output
            .clone()
            .context("give -o RECORD.csv or --log LOG.csv")?,
        schedule,
        chamber,
        write_procedure: args.write_procedure.clone(),
    })
}

/// The estimator's options of `mimu calibrate` (a record and a log alike).
fn estimate_options(args: &CalibrateArgs) -> EstimateOptions {
    EstimateOptions {
        latitude_deg: args.latitude,
        full_scale: FullScale {
            gyro: args.gyro_full_scale,
            accel: args.accel_full_scale,
        },
        pair_tolerance: args.pair_tolerance,
        g_sensitivity: match (args.no_g_sensitivity, args.g_sensitivity.as_str()) {
            (true, _) | (_, "off") => GSensitivityMode::Off,
            (_, "always") => GSensitivityMode::Always,
            _ => GSensitivityMode::Auto,
        },
    }
}

fn calibrate(args: CalibrateArgs) -> Result<()> {
    if let (Some(log), Some(base)) = (&args.warm_up, &args.base) {
        return crate::warm_up_cmd::calibrate_warm_up(
            log,
            &crate::warm_up_cmd::WarmUpArgs {
                base,
                output: &args.output,
                base_temp_c: args.base_temp_c,
                degree: args.thermal_degree.map_or(2, usize::from),
                sensor_lag_s: args.sensor_lag_s,
            },
        );
    }
    let estimate = estimate_options(&args);
    let thermal = ThermalOptions {
        degree: args.thermal_degree.map(usize::from),
        plateau_tolerance_c: args.plateau_tolerance_c,
        ..ThermalOptions::default()
    };
    if let Some(log) = &args.from_log.log {
        let from_log = &args.from_log;
        return crate::log_calib_cmd::calibrate_log(
            log,
            from_log,
            &estimate,
            &thermal,
            &args.output,
        );
    }
    let Some(record) = args.record else {
        anyhow::bail!("give a turntable record, or --warm-up LOG --base COEFFS");
    };
    let config = CalibrateConfig {
        record,
        output: args.output,
        estimate,
        thermal,
        report_page: args.report_page,
        verification_record: args.verification_record,
    };
    let progress = Progress::on_terminal();
    let stage = |what: std::fmt::Arguments<'_>| progress.stage(what);
    calibrate::run(&config, &mut std::io::stdout().lock(), &stage)?;
    Ok(())
}

/// `mimu verify --thermal`.
fn verify_thermal(args: &VerifyArgs, out_dir: Option<PathBuf>) -> Result<()> {
    let mut chamber = Chamber::default();
    if let Some(p) = &args.plateaus_c {
        chamber.plateaus_c = p.clone();
    }
    let mut procedure = Procedure::paper();
    if let Some(n) = args.cal_samples_per_point {
        procedure.samples_per_point = n;
    }
    if let Some(r) = args.repeats {
        procedure.repeats = r;
    }
    let run = ThermalVerifyRun {
        truth: args.truth.clone(),
        truth_degree: args.truth_degree,
        config: ThermalVerifyConfig {
            chamber,
            procedure,
            verify_samples_per_point: args.samples_per_point,
            seed: args.seed,
            thermal: ThermalOptions {
                degree: args.thermal_degree.map(usize::from),
                ..ThermalOptions::default()
            },
        },
        out_dir,
    };
    verify::run_thermal(&run, &mut std::io::stdout().lock())?;
    Ok(())
}

fn verify(args: VerifyArgs) -> Result<()> {
    let out_dir = (!args.no_files).then(|| args.out_dir.clone());
    if let Some(dir) = &out_dir {
        // Checked before the calibration and verification, not after them.
        outputs::check_output_dir(dir)
            .map_err(|e| anyhow::anyhow!("--out-dir {}: {e}", dir.display()))?;
    }
    if args.thermal {
        return verify_thermal(&args, out_dir);
    }
    let config = VerifyConfig {
        coeffs: args.coeffs,
        record: args.record,
        truth: args.truth,
        seed: args.seed,
        samples_per_point: args.samples_per_point,
        gyro_full_scale: args.gyro_full_scale,
        accel_full_scale: args.accel_full_scale,
        nominal: NominalScale {
            gyro: args.gyro_nominal_scale,
            accel: args.accel_nominal_scale,
        },
        out_dir,
    };
    verify::run(&config, &mut std::io::stdout().lock())?;
    Ok(())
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
