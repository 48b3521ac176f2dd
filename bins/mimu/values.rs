//! Value parsers that check ranges while the command line is parsed, before any work
//! starts: a bad number is a usage error (exit code 2) naming the flag and the range.
//! Arguments that take numbers also set `allow_negative_numbers`, so `-5` reaches
//! these parsers instead of being read as a flag.

/// A finite number > 0 (rates, full scales).
pub fn positive_f64(s: &str) -> Result<f64, String> {
    let v = finite(s)?;
    if v > 0.0 {
        Ok(v)
    } else {
        Err(format!("must be > 0, got {v}"))
    }
}

/// Any finite number (temperatures, °C).
pub fn finite_f64(s: &str) -> Result<f64, String> {
    finite(s)
}

/// A finite number ≥ 0 (time constants, s).
pub fn non_negative_f64(s: &str) -> Result<f64, String> {
    let v = finite(s)?;
    if v >= 0.0 {
        Ok(v)
    } else {
        Err(format!("must be ≥ 0, got {v}"))
    }
}

/// A latitude, degrees north: -90 ..= 90.
pub fn latitude_deg(s: &str) -> Result<f64, String> {
    let v = finite(s)?;
    if (-90.0..=90.0).contains(&v) {
        Ok(v)
    } else {
        Err(format!("must be within -90 ..= 90 degrees, got {v}"))
    }
}

/// A whole count ≥ 1 (samples per point, repeats, batch sizes).
pub fn count_at_least_1(s: &str) -> Result<usize, String> {
    let v = integer(s)?;
    usize::try_from(v)
        .ok()
        .filter(|&n| n >= 1)
        .ok_or_else(|| format!("must be a whole number ≥ 1, got {v}"))
}

/// Samples per message: 1 ..= [`mimu::wire::BATCH_CAPACITY`].
pub fn batch_size(s: &str) -> Result<usize, String> {
    let cap = mimu::wire::BATCH_CAPACITY;
    let v = integer(s)?;
    usize::try_from(v)
        .ok()
        .filter(|n| (1..=cap).contains(n))
        .ok_or_else(|| format!("must be a whole number in 1 ..= {cap}, got {v}"))
}

/// A seed: a whole number 0 ..= 2^64 - 1.
pub fn seed(s: &str) -> Result<u64, String> {
    let v = integer(s)?;
    u64::try_from(v).map_err(|_| format!("must be a whole number in 0 ..= {}, got {v}", u64::MAX))
}

/// A full scale in raw units: one positive value for all three axes, or `x,y,z`;
/// `inf` leaves an axis without a saturation check.
pub fn full_scale_triple(s: &str) -> Result<nalgebra::Vector3<f64>, String> {
    let one = |p: &str| match p.parse::<f64>() {
        Ok(v) if v == f64::INFINITY => Ok(v),
        _ => positive_f64(p),
    };
    let parts: Vec<f64> = s
        .split(',')
        .map(|p| one(p.trim()).map_err(|e| format!("`{}`: {e}", p.trim())))
        .collect::<Result<_, _>>()?;
    match parts.as_slice() {
        [v] => Ok(nalgebra::Vector3::repeat(*v)),
        [x, y, z] => Ok(nalgebra::Vector3::new(*x, *y, *z)),
        _ => Err(format!(
            "expected one value or three, comma-separated; got {}",
            parts.len()
        )),
    }
}

/// Samples per second: 0 (as fast as possible) or ≥ 1 Hz.
pub fn rate_hz(s: &str) -> Result<f64, String> {
    let v = finite(s)?;
    if v == 0.0 || v >= 1.0 {
        Ok(v)
    } else {
        Err(format!(
            "rate must be 0 (as fast as possible) or ≥ 1 Hz, got {v}"
        ))
    }
}

/// A time in seconds, ≥ 0.
pub fn seconds(s: &str) -> Result<std::time::Duration, String> {
    let v = finite(s)?;
    if (0.0..=1e9).contains(&v) {
        Ok(std::time::Duration::from_secs_f64(v))
    } else {
        Err(format!("must be a number of seconds ≥ 0, got {v}"))
    }
}

/// A whole count ≥ 0.
pub fn count(s: &str) -> Result<u64, String> {
    let v = integer(s)?;
    u64::try_from(v).map_err(|_| format!("must be a whole number ≥ 0, got {v}"))
}

/// A core of this machine.
pub fn core(s: &str) -> Result<usize, String> {
    let n = count(s)? as usize;
    let cores = mimu::pipeline::clock::core_count();
    if n < cores {
        Ok(n)
    } else {
        Err(format!(
            "core {n} does not exist (this machine has cores 0..{cores})"
        ))
    }
}

fn finite(s: &str) -> Result<f64, String> {
    let v: f64 = s
        .trim()
        .parse()
        .map_err(|_| format!("`{s}` is not a number"))?;
    if v.is_finite() {
        Ok(v)
    } else {
        Err(format!("must be a finite number, got {s}"))
    }
}

fn integer(s: &str) -> Result<i128, String> {
    s.trim()
        .parse()
        .map_err(|_| format!("`{s}` is not a whole number"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pipeline_quantities_are_range_checked() {
        assert_eq!(rate_hz("10000"), Ok(10_000.0));
        assert_eq!(rate_hz("0"), Ok(0.0));
        assert!(rate_hz("-5").unwrap_err().contains("≥ 1 Hz"));
        assert!(rate_hz("0.5").is_err());
        assert!(seconds("-1").unwrap_err().contains("≥ 0"));
        assert_eq!(seconds("1.5"), Ok(std::time::Duration::from_millis(1500)));
        assert!(count("-3").unwrap_err().contains("≥ 0"));
        assert!(core("99999").unwrap_err().contains("does not exist"));
    }

    #[test]
    fn ranges_are_checked_with_the_bound_named() {
        assert_eq!(positive_f64("2.5"), Ok(2.5));
        assert!(positive_f64("0").unwrap_err().contains("> 0"));
        assert!(positive_f64("-5").unwrap_err().contains("> 0"));
        assert!(positive_f64("inf").unwrap_err().contains("finite"));
        assert!(positive_f64("NaN").unwrap_err().contains("finite"));
        assert!(positive_f64("x").unwrap_err().contains("not a number"));
        assert_eq!(latitude_deg("-90"), Ok(-90.0));
        assert!(latitude_deg("90.5").unwrap_err().contains("-90 ..= 90"));
        assert_eq!(count_at_least_1("3"), Ok(3));
        assert!(count_at_least_1("0").unwrap_err().contains("≥ 1"));
        assert!(count_at_least_1("-5").unwrap_err().contains("≥ 1, got -5"));
        assert!(count_at_least_1("1.5").unwrap_err().contains("whole"));
        assert_eq!(batch_size("1024"), Ok(1024));
        assert!(batch_size("1025")
            .unwrap_err()
            .contains("1 ..= 1024, got 1025"));
        assert!(batch_size("0").unwrap_err().contains("got 0"));
        assert_eq!(seed("0"), Ok(0));
        assert_eq!(seed("18446744073709551615"), Ok(u64::MAX));
        assert!(seed("-1")
            .unwrap_err()
            .contains("0 ..= 18446744073709551615, got -1"));
    }

    #[test]
    fn full_scales_take_one_or_three_positive_values() {
        assert_eq!(full_scale_triple("50"), Ok(nalgebra::Vector3::repeat(50.0)));
        assert_eq!(
            full_scale_triple("300, 300,3600"),
            Ok(nalgebra::Vector3::new(300.0, 300.0, 3600.0))
        );
        assert_eq!(
            full_scale_triple("inf"),
            Ok(nalgebra::Vector3::repeat(f64::INFINITY))
        );
        assert!(full_scale_triple("-inf").unwrap_err().contains("finite"));
        assert!(full_scale_triple("nan").unwrap_err().contains("finite"));
        assert!(full_scale_triple("1,2").unwrap_err().contains("got 2"));
        assert!(full_scale_triple("1,-2,3").unwrap_err().contains("`-2`"));
    }
}
