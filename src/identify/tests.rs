//! Simulate-then-identify tests. Data come from `synth`: a 20 kHz
//! simulation decimated to 2 kHz (not the fitter's discretisation), with
//! 1 % output noise, seeded. Starts are the truth with every fitted value
//! off by a factor of up to 3 either way. The long fits are ignored in
//! unoptimised builds (minutes there); `cargo test --release` runs them.

use super::synth::{self, Recipe};
use super::*;

fn rig(path: &str) -> Rig {
    let text = std::fs::read_to_string(format!("{}/{path}", env!("CARGO_MANIFEST_DIR")))
        .expect("rig file");
    Rig::parse(&text, path, &[]).expect("rig parses")
}

const THESIS: &str = "rigs/thesis-2dof-halbach.toml";
const THREE: [&str; 3] = ["voltage", "top_acceleration", "bottom_acceleration"];

fn random(seed: u64) -> String {
    format!("random:from_hz=1,to_hz=40,rms_m=0.001,seed={seed}")
}

fn record(
    truth: &Rig,
    excitation: &str,
    duration_s: f64,
    quantities: &[&str],
    seed: u64,
) -> Dataset {
    synth::dataset(
        truth,
        &Recipe {
            excitation,
            duration_s,
            skip_s: 0.0,
            rate_hz: 2000.0,
            input_kind: BaseInput::Displacement,
            quantities,
            noise: 0.01,
            seed,
        },
    )
}

/// Factor combinations within [1/3, 3], a different one per seed.
fn factors(seed: u64) -> [f64; 5] {
    let table = [
        [2.0, 0.5, 3.0, 1.0 / 3.0, 1.5],
        [1.0 / 3.0, 3.0, 0.5, 2.0, 0.4],
        [3.0, 3.0, 1.0 / 3.0, 3.0, 1.0 / 3.0],
        [0.5, 1.0 / 3.0, 2.5, 0.6, 3.0],
    ];
    table[seed as usize % table.len()]
}

fn start(truth: &Rig, seed: u64) -> Rig {
    synth::perturbed(truth, &DEFAULT_KEYS, &factors(seed))
}

/// Largest relative error of the default keys.
fn worst_error(truth: &Rig, id: &Identification) -> (f64, String) {
    DEFAULT_KEYS
        .iter()
        .map(|k| {
            let p = id.parameter(&display_name(k)).expect("fitted");
            (
                (p.value / truth.value(k).unwrap() - 1.0).abs(),
                k.to_string(),
            )
        })
        .fold((0.0, String::new()), |a, b| if b.0 > a.0 { b } else { a })
}

#[test]
#[cfg_attr(debug_assertions, ignore = "numeric: run with cargo test --release")]
fn thesis_rig_recovered_from_far_starts() {
    let truth = rig(THESIS);
    for seed in 0..4 {
        let data = record(&truth, &random(seed), 30.0, &THREE, seed);
        let id = identify(&start(&truth, seed), &[data], &Options::default()).unwrap();
        let (err, key) = worst_error(&truth, &id);
        assert!(err < 0.005, "seed {seed}: {key} off by {err:e}");
        assert!(id.fit.converged, "seed {seed}");
        assert!(
            id.parameters.iter().all(|(_, p)| p.identifiable),
            "seed {seed}"
        );
        // Residual variance per unit weight near 1: noise levels consistent.
        assert!(
            (id.fit.residual_variance - 1.0).abs() < 0.05,
            "{}",
            id.fit.residual_variance
        );
        for (name, e) in &id.fit.nrmse {
            assert!((*e - 0.01).abs() < 0.002, "{name}: nrmse {e}");
        }
        let f = &id.modal.natural_frequencies_hz;
        assert!(
            f.len() == 2 && (f[0] - 6.15).abs() < 0.1 && (f[1] - 14.6).abs() < 0.3,
            "{f:?}"
        );
    }
}

/// Share of the 95 % intervals of the five parameters covering the truth.
fn coverage(seeds: std::ops::Range<u64>, duration_s: f64) -> (usize, usize) {
    let truth = rig(THESIS);
    let (mut hit, mut total) = (0, 0);
    for seed in seeds {
        let data = record(&truth, &random(100 + seed), duration_s, &THREE, 1000 + seed);
        let id = identify(&start(&truth, seed), &[data], &Options::default()).unwrap();
        let (err, key) = worst_error(&truth, &id);
        assert!(err < 0.005, "seed {seed}: {key} off by {err:e}");
        for k in DEFAULT_KEYS {
            let p = id.parameter(&display_name(k)).unwrap();
            let t = truth.value(k).unwrap();
            hit += usize::from(p.ci95[0] <= t && t <= p.ci95[1]);
            total += 1;
        }
    }
    (hit, total)
}

#[test]
#[cfg_attr(debug_assertions, ignore = "numeric: run with cargo test --release")]
fn intervals_cover_the_truth_about_95_percent_short() {
    let (hit, total) = coverage(0..10, 20.0);
    let share = hit as f64 / total as f64;
    assert!((0.8..=1.0).contains(&share), "coverage {hit}/{total}");
}

#[test]
#[ignore = "40 seeds, about a minute in release"]
fn intervals_cover_the_truth_about_95_percent() {
    let (hit, total) = coverage(0..40, 30.0);
    let share = hit as f64 / total as f64;
    eprintln!("coverage {hit}/{total} = {share:.3}");
    assert!((0.85..=1.0).contains(&share), "coverage {hit}/{total}");
}

#[test]
#[cfg_attr(debug_assertions, ignore = "numeric: run with cargo test --release")]
fn base_acceleration_input_is_integrated_in_the_model() {
    let truth = rig(THESIS);
    let mut recipe = Recipe {
        excitation: &random(7),
        duration_s: 30.0,
        skip_s: 0.0,
        rate_hz: 2000.0,
        input_kind: BaseInput::Acceleration,
        quantities: &["voltage", "relative_displacement", "top_acceleration"],
        noise: 0.01,
        seed: 7,
    };
    let ex = random(7);
    recipe.excitation = &ex;
    let data = synth::dataset(&truth, &recipe);
    let id = identify(&start(&truth, 1), &[data], &Options::default()).unwrap();
    let (err, key) = worst_error(&truth, &id);
    assert!(err < 0.005, "{key} off by {err:e}");
}

#[test]
#[cfg_attr(debug_assertions, ignore = "numeric: run with cargo test --release")]
fn segments_share_parameters_with_their_own_initial_states() {
    let truth = rig(THESIS);
    let a = record(&truth, &random(3), 12.0, &THREE, 3);
    let b = record(&truth, &random(4), 12.0, &THREE, 4);
    let id = identify(&start(&truth, 2), &[a, b], &Options::default()).unwrap();
    let (err, key) = worst_error(&truth, &id);
    assert!(err < 0.005, "{key} off by {err:e}");
}

#[test]
fn a_single_sine_does_not_identify_all_five() {
    // Voltage and top acceleration at one frequency in steady state: four
    // real numbers for five parameters.
    let truth = rig(THESIS);
    let data = synth::dataset(
        &truth,
        &Recipe {
            excitation: "sine:freq_hz=9,amplitude_m=0.001",
            duration_s: 20.0,
            skip_s: 40.0,
            rate_hz: 2000.0,
            input_kind: BaseInput::Displacement,
            quantities: &["voltage", "top_acceleration"],
            noise: 0.01,
            seed: 5,
        },
    );
    let id = identify(&start(&truth, 0), &[data], &Options::default()).unwrap();
    let unidentified: Vec<&str> = id
        .parameters
        .iter()
        .filter(|(_, p)| !p.identifiable)
        .map(|(n, _)| n.as_str())
        .collect();
    assert!(!unidentified.is_empty(), "{:?}", id.parameters);
    for (_, p) in id.parameters.iter().filter(|(_, p)| !p.identifiable) {
        assert!(p.std.is_nan() && p.ci95[0].is_nan());
    }
    assert!(
        id.warnings.iter().any(|w| w.contains("not identifiable")),
        "{:?}",
        id.warnings
    );
    let json = serde_json::to_string(&id).unwrap();
    assert!(json.contains("\"std\":null"), "{json}");
}

#[test]
fn bad_records_are_refused_with_the_channel_and_time() {
    let truth = rig(THESIS);
    let good = record(&truth, &random(1), 4.0, &THREE, 1);
    let opts = Options::default();
    let mut none = good.clone();
    none.outputs.clear();
    assert!(matches!(
        identify(&truth, &[none], &opts),
        Err(IdentifyError::MissingOutputs { segment: 0, .. })
    ));
    let mut unknown = good.clone();
    unknown.outputs.truncate(1);
    unknown.outputs[0].quantity = "temperature".into();
    let err = identify(&truth, &[unknown], &opts).unwrap_err();
    assert!(err.to_string().contains("temperature[0]"), "{err}");
    let mut empty = good.clone();
    empty.input.clear();
    assert_eq!(
        identify(&truth, &[empty], &opts).unwrap_err(),
        IdentifyError::MissingInput { segment: 0 }
    );
    let mut short = good.clone();
    short.input.truncate(600);
    short
        .outputs
        .iter_mut()
        .for_each(|c| c.values.truncate(600));
    assert!(matches!(
        identify(&truth, &[short], &opts),
        Err(IdentifyError::TooShort { segment: 0, .. })
    ));
    let mut nan = good.clone();
    nan.outputs[1].values[2000] = f64::NAN;
    nan.outputs[1].values[2100] = f64::NAN;
    let err = identify(&truth, &[nan], &opts).unwrap_err();
    assert_eq!(
        err.to_string(),
        "segment 0: channel `top_acceleration_m_per_s2` has 2 NaN or infinite samples between 1.0000 s and 1.0500 s"
    );
    let mut clipped = good.clone();
    let v = &mut clipped.outputs[0].values;
    let limit = 0.8 * v.iter().copied().fold(0.0, f64::max);
    v.iter_mut().for_each(|x| *x = x.min(limit));
    assert!(matches!(
        identify(&truth, &[clipped], &opts),
        Err(IdentifyError::Clipped { segment: 0, ref channel, .. }) if channel == "voltage_v"
    ));
    // A channel the model does not know is left out with a warning.
    let mut extra = good;
    extra.outputs.push(MeasuredChannel {
        quantity: "temperature".into(),
        harvester: 0,
        values: vec![20.0; extra.input.len()],
    });
    let id = identify(&truth, &[extra], &opts).unwrap();
    assert!(
        id.warnings.iter().any(|w| w.contains("temperature")),
        "{:?}",
        id.warnings
    );
}

#[test]
#[cfg_attr(debug_assertions, ignore = "numeric: run with cargo test --release")]
fn vehicle_rigs_with_other_drives_are_recovered() {
    for (path, seed) in [
        ("rigs/quarter-car-double-speed.toml", 1),
        ("rigs/quarter-car-indirect.toml", 2),
    ] {
        let truth = rig(path);
        let data = record(&truth, &random(seed), 60.0, &THREE, seed);
        let id = identify(&start(&truth, seed), &[data], &Options::default()).unwrap();
        let (err, key) = worst_error(&truth, &id);
        assert!(err < 0.005, "{path}: {key} off by {err:e}");
    }
}

#[test]
#[cfg_attr(debug_assertions, ignore = "numeric: run with cargo test --release")]
fn a_warm_refit_of_a_new_window_stays_on_the_truth() {
    let truth = rig(THESIS);
    let first = record(&truth, &random(11), 20.0, &THREE, 11);
    let id = identify(&start(&truth, 3), &[first], &Options::default()).unwrap();
    let window = record(&truth, &random(12), 10.0, &THREE, 12);
    let again = refit(&start(&truth, 3), &[window], &id.warm, 10).unwrap();
    let (err, key) = worst_error(&truth, &again);
    assert!(err < 0.005, "{key} off by {err:e}");
    assert!(again.fit.iterations <= 5, "{}", again.fit.iterations);
}

#[test]
#[ignore = "benchmark: cargo test --release --lib identify_bench -- --ignored --nocapture"]
fn identify_bench() {
    let figures = bench(&rig(THESIS), 1).unwrap();
    eprintln!("{}", serde_json::to_string_pretty(&figures).unwrap());
}
