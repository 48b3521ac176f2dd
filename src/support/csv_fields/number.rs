//! Fast decimal parsing of the readers' numeric fields, identical to the standard
//! library's: every value is bit-for-bit what `str::parse::<f64>` (or `::<u64>`) gives,
//! and exactly the same texts are refused.
//!
//! How that is kept: one pass reads the common form (`[+-]digits[.digits][e[+-]digits]`,
//! the grammar std accepts for decimals) and settles it with Clinger's fast path when
//! that is exact (at most 2⁵³ in the significand and a power of ten of at most 10²²:
//! one correctly rounded IEEE multiplication or division of two exact operands). A
//! decimal with more digits goes to `fast-float2` (the Eisel–Lemire algorithm std uses,
//! correctly rounded); anything else (`inf`, `nan`, a stray character, …) goes to std
//! itself, which then decides. The property tests in `tests/offline/raw_log_fast.rs` hold this
//! against std on random texts.

/// Powers of ten that are exact in an f64 (10²² is the last).
const POW10: [f64; 23] = [
    1e0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9, 1e10, 1e11, 1e12, 1e13, 1e14, 1e15, 1e16,
    1e17, 1e18, 1e19, 1e20, 1e21, 1e22,
];

/// Most significand digits read into a u64 without overflow.
const MAX_DIGITS: usize = 19;

/// The largest significand an f64 holds exactly.
const MAX_EXACT: u64 = 1 << 53;

/// The decimal at the start of `bytes`, as far as it reaches: `(value, length)`, or
/// `None` if `bytes` does not start with one in the common form (`[+-]`, digits with an
/// optional `.` — at least one digit —, an optional exponent with at least one digit).
/// The caller checks what follows (a field separator): std agrees on the value of the
/// `length` bytes read, and refuses or accepts them exactly when this does.
#[inline]
pub(crate) fn decimal_prefix(bytes: &[u8]) -> Option<(f64, usize)> {
    let mut i = 0;
    let negative = sign(bytes, &mut i);
    let mut significand: u64 = 0;
    let mut digits = digits_into(bytes, &mut i, &mut significand);
    let mut fraction = 0usize;
    if bytes.get(i) == Some(&b'.') {
        i += 1;
        fraction = digits_into(bytes, &mut i, &mut significand);
        digits += fraction;
    }
    if digits == 0 {
        return None;
    }
    let exponent = exponent_part(bytes, &mut i)?;
    let exponent = exponent - fraction as i64;
    if digits <= MAX_DIGITS && significand <= MAX_EXACT && (-22..=22).contains(&exponent) {
        let m = significand as f64;
        let v = if exponent >= 0 {
            m * POW10[exponent as usize]
        } else {
            m / POW10[(-exponent) as usize]
        };
        return Some((if negative { -v } else { v }, i));
    }
    Some((long_decimal(&bytes[..i])?, i))
}

/// An optional sign at `bytes[*i]`, stepped over: whether it is `-`.
#[inline(always)]
fn sign(bytes: &[u8], i: &mut usize) -> bool {
    match bytes.get(*i) {
        Some(b'-') => {
            *i += 1;
            true
        }
        Some(b'+') => {
            *i += 1;
            false
        }
        _ => false,
    }
}

/// The decimal digits from `bytes[*i]` on, appended to `significand` (wrapping: the
/// caller counts the digits and leaves more than [`MAX_DIGITS`] to the slow path).
/// Returns how many were read.
#[inline(always)]
fn digits_into(bytes: &[u8], i: &mut usize, significand: &mut u64) -> usize {
    let start = *i;
    while let Some(&b) = bytes.get(*i) {
        let d = b.wrapping_sub(b'0');
        if d > 9 {
            break;
        }
        *significand = significand.wrapping_mul(10).wrapping_add(d as u64);
        *i += 1;
    }
    *i - start
}

/// The exponent at `bytes[*i]` (`e` or `E`, an optional sign, at least one digit),
/// stepped over; 0 when there is none, `None` when the `e` has no digit.
#[inline(always)]
fn exponent_part(bytes: &[u8], i: &mut usize) -> Option<i64> {
    let mut exponent: i64 = 0;
    if !matches!(bytes.get(*i), Some(b'e' | b'E')) {
        return Some(0);
    }
    *i += 1;
    let exp_negative = sign(bytes, i);
    let exp_start = *i;
    while let Some(&b) = bytes.get(*i) {
        let d = b.wrapping_sub(b'0');
        if d > 9 {
            break;
        }
        // Saturates far beyond any f64 exponent: the value is then 0 or inf,
        // which the slow path below works out.
        exponent = (exponent * 10 + d as i64).min(1 << 40);
        *i += 1;
    }
    if *i == exp_start {
        return None;
    }
    if exp_negative {
        exponent = -exponent;
    }
    Some(exponent)
}

/// A decimal in the common form that Clinger's fast path cannot settle (out of line:
/// the common case must stay small).
#[cold]
#[inline(never)]
fn long_decimal(text: &[u8]) -> Option<f64> {
    fast_float2::parse::<f64, _>(text).ok()
}

/// `text` as `str::parse::<f64>` reads it (no trimming), faster.
#[inline]
pub(crate) fn parse_f64(text: &[u8]) -> Option<f64> {
    match decimal_prefix(text) {
        Some((v, n)) if n == text.len() => Some(v),
        _ => std_f64(text),
    }
}

/// What std makes of a text outside the common form.
#[cold]
#[inline(never)]
fn std_f64(text: &[u8]) -> Option<f64> {
    std::str::from_utf8(text).ok()?.parse().ok()
}

/// The unsigned integer at the start of `bytes` (an optional `+`, then digits), as far
/// as it reaches: `(value, length)`; `None` without a digit or past `u64::MAX`, which
/// std refuses as well.
#[inline]
pub(crate) fn integer_prefix(bytes: &[u8]) -> Option<(u64, usize)> {
    let start = usize::from(bytes.first() == Some(&b'+'));
    let mut i = start;
    let mut value: u64 = 0;
    while let Some(&b) = bytes.get(i) {
        let d = b.wrapping_sub(b'0');
        if d > 9 {
            break;
        }
        // 19 digits cannot overflow: only the 20th and later are checked.
        value = if i - start < MAX_DIGITS {
            value * 10 + d as u64
        } else {
            value.checked_mul(10)?.checked_add(d as u64)?
        };
        i += 1;
    }
    (i > start).then_some((value, i))
}

/// `text` as `str::parse::<u64>` reads it (no trimming), faster.
#[inline]
pub(crate) fn parse_u64(text: &[u8]) -> Option<u64> {
    match integer_prefix(text) {
        Some((v, n)) if n == text.len() => Some(v),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn same_f64(text: &str) {
        let std = text.parse::<f64>().ok();
        let ours = parse_f64(text.as_bytes());
        assert_eq!(std.map(f64::to_bits), ours.map(f64::to_bits), "`{text}`");
    }

    #[test]
    fn agrees_with_std_on_the_edges_of_the_grammar() {
        for t in [
            "0",
            "-0",
            "+0",
            "0.",
            ".0",
            ".",
            "-.",
            "+",
            "-",
            "",
            "1e",
            "1e+",
            "1e-5",
            "1E5",
            "1.5e22",
            "1.5e23",
            "9007199254740992",
            "9007199254740993",
            "1234567890123456789",
            "12345678901234567890",
            "0.1",
            "-0.000001",
            "1e-22",
            "1e-23",
            "1e400",
            "1e-400",
            "inf",
            "-inf",
            "+infinity",
            "NaN",
            "nan",
            "-nan",
            "infx",
            "1,",
            "1 ",
            " 1",
            "0x10",
            "1_0",
            "1.2.3",
            "--1",
            "1e5e5",
            "00000000000000000000001",
            "1e99999999999999999999",
            "0e99999999999999999999",
            "2.2250738585072014e-308",
            "4.9e-324",
            "1.7976931348623157e308",
            "1.7976931348623159e308",
            "١",
        ] {
            same_f64(t);
        }
    }

    #[test]
    fn integers_agree_with_std() {
        for t in [
            "0",
            "+0",
            "-0",
            "+",
            "",
            "18446744073709551615",
            "18446744073709551616",
            "007",
            "1.0",
            "1e3",
            " 1",
            "99999999999999999999999",
        ] {
            assert_eq!(t.parse::<u64>().ok(), parse_u64(t.as_bytes()), "`{t}`");
        }
    }
}
