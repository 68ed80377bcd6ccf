//! The modal policy on made-up records: a single-mode oscillator hit by a
//! hammer (its frequency and damping come back), a shaken one (Welch), and
//! each way the channels or the data can be wrong.

use super::*;

const RATE_HZ: f64 = 1000.0;
const F_N_HZ: f64 = 10.0;
const ZETA: f64 = 0.02;

fn groups() -> Vec<ChannelGroup> {
    vec![
        ChannelGroup {
            name: "daq".into(),
            channels: vec![
                ChannelInfo::new("f_hammer", "impact_force", "N"),
                ChannelInfo::new("a_top", "top_acceleration", "m/s^2"),
                ChannelInfo::new("a_flat", "bottom_acceleration", "m/s^2"),
            ],
        },
        ChannelGroup {
            name: "slow".into(),
            channels: vec![ChannelInfo::new("a_slow", "top_acceleration", "m/s^2")],
        },
    ]
}

/// One mass on a spring and damper (1 kg, `F_N_HZ`, `ZETA`) under `force`,
/// semi-implicit Euler at 20 times the rate; rows (force, acceleration, 0).
fn oscillator(force: &[f64]) -> Vec<SampleBlock> {
    let w = 2.0 * std::f64::consts::PI * F_N_HZ;
    let sub = 20;
    let dt = 1.0 / (RATE_HZ * sub as f64);
    let (mut x, mut v) = (0.0f64, 0.0f64);
    let mut blocks = Vec::new();
    for (start, chunk) in force.chunks(1000).enumerate() {
        let mut b = SampleBlock::new(0, (start * 1000) as u64, 0);
        for (k, &f) in chunk.iter().enumerate() {
            for _ in 0..sub {
                v += (f - 2.0 * ZETA * w * v - w * w * x) * dt;
                x += v * dt;
            }
            let a = f - 2.0 * ZETA * w * v - w * w * x;
            let t_ns = ((start * 1000 + k) as f64 / RATE_HZ * 1e9) as i64;
            b.push_row(t_ns, &[f, a, 0.0]);
        }
        blocks.push(b);
    }
    blocks
}

/// Six 5-sample 50 N hits, 5 s apart.
fn hits() -> Vec<f64> {
    (0..30_000)
        .map(|k| if k % 5000 < 5 && k >= 100 { 50.0 } else { 0.0 })
        .collect()
}

#[test]
fn a_hammer_test_finds_the_mode_and_its_damping() {
    let a = analyse(&groups(), &oscillator(&hits()), &ModalRequest::default()).expect("analysis");
    assert_eq!(a.report.method, "impact");
    assert_eq!(a.report.input, "f_hammer");
    // The flat response is left out, with a warning naming it.
    assert_eq!(a.outputs.len(), 1);
    assert!(
        a.report
            .warnings
            .iter()
            .any(|w| w.contains("a_flat") && w.contains("left out")),
        "{:?}",
        a.report.warnings
    );
    let modes = &a.report.modal["a_top"];
    assert_eq!(modes.len(), 1, "{modes:?}");
    let m = &modes[0];
    assert!(
        (m.natural_frequency_hz / F_N_HZ - 1.0).abs() < 0.01,
        "{m:?}"
    );
    assert!((m.damping_ratio / ZETA - 1.0).abs() < 0.2, "{m:?}");
    assert!((m.loss_factor - 2.0 * m.damping_ratio).abs() < 1e-12);
    assert!(a.report.averages >= 5, "{}", a.report.averages);
    assert!(a.report.force_band_hz.is_some());
}

#[test]
fn a_force_that_is_not_hits_is_analysed_by_welch_and_says_so() {
    // A deterministic broadband force: a sum of incommensurate sines.
    let force: Vec<f64> = (0..30_000)
        .map(|k| {
            let t = k as f64 / RATE_HZ;
            (1..40)
                .map(|i| {
                    (2.0 * std::f64::consts::PI * (0.7 * i as f64 + 0.13) * t + i as f64).sin()
                })
                .sum()
        })
        .collect();
    let a = analyse(&groups(), &oscillator(&force), &ModalRequest::default()).expect("analysis");
    assert_eq!(a.report.method, "welch");
    assert_eq!(a.report.force_band_hz, None);
    assert!(
        a.report.warnings.iter().any(|w| w.contains("Welch")),
        "{:?}",
        a.report.warnings
    );
    // The response was analysed (whether a line spectrum resolves the
    // mode is `nonparam`'s matter, tested there).
    assert!(a.report.modal.contains_key("a_top"), "{:?}", a.report);
    assert!(a.report.averages > 1, "{}", a.report.averages);
}

#[test]
fn wrong_channels_are_named() {
    let (g, b) = (groups(), oscillator(&hits()));
    let ask = |input: Option<&str>, outputs: &[&str]| {
        let r = ModalRequest {
            input: input.map(String::from),
            outputs: outputs.iter().map(|s| s.to_string()).collect(),
            ..ModalRequest::default()
        };
        analyse(&g, &b, &r).expect_err("refused")
    };
    assert!(
        matches!(ask(Some("f_hamer"), &[]), ModalError::NoSuchInput { name, .. } if name == "f_hamer")
    );
    assert!(matches!(
        ask(None, &["a_side"]),
        ModalError::NoSuchOutput { .. }
    ));
    assert!(matches!(
        ask(None, &["f_hammer"]),
        ModalError::OutputIsInput { .. }
    ));
    assert!(
        matches!(ask(None, &["a_slow"]), ModalError::OtherClock { group, .. } if group == "slow")
    );
    assert!(
        matches!(ask(None, &["a_flat"]), ModalError::Flat { channel, role: "output", .. } if channel == "a_flat")
    );
    let mut plain = groups();
    plain[0].channels[0].quantity = "hammer".into();
    let e = analyse(&plain, &b, &ModalRequest::default()).expect_err("no force");
    assert!(
        e.to_string().contains("impact_force") && e.to_string().contains("--input"),
        "{e}"
    );
}

#[test]
fn short_gapped_or_out_of_band_data_are_refused() {
    let (g, mut b) = (groups(), oscillator(&hits()));
    let short = ModalRequest {
        to_s: Some(0.02),
        ..ModalRequest::default()
    };
    assert!(matches!(
        analyse(&g, &b, &short),
        Err(ModalError::TooShort {
            samples: 20,
            sliced: true,
            ..
        })
    ));
    let band = ModalRequest {
        to_hz: Some(600.0),
        ..ModalRequest::default()
    };
    assert!(matches!(
        analyse(&g, &b, &band),
        Err(ModalError::Band { nyquist_hz, .. }) if nyquist_hz == 500.0
    ));
    // Block 3 moved 2 s later: a gap at its start.
    for t in &mut b[3].t_source_ns {
        *t += 2_000_000_000;
    }
    for blk in &mut b[4..] {
        for t in &mut blk.t_source_ns {
            *t += 2_000_000_000;
        }
    }
    match analyse(&g, &b, &ModalRequest::default()) {
        Err(ModalError::Gap { gap_s, at_s, .. }) => {
            assert!(
                (gap_s - 2.001).abs() < 1e-6 && (at_s - 2.999).abs() < 1e-6,
                "{gap_s} {at_s}"
            );
        }
        other => panic!("{other:?}"),
    }
}

/// A recording read by its chunk index holds only the blocks of the
/// slice: with the group's first sample given, the analysis is the one of
/// the whole record. Without it the slice would count from the first
/// block read (10 s late here), and analyse another span.
#[test]
fn blocks_read_for_a_slice_analyse_as_the_whole_record() {
    let (g, all) = (groups(), oscillator(&hits()));
    let whole = ModalRequest {
        from_s: Some(10.0),
        to_s: Some(25.0),
        ..ModalRequest::default()
    };
    let want = analyse(&g, &all, &whole).expect("analysis");
    // What the slice read keeps: the 1 s blocks that overlap [10 s, 25 s).
    let read: Vec<SampleBlock> = all[10..25].to_vec();
    let sliced = ModalRequest {
        t0_ns: Some(0),
        ..whole.clone()
    };
    let got = analyse(&g, &read, &sliced).expect("analysis");
    assert_eq!(got.report, want.report);
    let late = analyse(&g, &read, &whole).map(|a| a.report).ok();
    assert_ne!(late, Some(want.report));
}
