//! The suspension stage: its realisation against the whole rig's, and
//! simulate-then-identify on road data with no road channel recorded.
//! The whole quarter (half) car is simulated on an ISO 8608 road at 10
//! times the data rate and decimated (`synth`), 1 % noise on the outputs.

use super::stage::{self, stage_model};
use super::synth::{self, Channels, Recipe};
use super::*;
use crate::model::frf::{self, InputPattern};
use crate::model::{Model, StateSpace};

fn rig(path: &str, sets: &[(&str, f64)]) -> Rig {
    let text = std::fs::read_to_string(format!("{}/{path}", env!("CARGO_MANIFEST_DIR")))
        .expect("rig file");
    let mut r = Rig::parse(&text, path, &[]).expect("rig parses");
    for (k, v) in sets {
        r = r.with_value(k, *v).expect("override");
    }
    r
}

const QUARTER: &str = "rigs/quarter-car-indirect.toml";
const HALF: &str = "rigs/half-car-indirect.toml";
/// The half car with the pitch inertia that decouples its corners
/// (`m a b` = 520 kg x 1.6 m x 1.6 m), where a per-corner stage is exact.
const DECOUPLED: (&str, f64) = ("model.pitch_inertia_kg_m2", 520.0 * 1.6 * 1.6);

fn output(ss: &StateSpace, q: &str, h: usize) -> usize {
    ss.outputs
        .iter()
        .position(|o| o.quantity == q && o.harvester == Some(h))
        .unwrap_or_else(|| panic!("{q}[{h}]"))
}

/// The whole rig's response to the base under corner `h`, against the
/// stage's response to that corner's wheel acceleration times the wheel
/// acceleration's response to the base: the same, output by output.
fn stage_matches_whole_rig(r: &Rig, h: usize, input: usize) {
    let whole = Model::from_rig(r).unwrap().ss;
    let st = stage_model(r, h).unwrap().ss;
    let pattern = InputPattern::Single(input);
    let wheel = output(&whole, "bottom_acceleration", h);
    for f in [0.7, 1.3, 4.0, 9.0, 21.0] {
        let y = frf::response(&whole, &pattern, f);
        let s = frf::response(&st, &InputPattern::Single(0), f);
        for q in stage::STAGE_OUTPUTS {
            let expect = y[output(&whole, q, h)];
            let got = s[output(&st, q, h)] * y[wheel];
            let err = (got - expect).norm() / expect.norm();
            assert!(err < 1e-9, "{q}[{h}] at {f} Hz: {got} vs {expect}");
        }
    }
}

#[test]
fn the_stage_is_the_rig_with_the_wheel_prescribed() {
    for path in [
        QUARTER,
        "rigs/quarter-car-direct.toml",
        "rigs/thesis-2dof-halbach.toml",
    ] {
        stage_matches_whole_rig(&rig(path, &[]), 0, 0);
    }
    let half = rig(HALF, &[DECOUPLED]);
    stage_matches_whole_rig(&half, 0, 0);
    stage_matches_whole_rig(&half, 1, 1);
    let st = stage_model(&half, 1).unwrap().ss;
    assert_eq!(st.outputs[0].name, "voltage_v_rear");
    assert!(matches!(
        stage_model(&half, 2),
        Err(IdentifyError::NoCorner {
            harvester: 2,
            corners: 2
        })
    ));
}

const ROAD_OUTPUTS: [&str; 3] = ["top_acceleration", "relative_displacement", "voltage"];

fn road_record(truth: &Rig, input: &str, seed: u64) -> Dataset {
    road_records(truth, input, &[0], InputPattern::Single(0), seed).remove(0)
}

/// One record per corner of `corners`: its wheel motion (`input`) in,
/// its `ROAD_OUTPUTS` out, from one simulation of the whole rig on a
/// class C road at 40 km/h.
fn road_records(
    truth: &Rig,
    input: &str,
    corners: &[usize],
    pattern: InputPattern,
    seed: u64,
) -> Vec<Dataset> {
    let excitation = format!("road:class=C,speed_kmh=40,seed={seed}");
    let recipe = Recipe {
        excitation: &excitation,
        duration_s: 60.0,
        skip_s: 2.0,
        rate_hz: 1000.0,
        input_kind: BaseInput::Acceleration,
        quantities: &[],
        noise: 0.01,
        seed,
    };
    corners
        .iter()
        .map(|&h| {
            let outputs: Vec<(&str, usize)> = ROAD_OUTPUTS.iter().map(|q| (*q, h)).collect();
            let channels = Channels {
                input: (input, h),
                outputs: &outputs,
                pattern: pattern.clone(),
                input_noise: 0.0,
            };
            synth::record(truth, &recipe, &channels)
        })
        .collect()
}

/// Largest relative error over the stage keys, and whether every 95 %
/// interval covers the truth.
fn check_stage(truth: &Rig, h: usize, id: &Identification) -> (f64, bool) {
    let mut worst: f64 = 0.0;
    let mut covered = true;
    for key in stage::default_keys(truth, h) {
        let p = id
            .parameter(&stage::display_name(&key))
            .unwrap_or_else(|| panic!("{key} fitted"));
        let t = truth.value(&key).unwrap();
        worst = worst.max((p.value / t - 1.0).abs());
        covered &= p.ci95[0] <= t && t <= p.ci95[1];
    }
    (worst, covered)
}

fn stage_options(truth: &Rig, h: usize) -> Options {
    Options {
        keys: stage::default_keys(truth, h),
        stage: Some(h),
        ..Options::default()
    }
}

#[test]
#[cfg_attr(debug_assertions, ignore = "numeric: run with cargo test --release")]
fn quarter_car_stage_recovered_on_a_class_c_road_without_a_road_channel() {
    let truth = rig(QUARTER, &[]);
    let start = synth::perturbed(
        &truth,
        &["harvester.bl_tm", "model.c2_ns_per_m", "model.k2_n_per_m"],
        &[1.6, 0.6, 1.4],
    );
    let mut all_covered = 0;
    for seed in 0..3 {
        let data = road_record(&truth, "bottom_acceleration", seed);
        let id = identify(&start, &[data], &stage_options(&truth, 0)).unwrap();
        let (err, covered) = check_stage(&truth, 0, &id);
        assert!(
            err < 0.01,
            "seed {seed}: off by {err:e}: {:?}",
            id.parameters
        );
        assert!(id.fit.converged, "seed {seed}");
        all_covered += usize::from(covered);
        assert!(
            id.warnings.iter().any(|w| w.contains("model.k1_n_per_m")),
            "{:?}",
            id.warnings
        );
        for (name, e) in &id.fit.nrmse {
            assert!(*e < 0.02, "{name}: nrmse {e}");
        }
    }
    // Three fits of three keys: a 95 % interval misses now and then.
    assert!(
        all_covered >= 2,
        "intervals covered in {all_covered}/3 fits"
    );
}

#[test]
#[cfg_attr(debug_assertions, ignore = "numeric: run with cargo test --release")]
fn half_car_corners_recovered_each_from_its_own_channels() {
    let truth = rig(HALF, &[DECOUPLED, ("model.rear.k2_n_per_m", 24000.0)]);
    let pattern = InputPattern::Road {
        speed_m_per_s: 40.0 / 3.6,
    };
    let records = road_records(&truth, "bottom_acceleration", &[0, 1], pattern, 5);
    for (h, data) in records.into_iter().enumerate() {
        let id = identify(&truth, &[data], &stage_options(&truth, h)).unwrap();
        let (err, _) = check_stage(&truth, h, &id);
        assert!(
            err < 0.01,
            "corner {h}: off by {err:e}: {:?}",
            id.parameters
        );
    }
}

#[test]
#[cfg_attr(debug_assertions, ignore = "numeric: run with cargo test --release")]
fn a_measured_wheel_displacement_drives_the_stage_too() {
    let truth = rig(QUARTER, &[]);
    let start = synth::perturbed(
        &truth,
        &["harvester.bl_tm", "model.c2_ns_per_m", "model.k2_n_per_m"],
        &[0.7, 1.5, 0.8],
    );
    let data = road_record(&truth, "bottom_displacement", 11);
    assert_eq!(data.input_kind, BaseInput::Displacement);
    let id = identify(&start, &[data], &stage_options(&truth, 0)).unwrap();
    let (err, _) = check_stage(&truth, 0, &id);
    assert!(err < 0.01, "off by {err:e}: {:?}", id.parameters);
}
