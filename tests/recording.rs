//! Recordings at the process boundary: simulate to MCAP, info, replay,
//! recover after SIGKILL, and bad files.

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, SystemTime, UNIX_EPOCH};

fn bin() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_rigscope"));
    c.current_dir(env!("CARGO_MANIFEST_DIR"));
    c
}

fn rigscope(args: &[&str]) -> Output {
    bin().args(args).output().expect("run rigscope")
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("rigscope-rec-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn err(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn info_json(path: &Path) -> serde_json::Value {
    let o = rigscope(&["info", s(path), "--json"]);
    assert!(o.status.success(), "{}", err(&o));
    serde_json::from_slice(&o.stdout).unwrap()
}

/// Every message of a file, read by the `mcap` crate's own reader (not
/// rigscope's): (topic, log time).
fn third_party_messages(path: &Path) -> Vec<(String, u64)> {
    let bytes = std::fs::read(path).unwrap();
    mcap::MessageStream::new(&bytes)
        .unwrap()
        .map(|m| m.unwrap())
        .map(|m| (m.channel.topic.clone(), m.log_time))
        .collect()
}

#[test]
fn simulate_to_mcap_then_info_and_replay_a_slice() {
    let dir = scratch("sim");
    let out = dir.join("run.mcap");
    let o = rigscope(&[
        "simulate",
        "--rig",
        "rigs/thesis-2dof-halbach.toml",
        "--excitation",
        "chirp:from_hz=1,to_hz=30,amplitude_m=0.002",
        "--duration-s",
        "4",
        "--rate-hz",
        "1000",
        "--out",
        s(&out),
    ]);
    assert!(o.status.success(), "{}", err(&o));
    let info = info_json(&out);
    assert_eq!(info["complete"], true);
    assert_eq!(info["rig_name"], "thesis-2dof-halbach");
    let g = &info["groups"][0];
    assert_eq!(g["rows"], 4001);
    assert!((g["mean_rate_hz"].as_f64().unwrap() - 1000.0).abs() < 1e-6);
    let names: Vec<&str> = g["channels"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c["name"].as_str().unwrap())
        .collect();
    assert!(
        names.contains(&"voltage_v") && names.contains(&"top_acceleration_m_per_s2"),
        "{names:?}"
    );
    // The mcap crate reads every message of it.
    let msgs = third_party_messages(&out);
    // 4001 rows in blocks of rate / 20 = 50 rows.
    assert_eq!(
        msgs.iter().filter(|(t, _)| t == "/rigscope/sim").count(),
        81
    );
    // Re-record seconds 1 to 2.
    let slice = dir.join("slice.mcap");
    let o = rigscope(&[
        "replay",
        s(&out),
        "--max-speed",
        "--from-s",
        "1",
        "--to-s",
        "2",
        "--out",
        s(&slice),
    ]);
    assert!(o.status.success(), "{}", err(&o));
    let info = info_json(&slice);
    let g = &info["groups"][0];
    assert_eq!(g["rows"], 1000);
    assert!((g["first_time_ns"].as_i64().unwrap() - 1_000_000_000).abs() < 2);
    // No overwrite without --force.
    let o = rigscope(&["replay", s(&out), "--max-speed", "--out", s(&slice)]);
    assert_eq!(o.status.code(), Some(1));
    assert!(err(&o).contains("--force"), "{}", err(&o));
}

#[test]
fn bad_files_name_the_file_and_the_offset() {
    let dir = scratch("bad");
    let junk = dir.join("junk.mcap");
    std::fs::write(&junk, b"this is not an mcap file at all").unwrap();
    let o = rigscope(&["info", s(&junk)]);
    assert_eq!(o.status.code(), Some(1));
    let e = err(&o);
    assert!(
        e.contains("junk.mcap") && e.contains("offset 0") && e.contains("recover"),
        "{e}"
    );
    let o = rigscope(&["replay", s(&junk), "--max-speed"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(err(&o).contains("junk.mcap"), "{}", err(&o));
}

#[test]
fn killed_recording_recovers_all_but_the_last_chunk_interval() {
    let dir = scratch("kill");
    let out = dir.join("killed.mcap");
    let mut child = bin()
        .args([
            "record",
            "--rig",
            "rigs/thesis-2dof-halbach.toml",
            "--source",
            "sim",
            "--rate-hz",
            "2000",
            "--out",
            s(&out),
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_secs(3));
    let killed_ns = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .unwrap()
        .as_nanos() as i64;
    child.kill().unwrap(); // SIGKILL
    child.wait().unwrap();
    assert!(
        !out.exists(),
        "a killed recording is not renamed into place"
    );
    let partial = dir.join(".killed.mcap.partial");
    assert!(partial.exists());
    let o = rigscope(&["info", s(&partial)]);
    assert!(
        String::from_utf8_lossy(&o.stdout).contains("INCOMPLETE"),
        "{}",
        String::from_utf8_lossy(&o.stdout)
    );
    let fixed = dir.join("fixed.mcap");
    let o = rigscope(&["recover", s(&partial), "--out", s(&fixed)]);
    assert!(o.status.success(), "{}", err(&o));
    let info = info_json(&fixed);
    assert_eq!(info["complete"], true);
    let g = &info["groups"][0];
    let (first, last) = (
        g["first_time_ns"].as_i64().unwrap(),
        g["last_time_ns"].as_i64().unwrap(),
    );
    // Samples are stamped with the wall clock as they are simulated, so the
    // loss is the time between the last recovered sample and the kill.
    let lost_ms = (killed_ns - last) as f64 / 1e6;
    eprintln!(
        "recovered {:.3} s; lost the last {lost_ms:.1} ms",
        (last - first) as f64 / 1e9
    );
    assert!(
        lost_ms <= 100.0 + 20.0,
        "lost {lost_ms} ms (chunk interval 100 ms, 20 ms allowed for scheduling)"
    );
    assert_eq!(g["gaps"], 0);
    assert_eq!(
        g["rows"].as_i64().unwrap(),
        (last - first) / 500_000 + 1,
        "no sample missing before the cut"
    );
    assert!(!third_party_messages(&fixed).is_empty());
}

#[test]
fn sigterm_finishes_the_recording_cleanly() {
    let dir = scratch("term");
    let out = dir.join("term.mcap");
    let child = bin()
        .args([
            "record",
            "--rig",
            "rigs/thesis-2dof-halbach.toml",
            "--source",
            "sim",
            "--out",
            s(&out),
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(1500));
    // SAFETY: sending a signal to our own child process.
    unsafe { libc::kill(child.id() as i32, libc::SIGTERM) };
    let o = child.wait_with_output().unwrap();
    assert_eq!(o.status.code(), Some(0), "{}", err(&o));
    let info = info_json(&out);
    assert_eq!(info["complete"], true);
    let rows = info["groups"][0]["rows"].as_u64().unwrap();
    assert!(
        (1000..=2000).contains(&rows),
        "{rows} rows in 1.5 s at 1 kHz"
    );
    assert!(!dir.join(".term.mcap.partial").exists());
}
