//! `rigscope identify --viewer`: the recording in the Rerun view with the
//! fitted model drawn over it (`model/<channel>`, from each segment's
//! fitted initial state, exactly what the fit matched), the residuals
//! (`residual/<channel>`) and each parameter with its 95 % band
//! (`params/<key>`, constant over the data). Offline, nothing may be
//! dropped: sending waits for the view's worker.

use super::recordings::{ViewRequest, resolve_viewer, viewer_options};
use anyhow::{Context, Result};
use rigscope::identify::{self, Dataset, FitChannels, Identification};
use rigscope::recording::{ChannelGroup, SampleBlock};
use rigscope::rig::Rig;
use rigscope::viewer::{ViewerHandle, live_view};
use std::path::Path;
use std::time::Duration;

/// How long a send may wait for the view's worker.
const ROOM_WAIT: Duration = Duration::from_secs(10);

pub struct Shown<'a> {
    pub rig: &'a Rig,
    pub result: &'a Identification,
    pub groups: &'a [ChannelGroup],
    pub blocks: &'a [SampleBlock],
    pub segments: &'a [Dataset],
    pub plan: &'a FitChannels,
}

/// Show `shown` on `target`; `force`: an existing `.rrd` is overwritten.
pub fn show(text: &str, file: &Path, force: bool, shown: &Shown) -> Result<()> {
    let fallback = file.with_extension("fit.rrd");
    let Some(target) = resolve_viewer(text, &fallback)? else {
        return Ok(());
    };
    let names: Vec<String> = shown
        .result
        .parameters
        .iter()
        .map(|(n, _)| n.clone())
        .collect();
    let title = format!("rigscope identify {}", file.display());
    let request = ViewRequest::new(text, title, force);
    let mut options = viewer_options(shown.groups, shown.rig, fallback.clone(), names, &request);
    // Every sample, and the view waits rather than decimating.
    options.adapt_when_behind = false;
    options.max_points_per_s = None;
    // The fit's view: data, model, residuals and parameters; no spectra,
    // FRFs or events (nothing would be logged there).
    options.spectrum_window_s = 0.0;
    options.frf_channels.clear();
    options.show_events = false;
    let view = live_view(shown.groups, &target, &options)
        .with_context(|| format!("--viewer for {}", file.display()))?;
    if let Some(notice) = &view.notice {
        eprintln!("{notice}");
    }
    let mut sink = view.spec.sink;
    for b in shown.blocks {
        view.handle.wait_for_room(ROOM_WAIT);
        sink.write_block(b)?;
    }
    overlay(&view.handle, shown)?;
    parameters(&view.handle, shown);
    // A saved view's finish waits for every handle to go.
    drop(view.handle);
    let summary = sink.finish()?;
    eprintln!("{summary}");
    if let rigscope::viewer::ViewerTarget::Save(path) = &target {
        println!(
            "fitted model over the data: {} (open it with `rerun {}`)",
            path.display(),
            path.display()
        );
    }
    Ok(())
}

/// The fitted model's response to each segment, over the measurement.
fn overlay(view: &ViewerHandle, s: &Shown) -> Result<()> {
    let predictions = identify::predict(s.rig, s.segments, &s.result.warm)?;
    for (d, p) in s.segments.iter().zip(&predictions) {
        let t: Vec<i64> = (0..d.samples()).map(|k| d.time_ns(k)).collect();
        for ch in &p.channels {
            let Some((o, measured)) = s
                .plan
                .outputs
                .iter()
                .zip(&d.outputs)
                .find(|(o, _)| o.quantity == ch.quantity && o.harvester == ch.harvester)
            else {
                continue;
            };
            for start in (0..t.len()).step_by(10_000) {
                let end = (start + 10_000).min(t.len());
                view.wait_for_room(ROOM_WAIT);
                if let Err(e) = view.log_overlay(
                    &o.name,
                    &t[start..end],
                    &ch.values[start..end],
                    &measured.values[start..end],
                ) {
                    eprintln!("warning: no overlay for {}: {e}", o.name);
                    break;
                }
            }
        }
    }
    Ok(())
}

/// Each estimate with its band, from the first to the last sample fitted.
fn parameters(view: &ViewerHandle, s: &Shown) {
    let first = s.segments.first().map_or(0, |d| d.t0_ns);
    let last = s
        .segments
        .last()
        .map_or(0, |d| d.time_ns(d.samples().saturating_sub(1)));
    for (name, p) in &s.result.parameters {
        let (lo, hi) = if p.identifiable {
            (p.ci95[0], p.ci95[1])
        } else {
            (f64::NAN, f64::NAN)
        };
        for t in [first, last] {
            view.log_parameter(name, t, p.value, lo, hi);
        }
    }
}
