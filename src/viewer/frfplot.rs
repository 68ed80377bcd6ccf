//! What the FRF and spectrum panels show, as [`plot::Drawing`]s: the H1
//! estimate only where it can be trusted (bins where the input had power
//! and the output is coherent with it), magnitude in dB and phase in
//! degrees against frequency with the model's over it, coherence on its
//! own 0-1 axis with its threshold drawn; spectra in dB over the band that
//! holds their energy, not up to Nyquist.
//!
//! Pure: numbers in, drawings out. It must not estimate anything (the
//! overlay does) nor call rerun (the worker does).

use super::plot::{self, Drawing, Plot};

/// H1 bins with a lower coherence are not drawn.
pub const MIN_COHERENCE: f64 = 0.5;
/// H1 bins where the input's power is below this fraction of its largest
/// bin (-20 dB) are not drawn: the input never excited them.
pub const MIN_INPUT_POWER: f64 = 0.01;
/// What a spectrum's axis spans: this many times the frequency below
/// which [`ENERGY_SHARE`] of its energy lies.
pub const SPECTRUM_SPAN: f64 = 2.0;
pub const ENERGY_SHARE: f64 = 0.99;

/// The phase axis's value lines, degrees.
pub const PHASE_TICKS_DEG: [f64; 5] = [-180.0, -90.0, 0.0, 90.0, 180.0];

/// One FRF estimate (defined beside the pipeline's live-view trait).
pub use crate::pipeline::view::{FrfView, StepPoint};

/// Which bins of an H1 estimate to draw: coherence at least
/// [`MIN_COHERENCE`] and input power at least [`MIN_INPUT_POWER`] of the
/// input's largest bin.
pub fn trusted_bins(coherence: &[f64], input_power: &[f64]) -> Vec<bool> {
    let peak = input_power
        .iter()
        .copied()
        .filter(|p| p.is_finite())
        .fold(0.0, f64::max);
    coherence
        .iter()
        .zip(input_power)
        .map(|(&c, &p)| c >= MIN_COHERENCE && peak > 0.0 && p >= MIN_INPUT_POWER * peak)
        .collect()
}

/// The highest frequency the input excited (power at least
/// [`MIN_INPUT_POWER`] of its largest bin).
pub fn excited_top_hz(freqs_hz: &[f64], input_power: &[f64]) -> Option<f64> {
    let peak = input_power.iter().copied().fold(0.0, f64::max);
    freqs_hz
        .iter()
        .zip(input_power)
        .filter(|(_, p)| peak > 0.0 && **p >= MIN_INPUT_POWER * peak)
        .map(|(f, _)| *f)
        .next_back()
}

/// The frequency below which `share` of the energy (`amplitude^2`, the
/// DC bin left out) lies.
pub fn energy_quantile_hz(freqs_hz: &[f64], amplitude: &[f64], share: f64) -> Option<f64> {
    let energy: Vec<f64> = amplitude
        .iter()
        .skip(1)
        .map(|a| if a.is_finite() { a * a } else { 0.0 })
        .collect();
    let total: f64 = energy.iter().sum();
    if total <= 0.0 {
        return None;
    }
    let mut sum = 0.0;
    for (k, e) in energy.iter().enumerate() {
        sum += e;
        if sum >= share * total {
            return freqs_hz.get(k + 1).copied();
        }
    }
    freqs_hz.last().copied()
}

/// Wrapped phases jump by 360 degrees: break the line there.
fn phase_breaks(phase: &[f64], keep: &[bool]) -> Vec<bool> {
    let mut out = keep.to_vec();
    for k in 1..phase.len() {
        if (phase[k] - phase[k - 1]).abs() > 180.0 {
            out[k] = false;
        }
    }
    out
}

/// The parts of an FRF panel, each drawn in a view of its own (so each
/// fills its view): `frf/<channel>/<part>`.
pub const FRF_PARTS: [&str; 3] = ["magnitude", "phase", "coherence"];

/// The FRF panel of one channel, one drawing per [`FRF_PARTS`] entry
/// (colours: measured, model): |H1| in dB and its phase where the
/// estimate can be trusted, the model's everywhere, the coherence with its
/// threshold. The axis stops at 1.5 times the highest frequency the input
/// excited.
pub fn frf_drawing(colors: ([u8; 3], [u8; 3]), e: &FrfView) -> Vec<(&'static str, Drawing)> {
    frf_drawing_with_steps(colors, e, &[], [0; 3])
}

/// As [`frf_drawing`], with the stepped-sine points measured so far
/// drawn over it as markers of `step_color` (their uncertainty as error
/// bars), the axes widened to hold them.
pub fn frf_drawing_with_steps(
    colors: ([u8; 3], [u8; 3]),
    e: &FrfView,
    steps: &[StepPoint],
    step_color: [u8; 3],
) -> Vec<(&'static str, Drawing)> {
    let keep = trusted_bins(e.coherence, e.input_power);
    let f_max = e.freqs_hz.last().copied().unwrap_or(1.0);
    let step_top = steps.iter().map(|s| s.freq_hz).fold(0.0, f64::max);
    let top = excited_top_hz(e.freqs_hz, e.input_power)
        .map_or(f_max, |f| plot::round_up(1.5 * f).min(f_max))
        .max(plot::round_up(1.2 * step_top));
    let shown = |k: usize| e.freqs_hz[k] <= top;
    let mag_db: Vec<f64> = e.magnitude.iter().map(|&m| plot::db(m)).collect();
    let model_db: Vec<f64> = e.model_magnitude.iter().map(|&m| plot::db(m)).collect();
    let visible = (0..e.freqs_hz.len()).filter(|&k| shown(k));
    let (lo, hi) = plot::db_range(
        visible
            .flat_map(|k| {
                let m = if keep[k] { mag_db[k] } else { f64::NAN };
                [m, model_db[k]]
            })
            .chain(steps.iter().map(|s| plot::db(s.magnitude))),
        80.0,
    );
    let (measured, model) = colors;
    let mut p = Plot::new(0.0, top);
    let mut legend = vec![("measured H1", measured), ("model", model)];
    if !steps.is_empty() {
        legend.push(("stepped sine", step_color));
    }
    p.legend_row(&legend);
    let m = p.panel("", lo, hi, 200.0, plot::fmt_number);
    p.line(m, e.freqs_hz, &model_db, None, model, 1.5);
    p.line(m, e.freqs_hz, &mag_db, Some(&keep), measured, 2.5);
    for s in steps {
        let bar = (
            plot::db((s.magnitude - s.magnitude_std).max(0.0)),
            plot::db(s.magnitude + s.magnitude_std),
        );
        let at = (s.freq_hz, plot::db(s.magnitude));
        p.marker(m, at, bar, step_color, step_magnitude_text(s));
    }
    let magnitude = p.finish("");
    let mut p = Plot::new(0.0, top);
    let ph = p.panel_with_ticks("", -180.0, 180.0, 140.0, &PHASE_TICKS_DEG, plot::fmt_number);
    for s in steps {
        let bar = (s.phase_deg - s.phase_std_deg, s.phase_deg + s.phase_std_deg);
        p.marker(
            ph,
            (s.freq_hz, s.phase_deg),
            bar,
            step_color,
            step_phase_text(s),
        );
    }
    let all = vec![true; e.freqs_hz.len()];
    let model_keep = phase_breaks(e.model_phase_deg, &all);
    p.line(
        ph,
        e.freqs_hz,
        e.model_phase_deg,
        Some(&model_keep),
        model,
        1.5,
    );
    let measured_keep = phase_breaks(e.phase_deg, &keep);
    p.line(
        ph,
        e.freqs_hz,
        e.phase_deg,
        Some(&measured_keep),
        measured,
        2.5,
    );
    let phase = p.finish("");
    let mut p = Plot::new(0.0, top);
    let c = p.panel("", 0.0, 1.0, 140.0, plot::fmt_number);
    p.hline(c, MIN_COHERENCE, [200, 90, 90]);
    p.line(c, e.freqs_hz, e.coherence, None, [220, 220, 220], 1.5);
    let coherence = p.finish("frequency, Hz");
    vec![
        ("magnitude", magnitude),
        ("phase", phase),
        ("coherence", coherence),
    ]
}

/// A step's magnitude marker's text: "step 3, 9.000 Hz: |H| 4259.2 ±
/// 1.83 per m" (the channel's unit per metre of base displacement).
pub fn step_magnitude_text(s: &StepPoint) -> String {
    format!(
        "step {}, {:.3} Hz: |H| {} ± {} per m",
        s.step,
        s.freq_hz,
        crate::format::sig(s.magnitude, 5),
        crate::format::sig(s.magnitude_std, 3)
    )
}

/// A step's phase marker's text: "step 3, 9.000 Hz: 1.712 ± 0.030 deg".
pub fn step_phase_text(s: &StepPoint) -> String {
    format!(
        "step {}, {:.3} Hz: {:.3} ± {:.3} deg",
        s.step, s.freq_hz, s.phase_deg, s.phase_std_deg
    )
}

/// The spectrum panel of one channel: amplitude in dB re 1 `unit` up to
/// `top_hz`.
pub fn spectrum_drawing(
    label: &str,
    unit: &str,
    color: [u8; 3],
    freqs_hz: &[f64],
    amplitude: &[f64],
    top_hz: f64,
) -> Drawing {
    let db: Vec<f64> = amplitude.iter().map(|&a| plot::db(a)).collect();
    let inside = freqs_hz.iter().zip(&db).filter(|(f, _)| **f <= top_hz);
    let (lo, hi) = plot::db_range(inside.map(|(_, d)| *d), 100.0);
    let mut p = Plot::new(0.0, top_hz);
    p.legend_row(&[(&format!("{label}, dB re 1 {unit}"), color)]);
    let panel = p.panel("", lo, hi, 330.0, plot::fmt_number);
    p.line(panel, freqs_hz, &db, None, color, 2.0);
    p.finish("frequency, Hz")
}

/// The axis top for a spectrum: [`SPECTRUM_SPAN`] times the frequency
/// holding [`ENERGY_SHARE`] of its energy, rounded up, at most the
/// highest bin.
pub fn spectrum_top_hz(freqs_hz: &[f64], amplitude: &[f64]) -> f64 {
    let f_max = freqs_hz.last().copied().unwrap_or(1.0);
    energy_quantile_hz(freqs_hz, amplitude, ENERGY_SHARE)
        .map_or(f_max, |f| plot::round_up(SPECTRUM_SPAN * f).min(f_max))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bins_without_input_power_or_coherence_are_not_trusted() {
        let coherence = [0.9, 0.9, 0.3, 0.95, 0.99];
        let power = [1.0, 0.005, 1.0, 0.5, 0.02];
        assert_eq!(
            trusted_bins(&coherence, &power),
            vec![true, false, false, true, true]
        );
        assert_eq!(trusted_bins(&[1.0], &[0.0]), vec![false]);
    }

    #[test]
    fn a_spike_where_the_input_had_no_power_is_not_drawn() {
        // A chirp's window that never excited 6 Hz: H1 blows up there.
        let freqs: Vec<f64> = (0..=100).map(|k| k as f64 * 0.5).collect();
        let power: Vec<f64> = freqs
            .iter()
            .map(|&f| {
                if (10.0..=30.0).contains(&f) {
                    1.0
                } else {
                    1e-6
                }
            })
            .collect();
        let mut mag = vec![1.0; freqs.len()];
        mag[12] = 3.7e5; // 6 Hz
        let zeros = vec![0.0; freqs.len()];
        let coherence = vec![0.9; freqs.len()];
        let e = FrfView {
            freqs_hz: &freqs,
            magnitude: &mag,
            phase_deg: &zeros,
            model_magnitude: &vec![1.0; freqs.len()],
            model_phase_deg: &zeros,
            coherence: &coherence,
            input_power: &power,
        };
        let parts = frf_drawing(([1, 1, 1], [2, 2, 2]), &e);
        assert_eq!(parts.iter().map(|p| p.0).collect::<Vec<_>>(), FRF_PARTS);
        let d = &parts[0].1;
        let measured: Vec<_> = d
            .strips
            .iter()
            // (the legend's sample line is a 2-point strip)
            .filter(|s| s.color == [1, 1, 1] && s.width == 2.5 && s.points.len() > 2)
            .collect();
        assert!(!measured.is_empty());
        // The axis stops at 1.5 x 30 Hz: 45 Hz, the full width.
        assert_eq!(excited_top_hz(&freqs, &power), Some(30.0));
        // No drawn point is left of 10 Hz (x = 10/45 of the width).
        let min_x = measured
            .iter()
            .flat_map(|s| s.points.iter().map(|p| p[0]))
            .fold(f32::MAX, f32::min);
        assert!(min_x >= 10.0 / 45.0 * plot::WIDTH - 1e-3, "{min_x}");
        // The dB axis follows the model and the trusted bins (0 dB), not
        // the 111 dB spike.
        assert!(d.labels.iter().all(|l| l.text != "110"));
    }

    /// The top edge of the first panel frame (a closed 5-point strip).
    fn first_frame_top(d: &Drawing) -> f32 {
        d.strips
            .iter()
            .filter(|s| s.points.len() == 5 && s.points[0] == s.points[4])
            .map(|s| s.points[0][1])
            .fold(f32::MAX, f32::min)
    }

    #[test]
    fn legends_sit_above_their_panel_and_the_phase_axis_reads_in_degrees() {
        // Before: the legend was drawn inside the panel, over the curves,
        // and the phase axis had one tick, "0".
        let freqs: Vec<f64> = (0..=80).map(|k| k as f64 * 0.5).collect();
        let ones = vec![1.0; freqs.len()];
        let phase: Vec<f64> = freqs.iter().map(|f| -4.0 * f).collect();
        let e = FrfView {
            freqs_hz: &freqs,
            magnitude: &ones,
            phase_deg: &phase,
            model_magnitude: &ones,
            model_phase_deg: &phase,
            coherence: &vec![0.9; freqs.len()],
            input_power: &ones,
        };
        let parts = frf_drawing(([1, 1, 1], [2, 2, 2]), &e);
        let magnitude = &parts[0].1;
        let top = first_frame_top(magnitude);
        for name in ["measured H1", "model"] {
            let l = magnitude.labels.iter().find(|l| l.text == name).unwrap();
            assert!(l.at[1] < top, "{name} at {:?}, panel top {top}", l.at);
        }
        let ticks: Vec<&str> = parts[1].1.labels.iter().map(|l| l.text.as_str()).collect();
        for t in ["-180", "-90", "0", "90", "180"] {
            assert!(ticks.contains(&t), "{ticks:?}");
        }
        let s = spectrum_drawing("a", "m", [3, 3, 3], &freqs, &ones, 40.0);
        let top = first_frame_top(&s);
        assert!(
            s.labels
                .iter()
                .filter(|l| l.text.contains("dB re"))
                .all(|l| l.at[1] < top)
        );
    }

    #[test]
    fn spectrum_axis_spans_its_content() {
        let freqs: Vec<f64> = (0..=2000).map(|k| k as f64 * 0.25).collect();
        let amp: Vec<f64> = freqs
            .iter()
            .map(|&f| if (1.0..=30.0).contains(&f) { 1.0 } else { 1e-4 })
            .collect();
        let top = spectrum_top_hz(&freqs, &amp);
        assert_eq!(top, 60.0, "2 x ~30 Hz, rounded up");
        assert!(energy_quantile_hz(&freqs, &[0.0; 3], 0.99).is_none());
    }
}
