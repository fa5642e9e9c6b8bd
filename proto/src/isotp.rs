//! A small ISO 15765-2 (ISO-TP) segmenter and reassembler for classic CAN: single, first,
//! consecutive and flow-control frames, fixed buffers, no allocation.
//!
//! Frames are not padded (DLC = PCI + data), as the Linux kernel's `can-isotp` sends them by
//! default; padded frames are accepted. Lengths up to 4095 bytes (12-bit FF length).

/// Largest payload of a single frame on classic CAN.
pub const SF_MAX: usize = 7;
/// Default flow-control timeout (N_Bs), microseconds.
pub const N_BS_US: u64 = 1_000_000;
/// Default consecutive-frame timeout (N_Cr), microseconds.
pub const N_CR_US: u64 = 1_000_000;
/// Flow-control WAIT frames accepted in a row before the sender gives up (N_WFTmax).
pub const MAX_WAIT_FRAMES: u8 = 10;

/// Errors of the ISO-TP layer.
#[non_exhaustive]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum IsoTpError {
    /// Empty frame, unknown PCI type, or a length field that does not fit the frame.
    BadPci,
    /// Message longer than the buffer (or than ISO-TP allows).
    TooLong,
    /// Consecutive frame out of sequence.
    WrongSequence,
    /// Frame not expected in the current state (CF without FF, FC while idle).
    Unexpected,
    /// The peer answered flow control with overflow.
    PeerOverflow,
    /// No flow control or consecutive frame in time.
    Timeout,
}

impl core::fmt::Display for IsoTpError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(match self {
            IsoTpError::BadPci => "bad ISO-TP protocol control information",
            IsoTpError::TooLong => "ISO-TP message too long",
            IsoTpError::WrongSequence => "ISO-TP consecutive frame out of sequence",
            IsoTpError::Unexpected => "unexpected ISO-TP frame",
            IsoTpError::PeerOverflow => "ISO-TP peer reported overflow",
            IsoTpError::Timeout => "ISO-TP timeout",
        })
    }
}

impl core::error::Error for IsoTpError {}

/// Flow status of a flow-control frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FlowStatus {
    /// Continue to send.
    ContinueToSend = 0,
    /// Wait for another flow control.
    Wait = 1,
    /// Receiver buffer overflow: abort.
    Overflow = 2,
}

/// A flow-control frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FlowControl {
    /// Flow status.
    pub status: FlowStatus,
    /// Consecutive frames before the next flow control (0 = all).
    pub block_size: u8,
    /// Minimum separation time code (0x00..=0x7F ms, 0xF1..=0xF9 100..900 µs).
    pub st_min: u8,
}

impl FlowControl {
    /// Continue to send, all frames, no separation time.
    pub const CTS_ALL: FlowControl = FlowControl {
        status: FlowStatus::ContinueToSend,
        block_size: 0,
        st_min: 0,
    };
    /// Overflow.
    pub const OVERFLOW: FlowControl = FlowControl {
        status: FlowStatus::Overflow,
        block_size: 0,
        st_min: 0,
    };

    /// Encodes into `out`, returns the length (3).
    pub fn encode(&self, out: &mut [u8; 8]) -> usize {
        out[0] = 0x30 | self.status as u8;
        out[1] = self.block_size;
        out[2] = self.st_min;
        3
    }

    /// Minimum separation time in microseconds (reserved codes mean 127 ms, per ISO 15765-2).
    pub const fn st_min_us(&self) -> u64 {
        match self.st_min {
            0x00..=0x7F => self.st_min as u64 * 1000,
            0xF1..=0xF9 => (self.st_min - 0xF0) as u64 * 100,
            _ => 127_000,
        }
    }
}

/// One parsed ISO-TP frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Pci<'a> {
    /// Single frame with its payload.
    Single(&'a [u8]),
    /// First frame: total length and the first bytes.
    First {
        /// Total message length.
        len: u16,
        /// The first 6 bytes.
        data: &'a [u8],
    },
    /// Consecutive frame.
    Consecutive {
        /// Sequence number (0..=15).
        sn: u8,
        /// Up to 7 bytes.
        data: &'a [u8],
    },
    /// Flow control.
    Flow(FlowControl),
}

/// Parses the data field of a frame. Never panics.
pub fn parse(frame: &[u8]) -> Result<Pci<'_>, IsoTpError> {
    let (&b0, rest) = frame.split_first().ok_or(IsoTpError::BadPci)?;
    match b0 >> 4 {
        0 => {
            let len = (b0 & 0x0F) as usize;
            if len == 0 || len > SF_MAX || len > rest.len() {
                return Err(IsoTpError::BadPci);
            }
            Ok(Pci::Single(&rest[..len]))
        }
        1 => {
            if frame.len() < 8 {
                return Err(IsoTpError::BadPci);
            }
            let len = (((b0 & 0x0F) as u16) << 8) | frame[1] as u16;
            if (len as usize) <= SF_MAX {
                return Err(IsoTpError::BadPci);
            }
            Ok(Pci::First {
                len,
                data: &frame[2..8],
            })
        }
        2 => Ok(Pci::Consecutive {
            sn: b0 & 0x0F,
            data: rest,
        }),
        3 => {
            if frame.len() < 3 {
                return Err(IsoTpError::BadPci);
            }
            let status = match b0 & 0x0F {
                0 => FlowStatus::ContinueToSend,
                1 => FlowStatus::Wait,
                2 => FlowStatus::Overflow,
                _ => return Err(IsoTpError::BadPci),
            };
            Ok(Pci::Flow(FlowControl {
                status,
                block_size: frame[1],
                st_min: frame[2],
            }))
        }
        _ => Err(IsoTpError::BadPci),
    }
}

/// Encodes a single frame; `Err(TooLong)` if `payload` exceeds 7 bytes or is empty.
pub fn single_frame(payload: &[u8], out: &mut [u8; 8]) -> Result<usize, IsoTpError> {
    if payload.is_empty() || payload.len() > SF_MAX {
        return Err(IsoTpError::TooLong);
    }
    out[0] = payload.len() as u8;
    out[1..=payload.len()].copy_from_slice(payload);
    Ok(payload.len() + 1)
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum TxState {
    Idle,
    /// Single frame or first frame to send next.
    Start,
    /// Waiting for flow control until the deadline.
    WaitFc {
        deadline: u64,
        waits: u8,
    },
    /// Sending consecutive frames; `left` in this block (None = unlimited).
    Sending {
        left: Option<u8>,
        st_min_us: u64,
        next_at: u64,
    },
}

/// Sends one message at a time as ISO-TP frames, paced by the peer's flow control.
#[derive(Debug)]
pub struct Sender<const N: usize> {
    buf: [u8; N],
    len: usize,
    pos: usize,
    sn: u8,
    state: TxState,
}

impl<const N: usize> Default for Sender<N> {
    fn default() -> Self {
        Self::new()
    }
}

impl<const N: usize> Sender<N> {
    /// An idle sender.
    pub const fn new() -> Self {
        Sender {
            buf: [0; N],
            len: 0,
            pos: 0,
            sn: 0,
            state: TxState::Idle,
        }
    }

    /// Whether no message is in progress.
    pub fn is_idle(&self) -> bool {
        self.state == TxState::Idle
    }

    /// Starts sending `payload` (replacing any message in progress).
    pub fn start(&mut self, payload: &[u8]) -> Result<(), IsoTpError> {
        if payload.is_empty() || payload.len() > N || payload.len() > 4095 {
            return Err(IsoTpError::TooLong);
        }
        self.buf[..payload.len()].copy_from_slice(payload);
        self.len = payload.len();
        self.pos = 0;
        self.sn = 1;
        self.state = TxState::Start;
        Ok(())
    }

    /// Abandons the message in progress.
    pub fn abort(&mut self) {
        self.state = TxState::Idle;
    }

    /// The next frame to transmit at `now_us`, if one is due; `Err(Timeout)` when the peer's
    /// flow control did not come in time (the sender is then idle).
    pub fn poll(&mut self, now_us: u64, out: &mut [u8; 8]) -> Result<Option<usize>, IsoTpError> {
        match self.state {
            TxState::Idle => Ok(None),
            TxState::Start if self.len <= SF_MAX => {
                self.state = TxState::Idle;
                single_frame(&self.buf[..self.len], out).map(Some)
            }
            TxState::Start => {
                out[0] = 0x10 | (self.len >> 8) as u8;
                out[1] = self.len as u8;
                out[2..8].copy_from_slice(&self.buf[..6]);
                self.pos = 6;
                self.state = TxState::WaitFc {
                    deadline: now_us + N_BS_US,
                    waits: 0,
                };
                Ok(Some(8))
            }
            TxState::WaitFc { deadline, .. } => {
                if now_us > deadline {
                    self.state = TxState::Idle;
                    Err(IsoTpError::Timeout)
                } else {
                    Ok(None)
                }
            }
            TxState::Sending {
                left,
                st_min_us,
                next_at,
            } => {
                if now_us < next_at {
                    return Ok(None);
                }
                let n = (self.len - self.pos).min(7);
                out[0] = 0x20 | self.sn;
                out[1..=n].copy_from_slice(&self.buf[self.pos..self.pos + n]);
                self.pos += n;
                self.sn = (self.sn + 1) & 0x0F;
                self.state = if self.pos >= self.len {
                    TxState::Idle
                } else {
                    match left {
                        Some(1) => TxState::WaitFc {
                            deadline: now_us + N_BS_US,
                            waits: 0,
                        },
                        Some(k) => TxState::Sending {
                            left: Some(k - 1),
                            st_min_us,
                            next_at: now_us + st_min_us,
                        },
                        None => TxState::Sending {
                            left: None,
                            st_min_us,
                            next_at: now_us + st_min_us,
                        },
                    }
                };
                Ok(Some(n + 1))
            }
        }
    }

    /// Handles a flow-control frame from the peer.
    pub fn on_flow_control(&mut self, fc: FlowControl, now_us: u64) -> Result<(), IsoTpError> {
        let TxState::WaitFc { waits, .. } = self.state else {
            return Err(IsoTpError::Unexpected);
        };
        match fc.status {
            FlowStatus::ContinueToSend => {
                let left = if fc.block_size == 0 {
                    None
                } else {
                    Some(fc.block_size)
                };
                self.state = TxState::Sending {
                    left,
                    st_min_us: fc.st_min_us(),
                    next_at: now_us,
                };
                Ok(())
            }
            FlowStatus::Wait if waits < MAX_WAIT_FRAMES => {
                self.state = TxState::WaitFc {
                    deadline: now_us + N_BS_US,
                    waits: waits + 1,
                };
                Ok(())
            }
            FlowStatus::Wait => {
                self.state = TxState::Idle;
                Err(IsoTpError::Timeout)
            }
            FlowStatus::Overflow => {
                self.state = TxState::Idle;
                Err(IsoTpError::PeerOverflow)
            }
        }
    }
}

/// What the receiver made of a frame.
#[derive(Debug, PartialEq, Eq)]
pub enum RxEvent<'a> {
    /// A whole message.
    Complete(&'a [u8]),
    /// A first frame was accepted: send this flow control to the peer.
    SendFlowControl(FlowControl),
    /// Part of a message; nothing to do.
    InProgress,
}

/// Reassembles one message at a time.
#[derive(Debug)]
pub struct Receiver<const N: usize> {
    buf: [u8; N],
    len: usize,
    pos: usize,
    sn: u8,
    deadline: Option<u64>,
}

impl<const N: usize> Default for Receiver<N> {
    fn default() -> Self {
        Self::new()
    }
}

impl<const N: usize> Receiver<N> {
    /// An idle receiver.
    pub const fn new() -> Self {
        Receiver {
            buf: [0; N],
            len: 0,
            pos: 0,
            sn: 0,
            deadline: None,
        }
    }

    /// Feeds the data field of one frame received at `now_us`. A flow-control frame is
    /// `Err(Unexpected)` here: give it to the [`Sender`]. On `Err(TooLong)` for a first frame,
    /// answer with [`FlowControl::OVERFLOW`].
    pub fn on_frame(&mut self, frame: &[u8], now_us: u64) -> Result<RxEvent<'_>, IsoTpError> {
        if self.deadline.is_some_and(|d| now_us > d) {
            self.deadline = None; // stale reception: N_Cr expired
        }
        match parse(frame)? {
            Pci::Single(data) => {
                self.deadline = None;
                self.buf
                    .get_mut(..data.len())
                    .ok_or(IsoTpError::TooLong)?
                    .copy_from_slice(data);
                Ok(RxEvent::Complete(&self.buf[..data.len()]))
            }
            Pci::First { len, data } => {
                self.deadline = None;
                let len = len as usize;
                if len > N {
                    return Err(IsoTpError::TooLong);
                }
                self.buf[..6].copy_from_slice(data);
                self.len = len;
                self.pos = 6;
                self.sn = 1;
                self.deadline = Some(now_us + N_CR_US);
                Ok(RxEvent::SendFlowControl(FlowControl::CTS_ALL))
            }
            Pci::Consecutive { sn, data } => {
                if self.deadline.is_none() {
                    return Err(IsoTpError::Unexpected);
                }
                if sn != self.sn {
                    self.deadline = None;
                    return Err(IsoTpError::WrongSequence);
                }
                let n = (self.len - self.pos).min(7);
                if data.len() < n {
                    self.deadline = None;
                    return Err(IsoTpError::BadPci);
                }
                self.buf[self.pos..self.pos + n].copy_from_slice(&data[..n]);
                self.pos += n;
                self.sn = (self.sn + 1) & 0x0F;
                if self.pos == self.len {
                    self.deadline = None;
                    Ok(RxEvent::Complete(&self.buf[..self.len]))
                } else {
                    self.deadline = Some(now_us + N_CR_US);
                    Ok(RxEvent::InProgress)
                }
            }
            Pci::Flow(_) => Err(IsoTpError::Unexpected),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn roundtrip(msg: &[u8], fc: FlowControl) -> Vec<Vec<u8>> {
        let mut tx = Sender::<512>::new();
        let mut rx = Receiver::<512>::new();
        tx.start(msg).unwrap();
        let mut frames = Vec::new();
        let mut t = 0u64;
        let mut out = [0u8; 8];
        let mut got = None;
        for _ in 0..1000 {
            t += 100;
            match tx.poll(t, &mut out).unwrap() {
                Some(n) => {
                    frames.push(out[..n].to_vec());
                    match rx.on_frame(&out[..n], t).unwrap() {
                        RxEvent::Complete(m) => got = Some(m.to_vec()),
                        RxEvent::SendFlowControl(_) => tx.on_flow_control(fc, t).unwrap(),
                        RxEvent::InProgress => {}
                    }
                }
                None if tx.is_idle() => break,
                None if matches!(tx.state, TxState::WaitFc { .. }) => {
                    tx.on_flow_control(fc, t).unwrap()
                }
                None => {}
            }
        }
        assert_eq!(got.as_deref(), Some(msg));
        frames
    }

    #[test]
    fn single_frame_bytes() {
        let f = roundtrip(&[1, 2, 3], FlowControl::CTS_ALL);
        assert_eq!(f, vec![vec![0x03, 1, 2, 3]]);
    }

    #[test]
    fn multi_frame_bytes() {
        let msg: Vec<u8> = (0..20).collect();
        let f = roundtrip(&msg, FlowControl::CTS_ALL);
        assert_eq!(
            f,
            vec![
                vec![0x10, 20, 0, 1, 2, 3, 4, 5],
                vec![0x21, 6, 7, 8, 9, 10, 11, 12],
                vec![0x22, 13, 14, 15, 16, 17, 18, 19],
            ]
        );
    }

    #[test]
    fn block_size_and_long_sequence_wrap() {
        let msg: Vec<u8> = (0..300).map(|i| i as u8).collect();
        let fc = FlowControl {
            status: FlowStatus::ContinueToSend,
            block_size: 4,
            st_min: 0xF1,
        };
        let f = roundtrip(&msg, fc);
        assert_eq!(f.len(), 1 + 294usize.div_ceil(7));
        assert_eq!(f[16][0], 0x20, "sequence number wraps 15 -> 0");
    }

    #[test]
    fn flow_control_timeout_and_overflow() {
        let mut tx = Sender::<64>::new();
        let mut out = [0u8; 8];
        tx.start(&[0; 20]).unwrap();
        assert_eq!(tx.poll(0, &mut out), Ok(Some(8)));
        assert_eq!(tx.poll(N_BS_US, &mut out), Ok(None));
        assert_eq!(tx.poll(N_BS_US + 1, &mut out), Err(IsoTpError::Timeout));
        assert!(tx.is_idle());
        tx.start(&[0; 20]).unwrap();
        tx.poll(0, &mut out).unwrap();
        assert_eq!(
            tx.on_flow_control(FlowControl::OVERFLOW, 1),
            Err(IsoTpError::PeerOverflow)
        );
        assert!(tx.is_idle());
    }

    #[test]
    fn receiver_rejects_bad_input() {
        let mut rx = Receiver::<16>::new();
        assert_eq!(rx.on_frame(&[], 0), Err(IsoTpError::BadPci));
        assert_eq!(rx.on_frame(&[0x00], 0), Err(IsoTpError::BadPci));
        assert_eq!(rx.on_frame(&[0x05, 1, 2], 0), Err(IsoTpError::BadPci));
        assert_eq!(rx.on_frame(&[0x21, 1, 2], 0), Err(IsoTpError::Unexpected));
        assert_eq!(
            rx.on_frame(&[0x10, 100, 0, 0, 0, 0, 0, 0], 0),
            Err(IsoTpError::TooLong)
        );
        assert_eq!(
            rx.on_frame(&[0x10, 10, 0, 0, 0, 0, 0, 0], 0),
            Ok(RxEvent::SendFlowControl(FlowControl::CTS_ALL))
        );
        assert_eq!(
            rx.on_frame(&[0x22, 1, 2, 3, 4], 1),
            Err(IsoTpError::WrongSequence)
        );
        // Padding after the SF length is ignored.
        assert_eq!(
            rx.on_frame(&[0x02, 7, 8, 0xCC, 0xCC, 0xCC, 0xCC, 0xCC], 2),
            Ok(RxEvent::Complete(&[7, 8]))
        );
    }
}
