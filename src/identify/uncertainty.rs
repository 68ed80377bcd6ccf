//! Standard errors, intervals, correlations and identifiability from the
//! Jacobian at the optimum.
//!
//! In the log-parameters `theta`, the covariance is the sandwich
//! `(J^T J)^-1 Omega (J^T J)^-1` with `Omega` the Newey-West covariance
//! of the score (`hac`), valid when the residuals are coloured (a fit
//! driven by a noisy measured input: the wheel accelerometer of a road
//! stage, whose classical intervals covered the truth in 3 of 20 road
//! records for `c2`); with white residuals it is the classical
//! `s^2 (J^T J)^-1` (`analyse`, kept), with
//! `s^2 = cost / (residuals - parameters - initial-state unknowns)` (the
//! residuals are already divided by each channel's noise level, so `s^2`
//! near 1 says the noise estimate and the model are consistent). A
//! parameter's 95 % interval is `[v exp(-1.96 sd), v exp(1.96 sd)]` (normal
//! in the log-parameter, so it is asymmetric and positive); its `std` is
//! the linearised `v sd`.
//!
//! Identifiability: an eigenvalue of `J^T J` below 1e-10 of the largest is
//! a direction the data do not fix; every parameter with a component of at
//! least 0.3 in it is not identifiable, and so is any parameter whose
//! relative standard error exceeds 10 % (a number that loose is not one to
//! report; well-excited rigs give 1e-4 or better). The warning names the
//! weakest direction's dominant parameters. Those get `std = NaN`, no
//! interval, and a warning naming the direction. Owns this analysis; it
//! must not fit.

use nalgebra::{DMatrix, DVector};

pub const Z95: f64 = 1.959964;

/// Largest relative standard error (of ln value) still reported.
pub const MAX_RELATIVE_SE: f64 = 0.1;

/// The smallest eigenvalue's eigenvector, as its parameters with a
/// component of at least 0.3.
fn weakest_direction(
    eig: &nalgebra::SymmetricEigen<f64, nalgebra::Dyn>,
    names: &[String],
) -> String {
    let Some(i) = (0..eig.eigenvalues.len())
        .min_by(|&a, &b| eig.eigenvalues[a].total_cmp(&eig.eigenvalues[b]))
    else {
        return String::new();
    };
    let v = eig.eigenvectors.column(i);
    (0..v.len())
        .filter(|&j| v[j].abs() >= 0.3)
        .map(|j| format!("{} ({:+.2})", names[j], v[j]))
        .collect::<Vec<_>>()
        .join(", ")
}

#[derive(Clone, Debug, PartialEq)]
pub struct Uncertainty {
    /// Standard deviation of each log-parameter (NaN: not identifiable).
    pub sd_log: Vec<f64>,
    pub correlation: Vec<Vec<f64>>,
    pub identifiable: Vec<bool>,
    pub warnings: Vec<String>,
    /// Residual variance per unit weight.
    pub s2: f64,
}

/// The classical covariance `s^2 (J^T J)^-1`: right when the residuals
/// are white (the fit uses [`analyse_hac`]; kept for its tests).
#[cfg(test)]
pub fn analyse(jac: &DMatrix<f64>, cost: f64, dof: usize, names: &[String]) -> Uncertainty {
    analyse_with(jac, cost, dof, names, None)
}

/// The sandwich covariance `(J^T J)^-1 Omega (J^T J)^-1` with `Omega` the
/// Newey-West score covariance (`hac`), valid for coloured residuals
/// (module docs of `hac`). `segments` is the residual's layout.
pub fn analyse_hac(
    jac: &DMatrix<f64>,
    residual: &DVector<f64>,
    segments: &[(usize, usize)],
    dof: usize,
    names: &[String],
) -> Uncertainty {
    let meat = super::hac::score_covariance(jac, residual, segments);
    // The small-sample factor of s^2: residuals / degrees of freedom.
    let meat = meat * (residual.len() as f64 / dof.max(1) as f64);
    analyse_with(jac, residual.norm_squared(), dof, names, Some(&meat))
}

fn analyse_with(
    jac: &DMatrix<f64>,
    cost: f64,
    dof: usize,
    names: &[String],
    meat: Option<&DMatrix<f64>>,
) -> Uncertainty {
    let p = jac.ncols();
    let s2 = cost / dof.max(1) as f64;
    let jtj = jac.tr_mul(jac);
    let eig = jtj.clone().symmetric_eigen();
    let top = eig.eigenvalues.amax().max(1e-300);
    let mut identifiable = vec![true; p];
    let mut warnings = Vec::new();
    let mut cov = DMatrix::zeros(p, p);
    for i in 0..p {
        let lambda = eig.eigenvalues[i];
        let v = eig.eigenvectors.column(i);
        if lambda > 1e-10 * top {
            cov += v * v.transpose() * (1.0 / lambda);
            continue;
        }
        let involved: Vec<usize> = (0..p).filter(|&j| v[j].abs() >= 0.3).collect();
        for &j in &involved {
            identifiable[j] = false;
        }
        let list: Vec<String> = involved
            .iter()
            .map(|&j| format!("{} ({:+.2})", names[j], v[j]))
            .collect();
        warnings.push(format!(
            "not identifiable: the data do not fix the combination {} (J^T J eigenvalue {:.1e} of the largest); excite more frequencies or measure another channel",
            list.join(", "),
            lambda / top
        ));
    }
    // cov is the pseudo-inverse of J^T J over the identifiable directions.
    let cov = match meat {
        Some(m) => &cov * m * &cov,
        None => cov * s2,
    };
    let mut sd_log: Vec<f64> = (0..p).map(|j| cov[(j, j)].max(0.0).sqrt()).collect();
    let weakest = weakest_direction(&eig, names);
    for j in 0..p {
        if identifiable[j] && sd_log[j] > MAX_RELATIVE_SE {
            identifiable[j] = false;
            warnings.push(format!(
                "not identifiable: {} has a relative standard error of {:.0} % (weakest direction: {weakest}); excite more frequencies or measure another channel",
                names[j],
                100.0 * sd_log[j]
            ));
        }
    }
    let correlation = (0..p)
        .map(|i| {
            (0..p)
                .map(|j| {
                    if identifiable[i] && identifiable[j] {
                        cov[(i, j)] / (sd_log[i] * sd_log[j])
                    } else {
                        f64::NAN
                    }
                })
                .collect()
        })
        .collect();
    for j in 0..p {
        if !identifiable[j] {
            sd_log[j] = f64::NAN;
        }
    }
    Uncertainty {
        sd_log,
        correlation,
        identifiable,
        warnings,
        s2,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_duplicated_column_is_not_identifiable_and_the_rest_is() {
        // Columns 0 and 1 equal: only their sum is fixed; column 2 is free.
        // Discretely orthogonal columns, so column 2's variance is exact.
        let w = 2.0 * std::f64::consts::PI / 100.0;
        let j = DMatrix::from_fn(100, 3, |r, c| match c {
            0 | 1 => (3.0 * w * r as f64).cos(),
            _ => 10.0 * (5.0 * w * r as f64).sin(),
        });
        let names: Vec<String> = ["a", "b", "c"].iter().map(|s| s.to_string()).collect();
        let u = analyse(&j, 97.0, 97, &names);
        assert_eq!(u.identifiable, vec![false, false, true]);
        assert!(u.sd_log[0].is_nan() && u.sd_log[2].is_finite());
        let col2 = j.column(2).norm_squared();
        assert!((u.sd_log[2] - (1.0 / col2).sqrt()).abs() < 1e-9);
        assert!(
            u.warnings[0].contains("a (") && u.warnings[0].contains("b ("),
            "{:?}",
            u.warnings
        );
        assert!((u.correlation[2][2] - 1.0).abs() < 1e-12);
    }
}
