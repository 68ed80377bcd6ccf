//! Impact reports of a simulated hammer test with a known answer: the
//! hammer rig (thesis Table 3.1 masses, its harvester at 10 ohm) hit on
//! the top mass, integrated from its own equations, not from the FRF the
//! report draws.

use super::*;
use crate::identify::modal::{ModalRequest, analyse};
use crate::recording::{ChannelGroup, ChannelInfo, SampleBlock};
use crate::rig::Rig;
use rand::{RngExt, SeedableRng};

const RATE_HZ: f64 = 500.0;
const SUB: usize = 20;
const HITS: usize = 3;
const SPACING_S: f64 = 8.0;
const PULSE_S: f64 = 0.04;

fn hammer_rig() -> Rig {
    Rig::parse(
        include_str!("../../rigs/thesis-2dof-hammer.toml"),
        "thesis-2dof-hammer",
        &[],
    )
    .expect("rig")
}

fn force_at(t: f64) -> f64 {
    let s = t - 1.0;
    if s < 0.0 {
        return 0.0;
    }
    let (k, within) = ((s / SPACING_S).floor() as usize, s % SPACING_S);
    if k >= HITS || within >= PULSE_S {
        return 0.0;
    }
    100.0 * (PI * within / PULSE_S).sin()
}

/// States (q, q', i): M q'' = -K q - C q' + b F - sum G s i and
/// L i' = G s^T q' - R i, the equations of `mechanics`, base still.
fn derivative(m: &Mechanics, x: &DVector<f64>, f: f64) -> DVector<f64> {
    let n = m.dof();
    let (q, v) = (x.rows(0, n).into_owned(), x.rows(n, n).into_owned());
    let mut force = -&m.stiffness * &q - &m.damping * &v + &m.corners[0].body * f;
    let mut dx = DVector::zeros(x.len());
    for (h, t) in m.transducers.iter().enumerate() {
        let i = x[2 * n + h];
        force -= &t.strut * (t.gain_v_s_per_m * i);
        dx[2 * n + h] = (t.gain_v_s_per_m * t.strut.dot(&v) - t.circuit_resistance_ohm() * i)
            / t.coil_inductance_h;
    }
    let acc = m.mass.clone().lu().solve(&force).expect("mass matrix");
    dx.rows_mut(0, n).copy_from(&v);
    dx.rows_mut(n, n).copy_from(&acc);
    dx
}

/// Rows (force, bottom acceleration, top acceleration) at `RATE_HZ`, RK4 at
/// `SUB` steps a sample, 1 % Gaussian noise (of each column's peak).
fn simulate(m: &Mechanics, seconds: f64) -> Vec<[f64; 3]> {
    let n = m.dof();
    let mut x = DVector::zeros(2 * n + m.transducers.len());
    let h = 1.0 / (RATE_HZ * SUB as f64);
    let mut rows = Vec::new();
    for k in 0..(seconds * RATE_HZ) as usize {
        let t = k as f64 / RATE_HZ;
        let f = force_at(t);
        let dx = derivative(m, &x, f);
        let a = dx.rows(n, n).into_owned();
        let c = &m.corners[0];
        rows.push([f, c.wheel.dot(&a), c.body.dot(&a)]);
        for j in 0..SUB {
            let s = t + j as f64 * h;
            let k1 = derivative(m, &x, force_at(s));
            let k2 = derivative(m, &(&x + &k1 * (h / 2.0)), force_at(s + h / 2.0));
            let k3 = derivative(m, &(&x + &k2 * (h / 2.0)), force_at(s + h / 2.0));
            let k4 = derivative(m, &(&x + &k3 * h), force_at(s + h));
            x += (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (h / 6.0);
        }
    }
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(13);
    let peaks: Vec<f64> = (0..3)
        .map(|c| rows.iter().fold(0.0f64, |a, r| a.max(r[c].abs())))
        .collect();
    for r in rows.iter_mut() {
        for c in 0..3 {
            // Sum of 12 uniforms: near-Gaussian, unit variance.
            let g: f64 = (0..12).map(|_| rng.random_range(0.0..1.0)).sum::<f64>() - 6.0;
            r[c] += 0.01 * peaks[c] * g;
        }
    }
    rows
}

fn groups_and_blocks(rows: &[[f64; 3]]) -> (Vec<ChannelGroup>, Vec<SampleBlock>) {
    let groups = vec![ChannelGroup {
        name: "daq".into(),
        channels: vec![
            ChannelInfo::new("f_hammer", "impact_force", "N"),
            ChannelInfo::new("a_bottom", "bottom_acceleration", "m/s^2"),
            ChannelInfo::new("a_top", "top_acceleration", "m/s^2"),
        ],
    }];
    let mut b = SampleBlock::new(0, 0, 0);
    for (k, r) in rows.iter().enumerate() {
        b.push_row((k as f64 / RATE_HZ * 1e9).round() as i64, r);
    }
    (groups, vec![b])
}

#[test]
fn a_simulated_hammer_test_gives_the_models_modes_and_frf() {
    let rig = hammer_rig();
    let model = Model::from_rig_finite(&rig).unwrap();
    let rows = simulate(&model.mechanics, 1.0 + HITS as f64 * SPACING_S);
    let (groups, blocks) = groups_and_blocks(&rows);
    let analysis = analyse(&groups, &blocks, &ModalRequest::default()).unwrap();
    let force: Vec<f64> = rows.iter().map(|r| r[0]).collect();
    let report = build(&[ImpactRecording {
        file: "sim".into(),
        rig_name: rig.name.clone(),
        analysis: &analysis,
        force: &force,
        load_ohm: rig.load_resistance_ohm(),
        quality: BTreeMap::new(),
        model: Some(&model),
    }])
    .unwrap();
    assert_eq!(report.segments.len(), 1, "{:?}", report.warnings);
    let s = &report.segments[0];
    assert_eq!(s.kind, SegmentKind::Impact);
    // The first hit is at 1 s: the segment starts in its window.
    assert!((0.0..=1.0).contains(&s.from_s), "from {} s", s.from_s);
    assert!(
        s.to_s > 1.0 + (HITS - 1) as f64 * SPACING_S,
        "to {} s",
        s.to_s
    );
    let imp = s.impact.as_ref().unwrap();
    assert_eq!((imp.method, imp.averages), ("impact", HITS));
    assert_eq!(imp.frf_over, "impact_force");
    assert_eq!(imp.h1["a_top"].unit, "m/s^2 per N");
    let truth = &imp.model_modes[0];
    for ch in ["a_top", "a_bottom"] {
        let found = &imp.modes[ch][0];
        let f = found.natural_frequency_hz;
        let rel = (f - truth.natural_frequency_hz).abs() / truth.natural_frequency_hz;
        assert!(rel < 0.01, "{ch}: {f} Hz against {truth:?}");
        // The peak |H1| against the model FRF per newton at that frequency.
        let q = if ch == "a_top" {
            "top_acceleration"
        } else {
            "bottom_acceleration"
        };
        let model_h = model_frf_per_newton(&model.mechanics, &[(ch.into(), q.into())], &[f]);
        let m = model_h[ch][0][1];
        let rel = (found.magnitude - m).abs() / m;
        assert!(rel < 0.02, "{ch}: |H1| {} against {m}", found.magnitude);
        // Loss factor: the half-power method on a 4x padded record.
        let rel = (found.loss_factor - truth.loss_factor).abs() / truth.loss_factor;
        assert!(rel < 0.05, "{ch}: loss factor {found:?} against {truth:?}");
    }
    assert!(!imp.model_frf["a_top"].is_empty());
    assert!(report.fit.is_none() && report.fit_note.is_some());
}

#[test]
fn the_model_frf_tends_to_the_static_compliance() {
    let rig = hammer_rig();
    let m = Model::from_rig_finite(&rig).unwrap().mechanics;
    let ch = [("x".to_string(), "top_displacement".to_string())];
    let h = model_frf_per_newton(&m, &ch, &[1e-3])["x"][0][1];
    let c = &m.corners[0];
    let compliance = m.stiffness.clone().lu().solve(&c.body).unwrap();
    let truth = c.body.dot(&compliance);
    assert!((h - truth).abs() < 1e-4 * truth, "{h} against {truth}");
    // m/s^2 per N at 1 kHz: the top mass alone (1 / m2).
    let ch = [("a".to_string(), "top_acceleration".to_string())];
    let h = model_frf_per_newton(&m, &ch, &[1000.0])["a"][0][1];
    let m2 = c.body.dot(&(&m.mass * &c.body));
    assert!((h * m2 - 1.0).abs() < 0.02, "{h} against 1/{m2}");
}
