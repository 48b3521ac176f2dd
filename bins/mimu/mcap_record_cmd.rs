//! `mimu record`: the corrected stream of an instance into an MCAP file
//! (`sensor_msgs/msg/Imu`, CDR; docs/formats.md §7). Parsing and printing only; the
//! recording is `mimu::pipeline::recorder::record`.

use crate::exit;
use crate::outputs;
use clap::Args;
use mimu::pipeline::recorder::{
    record, ChunkCompression, RecordConfig, RecordProgress, DEFAULT_FRAME_ID,
};
use mimu::pipeline::summary::{self, StreamFaults};
use mimu::pipeline::{signals, WaitMode};
use std::io::IsTerminal;
use std::path::PathBuf;
use std::process::ExitCode;

pub const MCAP_RECORD_EXAMPLES: &str = "Examples:
  mimu record -o run.mcap                          # instance mimu, until the end of the stream or Ctrl-C
  mimu record --instance rig -o rig.mcap --summary record.json
  mimu record -o run.mcap --frame-id imu_link --allow-loss
  mimu record -o run.mcap --raw                    # the raw stream too, on /mimu/<instance>/imu_raw
  mimu record -o run.mcap --compression lz4        # lz4 chunks (default zstd, as rosbag2 writes)

Start it before the publisher: samples sent before it subscribes are not in the file
(its summary says the first sequence number it saw). Each sample is one
sensor_msgs/msg/Imu message on /mimu/<instance>/imu; a flagged sample has -1 in element 0
of its gyro or accel covariance (docs/formats.md §7). With --raw the uncompensated outputs
go on /mimu/<instance>/imu_raw, scaled nominally (°/s × π/180, g × 9.80665).
Exit codes: 0 every sample recorded; 1 error; 2 bad command line; 3 samples lost before
they reached the recorder, messages out of order, or a relay stream in raw units
(see --allow-loss).";

/// `mimu record`.
#[derive(Args)]
pub struct McapRecordArgs {
    /// Instance name: records mimu/<instance>/corrected.
    #[arg(long, default_value = "mimu")]
    instance: String,
    /// The MCAP file to write (created or truncated).
    #[arg(short, long, value_name = "FILE.mcap", value_parser = outputs::output_file)]
    output: PathBuf,
    /// header.frame_id of every message.
    #[arg(long, default_value = DEFAULT_FRAME_ID)]
    frame_id: String,
    /// event (block on the corrected event), spin (busy-poll) or yield (poll with
    /// sched_yield).
    #[arg(long, default_value = "event")]
    wait: WaitMode,
    /// Write the final report as JSON here.
    #[arg(long, value_parser = outputs::output_file)]
    summary: Option<PathBuf>,
    /// Chunk compression: none, zstd (rosbag2's default MCAP writer setting: zstd at
    /// the default level) or lz4.
    #[arg(long, default_value = "zstd")]
    compression: ChunkCompression,
    /// Record the raw stream too (uncompensated, scaled nominally to rad/s and m/s²),
    /// on /mimu/<instance>/imu_raw.
    #[arg(long)]
    raw: bool,
    /// Exit 0 even when samples were lost (they are still reported); a stream with
    /// refused messages, a lost publisher or two publishers still exits 3.
    #[arg(long)]
    allow_loss: bool,
}

/// Run `mimu record`.
pub fn run(args: McapRecordArgs) -> anyhow::Result<ExitCode> {
    signals::install();
    let cfg = RecordConfig {
        instance: args.instance,
        output: args.output,
        frame_id: args.frame_id,
        wait: args.wait,
        raw: args.raw,
        compression: args.compression,
    };
    let terminal = std::io::stderr().is_terminal();
    let s = record(&cfg, |p: &RecordProgress| {
        if terminal {
            eprintln!("[{:>7.1} s] {} messages", p.elapsed_s, p.messages);
        }
    })?;
    if let Some(p) = &args.summary {
        summary::write(p, &s)?;
    }
    println!(
        "recorded {} messages on {} into {} ({} bytes, {:.0} samples/s){}",
        s.channel.messages_written,
        s.topic,
        s.output.display(),
        s.file_bytes,
        s.samples_per_s,
        if s.channel.end_of_stream_seen {
            ""
        } else {
            "; stopped before the end of the stream"
        }
    );
    if let Some(r) = &s.raw {
        println!(
            "recorded {} raw messages on {}",
            r.channel.messages_written, r.topic
        );
    }
    let faults = s.faults();
    for f in &faults {
        eprintln!("warning: {f}");
    }
    Ok(exit::of_stream(
        !faults.is_empty(),
        s.untrusted(),
        args.allow_loss,
    ))
}
