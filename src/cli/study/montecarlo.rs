//! `rigscope study montecarlo`: flags into a `study::montecarlo::Spec`,
//! the samples over every core, and the percentile bands, distributions
//! and sensitivity ranking as a table, CSV or JSON; `--plot` draws the
//! bands.

use super::{CommonArgs, describe_at, runner, setup, write_plot};
use crate::cli::frf::{Format, sig};
use anyhow::{Context, Result};
use clap::Args;
use rigscope::study::montecarlo;
use rigscope::study::plot::{self, Figure as _};
use std::fmt::Write as _;
use std::path::PathBuf;

#[derive(Args, Debug)]
#[command(after_help = "\
Examples:
  rigscope study montecarlo --rig quarter-car-direct --amplitude-m 0.035 \\
      --vary model.m1_kg=20% --samples 8000 --seed 1
  rigscope study montecarlo --rig quarter-car-direct --amplitude-m 0.035 \\
      --vary model.k1_n_per_m=20% --vary harvester.bl_tm=uniform:5..8 \\
      --plot mc.svg
  rigscope identify recordings/shaker-table-3-1.mcap \\
      --rig rigs/thesis-2dof-halbach.toml --format json > fit.json
  rigscope study montecarlo --rig rigs/thesis-2dof-halbach.toml \\
      --from-fit fit.json --amplitude-m 0.002

Normal variation is redrawn while a value would not be positive. --from-fit samples every fitted
parameter together, log-normally with the fit's standard errors and correlation (the JSON of
rigscope identify --format json). Sensitivity: Spearman rank correlation of each varied parameter
with the peak frequency, peak power and bandwidth, ranked by |peak power|.")]
pub struct MonteCarloArgs {
    #[command(flatten)]
    pub common: CommonArgs,
    /// `KEY=20%` (normal, relative standard deviation) or `KEY=uniform:LO..HI`; repeatable.
    #[arg(long, value_name = "KEY=LAW", required_unless_present = "from_fit")]
    pub vary: Vec<String>,
    /// Sample from the covariance of this `identify --format json` result.
    #[arg(long, value_name = "FIT.json", conflicts_with = "vary")]
    pub from_fit: Option<PathBuf>,
    #[arg(long, default_value_t = 8000, value_name = "N")]
    pub samples: usize,
    #[arg(long, default_value_t = 0, value_name = "S")]
    pub seed: u64,
}

pub fn run(args: &MonteCarloArgs) -> Result<()> {
    let c = &args.common;
    let (base, band, fixed) = setup(c)?;
    let source = match &args.from_fit {
        Some(path) => {
            let text = std::fs::read_to_string(path)
                .with_context(|| format!("reading the fit {}", path.display()))?;
            montecarlo::Source::Fit(
                montecarlo::Fit::from_identify_json(&text, &base.rig)
                    .with_context(|| format!("the fit {}", path.display()))?,
            )
        }
        None => montecarlo::Source::Vary(
            args.vary
                .iter()
                .map(|v| montecarlo::Vary::parse(v, &base))
                .collect::<Result<Vec<_>, _>>()?,
        ),
    };
    let spec = montecarlo::Spec {
        source,
        samples: args.samples,
        seed: args.seed,
        fixed,
        band,
    };
    let mc = montecarlo::run(&base, &spec, &runner(c, "montecarlo"))?;
    let text = match c.out.format {
        Format::Json => serde_json::to_string_pretty(&mc.to_json())? + "\n",
        Format::Csv => {
            let mut s =
                String::from("freq_hz,p5_w_per_m2,p50_w_per_m2,p95_w_per_m2,nominal_w_per_m2\n");
            for k in 0..mc.freqs.len() {
                let _ = writeln!(
                    s,
                    "{},{},{},{},{}",
                    mc.freqs[k], mc.p5[k], mc.p50[k], mc.p95[k], mc.nominal[k]
                );
            }
            s
        }
        Format::Table => montecarlo_table(&base.rig.name, &mc, &spec),
    };
    print!("{text}");
    if c.out.plot.is_some() {
        let title = format!(
            "{}: power ratio, {} samples varying {}",
            base.rig.name,
            mc.samples,
            mc.params.join(", ")
        );
        let labels = plot::Labels {
            title: &title,
            x: "freq_hz",
            y: "power_ratio_w_per_m2",
        };
        let figure = plot::Bands {
            labels: &labels,
            freqs: &mc.freqs,
            p5: &mc.p5,
            p50: &mc.p50,
            p95: &mc.p95,
            nominal: Some(&mc.nominal),
        };
        write_plot(&c.out, |format| Ok(figure.render(format)?))?;
    }
    Ok(())
}

fn montecarlo_table(name: &str, mc: &montecarlo::MonteCarlo, spec: &montecarlo::Spec) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{name}: Monte Carlo, {} samples (seed {}), varying {}; metrics at {}",
        mc.samples,
        spec.seed,
        mc.params.join(", "),
        describe_at(spec.band.at)
    );
    let _ = writeln!(
        s,
        "\n  {:<28} {:>11} {:>11} {:>11} {:>11} {:>11}",
        "metric", "5 %", "median", "95 %", "mean", "std"
    );
    for (n, x) in &mc.summaries {
        let _ = writeln!(
            s,
            "  {n:<28} {:>11} {:>11} {:>11} {:>11} {:>11}",
            sig(x.p5),
            sig(x.p50),
            sig(x.p95),
            sig(x.mean),
            sig(x.std)
        );
    }
    let _ = writeln!(
        s,
        "\nsensitivity (Spearman rank correlation), by |peak power|:"
    );
    let _ = writeln!(
        s,
        "  {:<36} {:>12} {:>12} {:>12}",
        "param", "peak_power", "peak_freq", "bandwidth"
    );
    for r in &mc.ranking {
        let _ = writeln!(
            s,
            "  {:<36} {:>12.3} {:>12.3} {:>12.3}",
            r.param, r.peak_power_w, r.peak_freq_hz, r.bandwidth_hz
        );
    }
    let _ = writeln!(s, "\npower ratio (W/m^2) against frequency:");
    let _ = writeln!(
        s,
        "  {:>8} {:>11} {:>11} {:>11} {:>11}",
        "freq_hz", "5 %", "median", "95 %", "nominal"
    );
    let stride = (mc.freqs.len() / 30).max(1);
    for k in (0..mc.freqs.len()).step_by(stride) {
        let _ = writeln!(
            s,
            "  {:>8.3} {:>11} {:>11} {:>11} {:>11}",
            mc.freqs[k],
            sig(mc.p5[k]),
            sig(mc.p50[k]),
            sig(mc.p95[k]),
            sig(mc.nominal[k])
        );
    }
    s
}
