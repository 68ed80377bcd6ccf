//! `--identify` on `record`, `replay` and `demo`: the flags, the live fit
//! they ask for (a [`LivePlan`], which the session runs), and the closing
//! summary of the final estimate.

use super::identify::dotted_key;
use anyhow::{Context, Result, bail};
use clap::Args;
use rigscope::identify::{DEFAULT_KEYS, LiveOptions, Options, PublishLimits};
use rigscope::pipeline::live_fit::{LiveFitShared, LiveFitState};
use rigscope::rig::Rig;
pub use rigscope::session::LivePlan;
use std::sync::Arc;

#[derive(Args, Debug, Clone)]
pub struct IdentifyLiveArgs {
    /// Identify the rig's parameters while the data comes in: a sliding
    /// window refitted every few seconds (warm-started from the last fit),
    /// streamed to the live view as params/<key> with 95 % bands and a
    /// fitted-model overlay; the final estimate goes into the recording
    /// (metadata rigscope.identification) and the closing summary.
    #[arg(long)]
    pub identify: bool,
    /// Rig keys fitted live, comma separated (default bl_tm, c1_ns_per_m,
    /// c2_ns_per_m, k1_n_per_m, k2_n_per_m).
    #[arg(
        long,
        value_name = "KEYS",
        value_delimiter = ',',
        requires = "identify"
    )]
    pub fit: Vec<String>,
    /// Length of the sliding window, seconds of data.
    #[arg(long, value_name = "T", default_value_t = 10.0, requires = "identify")]
    pub identify_window_s: f64,
    /// Refit every this many seconds of data.
    #[arg(long, value_name = "T", default_value_t = 2.0, requires = "identify")]
    pub identify_every_s: f64,
    #[command(flatten)]
    pub publish: PublishArgs,
}

/// When a live fit is shown as an estimate. A fit that misses a limit is
/// held back: counted in the summary, written to the events log with its
/// reason, and not drawn (`identify::publish`).
#[derive(Args, Debug, Clone)]
pub struct PublishArgs {
    /// Hold back a live fit when less than this percentage of the base
    /// input's power (as displacement) lies near the rig's modes (lowest /
    /// 1.5 to highest x 1.5): the window has not excited them yet. Default
    /// 10, and 1 for a road test's corner fits (driven by the wheel's
    /// broadband motion); given, it is the limit of both.
    #[arg(long, value_name = "PCT")]
    pub identify_min_band_pct: Option<f64>,
    /// Hold back a live fit when a parameter's standard deviation is more
    /// than this percentage of its value, or it is not identifiable.
    #[arg(long, value_name = "PCT", default_value_t = PublishLimits::default().max_relative_std * 100.0)]
    pub identify_max_std_pct: f64,
    /// Hold back a live fit when a channel's NRMSE is above this (0 is a
    /// perfect fit, 1 no better than predicting zero).
    #[arg(long, value_name = "E", default_value_t = PublishLimits::default().max_nrmse)]
    pub identify_max_nrmse: f64,
}

impl PublishArgs {
    pub fn limits(&self) -> Result<PublishLimits> {
        let pct = |name: &str, v: f64| {
            if (0.0..=100.0).contains(&v) {
                Ok(v / 100.0)
            } else {
                bail!("--{name} must be a percentage from 0 to 100, got {v}")
            }
        };
        if !(self.identify_max_nrmse > 0.0 && self.identify_max_nrmse.is_finite()) {
            bail!(
                "--identify-max-nrmse must be > 0 and finite, got {}",
                self.identify_max_nrmse
            );
        }
        let default = PublishLimits::default();
        let (shaker, stage) = match self.identify_min_band_pct {
            Some(v) => (
                pct("identify-min-band-pct", v)?,
                pct("identify-min-band-pct", v)?,
            ),
            None => (default.min_band_share, default.stage_min_band_share),
        };
        Ok(PublishLimits {
            min_band_share: shaker,
            stage_min_band_share: stage,
            max_relative_std: pct("identify-max-std-pct", self.identify_max_std_pct)?,
            max_nrmse: self.identify_max_nrmse,
        })
    }
}

impl IdentifyLiveArgs {
    /// The live fit these flags ask for, starting from `rig`.
    pub fn plan(&self, rig: &Rig) -> Result<Option<LivePlan>> {
        if !self.identify {
            return Ok(None);
        }
        rig.model_for("--identify (the live fit)")?;
        new_plan(
            rig,
            &self.fit,
            self.identify_window_s,
            self.identify_every_s,
            self.publish.limits()?,
        )
        .map(Some)
    }
}

/// A live fit starting from `start`, with the flags checked and the keys
/// resolved against it.
pub fn new_plan(
    start: &Rig,
    keys: &[String],
    window_s: f64,
    every_s: f64,
    publish: PublishLimits,
) -> Result<LivePlan> {
    if !(every_s > 0.0 && every_s.is_finite()) {
        bail!("--identify-every-s must be > 0, got {every_s}");
    }
    if !(window_s >= every_s && window_s.is_finite()) {
        bail!(
            "--identify-window-s must be at least --identify-every-s ({every_s}), got {window_s}"
        );
    }
    let keys_given = !keys.is_empty();
    let keys: Vec<String> = if keys.is_empty() {
        DEFAULT_KEYS.iter().map(|k| k.to_string()).collect()
    } else {
        keys.iter()
            .map(|k| dotted_key(start, k))
            .collect::<Result<_>>()?
    };
    // Keys named with --fit are checked now; the defaults when the sink
    // starts, which on a road test replaces them with each corner's
    // stage keys (a half car has no `model.c1_ns_per_m`).
    if keys_given {
        rigscope::identify::check_keys(start, &keys)
            .with_context(|| format!("--fit with {}", start.origin))?;
    }
    Ok(LivePlan {
        start: start.clone(),
        options: LiveOptions {
            window_s,
            every_s,
            fit: Options {
                keys,
                ..Options::default()
            },
            publish,
            ..LiveOptions::default()
        },
        shared: Arc::new(LiveFitShared::default()),
        truth: None,
    })
}

/// The closing summary: the final window's estimates with their
/// intervals and start values (and the truth, when known); on a road
/// test, each corner's.
pub fn print_summary(plan: &LivePlan, truth: Option<&Rig>) {
    let corners = plan.shared.corners();
    if corners.is_empty() {
        return print_state(&plan.shared.state(), "", truth);
    }
    for (name, c) in &corners {
        print_state(&c.state(), &format!(" of corner {name}"), truth);
    }
}

/// One fit's summary (`corner`: " of corner front", or empty).
fn print_state(s: &LiveFitState, corner: &str, truth: Option<&Rig>) {
    let held = s.last_held_back.as_ref().map(|((a, b), why)| {
        format!("the newest fit (window {a:.1}-{b:.1} s) was held back: {why}")
    });
    let Some(last) = &s.last else {
        match held {
            Some(held) => println!(
                "live identification{corner}: no estimate shown: {}; {held}",
                s.stats.describe()
            ),
            None => println!(
                "live identification{corner}: no estimate ({} fits failed{})",
                s.stats.failures,
                s.errors
                    .first()
                    .map(|e| format!("; first error: {e}"))
                    .unwrap_or_default()
            ),
        }
        return;
    };
    let (a, b) = s.last_window_s.unwrap_or((0.0, 0.0));
    println!(
        "live identification{corner}: {}; final window {a:.1}-{b:.1} s:",
        s.stats.describe()
    );
    let header_truth = if truth.is_some() {
        "   truth   error"
    } else {
        ""
    };
    // A joint fit's keys (`model.front.c2_ns_per_m`) are longer than 16.
    let width = (last.parameters.iter().map(|(n, _)| n.len()))
        .max()
        .map_or(16, |w| w.max(16));
    println!(
        "  {:<width$} {:>12} {:>29} {:>12}{header_truth}",
        "parameter", "value", "95 % interval", "started at"
    );
    for ((name, p), key) in last.parameters.iter().zip(&last.warm.keys) {
        let sig = super::frf::sig;
        let ci = if p.identifiable {
            rigscope::format::interval(p.ci95[0], p.ci95[1], 4)
        } else {
            "not identifiable".into()
        };
        let vs_truth = truth.and_then(|t| t.value(key)).map_or(String::new(), |t| {
            format!(" {:>9} {:>+6.2} %", sig(t), (p.value / t - 1.0) * 100.0)
        });
        println!(
            "  {name:<width$} {:>12} {ci:>29} {:>12}{vs_truth}",
            sig(p.value),
            sig(p.initial)
        );
    }
    for (channel, e) in &last.fit.nrmse {
        println!("  nrmse {channel}: {e:.4}");
    }
    // A fit held back after the last one shown is said, not hidden.
    let later = s
        .last_held_back
        .as_ref()
        .is_some_and(|((_, b_held), _)| *b_held > b);
    if let Some(held) = held.filter(|_| later) {
        println!("  {held}");
    }
}
