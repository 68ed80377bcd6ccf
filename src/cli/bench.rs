//! `rigscope bench`: throughput figures, measured in-process on one core.
//! Speed targets are checked here, never by timed assertions in tests.

use super::builtin_rig;
use anyhow::Result;
use clap::Args;
use rigscope::excitation::ExcitationSpec;
use rigscope::model::{Discrete, Hold, InputPattern, Model, Simulator};
use rigscope::simulation::Run;
use std::time::Instant;

#[derive(Args, Debug)]
#[command(after_help = "\
Examples:
  rigscope bench
  rigscope bench --samples 200000 --repeats 3   # a quick look")]
pub struct BenchArgs {
    /// Samples per timed simulation run.
    #[arg(long, default_value_t = 2_000_000)]
    pub samples: usize,
    /// Timed runs (the median is reported).
    #[arg(long, default_value_t = 5)]
    pub repeats: usize,
    /// Seconds of 2 kHz data for the recording benchmark.
    #[arg(long, default_value_t = 600.0)]
    pub recording_s: f64,
}

pub fn run(args: &BenchArgs) -> Result<()> {
    let rig = builtin_rig("thesis-2dof-halbach")?;
    let model = Model::from_rig(&rig)?;
    let ss = &model.ss;
    let rate = 2000.0;
    let spec: ExcitationSpec = "chirp:from_hz=1,to_hz=30,amplitude_m=0.002".parse()?;
    let duration = args.samples as f64 / rate;
    let run = Run {
        excitation: spec,
        duration_s: duration,
        rate_hz: rate,
        hold: Hold::First,
        pattern: InputPattern::Single(0),
    };
    let input = run.input_block(ss, 0, args.samples);
    let disc = Discrete::new(ss, rate, Hold::First);
    println!(
        "simulation, 2-DOF rig (thesis Table 3.1), {} states, {} outputs, {} Hz, first-order hold",
        ss.states(),
        ss.outputs.len(),
        rate
    );
    let mut rates = Vec::new();
    for _ in 0..args.repeats.max(1) {
        let mut sim = Simulator::new(disc.clone());
        let t = Instant::now();
        // 64 Ki-sample blocks, as a streaming caller would.
        let mut first = 0;
        let mut check = 0.0;
        while first < args.samples {
            let n = (1 << 16).min(args.samples - first);
            let block = rigscope::model::InputBlock {
                displacement: input.displacement.columns(first, n).into_owned(),
                velocity: input.velocity.columns(first, n).into_owned(),
                acceleration: input.acceleration.columns(first, n).into_owned(),
            };
            let y = sim.run(&block);
            check += y[(0, n - 1)];
            first += n;
        }
        let secs = t.elapsed().as_secs_f64();
        std::hint::black_box(check);
        rates.push(args.samples as f64 / secs);
    }
    rates.sort_by(f64::total_cmp);
    let median = rates[rates.len() / 2];
    println!(
        "  {:.1} million samples/s (median of {}; min {:.1}, max {:.1}), every output computed; target >= 20",
        median / 1e6,
        rates.len(),
        rates[0] / 1e6,
        rates[rates.len() - 1] / 1e6
    );
    recording(args.recording_s, rate)?;
    decoders();
    let view = rigscope::viewer::bench_sink(4_000_000);
    println!("Rerun sink into an .rrd file, decimation off, 4 channels, 4000000 samples");
    println!("  {:.2} million samples/s; target >= 2", view / 1e6);
    identification()
}

/// A 5-parameter fit on 60 s at 2 kHz with two outputs, and a warm 10 s
/// sliding-window refit.
fn identification() -> Result<()> {
    let truth = builtin_rig("thesis-2dof-halbach")?;
    let f = rigscope::identify::bench(&truth, 1)?;
    println!(
        "identification, 2-DOF rig, 5 parameters, voltage + top acceleration, {} samples (60 s at 2 kHz)",
        f.samples
    );
    println!(
        "  full fit {:.0} ms CPU ({:.0} ms wall), {} iterations, worst error {:.1e}; target < 250 ms",
        f.full_fit_cpu_ms, f.full_fit_ms, f.full_iterations, f.full_max_rel_error
    );
    println!(
        "  10 s window refit {:.0} ms CPU ({:.0} ms wall), {} iterations, worst error {:.1e}; target < 50 ms",
        f.refit_cpu_ms, f.refit_ms, f.refit_iterations, f.refit_max_rel_error
    );
    Ok(())
}

/// Decoding rates of the acquisition paths (in memory, one core).
fn decoders() {
    let can = rigscope::acquire::can::bench_decode(2_000_000);
    println!(
        "CAN decoding, candump log with a DBC (one in four frames 64-byte FD), {} frames",
        can.frames
    );
    println!(
        "  {:.2} million frames/s, {:.0} MB/s of log; target >= 1",
        can.frames_per_s / 1e6,
        can.mb_per_s
    );
    for format in [
        rigscope::acquire::can::CanLogFormat::Asc,
        rigscope::acquire::can::CanLogFormat::Blf,
    ] {
        let b = rigscope::acquire::can::bench_logs::bench_decode_log(format, 2_000_000);
        println!(
            "CAN decoding, {} log with a DBC (same frames; BLF in 128 KiB zlib containers), {} frames",
            format.name(),
            b.frames
        );
        println!(
            "  {:.2} million frames/s, {:.0} MB/s of log; target >= 1",
            b.frames_per_s / 1e6,
            b.mb_per_s
        );
    }
    let lines = rigscope::acquire::serial::bench::bench_lines(2_000_000);
    println!("serial line decoding, `t,a,b,c,d` CSV lines in 4 KiB chunks, 2000000 lines");
    println!("  {:.2} million lines/s; target >= 1", lines / 1e6);
}

/// Process CPU time (user + system), seconds.
fn cpu_seconds() -> f64 {
    // SAFETY: getrusage writes into the zeroed struct we own.
    let mut u: libc::rusage = unsafe { std::mem::zeroed() };
    unsafe { libc::getrusage(libc::RUSAGE_SELF, &mut u) };
    let tv = |t: libc::timeval| t.tv_sec as f64 + t.tv_usec as f64 / 1e6;
    tv(u.ru_utime) + tv(u.ru_stime)
}

/// Sustained recording: the simulated rig, as fast as it goes, through the
/// pipeline into an MCAP file with `record`'s sink (uncompressed, 100 ms chunks).
pub fn recording(seconds_of_data: f64, rate_hz: f64) -> Result<()> {
    use super::recordings::{McapArgs, mcap_sink_with_fit, meta, run_pipeline};
    use super::simulate::sim_source;
    use rigscope::pipeline::Source;
    let rig = builtin_rig("thesis-2dof-halbach")?;
    let model = Model::from_rig(&rig)?;
    let spec: ExcitationSpec = "chirp:from_hz=1,to_hz=30,amplitude_m=0.002".parse()?;
    let run = Run {
        excitation: spec,
        duration_s: seconds_of_data,
        rate_hz,
        hold: Hold::First,
        pattern: InputPattern::Single(0),
    };
    let mut source = sim_source(&rig, model.ss, run, rigscope::rig::Pacing::Max, 0);
    source.block_rows = 1000;
    let channels = source.channels.len();
    let dir = std::env::temp_dir().join(format!("rigscope-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir)?;
    let path = dir.join("bench.mcap");
    let args = McapArgs {
        chunk_ms: 100,
        force: true,
    };
    let sink = mcap_sink_with_fit(
        &path,
        &args,
        &source.groups(),
        &meta(&rig, Default::default()),
        None,
    )?;
    let (t, cpu) = (Instant::now(), cpu_seconds());
    let report = run_pipeline(vec![Box::new(source)], vec![sink], None)?;
    let (wall, cpu) = (t.elapsed().as_secs_f64(), cpu_seconds() - cpu);
    let bytes = std::fs::metadata(&path)?.len();
    let _ = std::fs::remove_dir_all(&dir);
    let rows: u64 = report.sources.iter().map(|s| s.rows).sum();
    let samples = rows as f64 * channels as f64;
    println!(
        "recording, simulated 2-DOF rig -> pipeline -> record's MCAP sink (uncompressed, 100 ms chunks), {channels} channels, {rows} rows"
    );
    println!(
        "  {:.1} million samples/s wall, {:.1} million samples per CPU-second ({:.2} s wall, {:.2} s CPU), {:.1} MB/s raw, file {:.1} MB; drops {}; target >= 10",
        samples / wall / 1e6,
        samples / cpu / 1e6,
        wall,
        cpu,
        samples * 8.0 / wall / 1e6,
        bytes as f64 / 1e6,
        report.lost_rows()
    );
    Ok(())
}
