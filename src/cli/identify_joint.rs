//! `rigscope identify` on a four-poster: a half or full car with every
//! wheel's base displacement recorded, fitted jointly as one vehicle
//! model (`identify::joint`), with the body's heave, pitch (and roll)
//! modes of the fitted and the rig's model. The plan, the fit and the
//! mode naming are the library's; this file only runs them and prints.

use super::identify::{Format, IdentifyArgs, plan_segments, poor_fit_warning, table};
use anyhow::{Context, Result, bail};
use rigscope::identify::joint::{self, BodyMode};
use rigscope::identify::{self, FitChannels, Identification, Options};
use rigscope::model::Model;
use rigscope::recording::{ChannelGroup, SampleBlock};
use rigscope::rig::Rig;
use std::fmt::Write as _;

pub(super) fn run(
    args: &IdentifyArgs,
    rig: &Rig,
    options: &Options,
    plan: &FitChannels,
    (groups, blocks): (&[ChannelGroup], &[SampleBlock]),
    t0: Option<i64>,
) -> Result<()> {
    if args.viewer != "none" {
        bail!("--viewer shows one corner's fit: it does not take the joint fit of a four-poster");
    }
    eprintln!("{}", plan.describe_joint());
    let mut options = options.clone();
    if args.fit.is_empty() {
        options.keys = joint::default_keys();
    }
    let segments = plan_segments(plan, groups, blocks, (args.from_s, args.to_s), t0)
        .with_context(|| format!("{}", args.file.display()))?;
    let mut result = identify::identify(rig, &segments, &options)
        .with_context(|| format!("identifying {} from {}", rig.name, args.file.display()))?;
    plan.name_results(&Model::from_rig(rig)?.ss, &mut result);
    if let Some(warning) = poor_fit_warning(&result) {
        eprintln!("{warning}");
    }
    let fitted = body_modes(&fitted_rig(rig, &result)?)?;
    let nominal = body_modes(rig)?;
    match args.format {
        Format::Json => {
            let mut v = serde_json::to_value(&result)?;
            v["fit_kind"] = "joint".into();
            v["modes"] = serde_json::to_value(&fitted)?;
            v["rig_modes"] = serde_json::to_value(&nominal)?;
            println!("{}", serde_json::to_string_pretty(&v)?)
        }
        Format::Table | Format::Csv => {
            print!("{}", table(rig, &result, &segments)?);
            print!("{}", modes_table(&fitted, &nominal));
        }
    }
    if let Some(out) = &args.write_rig {
        super::identify::write_rig(rig, &result, out, args.force)?;
        eprintln!("wrote {}", out.display());
    }
    Ok(())
}

/// `rig` with the fitted values of `r`.
fn fitted_rig(rig: &Rig, r: &Identification) -> Result<Rig> {
    let mut out = rig.clone();
    for (key, value) in r.overrides() {
        out = out
            .with_value(&key, value)
            .with_context(|| format!("setting the fitted {key} = {value}"))?;
    }
    Ok(out)
}

fn body_modes(rig: &Rig) -> Result<Vec<BodyMode>> {
    let model = Model::from_rig_finite(rig)?;
    let modes = joint::body_modes(&model);
    if let Some(m) = modes
        .iter()
        .find(|m| !(m.freq_hz.is_finite() && m.damping_ratio.is_finite()))
    {
        bail!("the {} mode of {} is not finite: {m:?}", m.name, rig.name);
    }
    Ok(modes)
}

fn modes_table(fitted: &[BodyMode], nominal: &[BodyMode]) -> String {
    let mut s = String::from("body modes (fitted model; the rig's in brackets):\n");
    for m in fitted {
        let rig = nominal.iter().find(|n| n.name == m.name);
        let _ = write!(
            s,
            "  {:<6} {:>7.4} Hz  damping ratio {:.4}",
            m.name, m.freq_hz, m.damping_ratio
        );
        if let Some(n) = rig {
            let _ = write!(s, "  ({:.4} Hz, {:.4})", n.freq_hz, n.damping_ratio);
        }
        s.push('\n');
    }
    s
}
