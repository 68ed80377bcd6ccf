//! Model checks against physics: passivity, energy balance, time domain
//! against frequency domain, modes against response peaks. (The checks
//! against the thesis's figures run on the shipped rig files, in
//! `tests/thesis.rs`.)

use super::frf::{self, C64, InputPattern};
use super::*;
use crate::rig::{Body, Corner, Drive, Harvester, Layout, Rig, RigModel};
use nalgebra::{DMatrix, DVector};
use rand::{RngExt, SeedableRng};
use std::f64::consts::PI;

pub(crate) fn table_3_1() -> Rig {
    Rig {
        name: "thesis-2dof-halbach".into(),
        description: String::new(),
        model: Some(RigModel {
            layout: Layout::QuarterCar {
                corner: Corner {
                    m1_kg: 3.99,
                    k1_n_per_m: 9188.0,
                    c1_ns_per_m: 12.0,
                    k2_n_per_m: 8666.0,
                    c2_ns_per_m: 50.0,
                },
                m2_kg: 1.59,
            },
            drive: Drive::Direct {
                magnet_mass_kg: 0.0,
                coil_mass_kg: 0.0,
                mechanical_damping_ns_per_m: 0.0,
            },
            harvester: Harvester {
                bl_tm: 2.8,
                coil_resistance_ohm: 10.0,
                coil_inductance_h: 0.00415,
                load_resistance_ohm: 10.0,
            },
        }),
        text: String::new(),
        origin: "<test>".into(),
        overrides: Vec::new(),
        channels: Vec::new(),
        sources: Vec::new(),
    }
}

const CAR_CORNER: Corner = Corner {
    m1_kg: 40.0,
    k1_n_per_m: 130000.0,
    c1_ns_per_m: 264.7,
    k2_n_per_m: 26000.0,
    c2_ns_per_m: 520.0,
};
const CAR_HARVESTER: Harvester = Harvester {
    bl_tm: 6.5,
    coil_resistance_ohm: 113.0,
    coil_inductance_h: 0.000094,
    load_resistance_ohm: 113.0,
};

fn double_speed() -> Drive {
    Drive::DoubleSpeed {
        magnet_mass_kg: 2.428,
        coil_mass_kg: 1.256,
        pinion_mass_kg: 0.5,
        pinion_inertia_kg_m2: 0.0000203,
        pinion_radius_m: 0.015,
        amplification: 1.0,
        mechanical_damping_ns_per_m: 32.0,
    }
}

fn indirect() -> Drive {
    Drive::Indirect {
        gear_ratio: 22.6,
        rotor_radius_m: 0.01,
        equivalent_radius_m: 0.033,
        equivalent_mass_kg: 12.8,
        loss_damping_ns_per_m: 9.6,
    }
}

fn quarter_car(drive: Drive) -> Rig {
    Rig {
        name: format!("quarter-car {drive:?}"),
        model: Some(RigModel {
            layout: Layout::QuarterCar {
                corner: CAR_CORNER,
                m2_kg: 260.0,
            },
            drive,
            harvester: CAR_HARVESTER,
        }),
        ..table_3_1()
    }
}

fn body(roll: bool) -> Body {
    Body {
        mass_kg: if roll { 1040.0 } else { 520.0 },
        pitch_inertia_kg_m2: if roll { 1500.0 } else { 750.0 },
        roll_inertia_kg_m2: if roll { 1500.0 } else { 0.0 },
        front_axle_m: 1.6,
        rear_axle_m: 1.6,
        left_track_m: if roll { 0.7 } else { 0.0 },
        right_track_m: if roll { 0.7 } else { 0.0 },
    }
}

fn half_car() -> Rig {
    Rig {
        name: "half-car".into(),
        model: Some(RigModel {
            layout: Layout::HalfCar {
                body: body(false),
                front: CAR_CORNER,
                rear: CAR_CORNER,
            },
            drive: indirect(),
            harvester: CAR_HARVESTER,
        }),
        ..table_3_1()
    }
}

fn full_car() -> Rig {
    Rig {
        name: "full-car".into(),
        model: Some(RigModel {
            layout: Layout::FullCar {
                body: body(true),
                front: CAR_CORNER,
                rear: CAR_CORNER,
            },
            drive: indirect(),
            harvester: CAR_HARVESTER,
        }),
        ..table_3_1()
    }
}

fn all_rigs() -> Vec<Rig> {
    vec![
        table_3_1(),
        quarter_car(double_speed()),
        quarter_car(indirect()),
        half_car(),
        full_car(),
    ]
}

fn road() -> InputPattern {
    InputPattern::Road {
        speed_m_per_s: 20.0 / 3.6,
    }
}

#[test]
fn every_mode_decays_with_the_source_off() {
    for rig in all_rigs() {
        let model = Model::from_rig(&rig).unwrap();
        let eig = model.ss.a.complex_eigenvalues();
        for l in eig.iter() {
            assert!(l.re < 0.0, "{}: eigenvalue {l} does not decay", rig.name);
        }
    }
}

/// Stored energy: kinetic + spring + magnetic, with the base at rest.
fn stored_energy(model: &Model, x: &DVector<f64>) -> f64 {
    let n = model.mechanics.dof();
    let q = x.rows(0, n).into_owned();
    let v = x.rows(n, n).into_owned();
    let coils: f64 = model
        .mechanics
        .transducers
        .iter()
        .enumerate()
        .map(|(j, t)| 0.5 * t.coil_inductance_h * x[2 * n + j].powi(2))
        .sum();
    model.mechanics.energy_j(&q, &v) + coils
}

#[test]
fn free_decay_only_loses_energy() {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
    for rig in all_rigs() {
        let model = Model::from_rig(&rig).unwrap();
        let nx = model.ss.states();
        let x0 = DVector::from_fn(nx, |_, _| rng.random_range(-1e-2..1e-2));
        let disc = Discrete::new(&model.ss, 5000.0, Hold::First);
        let m = model.ss.inputs();
        let zeros = DMatrix::zeros(m, 1);
        let mut x = x0;
        let mut e_prev = stored_energy(&model, &x);
        for _ in 0..10000 {
            // One step of the exact recurrence with the input at rest.
            x = &disc.phi * &x + &disc.bd * &zeros;
            let e = stored_energy(&model, &x);
            assert!(
                e <= e_prev * (1.0 + 1e-12) + 1e-18,
                "{}: energy rose from {e_prev} to {e}",
                rig.name
            );
            e_prev = e;
        }
        let e0 = stored_energy(&model, &DVector::from_element(nx, 1e-2));
        assert!(
            e_prev < 0.5 * e0,
            "{}: did not decay ({e_prev} J of {e0} J left)",
            rig.name
        );
    }
}

/// Mean power over a period of the product of two phasors.
fn mean_product(a: C64, b: C64) -> f64 {
    0.5 * (a * b.conj()).re
}

#[test]
fn steady_sine_energy_balance() {
    for rig in all_rigs() {
        let model = Model::from_rig(&rig).unwrap();
        let (mech, ss) = (&model.mechanics, &model.ss);
        let n = mech.dof();
        for pattern in [road(), InputPattern::Single(0)] {
            for f in [1.3, 6.2, 9.65, 14.0, 23.0] {
                let w = 2.0 * PI * f;
                let jw = C64::new(0.0, w);
                let (x, u) = frf::state_response(ss, &pattern, f);
                let y = frf::response(ss, &pattern, f);
                let q: DVector<C64> = x.rows(0, n).into_owned();
                let qd = &q * jw;
                // Power the base delivers through each tyre.
                let input: f64 = (0..ss.harvesters())
                    .map(|h| {
                        let k = mech.corners[h].input;
                        let force = y[ss
                            .output_index(
                                &ss.outputs
                                    .iter()
                                    .find(|o| o.quantity == "base_force" && o.harvester == Some(h))
                                    .unwrap()
                                    .name,
                            )
                            .unwrap()];
                        mean_product(force, u[k] * jw)
                    })
                    .sum();
                let mut lost = 0.0;
                for d in &mech.dampers {
                    let mut v: C64 = d.p.iter().zip(qd.iter()).map(|(p, v)| v * *p).sum();
                    if let Some(k) = d.input {
                        v -= u[k] * jw;
                    }
                    lost += d.c_ns_per_m * mean_product(v, v);
                }
                for (h, t) in mech.transducers.iter().enumerate() {
                    let i = x[2 * n + h];
                    lost += t.circuit_resistance_ohm() * mean_product(i, i);
                }
                let scale = input.abs().max(lost.abs()).max(1e-30);
                assert!(
                    (input - lost).abs() / scale < 1e-8,
                    "{} at {f} Hz: input {input} W, dissipated {lost} W",
                    rig.name
                );
                assert!(input > 0.0, "{} at {f} Hz: base takes power out", rig.name);
            }
        }
    }
}

/// Amplitude and phase of `y` at `f` over whole periods (least squares on
/// sin and cos).
fn fit_phasor(y: &[f64], t0: f64, rate: f64, f: f64) -> C64 {
    let (mut sc, mut ss, mut cc, mut ys, mut yc) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for (k, v) in y.iter().enumerate() {
        let t = t0 + k as f64 / rate;
        let (s, c) = (2.0 * PI * f * t).sin_cos();
        sc += s * c;
        ss += s * s;
        cc += c * c;
        ys += v * s;
        yc += v * c;
    }
    let det = ss * cc - sc * sc;
    let b_sin = (ys * cc - yc * sc) / det;
    let a_cos = (yc * ss - ys * sc) / det;
    // y = a cos + b sin = Re((a - j b) e^{jwt})
    C64::new(a_cos, -b_sin)
}

fn sine_input(
    ss: &StateSpace,
    pattern: &InputPattern,
    f: f64,
    rate: f64,
    count: usize,
) -> InputBlock {
    let m = ss.inputs();
    let delays = pattern.delays_s(ss);
    let w = 2.0 * PI * f;
    let active = |i: usize| match pattern {
        InputPattern::Single(k) => i == *k,
        InputPattern::Road { .. } => true,
    };
    let wave = |deriv: u32| {
        DMatrix::from_fn(m, count, |i, k| {
            if !active(i) {
                return 0.0;
            }
            let t = k as f64 / rate - delays[i];
            // cos(w t) and its derivatives.
            match deriv {
                0 => (w * t).cos(),
                1 => -w * (w * t).sin(),
                _ => -w * w * (w * t).cos(),
            }
        })
    };
    InputBlock {
        displacement: wave(0),
        velocity: wave(1),
        acceleration: wave(2),
    }
}

#[test]
fn time_domain_steady_state_equals_frequency_response() {
    for rig in [table_3_1(), quarter_car(double_speed()), half_car()] {
        let model = Model::from_rig(&rig).unwrap();
        let ss = &model.ss;
        let slowest = frf::modes(ss)
            .iter()
            .map(|m| m.damping_ratio * m.natural_freq_hz * 2.0 * PI)
            .fold(f64::INFINITY, f64::min);
        let settle_s = 30.0 / slowest;
        for f in [3.0, 6.2, 14.0] {
            let rate = 2000.0;
            let periods = (settle_s * f).ceil() + 20.0;
            let count = (periods / f * rate).round() as usize;
            let input = sine_input(ss, &road(), f, rate, count);
            let mut sim = Simulator::new(Discrete::new(ss, rate, Hold::First));
            // Two blocks, to exercise continuation.
            let half = count / 2;
            let first = InputBlock {
                displacement: input.displacement.columns(0, half).into_owned(),
                velocity: input.velocity.columns(0, half).into_owned(),
                acceleration: input.acceleration.columns(0, half).into_owned(),
            };
            let rest = InputBlock {
                displacement: input.displacement.columns(half, count - half).into_owned(),
                velocity: input.velocity.columns(half, count - half).into_owned(),
                acceleration: input.acceleration.columns(half, count - half).into_owned(),
            };
            sim.run(&first);
            let y = sim.run(&rest);
            let tail = (10.0 / f * rate).round() as usize;
            let start = y.ncols() - tail;
            let t0 = (count - tail) as f64 / rate;
            let expect = frf::response(ss, &road(), f);
            for (o, def) in ss.outputs.iter().enumerate() {
                let row: Vec<f64> = (start..y.ncols()).map(|k| y[(o, k)]).collect();
                let got = fit_phasor(&row, t0, rate, f);
                let scale = expect
                    .iter()
                    .map(|v| v.norm())
                    .fold(0.0, f64::max)
                    .max(1e-300);
                let tol = 2e-4 * expect[o].norm().max(1e-6 * scale);
                assert!(
                    (got - expect[o]).norm() <= tol,
                    "{} {} at {f} Hz: time domain {got}, frequency domain {}",
                    rig.name,
                    def.name,
                    expect[o]
                );
            }
        }
    }
}

#[test]
fn zero_order_hold_lags_half_a_sample() {
    let model = Model::from_rig(&table_3_1()).unwrap();
    let ss = &model.ss;
    let (f, rate) = (6.2, 200.0);
    let count = (60.0 * rate) as usize;
    let input = sine_input(ss, &InputPattern::Single(0), f, rate, count);
    let v = ss.voltage_index(0);
    let phase = |hold| {
        let y = Simulator::new(Discrete::new(ss, rate, hold)).run(&input);
        let tail = (20.0 / f * rate) as usize;
        let row: Vec<f64> = (count - tail..count).map(|k| y[(v, k)]).collect();
        fit_phasor(&row, (count - tail) as f64 / rate, rate, f).arg()
    };
    let lag = phase(Hold::First) - phase(Hold::Zero);
    let expected = PI * f / rate;
    // Images of the held input alias back onto the fundamental, so the lag
    // is half a sample to within a few percent, not exactly.
    assert!(
        (lag - expected).abs() < 0.05 * expected,
        "zero-order hold lags {lag} rad, expected {expected}"
    );
}

#[test]
fn power_peaks_sit_on_natural_frequencies() {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
    let mut rigs = all_rigs();
    for _ in 0..20 {
        let mut rig = table_3_1();
        if let Layout::QuarterCar { corner, m2_kg } = &mut rig.model.as_mut().unwrap().layout {
            let mut jitter = |v: &mut f64| *v *= rng.random_range(0.7..1.3);
            jitter(&mut corner.m1_kg);
            jitter(m2_kg);
            jitter(&mut corner.k1_n_per_m);
            jitter(&mut corner.k2_n_per_m);
            jitter(&mut corner.c2_ns_per_m);
        }
        rigs.push(rig);
    }
    for rig in rigs {
        let model = Model::from_rig(&rig).unwrap();
        // In a vehicle the body modes (heave, pitch, roll at 0.8-1.9 Hz,
        // 5-10 % damped) lie close together and one wheel's harvester sees
        // a blend of them, whose power peaks (weighted by w^2) fall up to
        // 9 % away from any single mode: only the wheel-hop peaks (above
        // 5 Hz) are held to the modes there.
        let vehicle = model.mechanics.dof() > 2;
        let modes = frf::modes(&model.ss);
        let mut peaks = frf::resonances(&model.ss, &InputPattern::Single(0), 0, 1.0, 0.3, 40.0);
        if vehicle {
            peaks.retain(|p| p.freq_hz > 5.0);
        }
        assert!(!peaks.is_empty(), "{}: no power peak", rig.name);
        for p in peaks {
            // A heavily damped mode (zeta 0.3) peaks near its damped
            // frequency, a lightly damped one at either.
            let nearest = modes
                .iter()
                .flat_map(|m| [m.natural_freq_hz, m.damped_freq_hz])
                .map(|f| (f - p.freq_hz).abs() / f)
                .fold(f64::INFINITY, f64::min);
            assert!(
                nearest < 0.03,
                "{}: power peak at {} Hz is {:.1} % from every mode {modes:?}",
                rig.name,
                p.freq_hz,
                nearest * 100.0
            );
        }
    }
}

#[test]
fn undamped_frequencies_match_the_thesis_eigen_analysis() {
    // Section 3.6: "the calculated natural frequencies are 6.1 Hz and 14.6 Hz".
    let model = Model::from_rig(&table_3_1()).unwrap();
    let f = frf::undamped_frequencies_hz(&model.mechanics.mass, &model.mechanics.stiffness);
    assert!(
        (f[0] - 6.1).abs() < 0.06 && (f[1] - 14.6).abs() < 0.06,
        "{f:?}"
    );
}

#[test]
fn zero_inductance_coil_is_a_damper() {
    let mut rig = table_3_1();
    rig.model.as_mut().unwrap().harvester.coil_inductance_h = 0.0;
    let model = Model::from_rig(&rig).unwrap();
    assert_eq!(model.ss.states(), 4, "no current state without inductance");
    // The voltage follows the relative velocity: V = R Bl v / (R + R_e).
    let y = frf::response(&model.ss, &InputPattern::Single(0), 7.0);
    let v = y[model.ss.output_index("voltage_v").unwrap()];
    let rel = y[model.ss.output_index("relative_velocity_m_per_s").unwrap()];
    let expect = rel * (10.0 * 2.8 / 20.0);
    assert!(
        (v - expect).norm() < 1e-12 * expect.norm(),
        "{v} vs {expect}"
    );
}

#[test]
fn double_speed_coil_does_not_move_in_a_rigid_translation() {
    // A rigid translation (both masses together) must not induce a voltage:
    // the thesis's eq 4.6 coil speed x2' - 2 x1' would.
    let model = Model::from_rig(&quarter_car(double_speed())).unwrap();
    let t = &model.mechanics.transducers[0];
    let rigid = DVector::from_element(2, 1.0);
    assert_eq!(t.strut.dot(&rigid), 0.0);
    assert!((t.gain_v_s_per_m - 2.0 * 6.5).abs() < 1e-12);
}
