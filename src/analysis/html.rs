//! The HTML test report: one self-contained page (inline SVG figures made
//! with `plotters`' SVG backend, inline CSS, no scripts, no network) from a
//! [`Report`]. Colours are fixed across figures: measured blue, model
//! orange, fitted model green, residual red. Owns the layout; it must not
//! compute analyses (every number comes from the report) nor write files.

use super::report::{Report, SegmentReport};
use super::segments::SegmentKind;
mod impact;
mod numbers;

use crate::format::{interval, sig};
use numbers::{num, num_within, tick};
use plotters::prelude::*;
use std::fmt::Write as _;

const MEASURED: RGBColor = RGBColor(31, 119, 180);
const MODEL: RGBColor = RGBColor(255, 127, 14);
const FITTED: RGBColor = RGBColor(44, 160, 44);
const RESIDUAL: RGBColor = RGBColor(214, 39, 40);
const SIZE: (u32, u32) = (560, 340);

/// The whole page.
pub fn render(r: &Report) -> String {
    let mut h = String::new();
    h.push_str("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>rigscope report</title>\n<style>");
    h.push_str("body{font-family:sans-serif;margin:2em;max-width:1200px;color:#222}table{border-collapse:collapse;margin:0.5em 0 1.5em}td,th{border:1px solid #bbb;padding:3px 8px;text-align:right}td{white-space:nowrap}th{background:#eee}td:first-child,th:first-child{text-align:left}.figs{display:flex;flex-wrap:wrap;gap:12px}.warn{color:#a40}svg{break-inside:avoid}figure{margin:0;width:560px;break-inside:avoid}figcaption{font-size:13px;max-width:560px;padding:2px 0 0 70px}.key{margin-right:1em;white-space:nowrap}@media print{body{margin:0}}");
    h.push_str("</style></head><body>\n<h1>rigscope test report</h1>\n");
    recordings(&mut h, r);
    quality(&mut h, r);
    segments(&mut h, r);
    impact::tables(&mut h, r);
    h.push_str("<h2>Figures</h2>\n<div class=\"figs\">\n");
    frf_figures(&mut h, r);
    impact::figures(&mut h, r);
    loop_figures(&mut h, r);
    harvest_figures(&mut h, r);
    h.push_str("</div>\n");
    fit(&mut h, r);
    if !r.warnings.is_empty() {
        h.push_str("<h2>Warnings</h2><ul>");
        for w in &r.warnings {
            let _ = write!(h, "<li class=\"warn\">{}</li>", esc(w));
        }
        h.push_str("</ul>");
    }
    h.push_str("\n</body></html>\n");
    h
}

/// A JSON number, NaN when absent.
fn json_f64(v: &serde_json::Value) -> f64 {
    v.as_f64().unwrap_or(f64::NAN)
}

fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

fn recordings(h: &mut String, r: &Report) {
    h.push_str("<h2>Recordings</h2>\n<table><tr><th>file</th><th>rig</th><th>rate, Hz</th><th>duration, s</th><th>input</th><th>channels</th><th>load, ohm</th><th>harvested energy, J</th><th>quality</th></tr>\n");
    for s in &r.recordings {
        let findings = if s.quality_findings.is_empty() {
            "clean".to_string()
        } else {
            s.quality_findings.join("; ")
        };
        let _ = writeln!(
            h,
            "<tr><td>{}</td><td>{}</td><td>{}</td><td>{:.2}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>",
            esc(&s.file),
            esc(&s.rig),
            num(Some(s.rate_hz)),
            s.duration_s,
            esc(&s.input),
            esc(&s.channels.join(", ")),
            num(s.load_resistance_ohm),
            num(s.harvested_energy_j),
            esc(&findings)
        );
    }
    h.push_str("</table>\n");
}

fn quality(h: &mut String, r: &Report) {
    h.push_str("<h2>Data quality</h2>\n<table><tr><th>channel</th><th>samples</th><th>clipped, s</th><th>gaps</th><th>missing, s</th><th>drops</th><th>offset (mean)</th><th>clock steps back</th><th>measured rate, Hz</th><th>not finite</th></tr>\n");
    for (ch, q) in &r.quality {
        let _ = writeln!(
            h,
            "<tr><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>",
            esc(ch),
            q.samples,
            num(Some(q.clipped_s)),
            q.gaps,
            num(Some(q.gap_s)),
            q.drops,
            num(Some(q.offset)),
            q.clock_backwards,
            num(Some(q.measured_rate_hz)),
            q.non_finite
        );
    }
    h.push_str("</table>\n");
}

fn segments(h: &mut String, r: &Report) {
    h.push_str("<h2>Test segments</h2>\n<p>Dwells are reduced over their second half (past the transient) by harmonic least squares at the drive frequency.</p>\n<table><tr><th>recording</th><th>kind</th><th>from, s</th><th>to, s</th><th>frequency, Hz</th><th>base amplitude, m</th><th>base THD</th><th>c_eq, N s/m</th><th>loop asymmetry</th><th>mean power, W</th><th>input power, W</th><th>efficiency</th></tr>\n");
    for s in &r.segments {
        let freq = match (s.freq_hz, s.sweep_hz) {
            (Some(f), _) => num(Some(f)),
            (None, Some((a, b))) => format!("{a:.2} to {b:.2}"),
            _ => "-".into(),
        };
        let _ = writeln!(
            h,
            "<tr><td>{}</td><td>{}</td><td>{:.2}</td><td>{:.2}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>",
            esc(&s.recording),
            s.kind.name(),
            s.from_s,
            s.to_s,
            freq,
            num(s.amplitude_m),
            num(s.base_thd),
            num(s.c_eq_ns_per_m),
            num(s.damper_loop.as_ref().map(|l| l.asymmetry)),
            num(s.mean_power_w),
            num(s.mechanical_power_w),
            num(s.efficiency)
        );
    }
    h.push_str("</table>\n");
    let dwells: Vec<&SegmentReport> = r.segments.iter().filter(|s| !s.frf.is_empty()).collect();
    if dwells.is_empty() {
        return;
    }
    let channels: Vec<&String> = dwells[0].frf.keys().collect();
    h.push_str("<h3>FRF points (channel over base displacement, per metre; std one sigma)</h3>\n");
    // Three channels a table: wider tables run off a printed page.
    for group in channels.chunks(3) {
        frf_table(h, &dwells, group);
    }
}

fn frf_table(h: &mut String, dwells: &[&SegmentReport], channels: &[&String]) {
    h.push_str("<table><tr><th>recording</th><th>frequency, Hz</th>");
    for c in channels {
        let _ = write!(
            h,
            "<th>{0} |H|</th><th>{0} phase, deg</th><th>std</th><th>THD</th>",
            esc(c)
        );
    }
    h.push_str("</tr>\n");
    for s in dwells {
        let _ = write!(
            h,
            "<tr><td>{}</td><td>{}</td>",
            esc(&s.recording),
            num(s.freq_hz)
        );
        for c in channels {
            match s.frf.get(*c) {
                Some(p) => {
                    let _ = write!(
                        h,
                        "<td>{}</td><td>{}</td><td>{}</td><td>{}</td>",
                        num_within(p.magnitude, p.std),
                        num_within(p.phase_deg, p.phase_std_deg),
                        sig(p.std, 2),
                        num(Some(p.thd))
                    );
                }
                None => h.push_str("<td>-</td><td>-</td><td>-</td><td>-</td>"),
            }
        }
        h.push_str("</tr>\n");
    }
    h.push_str("</table>\n");
}

/// A figure's SVG, or a visible note of why it could not be drawn. The
/// font is registered first: plotters lays out every label with it.
fn figure(h: &mut String, draw: impl FnOnce(&mut String) -> Result<(), String>) {
    let mut svg = String::new();
    let drawn = crate::font::register()
        .map_err(|e| e.to_string())
        .and_then(|()| draw(&mut svg));
    match drawn {
        Ok(()) => h.push_str(&svg),
        Err(e) => {
            let _ = write!(h, "<p class=\"warn\">figure not drawn: {}</p>", esc(&e));
        }
    }
    h.push('\n');
}

fn bounds(v: impl Iterator<Item = f64>, log: bool) -> Option<(f64, f64)> {
    let (lo, hi) = v
        .filter(|x| x.is_finite() && (!log || *x > 0.0))
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), x| {
            (l.min(x), h.max(x))
        });
    if !lo.is_finite() {
        return None;
    }
    Some(if log {
        (lo / 1.5, hi * 1.5)
    } else {
        let pad = 0.08 * (hi - lo).max(1e-12 * hi.abs().max(1e-300));
        (lo - pad, hi + pad)
    })
}

/// One recording's part of an FRF figure: its dwells' points (Hz,
/// magnitude, std), its broadband H1 runs (coherent bins only) and the
/// model of its own rig.
struct RecordingFrf {
    label: String,
    points: Vec<(f64, f64, f64)>,
    h1_runs: Vec<Vec<(f64, f64)>>,
    model: Vec<[f64; 2]>,
}

/// The channels with an FRF point or an H1 curve, in name order.
fn frf_channels(r: &Report) -> Vec<String> {
    let mut out: Vec<String> = r
        .segments
        .iter()
        .flat_map(|s| s.frf.keys().chain(s.h1.keys()))
        .cloned()
        .collect();
    out.sort();
    out.dedup();
    out
}

fn recording_frfs(r: &Report, ch: &str) -> Vec<RecordingFrf> {
    let several = r.recordings.len() > 1;
    r.recordings
        .iter()
        .map(|rec| {
            let segs = || r.segments.iter().filter(|s| s.recording == rec.file);
            let points = segs()
                .filter_map(|s| {
                    let p = s.frf.get(ch)?;
                    Some((s.freq_hz?, p.magnitude, p.std))
                })
                .collect();
            let h1_runs = segs()
                .filter_map(|s| s.h1.get(ch))
                .flat_map(|c| coherent_runs(&c.freq_hz, &c.magnitude))
                .collect();
            let model = r
                .recording_model_frf
                .get(&rec.file)
                .unwrap_or(&r.model_frf)
                .get(ch)
                .cloned()
                .unwrap_or_default();
            let label = match (several, rec.load_resistance_ohm) {
                (true, Some(load)) => format!("{} ohm", num(Some(load))),
                (true, None) => rec.file.clone(),
                (false, _) => String::new(),
            };
            RecordingFrf {
                label,
                points,
                h1_runs,
                model,
            }
        })
        .collect()
}

/// The runs of consecutive bins with a magnitude (coherent), two or more
/// bins long, as (Hz, magnitude) lines.
fn coherent_runs(freq_hz: &[f64], magnitude: &[Option<f64>]) -> Vec<Vec<(f64, f64)>> {
    let (mut runs, mut run) = (Vec::new(), Vec::new());
    for (f, m) in freq_hz.iter().zip(magnitude) {
        match m {
            Some(m) if *m > 0.0 => run.push((*f, *m)),
            _ if run.len() > 1 => runs.push(std::mem::take(&mut run)),
            _ => run.clear(),
        }
    }
    if run.len() > 1 {
        runs.push(run);
    }
    runs
}

fn with_label(what: &str, label: &str) -> String {
    if label.is_empty() {
        what.to_string()
    } else {
        format!("{what}, {label}")
    }
}

/// A legend entry drawn in HTML under a figure (a legend inside the plot
/// hides the curves): colour, mark and label.
struct LegendEntry {
    colour: RGBAColor,
    mark: &'static str,
    label: String,
}

fn css(c: RGBAColor) -> String {
    format!("rgba({},{},{},{})", c.0, c.1, c.2, c.3)
}

/// `<figure>` with the SVG drawn by `draw` and its legend.
fn figure_with_legend(
    h: &mut String,
    legend: &[LegendEntry],
    draw: impl FnOnce(&mut String) -> Result<(), String>,
) {
    h.push_str("<figure>");
    figure(h, draw);
    h.push_str("<figcaption>");
    for e in legend {
        let _ = write!(
            h,
            "<span class=\"key\"><span style=\"color:{}\">{}</span> {}</span> ",
            css(e.colour),
            e.mark,
            esc(&e.label)
        );
    }
    h.push_str("</figcaption></figure>\n");
}

/// Log bounds widened to whole decades, so a log axis always carries at
/// least two labelled ticks (plotters labels few within one decade).
fn decades((lo, hi): (f64, f64)) -> (f64, f64) {
    (
        10f64.powf(lo.log10().floor()),
        10f64
            .powf(hi.log10().ceil())
            .max(10f64.powf(lo.log10().floor() + 1.0)),
    )
}

fn frf_figures(h: &mut String, r: &Report) {
    for ch in frf_channels(r) {
        let recs = recording_frfs(r, &ch);
        let band = r.fitted_frf_band.get(&ch).cloned().unwrap_or_default();
        let fitted = r.fitted_frf.get(&ch).cloned().unwrap_or_default();
        let shade = |k: usize| match recs.len() {
            1 => 1.0,
            n => 0.35 + 0.65 * k as f64 / (n - 1) as f64,
        };
        let mut legend = Vec::new();
        if !band.is_empty() {
            legend.push(LegendEntry {
                colour: FITTED.mix(0.3),
                mark: "&#9632;",
                label: "fitted model, 95 % band".into(),
            });
        }
        for (k, rec) in recs.iter().enumerate() {
            let (model, measured) = (MODEL.mix(shade(k)), MEASURED.mix(shade(k)));
            if !rec.model.is_empty() {
                let label = match rec.label.as_str() {
                    "" => "model (rig file)".to_string(),
                    l => format!("model, {l}"),
                };
                legend.push(LegendEntry {
                    colour: model,
                    mark: "&#9472;&#9472;",
                    label,
                });
            }
            if !rec.h1_runs.is_empty() {
                let label = with_label(
                    &format!(
                        "measured H1 (coherence >= {})",
                        super::broadband::MIN_COHERENCE
                    ),
                    &rec.label,
                );
                legend.push(LegendEntry {
                    colour: measured,
                    mark: "&#9472;",
                    label,
                });
            }
            if !rec.points.is_empty() {
                legend.push(LegendEntry {
                    colour: measured,
                    mark: ["&#9679;", "&#9650;", "&#10005;"][k % 3],
                    label: with_label("measured dwell (+-2 std)", &rec.label),
                });
            }
        }
        if !fitted.is_empty() {
            legend.push(LegendEntry {
                colour: FITTED.mix(1.0),
                mark: "&#9472;&#9472;",
                label: "fitted model".into(),
            });
        }
        figure_with_legend(h, &legend, |svg| {
            let xs = recs.iter().flat_map(|c| {
                let pts = c.points.iter().map(|p| p.0);
                let h1 = c.h1_runs.iter().flatten().map(|p| p.0);
                pts.chain(h1).chain(c.model.iter().map(|p| p[0]))
            });
            let ys = recs.iter().flat_map(|c| {
                let pts = c.points.iter().map(|p| p.1);
                let h1 = c.h1_runs.iter().flatten().map(|p| p.1);
                pts.chain(h1).chain(c.model.iter().map(|p| p[1]))
            });
            let bys = band.iter().flat_map(|b| [b.lo_95, b.hi_95]);
            let ys = ys.chain(fitted.iter().map(|p| p[1])).chain(bys);
            let ((x0, x1), (y0, y1)) = (
                bounds(xs, true).ok_or("no points")?,
                decades(bounds(ys, true).ok_or("no points")?),
            );
            let root = SVGBackend::with_string(svg, SIZE).into_drawing_area();
            root.fill(&WHITE).map_err(|e| e.to_string())?;
            let mut c = frf_chart(
                &root,
                format!("FRF of {ch} over base displacement"),
                ((x0, x1), (y0, y1)),
                format!("|{ch}| per m of base"),
            )?;
            let err = |e: DrawingAreaErrorKind<_>| e.to_string();
            if !band.is_empty() {
                let mut poly: Vec<(f64, f64)> = band.iter().map(|b| (b.freq_hz, b.hi_95)).collect();
                poly.extend(band.iter().rev().map(|b| (b.freq_hz, b.lo_95)));
                c.draw_series(std::iter::once(Polygon::new(
                    poly,
                    FITTED.mix(0.3).filled(),
                )))
                .map_err(err)?;
            }
            // Models first, the fitted model over them, the measurements on top.
            for (k, rec) in recs.iter().enumerate() {
                if !rec.model.is_empty() {
                    let line = rec.model.iter().map(|p| (p[0], p[1]));
                    c.draw_series(LineSeries::new(line, MODEL.mix(shade(k)).stroke_width(2)))
                        .map_err(err)?;
                }
            }
            if !fitted.is_empty() {
                let line = fitted.iter().map(|p| (p[0], p[1]));
                c.draw_series(LineSeries::new(line, FITTED.stroke_width(2)))
                    .map_err(err)?;
            }
            for (k, rec) in recs.iter().enumerate() {
                let measured = MEASURED.mix(shade(k));
                for run in &rec.h1_runs {
                    let line = LineSeries::new(run.iter().copied(), measured.stroke_width(2));
                    c.draw_series(line).map_err(err)?;
                }
                c.draw_series(rec.points.iter().map(|&(f, m, s)| {
                    let bar = vec![(f, (m - 2.0 * s).max(m * 0.5)), (f, m + 2.0 * s)];
                    PathElement::new(bar, measured.stroke_width(1))
                }))
                .map_err(err)?;
                let pts = rec.points.iter().map(|&(f, m, _)| (f, m));
                // Recordings differ by marker: circles, triangles, crosses.
                match k % 3 {
                    0 => c.draw_series(pts.map(|p| Circle::new(p, 4, measured.filled()))),
                    1 => c.draw_series(pts.map(|p| TriangleMarker::new(p, 5, measured.filled()))),
                    _ => c.draw_series(pts.map(|p| Cross::new(p, 4, measured.stroke_width(2)))),
                }
                .map_err(err)?;
            }
            root.present().map_err(|e| e.to_string())
        });
    }
}

fn loop_figures(h: &mut String, r: &Report) {
    let loops: Vec<&SegmentReport> = r
        .segments
        .iter()
        .filter(|s| s.loop_points.len() > 2)
        .collect();
    if loops.is_empty() {
        return;
    }
    for (axis, idx, unit, scale) in [
        ("relative displacement, mm", 0usize, "F-x", 1e3),
        ("relative velocity, m/s", 1, "F-v", 1.0),
    ] {
        figure(h, |svg| {
            let all = || loops.iter().flat_map(|s| s.loop_points.iter());
            let (x0, x1) = bounds(all().map(|p| p[idx] * scale), false).ok_or("no points")?;
            let (y0, y1) = bounds(all().map(|p| p[2]), false).ok_or("no points")?;
            let root = SVGBackend::with_string(svg, SIZE).into_drawing_area();
            root.fill(&WHITE).map_err(|e| e.to_string())?;
            let mut c = ChartBuilder::on(&root)
                .caption(
                    format!("Harvester damper loops ({unit}), later dwells darker"),
                    ("sans-serif", 16),
                )
                .margin(8)
                .x_label_area_size(40)
                .y_label_area_size(70)
                .build_cartesian_2d(x0..x1, y0..y1)
                .map_err(|e| e.to_string())?;
            c.configure_mesh()
                .x_desc(axis)
                .y_desc("force, N")
                .x_label_formatter(&|v| tick(*v, x1 - x0))
                .y_label_formatter(&|v| tick(*v, y1 - y0))
                .label_style(("sans-serif", 12))
                .draw()
                .map_err(|e| e.to_string())?;
            let n = loops.len().max(2) as f64;
            for (k, s) in loops.iter().enumerate() {
                let shade = MEASURED.mix(0.35 + 0.65 * k as f64 / (n - 1.0));
                c.draw_series(LineSeries::new(
                    s.loop_points.iter().map(|p| (p[idx] * scale, p[2])),
                    shade,
                ))
                .map_err(|e| e.to_string())?;
            }
            root.present().map_err(|e| e.to_string())
        });
    }
}

fn harvest_figures(h: &mut String, r: &Report) {
    for l in &r.load_curves {
        let pts: Vec<(f64, f64)> = l
            .curve
            .points
            .iter()
            .map(|p| (p.load_ohm, p.mean_power_w * 1e3))
            .collect();
        let title = format!(
            "Power against load at {:.2} Hz, {:.2} mm (peak {:.2} ohm)",
            l.freq_hz,
            l.amplitude_m * 1e3,
            l.curve.peak_load_ohm
        );
        scatter(
            h,
            &title,
            "load resistance, ohm",
            "mean power, mW",
            &pts,
            (true, false),
            true,
        );
    }
    for a in &r.power_against_amplitude {
        let pts: Vec<(f64, f64)> = a.points.iter().map(|p| (p.0 * 1e3, p.1 * 1e3)).collect();
        let title = format!(
            "Power against amplitude at {:.2} Hz (exponent {:.3})",
            a.freq_hz, a.law.exponent
        );
        scatter(
            h,
            &title,
            "base amplitude, mm",
            "mean power, mW",
            &pts,
            (true, true),
            true,
        );
    }
    let dwells: Vec<(f64, f64)> = r
        .segments
        .iter()
        .filter(|s| s.kind == SegmentKind::Sine)
        .filter_map(|s| Some((s.freq_hz?, s.mean_power_w? * 1e3)))
        .collect();
    let mut freqs: Vec<f64> = dwells.iter().map(|d| d.0).collect();
    freqs.sort_by(f64::total_cmp);
    freqs.dedup_by(|a, b| (*a - *b).abs() <= 0.01 * b.abs());
    if freqs.len() > 1 {
        scatter(
            h,
            "Mean harvested power per dwell",
            "frequency, Hz",
            "mean power, mW",
            &dwells,
            (true, true),
            false,
        );
    }
}

/// Points, joined in order of x when `joined` (a curve), else alone.
fn scatter(
    h: &mut String,
    title: &str,
    x_desc: &str,
    y_desc: &str,
    pts: &[(f64, f64)],
    (xlog, ylog): (bool, bool),
    joined: bool,
) {
    let mut sorted = pts.to_vec();
    sorted.sort_by(|a, b| a.0.total_cmp(&b.0));
    let line: Vec<(f64, f64)> = if joined { sorted } else { Vec::new() };
    figure(h, |svg| {
        let (x0, x1) = bounds(pts.iter().map(|p| p.0), xlog).ok_or("no points")?;
        let (y0, y1) = bounds(pts.iter().map(|p| p.1), ylog).ok_or("no points")?;
        let (y0, y1) = if ylog { decades((y0, y1)) } else { (y0, y1) };
        let root = SVGBackend::with_string(svg, SIZE).into_drawing_area();
        root.fill(&WHITE).map_err(|e| e.to_string())?;
        let b = |c: &mut ChartBuilder<_>| {
            c.caption(title, ("sans-serif", 16))
                .margin(8)
                .x_label_area_size(40)
                .y_label_area_size(70);
        };
        let mut cb = ChartBuilder::on(&root);
        b(&mut cb);
        // Log axes need positive ranges; the four combinations are four types.
        macro_rules! draw {
            ($x:expr, $y:expr) => {{
                let mut c = cb.build_cartesian_2d($x, $y).map_err(|e| e.to_string())?;
                c.configure_mesh()
                    .x_desc(x_desc)
                    .y_desc(y_desc)
                    .x_label_formatter(&|v| tick(*v, x1 - x0))
                    .y_label_formatter(&|v| tick(*v, y1 - y0))
                    .label_style(("sans-serif", 12))
                    .draw()
                    .map_err(|e| e.to_string())?;
                c.draw_series(LineSeries::new(line.iter().copied(), MEASURED.mix(0.5)))
                    .map_err(|e| e.to_string())?;
                c.draw_series(pts.iter().map(|&p| Circle::new(p, 4, MEASURED.filled())))
                    .map_err(|e| e.to_string())?;
            }};
        }
        match (xlog, ylog) {
            (true, true) => draw!((x0..x1).log_scale(), (y0..y1).log_scale()),
            (true, false) => draw!((x0..x1).log_scale(), y0.min(0.0)..y1),
            (false, true) => draw!(x0..x1, (y0..y1).log_scale()),
            (false, false) => draw!(x0..x1, y0..y1),
        }
        root.present().map_err(|e| e.to_string())
    });
}

fn fit(h: &mut String, r: &Report) {
    let Some(fit) = &r.fit else {
        if let Some(note) = &r.fit_note {
            let _ = writeln!(h, "<h2>Identification</h2><p>{}</p>", esc(note));
            return;
        }
        h.push_str("<h2>Identification</h2><p>Not run (pass <code>--fit KEYS</code>).</p>\n");
        return;
    };
    h.push_str("<h2>Identification</h2>\n<table><tr><th>parameter</th><th>value</th><th>std</th><th>95 % interval</th></tr>\n");
    if let Some(params) = fit["parameters"].as_object() {
        for (k, p) in params {
            let ci = &p["ci95"];
            let _ = writeln!(
                h,
                "<tr><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>",
                esc(k),
                // To the digit the std reaches: 2.7995 +- 0.0003 is not 2.8.
                num_within(json_f64(&p["value"]), json_f64(&p["std"])),
                sig(json_f64(&p["std"]), 2),
                interval(json_f64(&ci[0]), json_f64(&ci[1]), 4)
            );
        }
    }
    h.push_str("</table>\n<table><tr><th>channel</th><th>NRMSE</th><th>Ljung-Box p (20 lags)</th><th>residual autocorrelation outside 99 %</th><th>residual-input correlation outside 99 %</th></tr>\n");
    let diags = fit["diagnostics"].as_object().cloned().unwrap_or_default();
    for (ch, d) in &diags {
        let outside = |c: &serde_json::Value| {
            let band = c["band_99"].as_f64().unwrap_or(f64::INFINITY);
            let lags = c["lags"].as_array().cloned().unwrap_or_default();
            let vals = c["values"].as_array().cloned().unwrap_or_default();
            lags.iter()
                .zip(&vals)
                .filter(|(l, v)| l.as_i64() != Some(0) && v.as_f64().unwrap_or(0.0).abs() > band)
                .count()
        };
        let p = d["ljung_box_p"].as_f64();
        let white = if p.unwrap_or(0.0) > 0.01 {
            ""
        } else {
            " (not white)"
        };
        let _ = writeln!(
            h,
            "<tr><td>{}</td><td>{}</td><td>{}{}</td><td>{} of 20</td><td>{} of 41</td></tr>",
            esc(ch),
            num(d["nrmse"].as_f64()),
            num(p),
            white,
            outside(&d["autocorrelation"]),
            outside(&d["cross_correlation"])
        );
    }
    h.push_str("</table>\n<div class=\"figs\">\n");
    for (ch, d) in &diags {
        for (key, title) in [
            ("autocorrelation", "residual autocorrelation"),
            ("cross_correlation", "residual-input cross-correlation"),
        ] {
            let c = &d[key];
            let band = c["band_99"].as_f64().unwrap_or(0.0);
            let pts: Vec<(f64, f64)> = c["lags"]
                .as_array()
                .into_iter()
                .flatten()
                .zip(c["values"].as_array().into_iter().flatten())
                .filter_map(|(l, v)| Some((l.as_f64()?, v.as_f64()?)))
                .collect();
            correlogram(h, &format!("{ch}: {title}"), &pts, band);
        }
    }
    h.push_str("</div>\n");
    let warnings: Vec<String> = ["warnings", "diagnostic_warnings"]
        .iter()
        .flat_map(|k| fit[*k].as_array().cloned().unwrap_or_default())
        .filter_map(|w| w.as_str().map(str::to_string))
        .collect();
    for w in warnings {
        let _ = write!(h, "<p class=\"warn\">{}</p>", esc(&w));
    }
}

fn correlogram(h: &mut String, title: &str, pts: &[(f64, f64)], band: f64) {
    figure(h, |svg| {
        let (x0, x1) = bounds(pts.iter().map(|p| p.0), false).ok_or("no lags")?;
        let top = pts
            .iter()
            .filter(|p| p.0 != 0.0)
            .fold(band, |a, p| a.max(p.1.abs()))
            * 1.2;
        let root = SVGBackend::with_string(svg, (420, 260)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| e.to_string())?;
        let mut c = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 14))
            .margin(8)
            .x_label_area_size(36)
            .y_label_area_size(56)
            .build_cartesian_2d(x0..x1, -top..top)
            .map_err(|e| e.to_string())?;
        c.configure_mesh()
            .x_desc("lag, samples")
            .y_desc("correlation")
            .x_label_formatter(&|v| tick(*v, x1 - x0))
            .y_label_formatter(&|v| tick(*v, 2.0 * top))
            .draw()
            .map_err(|e| e.to_string())?;
        for b in [band, -band] {
            c.draw_series(LineSeries::new([(x0, b), (x1, b)], BLACK.mix(0.6)))
                .map_err(|e| e.to_string())?;
        }
        c.draw_series(
            pts.iter()
                .filter(|p| p.0 != 0.0)
                .map(|&(l, v)| PathElement::new(vec![(l, 0.0), (l, v)], RESIDUAL.stroke_width(2))),
        )
        .map_err(|e| e.to_string())?;
        root.present().map_err(|e| e.to_string())
    });
}

/// A chart with both axes logarithmic.
pub(super) type LogLogChart<'a, DB> =
    ChartContext<'a, DB, Cartesian2d<LogCoord<f64>, LogCoord<f64>>>;

/// A log-log FRF chart on `root` over `x` (frequency, Hz) and `y`, with
/// its caption, axis labels and mesh drawn: the report's FRF figures and
/// the impact test's share it.
pub(super) fn frf_chart<'a, DB: DrawingBackend>(
    root: &'a DrawingArea<DB, plotters::coord::Shift>,
    caption: String,
    ((x0, x1), (y0, y1)): ((f64, f64), (f64, f64)),
    y_desc: String,
) -> Result<LogLogChart<'a, DB>, String> {
    let mut chart = ChartBuilder::on(root)
        .caption(caption, ("sans-serif", 16))
        .margin(8)
        .x_label_area_size(40)
        .y_label_area_size(70)
        .build_cartesian_2d((x0..x1).log_scale(), (y0..y1).log_scale())
        .map_err(|e| e.to_string())?;
    chart
        .configure_mesh()
        .x_desc("frequency, Hz")
        .y_desc(y_desc)
        .x_label_formatter(&|v| tick(*v, x1 - x0))
        .y_label_formatter(&|v| tick(*v, y1 - y0))
        .label_style(("sans-serif", 12))
        .draw()
        .map_err(|e| e.to_string())?;
    Ok(chart)
}
