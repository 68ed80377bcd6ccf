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

#[cfg(test)]
mod tests {
    use super::sig;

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
