//! The joint fit on a four-poster: simulate-then-identify with every
//! wheel driven by its own random displacement (`synth::four_poster`: the
//! whole vehicle at 10 times the data rate, one wheel at a time, summed,
//! decimated, 1 % noise on the outputs), and the body modes of the fitted
//! model against the truth's, computed here by another path.

use super::joint::{self, BodyMode};
use super::synth;
use super::*;
use crate::model::Model;
use nalgebra::{Complex, DMatrix};

fn rig(path: &str) -> Rig {
    let text = std::fs::read_to_string(format!("{}/{path}", env!("CARGO_MANIFEST_DIR")))
        .expect("rig file");
    Rig::parse(&text, path, &[]).expect("rig parses")
}

const FOUR_POSTER: &str = "rigs/full-car-four-poster.toml";
fn record(truth: &Rig, seed: u64) -> Dataset {
    synth::four_poster_random(truth, seed)
}

/// The body modes by another path than `joint::body_modes`: each
/// eigenvector as the right singular vector of `A - lambda I` of least
/// singular value, each body coordinate's mode the one with the largest
/// share of `|phi_i|^2 M_ii`.
fn modes_by_svd(model: &Model) -> Vec<BodyMode> {
    let a = &model.ss.a;
    let (n, nx) = (model.mechanics.dof(), a.nrows());
    let mass = &model.mechanics.mass;
    let pairs: Vec<(Complex<f64>, Vec<f64>)> = (a.complex_eigenvalues().iter())
        .filter(|l| l.im > 1e-6 * l.norm())
        .map(|&l| {
            let m = DMatrix::from_fn(nx, nx, |i, j| {
                Complex::new(a[(i, j)], 0.0) - if i == j { l } else { Complex::new(0.0, 0.0) }
            });
            let svd = m.svd(false, true);
            let k = (0..nx)
                .min_by(|&x, &y| svd.singular_values[x].total_cmp(&svd.singular_values[y]))
                .unwrap();
            let v_t = svd.v_t.unwrap();
            let e: Vec<f64> = (0..n)
                .map(|i| mass[(i, i)] * v_t[(k, i)].norm_sqr())
                .collect();
            let total: f64 = e.iter().sum();
            (l, e.iter().map(|x| x / total).collect())
        })
        .collect();
    let coords = &model.mechanics.coordinates;
    [("z", "heave"), ("pitch", "pitch"), ("roll", "roll")]
        .iter()
        .filter_map(|(c, name)| Some((coords.iter().position(|x| x == c)?, *name)))
        .map(|(i, name)| {
            let (l, _) = pairs
                .iter()
                .max_by(|x, y| x.1[i].total_cmp(&y.1[i]))
                .unwrap();
            BodyMode {
                name: name.into(),
                freq_hz: l.norm() / (2.0 * std::f64::consts::PI),
                damping_ratio: -l.re / l.norm(),
            }
        })
        .collect()
}

#[test]
fn the_body_modes_are_named_by_their_coordinate() {
    let truth = Model::from_rig(&rig(FOUR_POSTER)).unwrap();
    let modes = joint::body_modes(&truth);
    let names: Vec<&str> = modes.iter().map(|m| m.name.as_str()).collect();
    assert_eq!(names, ["heave", "pitch", "roll"]);
    // full-car-indirect.toml's comment: 1.43 Hz bounce, 1.88 Hz pitch and
    // 0.84 Hz roll (rounded there).
    let f: Vec<f64> = modes.iter().map(|m| m.freq_hz).collect();
    assert!((f[0] - 1.43).abs() < 0.01, "{modes:?}");
    assert!((f[1] - 1.88).abs() < 0.01, "{modes:?}");
    assert!((f[2] - 0.84).abs() < 0.01, "{modes:?}");
    let other = modes_by_svd(&truth);
    for (a, b) in modes.iter().zip(&other) {
        assert_eq!(a.name, b.name);
        assert!((a.freq_hz / b.freq_hz - 1.0).abs() < 1e-9, "{a:?} {b:?}");
        assert!(
            (a.damping_ratio / b.damping_ratio - 1.0).abs() < 1e-6,
            "{a:?} {b:?}"
        );
    }
    assert!(
        joint::body_modes(&Model::from_rig(&rig("rigs/quarter-car-indirect.toml")).unwrap())
            .is_empty()
    );
}

#[test]
fn a_four_poster_identifies_the_whole_car_jointly() {
    let truth = rig(FOUR_POSTER);
    let d = record(&truth, 3);
    let keys = joint::default_keys();
    let names: Vec<&str> = keys.iter().map(|k| k.as_str()).collect();
    let start = synth::perturbed(&truth, &names, &[1.15, 0.85, 1.2, 1.1, 0.9]);
    let options = Options {
        keys: keys.clone(),
        ..Options::default()
    };
    let r = identify(&start, std::slice::from_ref(&d), &options).expect("joint fit");
    let mut fitted = truth.clone();
    for (k, (name, p)) in keys.iter().zip(&r.parameters) {
        let want = truth.value(k).unwrap();
        assert!(
            (p.value / want - 1.0).abs() < 0.01,
            "{name}: {} vs {want} ({r:?})",
            p.value
        );
        assert!(p.identifiable && p.std > 0.0, "{name}: {p:?}");
        fitted = fitted.with_value(k, p.value).unwrap();
    }
    let fitted_modes = joint::body_modes(&Model::from_rig(&fitted).unwrap());
    let truth_modes = modes_by_svd(&Model::from_rig(&truth).unwrap());
    assert_eq!(fitted_modes.len(), 3);
    for (f, t) in fitted_modes.iter().zip(&truth_modes) {
        assert_eq!(f.name, t.name);
        assert!((f.freq_hz / t.freq_hz - 1.0).abs() < 0.01, "{f:?} vs {t:?}");
        assert!(
            (f.damping_ratio / t.damping_ratio - 1.0).abs() < 0.01,
            "{f:?} vs {t:?}"
        );
    }
}

#[test]
fn a_joint_fit_without_every_wheels_base_is_refused() {
    let truth = rig(FOUR_POSTER);
    let mut d = record(&truth, 4);
    d.outputs
        .retain(|m| !(m.quantity == "base_displacement" && m.harvester == 2));
    let err = identify(
        &truth,
        &[d],
        &Options {
            keys: joint::default_keys(),
            ..Options::default()
        },
    );
    assert_eq!(
        err.unwrap_err(),
        IdentifyError::MultipleInputs { inputs: 4 }
    );
}

#[test]
fn the_joint_plan_takes_every_wheels_base_and_refuses_a_partial_one() {
    use crate::recording::{ChannelGroup, ChannelInfo};
    let r = rig(FOUR_POSTER);
    let group = |skip: &str| ChannelGroup {
        name: "posters".into(),
        channels: r
            .channels
            .iter()
            .filter(|c| c.name != skip)
            .map(|c| ChannelInfo::new(&c.name, &c.quantity, &c.unit))
            .collect(),
    };
    let plan = FitChannels::find_joint(&r, &[group("")])
        .unwrap()
        .expect("joint");
    assert_eq!(plan.input_name, "z_post_fl");
    let bases: Vec<(&str, usize)> = (plan.outputs.iter())
        .filter(|o| o.quantity == "base_displacement")
        .map(|o| (o.name.as_str(), o.harvester))
        .collect();
    assert_eq!(
        bases,
        [("z_post_fr", 1), ("z_post_rl", 2), ("z_post_rr", 3)]
    );
    assert_eq!(plan.outputs.len(), 3 + 12);
    assert!(
        plan.describe_joint()
            .contains("jointly to all 12 measured outputs")
    );
    let err = FitChannels::find_joint(&r, &[group("z_post_rl")]).unwrap_err();
    assert!(err.contains("none for harvester = 2"), "{err}");
    let quarter = rig("rigs/quarter-car-indirect.toml");
    assert_eq!(FitChannels::find_joint(&quarter, &[group("")]), Ok(None));
}
