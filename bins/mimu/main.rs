//! `mimu`: the command line. Each subcommand parses its arguments, builds a config and
//! calls the library; no estimation or streaming logic lives here (the benchmark
//! program, `bench/`, is part of the binary: it only drives the library's public API).

use clap::{ArgAction, Parser, Subcommand};
use std::process::ExitCode;

// Each group of subcommands lives in its own file: `Args` structs and a `run`.
mod bench;
mod bench_cmd;
#[cfg(feature = "bridge")]
mod bridge_cmd; // bridge, bridge probe
mod calib_cmds; // simulate, calibrate, verify (the workflows: mimu::workflow)
mod error_chain;
mod exit;
mod export_cmd; // export
mod flags; // the flag behind a setting a library error names
mod info_cmd;
mod log_calib_cmd; // calibrate --log
mod logging;
mod mcap_record_cmd; // record (the corrected stream into MCAP; a turntable record is calib_cmds')
mod noise_cmd; // noise
mod outputs; // output paths checked before work
mod pipeline_cmds; // publish, compensate, monitor, run
mod progress;
mod udp_cmd; // send-udp
mod values;
mod warm_up_cmd; // calibrate --warm-up

const AFTER_HELP: &str = "\
Examples:
  mimu verify                                   # simulate, calibrate and verify the default unit
  mimu simulate -o cal.csv && mimu calibrate cal.csv -o coeffs.toml
  mimu run --duration 6 --rate-hz 10000         # the three-process pipeline, every method
  mimu record -o run.mcap                       # the corrected stream as sensor_msgs/msg/Imu in MCAP
  mimu bench --quick                            # kernels, latency and throughput in under a minute
  mimu info                                     # CPU features, kernel build, memory limits

Exit codes:
  0  success
  1  error: bad input, or the work failed (the message says why)
  2  command-line usage: unknown flag, missing or out-of-range value
  3  the stream ran but samples were lost, mismatched or out of order
     (publish/compensate/monitor/run/record; `--allow-loss` makes that 0), or the
     stream was not what its publisher sent (refused messages, a publisher lost,
     two publishers at once: 3 even with `--allow-loss`)

Logging goes to stderr: -v for more, -vv for everything; RUST_LOG (e.g.
RUST_LOG=mimu=debug,iceoryx2=error) replaces the default `warn,mimu=info`.";

/// Calibrate a MIMU with the direct model x = K N + b and compensate its output in
/// real time over iceoryx2 shared memory.
#[derive(Parser)]
#[command(name = "mimu", version, about, after_help = AFTER_HELP)]
struct Cli {
    /// More log output on stderr (-v: debug for mimu, -vv: trace for everything).
    #[arg(short, long, global = true, action = ArgAction::Count)]
    verbose: u8,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    #[command(flatten)]
    Calib(calib_cmds::CalibCommand),
    #[command(flatten)]
    Pipeline(pipeline_cmds::PipelineCommand),
    /// Record mimu/<instance>/corrected into an MCAP file (sensor_msgs/msg/Imu, CDR)
    /// that the MCAP tools and ROS 2 tooling read.
    #[command(after_help = mcap_record_cmd::MCAP_RECORD_EXAMPLES)]
    Record(mcap_record_cmd::McapRecordArgs),
    /// Allan deviation of a static raw log: white noise, bias instability and rate
    /// random walk of each axis (SI, as Kalibr takes them, and deg/sqrt(h), deg/h).
    #[command(after_help = noise_cmd::EXAMPLES)]
    Noise(noise_cmd::NoiseArgs),
    /// Export coefficients and noise figures: Kalibr's imu.yaml, plain JSON.
    #[command(after_help = export_cmd::EXAMPLES)]
    Export(export_cmd::ExportArgs),
    /// Measure what compensation costs against memcpy, the relay chain and loss-free throughput.
    Bench(bench_cmd::BenchArgs),
    /// Send the simulated unit's raw samples as UDP datagrams (a stand-in for a sensor
    /// board feeding `mimu publish --udp`).
    #[command(after_help = udp_cmd::EXAMPLES)]
    SendUdp(udp_cmd::SendUdpArgs),
    /// Print the version, the CPU and its SIMD features, the kernel build it dispatches
    /// to, the memory-lock limit and the room in /dev/shm.
    Info(info_cmd::InfoArgs),
    /// Carry an instance's streams to another host over Zenoh (--export on the sending
    /// host, --import on the receiving one).
    #[cfg(feature = "bridge")]
    #[command(after_help = bridge_cmd::EXAMPLES)]
    Bridge(Box<bridge_cmd::BridgeArgs>),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    logging::init(cli.verbose);
    let result: anyhow::Result<ExitCode> = match cli.command {
        Command::Calib(c) => calib_cmds::run(c).map(|()| ExitCode::SUCCESS),
        Command::Pipeline(c) => pipeline_cmds::run(c),
        Command::Record(c) => mcap_record_cmd::run(c),
        Command::Noise(c) => noise_cmd::run(c).map(|()| ExitCode::SUCCESS),
        Command::Export(c) => export_cmd::run(c).map(|()| ExitCode::SUCCESS),
        Command::Bench(c) => bench_cmd::run_bench(c).map(|()| ExitCode::SUCCESS),
        Command::SendUdp(c) => udp_cmd::run(c).map(|()| ExitCode::SUCCESS),
        Command::Info(c) => info_cmd::run(c).map(|()| ExitCode::SUCCESS),
        #[cfg(feature = "bridge")]
        Command::Bridge(c) => bridge_cmd::run(*c),
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {}", error_chain::render(&e));
            ExitCode::from(exit::ERROR)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::Cli;
    use clap::CommandFactory;

    #[test]
    fn the_command_line_is_consistent() {
        Cli::command().debug_assert();
    }
}
