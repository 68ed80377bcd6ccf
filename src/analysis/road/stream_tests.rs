//! The live road against the report (`analyse`) on the same samples:
//! `recordings/road-quarter-car.mcap` (`rigs/quarter-car-road.toml`
//! simulated on an ISO 8608 class C road at 40 km/h), with a speed
//! written beside it (that recording has none).

use super::*;
use crate::analysis::road::{CornerData, Signal, analyse};

/// The recording's wheel, body and voltage columns with their times.
struct Drive {
    t_ns: Vec<i64>,
    wheel: Vec<f64>,
    body: Vec<f64>,
    voltage: Vec<f64>,
    tyre: Tyre,
    load_ohm: f64,
}

fn drive() -> Drive {
    let rec = crate::recording::read_recording(include_bytes!(
        "../../../recordings/road-quarter-car.mcap"
    ))
    .expect("recording");
    let rig = crate::rig::Rig::parse(
        include_str!("../../../rigs/quarter-car-road.toml"),
        "quarter-car-road",
        &[],
    )
    .expect("rig");
    let g = &rec.groups[0];
    let col = |name: &str| g.channels.iter().position(|c| c.name == name).unwrap();
    let (w, b, v) = (col("a_wheel"), col("a_body"), col("v_load"));
    let n = g.channels.len();
    let mut d = Drive {
        t_ns: Vec::new(),
        wheel: Vec::new(),
        body: Vec::new(),
        voltage: Vec::new(),
        tyre: Tyre::of_quarter_car(&crate::identify::stage::corner_mechanics(&rig, 0).unwrap()),
        load_ohm: crate::model::Model::from_rig(&rig)
            .unwrap()
            .ss
            .load_resistance_ohm[0],
    };
    for blk in rec.blocks.iter().filter(|b| b.group == 0) {
        d.t_ns.extend_from_slice(&blk.t_source_ns);
        d.wheel.extend(blk.column(w, n));
        d.body.extend(blk.column(b, n));
        d.voltage.extend(blk.column(v, n));
    }
    d
}

/// About 40 km/h with a slow swing (m/s) at time `t_ns`.
fn speed_at(t_ns: i64) -> f64 {
    let t = t_ns as f64 * 1e-9;
    40.0 / 3.6 + 0.3 * (0.4 * t).sin()
}

fn setup(d: &Drive) -> CornerSetup {
    CornerSetup {
        name: String::new(),
        rate_hz: None,
        tyre: d.tyre,
        wheel_channel: "a_wheel".into(),
        body_channel: "a_body".into(),
        electrical: Some((Electrical::Voltage, "v_load".into(), d.load_ohm)),
    }
}

/// The report of `d` with `speed` on its clock.
fn report(d: &Drive, speed: &[f64], segment_m: f64) -> super::super::RoadReport {
    let rate = (d.t_ns.len() - 1) as f64 / ((d.t_ns[d.t_ns.len() - 1] - d.t_ns[0]) as f64 * 1e-9);
    let power: Vec<f64> = (d.voltage.iter())
        .map(|u| Electrical::Voltage.power_w(*u, d.load_ohm))
        .collect();
    let data = CornerData {
        corner: String::new(),
        rate_hz: rate,
        speed: Signal {
            channel: "speed",
            values: speed,
        },
        wheel_acceleration: Signal {
            channel: "a_wheel",
            values: &d.wheel,
        },
        body_acceleration: Signal {
            channel: "a_body",
            values: &d.body,
        },
        power_w: Some(Signal {
            channel: "v_load",
            values: &power,
        }),
        tyre: d.tyre,
    };
    let settings = Settings {
        segment_m,
        ..Settings::default()
    };
    analyse(&[data], &settings).expect("report")
}

/// The live segments of `d`, fed in blocks of `rows` with the speed
/// pushed by `push_speed` before each block.
fn live(
    d: &Drive,
    segment_m: f64,
    rows: usize,
    mut push_speed: impl FnMut(&mut RoadStream, usize, usize),
) -> (Vec<LiveSegment>, Vec<LivePower>, RoadStream) {
    let settings = Settings {
        segment_m,
        ..Settings::default()
    };
    let mut s = RoadStream::new(vec![setup(d)], settings);
    let mut updates = Vec::new();
    for a in (0..d.t_ns.len()).step_by(rows) {
        let b = (a + rows).min(d.t_ns.len());
        push_speed(&mut s, a, b);
        updates.extend(s.push_corner(
            0,
            &CornerBlock {
                first_seq: a as u64,
                t_ns: &d.t_ns[a..b],
                wheel: &d.wheel[a..b],
                body: &d.body[a..b],
                electrical: Some(&d.voltage[a..b]),
            },
        ));
    }
    updates.extend(s.finish());
    let (mut segments, mut power) = (Vec::new(), Vec::new());
    for u in updates {
        match u {
            Update::Segment(seg) => segments.push(seg),
            Update::Power(p) => power.push(p),
        }
    }
    (segments, power, s)
}

/// The segments as they stand at the end: a joined tail replaces the
/// segment it joined.
fn standing(segments: &[LiveSegment]) -> Vec<Segment> {
    let mut out: Vec<Segment> = Vec::new();
    for s in segments {
        if s.closed == Closed::JoinedTail {
            out.pop();
        }
        out.push(s.segment.clone());
    }
    out
}

#[test]
fn live_segments_are_the_reports_on_the_same_samples() {
    let d = drive();
    let speed: Vec<f64> = d.t_ns.iter().map(|&t| speed_at(t)).collect();
    // 100 m (the default): two segments, the second 67 m long; 40 m: the
    // last 7 m join the segment before, which is sent again.
    for segment_m in [100.0, 40.0] {
        let r = report(&d, &speed, segment_m);
        let (segments, _, _) = live(&d, segment_m, 100, |s, a, b| {
            s.push_speed("speed", &d.t_ns[a..b], &speed[a..b]);
        });
        let got = standing(&segments);
        let want = &r.corners[0].segments;
        assert_eq!(got.len(), want.len(), "{segment_m} m: {got:?}");
        for (g, w) in got.iter().zip(want) {
            // The same class, and the same numbers but for the last bits
            // of the rate (the live one from the first block's times).
            assert_eq!(g.class, w.class, "{segment_m} m: {g:?} against {w:?}");
            assert!((g.from_m - w.from_m).abs() < 1e-9 && (g.to_m - w.to_m).abs() < 1e-9);
            let (gg, wg) = (g.gd_n0_m3.unwrap(), w.gd_n0_m3.unwrap());
            assert!((gg / wg - 1.0).abs() < 1e-9, "{gg} against {wg}");
        }
        let joined = segments.iter().any(|s| s.closed == Closed::JoinedTail);
        assert_eq!(joined, segment_m == 40.0, "{segments:?}");
    }
    // The recording was simulated on a class C road.
    let r = report(&d, &speed, 100.0);
    assert_eq!(r.corners[0].segments[0].class.as_deref(), Some("C"));
}

#[test]
fn a_speed_on_its_own_slower_clock_is_interpolated_as_the_report_does() {
    // The speed from CAN at 50 Hz, each block of it arriving after the
    // corner's block it covers: the corner's samples wait for it. The
    // report gets the speed's linear interpolation at the corner's times
    // (`identify_road`'s `speed_at`); a ramp makes that exact.
    let d = drive();
    let ramp = |t: i64| 35.0 / 3.6 + 0.2 * t as f64 * 1e-9;
    let can_t: Vec<i64> = (0..=(d.t_ns[d.t_ns.len() - 1] / 20_000_000 + 1))
        .map(|k| k * 20_000_000)
        .collect();
    let can_v: Vec<f64> = can_t.iter().map(|&t| ramp(t)).collect();
    let mut sent = 0;
    let (segments, _, s) = live(&d, 40.0, 100, |s, a, _| {
        // Only what is at or before the block's start: the block's own
        // samples wait for the next push. The speed ends at 14.5 s.
        while sent < can_t.len() && can_t[sent] <= d.t_ns[a].min(14_500_000_000) {
            s.push_speed("speed", &can_t[sent..sent + 1], &can_v[sent..sent + 1]);
            sent += 1;
        }
    });
    let speed: Vec<f64> = d.t_ns.iter().map(|&t| ramp(t)).collect();
    let r = report(&d, &speed, 40.0);
    let got = standing(&segments);
    let want = &r.corners[0].segments;
    assert_eq!(got.len(), want.len());
    for (k, (g, w)) in got.iter().zip(want).enumerate() {
        assert_eq!(g.class, w.class);
        assert!((g.from_m - w.from_m).abs() < 1e-6, "{g:?} {w:?}");
        let (gg, wg) = (g.gd_n0_m3.unwrap(), w.gd_n0_m3.unwrap());
        // The last segment's last 500 samples took the last speed.
        let tol = if k + 1 == got.len() { 1e-2 } else { 1e-9 };
        assert!((gg / wg - 1.0).abs() < tol, "{gg} against {wg}");
    }
    // Those came after the last speed: held, and counted.
    assert_eq!(s.totals(0).unwrap().speed_held, 500);
    assert!(s.corners[0].pending.is_empty());
}

#[test]
fn power_is_the_mean_of_the_last_second_and_the_totals_the_reports() {
    let d = drive();
    let speed: Vec<f64> = d.t_ns.iter().map(|&t| speed_at(t)).collect();
    let (_, power, s) = live(&d, 100.0, 100, |s, a, b| {
        s.push_speed("speed", &d.t_ns[a..b], &speed[a..b]);
    });
    assert_eq!(power.len(), d.t_ns.len().div_ceil(100), "one per block");
    let at = 7499;
    let p = power.iter().find(|p| p.t_ns == d.t_ns[at]).unwrap();
    let last_second: f64 = d.voltage[at + 1 - 1000..=at]
        .iter()
        .map(|u| u * u / d.load_ohm)
        .sum::<f64>()
        / 1000.0;
    assert!((p.mean_power_w / last_second - 1.0).abs() < 1e-9);
    let r = report(&d, &speed, 100.0);
    let t = s.totals(0).unwrap();
    let c = &r.corners[0];
    assert!((t.mean_power_w.unwrap() / c.mean_power_w.unwrap() - 1.0).abs() < 1e-12);
    assert!((t.energy_j_per_km.unwrap() / c.energy_j_per_km.unwrap() - 1.0).abs() < 1e-9);
    assert!((t.distance_m - c.distance_m).abs() < 1e-9);
}

#[test]
fn rows_not_shown_and_bad_samples_leave_a_segment_without_class_and_say_why() {
    let d = drive();
    let speed: Vec<f64> = d.t_ns.iter().map(|&t| speed_at(t)).collect();
    let mut s = RoadStream::new(vec![setup(&d)], Settings::default());
    let mut segments = Vec::new();
    for a in (0..d.t_ns.len()).step_by(100) {
        // The blocks from 5 to 6 s never reach the panel.
        if (5000..6000).contains(&a) {
            continue;
        }
        let b = (a + 100).min(d.t_ns.len());
        s.push_speed("speed", &d.t_ns[a..b], &speed[a..b]);
        let mut wheel = d.wheel[a..b].to_vec();
        if a == 12_000 {
            wheel[3] = f64::NAN;
        }
        let block = CornerBlock {
            first_seq: a as u64,
            t_ns: &d.t_ns[a..b],
            wheel: &wheel,
            body: &d.body[a..b],
            electrical: Some(&d.voltage[a..b]),
        };
        segments.extend(s.push_corner(0, &block));
    }
    segments.extend(s.finish());
    let segments: Vec<LiveSegment> = segments
        .into_iter()
        .filter_map(|u| match u {
            Update::Segment(s) => Some(s),
            Update::Power(_) => None,
        })
        .collect();
    assert_eq!(segments.len(), 2, "{segments:?}");
    assert_eq!(segments[0].segment.class, None);
    assert_eq!(
        segments[0].flaw.as_deref(),
        Some("1000 rows not shown (the panel fell behind)")
    );
    assert_eq!(segments[1].segment.class, None);
    assert_eq!(
        segments[1].flaw.as_deref(),
        Some("channel a_wheel: sample 11003 is NaN (not finite)")
    );
    let t = s.totals(0).unwrap();
    assert_eq!((t.rows_missed, t.non_finite), (1000, 1));
    // The distance spans the missing second.
    assert!((t.distance_m - 15.0 * 40.0 / 3.6).abs() < 1.0, "{t:?}");
}

#[test]
fn a_car_standing_still_gets_time_windows_and_bounded_buffers() {
    let d = drive();
    let mut s = RoadStream::new(vec![setup(&d)], Settings::default());
    let mut out = Vec::new();
    // 150 s standing still: the recording's 15 s ten times over.
    for lap in 0..10i64 {
        for a in (0..15_000).step_by(500) {
            let b = a + 500;
            let t: Vec<i64> = d.t_ns[a..b]
                .iter()
                .map(|t| t + lap * 15_000_000_000)
                .collect();
            s.push_speed("speed", &t, &vec![0.0; 500]);
            let block = CornerBlock {
                first_seq: (lap as usize * 15_000 + a) as u64,
                t_ns: &t,
                wheel: &d.wheel[a..b],
                body: &d.body[a..b],
                electrical: None,
            };
            out.extend(s.push_corner(0, &block));
            let c = &s.corners[0];
            assert!(c.current.len() <= 60_000 && c.pending.len() <= 2000);
            assert!(s.speed.samples.len() <= 2);
        }
    }
    out.extend(s.finish());
    let closed: Vec<(Closed, Option<String>)> = out
        .iter()
        .filter_map(|u| match u {
            Update::Segment(s) => Some((s.closed, s.segment.class.clone())),
            Update::Power(_) => None,
        })
        .collect();
    assert_eq!(
        closed,
        vec![
            (Closed::TimeWindow, None),
            (Closed::TimeWindow, None),
            (Closed::End, None)
        ]
    );
    // Negative and non-finite speeds are left out and counted.
    s.push_speed("speed", &[1, 2], &[-1.0, f64::INFINITY]);
    assert_eq!(s.speed_rejected, 2);
    assert_eq!(
        s.first_speed_rejection.as_deref(),
        Some("channel speed: speed -1 at t = 1 ns")
    );
}
