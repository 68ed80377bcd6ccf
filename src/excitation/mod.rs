//! Base excitations: the `SPEC` strings users type (`sine:freq_hz=9.65,...`)
//! and the road or shaker displacement they stand for.
//!
//! This module owns SPEC parsing (`spec.rs`) and signal synthesis: the
//! analytic sine, swept sine and step (`analytic.rs`), and the random
//! signals, whose spectra are `spectral.rs` (band-limited random, ISO 8608
//! roads of thesis eq 2.3 / Table 2.6 and the shaping filter of eq
//! 5.11-5.12 / Table 5.8) and which `stream.rs` generates block by block
//! in bounded memory, by overlap-add of seeded inverse-FFT segments. It is pure: values in, values out;
//! it must not know about rigs, models, files or clocks.
//!
//! Time convention: a run lasts from `t = 0` to `t = duration_s`. Negative
//! times exist for the delayed rear wheels of a vehicle (the rear wheel at
//! time `t` sees the road the front wheel saw at `t - wheelbase / V`).

mod analytic;
mod spec;
mod spectral;
mod stream;

pub use spectral::{ISO_BAND_CYCLES_PER_M, ISO_N0_CYCLES_PER_M};
pub use stream::MotionStream;

use std::str::FromStr;

/// A parsed excitation SPEC. `Display` prints the canonical SPEC string;
/// parsing it gives back the same value.
#[derive(Clone, Debug, PartialEq)]
pub enum ExcitationSpec {
    /// `sine:freq_hz=F,amplitude_m=A`: `A sin(2 pi F t)` for every `t`
    /// (negative times included: a steady-state shaker).
    Sine { freq_hz: f64, amplitude_m: f64 },
    /// `chirp:from_hz=F0,to_hz=F1,amplitude_m=A[,sweep_s=T]`: linear sweep
    /// of constant displacement amplitude over `sweep_s` (default: the whole
    /// simulated duration), then the final frequency is kept. 0 for `t < 0`.
    Chirp {
        from_hz: f64,
        to_hz: f64,
        amplitude_m: f64,
        sweep_s: Option<f64>,
    },
    /// `step:height_m=H[,at_s=T]`: 0 before T (default 0), H from T on.
    Step { height_m: f64, at_s: f64 },
    /// `random:from_hz=F0,to_hz=F1,rms_m=R[,seed=S][,posters=P]`: flat
    /// displacement PSD between F0 and F1, RMS R. `seed` defaults to 0,
    /// `posters` to `shared` (see [`Posters`]).
    Random {
        from_hz: f64,
        to_hz: f64,
        rms_m: f64,
        seed: u64,
        posters: Posters,
    },
    /// `road:class=C,speed_kmh=V[,seed=S][,model=iso8608|shaping]
    /// [,from_hz=F0][,to_hz=F1][,posters=P]`. `seed` defaults to 0, `model`
    /// to `iso8608`, `posters` to `shared`. `from_hz` / `to_hz` override the
    /// synthesised band (see [`ExcitationSpec::band_hz`]); `None` means the
    /// model's default.
    Road {
        class: RoadClass,
        speed_kmh: f64,
        seed: u64,
        model: RoadModel,
        from_hz: Option<f64>,
        to_hz: Option<f64>,
        posters: Posters,
    },
}

/// Whether the wheels of a vehicle share one random or road signal.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Posters {
    /// `posters=shared` (the default): every wheel sees one signal, the
    /// rear wheels delayed by wheelbase / speed (one road under the car).
    Shared,
    /// `posters=independent`: wheel `i` (the model's input order) sees the
    /// signal of seed `S + i`, statistically independent of the others (a
    /// four-poster rig driving each poster on its own; the rear wheels'
    /// delay stays, and is then immaterial). Wheel 0 keeps seed `S`, so a
    /// quarter car is unchanged.
    Independent,
}

/// ISO 8608 road classes A to H (thesis Table 2.6).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RoadClass {
    A,
    B,
    C,
    D,
    E,
    F,
    G,
    H,
}

impl RoadClass {
    /// The classes from the smoothest (A) to the roughest (H).
    pub const ALL: [RoadClass; 8] = [
        RoadClass::A,
        RoadClass::B,
        RoadClass::C,
        RoadClass::D,
        RoadClass::E,
        RoadClass::F,
        RoadClass::G,
        RoadClass::H,
    ];

    /// ISO 8608's G_d(n0) of the class at n0 = 0.1 cycles/m (m^3): the
    /// geometric mean of the class's range, as the synthesis uses it.
    pub fn gd_n0_m3(self) -> f64 {
        spectral::iso_gd_n0_m3(self)
    }

    /// The class letter, `A` to `H`.
    pub fn letter(self) -> &'static str {
        ["A", "B", "C", "D", "E", "F", "G", "H"]
            [RoadClass::ALL.iter().position(|c| *c == self).unwrap_or(0)]
    }
}

/// How a road profile is synthesised.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RoadModel {
    /// The PSD of eq 2.3 with the class's geometric-mean G_d(n0).
    Iso8608,
    /// The first-order shaping filter of eq 5.11-5.12 (Table 5.8).
    Shaping,
}

/// A SPEC that does not parse; the message says what is wrong and lists
/// what is accepted.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct SpecError(pub String);

impl FromStr for ExcitationSpec {
    type Err = SpecError;
    fn from_str(s: &str) -> Result<Self, SpecError> {
        spec::parse(s)
    }
}

/// Base motion sampled on a uniform grid: `displacement_m[k]` and
/// `velocity_m_per_s[k]` at `t = start_s + k / rate_hz`.
#[derive(Clone, Debug, PartialEq)]
pub struct SampledMotion {
    pub start_s: f64,
    pub rate_hz: f64,
    pub displacement_m: Vec<f64>,
    pub velocity_m_per_s: Vec<f64>,
}

impl ExcitationSpec {
    /// Sample the excitation at `rate_hz` from `start_s` (may be negative,
    /// for the delayed rear wheels of a vehicle) for `count` samples, at
    /// `t_k = start_s + k / rate_hz`.
    ///
    /// `duration_s` is the length of the run the excitation belongs to (the
    /// run spans `0 ..= duration_s`): it sets the default sweep length of a
    /// chirp, and nothing else. Random and road signals are endless: a fixed
    /// function of absolute time for a given (SPEC, `rate_hz`), whatever the
    /// request's `start_s`, `count` or `duration_s` (also between grid
    /// points: see [`ExcitationSpec::stream`], which this calls).
    ///
    /// Velocities are exact derivatives of the displacement: analytic for
    /// sine and chirp, spectral for random and road; a step's velocity is a
    /// Dirac and is returned as 0 (the simulator sees a displacement step).
    /// The ideal shaping filter's velocity is white (unbounded variance); the
    /// synthesis band-limits it, like everything spectral, below the Nyquist
    /// frequency `rate_hz / 2`, so its velocity RMS grows with `rate_hz`.
    ///
    /// Preconditions: `rate_hz` positive and finite. Memory is the `count`
    /// samples returned, plus for random and road signals one synthesis
    /// segment (at most about 40 MB, see [`MotionStream`]).
    pub fn sample(
        &self,
        start_s: f64,
        rate_hz: f64,
        count: usize,
        duration_s: f64,
    ) -> SampledMotion {
        let (displacement_m, velocity_m_per_s) = match *self {
            ExcitationSpec::Sine {
                freq_hz,
                amplitude_m,
            } => analytic::sine(freq_hz, amplitude_m, start_s, rate_hz, count),
            ExcitationSpec::Chirp {
                from_hz,
                to_hz,
                amplitude_m,
                sweep_s,
            } => {
                let chirp = analytic::Chirp {
                    from_hz,
                    to_hz,
                    amplitude_m,
                    sweep_s: sweep_s.unwrap_or(duration_s),
                };
                chirp.sample(start_s, rate_hz, count)
            }
            ExcitationSpec::Step { height_m, at_s } => {
                analytic::step(height_m, at_s, start_s, rate_hz, count)
            }
            ExcitationSpec::Random { .. } | ExcitationSpec::Road { .. } => {
                let mut stream = self
                    .stream(rate_hz, start_s)
                    .expect("random and road are streamed");
                stream.samples(0, count)
            }
        };
        SampledMotion {
            start_s,
            rate_hz,
            displacement_m,
            velocity_m_per_s,
        }
    }

    /// The random or road signal as an endless stream on the grid `t_n =
    /// offset_s + n / rate_hz` (n may be negative), generated block by
    /// block in bounded memory: the same samples for the same (SPEC,
    /// `rate_hz`) at the same absolute times, whatever the blocks asked
    /// for. `None` for the analytic excitations, which need no state.
    pub fn stream(&self, rate_hz: f64, offset_s: f64) -> Option<MotionStream> {
        let plan = self.spectral_plan(rate_hz)?;
        Some(MotionStream::new(&plan, rate_hz, offset_s))
    }

    /// The excitation under wheel `wheel` (the model's input order): this
    /// one, or with [`Posters::Independent`] the same SPEC with seed `S +
    /// wheel` (wrapping). The analytic excitations are the same under
    /// every wheel.
    pub fn for_wheel(&self, wheel: usize) -> ExcitationSpec {
        let mut out = self.clone();
        if let ExcitationSpec::Random {
            seed,
            posters: Posters::Independent,
            ..
        }
        | ExcitationSpec::Road {
            seed,
            posters: Posters::Independent,
            ..
        } = &mut out
        {
            *seed = seed.wrapping_add(wheel as u64);
        }
        out
    }

    /// The vehicle speed of a road excitation (km/h); `None` for the
    /// shaker excitations, which do not travel.
    pub fn speed_kmh(&self) -> Option<f64> {
        match *self {
            ExcitationSpec::Road { speed_kmh, .. } => Some(speed_kmh),
            _ => None,
        }
    }

    /// The fundamental frequency (Hz) if the excitation is periodic in the
    /// steady state: only a sine is. (Random and road signals are periodic
    /// only as an artefact of the synthesis grid.)
    pub fn is_periodic(&self) -> Option<f64> {
        match *self {
            ExcitationSpec::Sine { freq_hz, .. } => Some(freq_hz),
            _ => None,
        }
    }

    /// The frequency band (Hz) a random or road signal is synthesised over
    /// when sampled at `rate_hz`, before rounding to the FFT grid: the
    /// SPEC's band, or for a road the model's default (ISO 8608: the spatial
    /// band 0.011..2.83 cycles/m at the speed; shaping: 0 to Nyquist), with
    /// the top clipped at the Nyquist frequency `rate_hz / 2`. The band is
    /// empty (`from >= to`) if it lies wholly above Nyquist; the signal is
    /// then 0. `None` for the analytic excitations.
    pub fn band_hz(&self, rate_hz: f64) -> Option<(f64, f64)> {
        self.spectral_plan(rate_hz).map(|plan| plan.band_hz)
    }

    /// The one-sided displacement PSD (m^2/Hz) a random or road signal is
    /// synthesised to at `f_hz` when sampled at `rate_hz`: the model's PSD
    /// inside [`ExcitationSpec::band_hz`], 0 outside. For a random SPEC
    /// whose band reaches past Nyquist, the level is raised so that the RMS
    /// is kept. `None` for the analytic excitations.
    pub fn psd_m2_per_hz(&self, f_hz: f64, rate_hz: f64) -> Option<f64> {
        let plan = self.spectral_plan(rate_hz)?;
        let (lo, hi) = plan.band_hz;
        if !(lo..=hi).contains(&f_hz) || lo >= hi {
            return Some(0.0);
        }
        let scale = plan
            .mean_square_m2
            .map_or(1.0, |target| target / plan.psd.integral(lo, hi));
        Some(plan.psd.value(f_hz) * scale)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec(text: &str) -> ExcitationSpec {
        text.parse().unwrap()
    }

    #[test]
    fn sample_reports_its_grid_and_length() {
        for text in [
            "sine:freq_hz=2,amplitude_m=0.01",
            "chirp:from_hz=1,to_hz=5,amplitude_m=0.01",
            "step:height_m=0.01",
            "random:from_hz=1,to_hz=5,rms_m=0.01",
            "road:class=A,speed_kmh=10",
        ] {
            let motion = spec(text).sample(-0.25, 50.0, 37, 2.0);
            assert_eq!((motion.start_s, motion.rate_hz), (-0.25, 50.0), "{text}");
            assert_eq!(motion.displacement_m.len(), 37, "{text}");
            assert_eq!(motion.velocity_m_per_s.len(), 37, "{text}");
            assert!(motion.displacement_m.iter().any(|&y| y != 0.0), "{text}");
            assert!(
                spec(text)
                    .sample(0.0, 50.0, 0, 2.0)
                    .displacement_m
                    .is_empty()
            );
        }
    }

    #[test]
    fn chirp_sweeps_over_the_duration_unless_told() {
        // Without sweep_s, T is the run's duration_s: the same samples as
        // an explicit sweep_s = duration_s, and duration_s is then ignored.
        let implicit = spec("chirp:from_hz=1,to_hz=30,amplitude_m=0.002");
        let explicit = spec("chirp:from_hz=1,to_hz=30,amplitude_m=0.002,sweep_s=8");
        let other = spec("chirp:from_hz=1,to_hz=30,amplitude_m=0.002,sweep_s=4");
        assert_eq!(
            implicit.sample(0.0, 100.0, 900, 8.0),
            explicit.sample(0.0, 100.0, 900, 8.0)
        );
        assert_ne!(
            implicit.sample(0.0, 100.0, 900, 8.0),
            other.sample(0.0, 100.0, 900, 8.0)
        );
        assert_eq!(
            explicit.sample(0.0, 100.0, 900, 8.0),
            explicit.sample(0.0, 100.0, 900, 3.0)
        );
    }

    #[test]
    fn speed_and_periodicity() {
        assert_eq!(
            spec("road:class=B,speed_kmh=72,seed=1").speed_kmh(),
            Some(72.0)
        );
        assert_eq!(
            spec("sine:freq_hz=9.65,amplitude_m=0.035").speed_kmh(),
            None
        );
        assert_eq!(
            spec("sine:freq_hz=9.65,amplitude_m=0.035").is_periodic(),
            Some(9.65)
        );
        assert_eq!(
            spec("chirp:from_hz=1,to_hz=5,amplitude_m=0.01").is_periodic(),
            None
        );
        assert_eq!(spec("road:class=B,speed_kmh=72").is_periodic(), None);
        assert_eq!(spec("step:height_m=0.01").band_hz(100.0), None);
        assert_eq!(
            spec("random:from_hz=1,to_hz=5,rms_m=0.01").band_hz(100.0),
            Some((1.0, 5.0))
        );
    }

    #[test]
    fn independent_posters_give_each_wheel_its_own_seed() {
        for (shared, independent) in [
            (
                "random:from_hz=1,to_hz=20,rms_m=0.003,seed=5",
                "random:from_hz=1,to_hz=20,rms_m=0.003,seed=5,posters=independent",
            ),
            (
                "road:class=C,speed_kmh=40,seed=5",
                "road:class=C,speed_kmh=40,seed=5,posters=independent",
            ),
        ] {
            let (shared, independent) = (spec(shared), spec(independent));
            let wheel = |x: &ExcitationSpec, i: usize| x.for_wheel(i).sample(0.0, 200.0, 400, 2.0);
            // Shared: every wheel the same samples as before the key existed.
            assert_eq!(wheel(&shared, 3), shared.sample(0.0, 200.0, 400, 2.0));
            // Independent: wheel 0 unchanged, wheel i the samples of seed 5 + i.
            assert_eq!(wheel(&independent, 0), wheel(&shared, 0));
            let seed_7 = spec(&shared.to_string().replace("seed=5", "seed=7"));
            assert_eq!(wheel(&independent, 2), seed_7.sample(0.0, 200.0, 400, 2.0));
            let (a, b) = (wheel(&independent, 0), wheel(&independent, 1));
            let dot: f64 = (a.displacement_m.iter().zip(&b.displacement_m))
                .map(|(x, y)| x * y)
                .sum();
            let norm = |v: &[f64]| v.iter().map(|x| x * x).sum::<f64>().sqrt();
            let r = dot / (norm(&a.displacement_m) * norm(&b.displacement_m));
            assert!(r.abs() < 0.5, "wheels 0 and 1 correlate {r}");
        }
        let sine = spec("sine:freq_hz=2,amplitude_m=0.01");
        assert_eq!(sine.for_wheel(3), sine);
    }

    #[test]
    fn random_psd_level_is_rms_squared_over_bandwidth() {
        let x = spec("random:from_hz=10,to_hz=30,rms_m=0.002");
        assert!((x.psd_m2_per_hz(20.0, 1000.0).unwrap() - 4e-6 / 20.0).abs() < 1e-18);
        assert_eq!(x.psd_m2_per_hz(5.0, 1000.0), Some(0.0));
        // Clipped at Nyquist (25 Hz): the level rises to keep the RMS.
        assert!((x.psd_m2_per_hz(20.0, 50.0).unwrap() - 4e-6 / 15.0).abs() < 1e-18);
        assert_eq!(spec("step:height_m=1").psd_m2_per_hz(1.0, 100.0), None);
    }
}
