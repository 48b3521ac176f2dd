//! `mimu`: the command line. Each subcommand parses its arguments, builds a config and
//! calls the library; no logic lives here.

use clap::{Parser, Subcommand};

// Each group of subcommands lives in its own file: `Args` structs and a `run`.
mod bench_cmd;
mod calib_cmds; // simulate, calibrate, verify
mod parse; // value parsers of quantity flags
mod pipeline_cmds; // publish, compensate, monitor, run

/// Calibrate a MIMU with the direct model x = K N + b and compensate its output in
/// real time over iceoryx2 shared memory.
#[derive(Parser)]
#[command(name = "mimu", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    #[command(flatten)]
    Calib(calib_cmds::CalibCommand),
    #[command(flatten)]
    Pipeline(pipeline_cmds::PipelineCommand),
    /// Measure what compensation costs against memcpy, the relay chain and loss-free throughput.
    Bench(bench_cmd::BenchArgs),
    /// Print the build's version and the CPU features the kernels will use.
    Info,
}

fn main() -> std::process::ExitCode {
    let cli = Cli::parse();
    let result: anyhow::Result<std::process::ExitCode> = match cli.command {
        Command::Calib(c) => calib_cmds::run(c).map(|_| std::process::ExitCode::SUCCESS),
        Command::Pipeline(c) => pipeline_cmds::run(c),
        Command::Bench(c) => bench_cmd::run_bench(c).map(|_| std::process::ExitCode::SUCCESS),
        Command::Info => {
            println!("mimu {}", env!("CARGO_PKG_VERSION"));
            Ok(std::process::ExitCode::SUCCESS)
        }
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}
