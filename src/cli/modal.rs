//! `rigscope identify --modal`: the impact-hammer test of thesis Fig
//! 3.6-3.7. This file loads the recording, hands it to
//! `rigscope::identify::modal` (the policy: channels, slice, checks, the
//! method, the band and the warnings) and prints the report as JSON or a
//! table. No model, no fit.

use super::frf::sig;
use super::identify::{Format, IdentifyArgs, load};
use super::recordings::open_recording;
use anyhow::{Context, Result};
use rigscope::identify::modal::{self, ModalAnalysis, ModalRequest};
use rigscope::identify::nonparam::{FrfEstimate, ModalPeak};
use rigscope::recording::{ChannelInfo, Slice};
use std::fmt::Write as _;
use std::path::Path;

pub(super) fn run(args: &IdentifyArgs) -> Result<()> {
    let rig = args.rig.load()?;
    let mut request = ModalRequest {
        input: args.input.clone(),
        outputs: args.output.clone(),
        from_s: args.from_s,
        to_s: args.to_s,
        t0_ns: None,
        from_hz: args.from_hz,
        to_hz: args.to_hz,
    };
    let (groups, blocks) = if args.file.extension().and_then(|e| e.to_str()) == Some("mcap") {
        // Only the hammer's group, only the chunks of the slice.
        let rec = open_recording(&args.file)?;
        let groups = rec.groups().to_vec();
        let g = modal::input_group(&groups, &request)
            .with_context(|| format!("{}", args.file.display()))?;
        let slice = Slice {
            from_s: args.from_s,
            to_s: args.to_s,
        };
        let read = rec
            .read_group_slice(g as u16, slice)
            .with_context(|| format!("reading {}", args.file.display()))?;
        request.t0_ns = read.t0_ns;
        (groups, read.blocks)
    } else {
        load(&args.file, &rig)?
    };
    let a = modal::analyse(&groups, &blocks, &request)
        .with_context(|| format!("{}", args.file.display()))?;
    match args.format {
        Format::Json => println!("{}", serde_json::to_string_pretty(&a.report)?),
        Format::Table | Format::Csv => print!("{}", table(&rig.name, &args.file, &a)),
    }
    Ok(())
}

fn table(rig: &str, file: &Path, a: &ModalAnalysis) -> String {
    let (input, r) = (&a.input, &a.report);
    let (frfs, modes): (&[FrfEstimate], &[Vec<ModalPeak>]) = (&a.frfs, &a.modes);
    let outputs: Vec<&ChannelInfo> = a.outputs.iter().collect();
    let (from_hz, to_hz) = (r.from_hz, r.to_hz);
    let mut s = String::new();
    let what = match r.method {
        "impact" => format!("{} hits", r.averages),
        _ => format!("{} Welch segments", r.averages),
    };
    let _ = writeln!(
        s,
        "{rig}: modal analysis of {}: {} ({}, {}) in, {what} at {:.1} Hz, resolution {} Hz \
         (FFT grid {} Hz), resonances searched from {} to {} Hz",
        file.display(),
        input.name,
        input.quantity,
        input.unit,
        r.rate_hz,
        sig(r.resolution_hz),
        sig(frfs[0].resolution_hz()),
        sig(from_hz),
        sig(to_hz),
    );
    for (ch, m) in outputs.iter().zip(modes) {
        let _ = writeln!(
            s,
            "\n{} ({}, |H| in {} per {})",
            ch.name, ch.quantity, ch.unit, input.unit
        );
        if m.is_empty() {
            let _ = writeln!(
                s,
                "  no resonance with coherence >= 0.5 between {from_hz} and {to_hz} Hz"
            );
            continue;
        }
        let _ = writeln!(
            s,
            "  {:>12} {:>12} {:>14} {:>10} {:>12}",
            "f_n (Hz)", "loss factor", "damping ratio", "coherence", "|H|"
        );
        for p in m {
            let _ = writeln!(
                s,
                "  {:>12.3} {:>12} {:>14} {:>10.3} {:>12}",
                p.freq_hz,
                opt(p.loss_factor),
                opt(p.damping_ratio),
                p.coherence,
                sig(p.magnitude)
            );
        }
    }
    for w in &r.warnings {
        let _ = writeln!(s, "warning: {w}");
    }
    s
}

/// A figure, or "-" where the half-power points were not found.
fn opt(v: f64) -> String {
    if v.is_finite() {
        format!("{v:.4}")
    } else {
        "-".into()
    }
}
