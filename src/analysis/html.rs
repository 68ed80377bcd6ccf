//! The HTML test report: one self-contained page (inline SVG figures made
//! with `plotters`' SVG backend, inline CSS, no scripts, no network) from a
//! [`Report`]. Colours are fixed across figures: measured blue, model
//! orange, fitted model green, residual red. Owns the layout; it must not
//! compute analyses (every number comes from the report) nor write files.

use super::report::{Report, SegmentReport};
use super::segments::SegmentKind;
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
    h.push_str("body{font-family:sans-serif;margin:2em;max-width:1200px;color:#222}table{border-collapse:collapse;margin:0.5em 0 1.5em}td,th{border:1px solid #bbb;padding:3px 8px;text-align:right}th{background:#eee}td:first-child,th:first-child{text-align:left}.figs{display:flex;flex-wrap:wrap;gap:12px}.warn{color:#a40}svg{break-inside:avoid}@media print{body{margin:0}}");
    h.push_str("</style></head><body>\n<h1>rigscope test report</h1>\n");
    recordings(&mut h, r);
    quality(&mut h, r);
    segments(&mut h, r);
    h.push_str("<h2>Figures</h2>\n<div class=\"figs\">\n");
    frf_figures(&mut h, r);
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

fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

fn num(v: Option<f64>) -> String {
    match v {
        Some(0.0) => "0".into(),
        Some(v) if v.abs() >= 1e4 || v.abs() < 1e-3 => format!("{v:.3e}"),
        Some(v) => format!("{v:.4}"),
        None => "-".into(),
    }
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
    h.push_str("<h3>FRF points (channel over base displacement, per metre; std one sigma)</h3>\n<div style=\"overflow-x:auto\"><table><tr><th>frequency, Hz</th>");
    for c in &channels {
        let _ = write!(
            h,
            "<th>{0} |H|</th><th>{0} phase, deg</th><th>std</th><th>THD</th>",
            esc(c)
        );
    }
    h.push_str("</tr>\n");
    for s in &dwells {
        let _ = write!(h, "<tr><td>{}</td>", num(s.freq_hz));
        for c in &channels {
            match s.frf.get(*c) {
                Some(p) => {
                    let _ = write!(
                        h,
                        "<td>{}</td><td>{:.2}</td><td>{}</td><td>{}</td>",
                        num(Some(p.magnitude)),
                        p.phase_deg,
                        num(Some(p.std)),
                        num(Some(p.thd))
                    );
                }
                None => h.push_str("<td>-</td><td>-</td><td>-</td><td>-</td>"),
            }
        }
        h.push_str("</tr>\n");
    }
    h.push_str("</table></div>\n");
}

/// A figure's SVG, or a visible note of why it could not be drawn.
fn figure(h: &mut String, draw: impl FnOnce(&mut String) -> Result<(), String>) {
    let mut svg = String::new();
    match draw(&mut svg) {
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

fn frf_figures(h: &mut String, r: &Report) {
    let dwells: Vec<&SegmentReport> = r
        .segments
        .iter()
        .filter(|s| !s.frf.is_empty() && s.freq_hz.is_some())
        .collect();
    let Some(first) = dwells.first() else { return };
    for ch in first.frf.keys() {
        let pts: Vec<(f64, f64, f64)> = dwells
            .iter()
            .filter_map(|s| {
                s.frf
                    .get(ch)
                    .map(|p| (s.freq_hz.unwrap_or(0.0), p.magnitude, p.std))
            })
            .collect();
        let model = r.model_frf.get(ch).cloned().unwrap_or_default();
        let fitted = r.fitted_frf.get(ch).cloned().unwrap_or_default();
        figure(h, |svg| {
            let fx = pts.iter().map(|p| p.0).chain(model.iter().map(|p| p[0]));
            let fy = pts
                .iter()
                .map(|p| p.1)
                .chain(model.iter().chain(&fitted).map(|p| p[1]));
            let ((x0, x1), (y0, y1)) = (
                bounds(fx, true).ok_or("no points")?,
                bounds(fy, true).ok_or("no points")?,
            );
            let root = SVGBackend::with_string(svg, SIZE).into_drawing_area();
            root.fill(&WHITE).map_err(|e| e.to_string())?;
            let mut c = ChartBuilder::on(&root)
                .caption(
                    format!("FRF of {ch} over base displacement"),
                    ("sans-serif", 16),
                )
                .margin(8)
                .x_label_area_size(40)
                .y_label_area_size(70)
                .build_cartesian_2d((x0..x1).log_scale(), (y0..y1).log_scale())
                .map_err(|e| e.to_string())?;
            c.configure_mesh()
                .x_desc("frequency, Hz")
                .y_desc(format!("|{ch}| per m of base"))
                .draw()
                .map_err(|e| e.to_string())?;
            if !model.is_empty() {
                c.draw_series(LineSeries::new(
                    model.iter().map(|p| (p[0], p[1])),
                    MODEL.stroke_width(2),
                ))
                .map_err(|e| e.to_string())?
                .label("model (rig file)")
                .legend(|(x, y)| {
                    PathElement::new(vec![(x, y), (x + 18, y)], MODEL.stroke_width(2))
                });
            }
            if !fitted.is_empty() {
                c.draw_series(LineSeries::new(
                    fitted.iter().map(|p| (p[0], p[1])),
                    FITTED.stroke_width(2),
                ))
                .map_err(|e| e.to_string())?
                .label("fitted model")
                .legend(|(x, y)| {
                    PathElement::new(vec![(x, y), (x + 18, y)], FITTED.stroke_width(2))
                });
            }
            c.draw_series(pts.iter().map(|&(f, m, s)| {
                PathElement::new(
                    vec![(f, (m - 2.0 * s).max(m * 0.5)), (f, m + 2.0 * s)],
                    MEASURED.stroke_width(1),
                )
            }))
            .map_err(|e| e.to_string())?;
            c.draw_series(
                pts.iter()
                    .map(|&(f, m, _)| Circle::new((f, m), 4, MEASURED.filled())),
            )
            .map_err(|e| e.to_string())?
            .label("measured (+-2 std)")
            .legend(|(x, y)| Circle::new((x + 9, y), 4, MEASURED.filled()));
            c.configure_series_labels()
                .border_style(BLACK)
                .background_style(WHITE.mix(0.85))
                .draw()
                .map_err(|e| e.to_string())?;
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
                    format!("Harvester damper loops ({unit}), one per dwell"),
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
    if dwells.len() > 1 {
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
        h.push_str("<h2>Identification</h2><p>Not run (pass <code>--fit KEYS</code>).</p>\n");
        return;
    };
    h.push_str("<h2>Identification</h2>\n<table><tr><th>parameter</th><th>value</th><th>std</th><th>95 % interval</th></tr>\n");
    if let Some(params) = fit["parameters"].as_object() {
        for (k, p) in params {
            let ci = &p["ci95"];
            let _ = writeln!(
                h,
                "<tr><td>{}</td><td>{}</td><td>{}</td><td>[{}, {}]</td></tr>",
                esc(k),
                num(p["value"].as_f64()),
                num(p["std"].as_f64()),
                num(ci[0].as_f64()),
                num(ci[1].as_f64())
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
