//! Messages to bytes and to `embedded_can` frames, and back. Nothing here panics on any input.
//!
//! The one decoder of the protocol: the node, host-tool and the simulator all decode through
//! it. Broadcasts are sent padded to 8 bytes ([`crate::frame::PADDING`]); a broadcast is
//! decoded from any frame at least as long as its layout (the bytes after it are ignored).

use embedded_can::{Frame, Id};

use crate::frame::{PADDED_LEN, pad};
use crate::ids::{self, Kind, NodeId};
use crate::isotp::{self, IsoTpError};
use crate::messages::{FaultEvent, Heartbeat, Request, Response};
use crate::telemetry::{Estimates, Measured, SamplePart, Slot, TelemetryFrame, layout};

/// Longest encoded request: every request is one ISO-TP single frame.
pub const MAX_REQUEST_LEN: usize = isotp::SF_MAX;
/// Buffer size that holds any encoded response (the longest is a `Descriptor`).
pub const MAX_RESPONSE_LEN: usize = 320;

/// Why bytes or a frame did not decode.
#[non_exhaustive]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DecodeError {
    /// The identifier is not part of this protocol's plan.
    ForeignId,
    /// The identifier belongs to another kind of message than the one asked for.
    WrongKind,
    /// Remote frame, or fewer data bytes than the layout's.
    BadLength,
    /// postcard could not decode the bytes (truncated, bad tag, bad UTF-8).
    Malformed,
    /// Bytes left over after the message.
    TrailingBytes,
    /// The ISO-TP layer refused the frame.
    IsoTp(IsoTpError),
}

impl core::fmt::Display for DecodeError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            DecodeError::ForeignId => f.write_str("identifier not in the protocol's id plan"),
            DecodeError::WrongKind => f.write_str("identifier of another message kind"),
            DecodeError::BadLength => f.write_str("frame shorter than its layout"),
            DecodeError::Malformed => f.write_str("malformed message"),
            DecodeError::TrailingBytes => f.write_str("trailing bytes after the message"),
            DecodeError::IsoTp(e) => write!(f, "{e}"),
        }
    }
}

impl core::error::Error for DecodeError {}

impl From<IsoTpError> for DecodeError {
    fn from(e: IsoTpError) -> Self {
        DecodeError::IsoTp(e)
    }
}

/// Why a message could not be encoded.
#[non_exhaustive]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EncodeError {
    /// The output buffer is too small.
    BufferTooSmall,
    /// The message needs more than one frame where one was asked for.
    TooLong,
    /// The frame type refused the identifier or length.
    Frame,
}

impl core::fmt::Display for EncodeError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(match self {
            EncodeError::BufferTooSmall => "output buffer too small",
            EncodeError::TooLong => "message does not fit one frame",
            EncodeError::Frame => "frame type refused identifier or length",
        })
    }
}

impl core::error::Error for EncodeError {}

fn to_slice<'b, T: serde::Serialize>(msg: &T, buf: &'b mut [u8]) -> Result<&'b [u8], EncodeError> {
    postcard::to_slice(msg, buf)
        .map(|s| &*s)
        .map_err(|_| EncodeError::BufferTooSmall)
}

fn from_exact<'a, T: serde::Deserialize<'a>>(bytes: &'a [u8]) -> Result<T, DecodeError> {
    let (msg, rest) = postcard::take_from_bytes(bytes).map_err(|_| DecodeError::Malformed)?;
    if rest.is_empty() {
        Ok(msg)
    } else {
        Err(DecodeError::TrailingBytes)
    }
}

/// Encodes a request (the ISO-TP payload).
pub fn encode_request<'b>(req: &Request, buf: &'b mut [u8]) -> Result<&'b [u8], EncodeError> {
    to_slice(req, buf)
}

/// Decodes a request; every byte must belong to it.
pub fn decode_request(bytes: &[u8]) -> Result<Request, DecodeError> {
    from_exact(bytes)
}

/// Encodes a response (the ISO-TP payload).
pub fn encode_response<'b>(
    resp: &Response<'_>,
    buf: &'b mut [u8],
) -> Result<&'b [u8], EncodeError> {
    to_slice(resp, buf)
}

/// Decodes a response; strings borrow from `bytes`.
pub fn decode_response(bytes: &[u8]) -> Result<Response<'_>, DecodeError> {
    from_exact(bytes)
}

fn frame<F: Frame>(id: embedded_can::ExtendedId, data: &[u8]) -> Result<F, EncodeError> {
    F::new(Id::Extended(id), data).ok_or(EncodeError::Frame)
}

/// A request to `node` as its single ISO-TP frame.
pub fn request_frame<F: Frame>(node: NodeId, req: &Request) -> Result<F, EncodeError> {
    let mut buf = [0u8; MAX_REQUEST_LEN + 1];
    let payload = encode_request(req, &mut buf).map_err(|_| EncodeError::TooLong)?;
    let mut out = [0u8; 8];
    let n = isotp::single_frame(payload, &mut out).map_err(|_| EncodeError::TooLong)?;
    frame(ids::request_id(node), &out[..n])
}

/// A request sent to `node` as a single frame, from the frame. Checks id and ISO-TP PCI.
pub fn decode_request_frame<F: Frame>(f: &F, node: NodeId) -> Result<Request, DecodeError> {
    let addr = ids::classify(f.id()).ok_or(DecodeError::ForeignId)?;
    if addr.kind != Kind::Request || addr.node != node {
        return Err(DecodeError::WrongKind);
    }
    if f.is_remote_frame() {
        return Err(DecodeError::BadLength);
    }
    match isotp::parse(f.data())? {
        isotp::Pci::Single(p) => decode_request(p),
        _ => Err(DecodeError::IsoTp(IsoTpError::Unexpected)),
    }
}

/// A broadcast frame's content.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Broadcast {
    /// Heartbeat.
    Heartbeat(Heartbeat),
    /// Fault event.
    FaultEvent(FaultEvent),
    /// The `measured` frame of a telemetry sample pair.
    Measured(Measured),
    /// An estimates frame of a telemetry sample pair (its slot says which).
    Estimates(Estimates),
}

impl Broadcast {
    /// The id kind of this broadcast.
    pub const fn kind(&self) -> Kind {
        match self {
            Broadcast::Heartbeat(_) => Kind::Heartbeat,
            Broadcast::FaultEvent(_) => Kind::FaultEvent,
            Broadcast::Measured(_) => Kind::Telemetry(TelemetryFrame::Measured),
            Broadcast::Estimates(e) => Kind::Telemetry(e.slot.frame()),
        }
    }

    /// A telemetry frame's pair counter and its width in bits (the pair number's low bits).
    pub const fn pair_counter(&self) -> Option<(u8, u32)> {
        match self {
            Broadcast::Measured(m) => Some((m.counter, TelemetryFrame::Measured.counter_bits())),
            Broadcast::Estimates(e) => Some((e.counter, e.slot.frame().counter_bits())),
            Broadcast::Heartbeat(_) | Broadcast::FaultEvent(_) => None,
        }
    }

    /// What a telemetry frame says about the samples of its pair, by slot (`None` for a
    /// sample it carries nothing available of, and for every other broadcast).
    pub fn parts(&self) -> [Option<SamplePart>; 2] {
        match self {
            Broadcast::Measured(m) => Slot::ALL.map(|s| m.part(s)),
            Broadcast::Estimates(e) => {
                let mut parts = [None; 2];
                parts[e.slot as usize] = e.part();
                parts
            }
            Broadcast::Heartbeat(_) | Broadcast::FaultEvent(_) => [None; 2],
        }
    }

    /// Encodes the layout into `out`; returns its length (the frame is sent padded).
    pub fn encode(&self, out: &mut [u8; 8]) -> Result<usize, EncodeError> {
        let n = match self {
            Broadcast::Heartbeat(m) => to_slice(m, out)?.len(),
            Broadcast::FaultEvent(m) => to_slice(m, out)?.len(),
            Broadcast::Measured(m) => {
                *out = m.encode();
                layout::LEN
            }
            Broadcast::Estimates(e) => {
                *out = e.encode();
                layout::LEN
            }
        };
        Ok(n)
    }

    /// Decodes the data field of a broadcast of `kind`: at least the layout's length, bytes
    /// past it (padding) ignored.
    pub fn decode(kind: Kind, data: &[u8]) -> Result<Broadcast, DecodeError> {
        let len = match kind {
            Kind::Heartbeat => Heartbeat::LEN,
            Kind::FaultEvent => FaultEvent::LEN,
            Kind::Telemetry(f) => f.payload_len(),
            Kind::Request | Kind::Response => return Err(DecodeError::WrongKind),
        };
        let layout = data.get(..len).ok_or(DecodeError::BadLength)?;
        Ok(match kind {
            Kind::Heartbeat => Broadcast::Heartbeat(from_exact(layout)?),
            Kind::FaultEvent => Broadcast::FaultEvent(from_exact(layout)?),
            Kind::Telemetry(f) => {
                let bytes: &[u8; layout::LEN] =
                    layout.try_into().map_err(|_| DecodeError::BadLength)?;
                match f.slot() {
                    None => Broadcast::Measured(Measured::decode(bytes)),
                    Some(slot) => Broadcast::Estimates(Estimates::decode(slot, bytes)),
                }
            }
            Kind::Request | Kind::Response => return Err(DecodeError::WrongKind),
        })
    }
}

/// A broadcast from `node` as a frame, padded to 8 bytes.
pub fn broadcast_frame<F: Frame>(node: NodeId, msg: &Broadcast) -> Result<F, EncodeError> {
    let mut out = [0u8; PADDED_LEN];
    let n = msg.encode(&mut out)?;
    frame(ids::id_for(msg.kind(), node), pad(&mut out, n))
}

/// A broadcast frame: the sending node and the content.
pub fn decode_broadcast<F: Frame>(f: &F) -> Result<(NodeId, Broadcast), DecodeError> {
    let addr = ids::classify(f.id()).ok_or(DecodeError::ForeignId)?;
    if f.is_remote_frame() {
        return Err(DecodeError::BadLength);
    }
    Ok((addr.node, Broadcast::decode(addr.kind, f.data())?))
}
