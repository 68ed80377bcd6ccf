//! `rigscope identify --window-s`: a long recording fitted window by
//! window. An `.mcap` is streamed chunk by chunk through
//! `RecordingReader` into `identify::windows` (the policy: windows, warm
//! starts, failures), so memory is bounded by a window; other formats are
//! decoded first. This file only reads, prints rows as windows finish and
//! sets the exit status.

use super::frf::sig;
use super::identify::{Format, IdentifyArgs, load};
use super::identify_batch_windows::WindowRows;
use anyhow::{Context, Result, bail};
use rigscope::identify::windows::{csv_header, csv_row};
use rigscope::identify::{FitChannels, Options, WindowFit, WindowSpan, Windows, parameter_name};
use rigscope::model::Model;
use rigscope::recording::{ChannelGroup, Item, SampleBlock, Window};
use rigscope::rig::Rig;
use std::io::Write as _;
use std::path::Path;
use std::time::Instant;

/// Seconds as ns, refusing what is not a positive (or, for a start, not
/// negative) finite span.
fn span_ns(flag: &str, s: f64, zero_ok: bool) -> Result<i64> {
    if !s.is_finite() || s < 0.0 || (s == 0.0 && !zero_ok) || s > 1e9 {
        bail!(
            "{flag} {s}: need a finite number of seconds{} up to 1e9",
            if zero_ok { " >= 0" } else { " > 0" }
        );
    }
    Ok((s * 1e9).round() as i64)
}

/// The span from the flags.
pub(super) fn window_span(args: &IdentifyArgs, window_s: f64) -> Result<WindowSpan> {
    let window_ns = span_ns("--window-s", window_s, false)?;
    let step_ns = match args.step_s {
        Some(s) => span_ns("--step-s", s, false)?,
        None => window_ns,
    };
    let from_ns = args
        .from_s
        .map(|s| span_ns("--from-s", s, true))
        .transpose()?
        .unwrap_or(0);
    let to_ns = args.to_s.map(|s| span_ns("--to-s", s, true)).transpose()?;
    if let Some(to) = to_ns
        && to <= from_ns
    {
        bail!("--to-s must be after --from-s");
    }
    Ok(WindowSpan {
        window_ns,
        step_ns,
        from_ns,
        to_ns,
    })
}

/// How rows leave: as each window finishes (table, CSV) or at the end (JSON).
struct Printer {
    format: Format,
    names: Vec<String>,
    temperature: Option<String>,
    json: Vec<WindowFit>,
}

impl Printer {
    fn header(&self) -> String {
        match self.format {
            Format::Csv => csv_header(&self.names, self.temperature.is_some()),
            Format::Table => {
                let mut h = format!("{:>10} {:>10} {:>8}", "from_s", "to_s", "samples");
                for n in &self.names {
                    h += &format!(" {n:>14} {:>10}", "std");
                }
                if let Some(unit) = &self.temperature {
                    h += &format!(" {:>10}", format!("T ({unit})"));
                }
                h + "  fit"
            }
            Format::Json => String::new(),
        }
    }

    fn row(&mut self, w: WindowFit) -> Option<String> {
        match self.format {
            Format::Csv => Some(csv_row(&w, &self.names, self.temperature.is_some())),
            Format::Table => Some(self.table_row(&w)),
            Format::Json => {
                self.json.push(w);
                None
            }
        }
    }

    fn table_row(&self, w: &WindowFit) -> String {
        let mut s = format!("{:>10.1} {:>10.1} {:>8}", w.from_s, w.to_s, w.samples);
        for n in &self.names {
            match w.result.as_ref().ok().and_then(|r| r.parameter(n)) {
                Some(p) if p.identifiable => {
                    s += &format!(" {:>14} {:>10}", sig(p.value), sig(p.std))
                }
                Some(p) => s += &format!(" {:>14} {:>10}", sig(p.value), "n/i"),
                None => s += &format!(" {:>14} {:>10}", "-", "-"),
            }
        }
        if self.temperature.is_some() {
            let mean = w.temperature.as_ref().and_then(|t| t.mean);
            s += &format!(" {:>10}", mean.map_or("-".into(), |m| format!("{m:.2}")));
        }
        match &w.result {
            Ok(r) if r.fit.converged => s += &format!("  {} iterations", r.fit.iterations),
            Ok(r) => s += &format!("  not converged after {} iterations", r.fit.iterations),
            Err(e) => s += &format!("  failed: {e}"),
        }
        s
    }
}

/// Runs the windowed fit of `args.file`; fails when any window failed.
pub(super) fn run(args: &IdentifyArgs, rig: &Rig, options: &Options, window_s: f64) -> Result<()> {
    let span = window_span(args, window_s)?;
    let file = &args.file;
    let ss = Model::from_rig(rig)?.ss;
    let (groups, decoded) = open(file, rig)?;
    let plan =
        FitChannels::find_input(rig, &groups).with_context(|| format!("{}", file.display()))?;
    let options = &plan.options(rig, options, !args.fit.is_empty());
    if plan.stage.is_some() {
        eprintln!("{}", plan.describe());
    }
    let Some(t0) = first_sample(file, decoded.as_deref(), plan.group)? else {
        bail!(
            "{}: group {} holds no samples",
            file.display(),
            groups[plan.group].name
        );
    };
    let json = args.format == Format::Json;
    let mut windows = Windows::new(rig, &ss, &plan, options, &groups, span, t0);
    if args.cold_starts {
        windows = windows.cold_starts();
    }
    let mut plans = [PlanWindows::new(windows, t0, span)];
    let mut printer = Printer {
        format: args.format,
        names: (options.keys.iter())
            .map(|k| parameter_name(k, options.stage))
            .collect(),
        temperature: plans[0]
            .windows
            .temperature_channel()
            .map(|t| t.unit.clone()),
        json: Vec::new(),
    };
    describe(file, &groups, &plan, &plans[0].windows, span);
    let mut out = std::io::stdout().lock();
    if !json {
        writeln!(out, "{}", printer.header())?;
    }
    // The rows `--batch` writes, for `batch_table` (JSON only: the road's
    // blocks are kept for them).
    let mut table = match json {
        true => {
            let key = super::identify_batch_windows::file_key(args, rig)?;
            let segment_m = args.road_segment_m;
            Some(WindowRows::new(
                rig,
                &groups,
                vec![&plan],
                &plans,
                &key,
                segment_m,
            )?)
        }
        false => None,
    };
    let mut recent = Recent::new(table.as_ref().map_or(&[][..], |t| t.road_groups()));
    let mut tally = Tally::default();
    let read = feed(
        file,
        decoded.as_deref(),
        &mut plans,
        &mut recent,
        &mut |i, w, started, blocks| {
            tally.note(&w, started);
            if let Some(t) = &mut table {
                t.window(i, &w, blocks);
            }
            if let Some(line) = printer.row(w) {
                writeln!(out, "{line}")?;
                out.flush()?;
            }
            Ok(())
        },
    );
    if let Some(left) = plans[0].windows.left_out() {
        eprintln!(
            "the data end {} s into the window from {} s ({} samples): under half a window, left out",
            sig(left.duration_s),
            sig(left.from_s),
            left.samples
        );
    }
    // A read that failed before any window: no table, the error alone
    // (as the batch's error row of an unreadable file).
    let table = table.filter(|t| read.is_ok() || !t.rows.is_empty());
    if let Some(mut t) = table {
        if let Err(e) = &read {
            t.unread(&plans, e);
        }
        let batch_table = super::identify_batch::rows_table(args, rig, &t.rows)?;
        // A struct, not `json!`: keys keep their order (from_s, to_s,
        // parameters in fit order, fit, ...).
        #[derive(serde::Serialize)]
        struct Report<'a> {
            windows: &'a [WindowFit],
            batch_table: serde_json::Value,
        }
        let report = Report {
            windows: &printer.json,
            batch_table,
        };
        writeln!(out, "{}", serde_json::to_string_pretty(&report)?)?;
    }
    read?;
    tally.conclude(file)
}

/// A file's groups, and its blocks unless it is an `.mcap` (streamed).
pub(super) fn open(
    file: &Path,
    rig: &Rig,
) -> Result<(Vec<ChannelGroup>, Option<Vec<SampleBlock>>)> {
    if file.extension().and_then(|e| e.to_str()) == Some("mcap") {
        let groups = super::recordings::open_recording(file)?.groups().to_vec();
        return Ok((groups, None));
    }
    let (groups, blocks) = load(file, rig)?;
    Ok((groups, Some(blocks)))
}

/// The first sample of `group`: of an `.mcap` by its chunk index, else
/// of the decoded blocks.
pub(super) fn first_sample(
    file: &Path,
    decoded: Option<&[SampleBlock]>,
    group: usize,
) -> Result<Option<i64>> {
    match decoded {
        Some(blocks) => Ok(blocks
            .iter()
            .filter(|b| usize::from(b.group) == group)
            .filter_map(|b| b.t_source_ns.first().copied())
            .min()),
        None => super::recordings::open_recording(file)?
            .first_sample_ns(Some(group as u16))
            .with_context(|| format!("reading {}", file.display())),
    }
}

/// One plan's windows over a recording, the fit group's first sample its
/// span counts from, and where its next window starts.
pub(super) struct PlanWindows<'a> {
    pub windows: Windows<'a>,
    pub t0: i64,
    span: WindowSpan,
    /// The next window's start, ns from `t0`.
    pub next_from_ns: i64,
}

impl<'a> PlanWindows<'a> {
    pub fn new(windows: Windows<'a>, t0: i64, span: WindowSpan) -> PlanWindows<'a> {
        PlanWindows {
            windows,
            t0,
            span,
            next_from_ns: span.from_ns,
        }
    }
}

/// The blocks of some groups (the road's: its corner and speed groups)
/// that a window still open can need: those ending at or after the
/// earliest open window's start, and the one before that of each group
/// (a slower speed channel is interpolated from its neighbours). Bounded
/// by a window and a step of those groups, never by the recording.
pub(super) struct Recent {
    kept: Vec<usize>,
    pub blocks: Vec<SampleBlock>,
}

impl Recent {
    pub fn new(groups: &[usize]) -> Recent {
        Recent {
            kept: groups.to_vec(),
            blocks: Vec::new(),
        }
    }

    fn push(&mut self, b: &SampleBlock) {
        if self.kept.contains(&usize::from(b.group)) {
            self.blocks.push(b.clone());
        }
    }

    /// Drops what no window from `from_ns` (absolute) on needs.
    fn trim(&mut self, from_ns: i64) {
        let ends_before = |b: &SampleBlock| b.t_source_ns.last().is_none_or(|&t| t < from_ns);
        let mut last_before = std::collections::BTreeMap::new();
        for (i, b) in self.blocks.iter().enumerate() {
            if ends_before(b) {
                last_before.insert(b.group, i);
            }
        }
        let mut i = 0;
        self.blocks.retain(|b| {
            i += 1;
            !ends_before(b) || last_before.get(&b.group) == Some(&(i - 1))
        });
    }
}

/// Takes each finished window: its plan's index, the fit, when its fit
/// started and the recent road blocks.
pub(super) type Done<'f> = dyn FnMut(usize, WindowFit, Instant, &[SampleBlock]) -> Result<()> + 'f;

/// Streams `file` into every plan's windows in one pass (an `.mcap`
/// chunk by chunk from the earliest window on; another format from its
/// `decoded` blocks), handing each window to `done` (the plan's index,
/// the fit, when its fit started, and `recent`'s blocks) as it completes,
/// then the windows left open when the data end. A read error stops it:
/// the windows handed out so far stand, and `next_from_ns` says where
/// each plan stopped.
pub(super) fn feed(
    file: &Path,
    decoded: Option<&[SampleBlock]>,
    plans: &mut [PlanWindows],
    recent: &mut Recent,
    done: &mut Done,
) -> Result<()> {
    let mut push = |b: &SampleBlock, plans: &mut [PlanWindows]| -> Result<()> {
        for p in plans.iter_mut() {
            p.windows.push(b);
        }
        recent.push(b);
        drain(plans, recent, done)
    };
    match decoded {
        Some(blocks) => {
            for b in blocks {
                push(b, plans)?;
            }
        }
        None => {
            let rec = super::recordings::open_recording(file)?;
            for item in rec.read(read_window(plans)) {
                if let Item::Block(b) =
                    item.with_context(|| format!("reading {}", file.display()))?
                {
                    push(&b, plans)?;
                }
            }
        }
    }
    for p in plans.iter_mut() {
        p.windows.end();
    }
    drain(plans, recent, done)
}

/// What the plans' windows span, absolute: from the earliest start to
/// the latest end (open when one has none).
fn read_window(plans: &[PlanWindows]) -> Window {
    let start = |p: &PlanWindows| p.t0.saturating_add(p.span.from_ns);
    let end = |p: &PlanWindows| p.span.to_ns.map(|to| p.t0.saturating_add(to));
    Window {
        from_ns: plans.iter().map(start).min(),
        to_ns: plans
            .iter()
            .map(end)
            .try_fold(i64::MIN, |a, e| e.map(|e| a.max(e))),
    }
}

/// Hands out every window complete now, then trims `recent`.
fn drain(plans: &mut [PlanWindows], recent: &mut Recent, done: &mut Done) -> Result<()> {
    let mut any = false;
    for (i, p) in plans.iter_mut().enumerate() {
        loop {
            let started = Instant::now();
            let Some(w) = p.windows.next_window() else {
                break;
            };
            p.next_from_ns = p.next_from_ns.saturating_add(p.span.step_ns);
            done(i, w, started, &recent.blocks)?;
            any = true;
        }
    }
    if any && !recent.kept.is_empty() {
        let open = plans.iter().map(|p| p.t0.saturating_add(p.next_from_ns));
        recent.trim(open.min().unwrap_or(i64::MAX));
    }
    Ok(())
}

/// What is fitted, on stderr.
fn describe(
    file: &Path,
    groups: &[ChannelGroup],
    plan: &FitChannels,
    w: &Windows,
    span: WindowSpan,
) {
    let outputs: Vec<&str> = plan.outputs.iter().map(|o| o.name.as_str()).collect();
    eprintln!(
        "{}: {} s windows every {} s of group {} (input {}, outputs {})",
        file.display(),
        sig(span.window_ns as f64 / 1e9),
        sig(span.step_ns as f64 / 1e9),
        groups[plan.group].name,
        groups[plan.group].channels[plan.input].name,
        outputs.join(", ")
    );
    match w.temperature_channel() {
        Some(t) => eprintln!(
            "temperature: the mean of {} ({}, group {}) in each window",
            t.name, t.unit, groups[t.group].name
        ),
        None => eprintln!("temperature: no temperature channel in {}", file.display()),
    }
}

/// Windows fitted and failed, with progress on stderr.
#[derive(Default)]
struct Tally {
    windows: usize,
    failed: usize,
    started: Option<Instant>,
}

impl Tally {
    fn note(&mut self, w: &WindowFit, started: Instant) {
        let first = *self.started.get_or_insert(started);
        self.windows += 1;
        let what = match &w.result {
            Ok(r) if r.fit.converged => format!(
                "fitted ({} start, {} iterations)",
                if w.warm_start { "warm" } else { "cold" },
                r.fit.iterations
            ),
            Ok(_) => "fitted, not converged".into(),
            Err(e) => {
                self.failed += 1;
                format!("failed: {e}")
            }
        };
        eprintln!(
            "window {} [{}, {}) s: {what} in {:.1} s ({:.0} s elapsed)",
            self.windows,
            sig(w.from_s),
            sig(w.to_s),
            started.elapsed().as_secs_f64(),
            first.elapsed().as_secs_f64()
        );
    }

    fn conclude(&self, file: &Path) -> Result<()> {
        if self.windows == 0 {
            bail!(
                "{}: no window between --from-s and --to-s holds samples",
                file.display()
            );
        }
        if self.failed > 0 {
            bail!(
                "{} of {} windows of {} could not be fitted (the reason is in each row)",
                self.failed,
                self.windows,
                file.display()
            );
        }
        eprintln!("{} windows fitted", self.windows);
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn block(group: u16, times_ms: &[i64]) -> SampleBlock {
        let mut b = SampleBlock::new(group, 0, 0);
        for &t in times_ms {
            b.push_row(t * 1_000_000, &[t as f64]);
        }
        b
    }

    fn held(r: &Recent) -> Vec<(u16, i64)> {
        let first_ms = |b: &SampleBlock| b.t_source_ns[0] / 1_000_000;
        r.blocks.iter().map(|b| (b.group, first_ms(b))).collect()
    }

    #[test]
    fn recent_keeps_its_groups_open_blocks_and_the_one_before_each() {
        // Groups 0 (the corner, 1 kHz) and 1 (a slower speed) are kept,
        // group 2 is not.
        let mut r = Recent::new(&[0, 1]);
        let blocks = [
            block(0, &[0, 1]),
            block(1, &[0]),
            block(0, &[2, 3]),
            block(2, &[2]),
            block(1, &[3]),
            block(0, &[4, 5]),
            block(1, &[6]),
        ];
        for b in &blocks {
            r.push(b);
        }
        assert_eq!(held(&r).len(), 6);
        // The next window opens at 4 ms: group 0's block ending at 3 ms
        // and group 1's at 3 ms stay (the speed's neighbours before it),
        // the earlier ones go.
        r.trim(4_000_000);
        assert_eq!(held(&r), [(0, 2), (1, 3), (0, 4), (1, 6)]);
        // Trimming again at the same start drops nothing more.
        r.trim(4_000_000);
        assert_eq!(held(&r).len(), 4);
    }
}
