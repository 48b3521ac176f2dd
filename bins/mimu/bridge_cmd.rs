//! `mimu bridge` (cargo feature `bridge`): an instance's streams across hosts over
//! Zenoh, and `mimu bridge probe`, the Zenoh-only latency baseline. Parsing and
//! printing only; the work is `mimu::bridge`.

use crate::{exit, outputs, values};
use clap::{ArgAction, ArgGroup, Args, Subcommand};
use mimu::bridge::probe::{self, ProbeReceiveConfig, ProbeSendConfig};
use mimu::bridge::{self, ExportConfig, ImportConfig, Mode, StreamKind, ZenohOptions};
use mimu::pipeline::summary::{self, StreamFaults};
use mimu::pipeline::{signals, Pacing, WaitMode};
use serde::Serialize;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

pub const EXAMPLES: &str = "Examples:
  # sending host (publisher and compensator of instance rig run here)
  mimu bridge --instance rig --export corrected,raw --listen tcp/0.0.0.0:7447
  # receiving host, then `mimu monitor --instance rig` there as usual
  mimu bridge --instance rig --import corrected,raw --connect tcp/192.168.1.10:7447

  mimu bridge --instance rig --export corrected                  # peer to peer, found by multicast scouting on the LAN
  mimu bridge --instance rig --import corrected --mode client --connect tcp/router.lab:7447
  mimu bridge --instance rig --export corrected --zenoh-config zenoh-tls.json5 --listen tls/0.0.0.0:7447
  mimu bridge --instance rig --import corrected --zenoh-config zenoh-tls.json5 --connect tls/host-a.lab:7447 --connect-timeout 30
  mimu bridge --instance b --remote-instance a --import corrected,raw --connect tcp/127.0.0.1:7447 --report import.json
  mimu bridge probe --receive --instance p --listen tcp/0.0.0.0:7450 --report probe.json
  mimu bridge probe --send --instance p --connect tcp/192.168.1.20:7450 --rate-hz 10000 --batch 1 --duration 10

Key expressions: mimu/<instance>/corrected and mimu/<instance>/raw; each message is one batch,
packed: its header, then each array's first `count` elements (corrected 128 + 33 B per sample,
161 B for 1; raw 64 + 32 B, 36 with temperature; 1024 samples = the whole batch), never
re-encoded.
Start order does not matter: the importer waits for its local subscribers (the monitor,
--wait-subscribers), the exporter for the importer, and `mimu publish` (--wait-subscribers 2:
the compensator and the exporter) for the exporter. Import raw too when the remote monitor
checks against its f64 reference (its default), or run that monitor with --verify-every 0.
TLS and user/password authentication: Zenoh's own JSON5 file (--zenoh-config), see
docs/pipeline.md, \"Across hosts\". Congestion control is Block: nothing is dropped silently
on the way. While Zenoh cannot send, the exporter's puts fill Zenoh's queue, sized to hold
--stall-budget-ms (250 ms) of the stream at --rate-hz × --batch (10 kHz × 1: 13 batches of
64 KiB; at most 16); a longer stall backs up into the exporter's iceoryx2 queue (1024
messages: 100 ms at 10 kHz × 1), then the compensator counts what it could not deliver to
`bridge (pid N)`.
Exit codes: 0 every message forwarded and accounted for; 1 error; 2 bad command line; 3
samples lost, out of order, or undelivered (see --allow-loss), or messages refused (wrong
key, size or header) or a stream cut short (its publisher died, or the exporter went): 3 even
with --allow-loss.";

pub const PROBE_EXAMPLES: &str = "Examples:
  mimu bridge probe --receive --instance p --no-scouting --listen tcp/127.0.0.1:7450 --report probe.json
  mimu bridge probe --send --instance p --no-scouting --connect tcp/127.0.0.1:7450 --rate-hz 10000 --batch 1 --duration 5
  mimu bridge probe --send --instance p --rate-hz 1000000 --batch 1024 --samples 4000000 --pacing burst

The sender puts corrected batches packed as the bridge does (128 + 33 B per sample) on
mimu/<instance>/probe with the bridge's settings (Block, not express); the receiver records
receipt − put time per sample (the monitor's end-to-end latency without iceoryx2, the
compensator and the bridge) and accounts for every sequence number. Across hosts the two clocks must be synchronised.
Exit codes: 0 clean; 1 error; 2 bad command line; 3 samples lost or refused.";

/// How to reach the other end (shared by the bridge and the probe).
#[derive(Args, Clone)]
pub struct ZenohArgs {
    /// Listen on this Zenoh endpoint (repeatable): tcp/ADDR:PORT or tls/ADDR:PORT.
    #[arg(long, value_name = "ENDPOINT", action = ArgAction::Append)]
    listen: Vec<String>,
    /// Connect to this Zenoh endpoint (repeatable): the other bridge in peer mode, the
    /// router in client mode.
    #[arg(long, value_name = "ENDPOINT", action = ArgAction::Append)]
    connect: Vec<String>,
    /// peer (default: peer to peer, multicast scouting on) or client (of a Zenoh router).
    #[arg(long, value_parser = parse_mode)]
    mode: Option<Mode>,
    /// Turn Zenoh's multicast scouting off (then --listen/--connect say where to go).
    #[arg(long)]
    no_scouting: bool,
    /// Zenoh's own JSON5 configuration file (TLS certificates, usrpwd authentication,
    /// lease, buffers); the flags above override its mode, endpoints and scouting.
    #[arg(long, value_name = "FILE")]
    zenoh_config: Option<PathBuf>,
    /// Exit 1 when no --connect endpoint has accepted this end within this many seconds
    /// (the other end absent, or refusing this end's certificate or password); 0: one
    /// attempt [default: retry for ever, so the two ends start in any order].
    #[arg(long, value_name = "SECONDS", value_parser = values::seconds, allow_negative_numbers = true)]
    connect_timeout: Option<Duration>,
}

fn parse_mode(s: &str) -> Result<Mode, String> {
    s.parse()
}

impl ZenohArgs {
    fn options(&self) -> ZenohOptions {
        ZenohOptions {
            mode: self.mode,
            listen: self.listen.clone(),
            connect: self.connect.clone(),
            no_scouting: self.no_scouting,
            config_file: self.zenoh_config.clone(),
            connect_timeout: self.connect_timeout,
        }
    }
}

/// `mimu bridge`.
#[derive(Args)]
#[command(args_conflicts_with_subcommands = true, subcommand_negates_reqs = true)]
#[command(group(ArgGroup::new("direction").args(["export", "import"]).required(true)))]
pub struct BridgeArgs {
    #[command(subcommand)]
    probe: Option<BridgeSub>,
    /// Instance name: the local services mimu/<instance>/{corrected,raw}.
    #[arg(long, default_value = "mimu")]
    instance: String,
    /// Forward these local streams to Zenoh: corrected, raw, or both (corrected,raw or
    /// repeated).
    #[arg(long, value_name = "STREAMS", value_delimiter = ',', action = ArgAction::Append, value_parser = parse_stream)]
    export: Vec<StreamKind>,
    /// Publish these streams from Zenoh on the local instance: corrected, raw, or both.
    #[arg(long, value_name = "STREAMS", value_delimiter = ',', action = ArgAction::Append, value_parser = parse_stream, conflicts_with = "export")]
    import: Vec<StreamKind>,
    /// With --import: the instance in the key expressions (mimu/<remote>/…), to import
    /// instance a as the local instance b [default: --instance].
    #[arg(long, value_name = "R", requires = "import")]
    remote_instance: Option<String>,
    #[command(flatten)]
    zenoh: ZenohArgs,
    /// Pin to this core (default: not pinned; the bridge blocks between messages).
    #[arg(long, visible_alias = "cpu", value_parser = values::core)]
    core: Option<usize>,
    /// How to wait for the next message: event (block), spin or yield (poll).
    #[arg(long, default_value = "event")]
    wait: WaitMode,
    /// With --import: local subscribers to wait for on each imported service before
    /// subscribing on Zenoh (the monitor; 0: none).
    #[arg(long, default_value = "1", value_parser = values::count, allow_negative_numbers = true, requires = "import")]
    wait_subscribers: u64,
    /// With --import: give up waiting for them after this many seconds (exit 1).
    #[arg(long, value_parser = values::seconds, allow_negative_numbers = true, requires = "import")]
    wait_timeout: Option<Duration>,
    /// Keep running after the end of the streams.
    #[arg(long)]
    keep_running: bool,
    /// Write the final report as JSON here.
    #[arg(long, visible_alias = "summary", value_parser = outputs::output_file)]
    report: Option<PathBuf>,
    /// Print no report (it still goes to --report).
    #[arg(long)]
    quiet: bool,
    /// Exit 0 even when samples were lost (still reported); refused messages still exit 3.
    #[arg(long)]
    allow_loss: bool,
    /// With --export: how long, ms, Zenoh may be unable to send (the link, the importer or
    /// Zenoh's threads held up) before a put blocks; sizes Zenoh's queue from --rate-hz and
    /// --batch (at most 16 batches of 64 KiB: a warning says when that is short of it).
    #[arg(long, value_name = "MS", default_value = "250", value_parser = stall_budget_ms)]
    stall_budget_ms: Duration,
    /// With --export: the stream's samples per second the queue is sized for (0: unpaced,
    /// the largest queue).
    #[arg(long, default_value = "10000", value_parser = values::rate_hz, allow_negative_numbers = true)]
    rate_hz: f64,
    /// With --export: the stream's samples per message the queue is sized for.
    #[arg(long, default_value = "1", value_parser = values::batch_size, allow_negative_numbers = true)]
    batch: usize,
}

/// A stall budget in whole milliseconds, 1 ..= 60 000.
fn stall_budget_ms(s: &str) -> Result<Duration, String> {
    match s.trim().parse::<u64>() {
        Ok(ms @ 1..=60_000) => Ok(Duration::from_millis(ms)),
        _ => Err(format!(
            "{s:?} is not a stall budget: whole milliseconds, 1 ..= 60000"
        )),
    }
}

fn parse_stream(s: &str) -> Result<StreamKind, String> {
    s.parse()
        .map_err(|e: bridge::ParseStreamError| e.to_string())
}

#[derive(Subcommand)]
pub enum BridgeSub {
    /// The Zenoh-only baseline: the same bytes at the same rate and batch over a plain
    /// Zenoh put → subscriber, latency per sample into an HdrHistogram.
    #[command(after_help = PROBE_EXAMPLES)]
    Probe(ProbeArgs),
}

/// `mimu bridge probe`.
#[derive(Args)]
#[command(group(ArgGroup::new("side").args(["send", "receive"]).required(true)))]
pub struct ProbeArgs {
    /// Send the probe stream.
    #[arg(long)]
    send: bool,
    /// Receive it (start this first), until the sender's end marker.
    #[arg(long, conflicts_with = "send")]
    receive: bool,
    /// Instance name in the key mimu/<instance>/probe.
    #[arg(long, default_value = "mimu")]
    instance: String,
    #[command(flatten)]
    zenoh: ZenohArgs,
    /// With --send: samples per second, Hz (0: as fast as possible).
    #[arg(long, default_value = "10000", value_parser = values::rate_hz, allow_negative_numbers = true)]
    rate_hz: f64,
    /// With --send: samples per message (1 ..= 1024).
    #[arg(long, default_value = "1", value_parser = values::batch_size, allow_negative_numbers = true)]
    batch: usize,
    /// With --send: samples in all (the first limit reached ends the stream).
    #[arg(long, value_parser = values::count, allow_negative_numbers = true)]
    samples: Option<u64>,
    /// With --send: seconds to stream [default: 10 unless --samples].
    #[arg(long, value_parser = values::seconds, allow_negative_numbers = true)]
    duration: Option<Duration>,
    /// With --send: auto, sleep, spin, yield or burst (as `mimu publish`).
    #[arg(long, default_value = "auto")]
    pacing: Pacing,
    /// With --receive: event (block), spin or yield.
    #[arg(long, default_value = "event")]
    wait: WaitMode,
    /// Pin to this core.
    #[arg(long, visible_alias = "cpu", value_parser = values::core)]
    core: Option<usize>,
    /// Write the report (with the latency percentiles, ns) as JSON here.
    #[arg(long, visible_alias = "summary", value_parser = outputs::output_file)]
    report: Option<PathBuf>,
    /// Print no report.
    #[arg(long)]
    quiet: bool,
}

/// An importer's flag given with --export: said on stderr, exit code 2 (clap's
/// `requires` does not see the other side's absence here, both being in one required
/// group, so the import-only flags are checked by hand).
fn import_flags_on_export(args: &BridgeArgs) -> Option<ExitCode> {
    if args.export.is_empty() {
        return None;
    }
    for (given, flag) in [
        (args.remote_instance.is_some(), "--remote-instance"),
        (args.wait_timeout.is_some(), "--wait-timeout"),
    ] {
        if given {
            eprintln!("error: {flag} is for the importer: use it with --import, not --export");
            return Some(ExitCode::from(2));
        }
    }
    None
}

/// Run `mimu bridge …`.
pub fn run(args: BridgeArgs) -> anyhow::Result<ExitCode> {
    signals::install();
    if let Some(BridgeSub::Probe(p)) = args.probe {
        return run_probe(p);
    }
    if let Some(code) = import_flags_on_export(&args) {
        return Ok(code);
    }
    let zenoh = args.zenoh.options();
    // As the roles: before any shared memory is mapped, so every later mapping (the
    // iceoryx2 segments, Zenoh's buffers) is faulted in at creation.
    let lock = mimu::pipeline::memory::lock_all();
    if let Some(w) = lock.warning() {
        tracing::warn!("{w}");
    }
    let explain = |e| zenoh.explain(e);
    let mut s = if !args.export.is_empty() {
        bridge::export(&ExportConfig {
            instance: args.instance.clone(),
            streams: args.export.clone(),
            zenoh: zenoh.clone(),
            core: args.core,
            wait: args.wait,
            exit_on_end: !args.keep_running,
            stall_budget: args.stall_budget_ms,
            rate_hz: args.rate_hz,
            batch: args.batch,
        })
        .map_err(explain)?
    } else {
        bridge::import(&ImportConfig {
            instance: args.instance.clone(),
            remote_instance: args.remote_instance.clone(),
            streams: args.import.clone(),
            zenoh: zenoh.clone(),
            core: args.core,
            wait: args.wait,
            wait_subscribers: args.wait_subscribers as usize,
            wait_timeout: args.wait_timeout,
            exit_on_end: !args.keep_running,
        })
        .map_err(explain)?
    };
    s.memory_locked = lock.is_locked();
    finish(
        &s,
        s.text(),
        args.report.as_deref(),
        args.quiet,
        args.allow_loss,
    )
}

fn run_probe(p: ProbeArgs) -> anyhow::Result<ExitCode> {
    let zenoh = p.zenoh.options();
    let s = if p.send {
        probe::send(&ProbeSendConfig {
            instance: p.instance.clone(),
            zenoh,
            rate_hz: p.rate_hz,
            batch: p.batch,
            samples: p.samples,
            duration: p
                .duration
                .or(p.samples.is_none().then_some(Duration::from_secs(10))),
            pacing: p.pacing,
            core: p.core,
        })?
    } else {
        probe::receive(&ProbeReceiveConfig {
            instance: p.instance.clone(),
            zenoh,
            wait: p.wait,
            core: p.core,
        })?
    };
    finish(&s, s.text(), p.report.as_deref(), p.quiet, false)
}

fn finish<S: Serialize + StreamFaults>(
    s: &S,
    text: String,
    report: Option<&std::path::Path>,
    quiet: bool,
    allow_loss: bool,
) -> anyhow::Result<ExitCode> {
    if let Some(path) = report {
        summary::write(path, s)?;
    }
    if !quiet {
        print!("{text}");
        if !text.ends_with('\n') {
            println!();
        }
    }
    let faults = s.faults();
    for f in &faults {
        eprintln!("warning: {f}");
    }
    Ok(exit::of_stream(
        !faults.is_empty(),
        s.untrusted(),
        allow_loss,
    ))
}
