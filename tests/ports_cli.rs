//! `rigscope ports` on a fake sysfs tree (so the test does not depend on
//! the machine's devices), and the `--port` / `--interface` shortcuts'
//! messages when a rig has no source, or several, of that kind.

use std::os::unix::fs::symlink;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

const BIN: &str = env!("CARGO_BIN_EXE_rigscope");

fn scratch(name: &str) -> PathBuf {
    let dir =
        std::env::temp_dir().join(format!("rigscope-ports-cli-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn write(path: &Path, text: &str) {
    std::fs::create_dir_all(path.parent().unwrap()).unwrap();
    std::fs::write(path, text).unwrap();
}

fn rigscope(args: &[&str]) -> Output {
    Command::new(BIN).args(args).output().expect("run rigscope")
}

/// A CP2102 adapter on ttyUSB0 and a CAN interface that is down.
fn fake_sysfs(root: &Path) {
    let usb = root.join("sys/devices/pci0/usb3/3-2");
    write(&usb.join("idVendor"), "10c4\n");
    write(&usb.join("idProduct"), "ea60\n");
    write(&usb.join("manufacturer"), "Silicon Labs\n");
    write(
        &usb.join("product"),
        "CP2102 USB to UART Bridge Controller\n",
    );
    let port = usb.join("3-2:1.0/ttyUSB0");
    std::fs::create_dir_all(&port).unwrap();
    let driver = root.join("sys/bus/usb-serial/drivers/cp210x");
    std::fs::create_dir_all(&driver).unwrap();
    symlink(&driver, port.join("driver")).unwrap();
    std::fs::create_dir_all(root.join("sys/class/tty/ttyUSB0")).unwrap();
    symlink(&port, root.join("sys/class/tty/ttyUSB0/device")).unwrap();
    std::fs::create_dir_all(root.join("sys/class/tty/ptmx")).unwrap();
    write(&root.join("sys/class/net/can1/type"), "280\n");
    write(&root.join("sys/class/net/can1/operstate"), "down\n");
    write(&root.join("sys/class/net/lo/type"), "772\n");
}

#[test]
fn ports_lists_a_usb_adapter_and_a_can_interface() {
    let root = scratch("sysfs");
    fake_sysfs(&root);
    let o = rigscope(&["ports", "--root", root.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = String::from_utf8(o.stdout).unwrap();
    assert_eq!(
        text,
        "serial ports:\n  /dev/ttyUSB0  usb 10c4:ea60 Silicon Labs CP2102 USB to UART Bridge \
         Controller  (driver cp210x)\nCAN interfaces:\n  can1  down\n"
    );
    let o = rigscope(&["ports", "--root", root.to_str().unwrap(), "--json"]);
    assert!(o.status.success());
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["serial"][0]["device"], "/dev/ttyUSB0");
    assert_eq!(v["serial"][0]["usb"]["vendor_id"], 0x10c4);
    assert_eq!(v["serial"][0]["usb"]["product_id"], 0xea60);
    assert_eq!(v["can"][0]["name"], "can1");
}

#[test]
fn ports_on_a_machine_without_any_says_where_to_look() {
    let root = scratch("empty");
    let o = rigscope(&["ports", "--root", root.to_str().unwrap()]);
    assert!(o.status.success());
    let text = String::from_utf8(o.stdout).unwrap();
    assert!(
        text.starts_with(
            "serial ports:\n  none (a USB board shows up as /dev/ttyUSB* or /dev/ttyACM*"
        ),
        "{text}"
    );
    assert!(text.ends_with("CAN interfaces:\n  none\n"), "{text}");
}

fn stderr_of(args: &[&str]) -> String {
    let o = rigscope(args);
    assert!(!o.status.success(), "{args:?} succeeded");
    String::from_utf8(o.stderr).unwrap()
}

#[test]
fn port_shortcut_names_the_sources_when_it_cannot_choose() {
    let repo = env!("CARGO_MANIFEST_DIR");
    let can_logger = format!("{repo}/rigs/can-logger.toml");
    let message = stderr_of(&[
        "record",
        "--rig",
        &can_logger,
        "--port",
        "/dev/ttyUSB0",
        "--dry-run",
    ]);
    assert_eq!(
        message.trim_end(),
        format!("error: --port: {can_logger} has no serial source (sources: bus (file))")
    );
    let dir = scratch("two-serial");
    let bench = std::fs::read_to_string(format!("{repo}/rigs/thesis-2dof-bench.toml")).unwrap();
    let two = bench.replacen(
        "[[source]]\nname = \"sim\"",
        "[[source]]\nname = \"daq2\"\nkind = \"serial\"\nport = \"/dev/ttyUSB1\"\n\n[[source]]\nname = \"sim\"",
        1,
    );
    let rig = dir.join("two.toml");
    std::fs::write(&rig, two).unwrap();
    let rig = rig.to_str().unwrap();
    let message = stderr_of(&[
        "record",
        "--rig",
        rig,
        "--port",
        "/dev/ttyUSB0",
        "--dry-run",
    ]);
    assert_eq!(
        message.trim_end(),
        format!(
            "error: --port: {rig} has 2 serial sources (daq, daq2): pick one with --source NAME, \
             or set it with --set source.NAME.port=..."
        )
    );
    let message = stderr_of(&["record", "--rig", rig, "--interface", "can0", "--dry-run"]);
    assert_eq!(
        message.trim_end(),
        format!(
            "error: --interface: {rig} has no can source (sources: daq (serial), daq2 (serial), \
             sim (sim))"
        )
    );
    // With --source picking one of the two, --port knows which.
    let message = stderr_of(&[
        "record",
        "--rig",
        rig,
        "--source",
        "daq2",
        "--port",
        "/nonexistent/tty",
        "--dry-run",
    ]);
    assert!(
        message.contains("source daq2: ") && message.contains("/nonexistent/tty"),
        "{message}"
    );
}
