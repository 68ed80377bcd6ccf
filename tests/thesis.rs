//! The shipped rig files against what the thesis reports. Where the model
//! disagrees with a figure, the test says which and why.

use rigscope::model::frf::{self, InputPattern, Resonance};
use rigscope::model::{Model, StateSpace};
use rigscope::rig::Rig;
use std::path::Path;

fn rig(name: &str) -> Rig {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("rigs")
        .join(format!("{name}.toml"));
    Rig::load(&path, &[]).unwrap_or_else(|e| panic!("{e}"))
}

fn model(name: &str) -> Model {
    Model::from_rig(&rig(name)).unwrap()
}

fn peaks(ss: &StateSpace, amplitude_m: f64) -> Vec<Resonance> {
    frf::resonances(ss, &InputPattern::Single(0), 0, amplitude_m, 0.5, 30.0)
}

fn near(value: f64, expected: f64, tolerance: f64) -> bool {
    (value - expected).abs() <= tolerance * expected.abs()
}

#[test]
fn table_3_1_rig_power_peaks_at_2_mm() {
    // Fig 3.9 and Table 3.3: peaks at 6.2 Hz and 14 Hz, 0.025 W at the first.
    let m = model("thesis-2dof-halbach");
    let p = peaks(&m.ss, 0.002);
    assert_eq!(p.len(), 2, "{p:?}");
    assert!(
        near(p[0].freq_hz, 6.2, 0.03),
        "first peak {} Hz",
        p[0].freq_hz
    );
    assert!(
        near(p[1].freq_hz, 14.0, 0.03),
        "second peak {} Hz",
        p[1].freq_hz
    );
    assert!(
        near(p[0].power_w, 0.025, 0.05),
        "first peak {} W",
        p[0].power_w
    );
    assert!(
        p[1].power_w < 0.25 * p[0].power_w,
        "the first peak dominates (section 3.7.1)"
    );
}

#[test]
fn table_3_1_rig_best_load_at_12_hz_is_the_coil_resistance() {
    // Fig 3.11: at 12 Hz and 2 mm the power peaks when R equals R_e = 10 ohm.
    let base = rig("thesis-2dof-halbach");
    let power = |r: f64| {
        let m =
            Model::from_rig(&base.with_value("harvester.load_resistance_ohm", r).unwrap()).unwrap();
        let y = frf::response(&m.ss, &InputPattern::Single(0), 12.0);
        frf::harvester_peak(&m.ss, 0, &y, 0.002).1
    };
    let loads: Vec<f64> = (0..=490).map(|k| 1.0 + 0.1 * k as f64).collect();
    let best = loads
        .iter()
        .copied()
        .max_by(|a, b| power(*a).total_cmp(&power(*b)))
        .unwrap();
    assert!(near(best, 10.0, 0.02), "best load {best} ohm");
}

#[test]
fn table_4_2_quarter_car_wheel_hop_and_double_speed_voltage() {
    // Section 4.2.5: wheel hop near 9.7 Hz (9.65 Hz with the magnets on the
    // wheel); Fig 4.13 at 2 mm: about 1 V direct, 2 V double speed.
    let direct = peaks(&model("quarter-car-direct").ss, 0.002);
    let double = peaks(&model("quarter-car-double-speed").ss, 0.002);
    let hop_d = direct.last().unwrap();
    let hop_2 = double.last().unwrap();
    assert!(
        near(hop_d.freq_hz, 9.7, 0.02),
        "direct hop {} Hz",
        hop_d.freq_hz
    );
    assert!(
        near(hop_d.voltage_v, 1.0, 0.15),
        "direct {} V",
        hop_d.voltage_v
    );
    assert!(
        near(hop_2.voltage_v, 2.0, 0.15),
        "double speed {} V",
        hop_2.voltage_v
    );
    let ratio = hop_2.voltage_v / hop_d.voltage_v;
    // Twice the coil speed, less a little for the added coil and pinion
    // inertia and the 32 N s/m friction of the racks.
    assert!(near(ratio, 2.0, 0.1), "double-speed voltage ratio {ratio}");
    // Fig 4.33b: power over squared amplitude about 2500 W/m^2 (direct).
    let ratio_w_per_m2 = hop_d.power_w / 0.002f64.powi(2);
    assert!(
        near(ratio_w_per_m2, 2500.0, 0.1),
        "direct power ratio {ratio_w_per_m2} W/m^2"
    );
}

#[test]
fn indirect_drive_voltage_gain_is_about_seven_times_direct() {
    // Section 4.3.4: the indirect drive's voltage ratio is 7 times the
    // direct drive's with the same generator, its hop shifted to 8.6 Hz by
    // the mechanism's equivalent mass.
    let direct = peaks(&model("quarter-car-direct").ss, 1.0);
    let indirect = peaks(&model("quarter-car-indirect").ss, 1.0);
    let (d, i) = (direct.last().unwrap(), indirect.last().unwrap());
    let ratio = i.voltage_v / d.voltage_v;
    assert!(
        (6.3..=7.7).contains(&ratio),
        "indirect/direct voltage {ratio}"
    );
    assert!(near(i.freq_hz, 8.6, 0.03), "indirect hop {} Hz", i.freq_hz);
    // Fig 4.33b gives 1.3e5 W/m^2 for the indirect drive; this model gives
    // about 1.2e5: the thesis's own c_L (printed 100 N s/m, 18.3 by its
    // eq 4.26) is replaced by the efficiency loss, see the rig file.
    assert!(
        near(i.power_w, 1.3e5, 0.15),
        "indirect power ratio {} W/m^2",
        i.power_w
    );
}

#[test]
fn full_car_modes_against_table_6_2() {
    // Table 6.2: roll 0.8 Hz, bounce 1.3 Hz, pitch 1.8 Hz, hop 8.6 Hz (x4).
    // The body mass is ours (Table 6.1 prints 40 kg; see the rig file), so
    // the body modes are held to 12 %: the model's bounce is 1.43 Hz, 10 %
    // above the thesis's 1.3 Hz.
    let m = model("full-car-indirect");
    let f: Vec<f64> = frf::modes(&m.ss)
        .iter()
        .map(|m| m.natural_freq_hz)
        .collect();
    assert_eq!(f.len(), 7, "{f:?}");
    for (got, want) in f.iter().zip([0.8, 1.3, 1.8]) {
        assert!(
            near(*got, want, 0.12),
            "body mode {got} Hz, thesis {want} Hz"
        );
    }
    for got in &f[3..] {
        assert!(near(*got, 8.6, 0.03), "hop mode {got} Hz");
    }
}

#[test]
fn half_car_system_8_wheel_hop_is_overdamped() {
    // The optimised System 8 (Table 5.7) pairs 2000 N s/m struts with a
    // k_e = 0.2 V s/rad generator geared 30:1 into 20 ohm: G = k_e j / r_e
    // = 182 V s/m, an electrical damping G^2 / (R + R_e) = 1650 N s/m. That
    // is what broadens its harvesting band (Table 5.3: 5.6 Hz); it also
    // leaves only the two body modes oscillating, the wheel hop overdamped.
    let m = model("half-car-indirect");
    let t = &m.mechanics.transducers[0];
    let c_e = t.gain_v_s_per_m.powi(2) / t.circuit_resistance_ohm();
    assert!(near(c_e, 1650.0, 0.01), "electrical damping {c_e} N s/m");
    let f: Vec<f64> = frf::modes(&m.ss)
        .iter()
        .map(|m| m.natural_freq_hz)
        .collect();
    assert_eq!(f.len(), 2, "oscillatory modes {f:?}");
    assert!(f.iter().all(|f| *f < 5.0), "{f:?}");
    let peaks = frf::resonances(
        &m.ss,
        &InputPattern::Road {
            speed_m_per_s: 20.0 / 3.6,
        },
        0,
        1.0,
        0.5,
        30.0,
    );
    assert!(!peaks.is_empty());
}
