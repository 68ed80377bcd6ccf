//! The live view a session adds, and what runs beside it: `--viewer`
//! resolved (a saved file instead of a viewer when there is no display),
//! the view's options for a rig (derived power, parameter panels, FRF
//! tabs, damper loops), the model overlay, the step analysis and the live fit ([`LivePlan`]) whose
//! estimates the view draws. It owns that wiring; the view itself is
//! `viewer`'s, the overlay and the fit `pipeline`'s.

use super::SessionError;
use crate::identify::{LiveOptions, display_name};
use crate::pipeline::dwells::DwellSink;
use crate::pipeline::live_fit::{LaneFit, LiveFitShared, LiveFitSink};
use crate::pipeline::overlay::OverlaySink;
use crate::pipeline::{SinkPolicy, SinkSpec};
use crate::recording::ChannelGroup;
use crate::rig::Rig;
use crate::viewer::{ViewerHandle, ViewerOptions, ViewerTarget, live_view};
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// How a command asks for its live view.
pub struct ViewRequest<'a> {
    /// `--viewer` (`None`: no view).
    pub target: Option<&'a str>,
    /// What the view is called, e.g. "rigscope demo".
    pub title: String,
    /// `--force`: an existing `.rrd` is overwritten.
    pub force: bool,
    pub decimate: Option<f64>,
}

impl<'a> ViewRequest<'a> {
    pub fn new(target: &'a str, title: impl Into<String>, force: bool) -> ViewRequest<'a> {
        ViewRequest {
            target: Some(target),
            title: title.into(),
            force,
            decimate: None,
        }
    }

    /// Thinned to at most `points_per_s` per channel (`--viewer-decimate`;
    /// at least 2).
    pub fn decimate(mut self, points_per_s: Option<f64>) -> Result<ViewRequest<'a>, SessionError> {
        if let Some(n) = points_per_s
            && !(n >= 2.0 && n.is_finite())
        {
            return Err(SessionError::Decimate(n));
        }
        self.decimate = points_per_s;
        Ok(self)
    }
}

/// A live fit to run: where it starts and how.
pub struct LivePlan {
    /// The starting values (the rig file's, or the demo's wrong ones).
    pub start: Rig,
    pub options: LiveOptions,
    pub shared: Arc<LiveFitShared>,
    /// The true values by parameter name, when known (the demo): drawn
    /// beside the estimates.
    pub truth: Option<Vec<(String, f64)>>,
}

impl LivePlan {
    /// Parameter names as results and the view show them.
    pub fn names(&self) -> Vec<String> {
        self.options
            .fit
            .keys
            .iter()
            .map(|k| display_name(k))
            .collect()
    }

    /// The view's parameter panels on `groups`: [`LivePlan::names`], or on
    /// a road test each corner's (`front/bl_tm`, ...: `LaneFit`).
    pub fn panel_names(&self, groups: &[ChannelGroup]) -> Vec<String> {
        match LaneFit::plan(&self.start, groups, &self.options) {
            Ok(lanes) => lanes.iter().flat_map(LaneFit::names).collect(),
            Err(_) => self.names(),
        }
    }

    /// The sink that fits, sending estimates to `view` when there is one.
    pub fn sink(
        &self,
        groups: &[ChannelGroup],
        view: Option<ViewerHandle>,
    ) -> Result<SinkSpec, SessionError> {
        let view = view.map(|v| Arc::new(v) as crate::pipeline::view::SharedCanvas);
        let sink = LiveFitSink::new(
            &self.start,
            groups,
            self.options.clone(),
            view,
            self.shared.clone(),
        )
        .map_err(SessionError::LiveFit)?
        .with_truth(self.truth.clone().unwrap_or_default());
        Ok(SinkSpec {
            name: "live identification".into(),
            // Taking a block never waits for a fit (see `live_fit`).
            policy: SinkPolicy::Lossless,
            sink: Box::new(sink),
        })
    }

    /// The status line's note: the number of fits and the newest values.
    pub fn status_note(&self) -> super::Note {
        let shared = self.shared.clone();
        Arc::new(move || {
            let corners = shared.corners();
            if corners.is_empty() {
                return fit_note(&shared.state());
            }
            let notes: Vec<String> = corners
                .iter()
                .filter_map(|(name, c)| Some(format!("{name} {}", fit_note(&c.state())?)))
                .collect();
            (!notes.is_empty()).then(|| notes.join("; "))
        })
    }
}

/// "fit 3: bl 2.8 c2 ...": the number of estimates shown and the newest.
fn fit_note(s: &crate::pipeline::live_fit::LiveFitState) -> Option<String> {
    let last = s.last.as_ref()?;
    let values: Vec<String> = last
        .parameters
        .iter()
        // The key's stem (bl, c2, k1, ...) keeps the line short.
        .map(|(name, p)| {
            let stem = name.split('_').next().unwrap_or(name);
            format!("{stem} {}", crate::format::sig(p.value, 4))
        })
        .collect();
    Some(format!("fit {}: {}", s.stats.shown(), values.join(" ")))
}

/// `--viewer` parsed (`none`: `None`). A viewer needs a display: without
/// one (a CI runner, ssh without X), `spawn` saves to `fallback_rrd`
/// instead, as it does without a viewer, and says so.
pub fn resolve_viewer(
    text: &str,
    fallback_rrd: &Path,
) -> Result<Option<ViewerTarget>, SessionError> {
    let Some(target) = ViewerTarget::parse(text).map_err(|source| SessionError::Viewer {
        text: text.to_string(),
        source,
    })?
    else {
        return Ok(None);
    };
    let headless = cfg!(target_os = "linux")
        && std::env::var_os("DISPLAY").is_none()
        && std::env::var_os("WAYLAND_DISPLAY").is_none();
    if target == ViewerTarget::Spawn && headless {
        eprintln!(
            "no display to open a viewer on: saving the live view to {} (open it with `rerun {}`)",
            fallback_rrd.display(),
            fallback_rrd.display()
        );
        return Ok(Some(ViewerTarget::Save(fallback_rrd.to_path_buf())));
    }
    Ok(Some(target))
}

/// The view's options for `rig`: power across the rig's load for every
/// voltage channel, a panel per parameter in `params`, an FRF tab per
/// channel the model overlay estimates one for; named, decimated and
/// allowed to overwrite as `request` says.
pub fn viewer_options(
    groups: &[ChannelGroup],
    rig: &Rig,
    fallback_rrd: PathBuf,
    params: Vec<String>,
    request: &ViewRequest,
) -> ViewerOptions {
    let defaults = ViewerOptions::default();
    let mut options = ViewerOptions {
        title: request.title.clone(),
        force: request.force,
        fallback_rrd,
        batch_s: 0.25,
        params,
        frf_channels: crate::pipeline::overlay::frf_channels(rig, groups),
        road_corners: crate::pipeline::road::road_corners(rig, groups),
        loops: DwellSink::draws_loops(rig, groups),
        max_points_per_s: request.decimate.or(defaults.max_points_per_s),
        saved_max_points_per_s: request.decimate,
        ..defaults
    };
    // A rig without a model has no load: no power is derived.
    let Some(load_ohm) = rig.load_resistance_ohm() else {
        return options;
    };
    for g in groups {
        for c in &g.channels {
            if c.quantity == "voltage" {
                options.loads_ohm.insert(c.name.clone(), load_ohm);
            }
        }
    }
    options
}

/// The live view of `groups` as `request` asks (none: no sinks, but the
/// live fit's, if any, which still runs for the summary and the
/// recording); with a view, the rig's model overlay beside it when a base
/// displacement is recorded, and with `live` the live fit, whose
/// estimates go to the view and which the overlay follows. A saved view
/// and its overlay are lossless sinks (every sample reaches the file); a
/// viewer's are lossy.
pub fn view_sinks(
    request: &ViewRequest,
    groups: &[ChannelGroup],
    rig: &Rig,
    fallback_rrd: PathBuf,
    live: Option<&LivePlan>,
) -> Result<Vec<SinkSpec>, SessionError> {
    let text = request.target.unwrap_or("none");
    let Some(target) = resolve_viewer(text, &fallback_rrd)? else {
        return live.map(|l| l.sink(groups, None)).into_iter().collect();
    };
    if rig.model.is_none() {
        eprintln!(
            "info: rig {} has no [model] table: the view shows the traces, without a model \
             overlay, model FRF lines or derived power",
            rig.origin
        );
    }
    let params = live.map(|l| l.panel_names(groups)).unwrap_or_default();
    let options = viewer_options(groups, rig, fallback_rrd, params, request);
    let view = live_view(groups, &target, &options).map_err(|source| SessionError::Viewer {
        text: text.to_string(),
        source,
    })?;
    if let Some(notice) = &view.notice {
        eprintln!("{notice}");
    }
    let overlay_policy = view.spec.policy;
    let mut sinks = vec![view.spec];
    if let Some(l) = live {
        sinks.push(l.sink(groups, Some(view.handle.clone()))?);
    }
    sinks.extend(road_sink(rig, groups, &view.handle, overlay_policy));
    // Stepped-sine steps and damper loops as each dwell ends: on with any
    // view (a recording without dwells costs a detection a second).
    if let Some(dwells) = DwellSink::new(rig, groups, Arc::new(view.handle.clone())) {
        sinks.push(SinkSpec {
            name: "step analysis".into(),
            // Taking a block never waits for the analysis beside a viewer
            // (see `pipeline::dwells`); beside a saved view it does.
            policy: SinkPolicy::Lossless,
            sink: Box::new(dwells),
        });
    }
    if let Some(overlay) = OverlaySink::new(rig, groups, Arc::new(view.handle)) {
        let overlay = match live {
            Some(l) => overlay.follow(l.shared.clone()),
            None => overlay,
        };
        sinks.push(SinkSpec {
            name: "model overlay".into(),
            policy: overlay_policy,
            sink: Box::new(overlay),
        });
    }
    Ok(sinks)
}

/// The live road panel beside the view (`pipeline::road`), with the
/// view's policy; none without a `vehicle_speed` channel. A speed in a
/// unit it does not know leaves the panel out, and says so.
fn road_sink(
    rig: &Rig,
    groups: &[ChannelGroup],
    view: &ViewerHandle,
    policy: SinkPolicy,
) -> Option<SinkSpec> {
    let canvas = Arc::new(view.clone()) as crate::pipeline::view::SharedCanvas;
    match crate::pipeline::road::RoadSink::new(rig, groups, canvas) {
        Ok(sink) => sink.map(|sink| SinkSpec {
            name: "road panel".into(),
            policy,
            sink: Box::new(sink),
        }),
        Err(e) => {
            eprintln!("warning: the live view's road panel is left out: {e}");
            None
        }
    }
}
