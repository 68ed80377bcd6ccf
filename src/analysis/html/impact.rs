//! The impact-test part of the HTML report: per impact segment the hammer,
//! the method and the resonances found against the model's modes (a
//! table), and per response its H1 over the hammer force on log axes with
//! the model FRF of a hit on the top mass. Owns that layout; the numbers
//! come from the report (`analysis::impact`).

use super::numbers::num;
use super::{
    LegendEntry, MEASURED, MODEL, SIZE, bounds, coherent_runs, decades, esc, figure_with_legend,
};
use crate::analysis::impact::ImpactSegment;
use crate::analysis::report::{Report, SegmentReport};
use plotters::prelude::*;
use std::fmt::Write as _;

fn impacts(r: &Report) -> impl Iterator<Item = (&SegmentReport, &ImpactSegment)> {
    r.segments
        .iter()
        .filter_map(|s| s.impact.as_ref().map(|i| (s, i)))
}

/// The resonances table of each impact segment.
pub(super) fn tables(h: &mut String, r: &Report) {
    for (s, i) in impacts(r) {
        let _ = writeln!(
            h,
            "<h3>Impact test, {} ({:.2} to {:.2} s)</h3>\n<p>H1 of each response over the hammer force {} ({}, {}), {} {} averaged, resolution {} Hz{}; resonances by the half-power method between {} and {} Hz (bins of coherence under {} left out). Magnitudes are per newton of hammer force.</p>",
            esc(&s.recording),
            s.from_s,
            s.to_s,
            esc(&i.input),
            esc(&i.frf_over),
            esc(&i.input_unit),
            i.averages,
            if i.method == "impact" {
                "hits"
            } else {
                "Welch segments"
            },
            num(Some(i.resolution_hz)),
            i.force_band_hz.map_or(String::new(), |b| format!(
                ", the hammer's force spectrum within 10 dB up to {} Hz",
                num(Some(b))
            )),
            num(Some(i.from_hz)),
            num(Some(i.to_hz)),
            crate::analysis::impact::MIN_COHERENCE
        );
        h.push_str("<table><tr><th>channel</th><th>natural frequency, Hz</th><th>loss factor</th><th>damping ratio</th><th>coherence</th><th>|H| at the peak</th></tr>\n");
        for (ch, modes) in &i.modes {
            let unit = i.h1.get(ch).map_or("", |c| c.unit.as_str());
            if modes.is_empty() {
                let _ = writeln!(
                    h,
                    "<tr><td>{}</td><td colspan=\"5\">no resolved resonance</td></tr>",
                    esc(ch)
                );
            }
            for m in modes {
                let _ = writeln!(
                    h,
                    "<tr><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{} {}</td></tr>",
                    esc(ch),
                    num(Some(m.natural_frequency_hz)),
                    finite(m.loss_factor),
                    finite(m.damping_ratio),
                    num(Some(m.coherence)),
                    num(Some(m.magnitude)),
                    esc(unit)
                );
            }
        }
        for m in &i.model_modes {
            let _ = writeln!(
                h,
                "<tr><td>model (rig file)</td><td>{}</td><td>{}</td><td>{}</td><td>-</td><td>-</td></tr>",
                num(Some(m.natural_frequency_hz)),
                num(Some(m.loss_factor)),
                num(Some(m.damping_ratio))
            );
        }
        h.push_str("</table>\n");
    }
}

/// A loss factor or damping ratio, "-" where the half-power points were
/// not found (NaN).
fn finite(v: f64) -> String {
    num(Some(v).filter(|v| v.is_finite()))
}

/// Per impact segment and response: |H1| (coherent bins) and the model.
pub(super) fn figures(h: &mut String, r: &Report) {
    for (_, i) in impacts(r) {
        for (ch, c) in &i.h1 {
            let runs = coherent_runs(&c.freq_hz, &c.magnitude);
            let model = i.model_frf.get(ch).cloned().unwrap_or_default();
            let peaks: Vec<(f64, f64)> = i
                .modes
                .get(ch)
                .map(|m| {
                    let p = m.iter().map(|m| (m.natural_frequency_hz, m.magnitude));
                    p.collect()
                })
                .unwrap_or_default();
            let mut legend = vec![LegendEntry {
                colour: MEASURED.mix(1.0),
                mark: "&#9472;",
                label: format!("measured H1 (coherence >= {})", c.min_coherence),
            }];
            if !peaks.is_empty() {
                legend.push(LegendEntry {
                    colour: MEASURED.mix(1.0),
                    mark: "&#9679;",
                    label: "resonance found".into(),
                });
            }
            if !model.is_empty() {
                legend.push(LegendEntry {
                    colour: MODEL.mix(1.0),
                    mark: "&#9472;&#9472;",
                    label: format!("model (rig file), hit on the {}", i.model_hit),
                });
            }
            figure_with_legend(h, &legend, |svg| {
                let xs = runs.iter().flatten().map(|p| p.0);
                let ys = runs.iter().flatten().map(|p| p.1);
                let ((x0, x1), (y0, y1)) = (
                    bounds(xs, true).ok_or("no coherent bin")?,
                    decades(bounds(ys.chain(model.iter().map(|p| p[1])), true).ok_or("no points")?),
                );
                let root = SVGBackend::with_string(svg, SIZE).into_drawing_area();
                root.fill(&WHITE).map_err(|e| e.to_string())?;
                let mut chart = super::frf_chart(
                    &root,
                    format!("FRF of {ch} over the hammer force {}", i.input),
                    ((x0, x1), (y0, y1)),
                    format!("|H|, {}", c.unit),
                )?;
                let err = |e: DrawingAreaErrorKind<_>| e.to_string();
                let inside = |p: &[f64; 2]| p[0] >= x0 && p[0] <= x1;
                if !model.is_empty() {
                    let line = model.iter().filter(|p| inside(p)).map(|p| (p[0], p[1]));
                    chart
                        .draw_series(LineSeries::new(line, MODEL.stroke_width(2)))
                        .map_err(err)?;
                }
                for run in &runs {
                    let line = LineSeries::new(run.iter().copied(), MEASURED.stroke_width(2));
                    chart.draw_series(line).map_err(err)?;
                }
                chart
                    .draw_series(peaks.iter().map(|p| Circle::new(*p, 4, MEASURED.filled())))
                    .map_err(err)?;
                root.present().map_err(|e| e.to_string())
            });
        }
    }
}
