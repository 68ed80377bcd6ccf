//! `rigscope identify --modal`: the impact-hammer test of thesis Fig
//! 3.6-3.7. The hammer force in, accelerations out; H1 with coherence
//! averaged over the hits (or over Welch segments when the force is not a
//! sequence of separate hits), and per resonance its natural frequency,
//! half-power loss factor (eq 3.9) and damping ratio. No model, no fit:
//! the numbers come from `rigscope::identify::nonparam`.

use super::frf::sig;
use super::identify::{Format, IdentifyArgs, load};
use anyhow::{Result, bail};
use rigscope::identify::nonparam::{self, FrfEstimate, ModalPeak};
use rigscope::recording::{ChannelGroup, ChannelInfo, SampleBlock};
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

/// Quantities a hammer force is recorded as, in order of preference
/// (`force` is the harvester's force in the model; a hammer should be
/// `impact_force`, but a lone `force` channel is taken).
const INPUT_QUANTITIES: &[&str] = &["impact_force", "force"];

/// Least samples analysed.
const MIN_SAMPLES: usize = 64;

/// Impact records shorter than this many decay times of a mode cut its
/// response off (e^-4: 2 % left), and leakage widens its peak.
const MIN_DECAYS: f64 = 4.0;

/// One resonance, as printed in the JSON.
#[derive(serde::Serialize)]
struct Mode {
    natural_frequency_hz: f64,
    loss_factor: f64,
    damping_ratio: f64,
    coherence: f64,
    magnitude: f64,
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

#[derive(serde::Serialize)]
struct Report {
    /// Resonances per output channel, lowest first.
    modal: BTreeMap<String, Vec<Mode>>,
    input: String,
    rate_hz: f64,
    /// "impact" (one record per hit) or "welch" (Hann segments).
    method: &'static str,
    /// Hits or Welch segments averaged.
    averages: usize,
    /// The resolution the data carry: 1 / record (or segment) length.
    resolution_hz: f64,
    /// Impact: the force spectrum is within 10 dB of its peak below this
    /// (the default top of the search); null for Welch.
    force_band_hz: Option<f64>,
    /// The band searched for resonances.
    from_hz: f64,
    to_hz: f64,
    warnings: Vec<String>,
}

pub(super) fn run(args: &IdentifyArgs) -> Result<()> {
    let rig = args.rig.load()?;
    let file = args.file.display().to_string();
    let (groups, blocks) = load(&args.file, &rig)?;
    let (g, input) = input_channel(&groups, args.input.as_deref(), &file)?;
    let group = &groups[g];
    let (mut outputs, explicit) = output_channels(&groups, g, input, &args.output, &file)?;
    let data = gather(group, &blocks, g, args.from_s, args.to_s, &file)?;
    let mut warnings = Vec::new();
    check_signal(&data.cols[input], &group.channels[input], "input", &file)?;
    if explicit {
        for &c in &outputs {
            check_signal(&data.cols[c], &group.channels[c], "output", &file)?;
        }
    } else {
        outputs.retain(|&c| {
            let checked = check_signal(&data.cols[c], &group.channels[c], "output", &file);
            if let Err(e) = &checked {
                warnings.push(format!("{e}; left out"));
            }
            checked.is_ok()
        });
    }
    if outputs.is_empty() {
        bail!(
            "{file}: every acceleration channel of group {} is flat; name the responses with --output",
            group.name
        );
    }
    let force = &data.cols[input];
    let responses: Vec<&[f64]> = outputs.iter().map(|&c| data.cols[c].as_slice()).collect();
    let (hits, baseline) = nonparam::find_hits(force, nonparam::TRIGGER);
    let input_name = &group.channels[input].name;
    let (frfs, method, averages, resolution_hz, band_hz, record_s) = if nonparam::impulsive(
        &hits,
        force.len(),
    ) {
        let r =
            nonparam::impact_h1(force, &responses, data.rate_hz, &hits, baseline).map_err(|e| {
                anyhow::anyhow!("{file}: {input_name}: {e} (space the hits further apart)")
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
        let resolution = data.rate_hz / r.record as f64;
        (
            r.frfs,
            "impact",
            r.hits.len(),
            resolution,
            Some(r.band_hz),
            Some(r.record as f64 / data.rate_hz),
        )
    } else {
        let seg = nonparam::segment_len(force.len());
        let frfs = nonparam::welch_h1_many(force, &responses, data.rate_hz, seg);
        warnings.push(format!(
            "{input_name} is not a sequence of separate hits: Welch H1 over Hann segments of {seg} samples"
        ));
        let averages = frfs[0].averages;
        let resolution = frfs[0].resolution_hz();
        (frfs, "welch", averages, resolution, None, None)
    };
    let nyquist = data.rate_hz / 2.0;
    let from_hz = args.from_hz.unwrap_or(0.3);
    let to_hz = args
        .to_hz
        .unwrap_or_else(|| band_hz.unwrap_or(f64::INFINITY).min(0.45 * data.rate_hz));
    if from_hz.is_nan() || from_hz < 0.0 || to_hz.is_nan() || to_hz <= from_hz || to_hz > nyquist {
        bail!(
            "resonances searched from {from_hz} to {to_hz} Hz (--from-hz, --to-hz{}): need \
             0 <= F0 < F1 <= {nyquist} Hz, half the {} Hz rate of {file}",
            band_hz.map_or(String::new(), |b| format!(
                "; the default top is where the force spectrum has fallen 10 dB, {b:.1} Hz"
            )),
            data.rate_hz
        );
    }
    if let Some(band) = band_hz
        && to_hz > band
    {
        warnings.push(format!(
            "--to-hz {to_hz}: the hammer's force spectrum has fallen by 10 dB at {band:.1} Hz; \
             peaks above it may be noise (a harder tip excites higher)"
        ));
    }
    let mut modes: Vec<Vec<ModalPeak>> = Vec::new();
    for (&c, f) in outputs.iter().zip(&frfs) {
        let (resolved, narrow) = nonparam::resolved_modes(f, from_hz, to_hz, resolution_hz);
        if !narrow.is_empty() {
            warnings.push(format!(
                "{}: {} peak(s) left out as noise or unresolved (no half-power points, a \
                 half-power bandwidth under {} Hz, {} x the {} Hz resolution, a phase turn \
                 under {} degrees between them, or a random error of |H| over {} %)",
                group.channels[c].name,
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
    if let Some(record_s) = record_s {
        for (&c, m) in outputs.iter().zip(&modes) {
            for p in m
                .iter()
                .filter(|p| p.decay_time_s() * MIN_DECAYS > record_s)
            {
                warnings.push(format!(
                    "{}: the {:.2} Hz mode decays in {:.2} s, the records are {record_s:.2} s: \
                     it has not died out by the next hit, so its peak is widened (leakage); \
                     hit at least {:.1} s apart",
                    group.channels[c].name,
                    p.freq_hz,
                    p.decay_time_s(),
                    MIN_DECAYS * p.decay_time_s()
                ));
            }
        }
    }
    let report = Report {
        modal: outputs
            .iter()
            .zip(&modes)
            .map(|(&c, m)| {
                (
                    group.channels[c].name.clone(),
                    m.iter().map(Mode::from).collect(),
                )
            })
            .collect(),
        input: input_name.clone(),
        rate_hz: data.rate_hz,
        method,
        averages,
        resolution_hz,
        force_band_hz: band_hz,
        from_hz,
        to_hz,
        warnings,
    };
    match args.format {
        Format::Json => println!("{}", serde_json::to_string_pretty(&report)?),
        Format::Table => {
            let channels: Vec<&ChannelInfo> = outputs.iter().map(|&c| &group.channels[c]).collect();
            print!(
                "{}",
                table(
                    &rig.name,
                    &args.file,
                    &group.channels[input],
                    &channels,
                    &frfs,
                    &modes,
                    &report,
                )
            );
        }
    }
    Ok(())
}

/// The hammer channel: `--input` by name, else the first channel of an
/// [`INPUT_QUANTITIES`] quantity. (group, column).
fn input_channel(
    groups: &[ChannelGroup],
    name: Option<&str>,
    file: &str,
) -> Result<(usize, usize)> {
    if let Some(name) = name {
        return find(groups, name).ok_or_else(|| {
            anyhow::anyhow!(
                "--input {name}: {file} has no such channel (channels: {})",
                all_names(groups)
            )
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
    bail!(
        "{file}: no hammer force channel (quantity {}); name it with --input (channels: {})",
        INPUT_QUANTITIES.join(" or "),
        all_names(groups)
    )
}

/// The response columns: `--output` by name (on the input's clock), else
/// every acceleration channel of the input's group. Also whether they were
/// named.
fn output_channels(
    groups: &[ChannelGroup],
    g: usize,
    input: usize,
    names: &[String],
    file: &str,
) -> Result<(Vec<usize>, bool)> {
    let group = &groups[g];
    if names.is_empty() {
        let cols: Vec<usize> = (0..group.channels.len())
            .filter(|&c| c != input && group.channels[c].quantity.ends_with("acceleration"))
            .collect();
        if cols.is_empty() {
            bail!(
                "{file}: group {} (the clock of hammer channel {}) has no acceleration channel; \
                 name the responses with --output (channels: {})",
                group.name,
                group.channels[input].name,
                all_names(groups)
            );
        }
        return Ok((cols, false));
    }
    let mut cols = Vec::new();
    for name in names {
        match find(groups, name) {
            Some((gg, c)) if gg == g => {
                if c == input {
                    bail!("--output {name}: that is the input channel");
                }
                if !cols.contains(&c) {
                    cols.push(c);
                }
            }
            Some((gg, _)) => bail!(
                "--output {name}: {file} records it in group {}, on another clock than the \
                 hammer channel {} (group {})",
                groups[gg].name,
                group.channels[input].name,
                group.name
            ),
            None => bail!(
                "--output {name}: {file} has no such channel (channels: {})",
                all_names(groups)
            ),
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

/// One group's samples between `--from-s` and `--to-s`, as columns.
struct Columns {
    cols: Vec<Vec<f64>>,
    rate_hz: f64,
}

fn gather(
    group: &ChannelGroup,
    blocks: &[SampleBlock],
    g: usize,
    from_s: Option<f64>,
    to_s: Option<f64>,
    file: &str,
) -> Result<Columns> {
    let n = group.channels.len().max(1);
    let mut t: Vec<i64> = Vec::new();
    let mut rows: Vec<&[f64]> = Vec::new();
    for b in blocks.iter().filter(|b| usize::from(b.group) == g) {
        t.extend_from_slice(&b.t_source_ns);
        rows.extend(b.values.chunks_exact(n));
    }
    let total = t.len();
    let t0 = t.first().copied().unwrap_or(0);
    let lo = from_s.map_or(i64::MIN, |s| t0 + (s * 1e9) as i64);
    let hi = to_s.map_or(i64::MAX, |s| t0 + (s * 1e9) as i64);
    let keep: Vec<usize> = (0..total).filter(|&k| (lo..hi).contains(&t[k])).collect();
    if keep.len() < MIN_SAMPLES {
        bail!(
            "{file}: group {} holds {} samples{}: too short for a frequency response (at least {MIN_SAMPLES})",
            group.name,
            keep.len(),
            if keep.len() < total {
                " between --from-s and --to-s"
            } else {
                ""
            }
        );
    }
    let ts: Vec<i64> = keep.iter().map(|&k| t[k]).collect();
    let mut steps: Vec<i64> = ts.windows(2).map(|w| w[1] - w[0]).collect();
    steps.sort_unstable();
    let median = steps[steps.len() / 2].max(1);
    if let Some(w) = ts
        .windows(2)
        .find(|w| (w[1] - w[0]) as f64 > 1.5 * median as f64)
    {
        bail!(
            "{file}: group {} has a gap of {:.3} s at {:.3} s: a modal analysis needs gap-free data; \
             pick a span with --from-s and --to-s",
            group.name,
            (w[1] - w[0]) as f64 * 1e-9,
            (w[0] - t0) as f64 * 1e-9
        );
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
fn check_signal(v: &[f64], ch: &ChannelInfo, role: &str, file: &str) -> Result<()> {
    if let Some(k) = v.iter().position(|x| !x.is_finite()) {
        bail!(
            "{file}: {role} channel {} has a non-finite value at sample {k}",
            ch.name
        );
    }
    let (lo, hi) = v
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
            (a.min(x), b.max(x))
        });
    if hi - lo <= 1e-12 * hi.abs().max(lo.abs()) {
        bail!(
            "{file}: {role} channel {} is flat (every sample {lo} {})",
            ch.name,
            ch.unit
        );
    }
    Ok(())
}

#[allow(clippy::too_many_arguments)]
fn table(
    rig: &str,
    file: &Path,
    input: &ChannelInfo,
    outputs: &[&ChannelInfo],
    frfs: &[FrfEstimate],
    modes: &[Vec<ModalPeak>],
    r: &Report,
) -> String {
    let (from_hz, to_hz) = (r.from_hz, r.to_hz);
    let mut s = String::new();
    let what = match r.method {
        "impact" => format!("{} hits", r.averages),
        _ => format!("{} Welch segments", r.averages),
    };
    let _ = writeln!(
        s,
        "{rig}: modal analysis of {}: {} ({}, {}) in, {what} at {:.1} Hz, resolution {} Hz \
         (FFT grid {} Hz), resonances searched from {} to {} Hz",
        file.display(),
        input.name,
        input.quantity,
        input.unit,
        r.rate_hz,
        sig(r.resolution_hz),
        sig(frfs[0].resolution_hz()),
        sig(from_hz),
        sig(to_hz),
    );
    for (ch, m) in outputs.iter().zip(modes) {
        let _ = writeln!(
            s,
            "\n{} ({}, |H| in {} per {})",
            ch.name, ch.quantity, ch.unit, input.unit
        );
        if m.is_empty() {
            let _ = writeln!(
                s,
                "  no resonance with coherence >= 0.5 between {from_hz} and {to_hz} Hz"
            );
            continue;
        }
        let _ = writeln!(
            s,
            "  {:>12} {:>12} {:>14} {:>10} {:>12}",
            "f_n (Hz)", "loss factor", "damping ratio", "coherence", "|H|"
        );
        for p in m {
            let _ = writeln!(
                s,
                "  {:>12.3} {:>12} {:>14} {:>10.3} {:>12}",
                p.freq_hz,
                opt(p.loss_factor),
                opt(p.damping_ratio),
                p.coherence,
                sig(p.magnitude)
            );
        }
    }
    for w in &r.warnings {
        let _ = writeln!(s, "warning: {w}");
    }
    s
}

/// A figure, or "-" where the half-power points were not found.
fn opt(v: f64) -> String {
    if v.is_finite() {
        format!("{v:.4}")
    } else {
        "-".into()
    }
}
