//! The live identification sink (`--identify`): keeps the sliding window
//! of `identify::LiveWindow`, hands due windows to a fitting thread, and
//! publishes each estimate: to the live view (`params/<key>` with its
//! 95 % band, where the fit started and, in the demo, the truth; a line
//! in the events log), to the model overlay (which then
//! runs the fitted values) and to a shared record that the MCAP sink
//! writes into the recording when it finishes and the command prints in
//! its closing summary.
//!
//! A lossless sink that never waits for a fit: taking a block only copies
//! it into the window, so it keeps up with any source (a lossy one would
//! leave gaps in the window whenever a fast replay outran it). Fits run
//! beside it on one thread with a one-window queue; a window that comes
//! due while a fit is still running is skipped (counted), so a slow fit
//! delays estimates but never slows the recording or grows memory (a saved
//! view waits instead: `identify::WhenBusy`). At the
//! end the newest data gets one last fit. A fit the policy holds back
//! (`identify::publish`: the window could not support it) is counted,
//! kept in the history with its reason and written to the events log as
//! a warning, but not drawn as an estimate nor handed to the overlay or
//! the summary: an early wild value would set the panel's scale.
//! Owns the threads and the hand-over; the policy is `identify::live`'s.

use super::Sink;
use super::view::Canvas;
use super::view::SharedCanvas;
use crate::identify::joint::is_input;
use crate::identify::{
    DEFAULT_KEYS, Dataset, FitChannels, HeldBack, Identification, IdentifyError, LiveFit,
    LiveFitStats, LiveFitter, LiveOptions, LiveWindow, WhenBusy,
};
use crate::recording::{ChannelGroup, Event, SampleBlock};
use crate::rig::Rig;
use std::collections::BTreeMap;
use std::convert::Infallible;
use std::sync::mpsc::{Receiver, SyncSender, TrySendError, sync_channel};
use std::sync::{Arc, Condvar, Mutex, MutexGuard};
use std::time::Duration;

pub use crate::recording::META_IDENTIFICATION;

/// One window's estimate, as kept in the recording.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct WindowEstimate {
    /// Window, s of source time.
    pub from_s: f64,
    pub to_s: f64,
    /// Per parameter: `[value, ci95 lo, ci95 hi]` (NaN bounds: not
    /// identifiable).
    pub parameters: BTreeMap<String, [f64; 3]>,
    pub iterations: usize,
    pub converged: bool,
    /// Why this fit was not shown as an estimate (`null`: it was).
    pub held_back: Option<String>,
}

/// What the fitting thread has published so far.
#[derive(Clone, Debug, Default)]
pub struct LiveFitState {
    /// Bumped on every estimate shown; the overlay follows it.
    pub version: u64,
    /// The newest shown values as (dotted rig key, value).
    pub fitted: Vec<(String, f64)>,
    /// The newest estimate shown (held-back fits are not).
    pub last: Option<Identification>,
    /// Its window, s.
    pub last_window_s: Option<(f64, f64)>,
    /// The newest held-back fit's window, s, and why it was held back.
    pub last_held_back: Option<((f64, f64), String)>,
    pub history: Vec<WindowEstimate>,
    pub stats: LiveFitStats,
    /// Windows handed to the fitting thread.
    pub submitted: u64,
    /// Wall-clock time of the fits, total and longest, ms.
    pub fit_ms_total: f64,
    pub fit_ms_max: f64,
    /// Windows skipped because a fit was still running.
    pub skipped: u64,
    /// Distinct error messages (at most `MAX_ERRORS`).
    pub errors: Vec<String>,
    /// The sink has finished (or is gone): nothing more will come.
    pub done: bool,
}

const MAX_ERRORS: usize = 20;
/// History entries kept in the recording at most (the oldest go first).
const MAX_HISTORY: usize = 10_000;

/// The hand-over between the fitting thread and its readers.
#[derive(Debug, Default)]
pub struct LiveFitShared {
    state: Mutex<LiveFitState>,
    finished: Condvar,
    /// A road test's corners, each fitted on its own: (corner name, its
    /// record), in harvester order; empty for a whole-rig fit.
    corners: Mutex<Vec<(String, Arc<LiveFitShared>)>>,
}

impl LiveFitShared {
    pub fn state(&self) -> MutexGuard<'_, LiveFitState> {
        self.state.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// Wait until the sink has finished (its final fit included), at most
    /// `timeout`; whether it had.
    pub fn wait_done(&self, timeout: Duration) -> bool {
        let guard = self.state();
        let (guard, _) = self
            .finished
            .wait_timeout_while(guard, timeout, |s| !s.done)
            .unwrap_or_else(|e| e.into_inner());
        guard.done
    }

    /// The records of a road test's corners (empty for a whole-rig fit).
    pub fn corners(&self) -> Vec<(String, Arc<LiveFitShared>)> {
        self.corners
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .clone()
    }

    fn add_corner(&self, name: &str) -> Arc<LiveFitShared> {
        let corner = Arc::new(LiveFitShared::default());
        self.corners
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .push((name.to_string(), corner.clone()));
        corner
    }

    fn mark_done(&self) {
        self.state().done = true;
        self.finished.notify_all();
    }

    /// The metadata record for the recording: the final estimate as the
    /// JSON of `rigscope identify --format json`, its window, the counts
    /// and the history of every window; on a road test, each corner's
    /// under its name (`front/final`, `front/stats`, ...) and the names
    /// in `corners`.
    pub fn metadata(&self) -> BTreeMap<String, String> {
        let corners = self.corners();
        if !corners.is_empty() {
            let names: Vec<&str> = corners.iter().map(|(n, _)| n.as_str()).collect();
            let mut m = BTreeMap::new();
            m.insert(
                "corners".into(),
                serde_json::to_string(&names).unwrap_or_default(),
            );
            for (name, c) in &corners {
                m.extend(
                    c.metadata()
                        .into_iter()
                        .map(|(k, v)| (format!("{name}/{k}"), v)),
                );
            }
            return m;
        }
        let s = self.state();
        let mut m = BTreeMap::new();
        let json = |v: serde_json::Result<String>| v.unwrap_or_else(|e| format!("\"{e}\""));
        if let Some(last) = &s.last {
            m.insert("final".into(), json(serde_json::to_string(last)));
        }
        if let Some((a, b)) = s.last_window_s {
            m.insert("final_window_s".into(), format!("[{a}, {b}]"));
        }
        m.insert("stats".into(), json(serde_json::to_string(&s.stats)));
        m.insert("skipped_windows".into(), s.skipped.to_string());
        m.insert("fit_ms_max".into(), format!("{:.3}", s.fit_ms_max));
        m.insert("history".into(), json(serde_json::to_string(&s.history)));
        m.insert("errors".into(), json(serde_json::to_string(&s.errors)));
        m
    }
}

struct Job {
    segments: Vec<Dataset>,
    /// Source time of the window's newest sample (where the view shows
    /// the estimate).
    end_ns: i64,
    /// The window, s from the first sample seen (for messages).
    window_s: (f64, f64),
}

/// What one fit of a [`LiveFitSink`] runs on: the whole rig driven by
/// the base motion, a four-poster's whole vehicle driven by every
/// wheel's base (`identify::joint`, its per-axle keys), or (a road test,
/// no base motion recorded) one corner's suspension stage driven by its
/// wheel motion, with the stage's keys.
#[derive(Clone, Debug)]
pub struct LaneFit {
    pub plan: FitChannels,
    pub options: LiveOptions,
    /// The corner's name ("front", "fl", ...) of a stage fit; none for
    /// the whole rig.
    pub corner: Option<String>,
}

impl LaneFit {
    /// The fits `options` asks of `groups`: on a four-poster (every
    /// wheel's base recorded) one joint fit of the vehicle, else the
    /// whole rig when a base motion is recorded, else one per corner
    /// with wheel motion. The default keys (`identify::DEFAULT_KEYS`, a
    /// quarter car's) become the joint fit's (`identify::joint::
    /// default_keys`) or each stage's (`identify::stage::default_keys`);
    /// keys named with `--fit` are kept.
    pub fn plan(
        rig: &Rig,
        groups: &[ChannelGroup],
        options: &LiveOptions,
    ) -> Result<Vec<LaneFit>, IdentifyError> {
        let keys_given =
            (options.fit.keys.iter().map(String::as_str)).ne(DEFAULT_KEYS.iter().copied());
        if let Some(plan) =
            FitChannels::find_joint(rig, groups).map_err(IdentifyError::JointPlan)?
        {
            let mut options = options.clone();
            if !keys_given {
                options.fit.keys = crate::identify::joint::default_keys();
            }
            return Ok(vec![LaneFit {
                plan,
                options,
                corner: None,
            }]);
        }
        match FitChannels::find(rig, groups) {
            Err(IdentifyError::NoBaseMotion) => {}
            other => {
                return other.map(|plan| {
                    vec![LaneFit {
                        plan,
                        options: options.clone(),
                        corner: None,
                    }]
                });
            }
        }
        let corners = FitChannels::find_corners(rig, groups)?;
        if corners.is_empty() {
            return Err(IdentifyError::NoBaseMotion);
        }
        let corners_len = crate::identify::stage::corners(rig);
        let names = crate::model::Model::from_rig(rig)
            .map_err(|e| IdentifyError::Model(e.to_string()))?
            .ss
            .corner_names;
        Ok(corners
            .into_iter()
            .map(|plan| {
                let h = plan.stage.unwrap_or(0);
                let fit = plan.options(rig, &options.fit, keys_given);
                let mut publish = options.publish.clone();
                publish.min_band_share = publish.stage_min_band_share;
                LaneFit {
                    // A quarter car's one corner has no name: its estimates
                    // are the rig's, as a shaker fit's.
                    corner: names
                        .get(h)
                        .filter(|n| !n.is_empty() && corners_len > 1)
                        .map(|n| n.to_string()),
                    options: LiveOptions {
                        fit,
                        publish,
                        ..options.clone()
                    },
                    plan,
                }
            })
            .collect())
    }

    /// The name the view and the records give parameter `key`:
    /// `front/bl_tm` for a corner (its own entity path), `bl_tm` for the
    /// whole rig.
    pub fn name(&self, key: &str) -> String {
        let name = crate::identify::parameter_name(key, self.plan.stage);
        match &self.corner {
            Some(c) => format!("{c}/{name}"),
            None => name,
        }
    }

    /// The names of every fitted parameter (the view's panels).
    pub fn names(&self) -> Vec<String> {
        self.options.fit.keys.iter().map(|k| self.name(k)).collect()
    }

    /// Whether this fit draws its model over the measured channels: a
    /// stage (no base motion to drive the streaming overlay) and a joint
    /// fit (the overlay runs one base input, a four-poster has one per
    /// wheel) do; a whole-rig fit leaves that to the overlay.
    fn draws_model(&self) -> bool {
        self.plan.stage.is_some() || self.plan.outputs.iter().any(|o| is_input(&o.quantity))
    }
}

/// The excitation limit of a stage fit (`PublishLimits::stage_min_band_share`)
/// unless one is given: a road's wheel motion is broadband, its
/// displacement power falling about as f^-2 (ISO 8608), so a stage's one
/// mode band (mode / 1.5 to x 1.5) holds 3-6 % of it on the simulated
/// class C road at 40 km/h (`replay recordings/road-quarter-car.mcap
/// --identify`), never the shaker's 10 %. 1 % still refuses a car
/// standing still, whose wheel "motion" is sensor noise (white in
/// acceleration: about 0.1 % in the band), and a slow sine.
pub const STAGE_MIN_BAND_SHARE: f64 = 0.01;

/// One fit's window, its fitting thread and its record.
struct Lane {
    window: LiveWindow,
    jobs: Option<SyncSender<Job>>,
    worker: Option<std::thread::JoinHandle<()>>,
    /// The sink's record for the whole rig; a corner's own record (listed
    /// in the sink's, `LiveFitShared::corners`) on a road test.
    shared: Arc<LiveFitShared>,
    /// Reference values for the view.
    marks: Arc<Mutex<Marks>>,
    corner: Option<String>,
}

pub struct LiveFitSink {
    lanes: Vec<Lane>,
    shared: Arc<LiveFitShared>,
    /// Source time of the first sample seen (the windows' zero).
    t0_ns: Option<i64>,
    /// Wait for a running fit instead of skipping a due window (see
    /// `identify::WhenBusy`): asked for, or a saved view.
    wait_for_fits: bool,
}

/// What the view draws beside each parameter's estimates, by parameter
/// name: where the fit started and, when known (the demo), the truth.
#[derive(Clone, Debug, Default)]
struct Marks {
    start: BTreeMap<String, f64>,
    truth: BTreeMap<String, f64>,
}

impl Marks {
    /// The truth of `name`, by the name itself or (a corner's
    /// `front/bl_tm`) by the parameter's.
    fn truth(&self, name: &str) -> Option<f64> {
        let bare = name.rsplit_once('/').map_or(name, |(_, n)| n);
        self.truth
            .get(name)
            .or_else(|| self.truth.get(bare))
            .copied()
    }
}

/// What a fitting thread needs besides its jobs.
struct Worker {
    fitter: LiveFitter,
    shared: Arc<LiveFitShared>,
    view: Option<(SharedCanvas, Arc<Mutex<Marks>>)>,
    lane: LaneFit,
    ss: crate::model::StateSpace,
    /// A stage fit draws its model over the measured channels (there is
    /// no streaming overlay without base motion): up to here so far.
    drawn_to_ns: Option<i64>,
}

impl LiveFitSink {
    /// A live fit of `options.fit.keys` starting from `rig`'s values, on
    /// the group of `groups` that holds the base motion, or on a road
    /// test one per corner ([`LaneFit::plan`]), publishing into `shared`
    /// (a corner's into its own record, listed in `shared`). `view`, when
    /// given, gets the estimates.
    pub fn new(
        rig: &Rig,
        groups: &[ChannelGroup],
        options: LiveOptions,
        view: Option<SharedCanvas>,
        shared: Arc<LiveFitShared>,
    ) -> Result<LiveFitSink, IdentifyError> {
        let fits = LaneFit::plan(rig, groups, &options)?;
        let ss = crate::model::Model::from_rig(rig)
            .map_err(|e| IdentifyError::Model(e.to_string()))?
            .ss;
        let wait_for_fits =
            options.when_busy == WhenBusy::Wait || view.as_ref().is_some_and(|v| v.is_lossless());
        let mut lanes = Vec::new();
        for fit in fits {
            // Checks the keys now, so a bad --fit fails at start-up.
            crate::identify::check_keys(rig, &fit.options.fit.keys)?;
            let lane_shared = match &fit.corner {
                Some(c) => shared.add_corner(c),
                None => shared.clone(),
            };
            lanes.push(Lane::start(
                rig,
                groups,
                fit,
                &ss,
                view.clone(),
                lane_shared,
            )?);
        }
        Ok(LiveFitSink {
            lanes,
            shared,
            t0_ns: None,
            wait_for_fits,
        })
    }

    /// Draw these true values (by parameter name) beside the estimates.
    pub fn with_truth(self, truth: impl IntoIterator<Item = (String, f64)>) -> LiveFitSink {
        let truth: Vec<(String, f64)> = truth.into_iter().collect();
        for lane in &self.lanes {
            lane.marks
                .lock()
                .unwrap_or_else(|e| e.into_inner())
                .truth
                .extend(truth.iter().cloned());
        }
        self
    }
}

impl Lane {
    fn start(
        rig: &Rig,
        groups: &[ChannelGroup],
        fit: LaneFit,
        ss: &crate::model::StateSpace,
        view: Option<SharedCanvas>,
        shared: Arc<LiveFitShared>,
    ) -> Result<Lane, IdentifyError> {
        let stride = groups[fit.plan.group].channels.len();
        let window = LiveWindow::new(fit.plan.clone(), stride, &fit.options);
        let (tx, rx) = sync_channel::<Job>(1);
        let start = fit
            .options
            .fit
            .keys
            .iter()
            .filter_map(|k| Some((fit.name(k), rig.value(k)?)))
            .collect();
        let marks = Arc::new(Mutex::new(Marks {
            start,
            truth: BTreeMap::new(),
        }));
        let worker = Worker {
            fitter: LiveFitter::new(rig.clone(), fit.options.clone()),
            shared: shared.clone(),
            view: view.map(|v| (v, marks.clone())),
            ss: ss.clone(),
            drawn_to_ns: None,
            lane: fit.clone(),
        };
        let worker = std::thread::Builder::new()
            .name("live identification".into())
            .spawn(move || worker.run(rx))
            .map_err(|e| IdentifyError::Model(format!("cannot start the fitting thread: {e}")))?;
        Ok(Lane {
            window,
            jobs: Some(tx),
            worker: Some(worker),
            shared,
            marks,
            corner: fit.corner,
        })
    }

    fn job(&self, t0_ns: Option<i64>) -> Option<Job> {
        let segments = self.window.segments();
        let from_ns = segments.first()?.t0_ns;
        let end_ns = self.window.end_ns()?;
        let t0 = t0_ns.unwrap_or(0);
        Some(Job {
            segments,
            end_ns,
            window_s: ((from_ns - t0) as f64 * 1e-9, (end_ns - t0) as f64 * 1e-9),
        })
    }
}

impl Worker {
    fn run(mut self, rx: Receiver<Job>) {
        for job in rx {
            self.fit(job);
        }
    }

    fn fit(&mut self, job: Job) {
        let started = std::time::Instant::now();
        let (plan, ss) = (&self.lane.plan, &self.ss);
        let result = self.fitter.fit(&job.segments).map(|mut f| {
            plan.name_results(ss, &mut f.result);
            if let Some(h) = &mut f.held_back {
                plan.name_held_back(ss, h);
            }
            f
        });
        let (t_end, window) = (job.end_ns, job.window_s);
        let ms = started.elapsed().as_secs_f64() * 1e3;
        let label = self
            .lane
            .corner
            .as_ref()
            .map_or(String::new(), |c| format!("corner {c}: "));
        if let (
            Ok(LiveFit {
                result: r,
                held_back: None,
            }),
            Some((v, _)),
        ) = (&result, &self.view)
            && self.lane.draws_model()
        {
            let names: Vec<&str> = plan.outputs.iter().map(|o| o.name.as_str()).collect();
            self.drawn_to_ns = draw_fit(
                v.as_ref(),
                (self.fitter.rig(), &job.segments, r),
                &names,
                self.drawn_to_ns,
            );
        }
        let shared = self.shared.clone();
        let mut s = shared.state();
        s.stats = self.fitter.stats.clone();
        s.fit_ms_total += ms;
        s.fit_ms_max = s.fit_ms_max.max(ms);
        match result {
            Ok(LiveFit {
                result: r,
                held_back: Some(why),
            }) => {
                if let Some((v, _)) = &self.view {
                    v.log_note(
                        t_end,
                        true,
                        format!("{label}{}", held_back_note(window, &why)),
                    );
                }
                push_history(&mut s, estimate(window, &r, Some(why.to_string())));
                s.last_held_back = Some((window, why.to_string()));
            }
            Ok(LiveFit {
                result: r,
                held_back: None,
            }) => {
                if let Some((v, marks)) = &self.view {
                    let marks = marks.lock().unwrap_or_else(|e| e.into_inner()).clone();
                    publish(v.as_ref(), (t_end, window), &r, &marks, &self.lane);
                }
                s.version += 1;
                s.fitted = r.overrides();
                s.last_window_s = Some(window);
                push_history(&mut s, estimate(window, &r, None));
                s.last = Some(r);
            }
            Err(e) => {
                let text = format!(
                    "{label}live identification, window {:.1}-{:.1} s: {e}",
                    window.0, window.1
                );
                if let Some((v, _)) = &self.view {
                    v.log_note(t_end, true, text);
                }
                let e = e.to_string();
                if s.errors.len() < MAX_ERRORS && !s.errors.contains(&e) {
                    s.errors.push(e);
                }
            }
        }
    }
}

/// A stage or joint fit's model over the measured channels of its window
/// (`model/<channel>`, with the residual), from where the last drawn fit
/// ended, so each stretch of data is drawn once, by the estimate shown
/// when it arrived (the first, over its whole window). A joint fit's
/// other wheels' bases ride among the outputs but are inputs, with no
/// prediction: they are passed over. The new end.
fn draw_fit(
    view: &dyn Canvas,
    (rig, segments, r): (&Rig, &[Dataset], &Identification),
    names: &[&str],
    drawn_to_ns: Option<i64>,
) -> Option<i64> {
    let Ok(predicted) = crate::identify::predict(rig, segments, &r.warm) else {
        return drawn_to_ns;
    };
    let mut end = drawn_to_ns;
    for (d, p) in segments.iter().zip(&predicted) {
        let t: Vec<i64> = (0..d.samples()).map(|k| d.time_ns(k)).collect();
        let from = t.partition_point(|t| drawn_to_ns.is_some_and(|e| *t <= e));
        if from == t.len() {
            continue;
        }
        // A segment's outputs (and their predictions) are the plan's, in
        // order, but for the bases of a joint fit.
        let measured = (d.outputs.iter().zip(names)).filter(|(m, _)| !is_input(&m.quantity));
        for (ch, (measured, name)) in p.channels.iter().zip(measured) {
            // The view may be gone; the drawing is best effort.
            let _ = view.log_overlay(
                name,
                &t[from..],
                &ch.values[from..],
                &measured.values[from..],
            );
        }
        end = t.last().copied().max(end);
    }
    end
}
fn push_history(s: &mut LiveFitState, e: WindowEstimate) {
    if s.history.len() >= MAX_HISTORY {
        s.history.remove(0);
    }
    s.history.push(e);
}

/// The events log's line for a fit held back: "fit 0.0-4.0 s held back
/// (not drawn as an estimate): bl_tm std 85 % of value (limit 20 %)".
pub fn held_back_note(window: (f64, f64), why: &HeldBack) -> String {
    format!(
        "fit {:.1}-{:.1} s held back (not drawn as an estimate): {why}",
        window.0, window.1
    )
}

fn estimate(window: (f64, f64), r: &Identification, held_back: Option<String>) -> WindowEstimate {
    WindowEstimate {
        from_s: window.0,
        to_s: window.1,
        parameters: r
            .parameters
            .iter()
            .map(|(k, p)| (k.clone(), [p.value, p.ci95[0], p.ci95[1]]))
            .collect(),
        iterations: r.fit.iterations,
        converged: r.fit.converged,
        held_back,
    }
}

/// Each parameter with its band, where it started and (when known) the
/// truth, and one line in the events log; a corner's under its own
/// entity path (`params/front/bl_tm`).
fn publish(
    view: &dyn Canvas,
    (t_ns, window): (i64, (f64, f64)),
    r: &Identification,
    marks: &Marks,
    lane: &LaneFit,
) {
    let mut parts = Vec::new();
    for ((name, p), key) in r.parameters.iter().zip(&r.warm.keys) {
        let (lo, hi) = if p.identifiable {
            (p.ci95[0], p.ci95[1])
        } else {
            (f64::NAN, f64::NAN)
        };
        let path = lane.name(key);
        view.log_parameter(&path, t_ns, p.value, lo, hi);
        let start = marks.start.get(&path).copied().unwrap_or(f64::NAN);
        view.log_parameter_marks(&path, t_ns, start, marks.truth(&path));
        parts.push(if p.identifiable {
            format!("{name} {}", crate::format::sig(p.value, 4))
        } else {
            format!("{name} not identifiable")
        });
    }
    let corner = lane
        .corner
        .as_ref()
        .map_or(String::new(), |c| format!("corner {c}: "));
    let text = format!(
        "{corner}fit {:.1}-{:.1} s ({} iterations{}): {}",
        window.0,
        window.1,
        r.fit.iterations,
        if r.fit.converged {
            ""
        } else {
            ", not converged"
        },
        parts.join(", ")
    );
    view.log_note(t_ns, !r.fit.converged, text);
}

impl Sink for LiveFitSink {
    type Error = Infallible;

    fn write_block(&mut self, block: &SampleBlock) -> Result<(), Infallible> {
        let group = usize::from(block.group);
        if self.t0_ns.is_none() && self.lanes.iter().any(|l| l.window.plan.group == group) {
            self.t0_ns = block.t_source_ns.first().copied();
        }
        for lane in &mut self.lanes {
            lane.window.push(block);
            if !lane.window.take_due() {
                continue;
            }
            let Some(job) = lane.job(self.t0_ns) else {
                continue;
            };
            if let Some(tx) = &lane.jobs {
                let sent = if self.wait_for_fits {
                    tx.send(job).map_err(|e| TrySendError::Disconnected(e.0))
                } else {
                    tx.try_send(job)
                };
                match sent {
                    Ok(()) => lane.shared.state().submitted += 1,
                    Err(TrySendError::Full(_)) => lane.shared.state().skipped += 1,
                    Err(TrySendError::Disconnected(_)) => {}
                }
            }
        }
        Ok(())
    }

    fn write_event(&mut self, _event: &Event) -> Result<(), Infallible> {
        // The fit reads samples only; the recording and the view keep the events.
        Ok(())
    }

    fn finish(mut self: Box<Self>) -> Result<String, Infallible> {
        // The newest data gets a last fit (waiting for a free slot).
        for lane in &mut self.lanes {
            if lane.window.has_new_data()
                && let (Some(tx), Some(job)) = (&lane.jobs, lane.job(self.t0_ns))
                && tx.send(job).is_ok()
            {
                lane.shared.state().submitted += 1;
            }
            lane.jobs = None;
        }
        let mut lines = Vec::new();
        for lane in &mut self.lanes {
            if let Some(w) = lane.worker.take() {
                let _ = w.join();
            }
            lane.shared.mark_done();
            let s = lane.shared.state();
            let tried = (s.stats.fits + s.stats.failures).max(1) as f64;
            let corner = lane
                .corner
                .as_ref()
                .map_or(String::new(), |c| format!(" of corner {c}"));
            lines.push(format!(
                "live identification{corner}: {}; {} windows skipped while busy; {:.0} ms a fit on average, {:.0} ms the longest",
                s.stats.describe(),
                s.skipped,
                s.fit_ms_total / tried,
                s.fit_ms_max
            ));
        }
        self.shared.mark_done();
        Ok(lines.join("\n"))
    }
}

impl Drop for LiveFitSink {
    fn drop(&mut self) {
        // Readers must never wait for a sink that is gone.
        for lane in &self.lanes {
            lane.shared.mark_done();
        }
        self.shared.mark_done();
    }
}

#[cfg(test)]
#[path = "live_fit_tests.rs"]
mod tests;
