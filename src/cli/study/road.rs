//! `rigscope study road`: flags into a `study::road::Spec`, the drives
//! over every core with a progress bar on stderr, and the power, energy
//! per km, comfort, tyre load and travel per class as a table, CSV or
//! JSON; `--from-fit` adds the fit's prediction interval.

use super::{OutputArgs, Threads, write_plot};
use crate::cli::RigArgs;
use crate::cli::frf::{Format, sig};
use anyhow::{Context, Result, bail};
use clap::Args;
use rigscope::model::Model;
use rigscope::study::montecarlo;
use rigscope::study::params::Base;
use rigscope::study::plot::{self, Figure as _};
use rigscope::study::road::{self, Class, Drive, FitInterval, Spread};
use serde_json::{Value, json};
use std::fmt::Write as _;
use std::path::PathBuf;

#[derive(Args, Debug)]
#[command(after_help = "\
Examples:
  rigscope study road --rig half-car-indirect --class A,C,E --speed-kmh 20 \\
      --duration-s 100 --seeds 10 --plot road.png
  rigscope study road --rig quarter-car-indirect --class C --speed-kmh 60 \\
      --duration-s 30 --seeds 4 --format json

Each drive is simulated block by block (memory does not grow with
--duration-s) from rest; the first --settle-s are left out. Power is
voltage^2 / load: its mean and the RMS of the power signal, per harvester
and in total, then mean, std, min and max over the seeds. Energy per km =
mean total power x 3600 / speed. Comfort: RMS of the body (top)
acceleration weighted by ISO 2631-1 W_k. Tyre load: RMS of the dynamic
tyre (base) force. Travel: RMS and largest strut displacement. Expected:
the same means over every road of the class, from the frequency response
and the road PSD. --from-fit draws rigs from the fit's covariance (as
study montecarlo --from-fit does) and gives the 95 % interval of the
expected total power. --plot draws the mean total power per class, the
seeds' smallest and largest, and the expectation.")]
pub struct RoadArgs {
    #[command(flatten)]
    pub rig: RigArgs,
    /// ISO 8608 classes, comma separated (A to H).
    #[arg(long, default_value = "A,C,E", value_name = "C,C,...")]
    pub class: String,
    #[arg(long, default_value_t = 20.0, value_name = "KMH")]
    pub speed_kmh: f64,
    /// Length of each drive, s.
    #[arg(long, default_value_t = 100.0, value_name = "T")]
    pub duration_s: f64,
    /// Drives per class (road seeds from --first-seed on).
    #[arg(long, default_value_t = 10, value_name = "N")]
    pub seeds: usize,
    #[arg(long, default_value_t = 0, value_name = "S")]
    pub first_seed: u64,
    /// The start of each drive left out of the statistics, s.
    #[arg(long, default_value_t = 5.0, value_name = "T0")]
    pub settle_s: f64,
    /// Simulation sample rate, Hz.
    #[arg(long, default_value_t = 500.0, value_name = "FS")]
    pub rate_hz: f64,
    /// Road synthesis: iso8608 (eq 2.3) or shaping (eq 5.11-5.12).
    #[arg(long, default_value = "iso8608", value_name = "MODEL")]
    pub road_model: String,
    /// Carry the uncertainty of this `identify --format json` result.
    #[arg(long, value_name = "FIT.json")]
    pub from_fit: Option<PathBuf>,
    /// Rigs drawn from the fit.
    #[arg(long, default_value_t = 400, value_name = "N")]
    pub fit_samples: usize,
    #[arg(long, default_value_t = 0, value_name = "S")]
    pub fit_seed: u64,
    // --plot draws the mean total power per class, the seeds' range and
    // the expectation (the help's closing paragraph says so).
    #[command(flatten)]
    pub out: OutputArgs,
}

pub fn run(args: &RoadArgs) -> Result<()> {
    args.out.plot_format()?;
    let rig = args.rig.load()?;
    rig.model_for("study road")?;
    let model = Model::from_rig_finite(&rig)?;
    let spec = road::Spec {
        classes: args
            .class
            .split(',')
            .map(|c| c.trim().to_uppercase())
            .collect(),
        speed_kmh: args.speed_kmh,
        duration_s: args.duration_s,
        settle_s: args.settle_s,
        seeds: args.seeds,
        first_seed: args.first_seed,
        rate_hz: args.rate_hz,
        road_model: args.road_model.clone(),
    };
    if !(args.speed_kmh > 0.0 && args.speed_kmh.is_finite()) {
        bail!("--speed-kmh must be > 0, got {}", args.speed_kmh);
    }
    let threads = args.out.threads();
    let classes = road::run(
        &model,
        &spec,
        &Threads {
            threads,
            what: "road drives",
        },
    )?;
    let fit = match &args.from_fit {
        Some(path) => {
            let text = std::fs::read_to_string(path)
                .with_context(|| format!("reading the fit {}", path.display()))?;
            let f = montecarlo::Fit::from_identify_json(&text, &rig)
                .with_context(|| format!("the fit {}", path.display()))?;
            let base = Base::new(rig.clone(), None)?;
            let what = "fit samples";
            road::fit_intervals(
                &base,
                &f,
                args.fit_samples,
                args.fit_seed,
                &spec,
                &Threads { threads, what },
            )?
        }
        None => Vec::new(),
    };
    let names = corners(&model);
    let text = match args.out.format {
        Format::Json => {
            serde_json::to_string_pretty(&to_json(&spec, &names, &classes, &fit))? + "\n"
        }
        Format::Csv => csv(&spec, &names, &classes),
        Format::Table => table(&rig.name, &spec, &names, &classes, &fit),
    };
    print!("{text}");
    if args.out.plot.is_some() {
        write_plot(&args.out, |format| {
            figure(&rig.name, &spec, &classes, format)
        })?;
    }
    Ok(())
}

/// A name per harvester: its corner, or its index.
fn corners(model: &Model) -> Vec<String> {
    model
        .ss
        .corner_names
        .iter()
        .enumerate()
        .map(|(i, c)| {
            if c.is_empty() {
                i.to_string()
            } else {
                c.to_string()
            }
        })
        .collect()
}

/// Per-harvester spreads of one quantity.
fn each(c: &Class, h: usize, f: impl Fn(&Drive) -> &Vec<f64>) -> Vec<Spread> {
    (0..h).map(|k| c.over_seeds(|d| f(d)[k])).collect()
}

fn to_json(spec: &road::Spec, names: &[String], classes: &[Class], fit: &[FitInterval]) -> Value {
    let h = names.len();
    let classes: Vec<Value> = classes
        .iter()
        .map(|c| {
            json!({
                "class": c.class,
                "total_mean_power_w": c.over_seeds(|d| d.total_mean_power_w),
                "total_rms_power_w": c.over_seeds(|d| d.total_rms_power_w),
                "mean_power_w": each(c, h, |d| &d.mean_power_w),
                "rms_power_w": each(c, h, |d| &d.rms_power_w),
                "energy_per_km_j": c.over_seeds(|d| road::energy_per_km_j(d.total_mean_power_w, spec.speed_kmh)),
                "comfort_wk_rms_m_per_s2": c.over_seeds(|d| d.comfort_wk_rms_m_per_s2),
                "body_acceleration_rms_m_per_s2": c.over_seeds(|d| d.body_acceleration_rms_m_per_s2),
                "tyre_load_rms_n": each(c, h, |d| &d.tyre_load_rms_n),
                "travel_rms_m": each(c, h, |d| &d.travel_rms_m),
                "travel_max_m": each(c, h, |d| &d.travel_max_m),
                "expected": c.expected,
                "drives": c.drives,
            })
        })
        .collect();
    json!({
        "speed_kmh": spec.speed_kmh,
        "duration_s": spec.duration_s,
        "settle_s": spec.settle_s,
        "seeds": spec.seeds,
        "first_seed": spec.first_seed,
        "rate_hz": spec.rate_hz,
        "road_model": spec.road_model,
        "harvesters": names,
        "classes": classes,
        "fit": fit,
    })
}

fn csv(spec: &road::Spec, names: &[String], classes: &[Class]) -> String {
    let mut s = String::from(
        "class,seed,total_mean_power_w,total_rms_power_w,energy_per_km_j,\
         comfort_wk_rms_m_per_s2,body_acceleration_rms_m_per_s2",
    );
    for q in [
        "mean_power_w",
        "rms_power_w",
        "tyre_load_rms_n",
        "travel_rms_m",
        "travel_max_m",
    ] {
        for n in names {
            let _ = write!(s, ",{q}_{n}");
        }
    }
    s.push('\n');
    for d in classes.iter().flat_map(|c| &c.drives) {
        let _ = write!(
            s,
            "{},{},{},{},{},{},{}",
            d.class,
            d.seed,
            d.total_mean_power_w,
            d.total_rms_power_w,
            road::energy_per_km_j(d.total_mean_power_w, spec.speed_kmh),
            d.comfort_wk_rms_m_per_s2,
            d.body_acceleration_rms_m_per_s2
        );
        for v in [
            &d.mean_power_w,
            &d.rms_power_w,
            &d.tyre_load_rms_n,
            &d.travel_rms_m,
            &d.travel_max_m,
        ] {
            for x in v {
                let _ = write!(s, ",{x}");
            }
        }
        s.push('\n');
    }
    s
}

/// `mean (std s, min-max)`.
fn spread(x: Spread, scale: f64) -> String {
    format!(
        "{} (std {}, {}-{})",
        sig(x.mean * scale),
        sig(x.std * scale),
        sig(x.min * scale),
        sig(x.max * scale)
    )
}

fn table(
    rig: &str,
    spec: &road::Spec,
    names: &[String],
    classes: &[Class],
    fit: &[FitInterval],
) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{rig}: ISO 8608 roads ({}) at {} km/h, {} s a drive from rest (first {} s left out), {} seeds from {}, {} Hz",
        spec.road_model,
        spec.speed_kmh,
        spec.duration_s,
        spec.settle_s,
        spec.seeds,
        spec.first_seed,
        spec.rate_hz
    );
    let _ = writeln!(
        s,
        "(each: mean over the seeds, their std, min-max; expected: over every road of the class)"
    );
    let h = names.len();
    for c in classes {
        let e = &c.expected;
        let _ = writeln!(s, "\nclass {}:", c.class);
        let line =
            |s: &mut String, what: &str, x: Spread, scale: f64, exp: Option<f64>, unit: &str| {
                let exp = exp.map_or(String::new(), |v| format!("; expected {}", sig(v * scale)));
                let _ = writeln!(s, "  {what:<30} {} {unit}{exp}", spread(x, scale));
            };
        line(
            &mut s,
            "total power, mean",
            c.over_seeds(|d| d.total_mean_power_w),
            1.0,
            Some(e.total_mean_power_w),
            "W",
        );
        line(
            &mut s,
            "total power, RMS",
            c.over_seeds(|d| d.total_rms_power_w),
            1.0,
            None,
            "W",
        );
        let per_km = c.over_seeds(|d| road::energy_per_km_j(d.total_mean_power_w, spec.speed_kmh));
        line(
            &mut s,
            "energy per km",
            per_km,
            1e-3,
            Some(road::energy_per_km_j(e.total_mean_power_w, spec.speed_kmh)),
            "kJ/km",
        );
        if h > 1 {
            for (k, n) in names.iter().enumerate() {
                line(
                    &mut s,
                    &format!("power {n}, mean"),
                    c.over_seeds(|d| d.mean_power_w[k]),
                    1.0,
                    Some(e.mean_power_w[k]),
                    "W",
                );
            }
        }
        let comfort = c.over_seeds(|d| d.comfort_wk_rms_m_per_s2);
        line(
            &mut s,
            "comfort (W_k RMS body acc.)",
            comfort,
            1.0,
            Some(e.comfort_wk_rms_m_per_s2),
            "m/s^2",
        );
        let acc = c.over_seeds(|d| d.body_acceleration_rms_m_per_s2);
        line(
            &mut s,
            "body acceleration RMS",
            acc,
            1.0,
            Some(e.body_acceleration_rms_m_per_s2),
            "m/s^2",
        );
        for (k, n) in names.iter().enumerate() {
            let tyre = c.over_seeds(|d| d.tyre_load_rms_n[k]);
            line(
                &mut s,
                &format!("tyre load RMS {n}"),
                tyre,
                1.0,
                Some(e.tyre_load_rms_n[k]),
                "N",
            );
            let travel = c.over_seeds(|d| d.travel_rms_m[k]);
            line(
                &mut s,
                &format!("travel RMS {n}"),
                travel,
                1e3,
                Some(e.travel_rms_m[k]),
                "mm",
            );
            line(
                &mut s,
                &format!("travel max {n}"),
                c.over_seeds(|d| d.travel_max_m[k]),
                1e3,
                None,
                "mm",
            );
        }
    }
    for f in fit {
        let _ = writeln!(
            s,
            "\nclass {} at {} km/h: {} W (95 %: {}-{}), expected total power over {} rigs drawn from the fit",
            f.class,
            spec.speed_kmh,
            sig(f.p50_w),
            sig(f.p2_5_w),
            sig(f.p97_5_w),
            f.samples
        );
    }
    s
}

fn figure(
    rig: &str,
    spec: &road::Spec,
    classes: &[Class],
    format: plot::Format,
) -> Result<Vec<u8>> {
    let x: Vec<f64> = classes
        .iter()
        .map(|c| (c.class.as_bytes()[0] - b'A') as f64)
        .collect();
    let of = |f: &dyn Fn(&Class) -> f64| classes.iter().map(f).collect::<Vec<f64>>();
    let title = format!(
        "{rig}: total power at {} km/h ({} seeds)",
        spec.speed_kmh, spec.seeds
    );
    let curves = vec![
        (
            "mean over the seeds".to_string(),
            of(&|c| c.over_seeds(|d| d.total_mean_power_w).mean),
        ),
        (
            "smallest seed".to_string(),
            of(&|c| c.over_seeds(|d| d.total_mean_power_w).min),
        ),
        (
            "largest seed".to_string(),
            of(&|c| c.over_seeds(|d| d.total_mean_power_w).max),
        ),
        (
            "expected".to_string(),
            of(&|c| c.expected.total_mean_power_w),
        ),
    ];
    let labels = plot::Labels {
        title: &title,
        x: "ISO 8608 class (A = 0, B = 1, ...)",
        y: "mean total power, W",
    };
    let figure = plot::Lines {
        labels: &labels,
        x: &x,
        curves: &curves,
        log_x: false,
        log_y: true,
    };
    Ok(figure.render(format)?)
}
