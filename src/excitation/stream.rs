//! Random and road signals generated block by block, in memory bounded by
//! one synthesis segment, the same samples for the same seed whatever the
//! block size and wherever a request starts.
//!
//! This file owns the segment overlap-add: how segments are phased (one
//! ChaCha8 stream per segment), windowed and joined. It takes amplitudes
//! from `spectral.rs` and must not parse SPECs nor know what drives it.
//!
//! The signal is `x(t) = sum_j w(t - j H) x_j(t)` on the sample grid of the
//! rate, with hop `H = N / 2` samples. Each `x_j` is a periodic signal of
//! period N: `x_j(tau) = sum_k c_k cos(w_k tau + phi_jk)` with the
//! deterministic amplitudes of `spectral.rs` and phases drawn uniformly from
//! a ChaCha8 generator seeded by the SPEC's seed, on stream `j` (so any
//! segment is reproducible alone). The window rises over one hop as
//! `sin theta(s)` and falls over the next as `cos theta(s)`, with
//! `theta(s) = pi/2 (s - sin(2 pi s) / (2 pi))`, `s` in [0, 1]: the squares
//! of two overlapping windows add to 1 (so the variance is the band's
//! integral at every instant, on average over seeds), and the window's
//! first and second derivatives vanish at the joins (so velocity and
//! acceleration are continuous). Segments are independent, so the spectrum
//! is the target PSD smeared by the window, about `2 / (N / rate)` Hz wide:
//! `spectral.rs` sizes N to keep that below a quarter of the band's bottom.
//!
//! Times between grid points (delayed rear wheels) are exact: a
//! sub-sample offset is a phase shift of every bin, and the window is
//! evaluated at the shifted time. Velocities are exact derivatives of the
//! displacement (spectral derivative plus the window's derivative).

use super::spectral::Plan;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use realfft::num_complex::Complex;
use realfft::{ComplexToReal, RealFftPlanner};
use std::f64::consts::PI;
use std::sync::Arc;

/// An endless random or road signal on the grid `t_n = offset_s + n /
/// rate_hz`, rendered a segment at a time.
pub struct MotionStream {
    rate_hz: f64,
    /// `offset_s * rate_hz = shift + frac`, `frac` in [0, 1).
    shift: i64,
    frac: f64,
    /// None when the band is empty (above Nyquist): the signal is 0.
    segments: Option<Segments>,
}

impl MotionStream {
    pub(super) fn new(plan: &Plan, rate_hz: f64, offset_s: f64) -> MotionStream {
        let pos = offset_s * rate_hz;
        // Snap a position that is a whole sample up to rounding, so that
        // aligned requests take the plain (unshifted) grid values.
        let nearest = pos.round();
        let (whole, frac) = if (pos - nearest).abs() < 1e-9 * nearest.abs().max(1.0) {
            (nearest, 0.0)
        } else {
            (pos.floor(), pos - pos.floor())
        };
        let (lo, hi) = plan.band_hz;
        let segments = (lo < hi).then(|| Segments::new(plan, rate_hz, frac));
        MotionStream {
            rate_hz,
            shift: whole as i64,
            frac,
            segments,
        }
    }

    /// Samples `first .. first + displacement_m.len()` of the grid into the
    /// two slices (of equal length).
    pub fn fill(&mut self, first: i64, displacement_m: &mut [f64], velocity_m_per_s: &mut [f64]) {
        assert_eq!(displacement_m.len(), velocity_m_per_s.len());
        let Some(segments) = self.segments.as_mut() else {
            displacement_m.fill(0.0);
            velocity_m_per_s.fill(0.0);
            return;
        };
        let hop = segments.hop as i64;
        let mut n = 0;
        while n < displacement_m.len() {
            let g = first + n as i64 + self.shift;
            let q = g.div_euclid(hop);
            let i = (g - q * hop) as usize;
            let run = (segments.hop - i).min(displacement_m.len() - n);
            segments.join(
                q,
                i,
                self.frac,
                self.rate_hz,
                &mut displacement_m[n..n + run],
                &mut velocity_m_per_s[n..n + run],
            );
            n += run;
        }
    }

    /// `count` samples from grid index `first`, as new vectors.
    pub fn samples(&mut self, first: i64, count: usize) -> (Vec<f64>, Vec<f64>) {
        let (mut d, mut v) = (vec![0.0; count], vec![0.0; count]);
        self.fill(first, &mut d, &mut v);
        (d, v)
    }

    /// Samples held by the stream's buffers (rendered segments and FFT
    /// bins): a bound that does not grow with the run.
    pub fn buffered_samples(&self) -> usize {
        self.segments.as_ref().map_or(0, |s| {
            let rendered: usize = s.cache.iter().map(|r| r.disp.len() + r.vel.len()).sum();
            rendered + 2 * (s.bins.len() + s.vel_bins.len()) + s.amplitude_m.len()
        })
    }

    /// The synthesis segment length N (samples); 0 for a silent signal.
    pub fn segment_len(&self) -> usize {
        self.segments.as_ref().map_or(0, |s| s.len)
    }
}

/// One rendered segment: displacement and velocity at its N grid points
/// (shifted by the stream's `frac`).
struct Rendered {
    index: Option<i64>,
    disp: Vec<f64>,
    vel: Vec<f64>,
}

struct Segments {
    len: usize,
    hop: usize,
    df_hz: f64,
    seed: u64,
    frac: f64,
    amplitude_m: Vec<f64>,
    c2r: Arc<dyn ComplexToReal<f64>>,
    bins: Vec<Complex<f64>>,
    vel_bins: Vec<Complex<f64>>,
    /// The two segments a hop needs (the rising one and the falling one).
    cache: [Rendered; 2],
}

impl Segments {
    fn new(plan: &Plan, rate_hz: f64, frac: f64) -> Segments {
        let len = plan.segment_len(rate_hz);
        let c2r = RealFftPlanner::<f64>::new().plan_fft_inverse(len);
        let empty = || Rendered {
            index: None,
            disp: Vec::new(),
            vel: Vec::new(),
        };
        Segments {
            len,
            hop: len / 2,
            df_hz: rate_hz / len as f64,
            seed: plan.seed,
            frac,
            amplitude_m: plan.amplitudes(len, rate_hz),
            bins: c2r.make_input_vec(),
            vel_bins: c2r.make_input_vec(),
            c2r,
            cache: [empty(), empty()],
        }
    }

    /// Write hop `q`'s samples from index `i` on: segment `q` rising, `q - 1`
    /// falling.
    fn join(
        &mut self,
        q: i64,
        i: usize,
        frac: f64,
        rate_hz: f64,
        disp: &mut [f64],
        vel: &mut [f64],
    ) {
        let (rising, falling) = self.pair(q);
        let hop = self.hop as f64;
        let (r, f) = (&self.cache[rising], &self.cache[falling]);
        for (k, (d, v)) in disp.iter_mut().zip(vel.iter_mut()).enumerate() {
            let j = i + k;
            let s = (j as f64 + frac) / hop;
            let theta = PI / 2.0 * (s - (2.0 * PI * s).sin() / (2.0 * PI));
            let dtheta_dt = PI / 2.0 * (1.0 - (2.0 * PI * s).cos()) * rate_hz / hop;
            let (up, down) = theta.sin_cos();
            let (xr, xf) = (r.disp[j], f.disp[j + self.hop]);
            *d = up * xr + down * xf;
            *v = up * r.vel[j] + down * f.vel[j + self.hop] + dtheta_dt * (down * xr - up * xf);
        }
    }

    /// Cache slots of segments `q` and `q - 1`, rendering what is missing.
    fn pair(&mut self, q: i64) -> (usize, usize) {
        let slot = |cache: &[Rendered; 2], j: i64| cache.iter().position(|r| r.index == Some(j));
        for j in [q - 1, q] {
            if slot(&self.cache, j).is_none() {
                let other = if j == q { q - 1 } else { q };
                let free = if self.cache[0].index == Some(other) {
                    1
                } else {
                    0
                };
                self.render(j, free);
            }
        }
        let rising = slot(&self.cache, q).expect("rendered");
        let falling = slot(&self.cache, q - 1).expect("rendered");
        (rising, falling)
    }

    /// Render segment `j` into cache slot `slot`: seeded phases on stream
    /// `j`, one per bin in bin order whatever the band (so a seed always
    /// pairs a bin with the same phase), the DC bin a random sign.
    fn render(&mut self, j: i64, slot: usize) {
        let mut rng = ChaCha8Rng::seed_from_u64(self.seed);
        rng.set_stream(j as u64);
        let n = self.len as f64;
        for (k, &c) in self.amplitude_m.iter().enumerate() {
            let phi = 2.0 * PI * rng.random::<f64>();
            // The unnormalised c2r sums X_0 + 2 Re(sum X_k e^{j 2 pi k m / N}):
            // half amplitude for k >= 1, full real value at DC.
            let x = if k == 0 {
                Complex::new(if phi < PI { c } else { -c }, 0.0)
            } else {
                let shift = 2.0 * PI * k as f64 * self.frac / n;
                Complex::from_polar(c / 2.0, phi + shift)
            };
            let w = 2.0 * PI * k as f64 * self.df_hz;
            self.bins[k] = x;
            self.vel_bins[k] = if k == 0 {
                Complex::new(0.0, 0.0)
            } else {
                x * Complex::new(0.0, w)
            };
        }
        // Nyquist stays empty: the signal is evaluated off the grid by a
        // phase shift, which a real Nyquist bin would not survive.
        let last = self.bins.len() - 1;
        self.bins[last] = Complex::new(0.0, 0.0);
        self.vel_bins[last] = Complex::new(0.0, 0.0);
        let out = &mut self.cache[slot];
        out.disp.resize(self.len, 0.0);
        out.vel.resize(self.len, 0.0);
        self.c2r
            .process(&mut self.bins, &mut out.disp)
            .expect("DC and Nyquist bins are real");
        self.c2r
            .process(&mut self.vel_bins, &mut out.vel)
            .expect("DC and Nyquist bins are real");
        out.index = Some(j);
    }

    /// The value of segment `j` at its index `m` (plus the stream's frac),
    /// as the trigonometric sum, for tests.
    #[cfg(test)]
    fn direct(&self, j: i64, m: usize) -> (f64, f64) {
        let mut rng = ChaCha8Rng::seed_from_u64(self.seed);
        rng.set_stream(j as u64);
        let tau = (m as f64 + self.frac) / (self.len as f64 * self.df_hz);
        let (mut y, mut v) = (0.0, 0.0);
        for (k, &c) in self.amplitude_m.iter().enumerate() {
            let phi = 2.0 * PI * rng.random::<f64>();
            if k == 0 {
                y += if phi < PI { c } else { -c };
                continue;
            }
            let w = 2.0 * PI * k as f64 * self.df_hz;
            y += c * (w * tau + phi).cos();
            v -= c * w * (w * tau + phi).sin();
        }
        (y, v)
    }
}

#[cfg(test)]
#[path = "stream_tests.rs"]
mod tests;
