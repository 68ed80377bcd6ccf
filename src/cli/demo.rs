//! `rigscope demo`: the newcomer's first command. Simulates the built-in
//! 2-DOF thesis rig on a swept sine, records it to MCAP under `recordings/`, and
//! ends with a summary of what the sweep showed.

use super::recordings::{McapArgs, conclude, mcap_sink, meta, run_pipeline};
use super::simulate;
use super::{builtin_rig, load_rig};
use anyhow::{Context, Result};
use clap::Args;
use rigscope::excitation::ExcitationSpec;
use rigscope::model::frf::{self, InputPattern};
use rigscope::model::{Hold, Model};
use rigscope::pipeline::{Finishing, SinkPolicy, SinkSpec, Source};
use rigscope::recording::{ChannelGroup, Event, RecordingError, SampleBlock, SampleSink};
use rigscope::rig::Pacing;
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::{Arc, Mutex};

#[derive(Args, Debug)]
#[command(after_help = "\
Examples:
  rigscope demo
  rigscope demo --duration-s 60 --excitation road:class=C,speed_kmh=20,seed=7
  rigscope demo --rig rigs/quarter-car-double-speed.toml --excitation chirp:from_hz=1,to_hz=20,amplitude_m=0.01")]
pub struct DemoArgs {
    /// Rig file or built-in rig name (default: the built-in 2-DOF Halbach
    /// rig of thesis Table 3.1).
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
    /// Where the recording goes.
    #[arg(long, default_value = "recordings", value_name = "DIR")]
    pub out_dir: PathBuf,
}

pub fn run(args: &DemoArgs) -> Result<()> {
    let rig = match &args.rig {
        Some(path) => load_rig(path, &args.set)?,
        None if args.set.is_empty() => builtin_rig("thesis-2dof-halbach")?,
        None => load_rig(std::path::Path::new("thesis-2dof-halbach"), &args.set)?,
    };
    let model = Model::from_rig(&rig)?;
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
    let path = args.out_dir.join(format!("demo-{}.mcap", timestamp()));
    println!("rigscope demo: {} ({})", rig.name, rig.description);
    println!(
        "excitation {spec}, {} s at {} Hz",
        args.duration_s, args.rate_hz
    );
    let ss = model.ss.clone();
    let source = simulate::sim_source(&rig, model.ss.clone(), run, Pacing::Max, 0);
    let groups = source.groups();
    let (summary_sink, summary) = PowerSummary::sink(&groups, args.rate_hz);
    let mut extra = BTreeMap::new();
    extra.insert("excitation".into(), spec.to_string());
    let mcap = McapArgs {
        chunk_ms: 100,
        force: false,
    };
    let file = mcap_sink(&path, &mcap, &groups, &meta(&rig, extra))?;
    let report = run_pipeline(vec![Box::new(source)], vec![file, summary_sink], None)?;
    conclude(&report)?;
    let s = summary.lock().unwrap_or_else(|e| e.into_inner());
    print_summary(&Model { ss, ..model }, &spec, args, &s);
    println!(
        "recording: {} (see `rigscope info {}`)",
        path.display(),
        path.display()
    );
    println!("live view in Rerun: coming with the viewer work (see README)");
    Ok(())
}

/// Harvested power seen in the recorded stream.
#[derive(Debug, Default)]
pub struct PowerSummary {
    /// Index of `power_total_w` (or `power_w`) and `power_w` in the group.
    total: usize,
    first: usize,
    dt_s: f64,
    last: Option<f64>,
    pub energy_j: f64,
    pub peak_power_w: f64,
    pub peak_time_s: f64,
}

impl PowerSummary {
    fn sink(groups: &[ChannelGroup], rate_hz: f64) -> (SinkSpec, Arc<Mutex<PowerSummary>>) {
        let names: Vec<&str> = groups[0].channels.iter().map(|c| c.name.as_str()).collect();
        let first = names.iter().position(|n| *n == "power_w").unwrap_or(0);
        let total = names
            .iter()
            .position(|n| *n == "power_total_w")
            .unwrap_or(first);
        let shared = Arc::new(Mutex::new(PowerSummary {
            total,
            first,
            dt_s: 1.0 / rate_hz,
            ..Default::default()
        }));
        let sink = Finishing {
            sink: Tap(shared.clone()),
            finish: Box::new(|_| Ok("summary".into())),
        };
        (
            SinkSpec {
                name: "summary".into(),
                policy: SinkPolicy::Lossless,
                sink: Box::new(sink),
            },
            shared,
        )
    }
}

struct Tap(Arc<Mutex<PowerSummary>>);

impl SampleSink for Tap {
    fn write_block(&mut self, block: &SampleBlock) -> Result<(), RecordingError> {
        let mut s = self.0.lock().unwrap_or_else(|e| e.into_inner());
        let channels = block.values.len().checked_div(block.rows()).unwrap_or(0);
        for (k, row) in block.values.chunks_exact(channels.max(1)).enumerate() {
            let p = row[s.total];
            if let Some(prev) = s.last {
                s.energy_j += 0.5 * (prev + p) * s.dt_s;
            }
            s.last = Some(p);
            if row[s.first] > s.peak_power_w {
                s.peak_power_w = row[s.first];
                s.peak_time_s = block.t_source_ns[k] as f64 / 1e9;
            }
        }
        Ok(())
    }
    fn write_event(&mut self, _event: &Event) -> Result<(), RecordingError> {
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
    println!(
        "harvested energy: {:.4e} J over {} s (mean {:.4e} W)",
        w.energy_j,
        args.duration_s,
        w.energy_j / args.duration_s
    );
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
