//! Speed figures of identification, for `cargo test --release -- --ignored
//! identify_bench --nocapture`: a 5-parameter fit of 60 s at 2 kHz with two
//! outputs (voltage, top acceleration), started a factor of up to 3 off,
//! and a warm-started refit of a 10 s window. Wall-clock time is measured
//! here and only here (tests never assert on it); the data are synthesised
//! first and not timed.

use super::synth::{self, Recipe};
use super::{BaseInput, DEFAULT_KEYS, IdentifyError, Options, identify, refit};
use crate::rig::Rig;
use std::time::Instant;

#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct BenchFigures {
    pub samples: usize,
    /// Wall-clock time (inflated when other jobs share the cores).
    pub full_fit_ms: f64,
    /// CPU time of this thread (the fit is single-threaded).
    pub full_fit_cpu_ms: f64,
    pub full_iterations: usize,
    pub refit_ms: f64,
    pub refit_cpu_ms: f64,
    pub refit_iterations: usize,
    /// Largest relative error of the five parameters, full fit.
    pub full_max_rel_error: f64,
    /// Largest relative error after the refit.
    pub refit_max_rel_error: f64,
}

/// Run the benchmark on `truth` (a quarter-car rig).
pub fn bench(truth: &Rig, seed: u64) -> Result<BenchFigures, IdentifyError> {
    let excitation = format!("random:from_hz=1,to_hz=40,rms_m=0.001,seed={seed}");
    let quantities = ["voltage", "top_acceleration"];
    let recipe = |duration_s: f64, seed: u64| Recipe {
        excitation: &excitation,
        duration_s,
        skip_s: 0.0,
        rate_hz: 2000.0,
        input_kind: BaseInput::Displacement,
        quantities: &quantities,
        noise: 0.01,
        seed,
    };
    let full = synth::dataset(truth, &recipe(60.0, seed));
    let window = synth::dataset(truth, &recipe(10.0, seed + 1));
    let start = synth::perturbed(truth, &DEFAULT_KEYS, &[2.0, 0.5, 3.0, 1.0 / 3.0, 1.5]);
    let (t, cpu) = (Instant::now(), thread_cpu_ms());
    let fitted = identify(&start, std::slice::from_ref(&full), &Options::default())?;
    let (full_fit_ms, full_fit_cpu_ms) = (t.elapsed().as_secs_f64() * 1e3, thread_cpu_ms() - cpu);
    let (t, cpu) = (Instant::now(), thread_cpu_ms());
    let again = refit(&start, std::slice::from_ref(&window), &fitted.warm, 10)?;
    let (refit_ms, refit_cpu_ms) = (t.elapsed().as_secs_f64() * 1e3, thread_cpu_ms() - cpu);
    let error = |id: &super::Identification| {
        DEFAULT_KEYS
            .iter()
            .zip(&id.warm.values)
            .map(|(k, v)| (v / truth.value(k).unwrap_or(f64::NAN) - 1.0).abs())
            .fold(0.0, f64::max)
    };
    Ok(BenchFigures {
        samples: full.samples(),
        full_fit_ms,
        full_fit_cpu_ms,
        full_iterations: fitted.fit.iterations,
        refit_ms,
        refit_cpu_ms,
        refit_iterations: again.fit.iterations,
        full_max_rel_error: error(&fitted),
        refit_max_rel_error: error(&again),
    })
}

/// CPU time of the calling thread in ms (`CLOCK_THREAD_CPUTIME_ID`).
fn thread_cpu_ms() -> f64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `ts` is a valid, writable timespec for the call.
    let rc = unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut ts) };
    if rc != 0 {
        return f64::NAN;
    }
    ts.tv_sec as f64 * 1e3 + ts.tv_nsec as f64 * 1e-6
}
