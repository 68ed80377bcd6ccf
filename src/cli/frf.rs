//! `rigscope frf`: the response to a sine base displacement, as a table,
//! CSV or JSON.

use super::RigArgs;
use anyhow::{Result, bail};
use clap::{Args, ValueEnum};
use rigscope::model::frf::{self, Resonance};
use rigscope::model::{InputPattern, Model, ModelError, StateSpace};
use rigscope::simulation::{self, Column, ColumnKind};
use std::fmt::Write as _;

#[derive(Args, Debug)]
#[command(after_help = "\
Examples:
  rigscope frf --rig rigs/thesis-2dof-halbach.toml --amplitude-m 0.002
  rigscope frf --rig rigs/quarter-car-double-speed.toml --amplitude-m 0.035 \\
      --format csv > ds.csv
  rigscope frf --rig rigs/thesis-2dof-halbach.toml --amplitude-m 0.002 \\
      --set harvester.bl_tm=86.8 --format json
  rigscope frf --rig rigs/full-car-indirect.toml --amplitude-m 0.01 --wheel fr

Columns (CSV, and the JSON arrays): freq_hz, voltage_v, power_w (peak voltage across the
load of the first harvester, and peak voltage squared over the load resistance), then
power_total_w where a rig has several harvesters, then every other output (current_a,
force_n, relative_displacement_m, relative_velocity_m_per_s, top_/bottom_displacement_m,
top_/bottom_acceleration_m_per_s2, base_displacement_m, base_acceleration_m_per_s2,
base_force_n), one set per harvester suffixed by its corner (front, rear, fl, fr, rl, rr).
Every value is a peak amplitude for the given base amplitude.")]
pub struct FrfArgs {
    #[command(flatten)]
    pub rig: RigArgs,
    #[command(flatten)]
    pub band: SineBandArgs,
    /// Frequencies in the sweep (CSV and JSON; log spaced).
    #[arg(long, default_value_t = 300, value_name = "N")]
    pub points: usize,
    #[arg(long, value_enum, default_value_t = Format::Table)]
    pub format: Format,
    #[command(flatten)]
    pub input: WheelArgs,
}

/// The base sine and the band it is taken over: `frf` and every study
/// but `road` take these.
#[derive(Args, Debug, Clone)]
pub struct SineBandArgs {
    /// Peak base (road or shaker) displacement, m.
    #[arg(long, value_name = "A")]
    pub amplitude_m: f64,
    /// Lowest frequency of the band, Hz.
    #[arg(long, default_value_t = 0.5, value_name = "F0")]
    pub from_hz: f64,
    /// Highest frequency of the band, Hz.
    #[arg(long, default_value_t = 30.0, value_name = "F1")]
    pub to_hz: f64,
}

/// Which wheels a vehicle's road reaches, and when: `frf` and the
/// frequency-domain studies take these.
#[derive(Args, Debug, Clone)]
pub struct WheelArgs {
    /// Vehicles: speed for the front-to-rear road delay.
    #[arg(long, default_value_t = 20.0, value_name = "KMH")]
    pub speed_kmh: f64,
    /// Vehicles: excite this wheel alone (front, rear, fl, fr, rl, rr)
    /// instead of all wheels on one road.
    #[arg(long, value_name = "WHEEL")]
    pub wheel: Option<String>,
}

impl WheelArgs {
    /// The input pattern these flags ask for on `ss`.
    pub fn pattern(&self, ss: &StateSpace) -> Result<InputPattern> {
        pattern(ss, self.wheel.as_deref(), self.speed_kmh)
    }
}

#[derive(Clone, Copy, Debug, ValueEnum, PartialEq, Eq)]
pub enum Format {
    Table,
    Csv,
    Json,
}

/// The input pattern from `--wheel` and `--speed-kmh`.
pub fn pattern(ss: &StateSpace, wheel: Option<&str>, speed_kmh: f64) -> Result<InputPattern> {
    if !(speed_kmh > 0.0 && speed_kmh.is_finite()) {
        bail!("--speed-kmh must be > 0, got {speed_kmh}");
    }
    match wheel {
        None => Ok(InputPattern::Road {
            speed_m_per_s: speed_kmh / 3.6,
        }),
        Some(w) => match ss.input_names.iter().position(|n| *n == w) {
            Some(k) => Ok(InputPattern::Single(k)),
            None => bail!(
                "--wheel {w}: this rig's wheels are {}",
                ss.input_names.join(", ")
            ),
        },
    }
}

pub fn run(args: &FrfArgs) -> Result<()> {
    check_band(args)?;
    let rig = args.rig.load()?;
    rig.model_for("frf")?;
    let model = Model::from_rig_finite(&rig)?;
    let ss = &model.ss;
    let pattern = args.input.pattern(ss)?;
    check_finite(&rig, args)?;
    let res = frf::resonances(
        ss,
        &pattern,
        0,
        args.band.amplitude_m,
        args.band.from_hz,
        args.band.to_hz,
    );
    let cols = simulation::columns(ss);
    let text = match args.format {
        Format::Table => table(&rig.name, &model, &pattern, args, &res, &cols),
        Format::Csv | Format::Json => {
            let freqs = frf::log_grid(args.band.from_hz, args.band.to_hz, args.points);
            let rows: Vec<Vec<f64>> = freqs
                .iter()
                .map(|&f| row(ss, &pattern, &cols, f, args.band.amplitude_m))
                .collect();
            if args.format == Format::Csv {
                csv(&cols, &freqs, &rows)
            } else {
                json(&cols, &freqs, &rows, &res)?
            }
        }
    };
    print!("{text}");
    Ok(())
}

/// Refuse a response with an infinite or NaN value at any frequency the
/// output shows, naming the column, the frequency and the rig value
/// behind it: a table of NaN is not an answer.
fn check_finite(rig: &rigscope::rig::Rig, args: &FrfArgs) -> Result<()> {
    let mut grid = frf::log_grid(args.band.from_hz, args.band.to_hz, args.points);
    grid.extend(table_freqs(args));
    let Some(what) = first_non_finite(rig, args, &grid) else {
        return Ok(());
    };
    let blame = rigscope::model::blame(rig, |r| first_non_finite(r, args, &grid).is_none());
    Err(ModelError::NonFinite {
        what: format!("the response ({what})"),
        blame,
    }
    .into())
}

/// The first column and frequency of `grid` where the response of `rig`
/// is infinite or NaN.
fn first_non_finite(rig: &rigscope::rig::Rig, args: &FrfArgs, grid: &[f64]) -> Option<String> {
    let Ok(model) = Model::from_rig_finite(rig) else {
        return Some("the model".to_string());
    };
    let ss = &model.ss;
    let pattern = args.input.pattern(ss).ok()?;
    let cols = simulation::columns(ss);
    grid.iter().find_map(|&f| {
        let r = row(ss, &pattern, &cols, f, args.band.amplitude_m);
        let i = r.iter().position(|v| !v.is_finite())?;
        Some(format!("{} at {f} Hz", cols[i].name))
    })
}

/// The frequencies of the table's coarse sweep (about 1 Hz apart, at most
/// 41 rows).
fn table_freqs(args: &FrfArgs) -> Vec<f64> {
    let steps = ((args.band.to_hz - args.band.from_hz) / 1.0)
        .round()
        .clamp(1.0, 40.0) as usize;
    (0..=steps)
        .map(|k| {
            args.band.from_hz + (args.band.to_hz - args.band.from_hz) * k as f64 / steps as f64
        })
        .map(|f| if f == 0.0 { 1e-3 } else { f })
        .collect()
}

fn check_band(args: &FrfArgs) -> Result<()> {
    if !(args.band.amplitude_m > 0.0 && args.band.amplitude_m.is_finite()) {
        bail!("--amplitude-m must be > 0, got {}", args.band.amplitude_m);
    }
    if !(args.band.from_hz >= 0.0
        && args.band.to_hz > args.band.from_hz
        && args.band.to_hz.is_finite())
    {
        bail!(
            "need 0 <= --from-hz < --to-hz, got {} and {}",
            args.band.from_hz,
            args.band.to_hz
        );
    }
    if args.points < 2 {
        bail!("--points must be at least 2");
    }
    Ok(())
}

/// Peak amplitudes of every column at `f`.
pub fn row(
    ss: &StateSpace,
    pattern: &InputPattern,
    cols: &[Column],
    f: f64,
    amplitude_m: f64,
) -> Vec<f64> {
    let y = frf::response(ss, pattern, f);
    let power = |h: usize| frf::harvester_peak(ss, h, &y, amplitude_m).1;
    cols.iter()
        .map(|c| match c.kind {
            ColumnKind::Output(i) => y[i].norm() * amplitude_m,
            ColumnKind::Power(h) => power(h),
            ColumnKind::TotalPower => (0..ss.harvesters()).map(power).sum(),
        })
        .collect()
}

fn csv(cols: &[Column], freqs: &[f64], rows: &[Vec<f64>]) -> String {
    let mut s = String::from("freq_hz");
    for c in cols {
        s.push(',');
        s.push_str(&c.name);
    }
    s.push('\n');
    for (f, r) in freqs.iter().zip(rows) {
        let _ = write!(s, "{f}");
        for v in r {
            let _ = write!(s, ",{v}");
        }
        s.push('\n');
    }
    s
}

fn json(cols: &[Column], freqs: &[f64], rows: &[Vec<f64>], res: &[Resonance]) -> Result<String> {
    let mut obj = serde_json::Map::new();
    let resonances: Vec<_> =
        res.iter().map(|r| serde_json::json!({"freq_hz": r.freq_hz, "power_w": r.power_w, "voltage_v": r.voltage_v})).collect();
    obj.insert("resonances".into(), resonances.into());
    obj.insert("freq_hz".into(), freqs.to_vec().into());
    for (i, c) in cols.iter().enumerate() {
        obj.insert(
            c.name.clone(),
            rows.iter().map(|r| r[i]).collect::<Vec<f64>>().into(),
        );
    }
    Ok(serde_json::to_string_pretty(&serde_json::Value::Object(obj))? + "\n")
}

fn table(
    name: &str,
    model: &Model,
    pattern: &InputPattern,
    args: &FrfArgs,
    res: &[Resonance],
    cols: &[Column],
) -> String {
    let ss = &model.ss;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{name}: response to a {:.4} m base sine, {}-{} Hz",
        args.band.amplitude_m, args.band.from_hz, args.band.to_hz
    );
    let _ = writeln!(s, "\nresonances of the harvested power (first harvester):");
    let _ = writeln!(
        s,
        "  {:>10}  {:>12}  {:>12}",
        "freq_hz", "power_w", "voltage_v"
    );
    for r in res {
        let _ = writeln!(
            s,
            "  {:>10.3}  {:>12}  {:>12}",
            r.freq_hz,
            sig(r.power_w),
            sig(r.voltage_v)
        );
    }
    let _ = writeln!(s, "\nmodes (eigenvalues of the model):");
    for m in frf::modes(ss) {
        let _ = writeln!(
            s,
            "  {:>8.3} Hz  damping ratio {:.4}",
            m.natural_freq_hz, m.damping_ratio
        );
    }
    let shown = [
        "voltage_v",
        "power_w",
        "power_total_w",
        "relative_displacement_m",
        "top_acceleration_m_per_s2",
    ];
    let picked: Vec<(usize, &Column)> = cols
        .iter()
        .enumerate()
        .filter(|(_, c)| shown.contains(&c.name.as_str()))
        .collect();
    let _ = write!(s, "\n{:>8}", "freq_hz");
    for (_, c) in &picked {
        let _ = write!(
            s,
            "  {:>14}",
            c.name.trim_end_matches("_m_per_s2").trim_end_matches("_m")
        );
    }
    let _ = writeln!(s);
    for f in table_freqs(args) {
        let r = row(ss, pattern, cols, f, args.band.amplitude_m);
        let _ = write!(s, "{f:>8.2}");
        for (i, _) in &picked {
            let _ = write!(s, "  {:>14}", sig(r[*i]));
        }
        let _ = writeln!(s);
    }
    let _ = writeln!(
        s,
        "\n(units: V, W, m, m/s^2; peak amplitudes. --format csv or json for every output)"
    );
    s
}

/// Four significant figures, fixed where readable, else scientific.
pub fn sig(v: f64) -> String {
    rigscope::format::sig(v, 4)
}
