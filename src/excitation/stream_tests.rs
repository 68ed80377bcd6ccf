//! Tests of the streamed random and road signals: block-size invariance,
//! bounded buffers, the join formula, and the statistics each SPEC
//! promises (RMS, PSD level, ISO 8608 class, shaping-filter correlation).

use super::*;
use crate::excitation::ExcitationSpec;
use realfft::RealFftPlanner;

fn spec(text: &str) -> ExcitationSpec {
    text.parse().unwrap()
}

fn mean_square(x: &[f64]) -> f64 {
    x.iter().map(|v| v * v).sum::<f64>() / x.len() as f64
}

/// `count` displacement samples from t = 0 at `rate_hz`.
fn run(x: &ExcitationSpec, rate_hz: f64, count: usize) -> Vec<f64> {
    x.stream(rate_hz, 0.0).unwrap().samples(0, count).0
}

/// Welch estimate of the one-sided PSD (m^2/Hz): Hann segments of `len`,
/// half overlapping. Returns (df, estimate per bin).
fn welch(x: &[f64], rate_hz: f64, len: usize) -> (f64, Vec<f64>) {
    let fft = RealFftPlanner::<f64>::new().plan_fft_forward(len);
    let window: Vec<f64> = (0..len)
        .map(|k| 0.5 - 0.5 * (2.0 * PI * k as f64 / len as f64).cos())
        .collect();
    let norm: f64 = window.iter().map(|w| w * w).sum::<f64>() * rate_hz;
    let mut sum = vec![0.0; len / 2 + 1];
    let mut segments = 0;
    let mut spectrum = fft.make_output_vec();
    for start in (0..=x.len() - len).step_by(len / 2) {
        let mut input: Vec<f64> = x[start..start + len]
            .iter()
            .zip(&window)
            .map(|(v, w)| v * w)
            .collect();
        fft.process(&mut input, &mut spectrum).unwrap();
        for (s, c) in sum.iter_mut().zip(&spectrum) {
            *s += 2.0 * c.norm_sqr() / norm;
        }
        segments += 1;
    }
    sum.iter_mut().for_each(|s| *s /= segments as f64);
    (rate_hz / len as f64, sum)
}

#[test]
fn blocks_of_any_size_give_identical_samples() {
    for text in [
        "random:from_hz=1,to_hz=30,rms_m=0.002,seed=3",
        "road:class=C,speed_kmh=20,seed=7",
        "road:class=D,speed_kmh=50,seed=2,model=shaping",
    ] {
        let x = spec(text);
        // An aligned grid, one a sub-sample off, and one of negative time.
        for offset_s in [0.0, -0.373_7, -1.0 / 200.0] {
            let mut whole = x.stream(200.0, offset_s).unwrap();
            let len = whole.segment_len();
            // Three segments and a bit, from a negative index.
            let (first, count) = (-(len as i64) / 3, 3 * len + 77);
            let (d, v) = whole.samples(first, count);
            for block in [1, 7, 1000] {
                let mut stream = x.stream(200.0, offset_s).unwrap();
                let (mut db, mut vb) = (Vec::new(), Vec::new());
                let mut n = 0;
                while n < count {
                    let k = block.min(count - n);
                    let (dk, vk) = stream.samples(first + n as i64, k);
                    db.extend(dk);
                    vb.extend(vk);
                    n += k;
                }
                assert!(db == d && vb == v, "{text} offset {offset_s} block {block}");
            }
            // A request from the middle, alone, sees the same samples.
            let mut late = x.stream(200.0, offset_s).unwrap();
            let (dl, _) = late.samples(first + 2 * len as i64 + 5, 100);
            let at = 2 * len + 5;
            assert!(dl == d[at..at + 100], "{text} offset {offset_s} late");
        }
    }
}

#[test]
fn buffers_do_not_grow_with_the_run() {
    let x = spec("road:class=C,speed_kmh=20,seed=7");
    let mut stream = x.stream(100.0, -0.25).unwrap();
    let len = stream.segment_len();
    let (mut d, mut v) = (vec![0.0; 1000], vec![0.0; 1000]);
    stream.fill(0, &mut d, &mut v);
    let early = stream.buffered_samples();
    let mut n = 0;
    while n < 40 * len as i64 {
        stream.fill(n, &mut d, &mut v);
        n += 1000;
    }
    assert_eq!(stream.buffered_samples(), early);
    // Two rendered segments (displacement, velocity) and the FFT bins.
    assert!(early <= 7 * len, "{early} for segments of {len}");
    // The slowest road at a high rate is capped.
    let slow = spec("road:class=C,speed_kmh=1,seed=7");
    let stream = slow.stream(20_000.0, 0.0).unwrap();
    assert_eq!(
        stream.segment_len(),
        crate::excitation::spectral::MAX_SEGMENT_LEN
    );
}

#[test]
fn join_is_the_windowed_sum_of_two_segments() {
    let x = spec("random:from_hz=1,to_hz=30,rms_m=0.002,seed=3");
    let (rate, offset) = (100.0, 0.123_456);
    let mut stream = x.stream(rate, offset).unwrap();
    assert!(stream.frac > 0.1);
    let hop = stream.segment_len() as i64 / 2;
    for n in [0, 17, hop - 1, hop + 3, 5 * hop / 2] {
        let (d, v) = stream.samples(n, 1);
        let g = n + stream.shift;
        let q = g.div_euclid(hop);
        let i = (g - q * hop) as usize;
        let segments = stream.segments.as_ref().unwrap();
        let (xr, vr) = segments.direct(q, i);
        let (xf, vf) = segments.direct(q - 1, i + hop as usize);
        let s = (i as f64 + stream.frac) / hop as f64;
        let theta = PI / 2.0 * (s - (2.0 * PI * s).sin() / (2.0 * PI));
        let dtheta = PI / 2.0 * (1.0 - (2.0 * PI * s).cos()) * rate / hop as f64;
        let y = theta.sin() * xr + theta.cos() * xf;
        let yv =
            theta.sin() * vr + theta.cos() * vf + dtheta * (theta.cos() * xr - theta.sin() * xf);
        assert!((d[0] - y).abs() < 1e-12, "{n}: {} vs {y}", d[0]);
        assert!((v[0] - yv).abs() < 1e-10, "{n}: {} vs {yv}", v[0]);
    }
}

#[test]
fn random_rms_is_close_over_the_run() {
    // 400 s at 200 Hz, 1..30 Hz (seeds 0..19: std 0.37 %, worst 0.77 %).
    let x = spec("random:from_hz=1,to_hz=30,rms_m=0.002,seed=7");
    let y = run(&x, 200.0, 80_000);
    assert!((mean_square(&y).sqrt() / 0.002 - 1.0).abs() < 0.03);
    // Past Nyquist (50 Hz at 100 Hz) the level rises to keep the RMS.
    let x = spec("random:from_hz=10,to_hz=80,rms_m=0.001,seed=1");
    assert_eq!(x.band_hz(100.0), Some((10.0, 50.0)));
    let y = run(&x, 100.0, 40_000);
    assert!((mean_square(&y).sqrt() / 0.001 - 1.0).abs() < 0.03);
}

#[test]
fn random_spectrum_is_flat_in_band_and_empty_outside() {
    let x = spec("random:from_hz=5,to_hz=20,rms_m=0.002,seed=11");
    let rate = 100.0;
    let (df, psd) = welch(&run(&x, rate, 200_000), rate, 500);
    let level = 4e-6 / 15.0;
    for (k, p) in psd.iter().enumerate() {
        let f = k as f64 * df;
        if (6.0..=19.0).contains(&f) {
            assert!((p / level - 1.0).abs() < 0.15, "{f} Hz: {}", p / level);
        } else if !(3.0..=22.0).contains(&f) {
            assert!(*p < 1e-3 * level, "{f} Hz: {}", p / level);
        }
    }
}

#[test]
fn band_above_nyquist_gives_silence() {
    let x = spec("random:from_hz=60,to_hz=80,rms_m=0.001,seed=1");
    let motion = x.sample(0.0, 100.0, 500, 5.0);
    assert!(motion.displacement_m.iter().all(|&y| y == 0.0));
    assert!(motion.velocity_m_per_s.iter().all(|&v| v == 0.0));
}

#[test]
fn velocity_is_the_derivative() {
    // A smooth band so a central difference is accurate to ~(w dt)^2/6;
    // the run crosses several joins (segments of 8 s).
    let x = spec("random:from_hz=1,to_hz=5,rms_m=0.002,seed=5");
    let rate = 2000.0;
    let motion = x.sample(-0.5, rate, 40_000, 3.0);
    let (y, v) = (&motion.displacement_m, &motion.velocity_m_per_s);
    let rms_v = mean_square(v).sqrt();
    let worst = (1..y.len() - 1)
        .map(|k| ((y[k + 1] - y[k - 1]) * rate / 2.0 - v[k]).abs())
        .fold(0.0, f64::max);
    assert!(worst < 1e-3 * rms_v, "{worst} vs {rms_v}");
}

#[test]
fn same_seed_same_signal_other_seed_other_signal() {
    let a = spec("road:class=C,speed_kmh=20,seed=7");
    let b = spec("road:class=C,speed_kmh=20,seed=8");
    let first = a.sample(0.0, 100.0, 1000, 10.0);
    assert_eq!(first, a.sample(0.0, 100.0, 1000, 10.0));
    // The run's duration does not change a random signal.
    assert_eq!(first, a.sample(0.0, 100.0, 1000, 99.0));
    let other = b.sample(0.0, 100.0, 1000, 10.0);
    let diff = first
        .displacement_m
        .iter()
        .zip(&other.displacement_m)
        .map(|(p, q)| (p - q).powi(2));
    assert!(diff.sum::<f64>() > 0.1 * mean_square(&first.displacement_m) * 1000.0);
}

#[test]
fn signal_is_a_function_of_absolute_time() {
    let x = spec("road:class=D,speed_kmh=50,seed=2,model=shaping");
    let rate = 100.0;
    let front = x.sample(0.0, rate, 1001, 10.0);
    // Aligned: a rear wheel starting 2.5 s earlier.
    let rear = x.sample(-2.5, rate, 1251, 10.0);
    for k in 0..1001 {
        assert!((front.displacement_m[k] - rear.displacement_m[k + 250]).abs() < 1e-12);
        assert!((front.velocity_m_per_s[k] - rear.velocity_m_per_s[k + 250]).abs() < 1e-9);
    }
    // Not aligned: two requests a whole number of samples apart but off
    // the grid agree where their times coincide.
    let shifted = x.sample(-0.3737, rate, 1000, 10.0);
    let again = x.sample(-0.3737 + 3.0 / rate, rate, 900, 10.0);
    for k in 0..900 {
        assert!((shifted.displacement_m[k + 3] - again.displacement_m[k]).abs() < 1e-12);
    }
}

#[test]
fn half_sample_request_interpolates_the_grid_signal() {
    // A slow band (w dt <= 0.31) so that 4-point interpolation of the
    // grid samples is accurate to ~ 3/128 (w dt)^4 ~ 2e-4 of the peak.
    let x = spec("random:from_hz=1,to_hz=5,rms_m=0.002,seed=13");
    let rate = 100.0;
    let on_grid = x.sample(0.0, rate, 3000, 10.0).displacement_m;
    let half = x.sample(0.005, rate, 2990, 10.0).displacement_m;
    let worst = (1..2990)
        .map(|k| {
            let y = &on_grid[k - 1..k + 3];
            let mid = (-y[0] + 9.0 * y[1] + 9.0 * y[2] - y[3]) / 16.0;
            (half[k] - mid).abs()
        })
        .fold(0.0, f64::max);
    assert!(worst < 2e-3 * 0.002, "{worst}");
    // And it is really between the grid points, not on them.
    let off: f64 = (1..2990).map(|k| (half[k] - on_grid[k]).abs()).sum::<f64>() / 2989.0;
    assert!(off > 0.05 * 0.002, "{off}");
}

/// ISO 8608 variance: G_d(n0) n0^2 (1/n1 - 1/n2), spatial, so it does
/// not depend on the speed.
fn iso_variance_m2(gd_n0_m3: f64) -> f64 {
    gd_n0_m3 * 0.01 * (1.0 / 0.011 - 1.0 / 2.83)
}

#[test]
fn iso_road_variance_matches_the_psd_integral() {
    // 4000 s at 100 Hz, about 30 segments: the 1/f^2 PSD puts most
    // variance at the lowest frequencies, so it scatters (seeds 0..19:
    // std 1.9 %, worst 5.5 %).
    for (class, gd) in [("A", 16e-6), ("C", 256e-6), ("H", 262_144e-6)] {
        let x = spec(&format!("road:class={class},speed_kmh=20,seed=7"));
        let ratio = mean_square(&run(&x, 100.0, 400_000)) / iso_variance_m2(gd);
        assert!((ratio - 1.0).abs() < 0.12, "{class}: {ratio}");
    }
}

#[test]
fn iso_road_spectrum_has_the_class_level() {
    // Welch estimate near 2 Hz against G(f) = G_d(n0) n0^2 V / f^2
    // (seeds 0..19: std 1.0 %, worst 2.4 %).
    let (rate, v) = (100.0, 20.0 / 3.6);
    let x = spec("road:class=B,speed_kmh=20,seed=4");
    let (df, psd) = welch(&run(&x, rate, 400_000), rate, 2000);
    let (k0, k1) = ((1.5 / df) as usize, (2.5 / df) as usize);
    let estimate: f64 = (k0..k1)
        .map(|k| psd[k] / (64e-6 * 0.01 * v / (k as f64 * df).powi(2)))
        .sum::<f64>()
        / (k1 - k0) as f64;
    assert!((estimate - 1.0).abs() < 0.05, "{estimate}");
    assert!((x.psd_m2_per_hz(2.0, rate).unwrap() / (64e-6 * 0.01 * v / 4.0) - 1.0).abs() < 1e-12);
}

#[test]
fn one_class_up_is_twice_the_rms_for_the_same_seed() {
    let b = spec("road:class=B,speed_kmh=30,seed=9");
    let c = spec("road:class=C,speed_kmh=30,seed=9");
    let (yb, yc) = (
        b.sample(-1.0, 200.0, 2000, 10.0),
        c.sample(-1.0, 200.0, 2000, 10.0),
    );
    for (p, q) in yb.displacement_m.iter().zip(&yc.displacement_m) {
        assert!((q - 2.0 * p).abs() < 1e-12);
    }
    assert!(
        (c.psd_m2_per_hz(3.0, 200.0).unwrap() / b.psd_m2_per_hz(3.0, 200.0).unwrap() - 4.0).abs()
            < 1e-12
    );
}

#[test]
fn shaping_variance_is_sigma_squared() {
    // At 50 km/h, beta = 1.76 /s: the power above Nyquist (100 Hz) is
    // ~ 4 sigma^2 beta / (4 pi^2 * 100) ~ 0.2 %. 2000 s at 200 Hz
    // (seeds 0..19: std 1.6 %, worst 3.7 %).
    let x = spec("road:class=C,speed_kmh=50,seed=21,model=shaping");
    let ratio = mean_square(&run(&x, 200.0, 400_000)) / 8e-3f64.powi(2);
    assert!((ratio - 1.0).abs() < 0.06, "{ratio}");
}

#[test]
fn shaping_autocorrelation_decays_with_alpha_v() {
    // R(tau) = sigma^2 exp(-alpha V tau) (eq 5.11), estimated over 3000 s
    // at lags 1/beta and 2/beta.
    let x = spec("road:class=B,speed_kmh=36,seed=3,model=shaping");
    let (beta, rate) = (0.127 * 10.0, 100.0);
    let y = run(&x, rate, 300_000);
    let n = y.len() - 1000;
    let r = |lag: usize| (0..n).map(|j| y[j] * y[j + lag]).sum::<f64>() / n as f64;
    let r0 = r(0);
    for multiple in [1.0, 2.0] {
        let lag = (multiple / beta * rate).round() as usize;
        let expected = (-beta * lag as f64 / rate).exp();
        assert!(
            (r(lag) / r0 - expected).abs() < 0.03,
            "{} vs {expected}",
            r(lag) / r0
        );
    }
}

/// Scatter of the run statistics over seeds 0..19, printed for the
/// tolerances above: `cargo test --release --lib stream::tests::scatter
/// -- --ignored --nocapture`.
#[test]
#[ignore]
fn scatter() {
    let stats = |name: &str, ratios: Vec<f64>| {
        let mean = ratios.iter().sum::<f64>() / ratios.len() as f64;
        let std =
            (ratios.iter().map(|r| (r - mean).powi(2)).sum::<f64>() / ratios.len() as f64).sqrt();
        let worst = ratios.iter().map(|r| (r - 1.0).abs()).fold(0.0, f64::max);
        println!("{name}: mean {mean:.4} std {std:.4} worst |r-1| {worst:.4}");
    };
    let seeds = 0..20;
    stats(
        "SCATTER_RANDOM (rms ratio)",
        seeds
            .clone()
            .map(|s| {
                let x = spec(&format!("random:from_hz=1,to_hz=30,rms_m=0.002,seed={s}"));
                mean_square(&run(&x, 200.0, 80_000)).sqrt() / 0.002
            })
            .collect(),
    );
    stats(
        "SCATTER_ISO (variance ratio)",
        seeds
            .clone()
            .map(|s| {
                let x = spec(&format!("road:class=C,speed_kmh=20,seed={s}"));
                mean_square(&run(&x, 100.0, 400_000)) / iso_variance_m2(256e-6)
            })
            .collect(),
    );
    stats(
        "SCATTER_SHAPING (variance ratio)",
        seeds
            .clone()
            .map(|s| {
                let x = spec(&format!("road:class=C,speed_kmh=50,seed={s},model=shaping"));
                mean_square(&run(&x, 200.0, 400_000)) / 8e-3f64.powi(2)
            })
            .collect(),
    );
    stats(
        "ISO level near 2 Hz",
        seeds
            .map(|s| {
                let v = 20.0 / 3.6;
                let x = spec(&format!("road:class=B,speed_kmh=20,seed={s}"));
                let (df, psd) = welch(&run(&x, 100.0, 400_000), 100.0, 2000);
                let (k0, k1) = ((1.5 / df) as usize, (2.5 / df) as usize);
                (k0..k1)
                    .map(|k| psd[k] / (64e-6 * 0.01 * v / (k as f64 * df).powi(2)))
                    .sum::<f64>()
                    / (k1 - k0) as f64
            })
            .collect(),
    );
}
