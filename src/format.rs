//! Number formatting shared by the library's text output (the live view's
//! events log, `info`) and the CLI's tables. Owns the rule; it must not
//! print.

/// `v` with `figures` significant figures: fixed-point where that reads
/// well (1e-3 up to 10^(figures + 1)), else scientific; zero as
/// `figures` decimals.
pub fn sig(v: f64, figures: usize) -> String {
    let a = v.abs();
    let upper = 10f64.powi(figures as i32 + 1);
    if a == 0.0 || (1e-3..upper).contains(&a) {
        let decimals = if a == 0.0 {
            figures
        } else {
            (figures as i32 - 1 - a.log10().floor() as i32).max(0) as usize
        };
        format!("{v:.decimals$}")
    } else {
        let e = figures.saturating_sub(1);
        format!("{v:.e$e}")
    }
}

/// An interval as `[lo, hi]` with at least `figures` significant figures,
/// and as many more (up to 15) as it takes for the two ends to differ: a
/// narrow interval around a large value would otherwise print as
/// `[9188, 9188]` and hide its width.
pub fn interval(lo: f64, hi: f64, figures: usize) -> String {
    let mut f = figures;
    let distinct = lo.is_finite() && hi.is_finite() && lo != hi;
    while distinct && f < 15 && sig(lo, f) == sig(hi, f) {
        f += 1;
    }
    format!("[{}, {}]", sig(lo, f), sig(hi, f))
}

/// A CSV field as written: quoted (RFC 4180) when it holds a comma, a
/// quote or a line break, as multiplexed group names (`MUX=0,3-5`),
/// labels and error texts may.
pub fn csv_field(text: &str) -> std::borrow::Cow<'_, str> {
    if text.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", text.replace('"', "\"\"")).into()
    } else {
        text.into()
    }
}

#[cfg(test)]
mod tests {
    use super::{interval, sig};

    #[test]
    fn interval_ends_differ() {
        assert_eq!(interval(9187.6, 9188.4, 4), "[9187.6, 9188.4]");
        assert_eq!(interval(9187.96, 9188.04, 4), "[9187.96, 9188.04]");
        // Wide intervals keep the plain figures.
        assert_eq!(interval(2.8, 3.1, 4), "[2.800, 3.100]");
        assert_eq!(interval(1.5e6, 1.5001e6, 4), "[1.5000e6, 1.5001e6]");
        // Equal or non-finite ends stay as they are.
        assert_eq!(interval(1.0, 1.0, 4), "[1.000, 1.000]");
        assert_eq!(interval(f64::NAN, 1.0, 4), "[NaN, 1.000]");
    }

    #[test]
    fn fixed_where_readable_else_scientific() {
        assert_eq!(sig(2.8, 4), "2.800");
        assert_eq!(sig(9188.0, 4), "9188");
        assert_eq!(sig(12999.0, 4), "12999");
        assert_eq!(sig(150000.0, 4), "1.500e5");
        assert_eq!(sig(0.0123456, 4), "0.01235");
        assert_eq!(sig(0.0001, 4), "1.000e-4");
        assert_eq!(sig(0.0, 4), "0.0000");
        assert_eq!(sig(-2.8, 5), "-2.8000");
        assert_eq!(sig(8666.48, 5), "8666.5");
        assert_eq!(sig(1.5e6, 5), "1.5000e6");
    }
}
