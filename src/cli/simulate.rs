//! `rigscope simulate`: the time response of a rig to an excitation,
//! written to CSV or MCAP as it is simulated (memory does not grow with
//! the run), with progress on stderr; Ctrl-C finishes the file early.

use super::RigArgs;
use super::frf::pattern;
use super::output::OutputFile;
use super::recordings::{
    McapArgs, ViewRequest, ViewerDecimateArgs, conclude, mcap_sink, meta, run_pipeline_with_status,
};
use anyhow::{Context, Result, bail};
use clap::{Args, ValueEnum};
use indicatif::{ProgressBar, ProgressStyle};
use rigscope::excitation::ExcitationSpec;
use rigscope::model::{Hold, Model, StateSpace};
use rigscope::pipeline::Source;
use rigscope::pipeline::sim::SimSource;
use rigscope::rig::{Pacing, Rig};
use rigscope::simulation::{self, Column, Run};
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

#[derive(Args, Debug)]
#[command(after_help = "\
Examples:
  rigscope simulate --rig rigs/thesis-2dof-halbach.toml \\
      --excitation sine:freq_hz=6.2,amplitude_m=0.002 \\
      --duration-s 10 --rate-hz 2000 --out sine.mcap
  rigscope simulate --rig rigs/thesis-2dof-halbach.toml \\
      --excitation sine:freq_hz=6.2,amplitude_m=0.002 \\
      --duration-s 10 --rate-hz 2000 --out sine.csv
  rigscope simulate --rig rigs/quarter-car-direct.toml \\
      --excitation road:class=C,speed_kmh=20,seed=7 \\
      --duration-s 60 --rate-hz 1000 --out road.csv
  rigscope simulate --rig rigs/half-car-indirect.toml \\
      --excitation chirp:from_hz=1,to_hz=30,amplitude_m=0.002 \\
      --duration-s 30 --rate-hz 1000 --out chirp.csv
  rigscope simulate --rig rigs/full-car-four-poster.toml --excitation \\
      random:from_hz=0.5,to_hz=20,rms_m=0.005,posters=independent \\
      --duration-s 40 --rate-hz 500 --oversample 10 --out four-poster.mcap

SPEC is one of:
  sine:freq_hz=F,amplitude_m=A
  chirp:from_hz=F0,to_hz=F1,amplitude_m=A[,sweep_s=T]
  step:height_m=H[,at_s=T]
  random:from_hz=F0,to_hz=F1,rms_m=R[,seed=S][,posters=shared|independent]
  road:class=A..H,speed_kmh=V[,seed=S][,model=iso8608|shaping][,from_hz=F0][,to_hz=F1]
      [,posters=shared|independent]

An .mcap recording holds the rig's [[channel]]s (every model output when it declares
none), the rig file, and the command line; see `rigscope info`. A CSV has time_s and then
the columns of `rigscope frf` as instantaneous values
(power_w = voltage^2 / load). Vehicles: rear wheels see the road delayed by
wheelbase / speed (the road SPEC's speed_kmh, else --speed-kmh). With posters=independent
each wheel gets its own random or road signal, seed S + wheel index (0 front left, 1 front
right, 2 rear left, 3 rear right), as a four-poster rig drives them: what the joint fit of
`rigscope identify` needs (the default, shared, is one signal for every wheel).")]
pub struct SimulateArgs {
    #[command(flatten)]
    pub rig: RigArgs,
    /// The base excitation (see SPEC below).
    #[arg(long, value_name = "SPEC")]
    pub excitation: String,
    /// Length of the run (s): more than 0, at most 1e7 (about 116 days).
    #[arg(long, value_name = "T")]
    pub duration_s: f64,
    /// Sample rate (Hz): 1 to 1000000 (1 MHz). With --oversample N, the
    /// simulated rate N x FS must be in that range too.
    #[arg(long, value_name = "FS")]
    pub rate_hz: f64,
    /// Output file: .mcap (a recording, as `record` writes) or .csv.
    #[arg(long, value_name = "FILE")]
    pub out: PathBuf,
    #[command(flatten)]
    pub mcap: McapArgs,
    /// How the input behaves between samples.
    #[arg(long, value_enum, default_value_t = HoldArg::First)]
    pub hold: HoldArg,
    /// Vehicles: speed for the front-to-rear delay when the SPEC has none.
    #[arg(long, default_value_t = 20.0, value_name = "KMH")]
    pub speed_kmh: f64,
    /// Vehicles: drive this wheel alone (front, rear, fl, fr, rl, rr).
    #[arg(long, value_name = "WHEEL")]
    pub wheel: Option<String>,
    /// Live view of an MCAP run: spawn | connect | connect=URL | save=FILE.rrd | none.
    #[arg(long, value_name = "TARGET", default_value = "none")]
    pub viewer: String,
    #[command(flatten)]
    pub decimate: ViewerDecimateArgs,
    /// Simulate N times faster and record every N-th sample (MCAP output):
    /// a recording like a real one of smooth signals.
    #[arg(long, default_value_t = 1, value_name = "N")]
    pub oversample: usize,
}

#[derive(Clone, Copy, Debug, ValueEnum, PartialEq, Eq)]
pub enum HoldArg {
    /// Input linear between samples (exact for smooth signals).
    First,
    /// Input constant between samples.
    Zero,
}

impl From<HoldArg> for Hold {
    fn from(h: HoldArg) -> Hold {
        match h {
            HoldArg::First => Hold::First,
            HoldArg::Zero => Hold::Zero,
        }
    }
}

/// Check duration and rate, and build the run.
pub fn plan(
    ss: &StateSpace,
    spec: ExcitationSpec,
    duration_s: f64,
    rate_hz: f64,
    hold: Hold,
    wheel: Option<&str>,
    speed_kmh: f64,
) -> Result<Run> {
    simulation::check_duration_s("--duration-s", duration_s)?;
    simulation::check_rate_hz("--rate-hz", rate_hz)?;
    let speed = spec.speed_kmh().unwrap_or(speed_kmh);
    let pattern = pattern(ss, wheel, speed)?;
    Ok(Run {
        excitation: spec,
        duration_s,
        rate_hz,
        hold,
        pattern,
    })
}

/// Returns whether data was lost (never, offline).
pub fn run(args: &SimulateArgs) -> Result<bool> {
    let rig = args.rig.load()?;
    rig.model_for("simulate")?;
    let model = Model::from_rig_finite(&rig)?;
    let spec: ExcitationSpec = args.excitation.parse()?;
    let run = plan(
        &model.ss,
        spec,
        args.duration_s,
        args.rate_hz,
        args.hold.into(),
        args.wheel.as_deref(),
        args.speed_kmh,
    )?;
    match args.out.extension().and_then(|e| e.to_str()) {
        Some("csv") => {
            let summary = write_csv(&model.ss, &run, &args.out, args.mcap.force)?;
            let stopped = if summary.stopped {
                format!(
                    "stopped by Ctrl-C at t = {} s of {} s: ",
                    summary.samples.saturating_sub(1) as f64 / run.rate_hz,
                    run.duration_s
                )
            } else {
                String::new()
            };
            eprintln!(
                "{stopped}wrote {} samples x {} columns to {} ({:.3} J harvested)",
                summary.samples,
                summary.columns,
                args.out.display(),
                summary.energy_j
            );
            Ok(false)
        }
        Some("mcap") => {
            let os = args.oversample.max(1);
            simulation::check_rate_hz("--rate-hz x --oversample", args.rate_hz * os as f64)?;
            let fine = plan(
                &model.ss,
                run.excitation.clone(),
                args.duration_s,
                args.rate_hz * os as f64,
                args.hold.into(),
                args.wheel.as_deref(),
                args.speed_kmh,
            )?;
            let mut source = sim_source(&rig, model.ss, fine, Pacing::Max, 0);
            source.oversample = os;
            source.block_rows = (args.rate_hz / 20.0).round().max(1.0) as usize * os;
            let mut extra = BTreeMap::new();
            extra.insert("excitation".into(), args.excitation.clone());
            extra.insert("oversample".into(), os.to_string());
            let sink = mcap_sink(&args.out, &args.mcap, &source.groups(), &meta(&rig, extra))?;
            let groups = source.groups();
            let mut sinks = vec![sink];
            let title = format!("rigscope simulate {}", args.out.display());
            let request = ViewRequest::new(&args.viewer, title, args.mcap.force)
                .decimate(args.decimate.viewer_decimate)?;
            let rrd = args.out.with_extension("rrd");
            sinks.extend(rigscope::session::view_sinks(
                &request, &groups, &rig, rrd, None,
            )?);
            // The status line shows progress; Ctrl-C finishes the file.
            let report = run_pipeline_with_status(vec![Box::new(source)], sinks, None, true)?;
            conclude(&report)
        }
        _ => bail!(
            "--out {}: the extension must be .mcap or .csv",
            args.out.display()
        ),
    }
}

/// The simulated rig as a pipeline source, with the rig's channels (or
/// every model output when it declares none).
pub fn sim_source(rig: &Rig, ss: StateSpace, run: Run, pacing: Pacing, start_ns: i64) -> SimSource {
    SimSource::for_rig(rig, ss, run, pacing, start_ns)
}

/// What a finished (or stopped) run wrote.
pub struct Written {
    pub samples: usize,
    pub columns: usize,
    /// Harvested energy, integral of the total power (trapezoids), J.
    pub energy_j: f64,
    /// True when Ctrl-C stopped the run before its end: the file holds
    /// the first `samples` rows, every one complete.
    pub stopped: bool,
}

/// Write the run to CSV as it is simulated (a block of 8192 rows at a
/// time, so memory does not grow with the run), with a progress bar. The
/// first Ctrl-C stops at the end of the current block and finishes the
/// file with the rows so far; the message says so.
pub fn write_csv(ss: &StateSpace, run: &Run, path: &Path, force: bool) -> Result<Written> {
    let cols = simulation::columns(ss);
    let mut file = OutputFile::create(path, force)?;
    file.write_all(header(&cols).as_bytes())?;
    let total = run.samples();
    let bar = progress(total as u64, "simulating");
    let stop = ctrl_c_flag();
    let mut acc = Accumulator::new(ss, run.rate_hz);
    let mut values = Vec::new();
    let mut text = String::new();
    let mut stepper = run.stepper(ss);
    let mut samples = 0;
    while let Some((first, y)) = stepper.next_block(8192) {
        text.clear();
        for k in 0..y.ncols() {
            let t = (first + k) as f64 / run.rate_hz;
            simulation::column_values(ss, &cols, y.column(k).as_slice(), &mut values);
            acc.add(&values);
            let _ = write!(text, "{t}");
            for v in &values {
                let _ = write!(text, ",{v}");
            }
            text.push('\n');
        }
        file.write_all(text.as_bytes())?;
        samples += y.ncols();
        bar.inc(y.ncols() as u64);
        if stop.load(Ordering::Relaxed) {
            break;
        }
    }
    bar.finish_and_clear();
    file.finish()
        .with_context(|| format!("finishing {}", path.display()))?;
    Ok(Written {
        samples,
        columns: cols.len() + 1,
        energy_j: acc.energy_j,
        stopped: samples < total,
    })
}

/// A flag set by the first Ctrl-C (a thread waits for the signal), so a
/// loop outside any runtime can stop cleanly.
fn ctrl_c_flag() -> Arc<AtomicBool> {
    let flag = Arc::new(AtomicBool::new(false));
    let set = flag.clone();
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build();
    if let Ok(runtime) = runtime {
        std::thread::spawn(move || {
            if runtime.block_on(tokio::signal::ctrl_c()).is_ok() {
                eprintln!("\nstopping: finishing the file with the rows so far");
                set.store(true, Ordering::Relaxed);
            }
        });
    }
    flag
}

fn header(cols: &[Column]) -> String {
    let mut s = String::from("time_s");
    for c in cols {
        s.push(',');
        s.push_str(&c.name);
    }
    s.push('\n');
    s
}

/// Running harvested energy over the written samples (trapezoids).
struct Accumulator {
    total_col: usize,
    dt: f64,
    last: Option<f64>,
    energy_j: f64,
}

impl Accumulator {
    fn new(ss: &StateSpace, rate_hz: f64) -> Accumulator {
        let cols = simulation::columns(ss);
        let total = cols
            .iter()
            .position(|c| c.name == "power_total_w")
            .unwrap_or(1);
        Accumulator {
            total_col: total,
            dt: 1.0 / rate_hz,
            last: None,
            energy_j: 0.0,
        }
    }

    fn add(&mut self, values: &[f64]) {
        let p = values[self.total_col];
        if let Some(prev) = self.last {
            self.energy_j += 0.5 * (prev + p) * self.dt;
        }
        self.last = Some(p);
    }
}

/// A progress bar on stderr (hidden when stderr is not a terminal).
pub fn progress(total: u64, what: &str) -> ProgressBar {
    let bar = ProgressBar::new(total);
    bar.set_style(
        ProgressStyle::with_template("{msg} [{bar:40}] {percent}% {pos}/{len} samples, eta {eta}")
            .expect("valid template")
            .progress_chars("=> "),
    );
    bar.set_message(what.to_string());
    bar
}
