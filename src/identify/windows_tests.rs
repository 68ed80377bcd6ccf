//! Windowed fits: a parameter step recovered window by window (release
//! only: real fits), and the window bookkeeping (gaps, short windows, the
//! temperature mean, the end of the data) on data too short to fit.

use super::*;
use crate::identify::synth::{self, Recipe};
use crate::identify::{BaseInput, display_name};
use crate::recording::ChannelInfo;

fn thesis() -> Rig {
    Rig::parse(
        include_str!("../../rigs/thesis-2dof-halbach.toml"),
        "thesis-2dof-halbach.toml",
        &[],
    )
    .expect("rig")
}

const THREE: [&str; 3] = ["voltage", "top_acceleration", "bottom_acceleration"];

fn fit_groups() -> Vec<ChannelGroup> {
    vec![ChannelGroup {
        name: "sim".into(),
        channels: vec![
            ChannelInfo::new("zb", "base_displacement", "m"),
            ChannelInfo::new("u", "voltage", "V"),
            ChannelInfo::new("a_top", "top_acceleration", "m/s^2"),
            ChannelInfo::new("a_bottom", "bottom_acceleration", "m/s^2"),
        ],
    }]
}

fn run_all(windows: &mut Windows, blocks: &[SampleBlock]) -> Vec<WindowFit> {
    let mut out = Vec::new();
    for b in blocks {
        windows.push(b);
        while let Some(w) = windows.next_window() {
            out.push(w);
        }
    }
    windows.end();
    while let Some(w) = windows.next_window() {
        out.push(w);
    }
    out
}

#[test]
#[cfg_attr(debug_assertions, ignore = "numeric: run with cargo test --release")]
fn each_window_recovers_its_half_of_a_bl_step() {
    let rig = thesis();
    let bl = [2.8, 3.4];
    let mut blocks = Vec::new();
    let mut shift_ns = 0;
    for (half, &value) in bl.iter().enumerate() {
        let truth = rig.with_value("harvester.bl_tm", value).expect("bl");
        let mut d = synth::dataset(
            &truth,
            &Recipe {
                excitation: &format!("random:from_hz=1,to_hz=40,rms_m=0.001,seed={half}"),
                duration_s: 10.0,
                skip_s: 0.0,
                rate_hz: 2000.0,
                input_kind: BaseInput::Displacement,
                quantities: &THREE,
                noise: 0.01,
                seed: 10 + half as u64,
            },
        );
        d.t0_ns = shift_ns;
        shift_ns = d.time_ns(d.samples());
        blocks.extend(synth::blocks(&d, 1000));
    }
    let groups = fit_groups();
    let plan = FitChannels::find(&rig, &groups).expect("plan");
    let ss = crate::model::Model::from_rig(&rig).expect("model").ss;
    let options = Options::default();
    let span = WindowSpan {
        window_ns: 10_000_000_000,
        step_ns: 10_000_000_000,
        from_ns: 0,
        to_ns: None,
    };
    let mut windows = Windows::new(&rig, &ss, &plan, &options, &groups, span, 0);
    let fits = run_all(&mut windows, &blocks);
    assert_eq!(fits.len(), 2, "{fits:?}");
    assert_eq!(
        fits.iter().map(|w| w.warm_start).collect::<Vec<_>>(),
        [false, true]
    );
    let name = display_name("harvester.bl_tm");
    let mut intervals = Vec::new();
    for (w, truth) in fits.iter().zip(bl) {
        let r = w.result.as_ref().expect("fitted");
        let p = r.parameter(&name).expect("bl");
        assert!(
            p.ci95[0] <= truth && truth <= p.ci95[1],
            "window {}-{} s: {name} {} [{}, {}], truth {truth}",
            w.from_s,
            w.to_s,
            p.value,
            p.ci95[0],
            p.ci95[1]
        );
        assert_eq!(w.samples, 20_000);
        intervals.push(p.ci95);
    }
    assert!(intervals[0][1] < intervals[1][0], "{intervals:?}");
    assert_eq!((fits[1].from_s, fits[1].to_s), (10.0, 20.0));
    // Cold starts: the second window's fit is the one it gets alone (a
    // span from 10 s), not the warm refit.
    let mut cold = Windows::new(&rig, &ss, &plan, &options, &groups, span, 0).cold_starts();
    let cold = run_all(&mut cold, &blocks);
    assert!(cold.iter().all(|w| !w.warm_start), "{cold:?}");
    let alone = WindowSpan {
        from_ns: 10_000_000_000,
        ..span
    };
    let mut alone = Windows::new(&rig, &ss, &plan, &options, &groups, alone, 0);
    let alone = run_all(&mut alone, &blocks);
    assert_eq!(cold[1].result, alone[0].result);
    assert_ne!(
        cold[1].result, fits[1].result,
        "the warm refit is another fit"
    );
}

/// 1 kHz rows of (base, voltage, temperature = row time in ms).
fn short_blocks(times_ms: &[i64]) -> Vec<SampleBlock> {
    times_ms
        .chunks(4)
        .map(|ts| {
            let mut b = SampleBlock::new(0, 0, 0);
            for &t in ts {
                b.push_row(t * 1_000_000, &[0.001 * t as f64, 0.5, t as f64]);
            }
            b
        })
        .collect()
}

/// Windows of `span` over the short (base, voltage, temperature) rows at
/// `times_ms`: the windows, the temperature channel found, the stub left
/// out.
fn short_run(
    times_ms: &[i64],
    span: WindowSpan,
) -> (Vec<WindowFit>, Option<String>, Option<LeftOut>) {
    let rig = thesis();
    let groups = vec![ChannelGroup {
        name: "daq".into(),
        channels: vec![
            ChannelInfo::new("zb", "base_displacement", "m"),
            ChannelInfo::new("u", "voltage", "V"),
            ChannelInfo::new("coil", "temperature", "C"),
        ],
    }];
    let plan = FitChannels::find(&rig, &groups).expect("plan");
    let ss = crate::model::Model::from_rig(&rig).expect("model").ss;
    let options = Options::default();
    let mut windows = Windows::new(&rig, &ss, &plan, &options, &groups, span, 0);
    let found = windows.temperature_channel().map(|t| t.name.clone());
    let fits = run_all(&mut windows, &short_blocks(times_ms));
    (fits, found, windows.left_out().cloned())
}

fn means(fits: &[WindowFit]) -> Vec<Option<f64>> {
    fits.iter()
        .map(|w| w.temperature.as_ref().and_then(|t| t.mean))
        .collect()
}

#[test]
fn gaps_and_short_windows_are_reported_not_skipped() {
    // 10 ms windows every 10 ms; samples at 0-9 ms, none in 10-29 ms,
    // samples at 30-36 ms, and the data end there.
    let times: Vec<i64> = (0..10).chain(30..37).collect();
    let span = WindowSpan {
        window_ns: 10_000_000,
        step_ns: 10_000_000,
        from_ns: 0,
        to_ns: None,
    };
    let (fits, found, left_out) = short_run(&times, span);
    assert_eq!(found.as_deref(), Some("coil"));
    let got: Vec<(f64, f64, usize, Option<String>)> = fits
        .iter()
        .map(|w| {
            let e = w.result.as_ref().err().map(|e| e.to_string());
            (w.from_s, w.to_s, w.samples, e)
        })
        .collect();
    let err = |e: WindowError| Some(e.to_string());
    assert_eq!(
        got,
        vec![
            (0.0, 0.01, 10, err(WindowError::TooFew { samples: 10 })),
            (0.01, 0.02, 0, err(WindowError::NoSamples)),
            (0.02, 0.03, 0, err(WindowError::NoSamples)),
            (0.03, 0.04, 7, err(WindowError::TooFew { samples: 7 })),
        ]
    );
    assert_eq!(means(&fits), vec![Some(4.5), None, None, Some(33.0)]);
    assert_eq!(left_out, None);
    // Data ending 4 ms into the last 10 ms window: left out, and said.
    let (fits, _, left_out) = short_run(&times[..14], span);
    assert_eq!(fits.len(), 3);
    let left = left_out.expect("left out");
    assert_eq!((left.from_s, left.samples), (0.03, 4));
    assert!((left.duration_s - 0.003).abs() < 1e-12, "{left:?}");
    assert!(fits.iter().all(|w| !w.warm_start));
}

#[test]
fn overlapping_windows_and_a_span_keep_their_samples() {
    // 8 ms windows every 4 ms over 2-14 ms of 0-19 ms of data.
    let span = WindowSpan {
        window_ns: 8_000_000,
        step_ns: 4_000_000,
        from_ns: 2_000_000,
        to_ns: Some(14_000_000),
    };
    let times: Vec<i64> = (0..20).collect();
    let (fits, _, _) = short_run(&times, span);
    let got: Vec<(f64, f64, usize)> = fits.iter().map(|w| (w.from_s, w.to_s, w.samples)).collect();
    assert_eq!(
        got,
        vec![(0.002, 0.01, 8), (0.006, 0.014, 8), (0.01, 0.014, 4)]
    );
    assert_eq!(means(&fits), vec![Some(5.5), Some(9.5), Some(11.5)]);
}

#[test]
fn the_temperature_channel_is_found_by_quantity_then_unit_then_name() {
    let group = |chs: &[(&str, &str, &str)]| ChannelGroup {
        name: "g".into(),
        channels: chs
            .iter()
            .map(|(n, q, u)| ChannelInfo::new(n, q, u))
            .collect(),
    };
    let by_name = group(&[
        ("strut_temp", "other", "x"),
        ("zb", "base_displacement", "m"),
    ]);
    let by_unit = group(&[("t1", "other", "degC"), ("strut_temp", "other", "x")]);
    let by_quantity = group(&[("t1", "other", "degC"), ("coil", "temperature", "C")]);
    let none = group(&[("zb", "base_displacement", "m")]);
    let found = |gs: Vec<ChannelGroup>| TemperatureChannel::find(&gs, 0).map(|t| (t.group, t.name));
    assert_eq!(found(vec![by_name.clone()]), Some((0, "strut_temp".into())));
    assert_eq!(found(vec![by_unit]), Some((0, "t1".into())));
    assert_eq!(
        found(vec![none.clone(), by_quantity]),
        Some((1, "coil".into()))
    );
    assert_eq!(found(vec![none]), None);
}

#[test]
fn a_failed_window_prints_null_estimates_and_its_reason() {
    let w = WindowFit {
        from_s: 60.0,
        to_s: 120.0,
        samples: 0,
        segments: 0,
        warm_start: false,
        temperature: None,
        result: Err(WindowError::NoSamples),
    };
    let v = serde_json::to_value(&w).expect("json");
    assert_eq!(v["from_s"], 60.0);
    assert!(v["parameters"].is_null() && v["fit"].is_null());
    assert!(v["error"].as_str().unwrap().contains("no samples"), "{v}");
    let names = vec!["bl_tm".to_string(), "c1_ns_per_m".to_string()];
    let header = csv_header(&names, false);
    let row = csv_row(&w, &names, false);
    assert_eq!(header.split(',').count(), row.split(',').count(), "{row}");
    assert!(row.starts_with("60,120,0,,,"), "{row}");
    assert!(row.ends_with("false,no samples in the window (a gap in the recording)"));
}
