//! The compensation methods, with their names on the command line and codes on the wire.

use std::fmt;
use std::str::FromStr;
use thiserror::Error;

/// How raw triads are turned into corrected ones.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Method {
    /// The paper's direct model `K N + b`.
    Direct,
    /// The traditional model `S⁻¹ (N − c)` with `S` inverted for every triad.
    InversePerSample,
    /// The traditional model with `S⁻¹` and `S⁻¹ c` computed once.
    InverseCached,
    /// No compensation: the input is copied (the relay baseline).
    Relay,
    /// The traditional model as it is usually written: `S(T)`, `c(T)` and a general
    /// 3×3 inverse per sample, scalar f64; the yardstick.
    InverseTextbook,
}

/// An unknown method name.
#[derive(Debug, Error, Clone, PartialEq, Eq)]
#[error("unknown method `{0}` (expected direct, inverse-per-sample, inverse-cached, inverse-textbook or relay)")]
pub struct ParseMethodError(pub String);

impl Method {
    /// The three methods that compensate, in the order reports list them.
    pub const ALL_COMPENSATING: [Method; 3] = [
        Method::Direct,
        Method::InversePerSample,
        Method::InverseCached,
    ];

    /// Every method, relay and the textbook inverse included, in code order.
    pub const ALL: [Method; 5] = [
        Method::Direct,
        Method::InversePerSample,
        Method::InverseCached,
        Method::Relay,
        Method::InverseTextbook,
    ];

    /// Name on the command line and in reports.
    pub fn as_str(self) -> &'static str {
        match self {
            Method::Direct => "direct",
            Method::InversePerSample => "inverse-per-sample",
            Method::InverseCached => "inverse-cached",
            Method::Relay => "relay",
            Method::InverseTextbook => "inverse-textbook",
        }
    }

    /// Code in the wire header (stable: a later version adds codes, never renumbers).
    pub fn code(self) -> u32 {
        match self {
            Method::Direct => 1,
            Method::InversePerSample => 2,
            Method::InverseCached => 3,
            Method::Relay => 4,
            Method::InverseTextbook => 5,
        }
    }

    /// The method of a wire code.
    pub fn from_code(code: u32) -> Option<Method> {
        Method::ALL.into_iter().find(|m| m.code() == code)
    }
}

impl fmt::Display for Method {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl FromStr for Method {
    type Err = ParseMethodError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Method::ALL
            .into_iter()
            .find(|m| m.as_str() == s)
            .ok_or_else(|| ParseMethodError(s.to_string()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_and_codes_round_trip() {
        for m in Method::ALL {
            assert_eq!(m.as_str().parse::<Method>().unwrap(), m);
            assert_eq!(Method::from_code(m.code()), Some(m));
        }
        assert!("inverse".parse::<Method>().is_err());
        assert_eq!(Method::from_code(0), None);
    }
}
