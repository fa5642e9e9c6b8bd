//! The host's side of ISO 15765-2 (ISO-TP) on a raw CAN socket: single-frame requests and
//! single- or multi-frame responses with flow control.
//!
//! Written here rather than shared with the node's implementation in `proto`, so the two ends
//! are independent implementations of the standard (the kernel's can-isotp is a third, used by
//! the vcan tests). It needs no `can-isotp` kernel module.

use std::time::{Duration, Instant};

use socketcan::{CanDataFrame, CanFrame, EmbeddedFrame, ExtendedId, Id};

use crate::transport::{Bus, TransportError};

/// Largest payload of a classic-CAN single frame.
pub const SINGLE_FRAME_MAX: usize = 7;
/// Largest message with a 12-bit first-frame length.
pub const MESSAGE_MAX: usize = 4095;

/// What went wrong receiving an ISO-TP message.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum IsoTpError {
    /// The bus failed.
    #[error(transparent)]
    Transport(#[from] TransportError),
    /// Nothing (or not the whole message) arrived in time.
    #[error("timed out {0}")]
    Timeout(&'static str),
    /// A consecutive frame out of sequence: one was lost on the way (a request worth retrying).
    #[error("consecutive frame {got} arrived where {expected} was due: a frame was lost")]
    Sequence {
        /// Sequence number received.
        got: u8,
        /// Sequence number due.
        expected: u8,
    },
    /// The peer broke the protocol.
    #[error("ISO-TP protocol error: {0}")]
    Protocol(String),
    /// A request longer than a single frame (requests of this protocol never are).
    #[error("request of {0} bytes does not fit an ISO-TP single frame")]
    TooLong(usize),
}

impl IsoTpError {
    /// Whether the message was lost on the way (nothing, or not all of it, arrived), so that
    /// asking again may succeed.
    pub fn is_loss(&self) -> bool {
        matches!(self, IsoTpError::Timeout(_) | IsoTpError::Sequence { .. })
    }
}

/// The flow control the host sends after a first frame (ISO 15765-2 `FC.CTS`): how many
/// consecutive frames the sender may send before waiting for the next flow control, and the
/// gap it must leave between them. Gateways with small buffers need a block size or a gap.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct FlowControl {
    /// Consecutive frames per block, 1..=255; 0 = the whole message in one block.
    pub block_size: u8,
    /// Separation time, the STmin byte as sent: 0x00..=0x7F ms, 0xF1..=0xF9 100..=900 µs.
    pub st_min: u8,
}

impl FlowControl {
    /// The flow-control frame: clear to send, block size, STmin.
    pub fn frame(self) -> [u8; 3] {
        [0x30, self.block_size, self.st_min]
    }

    /// The separation time as a duration.
    pub fn separation(self) -> Duration {
        match self.st_min {
            ms @ 0x00..=0x7F => Duration::from_millis(u64::from(ms)),
            us @ 0xF1..=0xF9 => Duration::from_micros(100 * u64::from(us - 0xF0)),
            // Reserved values mean the longest time, 127 ms (ISO 15765-2).
            _ => Duration::from_millis(127),
        }
    }

    /// Parses an STmin as typed: `5` or `5ms` (0..=127 ms), `300us` (100..=900 µs in steps of
    /// 100 µs).
    pub fn parse_st_min(text: &str) -> Result<u8, String> {
        let t = text.trim();
        let err = || {
            format!(
                "`{text}` is not an ISO-TP STmin: give 0..=127 ms (`5` or `5ms`) or 100..=900 µs in steps of 100 (`300us`)"
            )
        };
        if let Some(us) = t.strip_suffix("us").or_else(|| t.strip_suffix("µs")) {
            let us: u16 = us.trim().parse().map_err(|_| err())?;
            if !us.is_multiple_of(100) || !(100..=900).contains(&us) {
                return Err(err());
            }
            return Ok(0xF0 + (us / 100) as u8);
        }
        let ms: u8 = t
            .strip_suffix("ms")
            .unwrap_or(t)
            .trim()
            .parse()
            .map_err(|_| err())?;
        if ms > 0x7F {
            return Err(err());
        }
        Ok(ms)
    }
}

/// Sends `payload` as one ISO-TP single frame (PCI `0x0L`, no padding, like can-isotp's default).
pub fn send_single<B: Bus + ?Sized>(
    bus: &mut B,
    id: ExtendedId,
    payload: &[u8],
    timeout: Duration,
) -> Result<(), IsoTpError> {
    if payload.is_empty() || payload.len() > SINGLE_FRAME_MAX {
        return Err(IsoTpError::TooLong(payload.len()));
    }
    let mut data = [0u8; 8];
    data[0] = payload.len() as u8;
    data[1..=payload.len()].copy_from_slice(payload);
    send(bus, id, &data[..=payload.len()], timeout)
}

/// The payload of an ISO-TP single frame (PCI `0x0L`, padding after it ignored); `None` for
/// any other frame.
pub fn single_frame_payload(data: &[u8]) -> Option<&[u8]> {
    let (&pci, rest) = data.split_first()?;
    let len = usize::from(pci & 0x0F);
    (pci >> 4 == 0 && len > 0 && len <= rest.len()).then(|| &rest[..len])
}

fn send<B: Bus + ?Sized>(
    bus: &mut B,
    id: ExtendedId,
    data: &[u8],
    timeout: Duration,
) -> Result<(), IsoTpError> {
    let frame = CanDataFrame::new(id, data)
        .ok_or_else(|| IsoTpError::Protocol("frame construction".into()))?;
    Ok(bus.send(&CanFrame::Data(frame), timeout)?)
}

/// Receives one ISO-TP message on `rx_id`, answering a first frame with `flow` on `tx_id`, and
/// again after every `flow.block_size` consecutive frames while more are due. Frames with other
/// ids are passed to `other` (so a caller can watch heartbeats meanwhile). Waits until
/// `deadline` for the start and allows `frame_timeout` between consecutive frames (ISO-TP's
/// N_Cr).
pub fn receive<B: Bus + ?Sized>(
    bus: &mut B,
    rx_id: ExtendedId,
    tx_id: ExtendedId,
    deadline: Instant,
    frame_timeout: Duration,
    flow: FlowControl,
    other: &mut dyn FnMut(&CanFrame),
) -> Result<Vec<u8>, IsoTpError> {
    let mut message: Vec<u8> = Vec::new();
    let mut expected_len = 0usize;
    let mut next_sn = 0u8;
    let mut multi = false;
    // Consecutive frames received in the current block.
    let mut in_block = 0u8;
    let mut until = deadline;
    loop {
        let Some(rx) = bus.recv_until(until)? else {
            return Err(IsoTpError::Timeout(if multi {
                "between consecutive frames"
            } else {
                "waiting for the response"
            }));
        };
        let frame = rx.frame;
        if frame.id() != Id::Extended(rx_id)
            || frame.is_remote_frame()
            || matches!(frame, CanFrame::Error(_))
        {
            other(&frame);
            continue;
        }
        let data = frame.data();
        let Some(&pci) = data.first() else { continue };
        match pci >> 4 {
            0 => {
                let len = usize::from(pci & 0x0F);
                if len == 0 || len > data.len() - 1 {
                    return Err(IsoTpError::Protocol(format!(
                        "single frame length {len} with {} data bytes",
                        data.len()
                    )));
                }
                // A new single frame also aborts a multi-frame reception, as ISO 15765-2 says.
                return Ok(data[1..=len].to_vec());
            }
            1 => {
                if data.len() < 8 {
                    return Err(IsoTpError::Protocol(
                        "first frame shorter than 8 bytes".into(),
                    ));
                }
                expected_len = (usize::from(pci & 0x0F) << 8) | usize::from(data[1]);
                if expected_len <= SINGLE_FRAME_MAX {
                    return Err(IsoTpError::Protocol(format!(
                        "first frame announcing only {expected_len} bytes"
                    )));
                }
                message.clear();
                message.extend_from_slice(&data[2..8]);
                next_sn = 1;
                multi = true;
                in_block = 0;
                send(bus, tx_id, &flow.frame(), frame_timeout)?;
                until = Instant::now() + frame_timeout;
            }
            2 if multi => {
                let sn = pci & 0x0F;
                if sn != next_sn {
                    return Err(IsoTpError::Sequence {
                        got: sn,
                        expected: next_sn,
                    });
                }
                next_sn = (next_sn + 1) & 0x0F;
                let take = (expected_len - message.len()).min(data.len() - 1);
                message.extend_from_slice(&data[1..=take]);
                if message.len() == expected_len {
                    return Ok(message);
                }
                in_block = in_block.wrapping_add(1);
                if flow.block_size != 0 && in_block == flow.block_size {
                    // The block is complete: the sender waits for leave to send the next one.
                    in_block = 0;
                    send(bus, tx_id, &flow.frame(), frame_timeout)?;
                }
                until = Instant::now() + frame_timeout;
            }
            // Stray consecutive frames and flow control frames are not for us.
            _ => other(&frame),
        }
    }
}

/// Sends `payload` on `tx_id`: a single frame when it fits, else a first frame, the peer's
/// flow control on `rx_id` (clear to send, wait up to [`MAX_FC_WAITS`] times, or overflow),
/// and consecutive frames in the blocks and with the gaps it asks for. Frames on other ids
/// while waiting for flow control go to `other`.
pub fn send_message<B: Bus + ?Sized>(
    bus: &mut B,
    tx_id: ExtendedId,
    rx_id: ExtendedId,
    payload: &[u8],
    timeout: Duration,
    other: &mut dyn FnMut(&CanFrame),
) -> Result<(), IsoTpError> {
    if payload.len() <= SINGLE_FRAME_MAX {
        return send_single(bus, tx_id, payload, timeout);
    }
    if payload.len() > MESSAGE_MAX {
        return Err(IsoTpError::TooLong(payload.len()));
    }
    let mut first = [0u8; 8];
    first[0] = 0x10 | (payload.len() >> 8) as u8;
    first[1] = payload.len() as u8;
    first[2..].copy_from_slice(&payload[..6]);
    send(bus, tx_id, &first, timeout)?;
    let mut rest = payload[6..].chunks(7).peekable();
    let mut sn = 1u8;
    while rest.peek().is_some() {
        let (block_size, gap) = wait_flow_control(bus, rx_id, timeout, other)?;
        let mut sent_in_block = 0u8;
        while let Some(chunk) = rest.next() {
            let mut cf = [0u8; 8];
            cf[0] = 0x20 | sn;
            cf[1..=chunk.len()].copy_from_slice(chunk);
            send(bus, tx_id, &cf[..=chunk.len()], timeout)?;
            sn = (sn + 1) & 0x0F;
            sent_in_block = sent_in_block.wrapping_add(1);
            if block_size != 0 && sent_in_block == block_size {
                break; // the next block after the next flow control
            }
            if rest.peek().is_some() && !gap.is_zero() {
                std::thread::sleep(gap);
            }
        }
    }
    Ok(())
}

/// Flow-control "wait" frames accepted in a row before giving up (ISO 15765-2 N_WFTmax).
pub const MAX_FC_WAITS: u8 = 10;

/// Waits for the peer's flow control: `(block size, separation)` when clear to send.
fn wait_flow_control<B: Bus + ?Sized>(
    bus: &mut B,
    rx_id: ExtendedId,
    timeout: Duration,
    other: &mut dyn FnMut(&CanFrame),
) -> Result<(u8, Duration), IsoTpError> {
    let mut waits = 0u8;
    let mut deadline = Instant::now() + timeout;
    loop {
        let Some(rx) = bus.recv_until(deadline)? else {
            return Err(IsoTpError::Timeout("waiting for the node's flow control"));
        };
        let frame = rx.frame;
        let data = frame.data();
        if frame.id() != Id::Extended(rx_id) || data.first().is_none_or(|p| p >> 4 != 3) {
            other(&frame);
            continue;
        }
        if data.len() < 3 {
            return Err(IsoTpError::Protocol(
                "flow control shorter than 3 bytes".into(),
            ));
        }
        match data[0] & 0x0F {
            0 => {
                let fc = FlowControl {
                    block_size: data[1],
                    st_min: data[2],
                };
                return Ok((fc.block_size, fc.separation()));
            }
            1 if waits < MAX_FC_WAITS => {
                waits += 1;
                deadline = Instant::now() + timeout;
            }
            1 => return Err(IsoTpError::Protocol("the node kept asking to wait".into())),
            2 => {
                return Err(IsoTpError::Protocol(
                    "the node refused the request as too long (flow-control overflow)".into(),
                ));
            }
            s => return Err(IsoTpError::Protocol(format!("flow-control status {s}"))),
        }
    }
}
