//! The run report: the JSON of docs/formats.md §4 (`mimu run --report PATH`) and the
//! side-by-side table `mimu run` prints. Formatting only; nothing here prints.

use crate::json_float;
use crate::pipeline::delivery::SubscriberDelivery;
use crate::pipeline::histograms::TAGS;
use crate::pipeline::memory::MemoryTrace;
use crate::pipeline::run::reading::{self, MACHINE_P99_FACTOR};
use crate::pipeline::run::verdict::{self, MedianCi};
use crate::pipeline::run::{ChainSummary, RunOutcome};
use crate::pipeline::summary::{CompensatorSummary, MonitorSummary, PublisherSummary};
use serde_json::{json, Map, Value};
use std::fmt::Write;
use std::path::Path;

/// The JSON of one chain: the keys of docs/formats.md §4 and further detail.
pub fn chain_json(c: &ChainSummary) -> Value {
    let lat = c.latency_ns();
    let (k50, k99, kmax) = c.kernel_ns_per_sample();
    let m = &c.monitor;
    let stage = |tag: &str| {
        let p = c.percentiles(tag);
        json!({ "p50": p.p50, "p99": p.p99, "p999": p.p999, "max": p.max })
    };
    let mut j = json!({
        "samples_published": c.samples_published(),
        "samples_received": c.samples_received(),
        "samples_lost": c.samples_lost(),
        "kernel_ns_per_sample": { "p50": k50, "p99": k99, "max": kmax },
        "latency_ns": { "p50": lat.p50, "p99": lat.p99, "p999": lat.p999, "max": lat.max },
        "max_abs_error_vs_reference": {
            "gyro_rad_s": json_float::value(m.max_abs_error_vs_reference.gyro_rad_s),
            "accel_m_s2": json_float::value(m.max_abs_error_vs_reference.accel_m_s2),
        },
        "max_error_f32_eps": json_float::value(m.max_error_f32_eps),
        "verified_samples": m.verified_samples,
        "mismatched_samples": m.mismatched_samples,
        "unverified_samples": m.unverified_samples,
        "gaps": m.gaps,
        "undelivered_messages": {
            "raw": c.publisher.undelivered_messages,
            "corrected": c.compensator.undelivered_messages,
        },
        "undelivered_by_subscriber": {
            "raw": c.publisher.undelivered_by_subscriber,
            "corrected": c.compensator.undelivered_by_subscriber,
        },
        "flagged_samples": c.compensator.flagged_samples,
        "stages_ns": {
            "publish_to_compensator": stage("publish_to_compensator_ns"),
            "in_compensator": stage("compensator_ns"),
            "compensator_to_monitor": stage("compensator_to_monitor_ns"),
        },
    });
    if let (Value::Object(j), Value::Object(more)) = (&mut j, chain_context_json(c)) {
        j.extend(more);
    }
    j
}

/// The settings and the load of one chain: the rest of [`chain_json`].
fn chain_context_json(c: &ChainSummary) -> Value {
    json!({
        "timer_overhead_ns": c.compensator.timer_overhead_ns,
        "timer": c.compensator.timer_source,
        "isa": c.compensator.isa,
        "rate_hz": c.config.rate_hz,
        "batch": c.config.batch,
        "pacing": c.publisher.pacing,
        "late_batches": c.publisher.late_batches,
        "max_late_ns": c.publisher.max_late_ns,
        "catch_up_pauses": c.publisher.catch_up_pauses,
        "cores": {
            "publisher": c.config.cores.publisher,
            "compensator": c.config.cores.compensator,
            "monitor": c.config.cores.monitor,
        },
        "wait": {
            "compensator": c.compensator.wait,
            "monitor": c.monitor_wait.as_str(),
        },
        "interrupted": c.interrupted,
        "leftover_shm_files": c.leftover_files,
        "memory_kib": memory_json(c),
        "memory_locked": {
            "publisher": c.publisher.memory_locked,
            "compensator": c.compensator.memory_locked,
            "monitor": c.monitor.memory_locked,
        },
        "wall_s": c.wall_s,
        "compensator_busy_fraction": c.compensator_busy_fraction(),
        "kernel_busy_fraction": c.kernel_busy_fraction(),
        "compensator_load_ns": {
            "busy": c.monitor.compensator_load.busy_ns,
            "kernel": c.monitor.compensator_load.kernel_ns,
            "streaming": c.monitor.compensator_load.span_ns(),
            "batches": c.monitor.compensator_load.batches,
        },
        "kernel_us_per_batch_p50": reading::share(c, None).kernel_us_per_batch,
        "stream_s": c.config.duration.map(|d| d.as_secs_f64()),
        "compensator_idle_gaps": c.compensator.idle_gaps.as_ref().map(gaps_json),
        "monitor_idle_gaps": c.monitor.idle_gaps.as_ref().map(gaps_json),
        "rounds": c.rounds,
    })
}

fn ci_json(r: &MedianCi) -> Value {
    json!({
        "median": r.median,
        "ci95_low": r.lo,
        "ci95_high": r.hi,
        "messages": r.n,
        "blocks": r.blocks,
    })
}

fn gaps_json(g: &crate::pipeline::paired::GapCounts) -> Value {
    json!({
        "gaps": g.gaps,
        "gap_ns": g.gap_ns,
        "max_gap_ns": g.max_gap_ns,
        "observed_ns": g.observed_ns,
        "share": g.share(),
        "threshold_ns": crate::pipeline::paired::GAP_THRESHOLD_NS,
    })
}

/// The paired kernel costs (`paired`): per method (relay included), its cost ÷
/// direct's on the same messages and its median time per sample, pooled over the
/// run's chains.
fn paired_json(outcome: &RunOutcome) -> Value {
    let times = verdict::all_times(outcome);
    let blocks = verdict::all_blocks(outcome);
    let mut methods = Map::new();
    for m in crate::kernel::Method::ALL {
        let ratio = verdict::paired_ci(&blocks, m, crate::kernel::Method::Direct);
        let Some(ns) = verdict::paired_ns_per_sample(&times, m) else {
            continue;
        };
        methods.insert(
            m.as_str().into(),
            json!({ "vs_direct": ratio.as_ref().map(ci_json), "ns_per_sample_p50": ns }),
        );
    }
    json!({
        "methods": methods,
        "interval": format!(
            "95 % block bootstrap of the pooled median: blocks are the turns, one chain in one round (or runs of {} consecutive messages within each turn when there are fewer than {}), {} resamples, seed {}, 2.5 % and 97.5 % quantiles",
            verdict::BLOCK_MESSAGES,
            verdict::MIN_BLOCKS,
            verdict::BOOTSTRAP_RESAMPLES,
            verdict::BOOTSTRAP_SEED
        ),
        "order": "every method on each message after the served one was sent, order rotated by one per message",
    })
}

/// A method's chain with its figures against the relay baseline (`vs_relay`).
fn method_json(c: &ChainSummary, relay: Option<&ChainSummary>) -> Value {
    let mut j = chain_json(c);
    if relay.is_some() {
        let s = reading::share(c, relay);
        j["vs_relay"] = json!({
            "latency_p50_over_relay_ns": s.p50_over_relay_ns,
            "kernel_us_per_message_over_relay": s.kernel_us_over_relay,
            "p50_explained_by_kernel": s.p50_explained_by_kernel(),
            "latency_p99_over_relay_ratio": s.p99_over_relay,
            "p99_within_machine_noise": s.p99_is_machine(),
            "in_compensator_p99_over_relay_ratio": s.own_p99_over_relay(),
            "p99_is_waiting_for_a_core": s.tail_is_waiting(),
            "machine_noise_factor": MACHINE_P99_FACTOR,
        });
    }
    j
}

/// Resident memory of each role: the warm reading, the last, the growth between them
/// (total and anonymous) and the largest, KiB.
fn memory_json(c: &ChainSummary) -> Value {
    let mut roles = Map::new();
    for (role, t) in &c.memory {
        roles.insert(
            role.clone(),
            json!({
                "warm": t.warm.map(|(_, r)| r),
                "warm_at_s": t.warm.map(|(at, _)| at),
                "last": t.last,
                "last_at_s": t.last_at_s,
                "max_rss_kib": t.max_rss_kib,
                "rss_growth_kib": t.rss_growth_kib(),
                "anon_growth_kib": t.anon_growth_kib(),
                "readings": t.readings,
            }),
        );
    }
    Value::Object(roles)
}

/// The report of a run (docs/formats.md §4), with the relay baseline under
/// `baseline.relay`, the verdict and the latency chart's path (`plot`).
pub fn run_json(outcome: &RunOutcome, duration_s: f64, plot: Option<&Path>) -> Value {
    let relay = outcome.baseline.as_ref();
    let mut methods = Map::new();
    for c in &outcome.chains {
        methods.insert(c.config.method.as_str().to_string(), method_json(c, relay));
    }
    let mut baseline = Map::new();
    if let Some(b) = relay {
        baseline.insert("relay".into(), chain_json(b));
    }
    let first = outcome.chains.first();
    json!({
        "methods": methods,
        "baseline": baseline,
        "reading": verdict::verdict(outcome),
        "verdict": verdict::verdict(outcome),
        "too_busy": verdict::too_busy(outcome),
        "repeated_turns": outcome.repeated,
        "paired": paired_json(outcome),
        "machine_gaps": verdict::machine_gaps(outcome).as_ref().map(gaps_json),
        "monitor_gaps": verdict::monitor_gaps(outcome).as_ref().map(gaps_json),
        "rounds": outcome.rounds,
        "disturbed_share_rule": verdict::DISTURBED_SHARE,
        "plot": plot.map(|p| p.display().to_string()),
        "duration_s": duration_s,
        "stream_s_per_method": outcome.stream_s,
        "wall_s": outcome.wall_s,
        "coefficients": outcome.coeffs_origin,
        "temperature": first.and_then(|c| c.config.thermal),
        "rate_hz": first.map(|c| c.config.rate_hz),
        "batch": first.map(|c| c.config.batch),
        "isa": first.map(|c| c.compensator.isa.clone()),
        "cpus": crate::pipeline::clock::core_count(),
    })
}

/// The simulated unit's temperature as the footer says it.
fn temperature_text(ramp: Option<&crate::pipeline::source::TemperatureRamp>) -> String {
    match ramp {
        None => "constant (no temperature on the wire)".into(),
        Some(r) => format!(
            "the unit warms {} → {} °C and cools back once per table pass, read in steps \
             of {:.4} °C",
            r.start_c, r.peak_c, r.quantum_c
        ),
    }
}

/// One value per role (publisher/compensator/monitor), `-` where not read.
fn memory_cell(c: &ChainSummary, f: impl Fn(&MemoryTrace) -> Option<i64>, unit: f64) -> String {
    ["publisher", "compensator", "monitor"]
        .iter()
        .map(|role| match c.memory.get(*role).and_then(&f) {
            Some(v) if unit > 1.0 => format!("{:.0}", v as f64 / unit),
            Some(v) => v.to_string(),
            None => "-".into(),
        })
        .collect::<Vec<_>>()
        .join("/")
}

fn us(ns: u64) -> String {
    format!("{:.2}", ns as f64 / 1e3)
}

/// Heading of the relay baseline's column.
pub const BASELINE_HEADING: &str = "relay baseline";

fn percent(f: Option<f64>) -> String {
    f.map_or("-".into(), |f| format!("{:.1}", 100.0 * f))
}

/// A table's rows: a name and one cell per chain.
type Rows = Vec<(String, Vec<String>)>;

/// Adds a row of one cell per chain.
struct RowMaker<'a> {
    chains: &'a [&'a ChainSummary],
    rows: Rows,
}

impl RowMaker<'_> {
    fn row(&mut self, name: &str, f: &dyn Fn(&ChainSummary) -> String) {
        let cells = self.chains.iter().map(|c| f(c)).collect();
        self.rows.push((name.to_string(), cells));
    }
}

/// The side-by-side table of a run: one column per method, then the relay baseline's,
/// the footer and the verdict under it.
pub fn run_table(outcome: &RunOutcome) -> String {
    let relay = outcome.baseline.as_ref();
    let chains: Vec<&ChainSummary> = outcome.chains.iter().chain(relay).collect();
    let is_baseline = |c: &ChainSummary| relay.is_some_and(|b| std::ptr::eq(b, c));
    let mut rows = RowMaker {
        chains: &chains,
        rows: Vec::new(),
    };
    cost_rows(&mut rows, outcome);
    count_rows(&mut rows);
    let heads: Vec<&str> = chains
        .iter()
        .map(|c| match is_baseline(c) {
            true => BASELINE_HEADING,
            false => c.config.method.as_str(),
        })
        .collect();
    let mut out = layout(&heads, &rows.rows);
    if let Some(c) = chains.first() {
        footer(&mut out, outcome, c, &chains);
    }
    out.push_str(&verdict::verdict(outcome));
    out.push('\n');
    out
}

/// The kernel, latency, gap and paired rows.
fn cost_rows(rows: &mut RowMaker, outcome: &RunOutcome) {
    rows.row("kernel ns/sample p50", &|c| {
        format!("{:.2}", c.kernel_ns_per_sample().0)
    });
    rows.row("kernel ns/sample p99", &|c| {
        format!("{:.2}", c.kernel_ns_per_sample().1)
    });
    rows.row("kernel µs/message p50", &|c| {
        format!("{:.2}", reading::share(c, None).kernel_us_per_batch)
    });
    rows.row("compensator busy %", &|c| {
        percent(c.compensator_busy_fraction())
    });
    rows.row("kernel busy %", &|c| percent(c.kernel_busy_fraction()));
    rows.row("latency p50 µs (rounds)", &|c| {
        with_spread(c.latency_ns().p50, c, |r| r.latency_p50_ns)
    });
    rows.row("latency p99 µs (rounds)", &|c| {
        with_spread(c.latency_ns().p99, c, |r| r.latency_p99_ns)
    });
    rows.row("p99 µs wait / work / wait", &|c| {
        let s = reading::StagesP99::of(c);
        format!(
            "{:.0} / {:.0} / {:.0}",
            s.to_compensator_us, s.in_compensator_us, s.to_monitor_us
        )
    });
    rows.row("gaps comp. core % / max µs", &|c| {
        gaps_cell(c.compensator.idle_gaps.as_ref())
    });
    rows.row("gaps mon. core % / max µs", &|c| {
        gaps_cell(c.monitor.idle_gaps.as_ref())
    });
    rows.row("publisher late batches", &|c| {
        format!(
            "{} of {}",
            c.publisher.late_batches, c.publisher.messages_published
        )
    });
    rows.row("latency p99.9 µs", &|c| us(c.latency_ns().p999));
    rows.row("latency max µs", &|c| us(c.latency_ns().max));
    comparison_rows(rows, outcome);
}

/// The rows comparing each chain with the relay and with the direct method.
fn comparison_rows(rows: &mut RowMaker, outcome: &RunOutcome) {
    let relay = outcome.baseline.as_ref();
    let is_baseline = |c: &ChainSummary| relay.is_some_and(|b| std::ptr::eq(b, c));
    if relay.is_some() {
        rows.row("p50 over relay µs", &|c| match is_baseline(c) {
            true => "-".into(),
            false => reading::share(c, relay)
                .p50_over_relay_ns
                .map_or("-".into(), |d| format!("{:+.2}", d as f64 / 1e3)),
        });
        rows.row("p99 ÷ relay p99", &|c| match is_baseline(c) {
            true => "-".into(),
            false => reading::share(c, relay)
                .p99_over_relay
                .map_or("-".into(), |r| format!("{r:.2}")),
        });
        rows.row("work p99 ÷ relay's", &|c| match is_baseline(c) {
            true => "-".into(),
            false => reading::share(c, relay)
                .own_p99_over_relay()
                .map_or("-".into(), |r| format!("{r:.2}")),
        });
    }
    let times = verdict::all_times(outcome);
    let blocks = verdict::all_blocks(outcome);
    rows.row("paired cost ÷ direct", &|c| {
        let r = verdict::paired_ci(&blocks, c.config.method, crate::kernel::Method::Direct);
        r.map_or("-".into(), |r| verdict::ratio_text(&r))
    });
    rows.row("paired ns/sample p50", &|c| {
        verdict::paired_ns_per_sample(&times, c.config.method)
            .map_or("-".into(), |v| format!("{v:.2}"))
    });
}

/// The count, accuracy and memory rows.
fn count_rows(rows: &mut RowMaker) {
    rows.row("published", &|c| c.samples_published().to_string());
    rows.row("received", &|c| c.samples_received().to_string());
    rows.row("lost", &|c| c.samples_lost().to_string());
    rows.row("max |err| gyro rad/s", &|c| {
        format!("{:.2e}", c.monitor.max_abs_error_vs_reference.gyro_rad_s)
    });
    rows.row("max |err| accel m/s²", &|c| {
        format!("{:.2e}", c.monitor.max_abs_error_vs_reference.accel_m_s2)
    });
    rows.row("max err / f32 ε·|terms|", &|c| {
        format!("{:.1}", c.monitor.max_error_f32_eps)
    });
    rows.row("RSS MiB pub/comp/mon", &|c| {
        memory_cell(c, |t| Some(t.last.rss_kib as i64), 1024.0)
    });
    rows.row("RSS growth KiB p/c/m", &|c| {
        memory_cell(c, MemoryTrace::rss_growth_kib, 1.0)
    });
}

/// The rows under their column heads, right-aligned.
fn layout(heads: &[&str], rows: &Rows) -> String {
    let name_w = rows.iter().map(|r| r.0.chars().count()).max().unwrap_or(0);
    let col_w: Vec<usize> = (0..heads.len())
        .map(|i| {
            rows.iter()
                .map(|r| r.1[i].chars().count())
                .chain([heads[i].chars().count()])
                .max()
                .unwrap_or(0)
        })
        .collect();
    let mut out = String::new();
    let _ = write!(out, "{:name_w$}", "");
    for (h, w) in heads.iter().zip(&col_w) {
        let _ = write!(out, "  {h:>w$}");
    }
    out.push('\n');
    for (name, cells) in rows {
        let pad = name_w - name.chars().count();
        let _ = write!(out, "{name}{:pad$}", "");
        for (cell, w) in cells.iter().zip(&col_w) {
            let _ = write!(out, "  {cell:>w$}");
        }
        out.push('\n');
    }
    out
}

/// The lines under the table: settings, what the relay and the paired rows are.
fn footer(out: &mut String, outcome: &RunOutcome, c: &ChainSummary, chains: &[&ChainSummary]) {
    let _ =
            writeln!(
            out,
            "{} Hz, batch {}, {} s per chain in {} round(s), the order rotated each round; kernel {} timed by {} (overhead {} ns subtracted); \
             cores: publisher {}, compensator {}, monitor {}; wait: compensator {}, monitor {}; \
             memory locked (p/c/m): {}; coefficients: {}; temperature: {}",
            c.config.rate_hz,
            c.config.batch,
            stream_range(chains),
            outcome.rounds,
            c.compensator.isa,
            c.compensator.timer_source,
            c.compensator.timer_overhead_ns,
            core_name(c.config.cores.publisher),
            core_name(c.config.cores.compensator),
            core_name(c.config.cores.monitor),
            c.compensator.wait,
            c.monitor_wait,
            [c.publisher.memory_locked, c.compensator.memory_locked, c.monitor.memory_locked]
                .map(|l| if l { "yes" } else { "no" })
                .join("/"),
            outcome.coeffs_origin,
            temperature_text(c.config.thermal.as_ref()),
        );
    if outcome.baseline.is_some() {
        out.push_str(
            "relay baseline: the same stream copied, not compensated (IPC and scheduling \
             only); compensator busy: receipt of a raw message to the send of its corrected \
             one, summed over the streaming time; p99 wait / work / wait: each stage of a \
             message's path at its own p99 (raw publish → compensator receipt, receipt → \
             corrected send, send → monitor receipt); work p99: the middle stage's\n",
        );
    }
    if !verdict::all_times(outcome).is_empty() {
        out.push_str(
            "paired: every method also run by each chain's compensator on every message \
             after the served one was sent, order rotated (median ratio, 95 % block-bootstrap \
             interval over the chains' rounds); gaps: a busy-polling role's idle-loop gaps \
             > 50 µs, share of its idle time (the monitor's core is the publisher's too when \
             they share it); latency (rounds): the merged figure, then the lowest and highest \
             round's\n",
        );
    }
}

/// A latency figure with the lowest and highest of its rounds' (`of` picks a round's),
/// µs; the figure alone with fewer than two rounds.
fn with_spread(
    ns: u64,
    c: &ChainSummary,
    of: impl Fn(&crate::pipeline::run::rounds::RoundSummary) -> u64,
) -> String {
    let (lo, hi) = c
        .rounds
        .iter()
        .map(&of)
        .fold((u64::MAX, 0), |(lo, hi), v| (lo.min(v), hi.max(v)));
    match c.rounds.len() {
        0 | 1 => us(ns),
        _ => format!("{} ({}–{})", us(ns), us(lo), us(hi)),
    }
}

/// A role's gaps as the table shows them: share % / longest µs.
fn gaps_cell(g: Option<&crate::pipeline::paired::GapCounts>) -> String {
    match g {
        Some(g) => format!("{} / {:.0}", percent(g.share()), g.max_gap_ns as f64 / 1e3),
        None => "-".into(),
    }
}

/// The monitor's final report: counts, the reference check and a percentile table.
pub fn monitor_table(s: &MonitorSummary) -> String {
    let mut out = format!(
        "method {}: received {} samples, lost {} in {} gaps (largest {}), out of order {}\n\
         verified {} against f64 (mismatched {}, unverified {}): max |err| gyro {:.2e} rad/s, \
         accel {:.2e} m/s² ({:.1} f32 ε of the terms)\n",
        s.method.as_deref().unwrap_or("?"),
        s.samples_received,
        s.samples_lost,
        s.gaps,
        s.largest_gap,
        s.out_of_order_messages,
        s.verified_samples,
        s.mismatched_samples,
        s.unverified_samples,
        s.max_abs_error_vs_reference.gyro_rad_s,
        s.max_abs_error_vs_reference.accel_m_s2,
        s.max_error_f32_eps,
    );
    if s.unverified_samples > 0 {
        out += &format!("unverified by reason: {}\n", s.unverified.describe());
    }
    let load = &s.compensator_load;
    if let (Some(busy), Some(kernel)) = (load.busy_fraction(), load.kernel_fraction()) {
        out.push_str(&format!(
            "compensator busy {:.2} % of {:.3} s streaming (kernel {:.2} %), from {} headers\n",
            100.0 * busy,
            load.span_ns() as f64 / 1e9,
            100.0 * kernel,
            load.batches
        ));
    }
    out.push_str(&format!(
        "{:<28} {:>10} {:>10} {:>10} {:>10} {:>12}\n",
        "histogram", "p50", "p99", "p99.9", "max", "count"
    ));
    for tag in TAGS {
        if let Some(p) = s.histograms.get(tag) {
            out.push_str(&format!(
                "{:<28} {:>10} {:>10} {:>10} {:>10} {:>12}\n",
                tag, p.p50, p.p99, p.p999, p.max, p.count
            ));
        }
    }
    out
}

/// `total`, and who missed how many when anyone did: `1200 (record (pid 7): 1200)`.
fn with_subscribers(total: u64, by: &[SubscriberDelivery]) -> String {
    if by.is_empty() {
        return total.to_string();
    }
    let each: Vec<String> = by
        .iter()
        .map(|s| format!("{}: {}", s.subscriber, s.undelivered_messages))
        .collect();
    format!("{total} ({})", each.join(", "))
}

/// The publisher's final report, one line.
pub fn publisher_line(s: &PublisherSummary) -> String {
    format!(
        "published {} samples in {} messages ({} pacing, {} Hz, batch {}); undelivered \
         messages {}, send failures {}, late batches {} (max {:.1} µs late){}",
        s.samples_published,
        s.messages_published,
        s.pacing,
        s.rate_hz,
        s.batch,
        with_subscribers(s.undelivered_messages, &s.undelivered_by_subscriber),
        s.send_failures,
        s.late_batches,
        s.max_late_ns as f64 / 1e3,
        if s.stopped_by_signal {
            "; stopped by signal"
        } else {
            ""
        },
    )
}

/// The compensator's final report, one line.
pub fn compensator_line(s: &CompensatorSummary) -> String {
    format!(
        "compensated {} samples ({} messages) with {} on {}; raw samples lost before the \
         compensator {} in {} gaps; undelivered corrected messages {}; flagged samples {}{}",
        s.samples_published,
        s.messages_received,
        s.method,
        s.isa,
        s.raw_samples_lost,
        s.raw_gaps,
        with_subscribers(s.undelivered_messages, &s.undelivered_by_subscriber),
        s.flagged_samples,
        if s.stopped_by_signal {
            "; stopped by signal"
        } else {
            ""
        },
    )
}

/// The chains' streaming times, s: `2.4`, or `2.1–2.4` when later chains streamed
/// less after slow start-ups.
fn stream_range(chains: &[&ChainSummary]) -> String {
    let secs = chains
        .iter()
        .filter_map(|c| c.config.duration.map(|d| d.as_secs_f64()));
    let (lo, hi) = secs.fold((f64::INFINITY, 0.0f64), |(lo, hi), s| {
        (lo.min(s), hi.max(s))
    });
    match format!("{lo:.1}") == format!("{hi:.1}") || !lo.is_finite() {
        true => format!("{hi:.1}"),
        false => format!("{lo:.1}–{hi:.1}"),
    }
}

fn core_name(c: Option<usize>) -> String {
    c.map(|c| c.to_string()).unwrap_or_else(|| "any".into())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kernel::Method;
    use crate::pipeline::histograms::HistSet;
    use crate::pipeline::run::ChainConfig;
    use crate::pipeline::summary::MaxAbsError;
    use crate::pipeline::WaitMode;
    use std::path::Path;

    fn chain(method: Method) -> ChainSummary {
        chain_with(method, 1_000, 250)
    }

    /// A chain whose latencies are `step`, 2 `step`, 3 `step`, 4 `step` ns (25 samples
    /// each) and whose kernel takes `kernel_ps` per sample.
    fn chain_with(method: Method, step: u64, kernel_ps: u64) -> ChainSummary {
        let mut set = HistSet::new();
        for v in [step, 2 * step, 3 * step, 4 * step] {
            set.record(crate::pipeline::histograms::E2E, v, 25);
        }
        set.record(crate::pipeline::histograms::KERNEL_PS, kernel_ps, 10);
        let mut load = crate::pipeline::monitor::CompensatorLoad::default();
        for t in [0u64, 1_000] {
            load.note(&crate::wire::CorrectedHeader {
                receive_ns: 10_000 + t,
                done_ns: 10_000 + t + 250,
                compute_ns: 100,
                ..Default::default()
            });
        }
        let histograms = TAGS
            .iter()
            .zip(set.h.iter())
            .map(|(t, h)| (t.to_string(), h.clone()))
            .collect();
        let p = Path::new("/x");
        ChainSummary {
            config: ChainConfig::new(p, "i", method, p, p),
            monitor_wait: WaitMode::Yield,
            publisher: PublisherSummary {
                samples_published: 100,
                ..Default::default()
            },
            compensator: CompensatorSummary {
                isa: "avx2+fma".into(),
                ..Default::default()
            },
            monitor: MonitorSummary {
                samples_received: 97,
                samples_lost: 3,
                max_abs_error_vs_reference: MaxAbsError {
                    gyro_rad_s: 1e-6,
                    accel_m_s2: 2e-6,
                },
                compensator_load: load,
                ..Default::default()
            },
            histograms,
            interrupted: false,
            leftover_files: 0,
            wall_s: 1.0,
            memory: Default::default(),
            rounds: Vec::new(),
        }
    }

    #[test]
    fn the_run_report_has_every_key_of_contract_section_4() {
        let outcome = RunOutcome {
            chains: Method::ALL_COMPENSATING.iter().map(|&m| chain(m)).collect(),
            baseline: None,
            stream_s: 1.0,
            rounds: 1,
            coeffs_origin: "test".into(),
            wall_s: 3.0,
            repeated: Vec::new(),
        };
        let j = run_json(&outcome, 3.0, None);
        for m in ["direct", "inverse-per-sample", "inverse-cached"] {
            let r = &j["methods"][m];
            assert_eq!(r["samples_published"], 100);
            assert_eq!(r["samples_received"], 97);
            assert_eq!(r["samples_lost"], 3);
            for k in ["p50", "p99", "max"] {
                // 250 ps per sample.
                assert_eq!(r["kernel_ns_per_sample"][k].as_f64(), Some(0.25), "{k}");
            }
            let lat = &r["latency_ns"];
            assert_eq!(lat["p50"].as_u64(), Some(2_000));
            assert!(lat["p99"].as_u64().unwrap() >= 3_999);
            assert!(lat["p999"].is_u64() && lat["max"].is_u64());
            let e = &r["max_abs_error_vs_reference"];
            assert_eq!(e["gyro_rad_s"].as_f64(), Some(1e-6));
            assert_eq!(e["accel_m_s2"].as_f64(), Some(2e-6));
        }
        let table = run_table(&outcome);
        assert!(table.contains("inverse-per-sample"));
        assert!(table
            .lines()
            .any(|l| l.starts_with("lost") && l.contains('3')));
    }

    // Issue 9, "the main job shows the cost": the table and the report showed no
    // baseline, no busy fraction and no reading telling the method's share from the
    // machine's.
    #[test]
    fn the_relay_baseline_and_the_methods_share_are_in_the_table_and_the_report() {
        let outcome = RunOutcome {
            chains: vec![
                chain_with(Method::Direct, 1_000, 1_000),
                // 4 ns/sample against 1 and a p99 3 × the relay's: beyond the machine.
                chain_with(Method::InversePerSample, 3_000, 4_000),
            ],
            baseline: Some(chain_with(Method::Relay, 1_000, 500)),
            stream_s: 1.0,
            rounds: 1,
            coeffs_origin: "test".into(),
            wall_s: 3.0,
            repeated: Vec::new(),
        };
        let j = run_json(&outcome, 3.0, Some(Path::new("/out/latency.png")));
        let relay = &j["baseline"]["relay"];
        assert_eq!(relay["latency_ns"]["p50"].as_u64(), Some(2_000));
        assert_eq!(j["plot"], "/out/latency.png");
        let direct = &j["methods"]["direct"];
        // Two batches, 250 ns busy each, over 1 250 ns from the first receipt to the
        // last send.
        assert_eq!(direct["compensator_busy_fraction"].as_f64(), Some(0.4));
        assert_eq!(direct["kernel_busy_fraction"].as_f64(), Some(0.16));
        assert_eq!(direct["vs_relay"]["latency_p50_over_relay_ns"], 0);
        assert_eq!(direct["vs_relay"]["p99_within_machine_noise"], true);
        assert_eq!(direct["vs_relay"]["p50_explained_by_kernel"], true);
        let inverse = &j["methods"]["inverse-per-sample"];
        // 6 000 ns is 6 003 at the histogram's three digits.
        let over = inverse["vs_relay"]["latency_p50_over_relay_ns"]
            .as_i64()
            .unwrap();
        assert!((4_000..4_010).contains(&over), "{over}");
        assert_eq!(inverse["vs_relay"]["p99_within_machine_noise"], false);
        // +4 µs at the median for 3.5 ns more kernel per message: not the kernel's.
        assert_eq!(inverse["vs_relay"]["p50_explained_by_kernel"], false);
        // Batch 1 (the chain's default): 4 ns per sample is 0.004 µs per message.
        let per_batch = inverse["kernel_us_per_batch_p50"].as_f64().unwrap();
        assert!((per_batch - 0.004).abs() < 1e-5, "{per_batch}");
        let verdict = j["verdict"].as_str().unwrap();
        assert_eq!(j["reading"], j["verdict"]);
        // 3 samples lost in every chain: no ranking.
        assert!(
            verdict.contains("too busy to tell: 9 samples lost"),
            "{verdict}"
        );
        let table = run_table(&outcome);
        let head = table.lines().next().unwrap();
        assert!(head.trim_end().ends_with(BASELINE_HEADING), "{table}");
        let busy = table
            .lines()
            .find(|l| l.starts_with("compensator busy %"))
            .unwrap();
        assert_eq!(
            busy.split_whitespace().filter(|w| *w == "40.0").count(),
            3,
            "{table}"
        );
        let over = table
            .lines()
            .find(|l| l.starts_with("p50 over relay µs"))
            .unwrap();
        assert!(over.contains("+0.00") && over.contains("+4.00") && over.trim_end().ends_with('-'));
        // The verdict alone closes the table: no second reading beside it.
        let mut tail = table.lines().rev();
        assert!(tail.next().unwrap().starts_with("verdict: "), "{table}");
        assert!(!table.contains("reading: "), "{table}");
    }

    // Defect of issue 11: an infinite error was written as `null` in the run report.
    #[test]
    fn infinite_figures_are_written_as_strings_in_the_run_report() {
        let mut c = chain(Method::Direct);
        c.monitor.max_error_f32_eps = f64::INFINITY;
        c.monitor.max_abs_error_vs_reference.gyro_rad_s = f64::NAN;
        let r = chain_json(&c);
        assert_eq!(r["max_error_f32_eps"], "inf");
        assert_eq!(r["max_abs_error_vs_reference"]["gyro_rad_s"], "nan");
        assert_eq!(
            r["max_abs_error_vs_reference"]["accel_m_s2"].as_f64(),
            Some(2e-6)
        );
    }
}
