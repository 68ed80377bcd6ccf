//! The serial ports and CAN interfaces a Linux machine has, read from sysfs
//! (`/sys/class/tty`, `/sys/class/net`) and `/dev/serial/by-id`, for
//! `rigscope ports`. It owns only that directory walk; every path is taken
//! under a root directory, so tests give it a fake tree. It opens no port
//! and knows nothing of rigs or sources.
//!
//! Not `serialport::available_ports`: without libudev (this build has none)
//! it cannot be pointed at a test tree, and it lists the phantom `ttyS*`
//! ports of the legacy 8250 driver, which are counted here instead.

use serde::Serialize;
use std::path::{Path, PathBuf};

/// The driver of the legacy PC UARTs: the kernel makes 4 to 32 `ttyS*`
/// whether or not they are wired, so they are counted, not listed.
const LEGACY_UART_DRIVER: &str = "serial8250";

/// `/sys/class/net/*/type` of a CAN interface (`ARPHRD_CAN`).
const ARPHRD_CAN: &str = "280";

#[derive(Debug, thiserror::Error)]
pub enum PortsError {
    #[error("cannot read {path}")]
    Read {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
}

/// A USB device behind a port, from its `idVendor`, `idProduct`,
/// `manufacturer`, `product` and `serial` files.
#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
pub struct UsbDevice {
    pub vendor_id: u16,
    pub product_id: u16,
    pub manufacturer: Option<String>,
    pub product: Option<String>,
    pub serial_number: Option<String>,
}

#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
pub struct SerialPortInfo {
    /// `/dev/NAME`, as a rig's `port` names it.
    pub device: String,
    /// `/dev/serial/by-id/...` links to it: a name that survives a replug.
    pub by_id: Vec<String>,
    /// The kernel driver (`ftdi_sio`, `cdc_acm`, `cp210x`, ...).
    pub driver: Option<String>,
    pub usb: Option<UsbDevice>,
}

#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
pub struct CanInterface {
    pub name: String,
    /// `operstate`: `up`, `down`, `unknown`.
    pub state: Option<String>,
}

#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize)]
pub struct Ports {
    pub serial: Vec<SerialPortInfo>,
    pub can: Vec<CanInterface>,
    /// Legacy `ttyS*` ports of the 8250 driver, not listed.
    pub legacy_uarts: usize,
}

/// Everything under `root` (`/` on a real machine).
pub fn list(root: &Path) -> Result<Ports, PortsError> {
    let mut ports = Ports::default();
    let by_id = by_id_links(root)?;
    for (name, dir) in entries(&root.join("sys/class/tty"))? {
        // Virtual terminals and ptys have no `device`.
        let Ok(device) = std::fs::canonicalize(dir.join("device")) else {
            continue;
        };
        let driver = link_name(&device.join("driver"));
        if driver.as_deref() == Some(LEGACY_UART_DRIVER) {
            ports.legacy_uarts += 1;
            continue;
        }
        ports.serial.push(SerialPortInfo {
            device: format!("/dev/{name}"),
            by_id: by_id
                .iter()
                .filter(|(_, target)| *target == name)
                .map(|(link, _)| link.clone())
                .collect(),
            driver,
            usb: usb_device(&device),
        });
    }
    for (name, dir) in entries(&root.join("sys/class/net"))? {
        if read_trimmed(&dir.join("type")).as_deref() == Some(ARPHRD_CAN) {
            ports.can.push(CanInterface {
                state: read_trimmed(&dir.join("operstate")),
                name,
            });
        }
    }
    Ok(ports)
}

/// A directory's entries as (name, path), sorted by name; a missing
/// directory has none (a machine without the class, or a container).
fn entries(dir: &Path) -> Result<Vec<(String, PathBuf)>, PortsError> {
    let read = match std::fs::read_dir(dir) {
        Ok(read) => read,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(source) => {
            return Err(PortsError::Read {
                path: dir.to_path_buf(),
                source,
            });
        }
    };
    let mut found: Vec<(String, PathBuf)> = read
        .filter_map(Result::ok)
        .map(|e| (e.file_name().to_string_lossy().into_owned(), e.path()))
        .collect();
    found.sort();
    Ok(found)
}

/// `/dev/serial/by-id/LINK` -> the tty name it points at.
fn by_id_links(root: &Path) -> Result<Vec<(String, String)>, PortsError> {
    let links = entries(&root.join("dev/serial/by-id"))?;
    Ok(links
        .into_iter()
        .filter_map(|(name, path)| {
            let target = link_name(&path)?;
            Some((format!("/dev/serial/by-id/{name}"), target))
        })
        .collect())
}

/// The last component of a symlink's target.
fn link_name(path: &Path) -> Option<String> {
    let target = std::fs::read_link(path).ok()?;
    Some(target.file_name()?.to_string_lossy().into_owned())
}

fn read_trimmed(path: &Path) -> Option<String> {
    let text = std::fs::read_to_string(path).ok()?;
    let text = text.trim();
    (!text.is_empty()).then(|| text.to_string())
}

/// The nearest ancestor of a tty's device directory that is a USB device
/// (has `idVendor` and `idProduct`): the interface's parent.
fn usb_device(device: &Path) -> Option<UsbDevice> {
    let hex =
        |dir: &Path, file: &str| u16::from_str_radix(&read_trimmed(&dir.join(file))?, 16).ok();
    device.ancestors().take(6).find_map(|dir| {
        Some(UsbDevice {
            vendor_id: hex(dir, "idVendor")?,
            product_id: hex(dir, "idProduct")?,
            manufacturer: read_trimmed(&dir.join("manufacturer")),
            product: read_trimmed(&dir.join("product")),
            serial_number: read_trimmed(&dir.join("serial")),
        })
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::os::unix::fs::symlink;

    fn write(path: &Path, text: &str) {
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        std::fs::write(path, text).unwrap();
    }

    /// A fake sysfs: an FTDI adapter (ttyUSB0, via its interface
    /// directory), a CDC-ACM board with no strings, a legacy ttyS0, a
    /// virtual tty, can0 and an Ethernet interface.
    fn fake_root(root: &Path) {
        let _ = std::fs::remove_dir_all(root);
        let usb = root.join("sys/devices/pci0/usb1/1-1");
        write(&usb.join("idVendor"), "0403\n");
        write(&usb.join("idProduct"), "6001\n");
        write(&usb.join("manufacturer"), "FTDI\n");
        write(&usb.join("product"), "FT232R USB UART\n");
        write(&usb.join("serial"), "A50285BI\n");
        let iface = usb.join("1-1:1.0");
        std::fs::create_dir_all(iface.join("ttyUSB0")).unwrap();
        std::fs::create_dir_all(root.join("sys/bus/usb-serial/drivers/ftdi_sio")).unwrap();
        symlink(
            root.join("sys/bus/usb-serial/drivers/ftdi_sio"),
            iface.join("ttyUSB0/driver"),
        )
        .unwrap();
        let acm = root.join("sys/devices/pci0/usb1/1-2");
        write(&acm.join("idVendor"), "2341\n");
        write(&acm.join("idProduct"), "0043\n");
        std::fs::create_dir_all(acm.join("1-2:1.0")).unwrap();
        let legacy = root.join("sys/devices/platform/serial8250/tty/ttyS0");
        std::fs::create_dir_all(&legacy).unwrap();
        std::fs::create_dir_all(root.join("sys/bus/platform/drivers/serial8250")).unwrap();
        symlink(
            root.join("sys/bus/platform/drivers/serial8250"),
            legacy.join("driver"),
        )
        .unwrap();
        let tty = root.join("sys/class/tty");
        std::fs::create_dir_all(&tty).unwrap();
        for (name, device) in [
            ("ttyUSB0", iface.join("ttyUSB0")),
            ("ttyACM0", acm.join("1-2:1.0")),
            ("ttyS0", legacy.clone()),
        ] {
            std::fs::create_dir_all(tty.join(name)).unwrap();
            symlink(device, tty.join(name).join("device")).unwrap();
        }
        std::fs::create_dir_all(tty.join("tty1")).unwrap();
        let by_id = root.join("dev/serial/by-id");
        std::fs::create_dir_all(&by_id).unwrap();
        symlink(
            "../../ttyUSB0",
            by_id.join("usb-FTDI_FT232R_USB_UART_A50285BI-if00-port0"),
        )
        .unwrap();
        write(&root.join("sys/class/net/can0/type"), "280\n");
        write(&root.join("sys/class/net/can0/operstate"), "up\n");
        write(&root.join("sys/class/net/eth0/type"), "1\n");
    }

    #[test]
    fn lists_usb_serial_ports_and_can_interfaces_of_a_fake_sysfs() {
        let root = std::env::temp_dir().join(format!("rigscope-ports-{}", std::process::id()));
        fake_root(&root);
        let ports = list(&root).unwrap();
        assert_eq!(ports.legacy_uarts, 1);
        assert_eq!(ports.serial.len(), 2, "{ports:?}");
        let acm = &ports.serial[0];
        assert_eq!(acm.device, "/dev/ttyACM0");
        assert_eq!(
            acm.usb,
            Some(UsbDevice {
                vendor_id: 0x2341,
                product_id: 0x0043,
                manufacturer: None,
                product: None,
                serial_number: None,
            })
        );
        let ftdi = &ports.serial[1];
        assert_eq!(ftdi.device, "/dev/ttyUSB0");
        assert_eq!(ftdi.driver.as_deref(), Some("ftdi_sio"));
        assert_eq!(
            ftdi.by_id,
            ["/dev/serial/by-id/usb-FTDI_FT232R_USB_UART_A50285BI-if00-port0"]
        );
        let usb = ftdi.usb.as_ref().unwrap();
        assert_eq!((usb.vendor_id, usb.product_id), (0x0403, 0x6001));
        assert_eq!(usb.product.as_deref(), Some("FT232R USB UART"));
        assert_eq!(usb.serial_number.as_deref(), Some("A50285BI"));
        assert_eq!(
            ports.can,
            [CanInterface {
                name: "can0".into(),
                state: Some("up".into())
            }]
        );
        std::fs::remove_dir_all(&root).unwrap();
    }

    #[test]
    fn an_empty_root_has_no_ports() {
        let root =
            std::env::temp_dir().join(format!("rigscope-ports-empty-{}", std::process::id()));
        std::fs::create_dir_all(&root).unwrap();
        assert_eq!(list(&root).unwrap(), Ports::default());
    }
}
