//! Windowed identification of a long recording: the policy of
//! `rigscope identify --window-s`. Sample blocks go in as a recording
//! yields them (in time order); [`Windows`] keeps only the samples of the
//! window being filled, fits each window once data past its end arrive (or
//! the data end), and hands back one [`WindowFit`] per window, failures
//! included with their reason; the data's last stub, under half a window,
//! is left out and said ([`LeftOut`]). Each window starts from the previous
//! window's estimate (a warm, time-domain-only refit) unless that one
//! failed or did not converge; a warm refit that does not converge is
//! redone cold. Memory is bounded by one window of the fit's columns (and
//! of the temperature channel), never by the recording.
//!
//! Pure: blocks in, estimates out. It must not read files, print or keep
//! time; the CLI streams the recording and prints the rows.

use super::result::ordered_map;
use super::{
    Dataset, FitChannels, FitSummary, Identification, IdentifyError, Options, ParameterEstimate,
};
use crate::model::StateSpace;
use crate::recording::{ChannelGroup, SampleBlock};
use crate::rig::Rig;
use serde::ser::SerializeMap;
use serde::{Serialize, Serializer};

/// Fewest samples a window is fitted from.
pub const MIN_WINDOW_SAMPLES: usize = 16;

/// Why a window has no estimate.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum WindowError {
    #[error("no samples in the window (a gap in the recording)")]
    NoSamples,
    #[error("{samples} samples in the window: too few to identify (at least {MIN_WINDOW_SAMPLES})")]
    TooFew { samples: usize },
    #[error("the fit failed: {0}")]
    Fit(#[source] IdentifyError),
    #[error("the fit diverged: {parameter} is {value}")]
    Diverged { parameter: String, value: f64 },
}

/// The window length and step and the span windowed, ns from the fit
/// group's first sample.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct WindowSpan {
    pub window_ns: i64,
    pub step_ns: i64,
    pub from_ns: i64,
    pub to_ns: Option<i64>,
}

/// The recorded temperature channel whose mean goes into each window.
#[derive(Clone, Debug, PartialEq)]
pub struct TemperatureChannel {
    pub group: usize,
    pub column: usize,
    pub name: String,
    pub unit: String,
}

impl TemperatureChannel {
    /// The first channel of quantity `temperature` (or starting with
    /// `temperature`), else of unit `C`, `degC`, `°C` or `K`, else whose
    /// name contains `temp`; in group order, the fit's group first.
    pub fn find(groups: &[ChannelGroup], fit_group: usize) -> Option<TemperatureChannel> {
        let order = std::iter::once(fit_group).chain((0..groups.len()).filter(|&g| g != fit_group));
        let tests: [&dyn Fn(&crate::recording::ChannelInfo) -> bool; 3] = [
            &|c| c.quantity.to_ascii_lowercase().starts_with("temperature"),
            &|c| matches!(c.unit.as_str(), "C" | "degC" | "°C" | "K" | "degK"),
            &|c| c.name.to_ascii_lowercase().contains("temp"),
        ];
        let order: Vec<usize> = order.filter(|&g| g < groups.len()).collect();
        for test in tests {
            for &g in &order {
                if let Some(column) = groups[g].channels.iter().position(test) {
                    let c = &groups[g].channels[column];
                    return Some(TemperatureChannel {
                        group: g,
                        column,
                        name: c.name.clone(),
                        unit: c.unit.clone(),
                    });
                }
            }
        }
        None
    }
}

/// A window's temperature mean.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TemperatureMean {
    pub channel: String,
    pub unit: String,
    /// Mean of the channel's finite samples in the window; `None` when the
    /// window holds none.
    pub mean: Option<f64>,
    pub samples: usize,
}

/// One window's outcome.
#[derive(Debug, PartialEq)]
pub struct WindowFit {
    /// Seconds from the fit group's first sample.
    pub from_s: f64,
    pub to_s: f64,
    /// Samples of the fit's group in the window.
    pub samples: usize,
    /// Segments (the window split at gaps).
    pub segments: usize,
    /// Started from the previous window's estimate.
    pub warm_start: bool,
    pub temperature: Option<TemperatureMean>,
    pub result: Result<Identification, WindowError>,
}

impl WindowFit {
    pub fn failed(&self) -> bool {
        self.result.is_err()
    }
}

/// `parameters` as the single fit prints them.
struct Parameters<'a>(&'a [(String, ParameterEstimate)]);

impl Serialize for Parameters<'_> {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        ordered_map(self.0, s)
    }
}

/// `{"from_s","to_s","parameters","fit",...}`: `parameters` and `fit` are
/// the single fit's objects, `null` with `error` set when the window
/// failed.
impl Serialize for WindowFit {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut m = s.serialize_map(None)?;
        m.serialize_entry("from_s", &self.from_s)?;
        m.serialize_entry("to_s", &self.to_s)?;
        let ok = self.result.as_ref().ok();
        m.serialize_entry("parameters", &ok.map(|r| Parameters(&r.parameters)))?;
        m.serialize_entry("fit", &ok.map(|r| &r.fit))?;
        m.serialize_entry("samples", &self.samples)?;
        m.serialize_entry("segments", &self.segments)?;
        m.serialize_entry("warm_start", &self.warm_start)?;
        if let Some(t) = &self.temperature {
            m.serialize_entry("temperature", t)?;
        }
        let error = self.result.as_ref().err().map(|e| e.to_string());
        m.serialize_entry("error", &error)?;
        let warnings: &[String] = ok.map_or(&[], |r| &r.warnings);
        m.serialize_entry("warnings", warnings)?;
        m.end()
    }
}

/// The windowing state: the open window's samples and the last estimate.
pub struct Windows<'a> {
    rig: &'a Rig,
    ss: &'a StateSpace,
    plan: &'a FitChannels,
    options: &'a Options,
    span: WindowSpan,
    /// The fit group's first sample time, ns: window times count from it.
    t0_ns: i64,
    /// Buffered fit-group samples: times and the plan's columns.
    t: Vec<i64>,
    cols: Vec<Vec<f64>>,
    columns: Vec<usize>,
    group_width: usize,
    temperature: Option<(TemperatureChannel, usize)>,
    temp_t: Vec<i64>,
    temp_v: Vec<f64>,
    /// Start of the next window to fit, ns from `t0_ns`.
    next_from_ns: i64,
    /// Latest fit-group sample seen, ns (absolute).
    latest_ns: Option<i64>,
    ended: bool,
    /// Whether a window starts from the previous window's estimate.
    warm_starts: bool,
    warm: Option<super::WarmStart>,
    left_out: Option<LeftOut>,
}

/// The end of the data, too short for a window: the data end less than
/// half a window after its start.
#[derive(Clone, Debug, PartialEq)]
pub struct LeftOut {
    /// Start of the window it would have been, s from the first sample.
    pub from_s: f64,
    pub samples: usize,
    /// From the window's start to the last sample, s.
    pub duration_s: f64,
}

impl<'a> Windows<'a> {
    /// `groups` are the recording's; `t0_ns` its fit group's first sample.
    pub fn new(
        rig: &'a Rig,
        ss: &'a StateSpace,
        plan: &'a FitChannels,
        options: &'a Options,
        groups: &[ChannelGroup],
        span: WindowSpan,
        t0_ns: i64,
    ) -> Windows<'a> {
        let columns = plan.columns();
        let temperature = TemperatureChannel::find(groups, plan.group).map(|t| {
            let width = groups[t.group].channels.len();
            (t, width)
        });
        Windows {
            rig,
            ss,
            plan,
            options,
            span,
            t0_ns,
            t: Vec::new(),
            cols: vec![Vec::new(); columns.len()],
            columns,
            group_width: groups[plan.group].channels.len().max(1),
            temperature,
            temp_t: Vec::new(),
            temp_v: Vec::new(),
            next_from_ns: span.from_ns,
            latest_ns: None,
            ended: false,
            warm_starts: true,
            warm: None,
            left_out: None,
        }
    }

    /// Every window fitted from the rig's values, as a single fit is, not
    /// from the previous window's estimate: each row then depends on its
    /// window alone (`identify --batch`).
    pub fn cold_starts(mut self) -> Windows<'a> {
        self.warm_starts = false;
        self
    }

    /// The temperature channel found, if any.
    pub fn temperature_channel(&self) -> Option<&TemperatureChannel> {
        self.temperature.as_ref().map(|(t, _)| t)
    }

    /// Buffers the block's samples that fall in a window still to fit.
    pub fn push(&mut self, b: &SampleBlock) {
        let keep_from = self.t0_ns.saturating_add(self.next_from_ns);
        let keep_to = self
            .span
            .to_ns
            .map_or(i64::MAX, |to| self.t0_ns.saturating_add(to));
        if usize::from(b.group) == self.plan.group {
            for (k, &t) in b.t_source_ns.iter().enumerate() {
                self.latest_ns = Some(self.latest_ns.map_or(t, |l| l.max(t)));
                if t < keep_from || t >= keep_to {
                    continue;
                }
                let row = &b.values[k * self.group_width..(k + 1) * self.group_width];
                self.t.push(t);
                for (col, &c) in self.cols.iter_mut().zip(&self.columns) {
                    col.push(row[c]);
                }
            }
        }
        if let Some((tc, width)) = &self.temperature
            && usize::from(b.group) == tc.group
        {
            for (k, &t) in b.t_source_ns.iter().enumerate() {
                if t >= keep_from && t < keep_to {
                    self.temp_t.push(t);
                    self.temp_v.push(b.values[k * width + tc.column]);
                }
            }
        }
    }

    /// No more blocks: the windows still open are fitted with what they
    /// hold, except a last one the data end less than half way into
    /// ([`Self::left_out`]).
    pub fn end(&mut self) {
        self.ended = true;
    }

    /// The end of the data left out as shorter than half a window.
    pub fn left_out(&self) -> Option<&LeftOut> {
        self.left_out.as_ref()
    }

    /// The end of the window starting at `from` (ns from `t0_ns`).
    fn window_end(&self, from: i64) -> i64 {
        let end = from.saturating_add(self.span.window_ns);
        self.span.to_ns.map_or(end, |to| end.min(to))
    }

    /// Fits and returns the next window once it is complete: data past its
    /// end have arrived, or the data ended while samples were left.
    pub fn next_window(&mut self) -> Option<WindowFit> {
        let from = self.next_from_ns;
        if self.span.to_ns.is_some_and(|to| from >= to) {
            return None;
        }
        let to = self.window_end(from);
        let (lo, hi) = (
            self.t0_ns.saturating_add(from),
            self.t0_ns.saturating_add(to),
        );
        let complete = self.latest_ns.is_some_and(|l| l >= hi);
        let pending = self.latest_ns.is_some_and(|l| l >= lo);
        if !(complete || (self.ended && pending)) {
            return None;
        }
        if let Some(latest) = self.latest_ns
            && !complete
            && latest.saturating_sub(lo).saturating_mul(2) < hi - lo
        {
            // The data end less than half a window into it: a stub, not a
            // window; said, not fitted.
            self.left_out = Some(LeftOut {
                from_s: from as f64 / 1e9,
                samples: self.samples_in(lo, hi),
                duration_s: (latest - lo) as f64 / 1e9,
            });
            self.next_from_ns = i64::MAX;
            return None;
        }
        let fit = self.fit(lo, hi, from, to);
        self.next_from_ns = from.saturating_add(self.span.step_ns);
        self.trim();
        Some(fit)
    }

    /// Drops buffered samples before the next window.
    fn trim(&mut self) {
        let keep_from = self.t0_ns.saturating_add(self.next_from_ns);
        let n = self.t.partition_point(|&t| t < keep_from);
        self.t.drain(..n);
        for c in &mut self.cols {
            c.drain(..n);
        }
        let n = self.temp_t.partition_point(|&t| t < keep_from);
        self.temp_t.drain(..n);
        self.temp_v.drain(..n);
    }

    /// Buffered fit-group samples in `[lo, hi)`.
    fn samples_in(&self, lo: i64, hi: i64) -> usize {
        self.t.partition_point(|&t| t < hi) - self.t.partition_point(|&t| t < lo)
    }

    fn fit(&mut self, lo: i64, hi: i64, from: i64, to: i64) -> WindowFit {
        let samples = self.samples_in(lo, hi);
        let segments = if samples >= MIN_WINDOW_SAMPLES {
            self.plan.segments(&self.t, &self.cols, lo, hi)
        } else {
            Vec::new()
        };
        let warm = self.warm.take().filter(|_| self.warm_starts);
        let (result, warm_start) = if samples == 0 {
            (Err(WindowError::NoSamples), false)
        } else if samples < MIN_WINDOW_SAMPLES {
            (Err(WindowError::TooFew { samples }), false)
        } else {
            self.estimate(&segments, warm.as_ref())
        };
        if let Ok(r) = &result
            && r.fit.converged
        {
            self.warm = Some(r.warm.clone());
        }
        WindowFit {
            from_s: from as f64 / 1e9,
            to_s: to as f64 / 1e9,
            samples,
            segments: segments.len(),
            warm_start,
            temperature: self.temperature_mean(lo, hi),
            result,
        }
    }

    /// A warm refit from `warm`, redone cold when it does not converge;
    /// also whether the estimate is the warm one.
    fn estimate(
        &self,
        segments: &[Dataset],
        warm: Option<&super::WarmStart>,
    ) -> (Result<Identification, WindowError>, bool) {
        let refit = warm.map(|w| super::refit(self.rig, segments, w, self.options.max_iterations));
        let (fitted, warm_start) = match refit {
            Some(Ok(r)) if r.fit.converged => (Ok(r), true),
            _ => (super::identify(self.rig, segments, self.options), false),
        };
        let checked = fitted.map_err(WindowError::Fit).and_then(|mut r| {
            if let Some((name, p)) = r.parameters.iter().find(|(_, p)| !p.value.is_finite()) {
                return Err(WindowError::Diverged {
                    parameter: name.clone(),
                    value: p.value,
                });
            }
            self.plan.name_results(self.ss, &mut r);
            Ok(r)
        });
        (checked, warm_start)
    }

    fn temperature_mean(&self, lo: i64, hi: i64) -> Option<TemperatureMean> {
        let (tc, _) = self.temperature.as_ref()?;
        let (a, b) = (
            self.temp_t.partition_point(|&t| t < lo),
            self.temp_t.partition_point(|&t| t < hi),
        );
        let finite: Vec<f64> = self.temp_v[a..b]
            .iter()
            .copied()
            .filter(|v| v.is_finite())
            .collect();
        Some(TemperatureMean {
            channel: tc.name.clone(),
            unit: tc.unit.clone(),
            mean: (!finite.is_empty()).then(|| finite.iter().sum::<f64>() / finite.len() as f64),
            samples: finite.len(),
        })
    }
}

/// One CSV row per window: the header for `parameters` (result names).
pub fn csv_header(parameters: &[String], temperature: bool) -> String {
    let mut h = vec!["from_s".to_string(), "to_s".into(), "samples".into()];
    for p in parameters {
        for suffix in ["", "_std", "_ci95_low", "_ci95_high"] {
            h.push(format!("{p}{suffix}"));
        }
    }
    h.extend(["iterations", "converged", "residual_variance", "nrmse_max"].map(String::from));
    if temperature {
        h.push("temperature_mean".into());
    }
    h.extend(["warm_start", "error"].map(String::from));
    h.join(",")
}

/// The row of `w` under [`csv_header`]; empty fields where it has no value.
pub fn csv_row(w: &WindowFit, parameters: &[String], temperature: bool) -> String {
    let num = |v: f64| {
        if v.is_finite() {
            format!("{v}")
        } else {
            String::new()
        }
    };
    let mut f = vec![num(w.from_s), num(w.to_s), w.samples.to_string()];
    let ok = w.result.as_ref().ok();
    for name in parameters {
        match ok.and_then(|r| r.parameter(name)) {
            Some(p) => f.extend([num(p.value), num(p.std), num(p.ci95[0]), num(p.ci95[1])]),
            None => f.extend(std::iter::repeat_n(String::new(), 4)),
        }
    }
    match ok.map(|r| &r.fit) {
        Some(FitSummary {
            iterations,
            converged,
            residual_variance,
            nrmse,
            ..
        }) => f.extend([
            iterations.to_string(),
            converged.to_string(),
            num(*residual_variance),
            num(nrmse.values().copied().fold(f64::NAN, f64::max)),
        ]),
        None => f.extend(std::iter::repeat_n(String::new(), 4)),
    }
    if temperature {
        let mean = w.temperature.as_ref().and_then(|t| t.mean);
        f.push(mean.map(num).unwrap_or_default());
    }
    f.push(w.warm_start.to_string());
    let error = w.result.as_ref().err().map(|e| e.to_string());
    f.push(
        error
            .map(|e| crate::format::csv_field(&e).into_owned())
            .unwrap_or_default(),
    );
    f.join(",")
}

#[cfg(test)]
#[path = "windows_tests.rs"]
mod tests;
