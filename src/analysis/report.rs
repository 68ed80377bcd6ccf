//! The numbers of a test report, assembled from the analyses: per
//! recording its test segments, each dwell reduced (FRF points, damper
//! loop, mean power, efficiency), the load curves and power laws across
//! dwells and recordings, the data quality, and the fit diagnostics of an
//! identification. Every number behind a figure of the HTML report is
//! here, serialisable as the `--format json` output. Pure: datasets in,
//! a [`Report`] out; the caller reads recordings and runs `identify`.

use super::band::BandPoint;
use super::broadband::{H1Curve, h1_over_base};
use super::diagnostics::{ChannelDiagnostics, diagnose, parameter_warnings};
use super::harvest::{LoadCurve, LoadPoint, PowerLaw, cumulative_energy_j, efficiency};
use super::impact::ImpactSegment;
use super::loops::{DamperLoop, differentiate, loop_channels, step_loop};
use super::quality::ChannelQuality;
use super::segments::{Segment, SegmentKind, detect};
use super::stepped::{FrfPoint, StepReduction, reduce_step};
use super::{AnalysisError, harvest};
use crate::identify::{BaseInput, Dataset, Identification, SegmentPrediction};
use serde::Serialize;
use std::collections::BTreeMap;

/// Lags of the residual correlations and of the Ljung-Box test.
pub const LAGS: usize = 20;

/// One recording handed to the report.
pub struct RecordingInput<'a> {
    /// The file, as the user named it.
    pub file: String,
    pub rig_name: String,
    /// The longest gap-free stretch of the fit group.
    pub data: &'a Dataset,
    /// The recorded name of each of `data.outputs`, and of the input.
    pub output_names: Vec<String>,
    pub input_name: String,
    /// The harvester's load from the recording's own rig, ohm.
    pub load_ohm: Option<f64>,
    pub quality: BTreeMap<String, ChannelQuality>,
}

#[derive(Clone, Debug, Serialize)]
pub struct RecordingSummary {
    pub file: String,
    pub rig: String,
    pub rate_hz: f64,
    pub duration_s: f64,
    pub input: String,
    pub channels: Vec<String>,
    pub load_resistance_ohm: Option<f64>,
    pub harvested_energy_j: Option<f64>,
    pub quality_findings: Vec<String>,
}

#[derive(Clone, Debug, Serialize)]
pub struct SegmentReport {
    pub recording: String,
    pub kind: SegmentKind,
    pub from_s: f64,
    pub to_s: f64,
    pub freq_hz: Option<f64>,
    pub sweep_hz: Option<(f64, f64)>,
    pub amplitude_m: Option<f64>,
    pub frf: BTreeMap<String, FrfPoint>,
    pub base_thd: Option<f64>,
    pub c_eq_ns_per_m: Option<f64>,
    #[serde(rename = "loop")]
    pub damper_loop: Option<DamperLoop>,
    /// The last whole cycle of the loop, at most `LOOP_POINTS` points of
    /// (relative displacement m, relative velocity m/s, force N).
    pub loop_points: Vec<[f64; 3]>,
    pub mean_power_w: Option<f64>,
    pub mechanical_power_w: Option<f64>,
    pub efficiency: Option<f64>,
    /// Sweeps, random and road segments: H1 with coherence of each
    /// channel over the base displacement (`broadband`).
    pub h1: BTreeMap<String, H1Curve>,
    /// Impact segments: H1 of each response over the hammer force (per
    /// newton), the resonances and the model's FRF (`impact`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub impact: Option<ImpactSegment>,
}

impl SegmentReport {
    /// A segment of `kind` over `from_s..to_s` with no analysis yet.
    pub fn empty(recording: String, kind: SegmentKind, (from_s, to_s): (f64, f64)) -> Self {
        SegmentReport {
            recording,
            kind,
            from_s,
            to_s,
            freq_hz: None,
            sweep_hz: None,
            amplitude_m: None,
            frf: BTreeMap::new(),
            base_thd: None,
            c_eq_ns_per_m: None,
            damper_loop: None,
            loop_points: Vec::new(),
            mean_power_w: None,
            mechanical_power_w: None,
            efficiency: None,
            h1: BTreeMap::new(),
            impact: None,
        }
    }
}

#[derive(Clone, Debug, Serialize)]
pub struct LoadSeries {
    pub freq_hz: f64,
    pub amplitude_m: f64,
    pub curve: LoadCurve,
}

#[derive(Clone, Debug, Serialize)]
pub struct AmplitudeSeries {
    pub recording: String,
    pub freq_hz: f64,
    /// (amplitude m, mean power W) per dwell.
    pub points: Vec<(f64, f64)>,
    pub law: PowerLaw,
}

#[derive(Clone, Debug, Serialize)]
pub struct Report {
    pub recordings: Vec<RecordingSummary>,
    pub segments: Vec<SegmentReport>,
    pub load_curves: Vec<LoadSeries>,
    pub power_against_amplitude: Vec<AmplitudeSeries>,
    pub fit: Option<serde_json::Value>,
    /// Why there is no fit where one cannot be run (an impact test).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub fit_note: Option<String>,
    /// Model FRF magnitude per channel of the rig the report was given
    /// (and, with a fit, of the fitted rig), (Hz, magnitude) pairs.
    pub model_frf: BTreeMap<String, Vec<[f64; 2]>>,
    pub fitted_frf: BTreeMap<String, Vec<[f64; 2]>>,
    /// The fitted rig's FRF with its 95 % band from the parameter
    /// covariance (`band`: linearised, finite-difference sensitivities).
    pub fitted_frf_band: BTreeMap<String, Vec<BandPoint>>,
    /// Per recording (file as named), the model FRF of the rig with that
    /// recording's own load (from its stored rig), (Hz, magnitude) pairs.
    pub recording_model_frf: BTreeMap<String, BTreeMap<String, Vec<[f64; 2]>>>,
    pub quality: BTreeMap<String, ChannelQuality>,
    pub warnings: Vec<String>,
}

impl Report {
    /// A report with nothing in it yet.
    pub fn empty() -> Report {
        Report {
            recordings: Vec::new(),
            segments: Vec::new(),
            load_curves: Vec::new(),
            power_against_amplitude: Vec::new(),
            fit: None,
            fit_note: None,
            model_frf: BTreeMap::new(),
            fitted_frf: BTreeMap::new(),
            fitted_frf_band: BTreeMap::new(),
            recording_model_frf: BTreeMap::new(),
            quality: BTreeMap::new(),
            warnings: Vec::new(),
        }
    }
}

/// Build the report of `inputs`, with the fit section when `fit` is given.
pub fn build(inputs: &[RecordingInput], fit: Option<FitInput>) -> Result<Report, AnalysisError> {
    let mut report = Report::empty();
    let several = inputs.len() > 1;
    for r in inputs {
        let (summary, segments) = recording(r, &mut report.warnings)?;
        report.recordings.push(summary);
        report.segments.extend(segments);
        report.add_quality(&r.file, &r.quality, several);
    }
    report.load_curves = load_curves(inputs, &report.segments);
    report.power_against_amplitude = amplitude_series(&report.segments);
    if let Some(f) = fit {
        report.fit = Some(fit_section(&f)?);
    }
    Ok(report)
}

/// Each channel's quality findings as the recordings table lists them
/// (`channel: finding`), at the recording's nominal rate.
pub(super) fn quality_findings(
    quality: &BTreeMap<String, ChannelQuality>,
    rate_hz: f64,
) -> Vec<String> {
    (quality.iter())
        .flat_map(|(ch, q)| {
            q.findings(rate_hz)
                .into_iter()
                .map(move |f| format!("{ch}: {f}"))
        })
        .collect()
}

impl Report {
    /// A recording's channel quality, keyed by channel, or by
    /// `file:channel` when the report covers `several` recordings.
    pub(super) fn add_quality(
        &mut self,
        file: &str,
        quality: &BTreeMap<String, ChannelQuality>,
        several: bool,
    ) {
        for (ch, q) in quality {
            let key = if several {
                format!("{file}:{ch}")
            } else {
                ch.clone()
            };
            self.quality.insert(key, q.clone());
        }
    }
}

fn recording(
    r: &RecordingInput,
    warnings: &mut Vec<String>,
) -> Result<(RecordingSummary, Vec<SegmentReport>), AnalysisError> {
    let d = r.data;
    let found = detect(&d.input, d.rate_hz)?;
    if found.is_empty() {
        warnings.push(format!(
            "{}: no test segment found (the base does not move?)",
            r.file
        ));
    }
    let mut out = Vec::new();
    for s in &found {
        out.push(segment(r, s, warnings)?);
    }
    let energy = match (find(r, "voltage"), r.load_ohm) {
        (Some(v), Some(load)) => {
            let p: Vec<f64> = v.iter().map(|v| v * v / load).collect();
            cumulative_energy_j(&p, d.rate_hz)?.last().copied()
        }
        _ => None,
    };
    let quality_findings = quality_findings(&r.quality, d.rate_hz);
    let summary = RecordingSummary {
        file: r.file.clone(),
        rig: r.rig_name.clone(),
        rate_hz: d.rate_hz,
        duration_s: d.input.len() as f64 / d.rate_hz,
        input: r.input_name.clone(),
        channels: r.output_names.clone(),
        load_resistance_ohm: r.load_ohm,
        harvested_energy_j: energy,
        quality_findings,
    };
    Ok((summary, out))
}

/// The output of `quantity` (harvester 0), if recorded.
fn find<'a>(r: &'a RecordingInput, quantity: &str) -> Option<&'a [f64]> {
    r.data
        .outputs
        .iter()
        .find(|o| o.quantity == quantity && o.harvester == 0)
        .map(|o| &o.values[..])
}

fn segment(
    r: &RecordingInput,
    s: &Segment,
    warnings: &mut Vec<String>,
) -> Result<SegmentReport, AnalysisError> {
    let d = r.data;
    let mut rep = SegmentReport {
        freq_hz: s.freq_hz,
        sweep_hz: s.sweep_hz,
        amplitude_m: (d.input_kind == BaseInput::Displacement).then_some(s.amplitude),
        ..SegmentReport::empty(r.file.clone(), s.kind, (s.from_s, s.to_s))
    };
    if let Some(band) = broadband_band(s, d.rate_hz) {
        let (a, b) = (
            (s.from_s * d.rate_hz).round() as usize,
            ((s.to_s * d.rate_hz).round() as usize).min(d.input.len()),
        );
        let names = named_slices(r, a, b);
        match h1_over_base(&d.input[a..b], d.input_kind, &names, d.rate_hz, band) {
            Ok(h1) => rep.h1 = h1,
            Err(e) => warnings.push(format!(
                "{}: {} segment at {:.2}-{:.2} s: {e}",
                r.file,
                s.kind.name(),
                s.from_s,
                s.to_s
            )),
        }
    }
    let (SegmentKind::Sine, Some(f)) = (s.kind, s.freq_hz) else {
        return Ok(rep);
    };
    // The second half of the dwell: past the transient of the step change.
    let a = ((s.from_s + s.to_s) / 2.0 * d.rate_hz).round() as usize;
    let b = ((s.to_s * d.rate_hz).round() as usize).min(d.input.len());
    let names = named_slices(r, a, b);
    let step: StepReduction =
        reduce_step(&d.input[a..b], d.input_kind, &names, d.rate_hz, Some(f))?;
    rep.amplitude_m = Some(step.amplitude_m);
    rep.base_thd = Some(step.base_thd);
    rep.frf = step.frf;
    let slice = |q: &str| find(r, q).map(|v| &v[a..b]);
    let quantities: Vec<(&str, usize)> = d
        .outputs
        .iter()
        .map(|o| (o.quantity.as_str(), o.harvester))
        .collect();
    if let Some(c) = loop_channels(&quantities) {
        let out = |k: usize| &d.outputs[k].values[a..b];
        let l = step_loop(
            out(c.force),
            out(c.displacement),
            c.velocity.map(out),
            d.rate_hz,
            f,
        )?;
        rep.loop_points = l.points;
        rep.c_eq_ns_per_m = Some(l.numbers.c_eq_ns_per_m);
        rep.damper_loop = Some(l.numbers);
    }
    if let (Some(v), Some(load)) = (slice("voltage"), r.load_ohm) {
        rep.mean_power_w = Some(harvest::mean_power_w(v, load)?);
    }
    if let (Some(force), BaseInput::Displacement) = (slice("base_force"), d.input_kind) {
        let v = differentiate(&d.input[a..b], d.rate_hz);
        let p = harvest::mechanical_power_w(force, &v)?;
        rep.mechanical_power_w = Some(p);
        match (
            rep.mean_power_w,
            efficiency(rep.mean_power_w.unwrap_or(0.0), p),
        ) {
            (Some(_), Ok(e)) => rep.efficiency = Some(e),
            (Some(_), Err(e)) => warnings.push(format!("{} at {f:.2} Hz: {e}", r.file)),
            _ => {}
        }
    }
    Ok(rep)
}

/// Samples `a..b` of every output, by recorded name.
fn named_slices<'a>(r: &'a RecordingInput, a: usize, b: usize) -> Vec<(String, &'a [f64])> {
    r.output_names
        .iter()
        .zip(&r.data.outputs)
        .map(|(n, o)| (n.clone(), &o.values[a..b]))
        .collect()
}

/// The band H1 is reported on: a sweep's (widened by a fifth each way),
/// or up to 0.45 of the rate for random and road motion; None for the
/// other kinds.
fn broadband_band(s: &Segment, rate_hz: f64) -> Option<(f64, f64)> {
    let top = 0.45 * rate_hz;
    match (s.kind, s.sweep_hz) {
        (SegmentKind::Sweep, Some((a, b))) => Some((a.min(b) / 1.2, (a.max(b) * 1.2).min(top))),
        (SegmentKind::Sweep | SegmentKind::Random | SegmentKind::Road, _) => Some((0.0, top)),
        _ => None,
    }
}

/// Points drawn per loop.
pub use super::loops::LOOP_POINTS;

/// The model FRF magnitude of each named output on `freqs_hz` (single
/// input 0), for drawing against the measured points.
pub fn model_frf(
    ss: &crate::model::StateSpace,
    channels: &[(String, String, usize)],
    freqs_hz: &[f64],
) -> BTreeMap<String, Vec<[f64; 2]>> {
    use crate::model::{InputPattern, frf};
    let resp: Vec<_> = freqs_hz
        .iter()
        .map(|f| frf::response(ss, &InputPattern::Single(0), *f))
        .collect();
    let mut out = BTreeMap::new();
    for (name, quantity, harvester) in channels {
        let Some(o) = ss
            .outputs
            .iter()
            .position(|o| o.quantity == quantity && o.harvester == Some(*harvester))
        else {
            continue;
        };
        let pts = freqs_hz
            .iter()
            .zip(&resp)
            .map(|(f, h)| [*f, h[o].norm()])
            .filter(|p| p[1].is_finite())
            .collect();
        out.insert(name.clone(), pts);
    }
    out
}

/// Dwells at the same frequency (1 %) and amplitude (5 %) in recordings
/// with three or more different loads make a load curve.
fn load_curves(inputs: &[RecordingInput], segs: &[SegmentReport]) -> Vec<LoadSeries> {
    let load_of = |file: &str| {
        inputs
            .iter()
            .find(|r| r.file == file)
            .and_then(|r| r.load_ohm)
    };
    let dwells: Vec<(&SegmentReport, f64, f64, f64)> = segs
        .iter()
        .filter_map(|s| Some((s, s.freq_hz?, s.amplitude_m?, s.mean_power_w?)))
        .filter(|(s, ..)| s.kind == SegmentKind::Sine)
        .collect();
    let mut out: Vec<LoadSeries> = Vec::new();
    for (_, f, a, _) in &dwells {
        if out
            .iter()
            .any(|l| close(l.freq_hz, *f, 0.01) && close(l.amplitude_m, *a, 0.05))
        {
            continue;
        }
        let mut points: Vec<LoadPoint> = Vec::new();
        for (s, f2, a2, p) in &dwells {
            let Some(load) = load_of(&s.recording) else {
                continue;
            };
            if close(*f, *f2, 0.01)
                && close(*a, *a2, 0.05)
                && !points.iter().any(|q| close(q.load_ohm, load, 1e-9))
            {
                points.push(LoadPoint {
                    load_ohm: load,
                    mean_power_w: *p,
                });
            }
        }
        if let Ok(curve) = LoadCurve::new(points) {
            out.push(LoadSeries {
                freq_hz: *f,
                amplitude_m: *a,
                curve,
            });
        }
    }
    out
}

/// Per recording and frequency (1 %), dwells at two or more amplitudes
/// (5 % apart) give the power law of power against amplitude.
fn amplitude_series(segs: &[SegmentReport]) -> Vec<AmplitudeSeries> {
    let mut out: Vec<AmplitudeSeries> = Vec::new();
    for s in segs {
        let (Some(f), Some(_), Some(_)) = (s.freq_hz, s.amplitude_m, s.mean_power_w) else {
            continue;
        };
        if s.kind != SegmentKind::Sine
            || out
                .iter()
                .any(|o| o.recording == s.recording && close(o.freq_hz, f, 0.01))
        {
            continue;
        }
        let mut points: Vec<(f64, f64)> = Vec::new();
        for t in segs
            .iter()
            .filter(|t| t.recording == s.recording && t.kind == SegmentKind::Sine)
        {
            if let (Some(f2), Some(a), Some(p)) = (t.freq_hz, t.amplitude_m, t.mean_power_w)
                && close(f, f2, 0.01)
                && !points.iter().any(|q| close(q.0, a, 0.05))
            {
                points.push((a, p));
            }
        }
        if points.len() >= 2
            && let Ok(law) = PowerLaw::fit(&points)
        {
            out.push(AmplitudeSeries {
                recording: s.recording.clone(),
                freq_hz: f,
                points,
                law,
            });
        }
    }
    out
}

fn close(a: f64, b: f64, rel: f64) -> bool {
    (a - b).abs() <= rel * a.abs().max(b.abs())
}

/// An identification with what it was fitted to and its predictions.
pub struct FitInput<'a> {
    pub result: &'a Identification,
    pub segments: &'a [Dataset],
    pub predictions: &'a [SegmentPrediction],
    /// Recorded name of each output of the segments, in their order.
    pub output_names: &'a [String],
}

/// identify's JSON with `ljung_box_p` per channel, the `diagnostics`
/// (NRMSE, correlograms) and the parameter warnings added.
pub fn fit_section(f: &FitInput) -> Result<serde_json::Value, AnalysisError> {
    let mut diagnostics: BTreeMap<String, ChannelDiagnostics> = BTreeMap::new();
    // The longest segment carries the diagnostics (correlations across a
    // gap mean nothing).
    let Some(k) = (0..f.segments.len()).max_by_key(|&k| f.segments[k].samples()) else {
        return Err(AnalysisError::Degenerate {
            what: "fit diagnostics".into(),
            why: "no segment".into(),
        });
    };
    let (d, p) = (&f.segments[k], &f.predictions[k]);
    for (o, name) in d.outputs.iter().zip(f.output_names) {
        let Some(pred) = p
            .channels
            .iter()
            .find(|c| c.quantity == o.quantity && c.harvester == o.harvester)
        else {
            continue;
        };
        let n = o.values.len().min(pred.values.len());
        diagnostics.insert(
            name.clone(),
            diagnose(&o.values[..n], &pred.values[..n], &d.input[..n], LAGS)?,
        );
    }
    let names: Vec<String> = f.result.parameters.iter().map(|(n, _)| n.clone()).collect();
    let values: Vec<f64> = f.result.parameters.iter().map(|(_, p)| p.value).collect();
    let stds: Vec<f64> = f.result.parameters.iter().map(|(_, p)| p.std).collect();
    let mut v = serde_json::to_value(f.result).map_err(|e| AnalysisError::Degenerate {
        what: "fit".into(),
        why: e.to_string(),
    })?;
    let lb: BTreeMap<&String, f64> = diagnostics
        .iter()
        .map(|(k, d)| (k, d.ljung_box_p))
        .collect();
    v["ljung_box_p"] = serde_json::json!(lb);
    v["diagnostics"] = serde_json::json!(diagnostics);
    v["diagnostic_warnings"] = serde_json::json!(parameter_warnings(
        &names,
        &values,
        &stds,
        &f.result.correlation
    ));
    Ok(v)
}
