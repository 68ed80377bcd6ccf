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
use super::view::{Canvas, SharedCanvas};
use crate::identify::{
    Dataset, FitChannels, HeldBack, Identification, IdentifyError, LiveFit, LiveFitStats,
    LiveFitter, LiveOptions, LiveWindow, WhenBusy,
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

    fn mark_done(&self) {
        self.state().done = true;
        self.finished.notify_all();
    }

    /// The metadata record for the recording: the final estimate as the
    /// JSON of `rigscope identify --format json`, its window, the counts
    /// and the history of every window.
    pub fn metadata(&self) -> BTreeMap<String, String> {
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

pub struct LiveFitSink {
    window: LiveWindow,
    jobs: Option<SyncSender<Job>>,
    worker: Option<std::thread::JoinHandle<()>>,
    shared: Arc<LiveFitShared>,
    /// Source time of the first sample seen (the windows' zero).
    t0_ns: Option<i64>,
    /// Reference values for the view.
    marks: Arc<Mutex<Marks>>,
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

impl LiveFitSink {
    /// A live fit of `options.fit.keys` starting from `rig`'s values, on
    /// the group of `groups` that holds the base motion, publishing into
    /// `shared`. `view`, when given, gets the estimates.
    pub fn new(
        rig: &Rig,
        groups: &[ChannelGroup],
        options: LiveOptions,
        view: Option<SharedCanvas>,
        shared: Arc<LiveFitShared>,
    ) -> Result<LiveFitSink, IdentifyError> {
        let plan = FitChannels::find(rig, groups)?;
        // Checks the keys now, so a bad --fit fails at start-up.
        crate::identify::check_keys(rig, &options.fit.keys)?;
        let stride = groups[plan.group].channels.len();
        let window = LiveWindow::new(plan, stride, &options);
        let (tx, rx) = sync_channel::<Job>(1);
        let fitter = LiveFitter::new(rig.clone(), options.clone());
        let ss = crate::model::Model::from_rig(rig)
            .map_err(|e| IdentifyError::Model(e.to_string()))?
            .ss;
        let plan = window.plan.clone();
        let wait_for_fits =
            options.when_busy == WhenBusy::Wait || view.as_ref().is_some_and(|v| v.is_lossless());
        let worker_shared = shared.clone();
        let start = options
            .fit
            .keys
            .iter()
            .filter_map(|k| Some((crate::identify::display_name(k), rig.value(k)?)))
            .collect();
        let marks = Arc::new(Mutex::new(Marks {
            start,
            truth: BTreeMap::new(),
        }));
        let view = view.map(|v| (v, marks.clone()));
        let worker = std::thread::Builder::new()
            .name("live identification".into())
            .spawn(move || work(rx, fitter, worker_shared, view, (plan, ss)))
            .map_err(|e| IdentifyError::Model(format!("cannot start the fitting thread: {e}")))?;
        Ok(LiveFitSink {
            window,
            jobs: Some(tx),
            worker: Some(worker),
            shared,
            t0_ns: None,
            marks,
            wait_for_fits,
        })
    }

    /// Draw these true values (by parameter name) beside the estimates.
    pub fn with_truth(self, truth: impl IntoIterator<Item = (String, f64)>) -> LiveFitSink {
        self.marks
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .truth
            .extend(truth);
        self
    }

    fn job(&self) -> Option<Job> {
        let segments = self.window.segments();
        let from_ns = segments.first()?.t0_ns;
        let end_ns = self.window.end_ns()?;
        let t0 = self.t0_ns.unwrap_or(0);
        Some(Job {
            segments,
            end_ns,
            window_s: ((from_ns - t0) as f64 * 1e-9, (end_ns - t0) as f64 * 1e-9),
        })
    }
}

fn work(
    rx: Receiver<Job>,
    mut fitter: LiveFitter,
    shared: Arc<LiveFitShared>,
    view: Option<(SharedCanvas, Arc<Mutex<Marks>>)>,
    (plan, ss): (FitChannels, crate::model::StateSpace),
) {
    for job in rx {
        let started = std::time::Instant::now();
        let result = fitter.fit(&job.segments).map(|mut f| {
            plan.name_results(&ss, &mut f.result);
            if let Some(h) = &mut f.held_back {
                plan.name_held_back(&ss, h);
            }
            f
        });
        let (t_end, window) = (job.end_ns, job.window_s);
        let ms = started.elapsed().as_secs_f64() * 1e3;
        let mut s = shared.state();
        s.stats = fitter.stats.clone();
        s.fit_ms_total += ms;
        s.fit_ms_max = s.fit_ms_max.max(ms);
        match result {
            Ok(LiveFit {
                result: r,
                held_back: Some(why),
            }) => {
                if let Some((v, _)) = &view {
                    v.log_note(t_end, true, held_back_note(window, &why));
                }
                push_history(&mut s, estimate(window, &r, Some(why.to_string())));
                s.last_held_back = Some((window, why.to_string()));
            }
            Ok(LiveFit {
                result: r,
                held_back: None,
            }) => {
                if let Some((v, marks)) = &view {
                    let marks = marks.lock().unwrap_or_else(|e| e.into_inner()).clone();
                    publish(v.as_ref(), t_end, window, &r, &marks);
                }
                s.version += 1;
                s.fitted = r.overrides();
                s.last_window_s = Some(window);
                push_history(&mut s, estimate(window, &r, None));
                s.last = Some(r);
            }
            Err(e) => {
                let text = format!(
                    "live identification, window {:.1}-{:.1} s: {e}",
                    window.0, window.1
                );
                if let Some((v, _)) = &view {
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
/// truth, and one line in the events log.
fn publish(view: &dyn Canvas, t_ns: i64, window: (f64, f64), r: &Identification, marks: &Marks) {
    let mut parts = Vec::new();
    for (key, p) in &r.parameters {
        let (lo, hi) = if p.identifiable {
            (p.ci95[0], p.ci95[1])
        } else {
            (f64::NAN, f64::NAN)
        };
        view.log_parameter(key, t_ns, p.value, lo, hi);
        let start = marks.start.get(key).copied().unwrap_or(f64::NAN);
        view.log_parameter_marks(key, t_ns, start, marks.truth.get(key).copied());
        parts.push(if p.identifiable {
            format!("{key} {}", crate::format::sig(p.value, 4))
        } else {
            format!("{key} not identifiable")
        });
    }
    let text = format!(
        "fit {:.1}-{:.1} s ({} iterations{}): {}",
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
        if self.t0_ns.is_none() && usize::from(block.group) == self.window.plan.group {
            self.t0_ns = block.t_source_ns.first().copied();
        }
        self.window.push(block);
        if !self.window.take_due() {
            return Ok(());
        }
        let Some(job) = self.job() else { return Ok(()) };
        if let Some(tx) = &self.jobs {
            let sent = if self.wait_for_fits {
                tx.send(job).map_err(|e| TrySendError::Disconnected(e.0))
            } else {
                tx.try_send(job)
            };
            match sent {
                Ok(()) => self.shared.state().submitted += 1,
                Err(TrySendError::Full(_)) => self.shared.state().skipped += 1,
                Err(TrySendError::Disconnected(_)) => {}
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
        if self.window.has_new_data()
            && let (Some(tx), Some(job)) = (&self.jobs, self.job())
            && tx.send(job).is_ok()
        {
            self.shared.state().submitted += 1;
        }
        self.jobs = None;
        if let Some(w) = self.worker.take() {
            let _ = w.join();
        }
        self.shared.mark_done();
        let s = self.shared.state();
        let tried = (s.stats.fits + s.stats.failures).max(1) as f64;
        Ok(format!(
            "live identification: {}; {} windows skipped while busy; {:.0} ms a fit on average, {:.0} ms the longest",
            s.stats.describe(),
            s.skipped,
            s.fit_ms_total / tried,
            s.fit_ms_max
        ))
    }
}

impl Drop for LiveFitSink {
    fn drop(&mut self) {
        // Readers must never wait for a sink that is gone.
        self.shared.mark_done();
    }
}

#[cfg(test)]
#[path = "live_fit_tests.rs"]
mod tests;
