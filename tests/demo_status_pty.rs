//! The demo's live status line, seen as a user at a terminal sees it: the
//! real binary runs with its stderr on the slave side of a pty (so it is a
//! terminal) and the test reads the master side. Each second the line is
//! redrawn in place with `\r`: time, rows, drops and the newest fit, and
//! never wider than one 80-column row (a wider one wraps and `\r` can no
//! longer redraw it).

use serialport::{SerialPort, TTYPort};
use std::io::Read;
use std::os::unix::io::{FromRawFd, IntoRawFd};
use std::process::{Command, Stdio};
use std::time::Duration;

const BIN: &str = env!("CARGO_BIN_EXE_rigscope");

#[test]
fn the_demo_shows_a_live_status_line_with_its_fits() {
    let dir = std::env::temp_dir().join(format!("rigscope-demo-status-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let (mut master, slave) = TTYPort::pair().expect("open a pty pair");
    master.set_timeout(Duration::from_millis(200)).unwrap();
    // SAFETY: the fd comes from into_raw_fd, so it is owned once, here.
    let stderr = unsafe { Stdio::from_raw_fd(slave.into_raw_fd()) };
    let mut child = Command::new(BIN)
        .args(["demo", "--duration-s", "8", "--viewer", "none", "--out-dir"])
        .arg(&dir)
        .stdout(Stdio::null())
        .stderr(stderr)
        .spawn()
        .unwrap();
    let mut seen = Vec::new();
    let mut buf = [0u8; 4096];
    let status = loop {
        match master.read(&mut buf) {
            Ok(n) => seen.extend_from_slice(&buf[..n]),
            Err(e) if e.kind() == std::io::ErrorKind::TimedOut => {}
            Err(_) => {} // EIO once the child has closed the slave
        }
        if let Some(status) = child.try_wait().unwrap() {
            break status;
        }
    };
    let text = String::from_utf8_lossy(&seen).to_string();
    assert!(status.success(), "demo failed: {text}");
    let lines: Vec<&str> = text
        .split(['\r', '\n'])
        .filter(|l| l.contains("rows/s"))
        .collect();
    assert!(lines.len() >= 3, "fewer than 3 status lines in: {text:?}");
    assert!(
        lines
            .iter()
            .any(|l| l.contains("fit ") && l.contains("bl ")),
        "no fit on the status line: {lines:?}"
    );
    for l in &lines {
        assert!(l.chars().count() <= 79, "wider than a terminal row: {l:?}");
        assert!(l.contains("drops 0"), "{l:?}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}
