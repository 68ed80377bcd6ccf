//! `rigscope ports`: the serial ports (with their USB vendor, product and
//! serial number) and CAN interfaces of this machine, to fill in a rig's
//! `port` or `interface`. The listing is `rigscope::acquire::ports`; this
//! file only prints it.

use anyhow::{Context, Result};
use clap::Args;
use rigscope::acquire::ports::{self, Ports, SerialPortInfo};
use std::fmt::Write as _;
use std::path::PathBuf;

#[derive(Args, Debug)]
#[command(after_help = "\
Examples:
  rigscope ports
  rigscope ports --json

Serial ports come from /sys/class/tty (those with a device behind them),
with the USB ids and strings of the adapter and the /dev/serial/by-id names,
which survive a replug: use one as the rig's `port`, or pass it with
`rigscope record --port`. CAN interfaces are the network interfaces of type
CAN (280) in /sys/class/net; bring one up with `ip link set can0 up type
can bitrate 500000`. The legacy ttyS ports of the 8250 driver are only
counted. Linux only.")]
pub struct PortsArgs {
    /// Print JSON instead of a table.
    #[arg(long)]
    pub json: bool,
    /// Read sysfs and /dev under this directory instead of / (for tests).
    #[arg(long, value_name = "DIR", default_value = "/", hide = true)]
    pub root: PathBuf,
}

pub fn run(args: &PortsArgs) -> Result<()> {
    let found = ports::list(&args.root)
        .with_context(|| format!("listing ports under {}", args.root.display()))?;
    match args.json {
        true => println!("{}", serde_json::to_string_pretty(&found)?),
        false => print!("{}", table(&found)),
    }
    Ok(())
}

/// The human listing.
pub fn table(found: &Ports) -> String {
    let mut out = String::from("serial ports:\n");
    for port in &found.serial {
        out.push_str(&serial_line(port));
    }
    if found.serial.is_empty() {
        out.push_str(
            "  none (a USB board shows up as /dev/ttyUSB* or /dev/ttyACM*: check the \
             cable, and `dmesg` after plugging it in)\n",
        );
    }
    if found.legacy_uarts > 0 {
        let _ = writeln!(
            out,
            "  ({} legacy ttyS port(s) of the 8250 driver not listed: most are not wired)",
            found.legacy_uarts
        );
    }
    out.push_str("CAN interfaces:\n");
    for can in &found.can {
        let _ = writeln!(
            out,
            "  {}  {}",
            can.name,
            can.state.as_deref().unwrap_or("state unknown")
        );
    }
    if found.can.is_empty() {
        out.push_str("  none\n");
    }
    out
}

fn serial_line(port: &SerialPortInfo) -> String {
    let mut line = format!("  {}", port.device);
    if let Some(usb) = &port.usb {
        let _ = write!(line, "  usb {:04x}:{:04x}", usb.vendor_id, usb.product_id);
        for text in [&usb.manufacturer, &usb.product].into_iter().flatten() {
            let _ = write!(line, " {text}");
        }
        if let Some(serial) = &usb.serial_number {
            let _ = write!(line, ", serial {serial}");
        }
    }
    if let Some(driver) = &port.driver {
        let _ = write!(line, "  (driver {driver})");
    }
    line.push('\n');
    for link in &port.by_id {
        let _ = writeln!(line, "    {link}");
    }
    line
}
