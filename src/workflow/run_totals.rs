//! The totals of a `mimu run` across its chains (every method's and the relay
//! baseline's): the faults of every role, whether any stream was untrusted, whether
//! any chain was cut short. The command line's exit code is decided on these.

use crate::pipeline::run::chain::ChainSummary;
use crate::pipeline::run::RunOutcome;
use crate::pipeline::summary::StreamFaults;

impl RunOutcome {
    /// Every chain of the run: the methods', then the baseline's.
    fn all_chains(&self) -> impl Iterator<Item = &ChainSummary> {
        self.chains.iter().chain(&self.baseline)
    }

    /// Every role's faults, one sentence each, named `"<method>, <role>: <fault>"`:
    /// a slow or stalled client's undelivered messages show in the compensator's, raw
    /// loss in the compensator's, delivery failures in the publisher's.
    pub fn faults(&self) -> Vec<String> {
        self.all_chains()
            .flat_map(|c| {
                let method = c.config.method.as_str();
                let roles = [
                    ("publisher", c.publisher.faults()),
                    ("compensator", c.compensator.faults()),
                    ("monitor", c.monitor.faults()),
                ];
                roles.into_iter().flat_map(move |(role, faults)| {
                    faults
                        .into_iter()
                        .map(move |f| format!("{method}, {role}: {f}"))
                })
            })
            .collect()
    }

    /// Whether any chain's compensator or monitor saw a stream that was not what its
    /// publisher sent (a fault `--allow-loss` does not excuse).
    pub fn untrusted(&self) -> bool {
        self.all_chains()
            .any(|c| c.compensator.untrusted() || c.monitor.untrusted())
    }

    /// Whether Ctrl-C (or a stop request) cut any chain short: the figures then cover
    /// the part that ran.
    pub fn interrupted(&self) -> bool {
        self.all_chains().any(|c| c.interrupted)
    }
}
