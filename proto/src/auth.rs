//! Authentication of requests (SecOC-style) and the node key's MAC primitive.
//!
//! One AES-128 key per node ([`Key`]) authenticates the requests that change state: the host
//! appends an [`AuthTrailer`] to the postcard-encoded request (the ISO-TP payload becomes
//! `request || node || freshness || mac`) and the node checks it before it serves the
//! request. The MAC is AES-128-CMAC (NIST SP 800-38B, RFC 4493) truncated to its leftmost
//! [`MAC_LEN`] bytes (64 bits, as AUTOSAR SecOC's profile 1 allows at most truncation to), over
//!
//! ```text
//! TAG_REQUEST (1) || node id (1) || request CAN id (u32 LE, canonical priority 6)
//!                 || request bytes || freshness (u32 LE)
//! ```
//!
//! The freshness value is a counter the node keeps per key: a request is accepted only with a
//! value above every value it accepted before (also across restarts, see
//! `controller::security`), so a recorded request can never be played back. The comparison
//! of tags runs in constant time (`cmac`'s `verify_truncated_left`).
//!
//! Every use of the key starts its MAC input with its own purpose byte ([`TAG_REQUEST`],
//! [`TAG_SECURITY_ACCESS`]), so a tag computed for one purpose is never valid for another.
//! `docs/security.md` describes the threat model; `docs/protocol.md` the wire layout.

use aes::Aes128;
use cmac::{Cmac, KeyInit, Mac};

use crate::ids::{self, NodeId};

/// Length of a node key in bytes (AES-128).
pub const KEY_LEN: usize = 16;
/// Length of the transmitted (truncated) MAC in bytes: 64 bits.
pub const MAC_LEN: usize = 8;
/// Length of the [`AuthTrailer`] on the wire: node id, freshness, MAC.
pub const TRAILER_LEN: usize = 1 + 4 + MAC_LEN;
/// Purpose byte of a request MAC.
pub const TAG_REQUEST: u8 = 0x01;
/// Purpose byte of a UDS SecurityAccess key (see [`security_access_key`]).
pub const TAG_SECURITY_ACCESS: u8 = 0x02;

/// A node's secret AES-128 key.
///
/// `Debug` does not print the key; there is no `Display`. Equality is not offered on purpose
/// (it would invite a non-constant-time comparison).
#[derive(Clone)]
pub struct Key([u8; KEY_LEN]);

impl core::fmt::Debug for Key {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str("Key(..)")
    }
}

/// Why a key's text form did not parse.
#[non_exhaustive]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum KeyParseError {
    /// Not exactly 32 hexadecimal digits (surrounding whitespace is allowed).
    Length,
    /// A character that is no hexadecimal digit.
    NotHex,
}

impl core::fmt::Display for KeyParseError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(match self {
            KeyParseError::Length => "a node key is exactly 32 hexadecimal digits",
            KeyParseError::NotHex => "a node key holds only hexadecimal digits",
        })
    }
}

impl core::error::Error for KeyParseError {}

impl Key {
    /// A key from its 16 bytes.
    pub const fn from_bytes(bytes: [u8; KEY_LEN]) -> Self {
        Key(bytes)
    }

    /// The key's bytes (to store it; never send them).
    pub const fn as_bytes(&self) -> &[u8; KEY_LEN] {
        &self.0
    }

    /// Parses the text form: 32 hexadecimal digits, upper or lower case, surrounded by any
    /// whitespace (a key file's trailing newline).
    pub fn from_hex(text: &str) -> Result<Self, KeyParseError> {
        let digits = text.trim().as_bytes();
        if digits.len() != 2 * KEY_LEN {
            return Err(KeyParseError::Length);
        }
        let mut key = [0u8; KEY_LEN];
        for (byte, pair) in key.iter_mut().zip(digits.chunks_exact(2)) {
            *byte = (hex_digit(pair[0])? << 4) | hex_digit(pair[1])?;
        }
        Ok(Key(key))
    }

    /// Writes the text form (32 lower-case hexadecimal digits) into `out`.
    pub fn to_hex(&self, out: &mut [u8; 2 * KEY_LEN]) {
        const HEX: &[u8; 16] = b"0123456789abcdef";
        for (pair, byte) in out.chunks_exact_mut(2).zip(self.0) {
            pair[0] = HEX[(byte >> 4) as usize];
            pair[1] = HEX[(byte & 0xF) as usize];
        }
    }

    /// The full 16-byte AES-128-CMAC of the concatenation of `parts` under this key.
    ///
    /// The building block of the protocol's MACs; callers start `parts` with a purpose byte
    /// of their own (see the module docs).
    pub fn cmac(&self, parts: &[&[u8]]) -> [u8; 16] {
        self.mac_over(parts).finalize().into_bytes().into()
    }

    /// Whether `tag` (1..=16 bytes) equals the leftmost bytes of [`Key::cmac`] of `parts`,
    /// compared in constant time.
    pub fn verify_cmac(&self, parts: &[&[u8]], tag: &[u8]) -> bool {
        !tag.is_empty() && self.mac_over(parts).verify_truncated_left(tag).is_ok()
    }

    fn mac_over(&self, parts: &[&[u8]]) -> Cmac<Aes128> {
        let mut mac = <Cmac<Aes128> as KeyInit>::new(&self.0.into());
        for part in parts {
            mac.update(part);
        }
        mac
    }
}

fn hex_digit(c: u8) -> Result<u8, KeyParseError> {
    match c {
        b'0'..=b'9' => Ok(c - b'0'),
        b'a'..=b'f' => Ok(c - b'a' + 10),
        b'A'..=b'F' => Ok(c - b'A' + 10),
        _ => Err(KeyParseError::NotHex),
    }
}

/// What the host appends to an encoded request to authenticate it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct AuthTrailer {
    /// The node the request is meant for (a node refuses another node's request by this,
    /// before it spends a MAC computation on it).
    pub node: u8,
    /// The freshness value: above every value this node accepted before.
    pub freshness: u32,
    /// The leftmost [`MAC_LEN`] bytes of the request's CMAC ([`request_mac`]).
    pub mac: [u8; MAC_LEN],
}

impl AuthTrailer {
    /// The trailer authenticating `request` (its encoded bytes) for `node` with `freshness`.
    pub fn sign(key: &Key, node: NodeId, request: &[u8], freshness: u32) -> Self {
        AuthTrailer {
            node: node.get(),
            freshness,
            mac: request_mac(key, node, request, freshness),
        }
    }

    /// The trailer's wire bytes: node id, freshness (u32 LE), MAC.
    pub fn to_bytes(&self) -> [u8; TRAILER_LEN] {
        let mut out = [0u8; TRAILER_LEN];
        out[0] = self.node;
        out[1..5].copy_from_slice(&self.freshness.to_le_bytes());
        out[5..].copy_from_slice(&self.mac);
        out
    }

    /// Reads a trailer from exactly [`TRAILER_LEN`] bytes.
    pub fn from_bytes(bytes: &[u8]) -> Option<Self> {
        let bytes: &[u8; TRAILER_LEN] = bytes.try_into().ok()?;
        let mut mac = [0u8; MAC_LEN];
        mac.copy_from_slice(&bytes[5..]);
        Some(AuthTrailer {
            node: bytes[0],
            freshness: u32::from_le_bytes([bytes[1], bytes[2], bytes[3], bytes[4]]),
            mac,
        })
    }

    /// Whether this trailer's MAC is the one of `request` for `node` under `key` (constant
    /// time). Checks only the MAC: the caller checks [`AuthTrailer::node`] and the freshness.
    pub fn verifies(&self, key: &Key, node: NodeId, request: &[u8]) -> bool {
        let fresh = self.freshness.to_le_bytes();
        let (tag, id) = (TAG_REQUEST, request_id_bytes(node));
        key.verify_cmac(&[&[tag, node.get()], &id, request, &fresh], &self.mac)
    }
}

/// The truncated MAC of an encoded request for `node` with `freshness` under `key`.
pub fn request_mac(key: &Key, node: NodeId, request: &[u8], freshness: u32) -> [u8; MAC_LEN] {
    let fresh = freshness.to_le_bytes();
    let id = request_id_bytes(node);
    let full = key.cmac(&[&[TAG_REQUEST, node.get()], &id, request, &fresh]);
    let mut mac = [0u8; MAC_LEN];
    mac.copy_from_slice(&full[..MAC_LEN]);
    mac
}

/// The key a UDS SecurityAccess tester answers a `seed` with: the full CMAC of
/// `TAG_SECURITY_ACCESS || node id || seed` under the node's key. The purpose byte keeps
/// such a key apart from every request MAC seen on the bus.
pub fn security_access_key(key: &Key, node: NodeId, seed: &[u8]) -> [u8; 16] {
    key.cmac(&[&[TAG_SECURITY_ACCESS, node.get()], seed])
}

fn request_id_bytes(node: NodeId) -> [u8; 4] {
    ids::request_id(node).as_raw().to_le_bytes()
}

/// Whether a request of kind `op` changes state and so carries an [`AuthTrailer`]: every
/// request but the reads `Info`, `Get`, `Describe`, `ReadFaults`, `CaptureStatus` and
/// `CaptureRead`, and `KeepAlive`, which only refreshes a session an authenticated
/// `OpenSession` opened (it names the session's token, and stays one frame so a host's receive
/// loop loses no telemetry around it).
pub fn needs_auth(op: &crate::Op) -> bool {
    use crate::Op;
    !matches!(
        op,
        Op::Info
            | Op::Get { .. }
            | Op::Describe { .. }
            | Op::ReadFaults
            | Op::KeepAlive { .. }
            | Op::CaptureStatus
            | Op::CaptureRead { .. }
            | Op::ReadAudit { .. }
            | Op::SysidStatus
    )
}

/// Longest request payload with its trailer: the longest single-frame request and 13 bytes.
pub const MAX_AUTH_REQUEST_LEN: usize = crate::codec::MAX_REQUEST_LEN + TRAILER_LEN;

/// The payload of an authenticated request: `request` encoded, then its trailer signed with
/// `key` for `node` and `freshness` (sent with ISO-TP: at 14 bytes and more it spans frames).
pub fn encode_signed<'b>(
    request: &crate::Request,
    key: &Key,
    node: NodeId,
    freshness: u32,
    buf: &'b mut [u8; MAX_AUTH_REQUEST_LEN],
) -> Result<&'b [u8], crate::codec::EncodeError> {
    let n = crate::codec::encode_request(request, &mut buf[..crate::codec::MAX_REQUEST_LEN])?.len();
    let trailer = AuthTrailer::sign(key, node, &buf[..n], freshness);
    buf[n..n + TRAILER_LEN].copy_from_slice(&trailer.to_bytes());
    Ok(&buf[..n + TRAILER_LEN])
}

/// Splits an ISO-TP request payload into the request and its trailer: the request is whatever
/// postcard decodes first (its encoding says where it ends), the trailer the rest.
///
/// `Ok((request, None))` when nothing follows the request, `Ok((request, Some(trailer)))` when
/// exactly a trailer follows, `Err` when the bytes after the request are no trailer.
pub fn split_payload(payload: &[u8]) -> Result<(&[u8], Option<AuthTrailer>), SplitError> {
    let (_, rest) =
        postcard::take_from_bytes::<crate::Request>(payload).map_err(|_| SplitError::Malformed)?;
    let request = &payload[..payload.len() - rest.len()];
    match rest.len() {
        0 => Ok((request, None)),
        TRAILER_LEN => Ok((request, AuthTrailer::from_bytes(rest))),
        _ => Err(SplitError::TrailingBytes),
    }
}

/// Why a request payload could not be split.
#[non_exhaustive]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SplitError {
    /// The request itself does not decode.
    Malformed,
    /// Bytes after the request that are no authentication trailer.
    TrailingBytes,
}

#[cfg(test)]
mod tests {
    use super::*;

    fn hex(s: &str) -> std::vec::Vec<u8> {
        (0..s.len())
            .step_by(2)
            .map(|i| u8::from_str_radix(&s[i..i + 2], 16).unwrap())
            .collect()
    }

    // RFC 4493, section 4: AES-128 key 2b7e1516..., examples 1-4.
    #[test]
    fn cmac_matches_rfc4493() {
        let key = Key::from_hex("2b7e151628aed2a6abf7158809cf4f3c").unwrap();
        let msg = hex(concat!(
            "6bc1bee22e409f96e93d7e117393172a",
            "ae2d8a571e03ac9c9eb76fac45af8e51",
            "30c81c46a35ce411e5fbc1191a0a52ef",
            "f69f2445df4f9b17ad2b417be66c3710"
        ));
        let cases = [
            (0, "bb1d6929e95937287fa37d129b756746"),
            (16, "070a16b46b4d4144f79bdd9dd04a287c"),
            (40, "dfa66747de9ae63030ca32611497c827"),
            (64, "51f0bebf7e3b9d92fc49741779363cfe"),
        ];
        for (len, tag) in cases {
            assert_eq!(key.cmac(&[&msg[..len]]).as_slice(), hex(tag), "{len} bytes");
            // Split into parts anywhere, the MAC is that of the concatenation.
            let (a, b) = msg[..len].split_at(len / 3);
            assert_eq!(key.cmac(&[a, b]).as_slice(), hex(tag));
            assert!(key.verify_cmac(&[&msg[..len]], &hex(tag)[..MAC_LEN]));
        }
    }

    #[test]
    fn verify_refuses_other_tags() {
        let key = Key::from_bytes([7; KEY_LEN]);
        let tag = key.cmac(&[b"abc"]);
        assert!(key.verify_cmac(&[b"abc"], &tag));
        assert!(key.verify_cmac(&[b"abc"], &tag[..MAC_LEN]));
        assert!(
            !key.verify_cmac(&[b"abc"], &[]),
            "an empty tag proves nothing"
        );
        for i in 0..MAC_LEN {
            let mut bad = tag;
            bad[i] ^= 0x80;
            assert!(!key.verify_cmac(&[b"abc"], &bad[..MAC_LEN]), "byte {i}");
        }
        assert!(!key.verify_cmac(&[b"abd"], &tag));
    }

    #[test]
    fn key_text_form() {
        let key = Key::from_hex(" 000102030405060708090A0b0c0d0e0F\n").unwrap();
        assert_eq!(key.as_bytes(), &core::array::from_fn(|i| i as u8));
        let mut out = [0u8; 32];
        key.to_hex(&mut out);
        assert_eq!(&out, b"000102030405060708090a0b0c0d0e0f");
        assert_eq!(Key::from_hex("00").err(), Some(KeyParseError::Length));
        assert_eq!(
            Key::from_hex("g00102030405060708090a0b0c0d0e0f").err(),
            Some(KeyParseError::NotHex)
        );
        assert_eq!(std::format!("{key:?}"), "Key(..)");
    }

    #[test]
    fn request_mac_binds_node_request_and_freshness() {
        let key = Key::from_bytes([0x42; KEY_LEN]);
        let node = NodeId::DEFAULT;
        let other = NodeId::new(0x81).unwrap();
        let req = [3u8, 4, 1, 0, 0, 0];
        let t = AuthTrailer::sign(&key, node, &req, 10);
        assert!(t.verifies(&key, node, &req));
        assert!(!t.verifies(&key, other, &req));
        assert!(!t.verifies(&Key::from_bytes([0x43; KEY_LEN]), node, &req));
        assert!(!t.verifies(&key, node, &req[..5]));
        let stale = AuthTrailer { freshness: 9, ..t };
        assert!(!stale.verifies(&key, node, &req));
        // The SecurityAccess key of the same bytes is another value.
        let sa = security_access_key(&key, node, &req);
        assert_ne!(sa[..MAC_LEN], t.mac);
    }

    #[test]
    fn split_finds_the_trailer() {
        let key = Key::from_bytes([1; KEY_LEN]);
        let mut buf = [0u8; 32];
        let req = crate::Request {
            seq: 5,
            op: crate::Op::Save,
        };
        let n = crate::codec::encode_request(&req, &mut buf).unwrap().len();
        let t = AuthTrailer::sign(&key, NodeId::DEFAULT, &buf[..n], 1);
        buf[n..n + TRAILER_LEN].copy_from_slice(&t.to_bytes());
        assert_eq!(split_payload(&buf[..n]), Ok((&buf[..n], None)));
        assert_eq!(
            split_payload(&buf[..n + TRAILER_LEN]),
            Ok((&buf[..n], Some(t)))
        );
        assert_eq!(split_payload(&buf[..n + 1]), Err(SplitError::TrailingBytes));
        assert_eq!(split_payload(&[]), Err(SplitError::Malformed));
    }
}
