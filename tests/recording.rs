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

/// `--out DIR --force` used to record the whole run and then fail at the
/// rename, without naming the partial file it kept: a directory is refused
/// before anything runs.
#[test]
fn a_directory_as_out_is_refused_before_recording() {
    let dir = scratch("outdir");
    let target = dir.join("runs");
    std::fs::create_dir_all(&target).unwrap();
    let o = rigscope(&[
        "record",
        "--rig",
        "rigs/thesis-2dof-halbach.toml",
        "--source",
        "sim",
        "--duration-s",
        "1",
        "--out",
        s(&target),
        "--force",
    ]);
    assert!(!o.status.success(), "exit 0: {}", err(&o));
    let e = err(&o);
    assert!(e.contains("is a directory: --out takes a file name"), "{e}");
    assert!(
        !dir.join(".runs.partial").exists(),
        "a partial file was left"
    );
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
        // Not MCAP at all: `recover` cannot read it either; `convert` may.
        e.contains("junk.mcap")
            && e.contains("offset 0")
            && e.contains("rigscope convert")
            && !e.contains("recover"),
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

#[test]
fn wav_converts_to_mcap_and_mcap_to_csv() {
    let dir = scratch("wav");
    let wav = dir.join("daq.wav");
    let spec = hound::WavSpec {
        channels: 2,
        sample_rate: 4000,
        bits_per_sample: 24,
        sample_format: hound::SampleFormat::Int,
    };
    let mut w = hound::WavWriter::create(&wav, spec).unwrap();
    for k in 0..8000 {
        let phase = k as f64 / 4000.0 * 2.0 * std::f64::consts::PI * 7.0;
        w.write_sample((phase.sin() * 4_000_000.0) as i32).unwrap();
        w.write_sample(k).unwrap();
    }
    w.finalize().unwrap();
    let rig = dir.join("rig.toml");
    let text = std::fs::read_to_string("rigs/thesis-2dof-halbach.toml").unwrap()
        + "\n[[channel]]\nname = \"a_top\"\nquantity = \"top_acceleration\"\nunit = \"m/s^2\"\nwav_channel = 0\nfull_scale = 49.05\n\
           \n[[channel]]\nname = \"count\"\nquantity = \"index\"\nunit = \"1\"\nwav_channel = 1\nfull_scale = 8388608.0\nscale = 2.0\noffset = 1.0\n";
    std::fs::write(&rig, text).unwrap();
    let mcap = dir.join("daq.mcap");
    let o = rigscope(&["convert", s(&wav), "--rig", s(&rig), "--out", s(&mcap)]);
    assert!(o.status.success(), "{}", err(&o));
    let info = info_json(&mcap);
    let g = &info["groups"][0];
    assert_eq!(g["rows"], 8000);
    assert!((g["mean_rate_hz"].as_f64().unwrap() - 4000.0).abs() < 1e-6);
    let csv = dir.join("daq.csv");
    let o = rigscope(&["convert", s(&mcap), "--out", s(&csv), "--wide"]);
    assert!(o.status.success(), "{}", err(&o));
    let text = std::fs::read_to_string(&csv).unwrap();
    let mut lines = text.lines();
    assert_eq!(lines.next().unwrap(), "time_ns,a_top,count");
    let row: Vec<f64> = lines
        .nth(1234)
        .unwrap()
        .split(',')
        .map(|v| v.parse().unwrap())
        .collect();
    // Frame 1234: count = 1234 / 2^23 * 2^23 * 2 + 1.
    assert_eq!(row[0], 1234.0 * 250_000.0);
    assert_eq!(row[2], 1234.0 * 2.0 + 1.0);
    let expect = ((1234.0 / 4000.0 * 2.0 * std::f64::consts::PI * 7.0).sin() * 4_000_000.0).trunc()
        / 8388608.0
        * 49.05;
    assert!((row[1] - expect).abs() < 1e-9, "{} vs {expect}", row[1]);
}

#[test]
fn candump_log_converts_with_the_rig_dbc() {
    let dir = scratch("candump");
    let here = env!("CARGO_MANIFEST_DIR");
    let rig = dir.join("rig.toml");
    let text = std::fs::read_to_string("rigs/thesis-2dof-halbach.toml").unwrap()
        + &format!(
            "\n[source]\nkind = \"file\"\npath = \"{here}/tests/data/can/rig.log\"\ndbc = \"{here}/tests/data/can/rig.dbc\"\n\
             \n[[channel]]\nname = \"v_load\"\nquantity = \"voltage\"\nunit = \"V\"\ndbc_signal = \"Shaker.Voltage\"\n\
             \n[[channel]]\nname = \"a_top\"\nquantity = \"top_acceleration\"\nunit = \"m/s^2\"\ndbc_signal = \"Shaker.TopAccel\"\n\
             \n[[channel]]\nname = \"x_top\"\nquantity = \"top_displacement\"\nunit = \"m\"\ndbc_signal = \"Displacement.TopDisp\"\n"
        );
    std::fs::write(&rig, text).unwrap();
    let out = dir.join("can.mcap");
    let o = rigscope(&[
        "convert",
        &format!("{here}/tests/data/can/rig.log"),
        "--rig",
        s(&rig),
        "--out",
        s(&out),
    ]);
    assert!(o.status.success(), "{}", err(&o));
    let e = err(&o);
    assert!(
        e.contains("unknown-id frames") && e.contains("bad lines"),
        "{e}"
    );
    let info = info_json(&out);
    let rows: Vec<(String, u64)> = info["groups"]
        .as_array()
        .unwrap()
        .iter()
        .map(|g| {
            (
                g["name"].as_str().unwrap().to_string(),
                g["rows"].as_u64().unwrap(),
            )
        })
        .collect();
    // 24 whole Shaker frames (cantools' decode) and the 2-byte one, whose
    // Voltage fits (its other signals are NaN and counted as broken: the
    // signals that fit are decoded); 12 Displacement frames with the
    // TopDisp page.
    assert!(
        rows.iter().any(|(n, r)| n.ends_with("Shaker") && *r == 25),
        "{rows:?}"
    );
    assert!(
        rows.iter()
            .any(|(n, r)| n.contains("Displacement") && *r == 12),
        "{rows:?}"
    );
}

#[test]
fn csv_with_a_time_column_converts_with_scaling() {
    let dir = scratch("csv");
    let csv = dir.join("daq.csv");
    let mut text = String::from("t_ms,a_raw,v\n");
    for k in 0..500 {
        text.push_str(&format!("{}.5,{},{}\n", k * 2, k, k as f64 * 0.01));
    }
    text.push_str("garbage line\n");
    std::fs::write(&csv, text).unwrap();
    let rig = dir.join("rig.toml");
    let body = std::fs::read_to_string("rigs/thesis-2dof-halbach.toml").unwrap()
        + "\n[source]\nkind = \"file\"\npath = \"daq.csv\"\ntime_field = \"t_ms\"\ntime_unit = \"ms\"\n\
           \n[[channel]]\nname = \"a_top\"\nquantity = \"top_acceleration\"\nunit = \"m/s^2\"\nfield = \"a_raw\"\nscale = 0.5\noffset = -1.0\n\
           \n[[channel]]\nname = \"v_load\"\nquantity = \"voltage\"\nunit = \"V\"\nfield = 2\n";
    std::fs::write(&rig, body).unwrap();
    let out = dir.join("daq.mcap");
    let o = rigscope(&["convert", s(&csv), "--rig", s(&rig), "--out", s(&out)]);
    assert!(o.status.success(), "{}", err(&o));
    assert!(err(&o).contains("1 bad lines"), "{}", err(&o));
    let wide = dir.join("back.csv");
    assert!(
        rigscope(&["convert", s(&out), "--out", s(&wide), "--wide"])
            .status
            .success()
    );
    let back = std::fs::read_to_string(&wide).unwrap();
    let mut lines = back.lines();
    assert_eq!(lines.next().unwrap(), "time_ns,a_top,v_load");
    let row: Vec<f64> = lines
        .nth(100)
        .unwrap()
        .split(',')
        .map(|v| v.parse().unwrap())
        .collect();
    assert_eq!(row, vec![200.5e6, 100.0 * 0.5 - 1.0, 1.0]);
    assert_eq!(back.lines().count(), 501);
}

#[test]
fn record_reads_a_serial_board_through_a_pty() {
    use serialport::SerialPort;
    use std::io::Write;
    let dir = scratch("pty");
    let (mut master, slave) = serialport::TTYPort::pair().expect("pty pair");
    let port = slave.name().expect("slave name");
    let rig = dir.join("rig.toml");
    let text = std::fs::read_to_string("rigs/thesis-2dof-bench.toml")
        .unwrap()
        .replace("/dev/ttyUSB0", &port);
    std::fs::write(&rig, text).unwrap();
    let out = dir.join("board.mcap");
    let child = bin()
        .args([
            "record",
            "--rig",
            s(&rig),
            "--out",
            s(&out),
            "--duration-s",
            "2.5",
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Let the recorder open the port, then stream 1 kHz lines for ~1.5 s.
    std::thread::sleep(Duration::from_millis(600));
    master
        .write_all(b"t_s,a_base,a_top,a_bottom,v_load\n")
        .unwrap();
    for k in 0..1500u32 {
        let line = format!(
            "{:.3},{},{},{},{}\n",
            f64::from(k) * 1e-3,
            k,
            -(k as i64),
            2 * k,
            f64::from(k) * 1e-3
        );
        master.write_all(line.as_bytes()).unwrap();
        if k == 700 {
            master.write_all(b"%%garbage%%\n1.0,2.0\n").unwrap();
        }
        if k % 10 == 0 {
            std::thread::sleep(Duration::from_millis(10));
        }
    }
    let o = child.wait_with_output().unwrap();
    drop(slave);
    let e = err(&o);
    // The rig's sim source records too; the board's group is "daq".
    assert!(o.status.success() || o.status.code() == Some(3), "{e}");
    let info = info_json(&out);
    let daq = info["groups"]
        .as_array()
        .unwrap()
        .iter()
        .find(|g| g["name"] == "daq")
        .cloned()
        .unwrap_or_else(|| panic!("{info}"));
    assert_eq!(daq["rows"], 1500, "{e}");
    assert!(e.contains("2 bad lines"), "{e}");
    let bytes = std::fs::read(&out).unwrap();
    let rec = rigscope::recording::read_recording(&bytes).unwrap();
    let g = rec.groups.iter().position(|g| g.name == "daq").unwrap() as u16;
    let rows: Vec<f64> = rec
        .blocks
        .iter()
        .filter(|b| b.group == g)
        .flat_map(|b| b.values.chunks(4).map(|r| r[0]).collect::<Vec<_>>())
        .collect();
    assert_eq!(
        rows,
        (0..1500).map(f64::from).collect::<Vec<_>>(),
        "every good line once, in order"
    );
}

#[test]
fn a_viewer_that_never_reads_does_not_hold_up_the_recording() {
    let dir = scratch("stalled");
    // A "viewer" that accepts connections and never reads a byte.
    let listener = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let port = listener.local_addr().unwrap().port();
    let held = std::thread::spawn(move || {
        let mut open = Vec::new();
        for s in listener.incoming().take(4).flatten() {
            open.push(s);
        }
        std::thread::sleep(Duration::from_secs(30));
    });
    let out = dir.join("stalled.mcap");
    let started = std::time::Instant::now();
    let o = bin()
        .args([
            "record",
            "--rig",
            "rigs/thesis-2dof-shaker.toml",
            "--source",
            "sim",
            "--duration-s",
            "3",
            "--out",
            s(&out),
            "--viewer",
            &format!("connect=rerun+http://127.0.0.1:{port}/proxy"),
        ])
        .output()
        .unwrap();
    let took = started.elapsed();
    assert!(o.status.success(), "{}", err(&o));
    // Generous bound (no tight timing in tests): 3 s of recording plus the
    // view's 1 s flush timeout, far from the 30 s the viewer would hold.
    assert!(took < Duration::from_secs(20), "took {took:?}");
    let info = info_json(&out);
    assert_eq!(info["complete"], true);
    let rows = info["groups"][0]["rows"].as_u64().unwrap();
    assert!(
        (2900..=3100).contains(&rows),
        "{rows} rows in 3 s at 1 kHz: the recording was not slowed"
    );
    assert_eq!(info["dropped_samples"].as_u64().unwrap_or(0), 0);
    drop(held);
}

/// Before: `record --duration-s 30` at 2 kHz wrote 59,980 of 60,000 rows:
/// the wall-clock stop at the duration came before the simulated rig's
/// last block was due (the source starts a few ms after the timer), and
/// the block was lost; here 2.005 s wrote 4000 of 4010 rows. The duration
/// is now cut by source time, so every row of it is kept, and no more.
#[test]
fn record_duration_keeps_every_row_of_it() {
    let out = scratch("duration").join("d.mcap");
    let o = rigscope(&[
        "record",
        "--rig",
        "rigs/thesis-2dof-shaker.toml",
        "--source",
        "sim",
        "--duration-s",
        "2.005",
        "--rate-hz",
        "2000",
        "--out",
        s(&out),
    ]);
    assert!(o.status.success(), "{}", err(&o));
    let info = info_json(&out);
    assert_eq!(info["groups"][0]["rows"], 4010, "{}", err(&o));
}

/// A recording made with `--set` stores the rig with the overrides written
/// in (it stored the file as read, so a replay or identification of it
/// used other parameters), and lists them in a form that survives spaces.
#[test]
fn a_recording_stores_the_rig_with_its_set_overrides() {
    let dir = scratch("set");
    let out = dir.join("set.mcap");
    short_simulation(
        &out,
        &[
            "--set",
            "harvester.bl_tm=77.5",
            "--set",
            "description=a rig with spaces",
        ],
    );
    let rec = rigscope::recording::read_recording(&std::fs::read(&out).unwrap()).unwrap();
    let rig = rigscope::rig::Rig::parse(&rec.meta.rig_toml, "stored", &[]).unwrap();
    assert_eq!(rig.value("harvester.bl_tm"), Some(77.5));
    assert_eq!(rig.description, "a rig with spaces");
    let json = info_json(&out);
    assert_eq!(
        json["overrides"],
        serde_json::json!(["harvester.bl_tm=77.5", "description=a rig with spaces"])
    );
    let o = rigscope(&["info", s(&out)]);
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(
        text.contains("--set description=a rig with spaces"),
        "{text}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// 0.2 s of the thesis rig at 1 kHz into `out`, with `extra` arguments.
fn short_simulation(out: &Path, extra: &[&str]) {
    let mut args = vec!["simulate", "--rig", "rigs/thesis-2dof-halbach.toml"];
    args.extend_from_slice(extra);
    args.extend_from_slice(&[
        "--excitation",
        "sine:freq_hz=5,amplitude_m=0.001",
        "--duration-s",
        "0.2",
        "--rate-hz",
        "1000",
        "--out",
        s(out),
    ]);
    let o = rigscope(&args);
    assert!(o.status.success(), "{}", err(&o));
}

/// `recover` of a file cut inside its header records keeps no data: it
/// said "recovered" and exited 0 with a file no command could read.
#[test]
fn recover_that_keeps_nothing_fails() {
    let dir = scratch("nothing");
    let out = dir.join("run.mcap");
    short_simulation(&out, &[]);
    let cut = dir.join("cut.mcap");
    let bytes = std::fs::read(&out).unwrap();
    std::fs::write(&cut, &bytes[..2000]).unwrap();
    let fixed = dir.join("fixed.mcap");
    let o = rigscope(&["recover", s(&cut), "--out", s(&fixed)]);
    assert!(!o.status.success());
    assert!(err(&o).contains("nothing recovered"), "{}", err(&o));
    let _ = std::fs::remove_dir_all(&dir);
}
