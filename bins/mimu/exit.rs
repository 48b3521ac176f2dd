//! The exit codes `mimu --help` documents. clap exits with 2 on a usage error itself.

use std::process::ExitCode;

/// Bad input, or the work failed (the error message says why).
pub const ERROR: u8 = 1;
/// The stream ran but samples were lost, mismatched or out of order (the pipeline
/// commands; `--allow-loss` opts out).
pub const LOSS: u8 = 3;

/// The code of a finished stream: [`LOSS`] if samples went missing or wrong, unless
/// the user allowed it; always [`LOSS`] for an untrusted stream (messages refused, a
/// publisher lost, two publishers at once), which `--allow-loss` does not excuse.
pub fn of_stream(lost_or_wrong: bool, untrusted: bool, allow_loss: bool) -> ExitCode {
    if untrusted || (lost_or_wrong && !allow_loss) {
        ExitCode::from(LOSS)
    } else {
        ExitCode::SUCCESS
    }
}
