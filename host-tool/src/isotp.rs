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
    /// The peer broke the protocol.
    #[error("ISO-TP protocol error: {0}")]
    Protocol(String),
    /// A request longer than a single frame (requests of this protocol never are).
    #[error("request of {0} bytes does not fit an ISO-TP single frame")]
    TooLong(usize),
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

/// Receives one ISO-TP message on `rx_id`, answering a first frame with flow control on `tx_id`
/// (clear to send, no block limit, no separation time). Frames with other ids are passed to
/// `other` (so a caller can watch heartbeats meanwhile). Waits until `deadline` for the start and
/// allows `frame_timeout` between consecutive frames (ISO-TP's N_Cr).
pub fn receive<B: Bus + ?Sized>(
    bus: &mut B,
    rx_id: ExtendedId,
    tx_id: ExtendedId,
    deadline: Instant,
    frame_timeout: Duration,
    other: &mut dyn FnMut(&CanFrame),
) -> Result<Vec<u8>, IsoTpError> {
    let mut message: Vec<u8> = Vec::new();
    let mut expected_len = 0usize;
    let mut next_sn = 0u8;
    let mut multi = false;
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
                send(bus, tx_id, &[0x30, 0x00, 0x00], frame_timeout)?;
                until = Instant::now() + frame_timeout;
            }
            2 if multi => {
                let sn = pci & 0x0F;
                if sn != next_sn {
                    return Err(IsoTpError::Protocol(format!(
                        "consecutive frame {sn}, expected {next_sn}"
                    )));
                }
                next_sn = (next_sn + 1) & 0x0F;
                let take = (expected_len - message.len()).min(data.len() - 1);
                message.extend_from_slice(&data[1..=take]);
                if message.len() == expected_len {
                    return Ok(message);
                }
                until = Instant::now() + frame_timeout;
            }
            // Stray consecutive frames and flow control frames are not for us.
            _ => other(&frame),
        }
    }
}
