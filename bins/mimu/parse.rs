//! Value parsers of quantity flags: ranges are checked when the command line is
//! parsed, before any service is opened or any child started.

use std::time::Duration;

/// Samples per second: 0 (as fast as possible) or ≥ 1.
pub fn rate_hz(s: &str) -> Result<f64, String> {
    let x: f64 = s
        .parse()
        .map_err(|_| format!("`{s}` is not a number of Hz"))?;
    if !x.is_finite() || x < 0.0 {
        return Err(format!(
            "rate must be ≥ 0 Hz (0: as fast as possible), got {s}"
        ));
    }
    if x > 0.0 && x < 1.0 {
        return Err(format!("rate must be 0 or at least 1 Hz, got {s}"));
    }
    Ok(x)
}

/// Samples per message: 1 ..= the batch capacity.
pub fn batch(s: &str) -> Result<usize, String> {
    let cap = mimu::wire::BATCH_CAPACITY;
    match s.parse::<i64>() {
        Ok(n) if (1..=cap as i64).contains(&n) => Ok(n as usize),
        Ok(_) => Err(format!("batch must be 1 ..= {cap} samples, got {s}")),
        Err(_) => Err(format!("`{s}` is not a whole number of samples")),
    }
}

/// A time in seconds, ≥ 0.
pub fn seconds(s: &str) -> Result<Duration, String> {
    let x: f64 = s
        .parse()
        .map_err(|_| format!("`{s}` is not a number of seconds"))?;
    if !x.is_finite() || !(0.0..=1e9).contains(&x) {
        return Err(format!("must be a number of seconds ≥ 0, got {s}"));
    }
    Ok(Duration::from_secs_f64(x))
}

/// A whole number ≥ 0.
pub fn count(s: &str) -> Result<u64, String> {
    match s.parse::<i128>() {
        Ok(n) if (0..=u64::MAX as i128).contains(&n) => Ok(n as u64),
        Ok(_) => Err(format!("must be a whole number ≥ 0, got {s}")),
        Err(_) => Err(format!("`{s}` is not a whole number")),
    }
}

/// A core of this machine.
pub fn core(s: &str) -> Result<usize, String> {
    let n = count(s)? as usize;
    let cores = mimu::pipeline::clock::core_count();
    if n >= cores {
        return Err(format!(
            "core {n} does not exist (this machine has cores 0..{cores})"
        ));
    }
    Ok(n)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantities_are_range_checked_with_their_unit_named() {
        assert_eq!(rate_hz("10000"), Ok(10_000.0));
        assert_eq!(rate_hz("0"), Ok(0.0));
        assert!(rate_hz("-5").unwrap_err().contains("≥ 0 Hz"));
        assert!(rate_hz("0.5").is_err());
        assert!(rate_hz("nan").is_err());
        assert_eq!(batch("1024"), Ok(1024));
        assert!(batch("100000").unwrap_err().contains("1 ..= 1024"));
        assert!(batch("0").is_err());
        assert!(seconds("-1").unwrap_err().contains("≥ 0"));
        assert_eq!(seconds("1.5"), Ok(Duration::from_millis(1500)));
        assert!(count("-3").unwrap_err().contains("≥ 0"));
        assert!(core("99999").unwrap_err().contains("does not exist"));
    }
}
