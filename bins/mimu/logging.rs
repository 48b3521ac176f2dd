//! Logging through `tracing`, iceoryx2's messages included (its `tracing` logger
//! feature): to stderr, compact. Default: `info` for mimu, `warn` for the rest;
//! `-v` raises mimu to `debug` and the rest to `info` (with timestamps), `-vv` gives
//! `trace` everywhere. `RUST_LOG`, when set, replaces these defaults.

use tracing_subscriber::filter::{EnvFilter, LevelFilter};

fn default_directives(verbose: u8) -> &'static str {
    match verbose {
        0 => "warn,mimu=info",
        1 => "info,mimu=debug",
        _ => "trace",
    }
}

/// Install the subscriber once, at the start of `main`.
pub fn init(verbose: u8) {
    let filter = match std::env::var("RUST_LOG") {
        Ok(s) if !s.trim().is_empty() => EnvFilter::builder().parse_lossy(s),
        _ => EnvFilter::new(default_directives(verbose)),
    };
    // iceoryx2 filters by its own level before handing a message to `tracing`: let
    // through what the filter may want (its targets are `iceoryx2…`).
    iceoryx2::prelude::set_log_level(iox_level(filter.max_level_hint()));
    let builder = tracing_subscriber::fmt()
        .compact()
        .with_writer(std::io::stderr)
        .with_env_filter(filter)
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()));
    // A second init (tests in one process) keeps the first subscriber.
    let _ = if verbose == 0 {
        builder.without_time().try_init()
    } else {
        builder.try_init()
    };
}

fn iox_level(max: Option<LevelFilter>) -> iceoryx2::prelude::LogLevel {
    use iceoryx2::prelude::LogLevel;
    match max.unwrap_or(LevelFilter::TRACE) {
        LevelFilter::TRACE => LogLevel::Trace,
        LevelFilter::DEBUG => LogLevel::Debug,
        LevelFilter::INFO => LogLevel::Info,
        LevelFilter::WARN => LogLevel::Warn,
        // ERROR and OFF: iceoryx2's fatal messages go out as errors too.
        _ => LogLevel::Error,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_verbosity_parses_and_raises_the_level() {
        let max = |v| EnvFilter::new(default_directives(v)).max_level_hint();
        assert_eq!(max(0), Some(LevelFilter::INFO));
        assert_eq!(max(1), Some(LevelFilter::DEBUG));
        assert_eq!(max(2), Some(LevelFilter::TRACE));
        assert_eq!(max(9), Some(LevelFilter::TRACE));
    }
}
