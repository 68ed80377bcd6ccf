//! H1 with coherence of the broadband segments (sweeps, random and road
//! motion): the Welch estimate of `identify::nonparam` (the one the live
//! view draws), turned into each channel over the base displacement, kept
//! on the segment's band, masked where the coherence is below
//! [`MIN_COHERENCE`] and thinned to at most [`MAX_POINTS`] log-spaced bins
//! for the report. Owns that presentation step only; it must not estimate
//! spectra itself (that is `welch_h1_many`) nor find the segments.

use super::{AnalysisError, check_finite, check_rate};
use crate::identify::BaseInput;
use crate::identify::nonparam::{segment_len, welch_h1_many};
use serde::Serialize;
use std::collections::BTreeMap;
use std::f64::consts::PI;

/// Bins with a lower ordinary coherence carry no magnitude or phase.
pub const MIN_COHERENCE: f64 = 0.9;
/// Bins kept per channel (log-spaced over the band).
pub const MAX_POINTS: usize = 300;

/// One channel's H1 over the base displacement on a segment.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct H1Curve {
    pub freq_hz: Vec<f64>,
    /// |H1| in the channel's unit per metre of base displacement; null
    /// where the coherence is below `min_coherence`.
    pub magnitude: Vec<Option<f64>>,
    pub phase_deg: Vec<Option<f64>>,
    pub coherence: Vec<f64>,
    pub min_coherence: f64,
    /// Welch segments averaged, and their length in samples.
    pub averages: usize,
    pub segment_samples: usize,
}

/// H1 and coherence of every channel over the base on `band_hz`, from
/// `base` (`kind` says displacement or acceleration) and the channels
/// sampled with it at `rate_hz`.
pub fn h1_over_base(
    base: &[f64],
    kind: BaseInput,
    channels: &[(String, &[f64])],
    rate_hz: f64,
    band_hz: (f64, f64),
) -> Result<BTreeMap<String, H1Curve>, AnalysisError> {
    check_rate(rate_hz)?;
    check_finite("base", base)?;
    let seg = segment_len(base.len());
    if base.len() < 2 * seg || seg < 64 {
        return Err(AnalysisError::TooShort {
            what: "H1 (two Welch segments)".into(),
            got: base.len(),
            needed: 2 * seg.max(64),
        });
    }
    let mut outputs = Vec::with_capacity(channels.len());
    for (name, v) in channels {
        check_finite(name, v)?;
        super::check_same_len(name, base, v)?;
        outputs.push(*v);
    }
    let est = welch_h1_many(base, &outputs, rate_hz, seg);
    let Some(first) = est.first() else {
        return Ok(BTreeMap::new());
    };
    let bins = kept_bins(&first.freq_hz, band_hz);
    let mut out = BTreeMap::new();
    for ((name, _), e) in channels.iter().zip(&est) {
        let mut c = H1Curve {
            freq_hz: Vec::with_capacity(bins.len()),
            magnitude: Vec::with_capacity(bins.len()),
            phase_deg: Vec::with_capacity(bins.len()),
            coherence: Vec::with_capacity(bins.len()),
            min_coherence: MIN_COHERENCE,
            averages: e.averages,
            segment_samples: seg,
        };
        for &k in &bins {
            let f = e.freq_hz[k];
            let w2 = (2.0 * PI * f).powi(2);
            // Over displacement: Y/X = (Y/A)(A/X), A = -w^2 X.
            let h = match kind {
                BaseInput::Displacement => e.h[k],
                BaseInput::Acceleration => -e.h[k] * w2,
            };
            let good = e.coherence[k] >= MIN_COHERENCE && h.norm().is_finite();
            c.freq_hz.push(f);
            c.coherence.push(e.coherence[k]);
            c.magnitude.push(good.then(|| h.norm()));
            c.phase_deg.push(good.then(|| h.arg().to_degrees()));
        }
        out.insert(name.clone(), c);
    }
    Ok(out)
}

/// Indices of the bins inside `band_hz` (DC excluded), at most
/// `MAX_POINTS` of them, log-spaced when there are more.
fn kept_bins(freq_hz: &[f64], (lo, hi): (f64, f64)) -> Vec<usize> {
    let inside: Vec<usize> = (1..freq_hz.len())
        .filter(|&k| freq_hz[k] >= lo && freq_hz[k] <= hi)
        .collect();
    if inside.len() <= MAX_POINTS {
        return inside;
    }
    let (a, b) = (
        freq_hz[inside[0]].ln(),
        freq_hz[*inside.last().unwrap()].ln(),
    );
    let mut kept: Vec<usize> = Vec::with_capacity(MAX_POINTS);
    let mut next = 0;
    for m in 0..MAX_POINTS {
        let target = (a + (b - a) * m as f64 / (MAX_POINTS - 1) as f64).exp();
        while next + 1 < inside.len() && freq_hz[inside[next]] < target {
            next += 1;
        }
        if kept.last() != Some(&inside[next]) {
            kept.push(inside[next]);
        }
    }
    kept
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::analysis::testdata::{halbach, response};
    use crate::model::Model;
    use crate::model::frf::{self, InputPattern};

    #[test]
    fn sweep_h1_agrees_with_the_model_where_coherent() {
        let rig = halbach(&[]);
        let rate = 500.0;
        let rec = response(
            &rig,
            "chirp:from_hz=2,to_hz=30,amplitude_m=0.002",
            rate,
            0.0,
            40.0,
            0.01,
            3,
        );
        let base = rec.channel("base_displacement");
        let v = rec.channel("voltage");
        let h1 = h1_over_base(
            base,
            BaseInput::Displacement,
            &[("v".to_string(), v)],
            rate,
            (2.0, 30.0),
        )
        .unwrap();
        let c = &h1["v"];
        assert!(c.freq_hz.len() > 20 && c.freq_hz.len() <= MAX_POINTS);
        let ss = Model::from_rig(&rig).unwrap().ss;
        let o = ss
            .outputs
            .iter()
            .position(|o| o.quantity == "voltage")
            .unwrap();
        let mut checked = 0;
        for (k, f) in c.freq_hz.iter().enumerate() {
            let Some(m) = c.magnitude[k] else { continue };
            if *f < 4.0 || *f > 25.0 {
                continue;
            }
            let truth = frf::response(&ss, &InputPattern::Single(0), *f)[o].norm();
            assert!((m - truth).abs() < 0.1 * truth, "{f} Hz: {m} vs {truth}");
            checked += 1;
        }
        assert!(checked > 10, "only {checked} coherent bins");
    }

    #[test]
    fn noise_is_masked() {
        use rand::{RngExt, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        let mut noise = |_| rng.random_range(-0.5..0.5);
        let base: Vec<f64> = (0..8192).map(&mut noise).collect();
        let other: Vec<f64> = (0..8192).map(&mut noise).collect();
        let h1 = h1_over_base(
            &base,
            BaseInput::Displacement,
            &[("n".to_string(), &other)],
            1000.0,
            (1.0, 400.0),
        )
        .unwrap();
        let c = &h1["n"];
        let masked = c.magnitude.iter().filter(|m| m.is_none()).count();
        assert!(
            masked > c.magnitude.len() * 9 / 10,
            "{masked} of {}",
            c.magnitude.len()
        );
    }
}
