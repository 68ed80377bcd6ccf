//! `rigscope info`: a summary of a recording from its bytes: per channel
//! quantity, unit, sample count, rate, time span and gaps; drop events; the
//! rig; and whether the file is complete. It reads leniently, so a file cut
//! short still gets a summary of what it holds, with a note that
//! `rigscope recover` can rebuild it. A complete file is summarised from
//! its summary section and metadata alone (see [`recording_info_from`]).
//! It prints nothing itself: the CLI shows [`RecordingInfo`] through
//! `Display` or as JSON.

use std::collections::BTreeMap;
use std::fmt;
use std::io::{Read, Seek, SeekFrom};

use serde::Serialize;

use super::error::RecordingError;
use super::mcap_read::{Assembler, Decoded, parse_groups, parse_meta};
use super::mcap_write::META_IDENTIFICATION;
use super::sample::ChannelGroup;
use super::scan;
use super::stats::{GroupTotals, META_STATS, Tally, Totals};
use super::stream::RecordingReader;

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ChannelSummary {
    pub name: String,
    pub quantity: String,
    pub unit: String,
    pub samples: u64,
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct GroupSummary {
    pub name: String,
    pub topic: String,
    /// Sample rows (each row holds one sample of every channel).
    pub rows: u64,
    pub first_time_ns: Option<i64>,
    pub last_time_ns: Option<i64>,
    /// Which clock the sample times (and the table's `first_s`, `last_s`)
    /// are on: [`CLOCK_UNIX`] or [`CLOCK_SOURCE`]; `None` without rows.
    pub clock: Option<String>,
    /// The first sample's UTC time, when the clock is [`CLOCK_UNIX`].
    pub start_utc: Option<String>,
    pub duration_s: f64,
    /// Rows per second over the span, `None` with fewer than two rows.
    pub mean_rate_hz: Option<f64>,
    pub median_step_ns: Option<i64>,
    /// Time steps longer than 1.5 times the median step.
    pub gaps: u64,
    pub longest_step_ns: Option<i64>,
    /// Samples reported dropped by `Drop` events for this group.
    pub dropped_samples: u64,
    pub channels: Vec<ChannelSummary>,
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct RecordingInfo {
    pub rig_name: String,
    pub rigscope_version: String,
    pub command_line: Vec<String>,
    /// The `--set key=value` overrides the recording was made with (already
    /// written into its stored rig); empty without any.
    pub overrides: Vec<String>,
    pub start_time_ns: i64,
    pub bytes: u64,
    pub chunks: u64,
    /// The file has a valid data end, summary, footer and end magic.
    pub complete: bool,
    /// For an incomplete file: what stopped the reader.
    pub incomplete_reason: Option<String>,
    pub groups: Vec<GroupSummary>,
    pub events: u64,
    pub drop_events: u64,
    /// Sum of `count` over all `Drop` events.
    pub dropped_samples: u64,
    /// A live identification's record (`rigscope.identification`), its
    /// JSON values parsed.
    pub identification: Option<serde_json::Map<String, serde_json::Value>>,
}

/// Summarises a recording held in memory; see [`recording_info_from`].
pub fn recording_info(bytes: &[u8]) -> Result<RecordingInfo, RecordingError> {
    recording_info_from(std::io::Cursor::new(bytes))
}

/// Summarises a recording, complete or not. Errors only for bytes that are
/// not a rigscope recording at all (bad magic, no rigscope metadata), or
/// when reading fails.
///
/// A complete file written by this rigscope costs the footer, the summary
/// section, the metadata records and the rig attachment, whatever its
/// length: the writer stores the totals (`rigscope.stats`). A file without
/// them (older rigscope, `recover`ed, cut short) is read in one streaming
/// pass, a chunk at a time.
pub fn recording_info_from<R: Read + Seek>(mut r: R) -> Result<RecordingInfo, RecordingError> {
    if let Ok(reader) = RecordingReader::open(&mut r)
        && let Some(info) = from_index(&reader)
    {
        return Ok(info);
    }
    r.seek(SeekFrom::Start(0))
        .map_err(|e| RecordingError::Read {
            offset: 0,
            source: e,
        })?;
    let mut tally = Tally::default();
    let mut asm = Assembler::new(|d| {
        match d {
            Decoded::Block(b) => tally.block(&b),
            Decoded::Event(e) => tally.event(&e),
        }
        Ok(())
    });
    let walk = scan::walk(r, scan::Mode::Strict, &mut asm)?;
    if walk.good_end <= 8
        && let Some(stop) = walk.stop
    {
        return Err(stop);
    }
    let meta = parse_meta(&asm.metadata, asm.rig_toml.take())?;
    let groups = parse_groups(&asm.metadata)?;
    let identification = identification(&asm.metadata);
    let bytes = walk.file_len;
    drop(asm);
    let totals = tally.totals(groups.len());
    Ok(summarise(
        meta,
        &groups,
        totals,
        identification,
        Layout {
            bytes,
            chunks: walk.chunks,
            complete: walk.complete,
            incomplete_reason: walk.stop.map(|e| e.to_string()),
        },
    ))
}

/// The cheap summary, when the file is complete and carries the totals.
fn from_index<R: Read + Seek>(reader: &RecordingReader<R>) -> Option<RecordingInfo> {
    let index = reader.index();
    if !index.from_summary || !index.data_end {
        return None;
    }
    let totals = Totals::from_metadata(reader.metadata().get(META_STATS)?)?;
    if totals.groups.len() != reader.groups().len() {
        return None;
    }
    Some(summarise(
        reader.meta().clone(),
        reader.groups(),
        totals,
        identification(reader.metadata()),
        Layout {
            bytes: reader.file_len(),
            chunks: index.chunks.len() as u64,
            complete: true,
            incomplete_reason: None,
        },
    ))
}

fn identification(
    metadata: &BTreeMap<String, BTreeMap<String, String>>,
) -> Option<serde_json::Map<String, serde_json::Value>> {
    metadata.get(META_IDENTIFICATION).map(|m| {
        m.iter()
            .map(|(k, v)| {
                let value = serde_json::from_str(v).unwrap_or(serde_json::Value::String(v.clone()));
                (k.clone(), value)
            })
            .collect()
    })
}

struct Layout {
    bytes: u64,
    chunks: u64,
    complete: bool,
    incomplete_reason: Option<String>,
}

fn summarise(
    meta: super::mcap_write::RecordingMeta,
    groups: &[ChannelGroup],
    totals: Totals,
    identification: Option<serde_json::Map<String, serde_json::Value>>,
    layout: Layout,
) -> RecordingInfo {
    let summaries = groups
        .iter()
        .zip(&totals.groups)
        .enumerate()
        .map(|(i, (g, t))| {
            let dropped = totals
                .dropped_by_group
                .get(&(i as u16))
                .copied()
                .unwrap_or(0);
            group_summary(g, t, dropped)
        })
        .collect();
    RecordingInfo {
        overrides: overrides(&meta.extra),
        rig_name: meta.rig_name,
        rigscope_version: meta.rigscope_version,
        command_line: meta.command_line,
        start_time_ns: meta.start_time_ns,
        bytes: layout.bytes,
        chunks: layout.chunks,
        complete: layout.complete,
        incomplete_reason: layout.incomplete_reason,
        groups: summaries,
        events: totals.events,
        drop_events: totals.drop_events,
        dropped_samples: totals.dropped_samples,
        identification,
    }
}

/// The overrides listed in a recording's metadata: `extra.overrides_json`,
/// else the older space-joined `extra.overrides` (split at spaces, which
/// a value with spaces in it does not survive).
fn overrides(extra: &BTreeMap<String, String>) -> Vec<String> {
    if let Some(list) = extra
        .get("overrides_json")
        .and_then(|j| serde_json::from_str::<Vec<String>>(j).ok())
    {
        return list;
    }
    extra.get("overrides").map_or_else(Vec::new, |s| {
        s.split_whitespace().map(str::to_string).collect()
    })
}

/// Sample times are Unix-epoch nanoseconds (hardware sources stamp rows
/// with the host clock).
pub const CLOCK_UNIX: &str = "unix";
/// Sample times count from the source's own zero (the simulator, a file
/// whose time column starts near 0): not a wall time.
pub const CLOCK_SOURCE: &str = "source";

/// Times from 1980 on are taken as Unix-epoch; no source's own clock runs
/// for ten years, and no recording predates 1980.
const UNIX_FROM_NS: i64 = 315_532_800 * 1_000_000_000;

/// The clock of a group whose first sample is at `first_ns`.
fn clock_of(first_ns: i64) -> &'static str {
    if first_ns >= UNIX_FROM_NS {
        CLOCK_UNIX
    } else {
        CLOCK_SOURCE
    }
}

fn group_summary(g: &ChannelGroup, s: &GroupTotals, dropped: u64) -> GroupSummary {
    let span_ns = match (s.first_time_ns, s.last_time_ns) {
        (Some(a), Some(b)) => b.saturating_sub(a),
        _ => 0,
    };
    let duration_s = span_ns as f64 * 1e-9;
    GroupSummary {
        name: g.name.clone(),
        topic: super::mcap_write::group_topic(&g.name),
        rows: s.rows,
        first_time_ns: s.first_time_ns,
        last_time_ns: s.last_time_ns,
        clock: s.first_time_ns.map(|t| clock_of(t).to_string()),
        start_utc: s
            .first_time_ns
            .filter(|&t| clock_of(t) == CLOCK_UNIX)
            .map(utc),
        duration_s,
        mean_rate_hz: (s.rows >= 2 && span_ns > 0).then(|| (s.rows - 1) as f64 / duration_s),
        median_step_ns: s.median_step_ns,
        gaps: s.gaps,
        longest_step_ns: s.longest_step_ns,
        dropped_samples: dropped,
        channels: g
            .channels
            .iter()
            .map(|c| ChannelSummary {
                name: c.name.clone(),
                quantity: c.quantity.clone(),
                unit: c.unit.clone(),
                samples: s.rows,
            })
            .collect(),
    }
}

/// `YYYY-MM-DDTHH:MM:SS.fffZ` for ns since the Unix epoch (proleptic
/// Gregorian; H. Hinnant's `civil_from_days`).
pub fn utc(t_ns: i64) -> String {
    let secs = t_ns.div_euclid(1_000_000_000);
    let ms = t_ns.rem_euclid(1_000_000_000) / 1_000_000;
    let (days, sod) = (secs.div_euclid(86_400), secs.rem_euclid(86_400));
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    let (h, mi, s) = (sod / 3600, sod / 60 % 60, sod % 60);
    format!("{y:04}-{m:02}-{d:02}T{h:02}:{mi:02}:{s:02}.{ms:03}Z")
}

fn seconds(t: Option<i64>) -> String {
    t.map_or("-".into(), |t| format!("{:.6}", t as f64 * 1e-9))
}

impl fmt::Display for RecordingInfo {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(f, "rig:       {}", self.rig_name)?;
        writeln!(
            f,
            "recorded:  {} by rigscope {}",
            utc(self.start_time_ns),
            self.rigscope_version
        )?;
        writeln!(f, "command:   {}", self.command_line.join(" "))?;
        for (i, o) in self.overrides.iter().enumerate() {
            let label = if i == 0 { "set:" } else { "" };
            writeln!(f, "{label:<10} --set {o}")?;
        }
        for g in &self.groups {
            write_clock(f, g)?;
        }
        if self.complete {
            writeln!(
                f,
                "file:      complete, {} bytes, {} chunks",
                self.bytes, self.chunks
            )?;
        } else {
            writeln!(
                f,
                "file:      INCOMPLETE ({} bytes, {} whole chunks): {}\n           \
                 `rigscope recover` can rebuild a complete file from it",
                self.bytes,
                self.chunks,
                self.incomplete_reason.as_deref().unwrap_or("no summary")
            )?;
        }
        let name_w = self
            .groups
            .iter()
            .flat_map(|g| {
                g.channels
                    .iter()
                    .map(move |c| g.name.len() + 1 + c.name.len())
            })
            .max()
            .unwrap_or(7)
            .max(7);
        let qty_w = self
            .groups
            .iter()
            .flat_map(|g| g.channels.iter().map(|c| c.quantity.len()))
            .max()
            .unwrap_or(8)
            .max(8);
        writeln!(
            f,
            "{:<name_w$} {:<qty_w$} {:<8} {:>10} {:>11} {:>12} {:>12} {:>10} {:>5}",
            "channel",
            "quantity",
            "unit",
            "samples",
            "rate_hz",
            "first_s",
            "last_s",
            "span_s",
            "gaps"
        )?;
        for g in &self.groups {
            let rate = g.mean_rate_hz.map_or("-".into(), |r| format!("{r:.3}"));
            for c in &g.channels {
                writeln!(
                    f,
                    "{:<name_w$} {:<qty_w$} {:<8} {:>10} {:>11} {:>12} {:>12} {:>10.3} {:>5}",
                    format!("{}/{}", g.name, c.name),
                    c.quantity,
                    c.unit,
                    c.samples,
                    rate,
                    seconds(g.first_time_ns),
                    seconds(g.last_time_ns),
                    g.duration_s,
                    g.gaps
                )?;
            }
        }
        write!(
            f,
            "events:    {} ({} drop events, {} samples dropped)",
            self.events, self.drop_events, self.dropped_samples
        )?;
        if let Some(id) = &self.identification {
            write_identification(f, id)?;
        }
        Ok(())
    }
}

/// Which clock `first_s` and `last_s` of group `g` are on, and its UTC
/// start where there is one.
fn write_clock(f: &mut fmt::Formatter<'_>, g: &GroupSummary) -> fmt::Result {
    match (g.clock.as_deref(), &g.start_utc) {
        (Some(CLOCK_UNIX), Some(start)) => writeln!(
            f,
            "clock:     {}: first_s/last_s are Unix-epoch seconds; first sample at {start} (UTC)",
            g.name
        ),
        (Some(_), _) => writeln!(
            f,
            "clock:     {}: first_s/last_s are seconds on the source's own clock \
             (from its zero, not a wall time)",
            g.name
        ),
        (None, _) => Ok(()),
    }
}

fn sig(v: f64) -> String {
    crate::format::sig(v, 5)
}

/// The live identification's final estimate, one line per parameter.
fn write_identification(
    f: &mut fmt::Formatter<'_>,
    id: &serde_json::Map<String, serde_json::Value>,
) -> fmt::Result {
    let window = id
        .get("final_window_s")
        .and_then(|w| w.as_array())
        .map(|w| w.iter().filter_map(|x| x.as_f64()).collect::<Vec<_>>())
        .filter(|w| w.len() == 2)
        .map_or(String::new(), |w| {
            format!(" (window {:.1}-{:.1} s)", w[0], w[1])
        });
    write!(f, "\nidentified live{window}:")?;
    let params = id
        .get("final")
        .and_then(|v| v.get("parameters"))
        .and_then(|p| p.as_object());
    let Some(params) = params else {
        return write!(f, " no estimate");
    };
    for (key, p) in params {
        let num = |k: &str| p.get(k).and_then(|v| v.as_f64());
        let ci = p.get("ci95").and_then(|c| c.as_array());
        let lo = ci.and_then(|c| c.first()).and_then(|v| v.as_f64());
        let hi = ci.and_then(|c| c.get(1)).and_then(|v| v.as_f64());
        match (num("value"), lo, hi) {
            (Some(v), Some(lo), Some(hi)) => write!(
                f,
                "\n  {key:<22} {:>12}  95 % {}",
                sig(v),
                crate::format::interval(lo, hi, 5)
            )?,
            (Some(v), _, _) => write!(f, "\n  {key:<22} {:>12}  not identifiable", sig(v))?,
            _ => write!(f, "\n  {key:<22} -")?,
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::recording::mcap_write::RecordingOptions;
    use crate::recording::testutil;

    #[test]
    fn summary_counts_rows_rate_gaps_and_drops() {
        let mut blocks = testutil::sim_blocks(1.0, 10, 0);
        // A 5 ms hole: one gap of six periods.
        for b in &mut blocks[50..] {
            b.t_source_ns.iter_mut().for_each(|t| *t += 5_000_000);
        }
        let bytes = testutil::write(&blocks, &testutil::events(), RecordingOptions::default());
        let info = recording_info(&bytes).unwrap();
        assert!(info.complete);
        assert_eq!(info.rig_name, "quarter");
        let sim = &info.groups[0];
        assert_eq!(sim.rows, 1000);
        assert_eq!(sim.channels.len(), 3);
        assert_eq!(sim.channels[1].quantity, "top_acceleration");
        assert_eq!(sim.median_step_ns, Some(1_000_000));
        assert_eq!(sim.gaps, 1);
        assert_eq!(sim.longest_step_ns, Some(6_000_000));
        assert_eq!(sim.last_time_ns, Some(1_004_000_000));
        let rate = sim.mean_rate_hz.unwrap();
        assert!((rate - 999.0 / 1.004).abs() < 1e-9, "{rate}");
        assert_eq!(info.groups[1].rows, 0);
        assert_eq!(info.groups[1].dropped_samples, 10);
        assert_eq!(
            (info.events, info.drop_events, info.dropped_samples),
            (2, 1, 10)
        );

        let text = info.to_string();
        assert!(text.contains("sim/a_top"), "{text}");
        assert!(text.contains("2023-11-14T22:13:20.123Z"), "{text}");
        let json = serde_json::to_value(&info).unwrap();
        assert_eq!(json["groups"][0]["gaps"], 1);
    }

    #[test]
    fn truncated_file_is_summarised_as_incomplete() {
        let blocks = testutil::sim_blocks(1.0, 10, 0);
        let options = RecordingOptions {
            chunk_interval_ns: 10_000_000,
            ..Default::default()
        };
        let bytes = testutil::write(&blocks, &[], options);
        let info = recording_info(&bytes[..bytes.len() * 2 / 3]).unwrap();
        assert!(!info.complete);
        assert!(info.groups[0].rows > 100 && info.groups[0].rows < 1000);
        assert!(info.to_string().contains("rigscope recover"));
    }

    #[test]
    fn the_clock_of_first_s_is_named_with_a_utc_start() {
        // The simulator's times start at 0; a host-stamped source's are
        // Unix-epoch.
        let sim = recording_info(&testutil::write(
            &testutil::sim_blocks(0.1, 10, 0),
            &[],
            RecordingOptions::default(),
        ))
        .unwrap();
        let g = &sim.groups[0];
        assert_eq!(g.clock.as_deref(), Some(CLOCK_SOURCE));
        assert_eq!(g.start_utc, None);
        let text = sim.to_string();
        assert!(
            text.contains("clock:     sim: first_s/last_s are seconds on the source's own clock"),
            "{text}"
        );
        let epoch = 1_700_000_000_123_000_000;
        let blocks = testutil::sim_blocks(0.1, 10, epoch);
        let host =
            recording_info(&testutil::write(&blocks, &[], RecordingOptions::default())).unwrap();
        let g = &host.groups[0];
        assert_eq!(g.clock.as_deref(), Some(CLOCK_UNIX));
        assert_eq!(g.start_utc.as_deref(), Some("2023-11-14T22:13:20.123Z"));
        let text = host.to_string();
        assert!(
            text.contains(
                "clock:     sim: first_s/last_s are Unix-epoch seconds; \
                 first sample at 2023-11-14T22:13:20.123Z (UTC)"
            ),
            "{text}"
        );
        let json = serde_json::to_value(&host).unwrap();
        assert_eq!(json["groups"][0]["clock"], "unix");
        assert_eq!(json["groups"][0]["start_utc"], "2023-11-14T22:13:20.123Z");
    }

    /// A file still being written ends in a chunk whose length field is the
    /// writer's placeholder (all ones): that is said, not printed as a
    /// byte count, and the library does not advise `recover`.
    #[test]
    fn an_unwritten_chunk_length_is_named_not_counted() {
        let options = RecordingOptions {
            chunk_interval_ns: 10_000_000,
            ..Default::default()
        };
        let mut bytes = testutil::write(&testutil::sim_blocks(0.2, 10, 0), &[], options);
        testutil::cut_inside_chunk_being_written(&mut bytes, 3);
        let info = recording_info(&bytes).unwrap();
        assert!(!info.complete);
        let reason = info.incomplete_reason.unwrap();
        assert!(reason.contains("impossible length field"), "{reason}");
        assert!(reason.contains("never written"), "{reason}");
        assert!(!reason.contains("18446744073709551615"), "{reason}");
        assert!(!reason.contains("rigscope recover"), "{reason}");
    }

    #[test]
    fn utc_formats_known_instants() {
        assert_eq!(utc(0), "1970-01-01T00:00:00.000Z");
        assert_eq!(utc(951_782_400_000_000_000), "2000-02-29T00:00:00.000Z");
        assert_eq!(utc(-1_000_000), "1969-12-31T23:59:59.999Z");
    }
}
