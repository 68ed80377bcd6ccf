//! The live fit end to end in memory: blocks of a synthesised shaker test
//! into the fit sink, the model overlay following it and a memory live
//! view; what the view and the shared record hold afterwards.

use super::*;
use crate::identify::synth::{self, Recipe};
use crate::identify::{BaseInput, DEFAULT_KEYS, display_name};
use crate::pipeline::overlay::OverlaySink;
use crate::recording::ChannelInfo;
use crate::viewer::readback::Readback;
use crate::viewer::{RerunSink, ViewerOptions, ViewerTarget};
use std::time::Instant;

const FS: f64 = 1000.0;

fn truth() -> Rig {
    Rig::parse(
        include_str!("../../rigs/thesis-2dof-halbach.toml"),
        "halbach",
        &[],
    )
    .expect("rig")
}

fn groups() -> Vec<ChannelGroup> {
    vec![ChannelGroup {
        name: "daq".into(),
        channels: vec![
            ChannelInfo::new("zb", "base_displacement", "m"),
            ChannelInfo::new("u", "voltage", "V"),
            ChannelInfo::new("a", "top_acceleration", "m/s^2"),
        ],
    }]
}

/// 16 s of broadband shaking at 1 kHz in blocks of 100 rows, 1 % noise.
fn blocks(rig: &Rig) -> Vec<SampleBlock> {
    let quantities = ["voltage", "top_acceleration"];
    let d = synth::dataset(
        rig,
        &Recipe {
            excitation: "random:from_hz=1,to_hz=40,rms_m=0.001,seed=11",
            duration_s: 16.0,
            skip_s: 0.0,
            rate_hz: FS,
            input_kind: BaseInput::Displacement,
            quantities: &quantities,
            noise: 0.01,
            seed: 11,
        },
    );
    synth::blocks(&d, 100)
}

/// Wait until the fitting thread has done every window handed to it, so
/// the test sees each window fitted (a live run may skip some).
fn settle(shared: &LiveFitShared) {
    let t = Instant::now();
    loop {
        let s = shared.state();
        if (s.stats.fits + s.stats.failures) as u64 >= s.submitted {
            return;
        }
        drop(s);
        assert!(t.elapsed().as_secs() < 60, "the fit hangs");
        std::thread::sleep(std::time::Duration::from_millis(2));
    }
}

fn rms(x: &[(i64, f64)]) -> f64 {
    (x.iter().map(|p| p.1 * p.1).sum::<f64>() / x.len().max(1) as f64).sqrt()
}

#[test]
fn estimates_stream_to_the_view_and_the_overlay_follows_them() {
    let truth = truth();
    let wrong = synth::perturbed(&truth, &DEFAULT_KEYS, &[2.0, 0.5, 3.0, 1.0 / 3.0, 1.5]);
    let groups = groups();
    let names: Vec<String> = DEFAULT_KEYS.iter().map(|k| display_name(k)).collect();
    let options = ViewerOptions {
        max_points_per_s: None,
        params: names.clone(),
        ..ViewerOptions::default()
    };
    let mut view = RerunSink::new(&groups, &ViewerTarget::Memory, &options).expect("view");
    let storage = view.memory().expect("memory sink");
    let shared = Arc::new(LiveFitShared::default());
    let live = LiveOptions::default();
    let mut fit = LiveFitSink::new(
        &wrong,
        &groups,
        live,
        Some(std::sync::Arc::new(view.handle())),
        shared.clone(),
    )
    .expect("fit sink");
    let mut overlay = OverlaySink::new(&wrong, &groups, std::sync::Arc::new(view.handle()))
        .expect("overlay")
        .follow(shared.clone());
    for b in blocks(&truth) {
        fit.write_block(&b).expect("fit");
        settle(&shared);
        overlay.write_block(&b).expect("overlay");
        view.write_block(&b).expect("view");
    }
    let summary = Box::new(fit).finish().expect("finish");
    assert!(shared.wait_done(std::time::Duration::from_secs(1)));
    Box::new(overlay).finish().expect("overlay finish");
    view.finish_view().expect("view finish");
    let r = Readback::from_msgs(storage.take());

    let s = shared.state().clone();
    // Due every 2 s of data from 2.1 s on: 2.1, 4.1, ..., 14.1, and the
    // final fit at 16 s.
    assert_eq!(s.submitted, 8, "{summary}");
    assert_eq!((s.stats.fits, s.stats.failures, s.skipped), (8, 0, 0));
    assert_eq!(s.history.len(), 8);
    let last = s.last.as_ref().expect("an estimate");
    for (name, key) in names.iter().zip(DEFAULT_KEYS) {
        let t = truth.value(key).expect("key");
        let p = last.parameter(name).expect("estimated");
        assert!(
            (p.value / t - 1.0).abs() < 0.01,
            "{name}: {} vs {t}",
            p.value
        );
        assert!(p.ci95[0] < p.value && p.value < p.ci95[1]);
        // One point per fit on each of value, lo and hi (the first window
        // may leave some parameter without a band).
        let path = |part: &str| format!("/params/{name}/{part}");
        let values = &r.series[&path("value")];
        assert_eq!(values.len(), 8, "{name}");
        assert_eq!(values.last().map(|p| p.1), Some(p.value));
        assert_eq!(r.series[&path("hi")].last().map(|p| p.1), Some(p.ci95[1]));
        assert!(r.series[&path("lo")].len() >= 7);
    }
    assert!(
        r.texts.iter().any(|(_, t)| t.starts_with("fit 0.0-2.1 s")),
        "{:?}",
        r.texts
    );
    // Before the first fit the overlay runs the wrong rig; at the end the
    // fitted one: the voltage residual drops to the noise (1 % of RMS).
    let residual = &r.series["/residual/u"];
    let signal = rms(&r.series["/signals/u"]);
    let early: Vec<_> = residual
        .iter()
        .filter(|p| p.0 < 2_000_000_000)
        .copied()
        .collect();
    let late: Vec<_> = residual
        .iter()
        .filter(|p| p.0 > 12_000_000_000)
        .copied()
        .collect();
    assert!(rms(&early) > 0.3 * signal, "{} vs {signal}", rms(&early));
    assert!(rms(&late) < 0.03 * signal, "{} vs {signal}", rms(&late));
    // Right after the first estimate (2.1 s) the overlay restarts warm on
    // the new values instead of ringing on from the wrong rig's state.
    let soon: Vec<_> = residual
        .iter()
        .filter(|p| (2_300_000_000..3_300_000_000).contains(&p.0))
        .copied()
        .collect();
    eprintln!("residual soon after the first fit: {}", rms(&soon) / signal);
    assert!(rms(&soon) < 0.1 * signal, "{} vs {signal}", rms(&soon));
    let meta = shared.metadata();
    let final_json: serde_json::Value = serde_json::from_str(&meta["final"]).expect("json");
    let bl = final_json["parameters"]["bl_tm"]["value"].as_f64();
    assert_eq!(bl, Some(last.parameter("bl_tm").expect("bl").value));
    let window: Vec<f64> = serde_json::from_str(&meta["final_window_s"]).expect("json");
    assert!((window[0] - 6.0).abs() < 1e-9 && (window[1] - 15.999).abs() < 1e-9);
}

#[test]
fn a_rig_without_base_motion_or_with_an_unknown_key_fails_at_start() {
    let rig = truth();
    let no_input = vec![ChannelGroup {
        name: "daq".into(),
        channels: vec![ChannelInfo::new("u", "voltage", "V")],
    }];
    let shared = Arc::new(LiveFitShared::default());
    let e = LiveFitSink::new(
        &rig,
        &no_input,
        LiveOptions::default(),
        None,
        shared.clone(),
    );
    assert!(
        matches!(e, Err(IdentifyError::NoBaseMotion)),
        "{:?}",
        e.err()
    );
    let mut options = LiveOptions::default();
    options.fit.keys = vec!["model.nonsense".into()];
    let e = LiveFitSink::new(&rig, &groups(), options, None, shared);
    assert!(
        matches!(e, Err(IdentifyError::UnknownKey { .. })),
        "{:?}",
        e.err()
    );
}

/// The last estimate shown of parameter `name` within `tolerance` of
/// `truth`, and drawn at `params/<path>`, one point per estimate shown.
fn assert_estimated(
    (r, s): (&Readback, &LiveFitState),
    (name, path): (&str, &str),
    (truth, tolerance): (f64, f64),
) {
    let last = s.last.as_ref().expect("an estimate shown");
    let p = last.parameter(name).expect("estimated");
    assert!(
        (p.value / truth - 1.0).abs() < tolerance,
        "{path}: {} vs {truth}",
        p.value
    );
    let values = &r.series[&format!("/params/{path}/value")];
    assert_eq!(values.len(), s.stats.shown(), "{path}");
    assert_eq!(values.last().map(|p| p.1), Some(p.value), "{path}");
}

/// Feed `blocks` through a live fit of `wrong` (panels `panels`) and a
/// memory view: the closing summary, the shared record and what the view
/// holds.
fn run_live(
    (wrong, live): (&Rig, LiveOptions),
    (groups, blocks): (&[ChannelGroup], &[SampleBlock]),
    panels: &[String],
) -> (String, Arc<LiveFitShared>, Readback) {
    let options = ViewerOptions {
        max_points_per_s: None,
        params: panels.to_vec(),
        ..ViewerOptions::default()
    };
    let mut view = RerunSink::new(groups, &ViewerTarget::Memory, &options).expect("view");
    let storage = view.memory().expect("memory sink");
    let shared = Arc::new(LiveFitShared::default());
    let handle: SharedCanvas = Arc::new(view.handle());
    let mut fit =
        LiveFitSink::new(wrong, groups, live, Some(handle), shared.clone()).expect("a live fit");
    for b in blocks {
        fit.write_block(b).expect("fit");
        view.write_block(b).expect("view");
    }
    let summary = Box::new(fit).finish().expect("finish");
    assert!(shared.wait_done(std::time::Duration::from_secs(1)));
    view.finish_view().expect("view finish");
    (summary, shared, Readback::from_msgs(storage.take()))
}

/// 20 s of the half car of `rigs/half-car-road.toml` (rear spring
/// 24 kN/m: the corners differ) on a class C road at 40 km/h, no road
/// channel: per corner its wheel and body accelerometers, travel and
/// voltage, in one group of blocks of 50 rows, 1 % noise.
fn half_car_road(truth: &Rig) -> (Vec<ChannelGroup>, Vec<SampleBlock>) {
    let quantities = ["top_acceleration", "relative_displacement", "voltage"];
    let recipe = Recipe {
        excitation: "road:class=C,speed_kmh=40,seed=4",
        duration_s: 20.0,
        skip_s: 2.0,
        rate_hz: FS,
        input_kind: BaseInput::Acceleration,
        quantities: &[],
        noise: 0.01,
        seed: 4,
    };
    let records: Vec<_> = [0, 1]
        .iter()
        .map(|&h| {
            let outputs: Vec<(&str, usize)> = quantities.iter().map(|q| (*q, h)).collect();
            synth::record(
                truth,
                &recipe,
                &synth::Channels {
                    input: ("bottom_acceleration", h),
                    outputs: &outputs,
                    pattern: crate::model::InputPattern::Road {
                        speed_m_per_s: 40.0 / 3.6,
                    },
                    input_noise: 0.0,
                },
            )
        })
        .collect();
    let names = ["a_wheel", "a_body", "travel", "v_load"];
    let units = ["m/s^2", "m/s^2", "m", "V"];
    let channels = ["front", "rear"]
        .iter()
        .zip(&records)
        .flat_map(|(corner, d)| {
            let quantities = std::iter::once("bottom_acceleration")
                .chain(d.outputs.iter().map(|o| o.quantity.as_str()));
            names
                .iter()
                .zip(quantities)
                .zip(units)
                .map(|((n, q), u)| ChannelInfo::new(&format!("{n}_{corner}"), q, u))
                .collect::<Vec<_>>()
        })
        .collect();
    let groups = vec![ChannelGroup {
        name: "car".into(),
        channels,
    }];
    let n = records[0].samples();
    let blocks = (0..n)
        .step_by(50)
        .map(|start| {
            let mut b = SampleBlock::new(0, start as u64, 0);
            for k in start..(start + 50).min(n) {
                let row: Vec<f64> = records
                    .iter()
                    .flat_map(|d| {
                        std::iter::once(d.input[k]).chain(d.outputs.iter().map(|o| o.values[k]))
                    })
                    .collect();
                b.push_row(records[0].time_ns(k), &row);
            }
            b
        })
        .collect();
    (groups, blocks)
}

#[test]
#[cfg_attr(debug_assertions, ignore = "numeric: run with cargo test --release")]
fn each_corner_of_a_road_test_is_fitted_live_and_drawn_over_its_body_response() {
    let text = include_str!("../../rigs/half-car-road.toml");
    let truth = Rig::parse(text, "half-car-road", &[])
        .expect("rig")
        .with_value("model.rear.k2_n_per_m", 24000.0)
        .expect("rear spring");
    let keys = [
        "harvester.bl_tm",
        "model.front.c2_ns_per_m",
        "model.front.k2_n_per_m",
        "model.rear.c2_ns_per_m",
        "model.rear.k2_n_per_m",
    ];
    let wrong = synth::perturbed(&truth, &keys, &[1.3, 0.7, 1.25, 1.4, 1.3]);
    let (groups, blocks) = half_car_road(&truth);
    let live = LiveOptions::default();
    let lanes = LaneFit::plan(&wrong, &groups, &live).expect("corners");
    let names: Vec<String> = lanes.iter().flat_map(LaneFit::names).collect();
    assert_eq!(
        names,
        [
            "front/bl_tm",
            "front/c2_ns_per_m",
            "front/k2_n_per_m",
            "rear/bl_tm",
            "rear/c2_ns_per_m",
            "rear/k2_n_per_m"
        ]
    );
    let (summary, shared, r) = run_live((&wrong, live), (&groups, &blocks), &names);
    let corners = shared.corners();
    assert_eq!(corners.len(), 2, "{summary}");
    for ((corner, c), h) in corners.iter().zip(0..) {
        let s = c.state().clone();
        assert_eq!(
            s.stats.failures + s.stats.fits,
            s.submitted as usize,
            "{summary}"
        );
        for key in crate::identify::stage::default_keys(&truth, h) {
            let name = crate::identify::parameter_name(&key, Some(h));
            let t = truth.value(&key).expect("key");
            // The corner's own entity path.
            let path = format!("{corner}/{name}");
            assert_estimated((&r, &s), (&name, &path), (t, 0.02));
        }
        // The fitted stage drawn over the corner's body response: by the
        // end the residual is the 1 % noise.
        let body = format!("a_body_{corner}");
        let signal = rms(&r.series[&format!("/signals/{body}")]);
        let late: Vec<_> = r.series[&format!("/residual/{body}")]
            .iter()
            .filter(|p| p.0 > 15_000_000_000)
            .copied()
            .collect();
        assert!(!late.is_empty(), "{corner}: the model is drawn to the end");
        assert!(rms(&late) < 0.03 * signal, "{} vs {signal}", rms(&late));
        assert!(
            r.texts
                .iter()
                .any(|(_, t)| t.starts_with(&format!("corner {corner}: fit "))),
            "{:?}",
            r.texts
        );
    }
    let meta = shared.metadata();
    assert_eq!(meta["corners"], r#"["front","rear"]"#);
    let rear: serde_json::Value = serde_json::from_str(&meta["rear/final"]).expect("json");
    let k2 = rear["parameters"]["k2_n_per_m"]["value"]
        .as_f64()
        .expect("k2");
    assert!((k2 / 24000.0 - 1.0).abs() < 0.02, "{k2}");
}

/// 40 s of `rigs/full-car-four-poster.toml` with every poster on its own
/// random signal (`synth::four_poster_random`, 1 % noise on the outputs)
/// at 500 Hz, as the rig's channels in one group, in blocks of 50 rows.
fn four_poster(truth: &Rig) -> (Vec<ChannelGroup>, Vec<SampleBlock>) {
    let d = synth::four_poster_random(truth, 5);
    // The rig's channel of each column: the input is wheel 0's base.
    let channel = |q: &str, h: usize| {
        let c = (truth.channels.iter())
            .find(|c| c.quantity == q && c.harvester == h)
            .expect("a rig channel");
        ChannelInfo::new(&c.name, &c.quantity, &c.unit)
    };
    let channels = std::iter::once(channel("base_displacement", 0))
        .chain(d.outputs.iter().map(|o| channel(&o.quantity, o.harvester)))
        .collect();
    let groups = vec![ChannelGroup {
        name: "posters".into(),
        channels,
    }];
    (groups, synth::blocks(&d, 50))
}

#[test]
#[cfg_attr(debug_assertions, ignore = "numeric: run with cargo test --release")]
fn a_four_poster_is_fitted_live_jointly_and_drawn_over_every_body_channel() {
    let text = include_str!("../../rigs/full-car-four-poster.toml");
    let truth = Rig::parse(text, "full-car-four-poster", &[]).expect("rig");
    let keys = crate::identify::joint::default_keys();
    let names: Vec<&str> = keys.iter().map(String::as_str).collect();
    let wrong = synth::perturbed(&truth, &names, &[1.15, 0.85, 1.2, 1.1, 0.9]);
    let (groups, blocks) = four_poster(&truth);
    let live = LiveOptions::default();
    let lanes = LaneFit::plan(&wrong, &groups, &live).expect("a joint fit");
    assert_eq!(lanes.len(), 1);
    let panels: Vec<String> = lanes.iter().flat_map(LaneFit::names).collect();
    assert_eq!(
        panels,
        [
            "bl_tm",
            "model.front.c2_ns_per_m",
            "model.front.k2_n_per_m",
            "model.rear.c2_ns_per_m",
            "model.rear.k2_n_per_m"
        ]
    );
    let wait = LiveOptions {
        when_busy: WhenBusy::Wait,
        ..live
    };
    let (summary, shared, r) = run_live((&wrong, wait), (&groups, &blocks), &panels);
    assert!(shared.corners().is_empty(), "one lane, no corners");
    let s = shared.state().clone();
    assert_eq!(
        s.stats.failures + s.stats.fits,
        s.submitted as usize,
        "{summary}"
    );
    assert_eq!(s.skipped, 0, "{summary}");
    for (key, name) in keys.iter().zip(&panels) {
        let t = truth.value(key).expect("key");
        assert_estimated((&r, &s), (name, name), (t, 0.01));
    }
    // The fitted vehicle drawn over every body-side channel (none over the
    // posters, which are its inputs): by the end the residual is the noise.
    for c in &groups[0].channels {
        let residual = r.series.get(&format!("/residual/{}", c.name));
        if c.quantity == "base_displacement" {
            assert!(residual.is_none(), "{} is an input", c.name);
            continue;
        }
        let signal = rms(&r.series[&format!("/signals/{}", c.name)]);
        let late: Vec<_> = (residual.expect("drawn").iter())
            .filter(|p| p.0 > 30_000_000_000)
            .copied()
            .collect();
        assert!(
            !late.is_empty(),
            "{}: the model is drawn to the end",
            c.name
        );
        assert!(
            rms(&late) < 0.03 * signal,
            "{}: {} vs {signal}",
            c.name,
            rms(&late)
        );
    }
    assert!(
        r.texts.iter().any(|(_, t)| t.starts_with("fit ")),
        "{:?}",
        r.texts
    );
}
