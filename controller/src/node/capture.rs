//! `CaptureRead`: its reply borrows up to 16 steps from the capture's ring, so it is encoded
//! here, where the chunk is taken, rather than returned by `serve` (a reply type holding the
//! steps by value would make every reply the node builds 200 bytes long).

use proto::codec::{self, MAX_RESPONSE_LEN};
use proto::{Reply, Response};

use super::{Node, Storage};
use crate::capture::RingStore;

impl<S: Storage, R: RingStore> Node<S, R> {
    /// Answers `CaptureRead { index }` with the chunk from `index`, or the refusal.
    pub(super) fn respond_capture_read(&mut self, seq: u8, index: usize) {
        let mut buf = [0u8; MAX_RESPONSE_LEN];
        let reply = match self.capture.chunk(index) {
            Ok(chunk) => Reply::CaptureChunk(chunk),
            Err(code) => Reply::Error(code),
        };
        let Ok(bytes) = codec::encode_response(&Response { seq, reply }, &mut buf) else {
            return; // cannot happen: a chunk's reply fits (asserted in proto::capture)
        };
        let n = bytes.len();
        self.send_response(&buf[..n]);
    }
}
