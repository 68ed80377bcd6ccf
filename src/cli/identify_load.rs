//! The data of one `identify` fit, read in bounded memory: only the groups
//! the fit's plans take (each corner's of a road test, else the one
//! base-driven fit; every group for the view), of an `.mcap` only the
//! chunks that can hold the `--from-s`/`--to-s` slice, each group's slice
//! counted from that group's own first sample, and more than
//! `--max-fit-samples` samples of a fit group refused as soon as they are
//! seen. A CSV, WAV or CAN log is decoded by its source (the sources are
//! producers only the runner drives) and counted the same way. Which
//! channels a fit takes is `identify::FitChannels`'; this file only reads.

use super::frf::sig;
use super::identify::{IdentifyArgs, MAX_FIT_VALUES, file_source};
use super::recordings::{conclude, open_recording, run_pipeline};
use anyhow::{Context, Result, bail};
use rigscope::identify::{FitChannels, TemperatureChannel};
use rigscope::pipeline::{MemorySink, Sink, SinkFailure, SinkSpec};
use rigscope::recording::{ChannelGroup, Event, Item, SampleBlock, Slice, Window};
use rigscope::rig::Rig;
use std::path::{Path, PathBuf};

/// What a fit reads.
pub(super) struct Wanted {
    pub slice: Slice,
    /// The `--max-fit-samples` refusal (`Some(None)`: the default limit);
    /// `None`: no limit (a batch's windows are fitted one by one).
    pub limit: Option<Option<usize>>,
    /// Every group's blocks, not just the fitted ones (the view).
    pub every_group: bool,
}

impl Wanted {
    /// One `identify FILE`: its slice and limit, every group for a view.
    pub fn of(args: &IdentifyArgs) -> Wanted {
        Wanted {
            slice: Slice {
                from_s: args.from_s,
                to_s: args.to_s,
            },
            limit: Some(args.max_fit_samples),
            every_group: args.viewer != "none",
        }
    }
}

/// The groups and the blocks read for a fit.
pub(super) struct FitData {
    pub groups: Vec<ChannelGroup>,
    /// The kept groups' blocks that can hold the slice, whole.
    pub blocks: Vec<SampleBlock>,
    /// Per group, the first sample time its slice counts from (an
    /// `.mcap`); `None`: the first sample of its blocks (a file decoded
    /// whole, or a group not read).
    pub starts: Vec<Option<i64>>,
}

/// The plans of a file's fit: one per corner with wheel motion (a road
/// test), else the one base-driven fit (or the error that names what is
/// missing).
pub(super) fn plans(rig: &Rig, groups: &[ChannelGroup]) -> Result<Vec<FitChannels>> {
    if let Some(joint) = FitChannels::find_joint(rig, groups).map_err(anyhow::Error::msg)? {
        return Ok(vec![joint]);
    }
    let corners = FitChannels::find_corners(rig, groups)?;
    if !corners.is_empty() {
        return Ok(corners);
    }
    Ok(vec![FitChannels::find_input(rig, groups)?])
}

/// Reads `path` for the fit of `rig`, as [`Wanted`] says.
pub(super) fn read(path: &Path, rig: &Rig, wanted: &Wanted) -> Result<FitData> {
    if path.extension().and_then(|e| e.to_str()) == Some("mcap") {
        read_mcap(path, rig, wanted)
    } else {
        decode(path, rig, wanted)
    }
}

/// Per group: whether it is kept, and its sample limit if it is fitted.
struct Keep {
    kept: Vec<bool>,
    limits: Vec<Option<SampleLimit>>,
}

impl Keep {
    fn new(rig: &Rig, groups: &[ChannelGroup], wanted: &Wanted) -> Result<Keep> {
        let plans = plans(rig, groups)?;
        let mut kept = vec![wanted.every_group; groups.len()];
        let mut limits: Vec<Option<SampleLimit>> = (0..groups.len()).map(|_| None).collect();
        // The road report's speed, wherever it is recorded.
        if let Some((g, _)) = super::identify_road::find_speed(groups) {
            kept[g] = true;
        }
        for plan in &plans {
            kept[plan.group] = true;
            if let Some(TemperatureChannel { group, .. }) =
                TemperatureChannel::find(groups, plan.group)
            {
                kept[group] = true;
            }
            let Some(max) = wanted.limit else { continue };
            let limit = SampleLimit::new(max, wanted.slice, plan);
            // Corners sharing a group: the tightest of their limits.
            let slot = &mut limits[plan.group];
            if slot.as_ref().is_none_or(|l| limit.max < l.max) {
                *slot = Some(limit);
            }
        }
        Ok(Keep { kept, limits })
    }

    /// Counts `b` against its group's limit; whether to keep it.
    fn take(
        &mut self,
        b: &SampleBlock,
        path: &Path,
        groups: &[ChannelGroup],
    ) -> Result<bool, TooLong> {
        let g = usize::from(b.group);
        if !self.kept.get(g).copied().unwrap_or(false) {
            return Ok(false);
        }
        if let Some(limit) = &mut self.limits[g] {
            limit.count(b, path, &groups[g].name)?;
        }
        Ok(true)
    }
}

/// An `.mcap`, streamed: the reader seeks to the union of the kept
/// groups' slices by the chunk index, and a block outside its own group's
/// slice is dropped as it comes.
fn read_mcap(path: &Path, rig: &Rig, wanted: &Wanted) -> Result<FitData> {
    let mut rec = open_recording(path)?;
    let groups = rec.groups().to_vec();
    let mut keep =
        Keep::new(rig, &groups, wanted).with_context(|| format!("{}", path.display()))?;
    let reading = || format!("reading {}", path.display());
    let mut starts = vec![None; groups.len()];
    let mut windows: Vec<Option<Window>> = vec![None; groups.len()];
    for g in (0..groups.len()).filter(|&g| keep.kept[g]) {
        let Some(t0) = rec.first_sample_ns(Some(g as u16)).with_context(reading)? else {
            continue;
        };
        starts[g] = Some(t0);
        windows[g] = Some(wanted.slice.window(t0));
        if let Some(limit) = &mut keep.limits[g] {
            limit.start(t0);
        }
    }
    let Some(union) = union(&windows) else {
        return Ok(FitData {
            groups,
            blocks: Vec::new(),
            starts,
        });
    };
    let mut blocks = Vec::new();
    for item in rec.read(union) {
        let Item::Block(b) = item.with_context(reading)? else {
            continue;
        };
        let inside = windows
            .get(usize::from(b.group))
            .copied()
            .flatten()
            .is_some_and(|w| overlaps(&b, w));
        if inside
            && keep
                .take(&b, path, &groups)
                .map_err(|TooLong(m)| anyhow::anyhow!(m))?
        {
            blocks.push(b);
        }
    }
    Ok(FitData {
        groups,
        blocks,
        starts,
    })
}

/// The smallest window holding every group's (`None`: no group has
/// samples).
fn union(windows: &[Option<Window>]) -> Option<Window> {
    let mut it = windows.iter().flatten();
    let first = *it.next()?;
    Some(it.fold(first, |a, w| Window {
        from_ns: a.from_ns.zip(w.from_ns).map(|(x, y)| x.min(y)),
        to_ns: a.to_ns.zip(w.to_ns).map(|(x, y)| x.max(y)),
    }))
}

/// Whether a sample of `b` can fall in `w` (blocks are in time order).
fn overlaps(b: &SampleBlock, w: Window) -> bool {
    let (Some(&first), Some(&last)) = (b.t_source_ns.first(), b.t_source_ns.last()) else {
        return false;
    };
    w.from_ns.is_none_or(|from| last >= from) && w.to_ns.is_none_or(|to| first < to)
}

/// A CSV, WAV or CAN log: decoded by its source into a sink that keeps
/// the kept groups' blocks and counts the fit groups' samples as they
/// come, so more than `--max-fit-samples` stop the decoding there (the
/// runner stops the source when its one sink refuses), with the same
/// message as for an `.mcap`.
fn decode(path: &Path, rig: &Rig, wanted: &Wanted) -> Result<FitData> {
    let source = file_source(path, rig)?;
    let groups = source.groups();
    let keep = Keep::new(rig, &groups, wanted).with_context(|| format!("{}", path.display()))?;
    let take = FitTake {
        keep,
        started: vec![false; groups.len()],
        path: path.to_path_buf(),
        groups: groups.clone(),
        memory: MemorySink::new(u64::MAX),
    };
    let held = take.memory.storage();
    let report = run_pipeline(vec![source], vec![SinkSpec::lossless("decode", take)], None)?;
    for (_, result) in &report.sinks {
        if let Err(SinkFailure::Sink(e)) = result
            && let Some(TooLong(message)) = e.downcast_ref::<TooLong>()
        {
            bail!("{message}");
        }
    }
    conclude(&report)?;
    let starts = vec![None; groups.len()];
    Ok(FitData {
        groups,
        blocks: held.take().blocks,
        starts,
    })
}

/// More samples than one fit takes: the message says what to do instead.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
struct TooLong(String);

/// Keeps the kept groups' decoded blocks, refusing ([`TooLong`]) once a
/// fit group's samples in its slice pass the limit; each group's slice
/// counts from its first sample.
struct FitTake {
    keep: Keep,
    started: Vec<bool>,
    path: PathBuf,
    groups: Vec<ChannelGroup>,
    /// Bounded by the limits (the fit groups) and the input's own shape.
    memory: MemorySink,
}

impl Sink for FitTake {
    type Error = TooLong;

    fn write_block(&mut self, block: &SampleBlock) -> Result<(), TooLong> {
        let g = usize::from(block.group);
        if let (Some(false), Some(&t0)) = (self.started.get(g), block.t_source_ns.first()) {
            self.started[g] = true;
            if let Some(limit) = &mut self.keep.limits[g] {
                limit.start(t0);
            }
        }
        if self.keep.take(block, &self.path, &self.groups)? {
            // An unbounded memory sink cannot refuse.
            let _ = Sink::write_block(&mut self.memory, block);
        }
        Ok(())
    }

    fn write_event(&mut self, _event: &Event) -> Result<(), TooLong> {
        // The fit reads samples; `conclude` reports the source's counts.
        Ok(())
    }
}

/// Counts a fit group's samples in the slice against `--max-fit-samples`.
struct SampleLimit {
    max: usize,
    outputs: usize,
    slice: Slice,
    bounds: (i64, i64),
    seen: usize,
    /// Two sample times, for the rate in the message.
    first: Option<(i64, Option<i64>)>,
}

impl SampleLimit {
    fn new(max_fit_samples: Option<usize>, slice: Slice, plan: &FitChannels) -> SampleLimit {
        let outputs = plan.outputs.len().max(1);
        SampleLimit {
            max: max_fit_samples.unwrap_or(MAX_FIT_VALUES / outputs),
            outputs,
            slice,
            bounds: (i64::MIN, i64::MAX),
            seen: 0,
            first: None,
        }
    }

    /// Times count from `t0`.
    fn start(&mut self, t0: i64) {
        let window = self.slice.window(t0);
        self.bounds = (
            window.from_ns.unwrap_or(i64::MIN),
            window.to_ns.unwrap_or(i64::MAX),
        );
    }

    fn count(&mut self, b: &SampleBlock, path: &Path, group: &str) -> Result<(), TooLong> {
        for &t in &b.t_source_ns {
            if (self.bounds.0..self.bounds.1).contains(&t) {
                self.seen += 1;
                self.first = match self.first {
                    None => Some((t, None)),
                    Some((a, None)) => Some((a, Some(t))),
                    kept => kept,
                };
            }
        }
        if self.seen > self.max {
            return Err(TooLong(self.too_long(path, group)));
        }
        Ok(())
    }

    fn too_long(&self, path: &Path, group: &str) -> String {
        let rate_hz = match self.first {
            Some((a, Some(b))) if b > a => 1e9 / (b - a) as f64,
            _ => f64::NAN,
        };
        let what = match (self.slice.from_s, self.slice.to_s) {
            (None, None) => "the recording",
            _ => "the slice --from-s/--to-s",
        };
        format!(
            "{}: {what} holds more than {} samples of group {group} ({} s at {} Hz), the most \
             one fit takes with {} output channels (--max-fit-samples; the fit needs about {} \
             MB for them): fit it window by window with --window-s 60, or pick a slice with \
             --from-s/--to-s (or raise --max-fit-samples with the memory to match)",
            path.display(),
            self.max,
            sig(self.max as f64 / rate_hz),
            sig(rate_hz),
            self.outputs,
            (12.0 + self.max as f64 * self.outputs as f64 * 193e-6).round()
        )
    }
}
