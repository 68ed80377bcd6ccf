//! `rigscope identify` on a half or full car's road test: each corner's
//! suspension stage fitted from that corner's channels (`harvester = N`),
//! reported corner by corner (JSON: a `corners` array). The plan and the
//! fit are `identify`'s; this file only runs them per corner and prints.

use super::identify::{Format, IdentifyArgs, plan_segments, poor_fit_warning, table};
use anyhow::{Context, Result, bail};
use rigscope::identify::{self, Dataset, FitChannels, Identification, Options};
use rigscope::model::Model;
use rigscope::recording::{ChannelGroup, SampleBlock};
use rigscope::rig::Rig;

/// One corner's fit.
pub struct CornerFit {
    /// The corner's name in the rig ("front", "fl", ...).
    pub corner: String,
    pub harvester: usize,
    /// The recorded wheel-motion channel that drove it.
    pub input: String,
    pub segments: Vec<Dataset>,
    pub result: Identification,
}

/// Fit every corner of `corners` from `data`, each corner's slice from
/// its group's entry of `starts` (`None`: its first block's first sample).
pub fn fit_corners(
    rig: &Rig,
    options: &Options,
    keys_given: bool,
    corners: &[FitChannels],
    (groups, blocks): (&[ChannelGroup], &[SampleBlock]),
    slice: (Option<f64>, Option<f64>),
    starts: &[Option<i64>],
) -> Result<Vec<CornerFit>> {
    let ss = Model::from_rig(rig)?.ss;
    let mut out = Vec::new();
    for plan in corners {
        let h = plan.stage.unwrap_or(0);
        let corner = ss.corner_names.get(h).copied().unwrap_or("").to_string();
        // Each corner's slice counts from its own group's first sample.
        let t0 = starts.get(plan.group).copied().flatten();
        let segments = plan_segments(plan, groups, blocks, slice, t0)
            .with_context(|| format!("corner {corner} (harvester {h})"))?;
        let opts = plan.options(rig, options, keys_given);
        let mut result = identify::identify(rig, &segments, &opts)
            .with_context(|| format!("identifying corner {corner} (harvester {h})"))?;
        plan.name_results(&ss, &mut result);
        out.push(CornerFit {
            corner,
            harvester: h,
            input: plan.input_name.clone(),
            segments,
            result,
        });
    }
    Ok(out)
}

/// The JSON of several corners: `{"corners": [{"corner", "harvester",
/// "input", ...one corner's identify JSON}]}`.
pub fn corners_json(fits: &[CornerFit]) -> Result<serde_json::Value> {
    let mut list = Vec::new();
    for f in fits {
        let mut v = serde_json::to_value(&f.result)?;
        if let Some(obj) = v.as_object_mut() {
            obj.insert("corner".into(), f.corner.clone().into());
            obj.insert("harvester".into(), f.harvester.into());
            obj.insert("input".into(), f.input.clone().into());
        }
        list.push(v);
    }
    Ok(serde_json::json!({ "corners": list }))
}

pub(super) fn run(
    args: &IdentifyArgs,
    rig: &Rig,
    options: &Options,
    corners: &[FitChannels],
    data: (&[ChannelGroup], &[SampleBlock]),
    slice: (Option<f64>, Option<f64>),
    starts: &[Option<i64>],
) -> Result<()> {
    if args.write_rig.is_some() {
        bail!(
            "--write-rig takes one corner's fit: the {} corners each fit their own bl_tm, which \
             the rig file's [harvester] shares",
            corners.len()
        );
    }
    if args.viewer != "none" {
        bail!(
            "--viewer shows one fit: it does not take the {} corners of a road test",
            corners.len()
        );
    }
    for plan in corners {
        eprintln!("{}", plan.describe());
    }
    let keys_given = !args.fit.is_empty();
    let fits = fit_corners(rig, options, keys_given, corners, data, slice, starts)
        .with_context(|| format!("{}", args.file.display()))?;
    for f in &fits {
        if let Some(w) = poor_fit_warning(&f.result) {
            eprintln!("corner {}: {w}", f.corner);
        }
    }
    let road = {
        let pairs: Vec<_> = corners
            .iter()
            .zip(&fits)
            .map(|(p, f)| (p, &f.result))
            .collect();
        super::identify_road::report(rig, &pairs, data, slice, starts, args.road_segment_m)?
    };
    match args.format {
        Format::Json => {
            let mut v = corners_json(&fits)?;
            if let Some(road) = &road {
                v["road"] = serde_json::to_value(road)?;
            }
            let fits: Vec<_> = corners
                .iter()
                .zip(&fits)
                .map(|(plan, f)| (plan, &f.result, f.segments.as_slice()))
                .collect();
            v["batch_table"] =
                super::identify_batch::file_table(args, rig, &fits, data, starts, road.as_ref())?;
            println!("{}", serde_json::to_string_pretty(&v)?)
        }
        Format::Table | Format::Csv => {
            for f in &fits {
                println!(
                    "corner {} (harvester {}), input {}:",
                    f.corner, f.harvester, f.input
                );
                print!("{}", table(rig, &f.result, &f.segments)?);
                println!();
            }
            if let Some(road) = &road {
                print!("{}", super::identify_road::table(road));
            }
        }
    }
    Ok(())
}
