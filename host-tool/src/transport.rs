//! SocketCAN transport: one raw CAN socket with deadlines, kernel receive timestamps and the
//! socket's drop counter (`SO_RXQ_OVFL`), and errors that say how to fix a missing interface.

use std::io::{self, IoSliceMut};
use std::os::fd::{AsFd, AsRawFd};
use std::time::{Duration, Instant, SystemTime};

use nix::errno::Errno;
use nix::poll::{PollFd, PollFlags, PollTimeout, poll};
use nix::sys::socket::{ControlMessageOwned, MsgFlags, recvmsg, setsockopt, sockopt};
use socketcan::frame::can_frame_default;
use socketcan::{CanFilter, CanFrame, CanSocket, EmbeddedFrame, Socket, SocketOptions};

/// Receive buffer asked for, bytes: about 8,000 queued frames (a CAN skb costs ~1 KiB of
/// buffer), over a second of the fastest telemetry a 1 Mbit/s bus carries.
const RECEIVE_BUFFER: usize = 8 << 20;

/// Size of the kernel's `struct can_frame`, the unit a raw CAN socket reads.
const CAN_FRAME_BYTES: usize = 16;

/// A failure of the CAN transport, with the action that fixes it where there is one.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum TransportError {
    /// The named interface does not exist.
    #[error(
        "CAN interface `{iface}` not found. For a virtual bus create it with:\n  \
         sudo ip link add dev {iface} type vcan && sudo ip link set up {iface}\n\
         (on a real adapter check the cable/driver and `ip link show`; select another with --iface or AMB_CAN_IFACE)"
    )]
    NoSuchInterface {
        /// The interface asked for.
        iface: String,
    },
    /// The kernel has no SocketCAN support (no `can`/`can-raw` modules).
    #[error(
        "this kernel has no SocketCAN support (opening a CAN socket on `{iface}` failed: address family not supported). \
         Load the modules with `sudo modprobe can-raw vcan`; a kernel built without CONFIG_CAN needs the VM path of tools/test-all"
    )]
    NoSocketCan {
        /// The interface asked for.
        iface: String,
    },
    /// The interface exists but is down.
    #[error("CAN interface `{iface}` is down: bring it up with `sudo ip link set up {iface}`")]
    InterfaceDown {
        /// The interface.
        iface: String,
    },
    /// Any other socket failure.
    #[error("CAN socket on `{iface}`: {action} failed: {source}")]
    Io {
        /// The interface.
        iface: String,
        /// What was being done.
        action: &'static str,
        /// The operating system's error.
        #[source]
        source: io::Error,
    },
}

/// A frame with the time the kernel received it.
#[derive(Debug, Clone)]
pub struct Received {
    /// The frame.
    pub frame: CanFrame,
    /// Kernel receive time (`SO_TIMESTAMPNS`), or the time it was read when the kernel gave none.
    pub time: SystemTime,
}

/// What the protocol layers need from a CAN bus: the SocketCAN [`CanBus`], or an in-memory bus
/// in tests.
pub trait Bus {
    /// Interface name (for messages and logs).
    fn iface(&self) -> &str;
    /// Sends one frame, waiting up to `timeout` for room in the transmit queue.
    fn send(&mut self, frame: &CanFrame, timeout: Duration) -> Result<(), TransportError>;
    /// The next received frame, or `None` once `deadline` passes.
    fn recv_until(&mut self, deadline: Instant) -> Result<Option<Received>, TransportError>;
    /// Frames the receive queue dropped since the bus was opened.
    fn dropped(&self) -> u32 {
        0
    }
}

impl Bus for CanBus {
    fn iface(&self) -> &str {
        CanBus::iface(self)
    }
    fn send(&mut self, frame: &CanFrame, timeout: Duration) -> Result<(), TransportError> {
        CanBus::send(self, frame, timeout)
    }
    fn recv_until(&mut self, deadline: Instant) -> Result<Option<Received>, TransportError> {
        CanBus::recv_until(self, deadline)
    }
    fn dropped(&self) -> u32 {
        CanBus::dropped(self)
    }
}

/// A raw CAN socket bound to one interface.
#[derive(Debug)]
pub struct CanBus {
    sock: CanSocket,
    iface: String,
    dropped: u32,
}

impl CanBus {
    /// Opens `iface`, enables receive timestamps and the drop counter.
    pub fn open(iface: &str) -> Result<Self, TransportError> {
        let sock = CanSocket::open(iface).map_err(|e| open_error(iface, e))?;
        let io = |action| {
            move |source| TransportError::Io {
                iface: iface.to_owned(),
                action,
                source,
            }
        };
        sock.set_recv_timestamp(true)
            .map_err(io("enabling receive timestamps"))?;
        setsockopt(&sock.as_fd(), sockopt::RxqOvfl, &1)
            .map_err(|e| io("enabling SO_RXQ_OVFL")(e.into()))?;
        sock.set_nonblocking(true)
            .map_err(io("setting non-blocking mode"))?;
        // A deep receive queue rides out scheduling stalls at high frame rates: as root the
        // limit `net.core.rmem_max` does not apply (SO_RCVBUFFORCE); otherwise the kernel
        // caps SO_RCVBUF at it. Neither failing is fatal: the drop counter reports the result.
        if setsockopt(&sock.as_fd(), sockopt::RcvBufForce, &RECEIVE_BUFFER).is_err() {
            let _ = setsockopt(&sock.as_fd(), sockopt::RcvBuf, &RECEIVE_BUFFER);
        }
        Ok(Self {
            sock,
            iface: iface.to_owned(),
            dropped: 0,
        })
    }

    /// The interface name.
    pub fn iface(&self) -> &str {
        &self.iface
    }

    /// Frames the kernel dropped at this socket's receive queue since it was opened (cumulative,
    /// from the `SO_RXQ_OVFL` counter of the last frame read).
    pub fn dropped(&self) -> u32 {
        self.dropped
    }

    /// Receives only frames whose identifier matches one of `filters` (`(id, mask)` pairs).
    pub fn set_filters(&self, filters: &[(u32, u32)]) -> Result<(), TransportError> {
        let filters: Vec<CanFilter> = filters
            .iter()
            .map(|&(id, mask)| CanFilter::new(id, mask))
            .collect();
        self.sock
            .set_filters(&filters)
            .map_err(|source| self.io("setting receive filters", source))
    }

    /// Sends one frame, waiting up to `timeout` while the interface's transmit queue is full.
    pub fn send(&self, frame: &CanFrame, timeout: Duration) -> Result<(), TransportError> {
        let deadline = Instant::now() + timeout;
        loop {
            match self.sock.write_frame(frame) {
                Ok(()) => return Ok(()),
                Err(e) if is_queue_full(&e) && Instant::now() < deadline => {
                    std::thread::sleep(Duration::from_micros(200));
                }
                Err(e) if e.raw_os_error() == Some(libc_enetdown()) => {
                    return Err(TransportError::InterfaceDown {
                        iface: self.iface.clone(),
                    });
                }
                Err(source) => return Err(self.io("sending a frame", source)),
            }
        }
    }

    /// Receives the next frame, waiting until `deadline`; `None` when the deadline passes.
    pub fn recv_until(&mut self, deadline: Instant) -> Result<Option<Received>, TransportError> {
        loop {
            if let Some(rx) = self.try_recv()? {
                return Ok(Some(rx));
            }
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                return Ok(None);
            }
            // Round up so a sub-millisecond remainder still waits instead of spinning.
            let ms = u16::try_from(left.as_micros().div_ceil(1000)).unwrap_or(u16::MAX);
            let mut fds = [PollFd::new(self.sock.as_fd(), PollFlags::POLLIN)];
            match poll(&mut fds, PollTimeout::from(ms)) {
                Ok(_) | Err(Errno::EINTR) => {}
                Err(e) => return Err(self.io("waiting for a frame", e.into())),
            }
        }
    }

    /// Receives a frame if one is queued, without waiting.
    pub fn try_recv(&mut self) -> Result<Option<Received>, TransportError> {
        let mut buf = [0u8; CAN_FRAME_BYTES];
        let mut cmsg = nix::cmsg_space!(nix::sys::time::TimeSpec, u32);
        let fd = self.sock.as_raw_fd();
        let mut iov = [IoSliceMut::new(&mut buf)];
        let msg = match recvmsg::<()>(fd, &mut iov, Some(&mut cmsg), MsgFlags::MSG_DONTWAIT) {
            Ok(msg) => msg,
            Err(Errno::EAGAIN | Errno::EINTR) => return Ok(None),
            Err(Errno::ENETDOWN) => {
                return Err(TransportError::InterfaceDown {
                    iface: self.iface.clone(),
                });
            }
            Err(e) => return Err(self.io("receiving a frame", e.into())),
        };
        let bytes = msg.bytes;
        let mut time = None;
        if let Ok(cmsgs) = msg.cmsgs() {
            for c in cmsgs {
                match c {
                    ControlMessageOwned::ScmTimestampns(ts) => {
                        time = Some(SystemTime::UNIX_EPOCH + Duration::from(ts));
                    }
                    ControlMessageOwned::RxqOvfl(n) => self.dropped = n,
                    _ => {}
                }
            }
        }
        if bytes != CAN_FRAME_BYTES {
            // A CAN FD frame cannot arrive on a socket without CAN_RAW_FD_FRAMES; skip anything odd.
            return Ok(None);
        }
        Ok(Some(Received {
            frame: parse_can_frame(&buf),
            time: time.unwrap_or_else(SystemTime::now),
        }))
    }

    fn io(&self, action: &'static str, source: io::Error) -> TransportError {
        TransportError::Io {
            iface: self.iface.clone(),
            action,
            source,
        }
    }
}

/// Builds a frame from the bytes of a kernel `struct can_frame` (id word in host byte order).
fn parse_can_frame(buf: &[u8; CAN_FRAME_BYTES]) -> CanFrame {
    let mut raw = can_frame_default();
    raw.can_id = u32::from_ne_bytes([buf[0], buf[1], buf[2], buf[3]]);
    raw.can_dlc = buf[4].min(8);
    raw.data.copy_from_slice(&buf[8..16]);
    CanFrame::from(raw)
}

/// Maps the error of opening a socket to what a person can act on.
fn open_error(iface: &str, e: io::Error) -> TransportError {
    match e.raw_os_error() {
        Some(code) if code == Errno::ENODEV as i32 => TransportError::NoSuchInterface {
            iface: iface.to_owned(),
        },
        Some(code) if code == Errno::EAFNOSUPPORT as i32 => TransportError::NoSocketCan {
            iface: iface.to_owned(),
        },
        Some(code) if code == Errno::ENETDOWN as i32 => TransportError::InterfaceDown {
            iface: iface.to_owned(),
        },
        _ => TransportError::Io {
            iface: iface.to_owned(),
            action: "opening",
            source: e,
        },
    }
}

fn is_queue_full(e: &io::Error) -> bool {
    matches!(e.raw_os_error(), Some(c) if c == Errno::ENOBUFS as i32 || c == Errno::EAGAIN as i32)
}

fn libc_enetdown() -> i32 {
    Errno::ENETDOWN as i32
}

/// Whether a received frame is a classic data frame (not remote, not an error frame).
pub fn is_data(frame: &CanFrame) -> bool {
    matches!(frame, CanFrame::Data(_)) && !frame.is_remote_frame()
}

#[cfg(test)]
mod tests {
    use super::*;
    use socketcan::{Id, StandardId};

    #[test]
    fn parses_kernel_frame_layout() {
        let mut buf = [0u8; CAN_FRAME_BYTES];
        buf[0..4].copy_from_slice(&0x123u32.to_ne_bytes());
        buf[4] = 4;
        buf[8..12].copy_from_slice(&[0xDE, 0xAD, 0xBE, 0xEF]);
        let f = parse_can_frame(&buf);
        assert_eq!(f.id(), Id::Standard(StandardId::new(0x123).unwrap()));
        assert_eq!(f.data(), &[0xDE, 0xAD, 0xBE, 0xEF]);
        assert!(is_data(&f));
    }

    #[test]
    fn extended_and_oversized_dlc() {
        let mut buf = [0u8; CAN_FRAME_BYTES];
        buf[0..4].copy_from_slice(&(0x1234_5678u32 | 0x8000_0000).to_ne_bytes());
        buf[4] = 15; // a hostile length is clamped to 8
        let f = parse_can_frame(&buf);
        assert!(f.is_extended());
        assert_eq!(f.data().len(), 8);
    }

    #[test]
    fn missing_interface_names_the_fix() {
        let err = CanBus::open("nosuchcan7").unwrap_err();
        let text = err.to_string();
        // Either the interface is missing, or this kernel has no CAN at all: both say what to do.
        assert!(
            text.contains("ip link add dev nosuchcan7 type vcan") || text.contains("modprobe"),
            "{text}"
        );
    }
}
