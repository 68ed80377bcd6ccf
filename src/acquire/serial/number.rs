//! Decimal numbers of CSV and serial fields to `f64`, exactly as
//! `str::parse::<f64>` reads them, faster for the common plain decimals.
//!
//! It owns one function, [`parse_f64`]: pure, no allocation, no I/O. A
//! field with at most 19 significant digits whose value is `w * 10^q` with
//! `w <= 2^53` and `|q| <= 22` is computed by Clinger's fast path (one exact
//! integer-to-float conversion and one correctly rounded multiplication or
//! division by an exact power of ten: W. D. Clinger, "How to read floating
//! point numbers accurately", PLDI 1990, section 5), which is the value
//! `str::parse` gives, since both round correctly. Other exact mantissas
//! of at most 19 digits (larger `w` or `q`: on the simulated 13-channel
//! rig's CSV, the other half of the fields) go to the Eisel-Lemire
//! algorithm in [`lemire`](super::lemire), again correctly rounded, from
//! the digits already read. Everything else (more digits, a halfway case
//! Eisel-Lemire cannot decide, `nan`, `inf`, malformed text) goes to
//! `str::parse::<f64>` itself, so what is accepted or refused, and every
//! other value, is unchanged.

/// Exact powers of ten as `f64` (10^22 is the largest).
const POW10: [f64; 23] = [
    1e0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9, 1e10, 1e11, 1e12, 1e13, 1e14, 1e15, 1e16,
    1e17, 1e18, 1e19, 1e20, 1e21, 1e22,
];

/// The largest integer every smaller one of which an `f64` holds exactly.
const MAX_EXACT_INT: u64 = 1 << 53;

/// `text.parse::<f64>()`, with the error dropped (callers only count it).
#[inline]
pub fn parse_f64(text: &str) -> Option<f64> {
    match fast_path(text.as_bytes()) {
        Some(v) => Some(v),
        None => text.parse::<f64>().ok(),
    }
}

/// Clinger's fast path for `[+-]? digits [. digits] [(e|E) [+-]? digits]`
/// (at least one mantissa digit); `None` sends the text to `str::parse`.
#[inline]
fn fast_path(b: &[u8]) -> Option<f64> {
    let (negative, mut i) = match b.first()? {
        b'-' => (true, 1),
        b'+' => (false, 1),
        _ => (false, 0),
    };
    let mantissa_start = i;
    // Leading zeros (before and after the dot) are not significant.
    while b.get(i) == Some(&b'0') {
        i += 1;
    }
    let mut w = 0u64;
    let mut significant = 0usize;
    digits(b, &mut i, &mut w, &mut significant)?;
    let mut fraction_digits = 0usize;
    let mut seen_dot = false;
    if b.get(i) == Some(&b'.') {
        seen_dot = true;
        i += 1;
        let zeros_start = i;
        if w == 0 {
            while b.get(i) == Some(&b'0') {
                i += 1;
            }
        }
        let zeros = i - zeros_start;
        fraction_digits = zeros + digits(b, &mut i, &mut w, &mut significant)?;
    }
    // At least one digit: `.`, `-` and `e5` are left to `str::parse`.
    let mantissa_digits = i - mantissa_start - usize::from(seen_dot);
    if mantissa_digits == 0 {
        return None;
    }
    let exponent = match b.get(i) {
        None => 0,
        Some(b'e' | b'E') => exponent(&b[i + 1..], 4)?,
        Some(_) => return None,
    };
    let q = exponent - i32::try_from(fraction_digits).ok()?;
    let magnitude = if w == 0 {
        0.0
    } else if w > MAX_EXACT_INT || !(-22..=22).contains(&q) {
        // Exact digits all the same (at most 19 were read).
        super::lemire::to_f64(w, i64::from(q))?
    } else if q >= 0 {
        w as f64 * POW10[q as usize]
    } else {
        w as f64 / POW10[(-q) as usize]
    };
    Some(if negative { -magnitude } else { magnitude })
}

/// Reads ASCII digits from `b[*i..]` into `w` (eight at a time where it
/// can), counting them into `significant`; returns how many it read.
/// `None` past 19 significant digits (a `u64` holds any 19).
#[inline]
fn digits(b: &[u8], i: &mut usize, w: &mut u64, significant: &mut usize) -> Option<usize> {
    let start = *i;
    while *significant <= 11
        && let Some(chunk) = b.get(*i..*i + 8)
    {
        let v = u64::from_le_bytes(chunk.try_into().ok()?);
        if !is_eight_digits(v) {
            break;
        }
        // Leading zeros are skipped before, so every digit here counts.
        *w = *w * 100_000_000 + eight_digits(v);
        *i += 8;
        *significant += 8;
    }
    while let Some(&c) = b.get(*i) {
        if !c.is_ascii_digit() {
            break;
        }
        *significant += 1;
        if *significant > 19 {
            return None;
        }
        *w = *w * 10 + u64::from(c - b'0');
        *i += 1;
    }
    Some(*i - start)
}

/// Whether the eight little-endian bytes of `v` are all ASCII digits.
#[inline]
fn is_eight_digits(v: u64) -> bool {
    let a = v.wrapping_add(0x4646_4646_4646_4646);
    let b = v.wrapping_sub(0x3030_3030_3030_3030);
    (a | b) & 0x8080_8080_8080_8080 == 0
}

/// The number the eight ASCII digits of `v` (first digit in the low byte)
/// spell (D. Lemire's SWAR conversion, as in `fast_float`).
#[inline]
fn eight_digits(v: u64) -> u64 {
    const MASK: u64 = 0x0000_00FF_0000_00FF;
    const MUL1: u64 = 0x000F_4240_0000_0064; // 100 + (1000000 << 32)
    const MUL2: u64 = 0x0000_2710_0000_0001; // 1 + (10000 << 32)
    let v = v - 0x3030_3030_3030_3030;
    let v = v.wrapping_mul(10).wrapping_add(v >> 8);
    let v1 = (v & MASK).wrapping_mul(MUL1);
    let v2 = ((v >> 16) & MASK).wrapping_mul(MUL2);
    (v1.wrapping_add(v2) >> 32) as u32 as u64
}

/// The digits after `e`: an optional sign and 1 to `max_digits` digits
/// (here 4: longer ones are left to `str::parse`; timestamps allow 3).
pub(super) fn exponent(b: &[u8], max_digits: usize) -> Option<i32> {
    let (negative, digits) = match b.first()? {
        b'-' => (true, &b[1..]),
        b'+' => (false, &b[1..]),
        _ => (false, b),
    };
    if digits.is_empty() || digits.len() > max_digits || !digits.iter().all(u8::is_ascii_digit) {
        return None;
    }
    let e = digits
        .iter()
        .fold(0i32, |e, &d| e * 10 + i32::from(d - b'0'));
    Some(if negative { -e } else { e })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The same answer as `str::parse::<f64>`, to the bit (and the sign of
    /// zero and NaN-ness), or the same refusal.
    fn check(text: &str) {
        let want = text.parse::<f64>().ok();
        let got = parse_f64(text);
        match (want, got) {
            (None, None) => {}
            (Some(a), Some(b)) if a.is_nan() && b.is_nan() => {}
            (Some(a), Some(b)) if a.to_bits() == b.to_bits() => {}
            _ => panic!("{text:?}: str::parse {want:?}, parse_f64 {got:?}"),
        }
    }

    #[test]
    fn edge_cases_read_as_str_parse_reads_them() {
        for text in [
            "0",
            "-0",
            "+0",
            "0.0",
            "-0.0",
            "00",
            "007",
            "1",
            "-1",
            "+1",
            "1.",
            ".5",
            "-.5",
            "+.5",
            ".",
            "-",
            "+",
            "",
            " 1",
            "1 ",
            "1,5",
            "1..2",
            "--1",
            "+-1",
            "1e5",
            "1E5",
            "1e+5",
            "1e-5",
            "1e",
            "1e+",
            "1e-",
            "e5",
            ".e5",
            "1.e5",
            "1.5e-3",
            "-1.5E+3",
            "1e22",
            "1e23",
            "1e-22",
            "1e-23",
            "9007199254740992",
            "9007199254740993",
            "9007199254740991.5",
            "123456789012345678",
            "1234567890123456789",
            "12345678901234567890",
            "0.0000000000000000000000000001",
            "1e00005",
            "1e0000",
            "1e99999",
            "1e-99999",
            "1e308",
            "1e309",
            "-1e309",
            "2.2250738585072014e-308",
            "4.9e-324",
            "1e-400",
            "0.1",
            "0.2",
            "0.3",
            "3.141592653589793",
            "2.718281828459045",
            "1.7976931348623157e308",
            "nan",
            "NaN",
            "-nan",
            "+nan",
            "inf",
            "-inf",
            "+inf",
            "Inf",
            "infinity",
            "-Infinity",
            "INFINITY",
            "infinit",
            "nana",
            "0x10",
            "1_000",
            "١",
            "1\u{0}",
            "0.000000000035124748686140436",
            "-0.00001874159776703695",
            "12.56691597044179",
            "0.15079644737231007",
            "00000000000000000000000000001",
            "0.00000000000000000000001",
            "1000000000000000000000",
            "10000000000000000000000000",
        ] {
            check(text);
        }
    }

    /// Long mantissas: every length up to 40 digits, with the dot anywhere.
    #[test]
    fn long_mantissas_read_as_str_parse_reads_them() {
        let digits = "9007199254740993123456789012345678901234567";
        for len in 1..40 {
            let m = &digits[..len];
            for dot in 0..=len {
                let text = format!("{}.{}", &m[..dot], &m[dot..]);
                check(&text);
                check(&format!("-{text}e-7"));
                check(&format!("{text}E21"));
            }
        }
    }

    /// Random short texts over the characters numbers are made of (seeded),
    /// and random doubles printed as Rust and as `%e` print them.
    #[test]
    fn random_texts_and_values_read_as_str_parse_reads_them() {
        use rand::{RngExt, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        let alphabet = b"0123456789.-+eEinfatyINF 0901";
        for _ in 0..200_000 {
            let len = rng.random_range(1..12);
            let text: String = (0..len)
                .map(|_| char::from(alphabet[rng.random_range(0..alphabet.len())]))
                .collect();
            check(&text);
        }
        // Runs of digits (the eight-at-a-time path), with leading zeros.
        for _ in 0..200_000 {
            let zeros = "0".repeat(rng.random_range(0..12));
            let len = rng.random_range(1..30);
            let run: String = (0..len)
                .map(|_| char::from(b'0' + rng.random_range(0..10u8)))
                .collect();
            let dot = rng.random_range(0..=len);
            check(&format!("{zeros}{}.{}", &run[..dot], &run[dot..]));
            check(&format!("-0.{zeros}{run}"));
            check(&format!("{zeros}{run}"));
        }
        for _ in 0..200_000 {
            let v = f64::from_bits(rng.random::<u64>());
            check(&v.to_string());
            check(&format!("{v:e}"));
            let small = rng.random_range(-1e6..1e6) / 10f64.powi(rng.random_range(0..25));
            check(&small.to_string());
            check(&format!("{small:.9}"));
        }
    }
}
