//! Numbers as the HTML report prints them: with the precision they carry
//! (`format::sig` without padding zeros), measured values to the digit
//! their std reaches, axis ticks. Owns the text of a number; it must not
//! lay out the page.

use crate::format::sig;

/// A number with the precision it carries: four significant figures
/// (`format::sig`), without the zeros that only padded it (a rate of 250
/// Hz reads `250`, not `250.0000`).
pub(super) fn num(v: Option<f64>) -> String {
    match v {
        Some(v) => trim_zeros(&sig(v, 4)),
        None => "-".into(),
    }
}

/// A measured value to the digit its one-sigma uncertainty reaches (the
/// std's second significant figure): `0.62841` with std `0.0012` reads
/// `0.6284`.
pub(super) fn num_within(v: f64, std: f64) -> String {
    if !(std.is_finite() && std > 0.0 && v.is_finite() && v != 0.0) {
        return num(Some(v));
    }
    let figures = (v.abs().log10().floor() - std.log10().floor()) as i64 + 2;
    sig(v, figures.clamp(1, 15) as usize)
}

/// `12.500` -> `12.5`, `250.0` -> `250`, `1.500e5` -> `1.5e5`.
fn trim_zeros(s: &str) -> String {
    let (mantissa, exp) = s.split_once('e').map_or((s, None), |(m, e)| (m, Some(e)));
    let mantissa = if mantissa.contains('.') {
        mantissa.trim_end_matches('0').trim_end_matches('.')
    } else {
        mantissa
    };
    match exp {
        Some(e) => format!("{mantissa}e{e}"),
        None => mantissa.to_string(),
    }
}

/// A tick label: `num`, with values within a millionth of the axis span
/// of zero as `0` (not `-0.0` or `1e-17`).
pub(super) fn tick(v: f64, span: f64) -> String {
    if v.abs() <= 1e-6 * span.abs() {
        "0".into()
    } else {
        num(Some(v))
    }
}

#[cfg(test)]
mod tests {
    use super::{num, num_within};

    #[test]
    fn numbers_carry_their_precision() {
        assert_eq!(num(Some(250.0)), "250");
        assert_eq!(num(Some(2000.0)), "2000");
        assert_eq!(num(Some(12.5)), "12.5");
        assert_eq!(num(Some(0.0123456)), "0.01235");
        assert_eq!(num(Some(0.0)), "0");
        assert_eq!(num(Some(1.5e5)), "1.5e5");
        assert_eq!(num(Some(3.0e-5)), "3e-5");
        assert_eq!(num(None), "-");
        assert_eq!(num_within(0.62841, 0.0012), "0.6284");
        assert_eq!(num_within(1234.5678, 0.5), "1234.57");
        assert_eq!(num_within(-12.34, f64::NAN), "-12.34");
    }
}
