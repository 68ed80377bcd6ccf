//! `rigscope identify --window-s`: a long recording fitted window by
//! window. An `.mcap` is streamed chunk by chunk through
//! `RecordingReader` into `identify::windows` (the policy: windows, warm
//! starts, failures), so memory is bounded by a window; other formats are
//! decoded first. This file only reads, prints rows as windows finish and
//! sets the exit status.

use super::frf::sig;
use super::identify::{Format, IdentifyArgs, load};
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
fn window_span(args: &IdentifyArgs, window_s: f64) -> Result<WindowSpan> {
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
    let mcap = file.extension().and_then(|e| e.to_str()) == Some("mcap");
    let (groups, decoded) = if mcap {
        (
            super::recordings::open_recording(file)?.groups().to_vec(),
            None,
        )
    } else {
        let (groups, blocks) = load(file, rig)?;
        (groups, Some(blocks))
    };
    let plan =
        FitChannels::find_input(rig, &groups).with_context(|| format!("{}", file.display()))?;
    let options = &plan.options(rig, options, !args.fit.is_empty());
    if plan.stage.is_some() {
        eprintln!("{}", plan.describe());
    }
    let t0 = match &decoded {
        None => super::recordings::open_recording(file)?
            .first_sample_ns(Some(plan.group as u16))
            .with_context(|| format!("reading {}", file.display()))?,
        Some(blocks) => first_sample(blocks, plan.group),
    };
    let Some(t0) = t0 else {
        bail!(
            "{}: group {} holds no samples",
            file.display(),
            groups[plan.group].name
        );
    };
    let mut windows = Windows::new(rig, &ss, &plan, options, &groups, span, t0);
    let mut printer = Printer {
        format: args.format,
        names: (options.keys.iter())
            .map(|k| parameter_name(k, options.stage))
            .collect(),
        temperature: windows.temperature_channel().map(|t| t.unit.clone()),
        json: Vec::new(),
    };
    describe(file, &groups, &plan, &windows, span);
    let mut out = std::io::stdout().lock();
    if args.format != Format::Json {
        writeln!(out, "{}", printer.header())?;
    }
    let mut tally = Tally::default();
    let mut drain = |windows: &mut Windows, out: &mut dyn std::io::Write| -> Result<()> {
        loop {
            let started = Instant::now();
            let Some(w) = windows.next_window() else {
                return Ok(());
            };
            tally.note(&w, started);
            if let Some(line) = printer.row(w) {
                writeln!(out, "{line}")?;
                out.flush()?;
            }
        }
    };
    match decoded {
        Some(blocks) => {
            for b in &blocks {
                windows.push(b);
                drain(&mut windows, &mut out)?;
            }
        }
        None => stream(file, t0, span, &mut windows, &mut |w| drain(w, &mut out))?,
    }
    windows.end();
    drain(&mut windows, &mut out)?;
    if let Some(left) = windows.left_out() {
        eprintln!(
            "the data end {} s into the window from {} s ({} samples): under half a window, left out",
            sig(left.duration_s),
            sig(left.from_s),
            left.samples
        );
    }
    if args.format == Format::Json {
        // A struct, not `json!`: keys keep their order (from_s, to_s,
        // parameters in fit order, fit, ...).
        #[derive(serde::Serialize)]
        struct Report<'a> {
            windows: &'a [WindowFit],
        }
        let report = Report {
            windows: &printer.json,
        };
        writeln!(out, "{}", serde_json::to_string_pretty(&report)?)?;
    }
    tally.conclude(file)
}

/// Streams the fit's span of an `.mcap` into `windows`, draining after
/// each block.
fn stream(
    file: &Path,
    t0: i64,
    span: WindowSpan,
    windows: &mut Windows,
    drain: &mut dyn FnMut(&mut Windows) -> Result<()>,
) -> Result<()> {
    let rec = super::recordings::open_recording(file)?;
    let window = Window {
        from_ns: Some(t0.saturating_add(span.from_ns)),
        to_ns: span.to_ns.map(|to| t0.saturating_add(to)),
    };
    for item in rec.read(window) {
        if let Item::Block(b) = item.with_context(|| format!("reading {}", file.display()))? {
            windows.push(&b);
            drain(windows)?;
        }
    }
    Ok(())
}

fn first_sample(blocks: &[SampleBlock], group: usize) -> Option<i64> {
    blocks
        .iter()
        .filter(|b| usize::from(b.group) == group)
        .filter_map(|b| b.t_source_ns.first().copied())
        .min()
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
