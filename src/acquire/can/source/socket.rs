//! A live SocketCAN interface (`can0`, `vcan0`) as a [`FrameSource`]:
//! classic or CAN FD raw socket, kernel receive timestamps, error frames
//! enabled, and reconnection with backoff after errors and bus-off.
//!
//! Timestamps: `SO_TIMESTAMPNS` (the kernel's wall-clock receive time of
//! each frame, via socketcan's `read_frame_with_timestamps`); when a frame
//! arrives without one, the host time at the read. Hardware timestamps
//! (`SO_TIMESTAMPING`) are in the adapter's own clock domain, not wall
//! time, so they are not used. Bus-off: the socket is closed and reopened
//! with backoff; restarting the controller itself is the kernel's job
//! (`ip link set can0 type can restart-ms 100`). This is the thin edge; it
//! must not decode.

use std::io;
use std::time::{Duration, Instant, SystemTime};

use socketcan::{CanAnyFrame, CanFdSocket, CanSocket, EmbeddedFrame, Frame, Socket, SocketOptions};

use super::{FrameSource, NextFrame, SourceError};
use crate::acquire::can::frame::{CANFD_BRS, CANFD_ESI, CanFrame};
use crate::recording::{Event, EventKind};

/// Longest a read waits before reporting [`NextFrame::Idle`].
const READ_TIMEOUT: Duration = Duration::from_millis(50);
const FIRST_BACKOFF: Duration = Duration::from_millis(100);
const MAX_BACKOFF: Duration = Duration::from_secs(5);

enum Sock {
    Classic(CanSocket),
    Fd(CanFdSocket),
}

/// A SocketCAN interface.
pub struct SocketCanSource {
    interface: String,
    fd: bool,
    socket: Option<Sock>,
    backoff: Duration,
    retry_at: Option<Instant>,
    /// Why the socket was lost, for the reconnect event.
    lost: Option<(i64, String)>,
    events: Vec<Event>,
    reconnects: u64,
}

impl SocketCanSource {
    /// Opens `interface` (CAN FD frames too when `fd`). Failing here is a
    /// start-up error; later failures reconnect.
    pub fn open(interface: &str, fd: bool) -> Result<Self, SourceError> {
        let socket = open_socket(interface, fd).map_err(|source| SourceError::Socket {
            interface: interface.to_string(),
            source,
        })?;
        Ok(SocketCanSource {
            interface: interface.to_string(),
            fd,
            socket: Some(socket),
            backoff: FIRST_BACKOFF,
            retry_at: None,
            lost: None,
            events: Vec::new(),
            reconnects: 0,
        })
    }

    fn lose(&mut self, t_ns: i64, why: String) {
        self.socket = None;
        self.retry_at = Some(Instant::now() + self.backoff);
        self.lost.get_or_insert((t_ns, why));
    }

    fn try_reconnect(&mut self) -> NextFrame {
        let now = Instant::now();
        if let Some(at) = self.retry_at
            && now < at
        {
            std::thread::sleep((at - now).min(READ_TIMEOUT));
            return NextFrame::Idle;
        }
        match open_socket(&self.interface, self.fd) {
            Ok(s) => {
                self.socket = Some(s);
                self.reconnects += 1;
                self.backoff = FIRST_BACKOFF;
                let (t_lost, why) = self.lost.take().unwrap_or((0, String::new()));
                self.events.push(Event {
                    t_ns: host_ns(),
                    kind: EventKind::Reconnect,
                    group: None,
                    count: 1,
                    message: format!("{} reopened (lost at {t_lost} ns: {why})", self.interface),
                });
            }
            Err(_) => {
                self.backoff = (self.backoff * 2).min(MAX_BACKOFF);
                self.retry_at = Some(now + self.backoff);
            }
        }
        NextFrame::Idle
    }
}

fn open_socket(interface: &str, fd: bool) -> io::Result<Sock> {
    let sock = if fd {
        let s = CanFdSocket::open(interface)?;
        s.set_error_filter_accept_all()?;
        // Kernels or drivers without SO_TIMESTAMPNS: host time instead.
        let _ = s.set_recv_timestamp(true);
        s.set_read_timeout(READ_TIMEOUT)?;
        Sock::Fd(s)
    } else {
        let s = CanSocket::open(interface)?;
        s.set_error_filter_accept_all()?;
        let _ = s.set_recv_timestamp(true);
        s.set_read_timeout(READ_TIMEOUT)?;
        Sock::Classic(s)
    };
    Ok(sock)
}

fn host_ns() -> i64 {
    ns(SystemTime::now())
}

fn ns(t: SystemTime) -> i64 {
    t.duration_since(SystemTime::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as i64)
}

/// A socketcan frame as ours; `None` only for a malformed length.
fn convert(frame: &CanAnyFrame, t_ns: i64) -> Option<CanFrame> {
    match frame {
        CanAnyFrame::Fd(f) => {
            let flags =
                if f.is_brs() { CANFD_BRS } else { 0 } | if f.is_esi() { CANFD_ESI } else { 0 };
            CanFrame::from_can_id(t_ns, f.id_word(), f.data(), Some(flags))
        }
        CanAnyFrame::Remote(f) => {
            let mut c = CanFrame::from_can_id(t_ns, f.id_word(), &[], None)?;
            c.len = f.dlc().min(8) as u8;
            Some(c)
        }
        CanAnyFrame::Normal(f) => CanFrame::from_can_id(t_ns, f.id_word(), f.data(), None),
        CanAnyFrame::Error(f) => CanFrame::from_can_id(t_ns, f.id_word(), f.data(), None),
    }
}

impl FrameSource for SocketCanSource {
    fn next_frame(&mut self) -> Result<NextFrame, SourceError> {
        let read = match &self.socket {
            None => return Ok(self.try_reconnect()),
            Some(Sock::Classic(s)) => s
                .read_frame_with_timestamps()
                .map(|(f, ts)| (CanAnyFrame::from(f), ts)),
            Some(Sock::Fd(s)) => s.read_frame_with_timestamps(),
        };
        match read {
            Ok((frame, ts)) => {
                let t_ns = ts.socket.map_or_else(host_ns, ns);
                Ok(convert(&frame, t_ns).map_or(NextFrame::Idle, NextFrame::Frame))
            }
            Err(e)
                if matches!(
                    e.kind(),
                    io::ErrorKind::WouldBlock
                        | io::ErrorKind::TimedOut
                        | io::ErrorKind::Interrupted
                ) =>
            {
                Ok(NextFrame::Idle)
            }
            Err(e) => {
                self.lose(host_ns(), e.to_string());
                Ok(NextFrame::Idle)
            }
        }
    }

    fn drain_events(&mut self, out: &mut Vec<Event>) {
        out.append(&mut self.events);
    }

    fn bus_off(&mut self, t_ns: i64) {
        self.lose(t_ns, "bus-off".to_string());
    }

    fn reconnects(&self) -> u64 {
        self.reconnects
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::acquire::can::CanDecoder;
    use crate::acquire::can::source::{CanRunConfig, run_can_source};
    use crate::acquire::{Overflow, SourceMessage, SourceOutput, Stop};

    #[test]
    fn socketcan_frames_convert() {
        use socketcan::{CanDataFrame, CanFdFrame, ExtendedId, StandardId};
        let d = CanDataFrame::new(StandardId::new(0x123).unwrap(), &[1, 2]).unwrap();
        let c = convert(&CanAnyFrame::Normal(d), 5).unwrap();
        assert_eq!(
            (c.id, c.extended, c.payload()),
            (0x123, false, &[1u8, 2][..])
        );
        let mut fd = CanFdFrame::new(ExtendedId::new(0x1ABC_DEF0).unwrap(), &[9; 12]).unwrap();
        fd.set_brs(true);
        let c = convert(&CanAnyFrame::Fd(fd), 5).unwrap();
        assert!(c.fd && c.brs && !c.esi && c.extended && c.len == 12);
    }

    /// Live: `RIGSCOPE_CAN_IFACE=can0 cargo test -- --ignored live_interface`.
    /// Opens the interface, reads for 2 s and prints what it saw.
    #[test]
    #[ignore = "needs a SocketCAN interface named by RIGSCOPE_CAN_IFACE"]
    fn live_interface() {
        let Ok(iface) = std::env::var("RIGSCOPE_CAN_IFACE") else {
            eprintln!("RIGSCOPE_CAN_IFACE is not set; nothing to test");
            return;
        };
        let fd = std::env::var("RIGSCOPE_CAN_FD").is_ok_and(|v| v == "1");
        let rt = tokio::runtime::Builder::new_multi_thread()
            .worker_threads(2)
            .enable_all()
            .build()
            .unwrap();
        rt.block_on(async move {
            let src = SocketCanSource::open(&iface, fd).expect("open the interface");
            let mut dec = CanDecoder::new("can", &[], None).unwrap();
            let (tx, mut rx) = tokio::sync::mpsc::channel(64);
            let mut out = SourceOutput::new(tx, Overflow::DropAndCount);
            let (stop_tx, stop) = Stop::new();
            let drain = tokio::spawn(async move {
                let mut events = Vec::new();
                while let Some(m) = rx.recv().await {
                    if let SourceMessage::Event(e) = m {
                        events.push(e);
                    }
                }
                events
            });
            tokio::spawn(async move {
                tokio::time::sleep(Duration::from_secs(2)).await;
                let _ = stop_tx.send(true);
            });
            let stats = run_can_source(src, &mut dec, &mut out, stop, &CanRunConfig::default())
                .await
                .expect("read the interface");
            drop(out);
            let events = drain.await.unwrap();
            eprintln!("{iface}: {stats:?}");
            for e in &events {
                eprintln!("event: {e:?}");
            }
            assert!(!stats.closed);
        });
    }
}
