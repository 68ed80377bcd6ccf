//! The impact-hammer modal analysis policy (thesis Fig 3.6-3.7) behind
//! `rigscope identify --modal`: which channel is the hammer force and
//! which are the responses, the gap-free slice analysed, the checks on the
//! signals, the choice between per-hit H1 (separate hits) and Welch H1,
//! the band searched and every warning about what the data cannot carry.
//! The numbers come from `nonparam`. Pure: groups and blocks in, a
//! [`ModalAnalysis`] out; it must not read files or print (the CLI loads
//! the recording and draws the table).

use super::nonparam::{self, FrfEstimate, ImpactError, ModalPeak};
use crate::recording::{ChannelGroup, ChannelInfo, SampleBlock};
use std::collections::BTreeMap;

/// Quantities a hammer force is recorded as, in order of preference
/// (`force` is the harvester's force in the model; a hammer should be
/// `impact_force`, but a lone `force` channel is taken).
pub const INPUT_QUANTITIES: &[&str] = &["impact_force", "force"];

/// Least samples analysed.
pub const MIN_SAMPLES: usize = 64;

/// Impact records shorter than this many decay times of a mode cut its
/// response off (e^-4: 2 % left), and leakage widens its peak.
pub const MIN_DECAYS: f64 = 4.0;

/// Default lowest frequency searched, Hz.
pub const FROM_HZ: f64 = 0.3;

/// What to analyse: the flags of `identify --modal`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ModalRequest {
    /// The hammer channel by name (default: by [`INPUT_QUANTITIES`]).
    pub input: Option<String>,
    /// Response channels by name (default: every acceleration channel of
    /// the input's group).
    pub outputs: Vec<String>,
    /// Slice, seconds from the group's first sample.
    pub from_s: Option<f64>,
    pub to_s: Option<f64>,
    /// The group's first sample, when the blocks given are already only
    /// those of the slice (a recording read by its chunk index); `None`:
    /// the first sample of the blocks given.
    pub t0_ns: Option<i64>,
    /// Band searched for resonances.
    pub from_hz: Option<f64>,
    pub to_hz: Option<f64>,
}

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum ModalError {
    #[error("--input {name}: no such channel (channels: {channels})")]
    NoSuchInput { name: String, channels: String },
    #[error(
        "no hammer force channel (quantity {quantities}); name it with --input (channels: {channels})"
    )]
    NoForceChannel {
        quantities: String,
        channels: String,
    },
    #[error(
        "group {group} (the clock of hammer channel {input}) has no acceleration channel; name the responses with --output (channels: {channels})"
    )]
    NoAcceleration {
        group: String,
        input: String,
        channels: String,
    },
    #[error("--output {name}: that is the input channel")]
    OutputIsInput { name: String },
    #[error(
        "--output {name}: recorded in group {group}, on another clock than the hammer channel {input} (group {input_group})"
    )]
    OtherClock {
        name: String,
        group: String,
        input: String,
        input_group: String,
    },
    #[error("--output {name}: no such channel (channels: {channels})")]
    NoSuchOutput { name: String, channels: String },
    #[error(
        "group {group} holds {samples} samples{}: too short for a frequency response (at least {MIN_SAMPLES})",
        if *sliced { " between --from-s and --to-s" } else { "" }
    )]
    TooShort {
        group: String,
        samples: usize,
        sliced: bool,
    },
    #[error(
        "group {group} has a gap of {gap_s:.3} s at {at_s:.3} s: a modal analysis needs gap-free data; pick a span with --from-s and --to-s"
    )]
    Gap {
        group: String,
        gap_s: f64,
        at_s: f64,
    },
    #[error("{role} channel {channel} has a non-finite value at sample {sample}")]
    NonFinite {
        role: &'static str,
        channel: String,
        sample: usize,
    },
    #[error("{role} channel {channel} is flat (every sample {value} {unit})")]
    Flat {
        role: &'static str,
        channel: String,
        value: f64,
        unit: String,
    },
    #[error(
        "every acceleration channel of group {group} is flat; name the responses with --output"
    )]
    AllFlat { group: String },
    #[error("{input}: {source} (space the hits further apart)")]
    Impact {
        input: String,
        #[source]
        source: ImpactError,
    },
    #[error(
        "resonances searched from {from_hz} to {to_hz} Hz (--from-hz, --to-hz{}): need 0 <= F0 < F1 <= {nyquist_hz} Hz, half the {rate_hz} Hz rate",
        band_hz.map_or(String::new(), |b| format!("; the default top is where the force spectrum has fallen 10 dB, {b:.1} Hz"))
    )]
    Band {
        from_hz: f64,
        to_hz: f64,
        nyquist_hz: f64,
        rate_hz: f64,
        band_hz: Option<f64>,
    },
}

/// One resonance, as printed in the JSON.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Mode {
    pub natural_frequency_hz: f64,
    pub loss_factor: f64,
    pub damping_ratio: f64,
    pub coherence: f64,
    pub magnitude: f64,
}

impl From<&ModalPeak> for Mode {
    fn from(p: &ModalPeak) -> Self {
        Mode {
            natural_frequency_hz: p.freq_hz,
            loss_factor: p.loss_factor,
            damping_ratio: p.damping_ratio,
            coherence: p.coherence,
            magnitude: p.magnitude,
        }
    }
}

/// The `--format json` report.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct ModalReport {
    /// Resonances per output channel, lowest first.
    pub modal: BTreeMap<String, Vec<Mode>>,
    pub input: String,
    pub rate_hz: f64,
    /// "impact" (one record per hit) or "welch" (Hann segments).
    pub method: &'static str,
    /// Hits or Welch segments averaged.
    pub averages: usize,
    /// The resolution the data carry: 1 / record (or segment) length.
    pub resolution_hz: f64,
    /// Impact: the force spectrum is within 10 dB of its peak below this
    /// (the default top of the search); null for Welch.
    pub force_band_hz: Option<f64>,
    /// The band searched for resonances.
    pub from_hz: f64,
    pub to_hz: f64,
    pub warnings: Vec<String>,
}

/// The report with what a table draws from.
#[derive(Clone, Debug, PartialEq)]
pub struct ModalAnalysis {
    pub report: ModalReport,
    pub input: ChannelInfo,
    /// The responses analysed, in `frfs` and `modes` order.
    pub outputs: Vec<ChannelInfo>,
    pub frfs: Vec<FrfEstimate>,
    pub modes: Vec<Vec<ModalPeak>>,
}

/// H1 with its method, averages, resolution, force band and record length.
struct Estimate {
    frfs: Vec<FrfEstimate>,
    method: &'static str,
    averages: usize,
    resolution_hz: f64,
    band_hz: Option<f64>,
    record_s: Option<f64>,
}

/// The modal analysis of `blocks` (of `groups`) as `request` asks.
pub fn analyse(
    groups: &[ChannelGroup],
    blocks: &[SampleBlock],
    request: &ModalRequest,
) -> Result<ModalAnalysis, ModalError> {
    let (g, input) = input_channel(groups, request.input.as_deref())?;
    let group = &groups[g];
    let (mut outputs, explicit) = output_channels(groups, g, input, &request.outputs)?;
    let data = gather(group, blocks, g, request)?;
    let mut warnings = Vec::new();
    check_signal(&data.cols[input], &group.channels[input], "input")?;
    if explicit {
        for &c in &outputs {
            check_signal(&data.cols[c], &group.channels[c], "output")?;
        }
    } else {
        outputs.retain(|&c| {
            let checked = check_signal(&data.cols[c], &group.channels[c], "output");
            if let Err(e) = &checked {
                warnings.push(format!("{e}; left out"));
            }
            checked.is_ok()
        });
    }
    if outputs.is_empty() {
        return Err(ModalError::AllFlat {
            group: group.name.clone(),
        });
    }
    let input_name = &group.channels[input].name;
    let responses: Vec<&[f64]> = outputs.iter().map(|&c| data.cols[c].as_slice()).collect();
    let est = estimate(
        &data.cols[input],
        &responses,
        data.rate_hz,
        input_name,
        &mut warnings,
    )?;
    let (from_hz, to_hz) = band(request, &est, data.rate_hz, &mut warnings)?;
    let names: Vec<&str> = outputs
        .iter()
        .map(|&c| group.channels[c].name.as_str())
        .collect();
    let modes = modes(&est, &names, from_hz, to_hz, &mut warnings);
    let report = ModalReport {
        modal: names
            .iter()
            .zip(&modes)
            .map(|(n, m)| (n.to_string(), m.iter().map(Mode::from).collect()))
            .collect(),
        input: input_name.clone(),
        rate_hz: data.rate_hz,
        method: est.method,
        averages: est.averages,
        resolution_hz: est.resolution_hz,
        force_band_hz: est.band_hz,
        from_hz,
        to_hz,
        warnings,
    };
    Ok(ModalAnalysis {
        report,
        input: group.channels[input].clone(),
        outputs: outputs.iter().map(|&c| group.channels[c].clone()).collect(),
        frfs: est.frfs,
        modes,
    })
}

/// Per-hit H1 when the force is a sequence of separate hits, else Welch.
fn estimate(
    force: &[f64],
    responses: &[&[f64]],
    rate_hz: f64,
    input_name: &str,
    warnings: &mut Vec<String>,
) -> Result<Estimate, ModalError> {
    let (hits, baseline) = nonparam::find_hits(force, nonparam::TRIGGER);
    if !nonparam::impulsive(&hits, force.len()) {
        let seg = nonparam::segment_len(force.len());
        let frfs = nonparam::welch_h1_many(force, responses, rate_hz, seg);
        warnings.push(format!(
            "{input_name} is not a sequence of separate hits: Welch H1 over Hann segments of {seg} samples"
        ));
        return Ok(Estimate {
            averages: frfs[0].averages,
            resolution_hz: frfs[0].resolution_hz(),
            frfs,
            method: "welch",
            band_hz: None,
            record_s: None,
        });
    }
    let r = nonparam::impact_h1(force, responses, rate_hz, &hits, baseline).map_err(|source| {
        ModalError::Impact {
            input: input_name.to_string(),
            source,
        }
    })?;
    if r.dropped_last {
        warnings.push(
            "the last hit was left out: the data end before its record is as long as the others'"
                .into(),
        );
    }
    if r.hits.len() == 1 {
        warnings.push("one hit: the coherence is 1 by construction".into());
    }
    Ok(Estimate {
        averages: r.hits.len(),
        resolution_hz: rate_hz / r.record as f64,
        band_hz: Some(r.band_hz),
        record_s: Some(r.record as f64 / rate_hz),
        frfs: r.frfs,
        method: "impact",
    })
}

/// The band searched: the flags, else from [`FROM_HZ`] to the force band
/// (at most 0.45 x the rate).
fn band(
    request: &ModalRequest,
    est: &Estimate,
    rate_hz: f64,
    warnings: &mut Vec<String>,
) -> Result<(f64, f64), ModalError> {
    let nyquist_hz = rate_hz / 2.0;
    let from_hz = request.from_hz.unwrap_or(FROM_HZ);
    let to_hz = request
        .to_hz
        .unwrap_or_else(|| est.band_hz.unwrap_or(f64::INFINITY).min(0.45 * rate_hz));
    if from_hz.is_nan() || from_hz < 0.0 || to_hz.is_nan() || to_hz <= from_hz || to_hz > nyquist_hz
    {
        return Err(ModalError::Band {
            from_hz,
            to_hz,
            nyquist_hz,
            rate_hz,
            band_hz: est.band_hz,
        });
    }
    if let Some(band) = est.band_hz
        && to_hz > band
    {
        warnings.push(format!(
            "--to-hz {to_hz}: the hammer's force spectrum has fallen by 10 dB at {band:.1} Hz; \
             peaks above it may be noise (a harder tip excites higher)"
        ));
    }
    Ok((from_hz, to_hz))
}

/// The resolved resonances of each response, with warnings for the peaks
/// left out and for modes the records cut off.
fn modes(
    est: &Estimate,
    names: &[&str],
    from_hz: f64,
    to_hz: f64,
    warnings: &mut Vec<String>,
) -> Vec<Vec<ModalPeak>> {
    let resolution_hz = est.resolution_hz;
    let mut modes = Vec::new();
    for (name, f) in names.iter().zip(&est.frfs) {
        let (resolved, narrow) = nonparam::resolved_modes(f, from_hz, to_hz, resolution_hz);
        if !narrow.is_empty() {
            warnings.push(format!(
                "{name}: {} peak(s) left out as noise or unresolved (no half-power points, a \
                 half-power bandwidth under {} Hz, {} x the {} Hz resolution, a phase turn \
                 under {} degrees between them, or a random error of |H| over {} %)",
                narrow.len(),
                sig(nonparam::MIN_BANDWIDTH_BINS * resolution_hz),
                nonparam::MIN_BANDWIDTH_BINS,
                sig(resolution_hz),
                nonparam::MIN_PHASE_TURN_DEG,
                100.0 * nonparam::MAX_RANDOM_ERROR
            ));
        }
        modes.push(resolved);
    }
    if let Some(record_s) = est.record_s {
        for (name, m) in names.iter().zip(&modes) {
            for p in m
                .iter()
                .filter(|p| p.decay_time_s() * MIN_DECAYS > record_s)
            {
                warnings.push(format!(
                    "{name}: the {:.2} Hz mode decays in {:.2} s, the records are {record_s:.2} s: \
                     it has not died out by the next hit, so its peak is widened (leakage); \
                     hit at least {:.1} s apart",
                    p.freq_hz,
                    p.decay_time_s(),
                    MIN_DECAYS * p.decay_time_s()
                ));
            }
        }
    }
    modes
}

/// Four significant digits, as the CLI prints figures.
fn sig(x: f64) -> String {
    crate::format::sig(x, 4)
}

/// The group of the hammer channel `request` names (or finds by its
/// quantity): the one group an analysis reads.
pub fn input_group(groups: &[ChannelGroup], request: &ModalRequest) -> Result<usize, ModalError> {
    input_channel(groups, request.input.as_deref()).map(|(g, _)| g)
}

/// The hammer channel: `name`, else the first channel of an
/// [`INPUT_QUANTITIES`] quantity. (group, column).
fn input_channel(
    groups: &[ChannelGroup],
    name: Option<&str>,
) -> Result<(usize, usize), ModalError> {
    if let Some(name) = name {
        return find(groups, name).ok_or_else(|| ModalError::NoSuchInput {
            name: name.to_string(),
            channels: all_names(groups),
        });
    }
    for q in INPUT_QUANTITIES {
        let hit = groups.iter().enumerate().find_map(|(g, grp)| {
            grp.channels
                .iter()
                .position(|c| c.quantity == *q)
                .map(|c| (g, c))
        });
        if let Some(hit) = hit {
            return Ok(hit);
        }
    }
    Err(ModalError::NoForceChannel {
        quantities: INPUT_QUANTITIES.join(" or "),
        channels: all_names(groups),
    })
}

/// The response columns: `names` (on the input's clock), else every
/// acceleration channel of the input's group. Also whether they were
/// named.
fn output_channels(
    groups: &[ChannelGroup],
    g: usize,
    input: usize,
    names: &[String],
) -> Result<(Vec<usize>, bool), ModalError> {
    let group = &groups[g];
    if names.is_empty() {
        let cols: Vec<usize> = (0..group.channels.len())
            .filter(|&c| c != input && group.channels[c].quantity.ends_with("acceleration"))
            .collect();
        if cols.is_empty() {
            return Err(ModalError::NoAcceleration {
                group: group.name.clone(),
                input: group.channels[input].name.clone(),
                channels: all_names(groups),
            });
        }
        return Ok((cols, false));
    }
    let mut cols = Vec::new();
    for name in names {
        match find(groups, name) {
            Some((gg, c)) if gg == g => {
                if c == input {
                    return Err(ModalError::OutputIsInput { name: name.clone() });
                }
                if !cols.contains(&c) {
                    cols.push(c);
                }
            }
            Some((gg, _)) => {
                return Err(ModalError::OtherClock {
                    name: name.clone(),
                    group: groups[gg].name.clone(),
                    input: group.channels[input].name.clone(),
                    input_group: group.name.clone(),
                });
            }
            None => {
                return Err(ModalError::NoSuchOutput {
                    name: name.clone(),
                    channels: all_names(groups),
                });
            }
        }
    }
    Ok((cols, true))
}

fn find(groups: &[ChannelGroup], name: &str) -> Option<(usize, usize)> {
    groups.iter().enumerate().find_map(|(g, grp)| {
        grp.channels
            .iter()
            .position(|c| c.name == name)
            .map(|c| (g, c))
    })
}

fn all_names(groups: &[ChannelGroup]) -> String {
    let names: Vec<&str> = groups
        .iter()
        .flat_map(|g| g.channels.iter().map(|c| c.name.as_str()))
        .collect();
    if names.is_empty() {
        "none".into()
    } else {
        names.join(", ")
    }
}

/// One group's samples between `from_s` and `to_s`, as columns.
struct Columns {
    cols: Vec<Vec<f64>>,
    rate_hz: f64,
}

fn gather(
    group: &ChannelGroup,
    blocks: &[SampleBlock],
    g: usize,
    request: &ModalRequest,
) -> Result<Columns, ModalError> {
    let (from_s, to_s) = (request.from_s, request.to_s);
    let n = group.channels.len().max(1);
    let mut t: Vec<i64> = Vec::new();
    let mut rows: Vec<&[f64]> = Vec::new();
    for b in blocks.iter().filter(|b| usize::from(b.group) == g) {
        t.extend_from_slice(&b.t_source_ns);
        rows.extend(b.values.chunks_exact(n));
    }
    let total = t.len();
    let t0 = request.t0_ns.or(t.first().copied()).unwrap_or(0);
    let lo = from_s.map_or(i64::MIN, |s| t0 + (s * 1e9) as i64);
    let hi = to_s.map_or(i64::MAX, |s| t0 + (s * 1e9) as i64);
    let keep: Vec<usize> = (0..total).filter(|&k| (lo..hi).contains(&t[k])).collect();
    if keep.len() < MIN_SAMPLES {
        // Blocks read for a slice are already cut down to it.
        let pre_sliced = request.t0_ns.is_some() && (from_s.is_some() || to_s.is_some());
        return Err(ModalError::TooShort {
            group: group.name.clone(),
            samples: keep.len(),
            sliced: keep.len() < total || pre_sliced,
        });
    }
    let ts: Vec<i64> = keep.iter().map(|&k| t[k]).collect();
    let mut steps: Vec<i64> = ts.windows(2).map(|w| w[1] - w[0]).collect();
    steps.sort_unstable();
    let median = steps[steps.len() / 2].max(1);
    if let Some(w) = ts
        .windows(2)
        .find(|w| (w[1] - w[0]) as f64 > 1.5 * median as f64)
    {
        return Err(ModalError::Gap {
            group: group.name.clone(),
            gap_s: (w[1] - w[0]) as f64 * 1e-9,
            at_s: (w[0] - t0) as f64 * 1e-9,
        });
    }
    let cols = (0..group.channels.len())
        .map(|c| keep.iter().map(|&k| rows[k][c]).collect())
        .collect();
    Ok(Columns {
        cols,
        rate_hz: 1e9 / median as f64,
    })
}

/// Finite and not constant.
fn check_signal(v: &[f64], ch: &ChannelInfo, role: &'static str) -> Result<(), ModalError> {
    if let Some(sample) = v.iter().position(|x| !x.is_finite()) {
        return Err(ModalError::NonFinite {
            role,
            channel: ch.name.clone(),
            sample,
        });
    }
    let (lo, hi) = v
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
            (a.min(x), b.max(x))
        });
    if hi - lo <= 1e-12 * hi.abs().max(lo.abs()) {
        return Err(ModalError::Flat {
            role,
            channel: ch.name.clone(),
            value: lo,
            unit: ch.unit.clone(),
        });
    }
    Ok(())
}

#[cfg(test)]
#[path = "modal_tests.rs"]
mod tests;
