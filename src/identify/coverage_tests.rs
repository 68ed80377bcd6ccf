//! Interval coverage over many seeds: simulated quarter-car road records
//! (`rigs/quarter-car-road.toml`, ISO 8608 class C at 40 km/h, 60 s at
//! 1 kHz, 1 % noise on the outputs and the wheel accelerometer's own
//! noise, 0.35 % of its RMS as the rig file's `noise_rms = 0.01` on about
//! 2.9 m/s^2) fitted as a suspension stage; how often the 95 % intervals
//! cover the truth, and where the errors come from. Slow (40 and 32 fits
//! of 60 000 samples, 51 s together at a load average of 8 on two
//! cores): `#[ignore]`d.

use super::stage;
use super::synth::{self, Channels, Recipe};
use super::*;
use crate::model::frf::InputPattern;

fn rig(path: &str) -> Rig {
    let text = std::fs::read_to_string(format!("{}/{path}", env!("CARGO_MANIFEST_DIR")))
        .expect("rig file");
    Rig::parse(&text, path, &[]).expect("rig parses")
}

const OUTPUTS: [(&str, usize); 4] = [
    ("top_acceleration", 0),
    ("relative_displacement", 0),
    ("voltage", 0),
    ("current", 0),
];

fn road(truth: &Rig, seed: u64) -> Dataset {
    road_with(truth, seed, (0.01, 0.0035), 1000.0)
}

/// A road record with `(output, input)` noise relative to each channel's
/// RMS, at `rate_hz` (simulated at 10 times that and decimated).
fn road_with(truth: &Rig, seed: u64, (noise, input_noise): (f64, f64), rate_hz: f64) -> Dataset {
    let excitation = format!("road:class=C,speed_kmh=40,seed={seed}");
    let recipe = Recipe {
        excitation: &excitation,
        duration_s: 60.0,
        skip_s: 2.0,
        rate_hz,
        input_kind: BaseInput::Acceleration,
        quantities: &[],
        noise,
        seed,
    };
    let channels = Channels {
        input: ("bottom_acceleration", 0),
        outputs: &OUTPUTS,
        pattern: InputPattern::Single(0),
        input_noise,
    };
    synth::record(truth, &recipe, &channels)
}

/// The quarter-car road rig, its stage's default keys and the options
/// that fit them.
fn stage_fit() -> (Rig, Vec<String>, Options) {
    let truth = rig("rigs/quarter-car-road.toml");
    let keys = stage::default_keys(&truth, 0);
    let options = Options {
        keys: keys.clone(),
        stage: Some(0),
        ..Options::default()
    };
    (truth, keys, options)
}

/// Normalised autocorrelation of `x` at `lag`.
fn autocorrelation(x: &[f64], lag: usize) -> f64 {
    let n = x.len();
    let mean = x.iter().sum::<f64>() / n as f64;
    let var: f64 = x.iter().map(|v| (v - mean).powi(2)).sum();
    let cov: f64 = (0..n - lag)
        .map(|k| (x[k] - mean) * (x[k + lag] - mean))
        .sum();
    cov / var
}

#[test]
#[ignore = "slow: 40 fits of 60 s at 1 kHz; cargo test --release -- --ignored"]
fn road_stage_intervals_cover_the_truth_about_95_percent_of_the_time() {
    let (truth, keys, options) = stage_fit();
    let seeds = 1..=40u64;
    let mut covered = vec![0usize; keys.len()];
    let mut z: Vec<Vec<f64>> = vec![Vec::new(); keys.len()];
    for seed in seeds.clone() {
        let d = road(&truth, seed);
        let id = identify(&truth, std::slice::from_ref(&d), &options).expect("fit");
        for (j, key) in keys.iter().enumerate() {
            let p = id.parameter(&stage::display_name(key)).expect("fitted");
            let t = truth.value(key).unwrap();
            covered[j] += usize::from(p.ci95[0] <= t && t <= p.ci95[1]);
            z[j].push((p.value - t) / p.std);
        }
        if seed == 1 {
            let pred = predict(&truth, std::slice::from_ref(&d), &id.warm).expect("predict");
            for (m, ch) in d.outputs.iter().zip(&pred[0].channels) {
                let r: Vec<f64> = m
                    .values
                    .iter()
                    .zip(&ch.values)
                    .map(|(y, p)| y - p)
                    .collect();
                let acf: Vec<String> = [1, 2, 5, 20, 100, 500]
                    .iter()
                    .map(|&l| format!("{l}:{:.3}", autocorrelation(&r, l)))
                    .collect();
                eprintln!("residual autocorrelation {}: {}", m.quantity, acf.join(" "));
            }
        }
    }
    for (j, key) in keys.iter().enumerate() {
        let n = z[j].len() as f64;
        let mean = z[j].iter().sum::<f64>() / n;
        let sd = (z[j].iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
        eprintln!(
            "{key}: covered {}/{n}, error/std mean {mean:.2}, spread {sd:.2}",
            covered[j]
        );
    }
    // Measured (HAC sandwich), seeds 1-40: 37, 36 and 32 of 40 for bl_tm,
    // c2 and k2, error/std mean -0.06, -0.37, 0.13 and spread 1.04, 1.38,
    // 1.70 (seeds 1-20: 18, 18, 16; the classical s^2 (J^T J)^-1 gave 12,
    // 3 and 3 there). c2's and k2's excess spread is the wheel
    // accelerometer's noise, the stage's input (errors in variables,
    // which a covariance of the output residuals does not model): see
    // `where_the_stage_errors_come_from`. Not the residual's colour (a
    // fixed bandwidth of 3000 samples gives the same), so the bound stays
    // 75 % (30 of 40) until the input noise is modelled.
    for (j, key) in keys.iter().enumerate() {
        assert!(
            (30..=40).contains(&covered[j]),
            "{key}: the 95 % intervals covered the truth in {}/40 fits",
            covered[j]
        );
    }
}

/// Where k2's misses come from: on the first seeds, the fit's error in
/// units of the full record's std, with no noise at all (a bias of the
/// model or the decimation), at 2 kHz without noise (a discretisation
/// bias falls as the rate squared), with output noise only (the wheel
/// accelerometer, the stage's input, exact), and with both. Prints; the
/// figures are in the README.
#[test]
#[ignore = "slow: 32 fits of 60 s; cargo test --release -- --ignored --nocapture"]
fn where_the_stage_errors_come_from() {
    let (truth, keys, options) = stage_fit();
    let cases = [
        ("no noise, 1 kHz", (0.0, 0.0), 1000.0),
        ("no noise, 2 kHz", (0.0, 0.0), 2000.0),
        ("output noise only", (0.01, 0.0), 1000.0),
        ("output and input noise", (0.01, 0.0035), 1000.0),
    ];
    for seed in 1..=8u64 {
        let mut line = format!("seed {seed}:");
        let mut std = vec![f64::NAN; keys.len()];
        let mut errors = Vec::new();
        for (name, noise, rate) in cases.iter().rev() {
            let d = road_with(&truth, seed, *noise, *rate);
            let id = identify(&truth, std::slice::from_ref(&d), &options).expect("fit");
            let e: Vec<f64> = (keys.iter().enumerate())
                .map(|(j, key)| {
                    let p = id.parameter(&stage::display_name(key)).expect("fitted");
                    if std[j].is_nan() {
                        std[j] = p.std;
                    }
                    (p.value - truth.value(key).unwrap()) / std[j]
                })
                .collect();
            errors.push(format!(" {name} {e:.2?}"));
        }
        errors.reverse();
        line.push_str(&errors.join(";"));
        eprintln!("{line} (errors / std of the full record, {keys:?})");
    }
}
