//! `rigscope demo`: the newcomer's first command. Simulates the built-in
//! 2-DOF thesis rig on a swept sine, records it to MCAP under `recordings/`, and
//! ends with a summary of what the sweep showed.

use super::live::{LivePlan, new_plan};
use super::recordings::{
    McapArgs, ViewRequest, ViewerDecimateArgs, conclude, mcap_sink_with_fit, meta,
};
use super::simulate;
use super::{builtin_rig, load_rig};
use anyhow::{Context, Result};
use clap::Args;
use rigscope::excitation::ExcitationSpec;
use rigscope::identify::{DEFAULT_KEYS, display_name};
use rigscope::model::frf::{self, InputPattern};
use rigscope::model::{Hold, Model};
use rigscope::pipeline::{Sink, SinkSpec, Source};
use rigscope::recording::{ChannelGroup, Event, SampleBlock};
use rigscope::rig::{Pacing, Rig};
use rigscope::session::Session;
use std::collections::BTreeMap;
use std::convert::Infallible;
use std::path::PathBuf;
use std::sync::{Arc, Mutex};

#[derive(Args, Debug)]
#[command(after_help = "\
Examples:
  rigscope demo
  rigscope demo --viewer save=demo.rrd --max-speed
  rigscope demo --no-identify
  rigscope demo --identify-window-s 10 \\
      --excitation random:from_hz=1,to_hz=40,rms_m=0.001
  rigscope demo --duration-s 60 --excitation road:class=C,speed_kmh=20,seed=7
  rigscope demo --rig rigs/quarter-car-double-speed.toml \\
      --excitation chirp:from_hz=1,to_hz=20,amplitude_m=0.01")]
pub struct DemoArgs {
    /// Rig file or built-in rig name (default: the built-in 2-DOF Halbach
    /// rig of thesis Table 3.1 with shaker instrumentation: table
    /// displacement, load voltage, both accelerations, with sensor noise).
    #[arg(long, value_name = "FILE")]
    pub rig: Option<PathBuf>,
    /// Override one rig key; repeatable.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// The base excitation SPEC (see `rigscope simulate --help`).
    #[arg(
        long,
        value_name = "SPEC",
        default_value = "chirp:from_hz=1,to_hz=30,amplitude_m=0.002"
    )]
    pub excitation: String,
    #[arg(long, default_value_t = 30.0, value_name = "T")]
    pub duration_s: f64,
    #[arg(long, default_value_t = 1000.0, value_name = "FS")]
    pub rate_hz: f64,
    /// Live view: spawn (default; saves an .rrd when no viewer is
    /// installed) | connect | connect=URL | save=FILE.rrd | none.
    #[arg(long, value_name = "TARGET", default_value = "spawn")]
    pub viewer: String,
    #[command(flatten)]
    pub decimate: ViewerDecimateArgs,
    /// Overwrite an existing --viewer save=FILE.rrd.
    #[arg(long)]
    pub force: bool,
    /// Simulate as fast as possible instead of at real time.
    #[arg(long)]
    pub max_speed: bool,
    /// Where the recording goes.
    #[arg(long, default_value = "recordings", value_name = "DIR")]
    pub out_dir: PathBuf,
    /// Do not identify the rig live. (By default the demo fits the rig's
    /// parameters while it runs, starting from deliberately wrong values:
    /// bl_tm x2, c1 x0.5, c2 x3, k1 x1/3, k2 x1.5.)
    #[arg(long)]
    pub no_identify: bool,
    /// Rig keys fitted live (default bl_tm, c1_ns_per_m, c2_ns_per_m,
    /// k1_n_per_m, k2_n_per_m; other keys start 1.5 times off).
    #[arg(long, value_name = "KEYS", value_delimiter = ',')]
    pub fit: Vec<String>,
    /// Sliding window of the live fit, seconds of data (default: the
    /// whole run, so every frequency the sweep passed counts).
    #[arg(long, value_name = "T")]
    pub identify_window_s: Option<f64>,
    /// Refit every this many seconds of data.
    #[arg(long, value_name = "T", default_value_t = 2.0)]
    pub identify_every_s: f64,
    #[command(flatten)]
    pub publish: super::live::PublishArgs,
}

/// How wrong the demo's live fit starts, per default key.
const WRONG_START: [f64; 5] = [2.0, 0.5, 3.0, 1.0 / 3.0, 1.5];

/// The demo's live fit: the rig with the fitted keys deliberately off.
fn live_plan(rig: &Rig, args: &DemoArgs) -> Result<Option<LivePlan>> {
    if args.no_identify {
        return Ok(None);
    }
    let window = args.identify_window_s.unwrap_or(args.duration_s);
    let plan = new_plan(
        rig,
        &args.fit,
        window,
        args.identify_every_s,
        args.publish.limits()?,
    )?;
    let mut start = rig.clone();
    for key in &plan.options.fit.keys {
        let factor = DEFAULT_KEYS
            .iter()
            .position(|k| k == key)
            .map_or(1.5, |i| WRONG_START[i]);
        let truth = rig.value(key).unwrap_or(1.0);
        start = start.with_value(key, truth * factor)?;
    }
    // The view draws the truth beside each estimate.
    let truth = plan
        .options
        .fit
        .keys
        .iter()
        .filter_map(|k| Some((display_name(k), rig.value(k)?)))
        .collect();
    Ok(Some(LivePlan {
        start,
        truth: Some(truth),
        ..plan
    }))
}

pub fn run(args: &DemoArgs) -> Result<()> {
    let rig = match &args.rig {
        Some(path) => load_rig(path, &args.set)?,
        None if args.set.is_empty() => builtin_rig("thesis-2dof-shaker")?,
        None => load_rig(std::path::Path::new("thesis-2dof-shaker"), &args.set)?,
    };
    let load_ohm = rig
        .model_for("the demo (it simulates the rig)")?
        .harvester
        .load_resistance_ohm;
    let model = Model::from_rig_finite(&rig)?;
    let spec: ExcitationSpec = args.excitation.parse()?;
    let run = simulate::plan(
        &model.ss,
        spec.clone(),
        args.duration_s,
        args.rate_hz,
        Hold::First,
        None,
        20.0,
    )?;
    std::fs::create_dir_all(&args.out_dir)
        .with_context(|| format!("cannot create {}", args.out_dir.display()))?;
    let path = unused_name(&args.out_dir, &format!("demo-{}", timestamp()), "mcap");
    println!("rigscope demo: {} ({})", rig.name, rig.description);
    println!(
        "excitation {spec}, {} s at {} Hz",
        args.duration_s, args.rate_hz
    );
    let ss = model.ss.clone();
    let pacing = if args.max_speed {
        Pacing::Max
    } else {
        Pacing::Realtime
    };
    let mut source = simulate::sim_source(&rig, model.ss.clone(), run, pacing, 0);
    if pacing == Pacing::Realtime {
        source.block_rows = ((args.rate_hz / 100.0).round() as usize).max(1);
        println!(
            "running at real time for {} s (Ctrl-C stops it early; --max-speed skips the wait)",
            args.duration_s
        );
    }
    let groups = source.groups();
    let (summary_sink, summary) = PowerSummary::sink(&groups, args.rate_hz, load_ohm);
    let mut extra = BTreeMap::new();
    extra.insert("excitation".into(), spec.to_string());
    let mcap = McapArgs {
        chunk_ms: 100,
        force: false,
    };
    let live = live_plan(&rig, args)?;
    if let Some(l) = &live {
        let from: Vec<String> = l
            .options
            .fit
            .keys
            .iter()
            .map(|k| {
                format!(
                    "{} {} (truth {})",
                    display_name(k),
                    super::frf::sig(l.start.value(k).unwrap_or(f64::NAN)),
                    super::frf::sig(rig.value(k).unwrap_or(f64::NAN))
                )
            })
            .collect();
        println!(
            "identifying live every {} s over {} s windows, starting from deliberately wrong values: {}",
            l.options.every_s,
            l.options.window_s,
            from.join(", ")
        );
    }
    let fit = live.as_ref().map(|l| l.shared.clone());
    let file = mcap_sink_with_fit(&path, &mcap, &groups, &meta(&rig, extra), fit)?;
    let mut sinks = vec![file, summary_sink];
    let rrd = path.with_extension("rrd");
    // The view's model overlay shows what the fit believes: the wrong
    // start first, then each estimate.
    let view_rig = live.as_ref().map_or(&rig, |l| &l.start);
    let request = ViewRequest::new(&args.viewer, "rigscope demo", args.force)
        .decimate(args.decimate.viewer_decimate)?;
    let view =
        rigscope::session::view_sinks(&request, &groups, view_rig, rrd.clone(), live.as_ref())?;
    let viewing = !view.is_empty();
    sinks.extend(view);
    // A live status line on stderr (a terminal only): time, rows, drops
    // and the newest fit.
    let mut session = Session::new(vec![Box::new(source)])
        .sinks(sinks)
        .status(true);
    if let Some(l) = &live {
        session = session.status_note(l.status_note());
    }
    let report = session.run()?.report;
    conclude(&report)?;
    let s = summary.lock().unwrap_or_else(|e| e.into_inner());
    print_summary(&Model { ss, ..model }, &spec, args, &s);
    if let Some(l) = &live {
        super::live::print_summary(l, Some(&rig));
    }
    println!(
        "recording: {} (see `rigscope info {}`)",
        path.display(),
        path.display()
    );
    if viewing && rrd.exists() {
        println!(
            "live view saved: {} (open it with `rerun {}`; `pip install rerun-sdk==0.36.3` gives the viewer)",
            rrd.display(),
            rrd.display()
        );
    } else if !viewing {
        println!("no live view (--viewer none)");
    }
    Ok(())
}

/// Harvested power seen in the recorded stream.
#[derive(Debug, Default)]
pub struct PowerSummary {
    /// Index of `power_total_w` (or `power_w`) and `power_w` in the group.
    total: usize,
    first: usize,
    /// When the recorded channel is a voltage: power = v^2 / this.
    voltage_load: Option<f64>,
    dt_s: f64,
    last: Option<f64>,
    pub energy_j: f64,
    pub peak_power_w: f64,
    pub peak_time_s: f64,
    /// Source times of the first and last row seen: the span the energy
    /// covers, shorter than `--duration-s` when Ctrl-C stopped the run.
    pub first_t_ns: Option<i64>,
    pub last_t_ns: i64,
}

impl PowerSummary {
    /// Seconds from the first row seen to the last (0 with under two rows).
    pub fn span_s(&self) -> f64 {
        self.first_t_ns
            .map_or(0.0, |t0| (self.last_t_ns - t0) as f64 / 1e9)
    }

    /// The energy line, over the span actually run: a run stopped early
    /// says so instead of claiming the `asked_s` it did not reach.
    pub fn energy_line(&self, asked_s: f64) -> String {
        let span = self.span_s();
        let mean = if span > 0.0 {
            format!("mean {:.4e} W", self.energy_j / span)
        } else {
            "no mean: under two samples".into()
        };
        // Short by more than two samples: stopped early.
        let early = if span + 2.0 * self.dt_s < asked_s {
            format!("; stopped early, {asked_s} s were asked")
        } else {
            String::new()
        };
        format!(
            "harvested energy: {:.4e} J over the {span:.2} s run ({mean}{early})",
            self.energy_j
        )
    }
}

impl PowerSummary {
    /// Power from the `power_w` (and `power_total_w`) channels, or from
    /// the first voltage channel across `load_ohm` when none is recorded.
    fn sink(
        groups: &[ChannelGroup],
        rate_hz: f64,
        load_ohm: f64,
    ) -> (SinkSpec, Arc<Mutex<PowerSummary>>) {
        let chans = &groups[0].channels;
        let by_name = |n: &str| chans.iter().position(|c| c.name == n);
        let (first, voltage_load) = match by_name("power_w") {
            Some(i) => (i, None),
            None => (
                chans
                    .iter()
                    .position(|c| c.quantity == "voltage")
                    .unwrap_or(0),
                Some(load_ohm),
            ),
        };
        let total = by_name("power_total_w").unwrap_or(first);
        let shared = Arc::new(Mutex::new(PowerSummary {
            total,
            first,
            voltage_load,
            dt_s: 1.0 / rate_hz,
            ..Default::default()
        }));
        // The demo prints the summary itself: the tap's is empty.
        (SinkSpec::lossless("summary", Tap(shared.clone())), shared)
    }
}

struct Tap(Arc<Mutex<PowerSummary>>);

impl Sink for Tap {
    type Error = Infallible;

    fn write_block(&mut self, block: &SampleBlock) -> Result<(), Infallible> {
        let mut s = self.0.lock().unwrap_or_else(|e| e.into_inner());
        let channels = block.values.len().checked_div(block.rows()).unwrap_or(0);
        if let (Some(first), Some(last)) = (block.t_source_ns.first(), block.t_source_ns.last()) {
            s.first_t_ns.get_or_insert(*first);
            s.last_t_ns = *last;
        }
        for (k, row) in block.values.chunks_exact(channels.max(1)).enumerate() {
            let power = |v: f64| s.voltage_load.map_or(v, |r| v * v / r);
            let (p, p_first) = (power(row[s.total]), power(row[s.first]));
            if let Some(prev) = s.last {
                s.energy_j += 0.5 * (prev + p) * s.dt_s;
            }
            s.last = Some(p);
            if p_first > s.peak_power_w {
                s.peak_power_w = p_first;
                s.peak_time_s = block.t_source_ns[k] as f64 / 1e9;
            }
        }
        Ok(())
    }
    fn write_event(&mut self, _event: &Event) -> Result<(), Infallible> {
        // Power and energy come from samples; the recording keeps the events.
        Ok(())
    }
}

fn print_summary(model: &Model, spec: &ExcitationSpec, args: &DemoArgs, w: &PowerSummary) {
    let pattern = InputPattern::Road {
        speed_m_per_s: spec.speed_kmh().unwrap_or(20.0) / 3.6,
    };
    println!("model resonances (harvested power):");
    let amplitude = match spec {
        ExcitationSpec::Sine { amplitude_m, .. } | ExcitationSpec::Chirp { amplitude_m, .. } => {
            *amplitude_m
        }
        _ => 0.002,
    };
    for r in frf::resonances(&model.ss, &pattern, 0, amplitude, 0.5, 30.0) {
        println!(
            "  {:>7.2} Hz  {:.4e} W peak at {amplitude} m",
            r.freq_hz, r.power_w
        );
    }
    if let ExcitationSpec::Chirp {
        from_hz,
        to_hz,
        sweep_s,
        ..
    } = spec
    {
        let sweep = sweep_s.unwrap_or(args.duration_s);
        let f = from_hz + (to_hz - from_hz) * (w.peak_time_s / sweep).min(1.0);
        println!(
            "sweep: highest power {:.4e} W at t = {:.2} s, where the sweep was at {f:.2} Hz",
            w.peak_power_w, w.peak_time_s
        );
    } else {
        println!(
            "highest power {:.4e} W at t = {:.2} s",
            w.peak_power_w, w.peak_time_s
        );
    }
    println!("{}", w.energy_line(args.duration_s));
}

/// `DIR/STEM.EXT`, or `DIR/STEM-2.EXT`, `-3`, ... when that exists: two
/// demos started in the same second get a file each.
pub fn unused_name(dir: &std::path::Path, stem: &str, ext: &str) -> std::path::PathBuf {
    let mut path = dir.join(format!("{stem}.{ext}"));
    let mut n = 2;
    while path.exists() || dir.join(format!(".{stem}.{ext}.partial")).exists() {
        path = dir.join(format!("{stem}-{n}.{ext}"));
        n += 1;
    }
    path
}

/// UTC `YYYYMMDDTHHMMSS` from the system clock, for file names.
pub fn timestamp() -> String {
    let iso = rigscope::recording::utc(rigscope::pipeline::sim::now_ns());
    // 2026-12-14T16:39:41.212Z -> 20261214T163941
    iso.chars()
        .filter(|c| c.is_ascii_digit() || *c == 'T')
        .take(15)
        .collect()
}
