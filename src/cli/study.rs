//! `rigscope study`: design studies of a rig (sweep and optimize here;
//! montecarlo, taguchi and road in `study/`). Thin: flags into
//! `rigscope::study` specs, a runner over every core with a progress bar
//! on stderr, the result as a table, CSV or JSON, and the figure written
//! where `--plot` says.

use super::RigArgs;
use super::frf::{Format, SineBandArgs, WheelArgs, sig};
use super::output::OutputFile;
use anyhow::{Context, Result, bail};
use clap::{Args, Subcommand};
use rigscope::model::Model;
use rigscope::study::metrics::{self, NAMES};
use rigscope::study::params::{self, Base};
use rigscope::study::plot::{self, Figure as _};
use rigscope::study::{At, Band, Param, Point, PowerOf, Runner, optimize, sweep};
use std::fmt::Write as _;
use std::path::PathBuf;

mod montecarlo;
mod road;
mod taguchi;

#[derive(Args, Debug)]
pub struct StudyArgs {
    #[command(subcommand)]
    pub command: StudyCommand,
}

#[derive(Subcommand, Debug)]
pub enum StudyCommand {
    /// The metrics over a grid of one or two parameters (a contour map for two).
    Sweep(SweepArgs),
    /// Maximise a metric within bounds, under equality/inequality constraints.
    Optimize(OptimizeArgs),
    /// Percentile bands and sensitivity ranking when parameters vary.
    Montecarlo(montecarlo::MonteCarloArgs),
    /// A Taguchi orthogonal-array study: level averages and effects.
    Taguchi(taguchi::TaguchiArgs),
    /// Power, energy per km, comfort, tyre load and travel on ISO 8608 roads.
    Road(road::RoadArgs),
}

/// Whose power the power metrics are of.
#[derive(Clone, Copy, Debug, clap::ValueEnum, PartialEq, Eq)]
pub enum PowerArg {
    /// The first harvester's (the front one of a vehicle), as frf prints.
    First,
    /// The peak of every harvester's power added up in time (the
    /// thesis's total power output, section 5.2).
    Total,
}

/// The rig, the band and the output, shared by every study.
#[derive(Args, Debug, Clone)]
pub struct CommonArgs {
    #[command(flatten)]
    pub rig: RigArgs,
    #[command(flatten)]
    pub band: SineBandArgs,
    /// Frequencies of each power curve (log spaced), before the peak is refined.
    #[arg(long, default_value_t = 300, value_name = "N")]
    pub freq_points: usize,
    /// Take the point metrics at this frequency instead of at a peak.
    #[arg(long, value_name = "F", conflicts_with = "resonance")]
    pub freq_hz: Option<f64>,
    /// Take them at the K-th power peak from the low end (1 = first mode);
    /// default: the highest peak.
    #[arg(long, value_name = "K")]
    pub resonance: Option<usize>,
    #[command(flatten)]
    pub input: WheelArgs,
    /// The rig's coil wire length l0, m (Table 3.1: 110.2): needed by the
    /// derived parameters field_t and coil_length_m (B0 = Bl / l0).
    #[arg(long, value_name = "L0")]
    pub coil_length_m: Option<f64>,
    /// Keep the load resistance equal to the coil's at every point (R =
    /// R_e, the matched load the thesis keeps from Fig 4.42 on).
    #[arg(long)]
    pub match_load: bool,
    /// Apply a parameter at every point, e.g. `--scale windings=10`;
    /// repeatable.
    #[arg(long, value_name = "PARAM=V")]
    pub scale: Vec<String>,
    /// Whose power the power metrics are of (default: first; total for
    /// taguchi, as the thesis's Tables 5.3-5.6).
    #[arg(long, value_enum, value_name = "WHOSE")]
    pub power: Option<PowerArg>,
    #[command(flatten)]
    pub out: OutputArgs,
}

/// What a study writes, its figure, and the threads it runs on: every
/// study takes these.
#[derive(Args, Debug, Clone)]
pub struct OutputArgs {
    #[arg(long, value_enum, default_value_t = Format::Table)]
    pub format: Format,
    /// Draw the study's figure into this file: FILE.svg or FILE.png (the
    /// format by the file name's ending).
    #[arg(long, value_name = "FILE")]
    pub plot: Option<PathBuf>,
    /// Worker threads (default: every core).
    #[arg(long, value_name = "N")]
    pub threads: Option<usize>,
    /// Overwrite the --plot file if it exists.
    #[arg(long)]
    pub force: bool,
}

impl OutputArgs {
    /// The worker threads: `--threads`, or every core.
    fn threads(&self) -> usize {
        let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
        self.threads.unwrap_or(cores).max(1)
    }

    /// The figure's format from `--plot`, checked before the study runs.
    /// An existing file is refused here too, unless `--force`.
    fn plot_format(&self) -> Result<Option<plot::Format>> {
        if let Some(path) = self.plot.as_ref().filter(|p| p.exists() && !self.force) {
            bail!(
                "--plot {} already exists; pass --force to overwrite it",
                path.display()
            );
        }
        self.plot.as_deref().map(plot_format).transpose()
    }
}

#[derive(Args, Debug)]
#[command(after_help = concat!("\
Examples:
  rigscope study sweep --rig thesis-2dof-halbach --amplitude-m 0.002 \\
      --coil-length-m 110.2 --param field_t --from 0.0254 --to 1.2954 \\
      --points 51 --resonance 1 --plot b.svg
  rigscope study sweep --rig thesis-2dof-halbach --amplitude-m 0.002 \\
      --param windings --from 1 --to 10 --points 10 --plot windings.png
  rigscope study sweep --rig thesis-2dof-halbach --amplitude-m 0.002 \\
      --coil-length-m 110.2 --param field_t --from 0.1 --to 1.3 --points 100 \\
      --param2 coil_length_m --from2 50 --to2 400 --points2 100

JSON: {\"params\":[...],\"values\":[[...] one row per point],\"metrics\":{\"peak_power_w\":[...],...},
\"best\":{...},\"laws\":[...]}; with two parameters the points run over the first slowest.

", "Parameters: any numeric rig key (as --set takes it), or a derived one the thesis sweeps:
  windings       N: the same wire wound N times as long in the same field: Bl x N (eq 3.14),
                 R_e x N, L_e x N^2 (inductance goes with the square of the turns)
  field_t        B at the rig's coil length l0 (--coil-length-m): Bl = B l0, R_e and L_e kept
  coil_length_m  l at the rig's B: Bl = B l, R_e x l/l0, L_e x (l/l0)^2 (more turns of the wire)"))]
pub struct SweepArgs {
    #[command(flatten)]
    pub common: CommonArgs,
    /// The swept parameter (a rig key, windings, field_t or coil_length_m).
    #[arg(long, value_name = "KEY")]
    pub param: String,
    #[arg(long, value_name = "A", allow_negative_numbers = true)]
    pub from: f64,
    #[arg(long, value_name = "B", allow_negative_numbers = true)]
    pub to: f64,
    #[arg(long, default_value_t = 21, value_name = "N")]
    pub points: usize,
    /// Log spacing of the first parameter.
    #[arg(long)]
    pub log: bool,
    /// A second parameter: a contour map.
    #[arg(long, value_name = "KEY", requires_all = ["from2", "to2"])]
    pub param2: Option<String>,
    #[arg(long, value_name = "A", allow_negative_numbers = true)]
    pub from2: Option<f64>,
    #[arg(long, value_name = "B", allow_negative_numbers = true)]
    pub to2: Option<f64>,
    #[arg(long, default_value_t = 21, value_name = "N")]
    pub points2: usize,
    /// Log spacing of the second parameter.
    #[arg(long)]
    pub log2: bool,
    /// The metric `best` maximises (and the figure shows).
    #[arg(long, default_value = "peak_power_w", value_name = "METRIC")]
    pub metric: String,
    /// Draw where METRIC equals V on the contour map, e.g. the damping
    /// constraint `--line c_e_ns_per_m=6250` (Fig 3.17).
    #[arg(long, value_name = "METRIC=V", requires = "param2")]
    pub line: Option<String>,
}

#[derive(Args, Debug)]
#[command(after_help = "\
Examples:
  # the matched load (Fig 3.11, 4.42)
  rigscope study optimize --rig thesis-2dof-halbach --amplitude-m 0.002 \\
      --resonance 1 --param harvester.load_resistance_ohm --from 1 --to 100
  # the most power at the damping a car needs (Fig 3.17-3.18):
  # B free, l solved for C_e
  rigscope study optimize --rig thesis-2dof-halbach --amplitude-m 0.002 \\
      --coil-length-m 110.2 --resonance 1 \\
      --param field_t --from 0.1 --to 1.5 \\
      --param coil_length_m --from 10 --to 2000 \\
      --constraint c_e_ns_per_m=6250

Each --param takes the next --from/--to pair. An equality constraint is solved for the last
--param; inequalities (METRIC>=V, METRIC<=V) reject points. Sensitivity: the elasticity
d ln(metric)/d ln(param) at the optimum, and the metric with each free parameter 10 % off.")]
pub struct OptimizeArgs {
    #[command(flatten)]
    pub common: CommonArgs,
    /// A parameter to move (repeatable; each with a --from and --to).
    #[arg(long, value_name = "KEY", required = true)]
    pub param: Vec<String>,
    #[arg(
        long,
        value_name = "LO",
        allow_negative_numbers = true,
        required = true
    )]
    pub from: Vec<f64>,
    #[arg(
        long,
        value_name = "HI",
        allow_negative_numbers = true,
        required = true
    )]
    pub to: Vec<f64>,
    /// `METRIC=V`, `METRIC>=V` or `METRIC<=V`; repeatable.
    #[arg(long, value_name = "C")]
    pub constraint: Vec<String>,
    /// The metric to maximise.
    #[arg(long, default_value = "peak_power_w", value_name = "METRIC")]
    pub metric: String,
    /// Grid points per free parameter before the local search.
    #[arg(long, default_value_t = 21, value_name = "N")]
    pub grid: usize,
}

pub fn run(args: &StudyArgs) -> Result<()> {
    match &args.command {
        StudyCommand::Sweep(a) => run_sweep(a),
        StudyCommand::Optimize(a) => run_optimize(a),
        StudyCommand::Montecarlo(a) => montecarlo::run(a),
        StudyCommand::Taguchi(a) => taguchi::run(a),
        StudyCommand::Road(a) => road::run(a),
    }
}

/// Every core, in contiguous chunks; a progress bar on stderr.
struct Threads {
    threads: usize,
    what: &'static str,
}

impl Runner for Threads {
    fn run<T, F>(&self, n: usize, f: F) -> Vec<T>
    where
        T: Send,
        F: Fn(usize) -> T + Sync,
    {
        let bar = super::simulate::progress(n as u64, self.what);
        let chunk = n.div_ceil(self.threads.max(1)).max(1);
        let out = std::thread::scope(|s| {
            let handles: Vec<_> = (0..n)
                .step_by(chunk)
                .map(|start| {
                    let (f, bar) = (&f, &bar);
                    s.spawn(move || {
                        (start..(start + chunk).min(n))
                            .map(|i| {
                                let r = f(i);
                                bar.inc(1);
                                r
                            })
                            .collect::<Vec<T>>()
                    })
                })
                .collect();
            handles
                .into_iter()
                .flat_map(|h| h.join().expect("a study worker panicked"))
                .collect()
        });
        bar.finish_and_clear();
        out
    }
}

fn runner(common: &CommonArgs, what: &'static str) -> Threads {
    Threads {
        threads: common.out.threads(),
        what,
    }
}

/// The base rig, the band and the fixed `--scale` values.
fn setup(common: &CommonArgs) -> Result<(Base, Band, Point)> {
    common.out.plot_format()?;
    let rig = common.rig.load()?;
    rig.model_for("a study")?;
    let model = Model::from_rig(&rig)?;
    let pattern = common.input.pattern(&model.ss)?;
    let at = match (common.freq_hz, common.resonance) {
        (Some(f), _) => At::Freq(f),
        (None, Some(k)) => At::Resonance(k),
        (None, None) => At::Highest,
    };
    let band = Band {
        from_hz: common.band.from_hz,
        to_hz: common.band.to_hz,
        points: common.freq_points,
        amplitude_m: common.band.amplitude_m,
        at,
        pattern,
        power: match common.power {
            Some(PowerArg::Total) => PowerOf::Total,
            Some(PowerArg::First) | None => PowerOf::First,
        },
    };
    band.check()?;
    let mut base = Base::new(rig, common.coil_length_m)?;
    base.match_load = common.match_load;
    let mut fixed = Vec::new();
    for s in &common.scale {
        let (k, v) = name_value("--scale", "PARAM", s)?;
        fixed.push((Param::parse(k, &base.rig)?, v));
    }
    Ok((base, band, fixed))
}

/// The laws of the derived parameters a study uses, for the output.
fn laws(params: &[&Param]) -> Vec<&'static str> {
    let mut out = Vec::new();
    if params.iter().any(|p| **p == Param::Windings) {
        out.push(params::WINDINGS_LAW);
    }
    if params
        .iter()
        .any(|p| matches!(p, Param::FieldT | Param::CoilLengthM))
    {
        out.push(params::FIELD_LAW);
    }
    out
}

/// The figure format a `--plot` file name asks for by its ending; any
/// other ending is refused before the study runs, naming what is drawn.
pub(super) fn plot_format(path: &std::path::Path) -> Result<plot::Format> {
    let ext = path.extension().and_then(|e| e.to_str());
    match ext.and_then(plot::Format::from_extension) {
        Some(format) => Ok(format),
        None => bail!(
            "--plot {}: figures are drawn as {} (by the file name's ending); {} is not one of them",
            path.display(),
            plot::Format::ACCEPTED,
            ext.map_or("a name without an ending".to_string(), |e| format!(".{e}"))
        ),
    }
}

/// Write the figure `draw` makes in the format `--plot` asks for.
fn write_plot(out: &OutputArgs, draw: impl FnOnce(plot::Format) -> Result<Vec<u8>>) -> Result<()> {
    let Some(path) = out.plot.as_deref() else {
        return Ok(());
    };
    let bytes = draw(plot_format(path)?)?;
    let mut file = OutputFile::create(path, out.force)?;
    file.write_all(&bytes)?;
    file.finish()?;
    eprintln!("figure written to {}", path.display());
    Ok(())
}

fn run_sweep(args: &SweepArgs) -> Result<()> {
    let c = &args.common;
    let (base, band, fixed) = setup(c)?;
    let metric = metrics::check_name(&args.metric)?;
    let mut axes = vec![sweep::Axis {
        param: Param::parse(&args.param, &base.rig)?,
        from: args.from,
        to: args.to,
        points: args.points,
        log: args.log,
    }];
    if let (Some(p2), Some(from), Some(to)) = (&args.param2, args.from2, args.to2) {
        axes.push(sweep::Axis {
            param: Param::parse(p2, &base.rig)?,
            from,
            to,
            points: args.points2,
            log: args.log2,
        });
    }
    let spec = sweep::Spec {
        axes,
        fixed,
        band,
        best_by: metric,
    };
    let result = sweep::run(&base, &spec, &runner(c, "sweep"))?;
    let used: Vec<&Param> = spec
        .axes
        .iter()
        .map(|a| &a.param)
        .chain(spec.fixed.iter().map(|(p, _)| p))
        .collect();
    let laws = laws(&used);
    let text = match c.out.format {
        Format::Json => serde_json::to_string_pretty(&result.to_json(&laws))? + "\n",
        Format::Csv => sweep_csv(&result),
        Format::Table => sweep_table(&base.rig.name, &result, &laws, &spec),
    };
    print!("{text}");
    if c.out.plot.is_some() {
        let line = args.line.as_deref().map(level_line).transpose()?;
        write_plot(&c.out, |format| sweep_plot(&result, metric, line, format))?;
    }
    Ok(())
}

/// `NAME=number` of `flag`, both trimmed.
fn name_value<'a>(flag: &str, what: &str, s: &'a str) -> Result<(&'a str, f64)> {
    let (k, v) = s
        .split_once('=')
        .with_context(|| format!("{flag} {s}: expected {what}=VALUE"))?;
    let v: f64 = v
        .trim()
        .parse()
        .with_context(|| format!("{flag} {s}: {v} is not a number"))?;
    Ok((k.trim(), v))
}

/// `--line METRIC=V`, checked.
fn level_line(s: &str) -> Result<(&'static str, f64)> {
    let (m, v) = name_value("--line", "METRIC", s)?;
    Ok((metrics::check_name(m)?, v))
}

fn sweep_csv(s: &sweep::Sweep) -> String {
    let mut out = s.params.join(",");
    for n in NAMES {
        let _ = write!(out, ",{n}");
    }
    out.push('\n');
    for (row, m) in s.values.iter().zip(&s.metrics) {
        let cells: Vec<String> = row
            .iter()
            .chain(m.values().iter())
            .map(|v| v.to_string())
            .collect();
        let _ = writeln!(out, "{}", cells.join(","));
    }
    out
}

fn sweep_table(name: &str, s: &sweep::Sweep, laws: &[&str], spec: &sweep::Spec) -> String {
    let mut out = String::new();
    let b = &spec.band;
    let _ = writeln!(
        out,
        "{name}: sweep of {} ({} points), {:.4} m base sine, {}-{} Hz, at {}",
        s.params.join(" x "),
        s.values.len(),
        b.amplitude_m,
        b.from_hz,
        b.to_hz,
        describe_at(b.at)
    );
    if !spec.fixed.is_empty() {
        let _ = writeln!(out, "fixed: {}", params::describe(&spec.fixed));
    }
    for law in laws {
        let _ = writeln!(out, "law: {law}");
    }
    let short = [
        "power_w",
        "freq_hz",
        "ratio_w_m2",
        "bw_hz",
        "c_e_ns_m",
        "rel_disp_m",
        "top_acc",
    ];
    let _ = writeln!(out);
    for p in &s.params {
        let _ = write!(out, "{:>14} ", short_param(p));
    }
    for h in short {
        let _ = write!(out, "{h:>11} ");
    }
    let _ = writeln!(out);
    let stride = (s.values.len() / 60).max(1);
    for (i, (row, m)) in s.values.iter().zip(&s.metrics).enumerate() {
        if i % stride != 0 && i != s.best {
            continue;
        }
        for v in row {
            let _ = write!(out, "{:>14} ", sig(*v));
        }
        for v in m.values() {
            let _ = write!(out, "{:>11} ", sig(v));
        }
        let _ = writeln!(out, "{}", if i == s.best { " <- best" } else { "" });
    }
    if stride > 1 {
        let _ = writeln!(
            out,
            "(every {stride}th point shown; --format csv or json for all)"
        );
    }
    let best = &s.metrics[s.best];
    let _ = writeln!(
        out,
        "\nbest {}: {} W at {} Hz with {}",
        s.best_by,
        sig(best.peak_power_w),
        sig(best.peak_freq_hz),
        s.params
            .iter()
            .zip(&s.values[s.best])
            .map(|(p, v)| format!("{p}={}", sig(*v)))
            .collect::<Vec<_>>()
            .join(", ")
    );
    out
}

fn short_param(p: &str) -> &str {
    p.rsplit('.').next().unwrap_or(p)
}

fn describe_at(at: At) -> String {
    match at {
        At::Highest => "the highest power peak".into(),
        At::Resonance(k) => format!("power peak {k}"),
        At::Freq(f) => format!("{f} Hz"),
    }
}

fn sweep_plot(
    s: &sweep::Sweep,
    metric: &str,
    line: Option<(&str, f64)>,
    format: plot::Format,
) -> Result<Vec<u8>> {
    let z = s.column(metric);
    let title = format!("{metric} over {}", s.params.join(" and "));
    let bytes = match s.axes.as_slice() {
        [x] => plot::Lines {
            labels: &plot::Labels {
                title: &title,
                x: &s.params[0],
                y: metric,
            },
            x,
            curves: &[(metric.to_string(), z)],
            log_x: false,
            log_y: false,
        }
        .render(format)?,
        [x, y] => {
            let grid: Vec<Vec<f64>> = z.chunks(y.len()).map(<[f64]>::to_vec).collect();
            let best = (s.values[s.best][0], s.values[s.best][1]);
            let level = line.map(|(m, v)| (format!("{m} = {v}"), s.level_line(m, v)));
            if let Some((name, pts)) = &level
                && pts.is_empty()
            {
                eprintln!("(--line {name}: the grid does not cross it; no line drawn)");
            }
            let curve = level
                .as_ref()
                .filter(|(_, pts)| !pts.is_empty())
                .map(|(n, pts)| (n.as_str(), pts.as_slice()));
            plot::Map {
                labels: &plot::Labels {
                    title: &title,
                    x: &s.params[0],
                    y: &s.params[1],
                },
                x,
                y,
                z: &grid,
                best,
                curve,
            }
            .render(format)?
        }
        _ => bail!("a sweep has one or two parameters"),
    };
    Ok(bytes)
}

fn run_optimize(args: &OptimizeArgs) -> Result<()> {
    let c = &args.common;
    let (base, band, fixed) = setup(c)?;
    if args.param.len() != args.from.len() || args.param.len() != args.to.len() {
        bail!(
            "each --param needs one --from and one --to: got {} params, {} --from, {} --to",
            args.param.len(),
            args.from.len(),
            args.to.len()
        );
    }
    let bounds = args
        .param
        .iter()
        .zip(args.from.iter().zip(&args.to))
        .map(|(p, (&lo, &hi))| {
            Ok(optimize::Bound {
                param: Param::parse(p, &base.rig)?,
                lo,
                hi,
            })
        })
        .collect::<Result<Vec<_>>>()?;
    let constraints = args
        .constraint
        .iter()
        .map(|s| s.parse::<optimize::Constraint>())
        .collect::<Result<Vec<_>, _>>()?;
    let spec = optimize::Spec {
        bounds,
        constraints,
        fixed,
        band,
        metric: metrics::check_name(&args.metric)?,
        grid: args.grid,
    };
    let opt = optimize::run(&base, &spec, &runner(c, "optimize"))?;
    let used: Vec<&Param> = spec.bounds.iter().map(|b| &b.param).collect();
    let laws = laws(&used);
    let json = serde_json::json!({
        "metric": opt.metric,
        "optimum": opt.point.iter().map(|(k, v)| (k.clone(), serde_json::Value::from(*v))).collect::<serde_json::Map<_, _>>(),
        "metrics": opt.metrics,
        "constraints": spec.constraints.iter().map(ToString::to_string).collect::<Vec<_>>(),
        "sensitivity": opt.sensitivity,
        "on_bound": opt.on_bound,
        "evaluations": opt.evaluations,
        "laws": laws,
    });
    let text = match c.out.format {
        Format::Json => serde_json::to_string_pretty(&json)? + "\n",
        Format::Csv => {
            let mut s = String::from(
                "param,value,elasticity,ratio_minus_10_percent,ratio_plus_10_percent\n",
            );
            for (k, v) in &opt.point {
                let sens = opt.sensitivity.iter().find(|x| &x.param == k);
                let cell = |f: fn(&optimize::Sensitivity) -> f64| {
                    sens.map_or(String::new(), |x| f(x).to_string())
                };
                let _ = writeln!(
                    s,
                    "{k},{v},{},{},{}",
                    cell(|x| x.elasticity),
                    cell(|x| x.ratio_minus_10_percent),
                    cell(|x| x.ratio_plus_10_percent)
                );
            }
            s
        }
        Format::Table => optimize_table(&base.rig.name, &opt, &spec, &laws),
    };
    print!("{text}");
    if c.out.plot.is_some() {
        eprintln!("(optimize draws no figure: sweep the same parameters with --plot)");
    }
    Ok(())
}

fn optimize_table(
    name: &str,
    opt: &optimize::Optimum,
    spec: &optimize::Spec,
    laws: &[&str],
) -> String {
    let mut s = String::new();
    let cons: Vec<String> = spec.constraints.iter().map(ToString::to_string).collect();
    let _ = writeln!(
        s,
        "{name}: maximise {} at {}{}",
        opt.metric,
        describe_at(spec.band.at),
        if cons.is_empty() {
            String::new()
        } else {
            format!(" subject to {}", cons.join(", "))
        }
    );
    for law in laws {
        let _ = writeln!(s, "law: {law}");
    }
    let _ = writeln!(s, "\noptimum ({} evaluations):", opt.evaluations);
    for (k, v) in &opt.point {
        let flag = if opt.on_bound.contains(k) {
            "  (on its bound)"
        } else {
            ""
        };
        let _ = writeln!(s, "  {k:<36} {}{flag}", sig(*v));
    }
    let _ = writeln!(s, "\nmetrics there:");
    for (n, v) in NAMES.iter().zip(opt.metrics.values()) {
        let _ = writeln!(s, "  {n:<36} {}", sig(v));
    }
    if !opt.sensitivity.is_empty() {
        let _ = writeln!(
            s,
            "\nsensitivity ({} with the parameter moved, constraints kept):",
            opt.metric
        );
        let _ = writeln!(
            s,
            "  {:<36} {:>10} {:>10} {:>10}",
            "param", "elasticity", "-10 %", "+10 %"
        );
        for x in &opt.sensitivity {
            let _ = writeln!(
                s,
                "  {:<36} {:>10} {:>10} {:>10}",
                x.param,
                sig(x.elasticity),
                sig(x.ratio_minus_10_percent),
                sig(x.ratio_plus_10_percent)
            );
        }
    }
    s
}
