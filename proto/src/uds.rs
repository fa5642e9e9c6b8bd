//! Vehicle diagnostics: UDS (ISO 14229-1) on ISO-TP (ISO 15765-2) with the 29-bit normal fixed
//! addressing of ISO 15765-4. The wire definitions the node, host-tool, the spec generator
//! (`docs/diagnostics.md`) and the tests share: identifiers, timing, data identifiers (DIDs)
//! and their encodings, and a parser of responses.
//!
//! The service ids and negative response codes (NRCs) are those of the `automotive_diag` crate
//! ([`Service`], [`Nrc`]); this module adds what the standard leaves to the ECU.

pub mod dtc;

use embedded_can::{ExtendedId, Id};

pub use automotive_diag::uds::{UdsCommand as Service, UdsError as Nrc};

use crate::catalogue::{self, CATALOGUE};
use crate::ids::NodeId;
use crate::value::{ParamId, ParamType, Raw};

/// Source address of the diagnostic tester (ISO 15765-4: external test equipment).
pub const TESTER_ADDRESS: u8 = 0xF1;
/// Target address of functional (broadcast) requests, ISO 15765-4's "all OBD ECUs".
pub const FUNCTIONAL_ADDRESS: u8 = 0x33;
/// Priority of diagnostic frames (ISO 15765-4: 6, ids `0x18DA....`, `0x18DB....`).
pub const PRIORITY: u8 = 6;
/// PDU format of physically addressed diagnostics (J1939 PGN 0xDA00).
pub const PF_PHYSICAL: u8 = 0xDA;
/// PDU format of functionally addressed diagnostics (J1939 PGN 0xDB00).
pub const PF_FUNCTIONAL: u8 = 0xDB;

/// The first byte of a negative response.
pub const NEGATIVE_RESPONSE: u8 = 0x7F;
/// Added to a service id to make its positive response id.
pub const POSITIVE_OFFSET: u8 = 0x40;
/// Bit 7 of a sub-function byte: the client wants no positive response.
pub const SUPPRESS_POSITIVE_RESPONSE: u8 = 0x80;

/// Purpose byte of the node's SecurityAccess seeds in its key's CMAC input (beside
/// [`crate::auth::TAG_REQUEST`] and [`crate::auth::TAG_SECURITY_ACCESS`]: a seed is never a
/// valid tag of another purpose).
pub const TAG_SEED: u8 = 0x03;

/// P2 server: the node answers every request within this time, ms (in `50 xx` responses).
pub const P2_SERVER_MS: u16 = 50;
/// P2* server: the longest answer after a "response pending" NRC 0x78, ms (sent in 10 ms
/// units). The node sends 0x78 for a `2E` of a control parameter while its stability guard
/// checks the write (a few ms), and again every half P2* while it waits.
pub const P2_STAR_SERVER_MS: u32 = 5_000;
/// S3 server: a non-default session with no request for this long returns to the default
/// session (and relocks security), ms.
pub const S3_SERVER_MS: u32 = 5_000;

/// Largest request the node reassembles (multi-frame: a `22` of up to 31 DIDs).
pub const MAX_REQUEST_LEN: usize = 64;
/// Largest response the node builds; a longer `62` answer is NRC 0x14 (response too long).
pub const MAX_RESPONSE_LEN: usize = 256;
/// DIDs one `22` request may name; more is NRC 0x13.
pub const MAX_DIDS_PER_READ: usize = 16;

const fn ext(raw: u32) -> ExtendedId {
    match ExtendedId::new(raw) {
        Some(id) => id,
        None => panic!("29-bit id out of range"), // unreachable: the fields fit 29 bits
    }
}

const fn diag_id(pf: u8, target: u8, source: u8) -> ExtendedId {
    ext((PRIORITY as u32) << 26 | (pf as u32) << 16 | (target as u32) << 8 | source as u32)
}

/// Physical requests from the tester to `node`: `0x18DA_nn_F1`.
pub const fn physical_request_id(node: NodeId) -> ExtendedId {
    diag_id(PF_PHYSICAL, node.get(), TESTER_ADDRESS)
}

/// Responses (and flow control) from `node` to the tester: `0x18DA_F1_nn`.
pub const fn response_id(node: NodeId) -> ExtendedId {
    diag_id(PF_PHYSICAL, TESTER_ADDRESS, node.get())
}

/// Functional requests from the tester to every ECU: `0x18DB_33_F1`.
pub const FUNCTIONAL_REQUEST_ID: ExtendedId =
    diag_id(PF_FUNCTIONAL, FUNCTIONAL_ADDRESS, TESTER_ADDRESS);

/// How a request was addressed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Target {
    /// To this node alone (`0x18DA_nn_F1`): single or multi-frame, every response sent.
    Physical,
    /// To every ECU (`0x18DB_33_F1`): single frames only; NRCs 0x11, 0x12, 0x31, 0x7E and
    /// 0x7F are not sent (ISO 14229-1 §7.5).
    Functional,
}

/// Whether `id` is a diagnostic request to `node` and how it was addressed; the priority
/// bits are ignored, as J1939 does.
pub fn classify_request(id: Id, node: NodeId) -> Option<Target> {
    let Id::Extended(id) = id else { return None };
    let raw = id.as_raw() & 0x03FF_FFFF;
    let bare = |e: ExtendedId| e.as_raw() & 0x03FF_FFFF;
    if raw == bare(physical_request_id(node)) {
        Some(Target::Physical)
    } else if raw == bare(FUNCTIONAL_REQUEST_ID) {
        Some(Target::Functional)
    } else {
        None
    }
}

/// Whether an NRC is withheld from a functionally addressed request (ISO 14229-1 §7.5).
pub const fn suppressed_for_functional(nrc: u8) -> bool {
    matches!(nrc, 0x11 | 0x12 | 0x31 | 0x7E | 0x7F)
}

/// Diagnostic sessions the node supports (service `0x10`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[repr(u8)]
pub enum Session {
    /// The default session (power-up, S3 expiry): reads only.
    #[default]
    Default = 0x01,
    /// The extended session: writes, communication and DTC-setting control, security access.
    Extended = 0x03,
}

/// The `10 xx` positive response's timing record: P2 in ms and P2* in 10 ms units, big-endian.
pub const fn session_timing() -> [u8; 4] {
    let p2 = P2_SERVER_MS.to_be_bytes();
    let p2_star = ((P2_STAR_SERVER_MS / 10) as u16).to_be_bytes();
    [p2[0], p2[1], p2_star[0], p2_star[1]]
}

/// How a DID's record is encoded (big-endian, as UDS does).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Encoding {
    /// IEEE 754 binary32, big-endian.
    F32,
    /// Unsigned integer of 1 byte.
    U8,
    /// Unsigned integer of 2 bytes, big-endian.
    U16,
    /// Unsigned integer of 4 bytes, big-endian.
    U32,
    /// ASCII text of this many bytes, padded with spaces.
    Ascii(u8),
}

impl Encoding {
    /// Length of the record, bytes.
    pub const fn len(self) -> usize {
        match self {
            Encoding::F32 | Encoding::U32 => 4,
            Encoding::U16 => 2,
            Encoding::U8 => 1,
            Encoding::Ascii(n) => n as usize,
        }
    }

    /// Whether the record is empty (never: every encoding has bytes).
    pub const fn is_empty(self) -> bool {
        self.len() == 0
    }

    /// A short name for tables.
    pub const fn name(self) -> &'static str {
        match self {
            Encoding::F32 => "f32 BE",
            Encoding::U8 => "u8",
            Encoding::U16 => "u16 BE",
            Encoding::U32 => "u32 BE",
            Encoding::Ascii(_) => "ASCII",
        }
    }

    /// The encoding of a catalogue parameter's DID: f32 and u32 take 4 bytes, bool and enum 1.
    pub const fn of_param(ty: ParamType) -> Encoding {
        match ty {
            ParamType::F32 => Encoding::F32,
            ParamType::U32 => Encoding::U32,
            ParamType::Bool | ParamType::Enum => Encoding::U8,
        }
    }
}

/// The data identifiers the node serves.
pub mod did {
    use super::Encoding;

    /// ActiveDiagnosticSessionDataIdentifier (ISO 14229-1): the session byte.
    pub const ACTIVE_SESSION: u16 = 0xF186;
    /// Vehicle manufacturer spare part number.
    pub const PART_NUMBER: u16 = 0xF187;
    /// ECU serial number.
    pub const SERIAL_NUMBER: u16 = 0xF18C;
    /// System supplier ECU software version number.
    pub const SOFTWARE_VERSION: u16 = 0xF195;
    /// System name or engine type.
    pub const SYSTEM_NAME: u16 = 0xF197;

    /// First DID of the parameter range: parameter `id` of the catalogue is `0x4000 + id`.
    pub const PARAMETER_BASE: u16 = 0x4000;
    /// Displacement z, m (the last step's measurement).
    pub const LIVE_Z: u16 = 0x4100;
    /// Coil current i, A.
    pub const LIVE_I: u16 = 0x4101;
    /// Fused disturbance estimate d̂, V at the amplifier input.
    pub const LIVE_D_HAT: u16 = 0x4102;
    /// Control law in force (0 PID, 1 DOB, 2 CDOB).
    pub const LIVE_MODE: u16 = 0x4103;
    /// Active controller fault bits (`Faults`).
    pub const LIVE_FAULTS: u16 = 0x4104;
    /// Uptime, s.
    pub const LIVE_UPTIME: u16 = 0x4105;
    /// Touchdowns on the protective bearing (clearance faults raised) since power-up.
    pub const LIVE_TOUCHDOWNS: u16 = 0x4106;
    /// Bearing state (0 landed, 1 lift-off, 2 levitating, 3 landing).
    pub const LIVE_BEARING_STATE: u16 = 0x4107;

    /// A DID of fixed meaning: identification and live data.
    #[derive(Debug, Clone, Copy, PartialEq, Eq)]
    pub struct Fixed {
        /// The identifier.
        pub did: u16,
        /// What it holds (for the spec).
        pub name: &'static str,
        /// Unit, or `""`.
        pub unit: &'static str,
        /// Record encoding.
        pub encoding: Encoding,
    }

    /// Identification DIDs (read-only), in table order.
    pub const IDENTIFICATION: &[Fixed] = &[
        Fixed {
            did: ACTIVE_SESSION,
            name: "active diagnostic session",
            unit: "",
            encoding: Encoding::U8,
        },
        Fixed {
            did: PART_NUMBER,
            name: "spare part number",
            unit: "",
            encoding: Encoding::Ascii(16),
        },
        Fixed {
            did: SERIAL_NUMBER,
            name: "ECU serial number",
            unit: "",
            encoding: Encoding::Ascii(16),
        },
        Fixed {
            did: SOFTWARE_VERSION,
            name: "software version",
            unit: "",
            encoding: Encoding::Ascii(8),
        },
        Fixed {
            did: SYSTEM_NAME,
            name: "system name",
            unit: "",
            encoding: Encoding::Ascii(16),
        },
    ];

    /// Live-data DIDs (read-only), in table order.
    pub const LIVE: &[Fixed] = &[
        Fixed {
            did: LIVE_Z,
            name: "displacement z",
            unit: "m",
            encoding: Encoding::F32,
        },
        Fixed {
            did: LIVE_I,
            name: "coil current i",
            unit: "A",
            encoding: Encoding::F32,
        },
        Fixed {
            did: LIVE_D_HAT,
            name: "disturbance estimate d_hat",
            unit: "V",
            encoding: Encoding::F32,
        },
        Fixed {
            did: LIVE_MODE,
            name: "control law in force",
            unit: "",
            encoding: Encoding::U8,
        },
        Fixed {
            did: LIVE_FAULTS,
            name: "active fault bits",
            unit: "",
            encoding: Encoding::U16,
        },
        Fixed {
            did: LIVE_UPTIME,
            name: "uptime",
            unit: "s",
            encoding: Encoding::U32,
        },
        Fixed {
            did: LIVE_TOUCHDOWNS,
            name: "touchdowns since power-up",
            unit: "",
            encoding: Encoding::U32,
        },
        Fixed {
            did: LIVE_BEARING_STATE,
            name: "bearing state",
            unit: "",
            encoding: Encoding::U8,
        },
    ];
}

/// The DID of catalogue parameter `id`.
pub const fn parameter_did(id: ParamId) -> u16 {
    did::PARAMETER_BASE + id.0 as u16
}

/// The catalogue parameter a DID addresses, if it is one.
pub fn parameter_of(did: u16) -> Option<&'static crate::ParamSpec> {
    let id = did.checked_sub(did::PARAMETER_BASE)?;
    let id = u8::try_from(id).ok()?;
    catalogue::by_id(ParamId(id))
}

/// What a DID is, for the node and for parsers.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum DidKind {
    /// Identification or live data.
    Fixed(&'static did::Fixed),
    /// A catalogue parameter (writable with `2E` when the catalogue says read-write).
    Parameter(&'static crate::ParamSpec),
}

impl DidKind {
    /// Record encoding.
    pub fn encoding(&self) -> Encoding {
        match self {
            DidKind::Fixed(f) => f.encoding,
            DidKind::Parameter(p) => Encoding::of_param(p.ty),
        }
    }
}

/// Looks a DID up.
pub fn lookup(d: u16) -> Option<DidKind> {
    did::IDENTIFICATION
        .iter()
        .chain(did::LIVE)
        .find(|f| f.did == d)
        .map(DidKind::Fixed)
        .or_else(|| parameter_of(d).map(DidKind::Parameter))
}

/// Every DID the node serves, in table order (identification, parameters, live data).
pub fn all_dids() -> impl Iterator<Item = u16> {
    did::IDENTIFICATION
        .iter()
        .map(|f| f.did)
        .chain(CATALOGUE.iter().map(|p| parameter_did(p.id)))
        .chain(did::LIVE.iter().map(|f| f.did))
}

/// A parameter value as its DID record (big-endian); returns the length written.
pub fn encode_param(ty: ParamType, raw: Raw, out: &mut [u8; 4]) -> usize {
    let bits = raw.bits();
    match Encoding::of_param(ty) {
        Encoding::U8 => {
            out[0] = bits as u8;
            1
        }
        _ => {
            *out = bits.to_be_bytes();
            4
        }
    }
}

/// A parameter's DID record back into wire bits; `None` when the length is not the type's.
/// The value is not checked here: writes go through the catalogue's validation.
pub fn decode_param(ty: ParamType, record: &[u8]) -> Option<Raw> {
    match (Encoding::of_param(ty), record) {
        (Encoding::U8, [b]) => Some(Raw::from_bits(*b as u32)),
        (Encoding::F32 | Encoding::U32, [a, b, c, d]) => {
            Some(Raw::from_bits(u32::from_be_bytes([*a, *b, *c, *d])))
        }
        _ => None,
    }
}

/// A UDS response, split into its kind and payload.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Response<'a> {
    /// `service + 0x40`, then the service's record.
    Positive {
        /// The request's service id.
        service: u8,
        /// Everything after the response SID.
        data: &'a [u8],
    },
    /// `7F service nrc`.
    Negative {
        /// The refused service id.
        service: u8,
        /// The negative response code.
        nrc: u8,
    },
}

/// Why a response did not parse.
#[non_exhaustive]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ParseError {
    /// No bytes, or a negative response not 3 bytes long.
    Length,
    /// A first byte that is no response SID.
    NotAResponse,
    /// A `62` record list that does not split into known DIDs and their lengths.
    Records,
}

impl core::fmt::Display for ParseError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(match self {
            ParseError::Length => "UDS response of a wrong length",
            ParseError::NotAResponse => "not a UDS response",
            ParseError::Records => "ReadDataByIdentifier records do not match the DID table",
        })
    }
}

impl core::error::Error for ParseError {}

/// Splits a UDS response.
pub fn parse_response(bytes: &[u8]) -> Result<Response<'_>, ParseError> {
    match bytes {
        [] => Err(ParseError::Length),
        [NEGATIVE_RESPONSE, service, nrc] => Ok(Response::Negative {
            service: *service,
            nrc: *nrc,
        }),
        [NEGATIVE_RESPONSE, ..] => Err(ParseError::Length),
        [sid, data @ ..] if *sid >= POSITIVE_OFFSET && *sid != NEGATIVE_RESPONSE => {
            Ok(Response::Positive {
                service: sid - POSITIVE_OFFSET,
                data,
            })
        }
        _ => Err(ParseError::NotAResponse),
    }
}

/// The records of a `62` (ReadDataByIdentifier) response: `(did, record)` in order, each
/// record's length from the DID table.
pub fn records(mut data: &[u8]) -> impl Iterator<Item = Result<(u16, &[u8]), ParseError>> {
    core::iter::from_fn(move || {
        if data.is_empty() {
            return None;
        }
        let item = (|| {
            let [hi, lo, rest @ ..] = data else {
                return Err(ParseError::Records);
            };
            let d = u16::from_be_bytes([*hi, *lo]);
            let len = lookup(d).ok_or(ParseError::Records)?.encoding().len();
            let record = rest.get(..len).ok_or(ParseError::Records)?;
            data = &rest[len..];
            Ok((d, record))
        })();
        if item.is_err() {
            data = &[];
        }
        Some(item)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn identifiers_are_iso_15765_4() {
        assert_eq!(physical_request_id(NodeId::DEFAULT).as_raw(), 0x18DA_80F1);
        assert_eq!(response_id(NodeId::DEFAULT).as_raw(), 0x18DA_F180);
        assert_eq!(FUNCTIONAL_REQUEST_ID.as_raw(), 0x18DB_33F1);
        let node = NodeId::DEFAULT;
        let other = NodeId::new(0x81).unwrap();
        let id = |raw| Id::Extended(ExtendedId::new(raw).unwrap());
        assert_eq!(
            classify_request(id(0x18DA_80F1), node),
            Some(Target::Physical)
        );
        // Another priority is the same request.
        assert_eq!(
            classify_request(id(0x1CDA_80F1), node),
            Some(Target::Physical)
        );
        assert_eq!(
            classify_request(id(0x18DB_33F1), other),
            Some(Target::Functional)
        );
        assert_eq!(classify_request(id(0x18DA_81F1), node), None);
        assert_eq!(classify_request(id(0x18DA_F180), node), None);
    }

    #[test]
    fn seed_purpose_is_its_own() {
        assert_ne!(TAG_SEED, crate::auth::TAG_REQUEST);
        assert_ne!(TAG_SEED, crate::auth::TAG_SECURITY_ACCESS);
    }

    #[test]
    fn session_timing_record() {
        assert_eq!(session_timing(), [0x00, 0x32, 0x01, 0xF4]);
    }

    #[test]
    fn dids_are_unique_and_parameters_in_range() {
        let all: std::vec::Vec<u16> = all_dids().collect();
        for (i, d) in all.iter().enumerate() {
            assert!(!all[i + 1..].contains(d), "DID {d:04X} twice");
            assert!(lookup(*d).is_some(), "DID {d:04X} unknown to lookup");
        }
        assert!(
            all.iter()
                .all(|d| !(did::PARAMETER_BASE..did::LIVE_Z).contains(d)
                    || parameter_of(*d).is_some())
        );
        assert_eq!(lookup(0x40FF), None);
    }

    #[test]
    fn parameter_records_round_trip() {
        let mut out = [0; 4];
        let n = encode_param(ParamType::F32, Raw::from_bits(0.7f32.to_bits()), &mut out);
        assert_eq!(&out[..n], &[0x3F, 0x33, 0x33, 0x33]);
        assert_eq!(
            decode_param(ParamType::F32, &out[..n]),
            Some(Raw::from_bits(0.7f32.to_bits()))
        );
        let n = encode_param(ParamType::Enum, Raw::from_bits(2), &mut out);
        assert_eq!(&out[..n], &[2]);
        assert_eq!(decode_param(ParamType::Enum, &[2, 0]), None);
        assert_eq!(decode_param(ParamType::U32, &[0, 0, 1]), None);
    }

    #[test]
    fn responses_parse() {
        assert_eq!(
            parse_response(&[0x7F, 0x2E, 0x33]),
            Ok(Response::Negative {
                service: 0x2E,
                nrc: 0x33
            })
        );
        assert_eq!(parse_response(&[0x7F, 0x2E]), Err(ParseError::Length));
        assert_eq!(
            parse_response(&[0x50, 0x03, 0, 0x32, 1, 0xF4]),
            Ok(Response::Positive {
                service: 0x10,
                data: &[0x03, 0, 0x32, 1, 0xF4]
            })
        );
        assert_eq!(parse_response(&[0x10, 0x03]), Err(ParseError::NotAResponse));
        let data = [0x41, 0x03, 0x02, 0xF1, 0x86, 0x03];
        let recs: std::vec::Vec<_> = records(&data).collect();
        assert_eq!(
            recs,
            vec![Ok((0x4103, &[2u8][..])), Ok((0xF186, &[3u8][..]))]
        );
        let truncated: std::vec::Vec<_> = records(&data[..5]).collect();
        assert_eq!(
            truncated,
            vec![Ok((0x4103, &[2u8][..])), Err(ParseError::Records)]
        );
    }
}
