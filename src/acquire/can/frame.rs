//! One CAN or CAN FD frame as a plain, allocation-free value, and the
//! SocketCAN error-frame classes (linux/can/error.h) it may carry.
//!
//! Owns the frame representation shared by the candump parser, the live
//! socket adapter and the decoder. It must not parse text or touch sockets.

/// Extended frame format flag in a SocketCAN `can_id` (linux/can.h).
pub const CAN_EFF_FLAG: u32 = 0x8000_0000;
/// Remote transmission request flag.
pub const CAN_RTR_FLAG: u32 = 0x4000_0000;
/// Error frame flag.
pub const CAN_ERR_FLAG: u32 = 0x2000_0000;
/// The 29 id bits of an extended frame.
pub const CAN_EFF_MASK: u32 = 0x1FFF_FFFF;
/// The 11 id bits of a standard frame.
pub const CAN_SFF_MASK: u32 = 0x0000_07FF;
/// Error class bits of an error frame's id (linux/can/error.h).
pub const CAN_ERR_MASK: u32 = 0x1FFF_FFFF;
/// Error class: bus off.
pub const CAN_ERR_BUSOFF: u32 = 0x0000_0040;
/// CAN FD flag: bit rate switch (second bit rate for the payload).
pub const CANFD_BRS: u8 = 0x01;
/// CAN FD flag: error state indicator of the transmitting node.
pub const CANFD_ESI: u8 = 0x02;

/// Error classes of linux/can/error.h, bit and short name.
const ERROR_CLASSES: [(u32, &str); 10] = [
    (0x001, "tx-timeout"),
    (0x002, "lost-arbitration"),
    (0x004, "controller"),
    (0x008, "protocol-violation"),
    (0x010, "transceiver"),
    (0x020, "no-ack"),
    (CAN_ERR_BUSOFF, "bus-off"),
    (0x080, "bus-error"),
    (0x100, "restarted"),
    (0x200, "error-counter"),
];

/// A received frame. `data[..len]` is the payload; the rest is zero, so
/// a signal that reaches past `len` reads zeros, never out of bounds.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct CanFrame {
    /// Receive time: the log's timestamp or the socket's, in ns since the
    /// Unix epoch.
    pub t_ns: i64,
    /// 11- or 29-bit identifier without flags; for an error frame, the
    /// error class bits.
    pub id: u32,
    pub extended: bool,
    /// A CAN FD frame (up to 64 bytes).
    pub fd: bool,
    /// FD bit rate switch.
    pub brs: bool,
    /// FD error state indicator.
    pub esi: bool,
    /// A SocketCAN error frame (`id` holds the error class).
    pub error: bool,
    /// A remote transmission request (no payload; `len` is the DLC).
    pub remote: bool,
    pub data: [u8; 64],
    pub len: u8,
}

impl Default for CanFrame {
    fn default() -> Self {
        CanFrame {
            t_ns: 0,
            id: 0,
            extended: false,
            fd: false,
            brs: false,
            esi: false,
            error: false,
            remote: false,
            data: [0; 64],
            len: 0,
        }
    }
}

impl CanFrame {
    /// A classic data frame; `None` when `data` is longer than 8 bytes or
    /// the id does not fit its format.
    pub fn classic(t_ns: i64, id: u32, extended: bool, data: &[u8]) -> Option<CanFrame> {
        let mask = if extended { CAN_EFF_MASK } else { CAN_SFF_MASK };
        if data.len() > 8 || id & !mask != 0 {
            return None;
        }
        let mut f = CanFrame {
            t_ns,
            id,
            extended,
            ..CanFrame::default()
        };
        f.data[..data.len()].copy_from_slice(data);
        f.len = data.len() as u8;
        Some(f)
    }

    /// A frame from a SocketCAN `can_id` word (id plus EFF/RTR/ERR flags)
    /// and payload; `fd_flags` is `Some` for a CAN FD frame. `None` when
    /// the payload is too long for the frame kind.
    pub fn from_can_id(t_ns: i64, can_id: u32, data: &[u8], fd_flags: Option<u8>) -> Option<Self> {
        let max = if fd_flags.is_some() { 64 } else { 8 };
        if data.len() > max {
            return None;
        }
        let error = can_id & CAN_ERR_FLAG != 0;
        let extended = !error && can_id & CAN_EFF_FLAG != 0;
        let mask = if error || extended {
            CAN_EFF_MASK
        } else {
            CAN_SFF_MASK
        };
        let flags = fd_flags.unwrap_or(0);
        let mut f = CanFrame {
            t_ns,
            id: can_id & mask,
            extended,
            fd: fd_flags.is_some(),
            brs: flags & CANFD_BRS != 0,
            esi: flags & CANFD_ESI != 0,
            error,
            remote: !error && can_id & CAN_RTR_FLAG != 0,
            ..CanFrame::default()
        };
        f.data[..data.len()].copy_from_slice(data);
        f.len = data.len() as u8;
        Some(f)
    }

    /// The payload, `data[..len]`.
    pub fn payload(&self) -> &[u8] {
        &self.data[..usize::from(self.len).min(64)]
    }

    /// The lookup key of a data frame: the id with bit 31 set for extended
    /// ids (as DBC files number extended messages).
    pub fn key(&self) -> u32 {
        message_key(self.id, self.extended)
    }

    /// True for an error frame whose class bits say bus-off.
    pub fn is_bus_off(&self) -> bool {
        self.error && self.id & CAN_ERR_BUSOFF != 0
    }

    /// For an error frame: the names of its error classes, comma
    /// separated (e.g. "bus-error, no-ack"), or "unspecified".
    pub fn error_description(&self) -> String {
        let names: Vec<&str> = ERROR_CLASSES
            .iter()
            .filter(|(bit, _)| self.id & bit != 0)
            .map(|(_, name)| *name)
            .collect();
        if names.is_empty() {
            "unspecified".to_string()
        } else {
            names.join(", ")
        }
    }
}

/// A message's lookup key: the id with bit 31 set for extended ids.
pub fn message_key(id: u32, extended: bool) -> u32 {
    if extended { id | CAN_EFF_FLAG } else { id }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn can_id_flags_are_split_out() {
        let f = CanFrame::from_can_id(5, 0x8000_0123, &[1, 2], None).unwrap();
        assert_eq!(
            (f.id, f.extended, f.remote, f.error),
            (0x123, true, false, false)
        );
        assert_eq!(f.payload(), &[1, 2]);
        assert_eq!(f.key(), 0x8000_0123);

        let r = CanFrame::from_can_id(5, 0x4000_0456, &[], None).unwrap();
        assert_eq!((r.id, r.extended, r.remote), (0x456, false, true));

        let e = CanFrame::from_can_id(5, 0x2000_0040, &[0; 8], None).unwrap();
        assert!(e.error && !e.extended && e.is_bus_off());
        assert_eq!(e.error_description(), "bus-off");
    }

    #[test]
    fn fd_flags_and_lengths() {
        let f = CanFrame::from_can_id(0, 0x100, &[7; 64], Some(CANFD_BRS)).unwrap();
        assert!(f.fd && f.brs && !f.esi);
        assert_eq!(f.payload().len(), 64);
        assert!(CanFrame::from_can_id(0, 0x100, &[7; 9], None).is_none());
        assert!(CanFrame::from_can_id(0, 0x100, &[7; 65], Some(0)).is_none());
    }

    #[test]
    fn error_classes_are_named() {
        let e = CanFrame::from_can_id(0, CAN_ERR_FLAG | 0xA0, &[], None).unwrap();
        assert_eq!(e.error_description(), "no-ack, bus-error");
        assert!(!e.is_bus_off());
        let none = CanFrame::from_can_id(0, CAN_ERR_FLAG, &[], None).unwrap();
        assert_eq!(none.error_description(), "unspecified");
    }

    #[test]
    fn classic_checks_id_width() {
        assert!(CanFrame::classic(0, 0x800, false, &[]).is_none());
        assert!(CanFrame::classic(0, 0x800, true, &[]).is_some());
        assert!(CanFrame::classic(0, 0x7FF, false, &[0; 9]).is_none());
    }
}
