//! `rigscope report` of impact (hammer) tests: recordings with a hammer
//! force channel and no base motion. Reads each recording's hammer group
//! (the drops counted), hands it to `identify::modal` and
//! `analysis::impact`, and leaves the writing to `report`. No fit: an
//! impact test has no base motion to drive the model with.

use super::report::ReportArgs;
use anyhow::{Context, Result, bail};
use rigscope::analysis::impact::{self, ImpactRecording};
use rigscope::analysis::quality::QualityScan;
use rigscope::analysis::report::Report;
use rigscope::identify::FitChannels;
use rigscope::identify::modal::{self, ModalAnalysis, ModalRequest};
use rigscope::model::Model;
use rigscope::recording::{ChannelGroup, EventKind, Item, SampleBlock, Window};
use rigscope::rig::Rig;
use std::collections::BTreeMap;
use std::path::Path;

/// Whether `path` is an impact test under `rig`: no base motion for a
/// fit, and a hammer force channel.
pub(super) fn applies(path: &Path, rig: &Rig) -> Result<bool> {
    let groups = if path.extension().and_then(|e| e.to_str()) == Some("mcap") {
        super::recordings::open_recording(path)?.groups().to_vec()
    } else {
        super::identify::file_source(path, rig)?.groups()
    };
    Ok(FitChannels::find(rig, &groups).is_err()
        && modal::input_group(&groups, &ModalRequest::default()).is_ok())
}

/// One impact recording as read and analysed.
struct Read {
    analysis: ModalAnalysis,
    force: Vec<f64>,
    quality: BTreeMap<String, ChannelQuality>,
}

use rigscope::analysis::ChannelQuality;

/// The report of impact recordings `args.files`.
pub(super) fn build(args: &ReportArgs, rig: &Rig) -> Result<Report> {
    if !args.fit.is_empty() {
        bail!(
            "--fit: {} is an impact test (a hammer force, no base motion): there is no \
             base-driven fit; the report without --fit gives its natural frequencies and loss \
             factors (the modal fit)",
            args.files[0].display()
        );
    }
    let model = Model::from_rig_finite(rig)?;
    let mut read = Vec::new();
    for f in &args.files {
        read.push(read_impact(f, rig).with_context(|| format!("{}", f.display()))?);
    }
    let inputs: Vec<ImpactRecording> = args
        .files
        .iter()
        .zip(&read)
        .map(|(f, r)| ImpactRecording {
            file: f.display().to_string(),
            rig_name: rig.name.clone(),
            analysis: &r.analysis,
            force: &r.force,
            load_ohm: rig.load_resistance_ohm(),
            quality: r.quality.clone(),
            model: Some(&model),
        })
        .collect();
    impact::build(&inputs).context("analysing the impact test")
}

fn read_impact(path: &Path, rig: &Rig) -> Result<Read> {
    let (groups, blocks, drops) = load(path, rig)?;
    let request = ModalRequest::default();
    let analysis = modal::analyse(&groups, &blocks, &request)?;
    let g = modal::input_group(&groups, &request)?;
    let group = &groups[g];
    let width = group.channels.len().max(1);
    let input = group
        .channels
        .iter()
        .position(|c| c.name == analysis.input.name)
        .context("the hammer channel")?;
    let mut t = Vec::new();
    let mut cols = vec![Vec::new(); width];
    for b in blocks.iter().filter(|b| usize::from(b.group) == g) {
        t.extend_from_slice(&b.t_source_ns);
        for row in b.values.chunks_exact(width) {
            for (c, v) in cols.iter_mut().zip(row) {
                c.push(*v);
            }
        }
    }
    let rate_hz = analysis.report.rate_hz;
    let wanted = std::iter::once(&analysis.input).chain(&analysis.outputs);
    let quality = wanted
        .filter_map(|ch| {
            let c = group.channels.iter().position(|x| x.name == ch.name)?;
            let mut scan = QualityScan::new(rate_hz);
            for (t, v) in t.iter().zip(&cols[c]) {
                scan.push(*t, *v);
            }
            Some((ch.name.clone(), scan.finish(drops)))
        })
        .collect();
    Ok(Read {
        force: std::mem::take(&mut cols[input]),
        analysis,
        quality,
    })
}

/// The groups, the hammer group's blocks and its drops.
fn load(path: &Path, rig: &Rig) -> Result<(Vec<ChannelGroup>, Vec<SampleBlock>, u64)> {
    if path.extension().and_then(|e| e.to_str()) != Some("mcap") {
        let (groups, blocks) = super::identify::load(path, rig)?;
        return Ok((groups, blocks, 0));
    }
    let rec = super::recordings::open_recording(path)?;
    let groups = rec.groups().to_vec();
    let g = modal::input_group(&groups, &ModalRequest::default())?;
    let (mut blocks, mut drops) = (Vec::new(), 0);
    for item in rec.read(Window::default()) {
        match item.with_context(|| format!("reading {}", path.display()))? {
            Item::Block(b) if usize::from(b.group) == g => blocks.push(b),
            Item::Event(e) if e.kind == EventKind::Drop && e.group.map(usize::from) == Some(g) => {
                drops += e.count
            }
            _ => {}
        }
    }
    Ok((groups, blocks, drops))
}
