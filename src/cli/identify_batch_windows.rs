//! The rows of `identify --batch --window-s`: every corner's windows of
//! one recording, streamed in one pass through `identify_windows::feed`
//! (the single-file `identify --window-s` loop: an `.mcap` chunk by chunk,
//! so memory is bounded by a window, not by the recording), each row's
//! road columns from that window's blocks alone. The single-file
//! `identify --window-s --format json` writes the same rows as its
//! `batch_table`. This file only builds rows; the batch runs the workers
//! and writes the table.

use super::identify::IdentifyArgs;
use super::identify_batch::{Job, RowData, hash_and_start, slice_road};
use super::identify_windows::{PlanWindows, Recent, feed, first_sample, open};
use anyhow::{Context, Result, bail};
use rigscope::identify::batch::{RoadCells, RowKey};
use rigscope::identify::{FitChannels, Options, WindowFit, WindowSpan, Windows};
use rigscope::model::Model;
use rigscope::recording::{ChannelGroup, SampleBlock};
use rigscope::rig::Rig;
use std::path::Path;

/// The rows of the windows of some plans of one recording, as they come.
pub(super) struct WindowRows<'a> {
    rig: &'a Rig,
    groups: &'a [ChannelGroup],
    plans: Vec<&'a FitChannels>,
    /// Per plan: its row's file, corner and harvester.
    keys: Vec<RowKey>,
    /// Per group: its fit's first sample (the road's slices count from it).
    starts: Vec<Option<i64>>,
    /// The groups the road reads (none without a `vehicle_speed` channel).
    road_groups: Vec<usize>,
    segment_m: f64,
    pub rows: Vec<RowData>,
}

impl<'a> WindowRows<'a> {
    /// `key` holds the file's columns (file, hash, rig, start time).
    pub fn new(
        rig: &'a Rig,
        groups: &'a [ChannelGroup],
        plans: Vec<&'a FitChannels>,
        windows: &[PlanWindows],
        key: &RowKey,
        segment_m: f64,
    ) -> Result<WindowRows<'a>> {
        let names = Model::from_rig(rig)?.ss.corner_names;
        let keys = (plans.iter())
            .map(|p| RowKey {
                corner: (names.get(p.stage.unwrap_or(0)).copied())
                    .unwrap_or("")
                    .to_string(),
                harvester: p.stage,
                ..key.clone()
            })
            .collect();
        let mut starts = vec![None; groups.len()];
        for (p, w) in plans.iter().zip(windows) {
            starts[p.group] = Some(w.t0);
        }
        let mut road_groups = Vec::new();
        if let Some((speed, _)) = super::identify_road::find_speed(groups) {
            road_groups.push(speed);
            road_groups.extend(plans.iter().filter(|p| p.stage.is_some()).map(|p| p.group));
        }
        Ok(WindowRows {
            rig,
            groups,
            plans,
            keys,
            starts,
            road_groups,
            segment_m,
            rows: Vec::new(),
        })
    }

    /// The groups whose recent blocks [`WindowRows::window`] needs.
    pub fn road_groups(&self) -> &[usize] {
        &self.road_groups
    }

    /// The row of plan `i`'s window `w`; `blocks` hold the road groups'
    /// blocks around it.
    pub fn window(&mut self, i: usize, w: &WindowFit, blocks: &[SampleBlock]) {
        let plan = self.plans[i];
        let (road, road_error) = match &w.result {
            Ok(r) => {
                let data = (self.groups, blocks);
                let slice = (Some(w.from_s), Some(w.to_s));
                let road = slice_road(self.rig, plan, r, data, slice, &self.starts, self.segment_m);
                match road {
                    Ok(road) => (road, None),
                    Err(e) => (RoadCells::default(), Some(format!("{e:#}"))),
                }
            }
            Err(_) => (RoadCells::default(), None),
        };
        self.rows.push(RowData {
            key: RowKey {
                from_s: w.from_s,
                to_s: w.to_s,
                samples: w.samples,
                ..self.keys[i].clone()
            },
            fit: w
                .result
                .as_ref()
                .map(Clone::clone)
                .map_err(|e| e.to_string()),
            quantities: quantities(plan),
            temperature_mean: w.temperature.as_ref().and_then(|t| t.mean),
            road,
            road_error,
        });
    }

    /// One error row per plan for the windows a read error left unfitted
    /// (from where each stopped to the end).
    pub fn unread(&mut self, windows: &[PlanWindows], e: &anyhow::Error) {
        for (i, w) in windows.iter().enumerate() {
            let from_s = w.next_from_ns as f64 / 1e9;
            self.rows.push(RowData {
                key: RowKey {
                    from_s,
                    to_s: f64::NAN,
                    samples: 0,
                    ..self.keys[i].clone()
                },
                fit: Err(format!(
                    "{e:#}: the windows from {from_s} s on are not fitted"
                )),
                quantities: quantities(self.plans[i]),
                temperature_mean: None,
                road: RoadCells::default(),
                road_error: None,
            });
        }
    }
}

fn quantities(plan: &FitChannels) -> Vec<(String, String)> {
    (plan.outputs.iter())
        .map(|o| (o.name.clone(), o.quantity.clone()))
        .collect()
}

/// The file's columns of a single-file `identify`'s rows.
pub(super) fn file_key(args: &IdentifyArgs, rig: &Rig) -> Result<RowKey> {
    let file = args.file.to_string_lossy().to_string();
    let (content_hash, start_time) =
        hash_and_start(&args.file).with_context(|| format!("reading {file}"))?;
    Ok(RowKey {
        file,
        content_hash,
        rig: rig.name.clone(),
        start_time,
        corner: String::new(),
        harvester: None,
        from_s: f64::NAN,
        to_s: f64::NAN,
        samples: 0,
    })
}

/// Every corner's (or the whole rig's) window rows of one recording, in
/// one pass. A read error after some windows keeps their rows and adds
/// one error row per corner for the rest; before any, it is the error.
pub(super) fn fit_windows(
    job: &Job,
    path: &Path,
    key: &RowKey,
    span: WindowSpan,
) -> Result<Vec<RowData>> {
    let (groups, decoded) = open(path, job.rig)?;
    let mut plans = FitChannels::find_corners(job.rig, &groups)?;
    if plans.is_empty() {
        plans.push(FitChannels::find(job.rig, &groups)?);
    }
    let ss = Model::from_rig(job.rig)?.ss;
    let options: Vec<Options> = (plans.iter())
        .map(|p| p.options(job.rig, job.options, job.keys_given))
        .collect();
    let mut windows = Vec::new();
    for (plan, opts) in plans.iter().zip(&options) {
        let Some(t0) = first_sample(path, decoded.as_deref(), plan.group)? else {
            bail!("group {} holds no samples", groups[plan.group].name);
        };
        let w = Windows::new(job.rig, &ss, plan, opts, &groups, span, t0).cold_starts();
        windows.push(PlanWindows::new(w, t0, span));
    }
    let refs = plans.iter().collect();
    let mut rows = WindowRows::new(job.rig, &groups, refs, &windows, key, job.road_segment_m)?;
    let mut recent = Recent::new(rows.road_groups());
    let read = feed(
        path,
        decoded.as_deref(),
        &mut windows,
        &mut recent,
        &mut |i, w, _, blocks| {
            rows.window(i, &w, blocks);
            Ok(())
        },
    );
    if let Err(e) = read {
        if rows.rows.is_empty() {
            return Err(e);
        }
        rows.unread(&windows, &e);
    }
    Ok(rows.rows)
}
