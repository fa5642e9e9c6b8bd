//! A plain classic CAN frame value that implements `embedded_can::Frame`.
//!
//! The node queues these (they are `Copy` and need no driver), tests use them as the mock
//! bus's frame type, and [`RawFrame::convert`] turns them into any driver's frame type.

use embedded_can::{Frame, Id};

/// Length every frame of the node is sent with: vehicle gateways and many tools expect 8.
pub const PADDED_LEN: usize = 8;
/// The byte that fills a frame from its layout's end to [`PADDED_LEN`]: `0xCC`, the value
/// ISO 15765-2 suggests (its bit pattern adds no stuff bits). Receivers ignore it: every
/// decoder accepts a frame at least as long as its layout.
pub const PADDING: u8 = 0xCC;

/// `data` (the first `len` bytes of `buf`) padded with [`PADDING`] to [`PADDED_LEN`] bytes.
pub fn pad(buf: &mut [u8; PADDED_LEN], len: usize) -> &[u8; PADDED_LEN] {
    if len < PADDED_LEN {
        buf[len..].fill(PADDING);
    }
    buf
}

/// A classic CAN frame: identifier, up to 8 data bytes, or a remote request.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct RawFrame {
    id: Id,
    remote: bool,
    len: u8,
    data: [u8; 8],
}

impl RawFrame {
    /// Converts any frame (`None` if it carries more than 8 data bytes, e.g. CAN FD).
    pub fn from_frame<F: Frame>(f: &F) -> Option<RawFrame> {
        if f.is_remote_frame() {
            RawFrame::new_remote(f.id(), f.dlc())
        } else {
            RawFrame::new(f.id(), f.data())
        }
    }

    /// Converts into another frame type.
    pub fn convert<F: Frame>(&self) -> Option<F> {
        if self.remote {
            F::new_remote(self.id, self.len as usize)
        } else {
            F::new(self.id, self.data())
        }
    }
}

impl Frame for RawFrame {
    fn new(id: impl Into<Id>, data: &[u8]) -> Option<Self> {
        if data.len() > 8 {
            return None;
        }
        let mut d = [0u8; 8];
        d[..data.len()].copy_from_slice(data);
        Some(RawFrame {
            id: id.into(),
            remote: false,
            len: data.len() as u8,
            data: d,
        })
    }

    fn new_remote(id: impl Into<Id>, dlc: usize) -> Option<Self> {
        if dlc > 8 {
            return None;
        }
        Some(RawFrame {
            id: id.into(),
            remote: true,
            len: dlc as u8,
            data: [0; 8],
        })
    }

    fn is_extended(&self) -> bool {
        matches!(self.id, Id::Extended(_))
    }

    fn is_remote_frame(&self) -> bool {
        self.remote
    }

    fn id(&self) -> Id {
        self.id
    }

    fn dlc(&self) -> usize {
        self.len as usize
    }

    fn data(&self) -> &[u8] {
        if self.remote {
            &[]
        } else {
            &self.data[..self.len as usize]
        }
    }
}
