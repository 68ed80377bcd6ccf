//! `rigscope study taguchi`: flags into a `study::taguchi::Spec`, the
//! study over every core, and the array, the runs, the level averages and
//! effects laid out as the thesis's Tables 5.2-5.6; `--plot` draws the
//! main-effects chart.

use super::{CommonArgs, describe_at, runner, setup, write_plot};
use crate::cli::frf::{Format, sig};
use anyhow::Result;
use clap::Args;
use rigscope::study::PowerOf;
use rigscope::study::metrics::{self, NAMES};
use rigscope::study::plot::{self, Figure as _};
use rigscope::study::taguchi::{self, Design, Factor, Taguchi};
use std::fmt::Write as _;

#[derive(Args, Debug)]
#[command(after_help = "\
Examples:
  rigscope study taguchi --rig half-car-indirect --amplitude-m 0.01 \\
      --design L4 --factor ke=harvester.bl_tm=10,20 \\
      --factor c2=model.front.c2_ns_per_m,model.rear.c2_ns_per_m=1500,2000 \\
      --factor drive.gear_ratio=10,30 --plot effects.svg
  rigscope study taguchi --rig thesis-2dof-halbach --amplitude-m 0.002 \\
      --design L9 --factor harvester.bl_tm=2,2.8,3.6 \\
      --factor model.k2_n_per_m=1500,1810,2100 \\
      --factor harvester.load_resistance_ohm=5,10,20

A factor is [NAME=]KEY[,KEY...]=LEVEL1,LEVEL2[,LEVEL3]: every KEY takes the
level's value (front and rear together, say); NAME defaults to the first
KEY. Factors fill the array's columns from the first (L4: 3 columns, L8: 7,
L9: 4, three levels). Each run's metrics are taken as the other studies
take them; --power defaults to total (every harvester, as Tables 5.3-5.6).
Effect = Average (last level) - Average (first level), as Table 5.4; delta
= the largest level average minus the smallest, which ranks the factors.
The confirmation run takes each factor at its level with the highest
average of the first --metric.")]
pub struct TaguchiArgs {
    #[command(flatten)]
    pub common: CommonArgs,
    /// The orthogonal array: L4, L8 or L9.
    #[arg(long, default_value = "L8", value_name = "L")]
    pub design: String,
    /// `[NAME=]KEY[,KEY...]=LO,HI` (three levels for L9); repeatable.
    #[arg(long, value_name = "FACTOR", required = true)]
    pub factor: Vec<String>,
    /// A target metric (repeatable); the first picks the best run and the
    /// best levels. Default: power_ratio_w_per_m2 and bandwidth_hz, the
    /// thesis's two targets.
    #[arg(long, value_name = "METRIC")]
    pub metric: Vec<String>,
}

pub fn run(args: &TaguchiArgs) -> Result<()> {
    let c = &args.common;
    let (base, mut band, fixed) = setup(c)?;
    if c.power.is_none() {
        band.power = PowerOf::Total;
    }
    let targets = if args.metric.is_empty() {
        vec!["power_ratio_w_per_m2", "bandwidth_hz"]
    } else {
        args.metric
            .iter()
            .map(|m| metrics::check_name(m))
            .collect::<Result<Vec<_>, _>>()?
    };
    let factors = args
        .factor
        .iter()
        .map(|f| Factor::parse(f, &base))
        .collect::<Result<Vec<_>, _>>()?;
    let spec = taguchi::Spec {
        design: Design::parse(&args.design)?,
        factors,
        fixed,
        band,
        targets,
    };
    let t = taguchi::run(&base, &spec, &runner(c, "taguchi"))?;
    let text = match c.out.format {
        Format::Json => serde_json::to_string_pretty(&t.to_json())? + "\n",
        Format::Csv => csv(&t),
        Format::Table => table(&base.rig.name, &t, &spec),
    };
    print!("{text}");
    if c.out.plot.is_some() {
        let names: Vec<String> = t.factors.iter().map(|f| f.name.clone()).collect();
        let title = format!(
            "{}: main effects, Taguchi {}",
            base.rig.name,
            t.design.name()
        );
        let figure = plot::MainEffects {
            title: &title,
            factors: &names,
            effects: &t.effects,
        };
        write_plot(&c.out, |format| Ok(figure.render(format)?))?;
    }
    Ok(())
}

fn csv(t: &Taguchi) -> String {
    let mut out = String::from("run");
    for f in &t.factors {
        let _ = write!(out, ",{}", f.name);
    }
    for n in NAMES {
        let _ = write!(out, ",{n}");
    }
    out.push('\n');
    let mut row = |label: &str, levels: &[u8], m: &metrics::Metrics| {
        let _ = write!(out, "{label}");
        for (f, &l) in t.factors.iter().zip(levels) {
            let _ = write!(out, ",{}", f.levels[l as usize - 1]);
        }
        for v in m.values() {
            let _ = write!(out, ",{v}");
        }
        out.push('\n');
    };
    for (i, (levels, m)) in t.array.iter().zip(&t.metrics).enumerate() {
        row(&(i + 1).to_string(), levels, m);
    }
    row(
        "confirmation",
        &t.confirmation.levels,
        &t.confirmation.metrics,
    );
    out
}

fn table(name: &str, t: &Taguchi, spec: &taguchi::Spec) -> String {
    let mut s = String::new();
    let whose = match spec.band.power {
        PowerOf::Total => "every harvester's power",
        PowerOf::First => "the first harvester's power",
    };
    let b = &spec.band;
    let _ = writeln!(
        s,
        "{name}: Taguchi {} with {} factors, {:.4} m base sine, {}-{} Hz, at {}, {whose}",
        t.design.name(),
        t.factors.len(),
        b.amplitude_m,
        b.from_hz,
        b.to_hz,
        describe_at(b.at)
    );
    let w = t
        .factors
        .iter()
        .map(|f| f.name.len())
        .max()
        .unwrap_or(4)
        .max(6);
    let _ = writeln!(s, "\nfactors (as Table 5.1):");
    for f in &t.factors {
        let keys: Vec<&str> = f.params.iter().map(|p| p.name()).collect();
        let levels: Vec<String> = f.levels.iter().map(|v| sig(*v)).collect();
        let _ = writeln!(
            s,
            "  {:<w$}  levels {}  sets {}",
            f.name,
            levels.join(", "),
            keys.join(", ")
        );
    }
    runs_table(&mut s, t, spec);
    for e in &t.effects {
        let _ = writeln!(s, "\n{} by factor (as Tables 5.4-5.6):", e.metric);
        let levels = t.design.levels();
        let _ = write!(s, "  {:<w$}", "factor");
        for l in 1..=levels {
            let _ = write!(s, " {:>12}", format!("Average ({l})"));
        }
        let _ = writeln!(s, " {:>12} {:>5}", "Effect", "rank");
        for (j, f) in t.factors.iter().enumerate() {
            let _ = write!(s, "  {:<w$}", f.name);
            for v in &e.averages[j] {
                let _ = write!(s, " {:>12}", sig(*v));
            }
            let rank = e.ranking.iter().position(|&r| r == j).map_or(0, |r| r + 1);
            let _ = writeln!(s, " {:>12} {rank:>5}", sig(e.effects[j]));
        }
    }
    let best = &t.metrics[t.best];
    let first = spec.targets[0];
    let _ = writeln!(
        s,
        "\nbest run: {} ({first} {})",
        t.best + 1,
        sig(best.get(first).unwrap_or(f64::NAN))
    );
    let c = &t.confirmation;
    let at: Vec<String> = t
        .factors
        .iter()
        .zip(&c.levels)
        .map(|(f, &l)| format!("{}={}", f.name, sig(f.levels[l as usize - 1])))
        .collect();
    let same = c.same_as_run.map_or("not a run of the array".into(), |i| {
        format!("run {} of the array", i + 1)
    });
    let _ = writeln!(
        s,
        "confirmation run at the best levels ({same}): {}",
        at.join(", ")
    );
    for n in &spec.targets {
        let _ = writeln!(s, "  {n:<28} {}", sig(c.metrics.get(n).unwrap_or(f64::NAN)));
    }
    s
}

/// The runs: the array as values (Table 5.2) and each run's targets
/// (Table 5.3).
fn runs_table(s: &mut String, t: &Taguchi, spec: &taguchi::Spec) {
    let _ = write!(s, "\n{:>4}", "run");
    for f in &t.factors {
        let _ = write!(s, " {:>11}", short(&f.name));
    }
    for n in &spec.targets {
        let _ = write!(s, " {:>14}", short(n));
    }
    let _ = writeln!(s);
    for (i, (levels, m)) in t.array.iter().zip(&t.metrics).enumerate() {
        let _ = write!(s, "{:>4}", i + 1);
        for (f, &l) in t.factors.iter().zip(levels) {
            let _ = write!(s, " {:>11}", sig(f.levels[l as usize - 1]));
        }
        for n in &spec.targets {
            let _ = write!(s, " {:>14}", sig(m.get(n).unwrap_or(f64::NAN)));
        }
        let _ = writeln!(s, "{}", if i == t.best { "  <- best" } else { "" });
    }
}

/// The last part of a dotted key, at most 11 characters.
fn short(name: &str) -> String {
    let tail = name.rsplit('.').next().unwrap_or(name);
    tail.chars().take(11).collect()
}
