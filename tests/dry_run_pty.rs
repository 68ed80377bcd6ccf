//! `rigscope record --dry-run` end to end through a pseudo-terminal, and
//! `--port` / `--set source.NAME.port` on the way: the test plays the
//! bench's DAQ board (a header, then `t_s,a_base,a_top,a_bottom,v_load`
//! lines at about 500 Hz, every 50th line garbage) into the master side
//! of a pty, and the real binary reads the slave side as the rig's serial
//! port. The dry run must print rows with channel names and units, print
//! and count the bad lines, and write no file.

use serialport::{SerialPort, TTYPort};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

const BIN: &str = env!("CARGO_BIN_EXE_rigscope");

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("rigscope-dry-run-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Write `bytes`, riding out the timeouts of a full pty buffer.
fn write_all(port: &mut TTYPort, mut bytes: &[u8], stop: &AtomicBool) {
    while !bytes.is_empty() && !stop.load(Ordering::SeqCst) {
        match port.write(bytes) {
            Ok(n) => bytes = &bytes[n..],
            Err(e) if e.kind() == std::io::ErrorKind::TimedOut => {}
            Err(_) => return, // the reader went away
        }
    }
}

/// The board: until `stop`, a line every 2 ms; line 50, 100, ... garbage.
fn play_board(mut master: TTYPort, stop: Arc<AtomicBool>) {
    write_all(&mut master, b"t_s,a_base,a_top,a_bottom,v_load\n", &stop);
    let mut seq: u64 = 1;
    while !stop.load(Ordering::SeqCst) {
        let line = match seq % 50 {
            0 => "garbage line\n".to_string(), // one field of five
            _ => format!(
                "{:.3},{:.3},0.5,-0.25,{:.4}\n",
                seq as f64 * 0.002,
                (seq % 7) as f64,
                0.001 * (seq % 10) as f64
            ),
        };
        write_all(&mut master, line.as_bytes(), &stop);
        seq += 1;
        std::thread::sleep(Duration::from_millis(2));
    }
}

/// Run `rigscope ARGS` while the board plays into the pty at `link`.
fn with_board(dir: &Path, args: &[&str]) -> Output {
    let (mut master, slave) = TTYPort::pair().expect("open a pty pair");
    master.set_timeout(Duration::from_millis(200)).unwrap();
    let slave_path = slave.name().expect("pty slave has a name");
    let link = dir.join("ttyBOARD");
    std::os::unix::fs::symlink(&slave_path, &link).unwrap();
    let stop = Arc::new(AtomicBool::new(false));
    let board = {
        let stop = stop.clone();
        std::thread::spawn(move || play_board(master, stop))
    };
    let args: Vec<String> = args
        .iter()
        .map(|a| a.replace("PORT", &link.display().to_string()))
        .collect();
    let out = Command::new(BIN)
        .args(&args)
        .current_dir(dir)
        .output()
        .expect("run rigscope");
    stop.store(true, Ordering::SeqCst);
    board.join().unwrap();
    drop(slave);
    out
}

fn bench_rig() -> String {
    format!("{}/rigs/thesis-2dof-bench.toml", env!("CARGO_MANIFEST_DIR"))
}

fn check_dry_run(dir: &Path, out: &Output) {
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stdout}\n{stderr}");
    let rows: Vec<&str> = stdout.lines().filter(|l| l.starts_with("daq  ")).collect();
    assert!(!rows.is_empty(), "no rows printed:\n{stdout}\n{stderr}");
    for row in &rows {
        for named in [
            "a_base=",
            " m/s^2",
            "a_top=0.5 m/s^2",
            "a_bottom=-0.25 m/s^2",
            " V",
        ] {
            assert!(row.contains(named), "{row:?} lacks {named:?}");
        }
    }
    assert!(
        stdout.contains("event parse_error daq: ") && stdout.contains("lines skipped on"),
        "bad lines not shown:\n{stdout}"
    );
    // The closing counts: the lines and the bad lines, and no file.
    assert!(stderr.contains("wrote nothing (dry run): "), "{stderr}");
    let bad = stderr
        .split(" bad lines")
        .next()
        .and_then(|head| head.rsplit(", ").next())
        .and_then(|n| n.trim().parse::<u64>().ok())
        .unwrap_or_else(|| panic!("no bad-line count:\n{stderr}"));
    assert!(bad >= 1, "{stderr}");
    let files: Vec<_> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n != "ttyBOARD")
        .collect();
    assert!(files.is_empty(), "the dry run wrote {files:?}");
}

#[test]
fn dry_run_prints_named_rows_and_counts_bad_lines_through_a_pty() {
    let dir = scratch("port");
    let rig = bench_rig();
    let out = with_board(
        &dir,
        &[
            "record",
            "--rig",
            &rig,
            "--port",
            "PORT",
            "--dry-run",
            "--duration-s",
            "1.5",
        ],
    );
    check_dry_run(&dir, &out);
}

#[test]
fn dry_run_through_set_source_name_port() {
    let dir = scratch("set");
    let rig = bench_rig();
    let out = with_board(
        &dir,
        &[
            "record",
            "--rig",
            &rig,
            "--source",
            "daq",
            "--set",
            "source.daq.port=PORT",
            "--dry-run",
            "--duration-s",
            "1.5",
        ],
    );
    check_dry_run(&dir, &out);
}
