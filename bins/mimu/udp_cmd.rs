//! `mimu send-udp`: a stand-in for a sensor board, sending the simulated unit's raw
//! samples as the documented datagrams (for `mimu publish --udp`).

use crate::values;
use clap::Args;
use mimu::io::udp::{MAX_SAMPLES, MTU_SAMPLES};
use mimu::pipeline::udp_send::{send_simulated, SendPlan};

/// `mimu send-udp`.
#[derive(Args)]
pub struct SendUdpArgs {
    /// Where to send: ADDR:PORT (the address `mimu publish --udp` listens on).
    #[arg(long, value_name = "ADDR:PORT", value_parser = addr_port)]
    to: String,
    /// Samples per second, Hz (≥ 1).
    #[arg(long, default_value = "1000", value_parser = values::rate_hz, allow_negative_numbers = true)]
    rate_hz: f64,
    /// Samples in all.
    #[arg(long, default_value = "10000", value_parser = values::count, allow_negative_numbers = true)]
    samples: u64,
    /// Samples per datagram (1 ..= 2046; 45 fill an Ethernet frame).
    #[arg(long, default_value_t = MTU_SAMPLES, value_parser = per_datagram)]
    per_datagram: usize,
    /// Leave out every n-th datagram (numbered, not sent): induced loss for tests.
    #[arg(long, value_parser = values::count, allow_negative_numbers = true)]
    drop_every: Option<u64>,
    /// Seed of the simulated sensor noise.
    #[arg(long, default_value = "1", value_parser = values::seed, allow_negative_numbers = true)]
    seed: u64,
}

/// Examples of `mimu send-udp --help`.
pub const EXAMPLES: &str = "Examples:
  mimu publish --udp 127.0.0.1:5600 &               # terminal 1 (then compensate, monitor)
  mimu send-udp --to 127.0.0.1:5600 --rate-hz 1000 --samples 10000
  mimu send-udp --to 127.0.0.1:5600 --drop-every 10  # lose every 10th datagram on purpose

Exit codes: 0 sent; 1 error (address, socket); 2 bad command line.";

/// An `ADDR:PORT` (host name, IPv4, or `[IPv6]`) with a port in 0 ..= 65535: anything
/// else is a usage error (exit 2), before any socket is opened.
pub fn addr_port(s: &str) -> Result<String, String> {
    let Some((host, port)) = s.rsplit_once(':') else {
        return Err(format!("`{s}` is not ADDR:PORT"));
    };
    if host.is_empty() {
        return Err(format!("`{s}`: the address before `:` is empty"));
    }
    match port.parse::<u16>() {
        Ok(_) => Ok(s.to_string()),
        Err(_) => Err(format!(
            "`{s}`: port `{port}` is not a number in 0 ..= 65535"
        )),
    }
}

fn per_datagram(s: &str) -> Result<usize, String> {
    match values::count(s)? as usize {
        n @ 1..=MAX_SAMPLES => Ok(n),
        n => Err(format!("must be 1 ..= {MAX_SAMPLES} samples, got {n}")),
    }
}

/// Run `mimu send-udp`.
pub fn run(args: SendUdpArgs) -> anyhow::Result<()> {
    if args.rate_hz < 1.0 {
        anyhow::bail!("--rate-hz must be at least 1 Hz for a paced sender");
    }
    mimu::pipeline::signals::install();
    let plan = SendPlan {
        rate_hz: args.rate_hz,
        samples: args.samples,
        per_datagram: args.per_datagram,
        drop_every: args.drop_every,
        seed: args.seed,
    };
    let s = send_simulated(&args.to, &plan)?;
    println!(
        "sent {} samples in {} datagrams to {} (end marker included); left out {} datagrams \
         ({} samples)",
        s.samples_sent, s.datagrams_sent, args.to, s.datagrams_dropped, s.samples_dropped
    );
    Ok(())
}
