//! Impact (hammer) tests in the report: a recording with a measured
//! hammer force and no base motion. The modal analysis of
//! `identify::modal` (H1 of each response over the force, averaged over
//! the hits, with coherence; resonances by the half-power method) becomes
//! one report segment of kind `impact`, found from the force channel
//! (`segments::detect` over the force: its impulsive windows) and spanning
//! the hits' records; beside it the model's FRF of each response per
//! newton of a hit on the top mass and the model's modes, for the figures.
//! Owns that step only: it must not estimate spectra (that is `nonparam`)
//! nor read files (the `report` command does).

use super::report::{RecordingSummary, Report, SegmentReport, quality_findings};
use super::segments::{SegmentKind, detect};
use super::{AnalysisError, ChannelQuality, check_finite};
use crate::identify::modal::{ModalAnalysis, Mode};
use crate::identify::nonparam::{self, C64, FrfEstimate};
use crate::model::Model;
use crate::model::mechanics::Mechanics;
use nalgebra::{DMatrix, DVector};
use serde::Serialize;
use std::collections::BTreeMap;
use std::f64::consts::PI;

/// Bins with a lower coherence carry no magnitude or phase.
pub const MIN_COHERENCE: f64 = super::broadband::MIN_COHERENCE;
/// Bins kept per channel: log-spaced over the band, plus every bin within
/// a half-power bandwidth of a resonance found (the peaks stay whole).
pub const MAX_POINTS: usize = 400;

/// Where the model is hit: the hammer's force acts on the top mass (the
/// body point of the first corner) with the base held still.
pub const MODEL_HIT: &str = "top mass";

/// Why there is no base-driven fit of an impact test.
pub const FIT_NOTE: &str = "No base-driven fit: an impact test has a measured hammer force and no base motion, so the model's input is missing. The natural frequencies and loss factors above are the modal fit (half-power method on H1 over the hammer force, as `rigscope identify --modal`).";

/// One response's H1 over the hammer force.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ImpactCurve {
    /// The unit of `magnitude`: the channel's unit per the force's.
    pub unit: String,
    pub freq_hz: Vec<f64>,
    /// |H1| in `unit`; null where the coherence is below `min_coherence`.
    pub magnitude: Vec<Option<f64>>,
    pub phase_deg: Vec<Option<f64>>,
    pub coherence: Vec<f64>,
    pub min_coherence: f64,
}

/// A mode of the model (eigenvalues of the rig's state matrix).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ModelMode {
    pub natural_frequency_hz: f64,
    pub damping_ratio: f64,
    pub loss_factor: f64,
}

/// The impact part of a report segment.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ImpactSegment {
    /// The hammer channel every FRF here is over, and its quantity and
    /// unit: magnitudes are per newton of hammer force, not per metre of
    /// base displacement.
    pub input: String,
    pub frf_over: String,
    pub input_unit: String,
    /// "impact" (H1 over separate hits) or "welch".
    pub method: &'static str,
    /// Hits (or Welch segments) averaged.
    pub averages: usize,
    pub resolution_hz: f64,
    pub force_band_hz: Option<f64>,
    pub from_hz: f64,
    pub to_hz: f64,
    pub h1: BTreeMap<String, ImpactCurve>,
    /// Resonances found per channel (`identify --modal`'s `modal`).
    pub modes: BTreeMap<String, Vec<Mode>>,
    /// Where the model FRF is hit, and its FRF per newton (Hz, |H|).
    pub model_hit: &'static str,
    pub model_frf: BTreeMap<String, Vec<[f64; 2]>>,
    pub model_modes: Vec<ModelMode>,
}

/// One impact recording handed to the report.
pub struct ImpactRecording<'a> {
    pub file: String,
    pub rig_name: String,
    pub analysis: &'a ModalAnalysis,
    /// The hammer column as analysed, at `analysis.report.rate_hz`.
    pub force: &'a [f64],
    pub load_ohm: Option<f64>,
    pub quality: BTreeMap<String, ChannelQuality>,
    /// The rig's model, for the model FRF and modes.
    pub model: Option<&'a Model>,
}

/// The report of impact recordings: one `impact` segment each, no fit.
pub fn build(inputs: &[ImpactRecording]) -> Result<Report, AnalysisError> {
    let mut report = Report {
        fit_note: Some(FIT_NOTE.into()),
        ..Report::empty()
    };
    let several = inputs.len() > 1;
    for r in inputs {
        let rate_hz = r.analysis.report.rate_hz;
        check_finite("hammer force", r.force)?;
        let quality_findings = quality_findings(&r.quality, rate_hz);
        report.recordings.push(RecordingSummary {
            file: r.file.clone(),
            rig: r.rig_name.clone(),
            rate_hz,
            duration_s: r.force.len() as f64 / rate_hz,
            input: r.analysis.input.name.clone(),
            channels: r.analysis.outputs.iter().map(|c| c.name.clone()).collect(),
            load_resistance_ohm: r.load_ohm,
            harvested_energy_j: None,
            quality_findings,
        });
        for w in &r.analysis.report.warnings {
            report.warnings.push(format!("{}: {w}", r.file));
        }
        match segment(r)? {
            Some(s) => report.segments.push(s),
            None => report.warnings.push(format!(
                "{}: no impact found in {} (no window of the force is impulsive)",
                r.file, r.analysis.input.name
            )),
        }
        report.add_quality(&r.file, &r.quality, several);
    }
    Ok(report)
}

/// The impact segment of one recording: from the first impulsive window
/// of the force to the end of the last hit's record; None when no window
/// is impulsive.
fn segment(r: &ImpactRecording) -> Result<Option<SegmentReport>, AnalysisError> {
    let a = r.analysis;
    let rate_hz = a.report.rate_hz;
    let found = detect(r.force, rate_hz)?;
    let Some(first) = found.iter().find(|s| s.kind == SegmentKind::Impact) else {
        return Ok(None);
    };
    let last = found
        .iter()
        .rfind(|s| s.kind == SegmentKind::Impact)
        .unwrap_or(first);
    let duration_s = r.force.len() as f64 / rate_hz;
    let to_s = match a.report.method {
        // The last hit used, and its record (1 / resolution long).
        "impact" => {
            let (hits, _) = nonparam::find_hits(r.force, nonparam::TRIGGER);
            let pre = hits.iter().map(|h| h.len()).max().unwrap_or(0).max(2);
            let used = a.report.averages.min(hits.len());
            hits.get(used.wrapping_sub(1)).map_or(last.to_s, |h| {
                (h.start.saturating_sub(pre)) as f64 / rate_hz + 1.0 / a.report.resolution_hz
            })
        }
        _ => duration_s,
    };
    let mut h1 = BTreeMap::new();
    let mut model_channels = Vec::new();
    for ((ch, f), m) in a.outputs.iter().zip(&a.frfs).zip(&a.modes) {
        let unit = format!("{} per {}", ch.unit, a.input.unit);
        h1.insert(
            ch.name.clone(),
            curve(f, m, unit, a.report.from_hz, a.report.to_hz)?,
        );
        model_channels.push((ch.name.clone(), ch.quantity.clone()));
    }
    let grid = crate::model::frf::log_grid(a.report.from_hz.max(0.1), a.report.to_hz, 300);
    let (model_frf, model_modes) = match r.model {
        Some(m) => (
            model_frf_per_newton(&m.mechanics, &model_channels, &grid),
            crate::model::frf::modes(&m.ss)
                .iter()
                .map(|m| ModelMode {
                    natural_frequency_hz: m.natural_freq_hz,
                    damping_ratio: m.damping_ratio,
                    loss_factor: 2.0 * m.damping_ratio,
                })
                .collect(),
        ),
        None => (BTreeMap::new(), Vec::new()),
    };
    let impact = ImpactSegment {
        input: a.input.name.clone(),
        frf_over: a.input.quantity.clone(),
        input_unit: a.input.unit.clone(),
        method: a.report.method,
        averages: a.report.averages,
        resolution_hz: a.report.resolution_hz,
        force_band_hz: a.report.force_band_hz,
        from_hz: a.report.from_hz,
        to_hz: a.report.to_hz,
        h1,
        modes: a.report.modal.clone(),
        model_hit: MODEL_HIT,
        model_frf,
        model_modes,
    };
    let range = (first.from_s, to_s.clamp(first.to_s, duration_s));
    Ok(Some(SegmentReport {
        impact: Some(impact),
        ..SegmentReport::empty(r.file.clone(), SegmentKind::Impact, range)
    }))
}

/// One response's H1 on the band searched, masked below
/// [`MIN_COHERENCE`], thinned to log-spaced bins plus the bins around each
/// resonance found.
fn curve(
    f: &FrfEstimate,
    modes: &[nonparam::ModalPeak],
    unit: String,
    from_hz: f64,
    to_hz: f64,
) -> Result<ImpactCurve, AnalysisError> {
    let inside: Vec<usize> = (1..f.freq_hz.len())
        .filter(|&k| f.freq_hz[k] >= from_hz && f.freq_hz[k] <= to_hz)
        .collect();
    if inside.is_empty() {
        return Err(AnalysisError::Degenerate {
            what: "impact H1".into(),
            why: format!("no frequency bin between {from_hz} and {to_hz} Hz"),
        });
    }
    let mut kept: Vec<usize> = if inside.len() <= MAX_POINTS {
        inside.clone()
    } else {
        let (a, b) = (
            f.freq_hz[inside[0]].ln(),
            f.freq_hz[*inside.last().unwrap_or(&inside[0])].ln(),
        );
        (0..MAX_POINTS)
            .filter_map(|m| {
                let target = (a + (b - a) * m as f64 / (MAX_POINTS - 1) as f64).exp();
                inside.iter().copied().find(|&k| f.freq_hz[k] >= target)
            })
            .collect()
    };
    for p in modes {
        let half = 0.5 * p.freq_hz * p.loss_factor.min(0.5);
        let half = if half.is_finite() {
            half
        } else {
            0.05 * p.freq_hz
        };
        kept.extend(
            inside
                .iter()
                .copied()
                .filter(|&k| (f.freq_hz[k] - p.freq_hz).abs() <= 1.5 * half),
        );
    }
    kept.sort_unstable();
    kept.dedup();
    let mut c = ImpactCurve {
        unit,
        freq_hz: Vec::with_capacity(kept.len()),
        magnitude: Vec::with_capacity(kept.len()),
        phase_deg: Vec::with_capacity(kept.len()),
        coherence: Vec::with_capacity(kept.len()),
        min_coherence: MIN_COHERENCE,
    };
    for k in kept {
        let h = f.h[k];
        let good = f.coherence[k] >= MIN_COHERENCE && h.norm().is_finite();
        c.freq_hz.push(f.freq_hz[k]);
        c.coherence.push(f.coherence[k]);
        c.magnitude.push(good.then(|| h.norm()));
        c.phase_deg.push(good.then(|| h.arg().to_degrees()));
    }
    Ok(c)
}

/// Which mass and which derivative a response quantity is, for the model
/// FRF: (top, power of i omega).
fn response_of(quantity: &str) -> Option<(bool, i32)> {
    let (mass, what) = quantity.split_once('_')?;
    let top = match mass {
        "top" => true,
        "bottom" => false,
        _ => return None,
    };
    let power = match what {
        "displacement" => 0,
        "velocity" => 1,
        "acceleration" => 2,
        _ => return None,
    };
    Some((top, power))
}

/// The model FRF per newton of a hammer hit on the top mass (base held
/// still) of each (name, quantity) response, on `freqs_hz`:
/// `(K - w^2 M + i w C + i w sum_h G_h^2 / (R_h + i w L_h) s_h s_h^T) q = b F`
/// (the harvester's current, eliminated from the circuit equation of
/// `mechanics`, acts as a frequency-dependent damper), with `b` the top
/// point's row. Channels of other quantities are left out.
pub fn model_frf_per_newton(
    m: &Mechanics,
    channels: &[(String, String)],
    freqs_hz: &[f64],
) -> BTreeMap<String, Vec<[f64; 2]>> {
    let Some(corner) = m.corners.first() else {
        return BTreeMap::new();
    };
    let n = m.dof();
    let b: DVector<C64> = corner.body.map(|v| C64::new(v, 0.0));
    let solved: Vec<Option<DVector<C64>>> = freqs_hz
        .iter()
        .map(|&f| {
            let w = 2.0 * PI * f;
            let iw = C64::new(0.0, w);
            let mut z = DMatrix::<C64>::from_fn(n, n, |r, c| {
                C64::new(m.stiffness[(r, c)] - w * w * m.mass[(r, c)], 0.0) + iw * m.damping[(r, c)]
            });
            for t in &m.transducers {
                let g2 = t.gain_v_s_per_m * t.gain_v_s_per_m;
                let y = iw * g2
                    / (C64::new(t.circuit_resistance_ohm(), 0.0) + iw * t.coil_inductance_h);
                z += (&t.strut * t.strut.transpose()).map(|v| y * v);
            }
            z.lu().solve(&b)
        })
        .collect();
    let mut out = BTreeMap::new();
    for (name, quantity) in channels {
        let Some((top, power)) = response_of(quantity) else {
            continue;
        };
        let row = if top { &corner.body } else { &corner.wheel };
        let pts: Vec<[f64; 2]> = freqs_hz
            .iter()
            .zip(&solved)
            .filter_map(|(&f, q)| {
                let q = q.as_ref()?;
                let x: C64 = row.iter().zip(q.iter()).map(|(r, v)| v * *r).sum();
                let h = x * C64::new(0.0, 2.0 * PI * f).powi(power);
                Some([f, h.norm()]).filter(|p| p[1].is_finite())
            })
            .collect();
        out.insert(name.clone(), pts);
    }
    out
}

#[cfg(test)]
#[path = "impact_tests.rs"]
mod tests;
