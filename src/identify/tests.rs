//! Simulate-then-identify tests (data from `synth`: 20 kHz simulation
//! decimated to 2 kHz, 1 % output noise).
use super::synth::{self, Recipe};
use super::*;

pub fn rig(path: &str) -> Rig {
    let text = std::fs::read_to_string(format!("{}/{path}", env!("CARGO_MANIFEST_DIR")))
        .expect("rig file");
    Rig::parse(&text, path, &[]).expect("rig parses")
}

#[test]
fn smoke() {
    let truth = rig("rigs/thesis-2dof-halbach.toml");
    let ex = "random:from_hz=1,to_hz=40,rms_m=0.001,seed=1";
    let d = synth::dataset(&truth, &Recipe { excitation: ex, duration_s: 30.0, skip_s: 0.0, rate_hz: 2000.0, input_kind: BaseInput::Displacement, quantities: &["voltage", "top_acceleration", "bottom_acceleration"], noise: 0.01, seed: 1 });
    let start = synth::perturbed(&truth, &DEFAULT_KEYS, &[2.0, 0.5, 3.0, 1.0 / 3.0, 1.5]);
    let t = std::time::Instant::now();
    let id = identify(&start, &[d], &Options::default()).unwrap();
    eprintln!("{}", serde_json::to_string_pretty(&id).unwrap());
    eprintln!("{:?}", t.elapsed());
}
