//! `docs/diagnostics.md` against the code: the tables (addressing, DIDs, NRCs) come from
//! `proto::uds` and the catalogue, and every byte example is the real node's answer to the
//! request it shows, produced here by running `controller::node::Node` on a mock bus. The
//! blocks between `<!-- BEGIN GENERATED: name -->` and `<!-- END GENERATED: name -->` must
//! match exactly; `UPDATE_SPEC=1 cargo test -p controller --test diagnostics_doc` rewrites
//! them after a deliberate change.

use std::collections::VecDeque;
use std::fmt::Write as _;

use generated_doc::spaced;

use controller::link::{Background, Link, Realtime};
use controller::node::{MemStorage, Node};
use controller::{Controller, Measurement};
use embedded_can::nb::Can;
use embedded_can::{ErrorKind, ExtendedId, Frame, Id};
use proto::catalogue::CATALOGUE;
use proto::isotp::{self, RxEvent};
use proto::uds::{self, Encoding, did};
use proto::{Access, NodeId, RawFrame};

const DOC: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../docs/diagnostics.md");

#[derive(Default)]
struct Bus {
    rx: VecDeque<RawFrame>,
    tx: Vec<RawFrame>,
}

impl Can for Bus {
    type Frame = RawFrame;
    type Error = ErrorKind;
    fn transmit(&mut self, f: &RawFrame) -> nb::Result<Option<RawFrame>, ErrorKind> {
        self.tx.push(*f);
        Ok(None)
    }
    fn receive(&mut self) -> nb::Result<RawFrame, ErrorKind> {
        self.rx.pop_front().ok_or(nb::Error::WouldBlock)
    }
}

/// A node and a tester on a mock bus; records the diagnostic frames both ways.
struct Tester {
    node: Node<MemStorage>,
    /// The controller's interrupt half and its background half (on a leaked link: a test's
    /// few kilobytes), split as on the target.
    rt: Realtime<'static>,
    bg: Background<'static>,
    bus: Bus,
    t_us: u64,
    log: Vec<RawFrame>,
}

fn ext(raw: u32) -> Id {
    Id::Extended(ExtendedId::new(raw).unwrap())
}

fn raw_id(f: &RawFrame) -> u32 {
    match f.id() {
        Id::Extended(e) => e.as_raw(),
        Id::Standard(s) => s.as_raw() as u32,
    }
}

/// How the examples' comm timeout comes about on vcan: host-tool holds a host session (its
/// logger) and is killed before it can close it.
const HOST_GONE: &str =
    "host-tool --iface vcan0 log --duration 10 --force --csv session.csv & sleep 1.5; kill -9 $!";

fn node_id() -> NodeId {
    NodeId::DEFAULT
}

/// The key of the documented node (any: the examples never show a MAC).
const KEY: [u8; 16] = [7; 16];

impl Tester {
    /// A node provisioned with [`KEY`], as every node in service is.
    fn new() -> Self {
        let mut t = Self::unkeyed();
        t.node
            .set_security_key(Some(proto::auth::Key::from_bytes(KEY)));
        t
    }

    /// A node that holds no key.
    fn unkeyed() -> Self {
        let mut node = Node::new(node_id(), MemStorage::default());
        node.set_serial_number(b"AMB0000000000128");
        let ctl = Controller::new(&node.boot_params()).unwrap();
        let (rt, bg) = Box::leak(Box::new(Link::new())).split(ctl);
        let mut t = Tester {
            node,
            rt,
            bg,
            bus: Bus::default(),
            t_us: 0,
            log: Vec::new(),
        };
        t.steps(10);
        t
    }

    fn steps(&mut self, n: usize) {
        for _ in 0..n {
            self.rt.step(Measurement::from_si(0.0, 0.0));
            self.node.poll(&mut self.bus, &mut self.bg, self.t_us);
            self.t_us += 100;
        }
    }

    fn send(&mut self, id: u32, data: &[u8]) {
        let mut d = [0xCCu8; 8];
        d[..data.len()].copy_from_slice(data);
        let f = RawFrame::new(ext(id), &d).unwrap(); // the tester pads too (isotpsend -p CC)
        self.log.push(f);
        self.bus.rx.push_back(f);
    }

    /// One request, physical or functional; returns the response (None: none sent).
    fn request(&mut self, to: u32, req: &[u8]) -> Option<Vec<u8>> {
        self.log.clear();
        self.bus.tx.clear();
        let resp_id = uds::response_id(node_id()).as_raw();
        let phys = uds::physical_request_id(node_id()).as_raw();
        let mut tx = isotp::Sender::<64>::new();
        tx.start(req).unwrap();
        let mut rx = isotp::Receiver::<512>::new();
        let mut out = [0u8; 8];
        let mut got = None;
        for _ in 0..50 {
            while let Ok(Some(n)) = tx.poll(self.t_us, &mut out) {
                self.send(to, &out[..n]);
            }
            self.steps(1);
            for f in std::mem::take(&mut self.bus.tx) {
                if raw_id(&f) != resp_id {
                    continue;
                }
                self.log.push(f);
                if let Ok(isotp::Pci::Flow(fc)) = isotp::parse(f.data()) {
                    tx.on_flow_control(fc, self.t_us).unwrap();
                    continue;
                }
                match rx.on_frame(f.data(), self.t_us).unwrap() {
                    RxEvent::Complete(m) => got = Some(m.to_vec()),
                    RxEvent::SendFlowControl(fc) => {
                        let n = fc.encode(&mut out);
                        self.send(phys, &out[..n]);
                    }
                    RxEvent::InProgress => {}
                }
            }
            if got.is_some() && tx.is_idle() {
                break;
            }
        }
        got
    }
}

/// A worked example: a title, the setup it needs, the request and the node's answer.
struct Example {
    title: &'static str,
    setup: &'static [&'static [u8]],
    functional: bool,
    landed: bool,
    /// A host session opened with the project protocol, then no keep-alive for 1.5 s.
    comm_timeout: bool,
    request: &'static [u8],
}

const EXAMPLES: &[Example] = &[
    Example {
        title: "Extended session (P2 = 50 ms, P2* = 5 s)",
        setup: &[],
        functional: false,
        landed: false,
        comm_timeout: false,
        request: &[0x10, 0x03],
    },
    Example {
        title: "TesterPresent, functional, positive response suppressed",
        setup: &[&[0x10, 0x03]],
        functional: true,
        landed: false,
        comm_timeout: false,
        request: &[0x3E, 0x80],
    },
    Example {
        title: "Software version",
        setup: &[],
        functional: false,
        landed: false,
        comm_timeout: false,
        request: &[0x22, 0xF1, 0x95],
    },
    Example {
        title: "Several DIDs: part number, system name, g_ob (a multi-frame response)",
        setup: &[],
        functional: false,
        landed: false,
        comm_timeout: false,
        request: &[0x22, 0xF1, 0x87, 0xF1, 0x97, 0x40, 0x02],
    },
    Example {
        title: "Live data: displacement z and bearing state",
        setup: &[],
        functional: false,
        landed: false,
        comm_timeout: false,
        request: &[0x22, 0x41, 0x00, 0x41, 0x07],
    },
    Example {
        title: "Write g_ob = 0.5 in the default session: NRC 0x7F",
        setup: &[],
        functional: false,
        landed: false,
        comm_timeout: false,
        request: &[0x2E, 0x40, 0x02, 0x3F, 0x00, 0x00, 0x00],
    },
    Example {
        title: "Write g_ob = 0.5 in the extended session without security: NRC 0x33",
        setup: &[&[0x10, 0x03]],
        functional: false,
        landed: false,
        comm_timeout: false,
        request: &[0x2E, 0x40, 0x02, 0x3F, 0x00, 0x00, 0x00],
    },
    Example {
        title: "Hard reset while levitating: NRC 0x22",
        setup: &[],
        functional: false,
        landed: false,
        comm_timeout: false,
        request: &[0x11, 0x01],
    },
    Example {
        title: "Hard reset when landed",
        setup: &[],
        functional: false,
        landed: true,
        comm_timeout: false,
        request: &[0x11, 0x01],
    },
    Example {
        title: "Broadcasts off (communication control: enableRxAndDisableTx, normal messages)",
        setup: &[&[0x10, 0x03]],
        functional: false,
        landed: false,
        comm_timeout: false,
        request: &[0x28, 0x01, 0x01],
    },
    Example {
        title: "DTC setting off",
        setup: &[&[0x10, 0x03]],
        functional: false,
        landed: false,
        comm_timeout: false,
        request: &[0x85, 0x02],
    },
    Example {
        title: "Every supported DTC with its status, at power-up",
        setup: &[],
        functional: false,
        landed: false,
        comm_timeout: false,
        request: &[0x19, 0x0A],
    },
    Example {
        title: "DTCs by status mask FF after a comm timeout (the untested lockout DTC shows 50)",
        setup: &[],
        functional: false,
        landed: false,
        comm_timeout: true,
        request: &[0x19, 0x02, 0xFF],
    },
    Example {
        title: "DTCs by status mask 2F (failed, pending, confirmed) after a comm timeout",
        setup: &[],
        functional: false,
        landed: false,
        comm_timeout: true,
        request: &[0x19, 0x02, 0x2F],
    },
    Example {
        title: "Number of DTCs with testFailed after a comm timeout",
        setup: &[],
        functional: false,
        landed: false,
        comm_timeout: true,
        request: &[0x19, 0x01, 0x01],
    },
    Example {
        title: "Snapshots (first, latest) of the comm-timeout DTC U1100-87",
        setup: &[],
        functional: false,
        landed: false,
        comm_timeout: true,
        request: &[0x19, 0x04, 0xD1, 0x00, 0x87, 0xFF],
    },
    Example {
        title: "Extended data (occurrence, aging) of U1100-87",
        setup: &[],
        functional: false,
        landed: false,
        comm_timeout: true,
        request: &[0x19, 0x06, 0xD1, 0x00, 0x87, 0xFF],
    },
    Example {
        title: "Clear without security: NRC 0x33",
        setup: &[&[0x10, 0x03]],
        functional: false,
        landed: false,
        comm_timeout: false,
        request: &[0x14, 0xFF, 0xFF, 0xFF],
    },
    Example {
        title: "A service the node does not serve: NRC 0x11",
        setup: &[],
        functional: false,
        landed: false,
        comm_timeout: false,
        request: &[0x31, 0x01, 0xFF, 0x00],
    },
];

fn gen_examples() -> String {
    let phys = uds::physical_request_id(node_id()).as_raw();
    let resp = uds::response_id(node_id()).as_raw();
    let func = uds::FUNCTIONAL_REQUEST_ID.as_raw();
    let mut s = String::new();
    for ex in EXAMPLES {
        let mut t = Tester::new();
        for req in ex.setup {
            t.request(phys, req).expect("setup answered");
        }
        let mut timeout_lines = Vec::new();
        if ex.comm_timeout {
            t.open_session_and_time_out();
            // The same on vcan: a host holds a session and disappears (killed, it never
            // closes it); the node's comm timeout (1 s) runs out.
            timeout_lines.push(format!("{HOST_GONE}   # first"));
            timeout_lines.push("sleep 1.5   # first".to_owned());
        }
        if ex.landed {
            t.bg.land().unwrap();
            t.steps(20_000);
            assert_eq!(
                t.rt.controller().bearing_state(),
                proto::BearingState::Landed
            );
        }
        let to = if ex.functional { func } else { phys };
        let answer = t.request(to, ex.request);
        writeln!(s, "#### `{}`: {}\n", spaced(ex.request), ex.title).unwrap();
        s.push_str("```sh\n");
        for line in &timeout_lines {
            writeln!(s, "{line}").unwrap();
        }
        for req in ex.setup {
            writeln!(
                s,
                "echo \"{}\" | isotpsend -s {phys:08X} -d {resp:08X} -p CC vcan0   # first",
                spaced(req)
            )
            .unwrap();
        }
        writeln!(
            s,
            "echo \"{}\" | isotpsend -s {to:08X} -d {resp:08X} -p CC vcan0",
            spaced(ex.request)
        )
        .unwrap();
        match &answer {
            Some(a) => writeln!(
                s,
                "# isotprecv -s {phys:08X} -d {resp:08X} -p CC vcan0 prints:\n{}",
                spaced(a)
            ),
            None => writeln!(s, "# no response"),
        }
        .unwrap();
        s.push_str("```\n\n```text\n");
        for f in &t.log {
            writeln!(
                s,
                "  vcan0  {:08X}   [{}]  {}",
                raw_id(f),
                f.data().len(),
                spaced(f.data())
            )
            .unwrap();
        }
        s.push_str("```\n\n");
    }
    s
}

fn gen_addressing() -> String {
    let n = node_id();
    let mut s = String::from("| traffic | CAN id (29-bit) | from -> to |\n| --- | --- | --- |\n");
    let rows = [
        (
            "physical request (and the tester's flow control)",
            uds::physical_request_id(n).as_raw(),
            format!(
                "tester `0x{:02X}` -> node `0x{:02X}`",
                uds::TESTER_ADDRESS,
                n.get()
            ),
        ),
        (
            "response (and the node's flow control)",
            uds::response_id(n).as_raw(),
            format!(
                "node `0x{:02X}` -> tester `0x{:02X}`",
                n.get(),
                uds::TESTER_ADDRESS
            ),
        ),
        (
            "functional request (single frames only)",
            uds::FUNCTIONAL_REQUEST_ID.as_raw(),
            format!(
                "tester `0x{:02X}` -> all (`0x{:02X}`)",
                uds::TESTER_ADDRESS,
                uds::FUNCTIONAL_ADDRESS
            ),
        ),
    ];
    for (what, id, dir) in rows {
        writeln!(s, "| {what} | `0x{id:08X}` | {dir} |").unwrap();
    }
    writeln!(
        s,
        "\nFor node id `nn` the ids are `0x18DAnnF1` and `0x18DAF1nn` (shown for the factory id \
         `0x{:02X}`). Timing: P2 server {} ms, P2* server {} ms (after the NRC 0x78 of a `2E` \
         the stability guard checks), S3 server {} ms. Requests up to {} bytes, responses up to {} \
         bytes, at most {} DIDs per `22`.",
        n.get(),
        uds::P2_SERVER_MS,
        uds::P2_STAR_SERVER_MS,
        uds::S3_SERVER_MS,
        uds::MAX_REQUEST_LEN,
        uds::MAX_RESPONSE_LEN,
        uds::MAX_DIDS_PER_READ
    )
    .unwrap();
    s
}

fn gen_dids() -> String {
    let mut s = String::from(
        "| DID | name | encoding | bytes | unit | access |\n| --- | --- | --- | --- | --- | --- |\n",
    );
    let row = |s: &mut String, d: u16, name: &str, e: Encoding, unit: &str, rw: bool| {
        let unit = if unit.is_empty() { "-" } else { unit };
        let access = if rw {
            "read; write (`2E`: extended session, unlocked)"
        } else {
            "read"
        };
        writeln!(
            s,
            "| `{d:04X}` | {name} | {} | {} | {unit} | {access} |",
            e.name(),
            e.len()
        )
        .unwrap();
    };
    for f in did::IDENTIFICATION {
        row(&mut s, f.did, f.name, f.encoding, f.unit, false);
    }
    for p in CATALOGUE {
        row(
            &mut s,
            uds::parameter_did(p.id),
            &format!("parameter `{}`", p.name),
            Encoding::of_param(p.ty),
            p.unit,
            p.access == Access::ReadWrite,
        );
    }
    for f in did::LIVE {
        row(&mut s, f.did, f.name, f.encoding, f.unit, false);
    }
    s
}

fn gen_nrcs() -> String {
    use proto::uds::Nrc;
    let rows: &[(Nrc, &str)] = &[
        (
            Nrc::ServiceNotSupported,
            "a service the node does not serve",
        ),
        (
            Nrc::SubFunctionNotSupported,
            "a sub-function the service does not have here (`10 02`, `11 02`, `3E 01`, ...)",
        ),
        (
            Nrc::IncorrectMessageLengthOrInvalidFormat,
            "wrong length; a `2E` record not the DID's length; more DIDs than allowed",
        ),
        (
            Nrc::ResponseTooLong,
            "a `22` answer longer than the response buffer",
        ),
        (
            Nrc::BusyRepeatRequest,
            "the request queue (a poll's worth) is full: nothing was done",
        ),
        (
            Nrc::ConditionsNotCorrect,
            "`11` while the rotor is not landed (a reset would drop it); `27 01` on a node without a provisioned key; a `2E` of a control parameter the stability guard refuses (the failing plant is in the audit log)",
        ),
        (
            Nrc::RequestSequenceError,
            "`27 02` without a seed to answer (each seed answers one `27 02`)",
        ),
        (
            Nrc::RequestOutOfRange,
            "no known DID in a `22`; a `2E` of a DID that is not writable, or a value the catalogue refuses (out of range, not finite, no such choice); a `28`/`85` record not served",
        ),
        (Nrc::SecurityAccessDenied, "`2E` while security is locked"),
        (
            Nrc::InvalidKey,
            "`27 02` with a wrong key (first and second in a row)",
        ),
        (
            Nrc::ExceedNumberOfAttempts,
            "`27 02`: the third wrong key in a row; the 10 s delay starts",
        ),
        (
            Nrc::RequiredTimeDelayNotExpired,
            "`27 01` within 10 s of a lockout or of power-up",
        ),
        (
            Nrc::GeneralProgrammingFailure,
            "the non-volatile store failed",
        ),
        (
            Nrc::RequestCorrectlyReceivedResponsePending,
            "a `2E` of a control parameter while the stability guard checks it (in the poll it is taken up, again every 2.5 s): its answer follows within P2*",
        ),
        (
            Nrc::ServiceNotSupportedInActiveSession,
            "`27`, `2E`, `28`, `85` in the default session",
        ),
    ];
    let mut s =
        String::from("| NRC | name | when | to functional requests |\n| --- | --- | --- | --- |\n");
    for (nrc, when) in rows {
        let code = *nrc as u8;
        let functional = if uds::suppressed_for_functional(code) {
            "not sent"
        } else {
            "sent"
        };
        writeln!(s, "| `{code:02X}` | {nrc:?} | {when} | {functional} |").unwrap();
    }
    s
}

fn gen_dtcs() -> String {
    use proto::uds::dtc::DTCS;
    let mut s = String::from(
        "| DTC | bytes | SPN | FMI | meaning | sets it | the test passes when |\n| --- | --- | --- | --- | --- | --- | --- |\n",
    );
    for d in DTCS {
        writeln!(
            s,
            "| {} | `{}` | {} | {} | {} | {} | {} |",
            d.display(),
            spaced(&d.bytes()),
            d.spn,
            d.fmi,
            d.name,
            d.sets,
            d.passes
        )
        .unwrap();
    }
    s
}

fn gen_dtc_status() -> String {
    use proto::uds::dtc::{self as d, STATUS_BITS};
    let mut s = String::from("| bit | mask | name |\n| --- | --- | --- |\n");
    for (bit, name) in STATUS_BITS.iter().enumerate() {
        writeln!(s, "| {bit} | `{:02X}` | {name} |", 1u8 << bit).unwrap();
    }
    writeln!(
        s,
        "\nStatus availability mask `{:02X}`. After a clear and at the first power-up: `{:02X}`. \
         Confirmed in the {}nd operation cycle with a failure; aged out after {} completed \
         cycles in a row without one. Snapshot records `{:02X}` (first failure) and `{:02X}` \
         (most recent), each the DIDs {} in that order; extended data records `{:02X}` \
         (occurrence counter: cycles with a failure) and `{:02X}` (aging counter), one byte each.",
        d::AVAILABILITY_MASK,
        d::STATUS_AFTER_CLEAR,
        d::CONFIRM_CYCLES,
        d::AGING_CYCLES,
        d::SNAPSHOT_FIRST,
        d::SNAPSHOT_LATEST,
        d::SNAPSHOT_DIDS
            .iter()
            .map(|x| format!("`{x:04X}`"))
            .collect::<Vec<_>>()
            .join(", "),
        d::EXT_OCCURRENCE,
        d::EXT_AGING,
    )
    .unwrap();
    s
}

fn gen_j1939() -> String {
    use controller::node::j1939::{NULL_ADDRESS, Name, PGN_ADDRESS_CLAIMED, PGN_REQUEST};
    let n = node_id().get();
    let name = Name::pump(n);
    let mut s = String::from("| field | bits | value |\n| --- | --- | --- |\n");
    let rows: [(&str, &str, u32); 9] = [
        ("identity number (the node id)", "0-20", name.identity),
        (
            "manufacturer code (none assigned yet)",
            "21-31",
            name.manufacturer.into(),
        ),
        ("ECU instance", "32-34", name.ecu_instance.into()),
        ("function instance", "35-39", name.function_instance.into()),
        ("function", "40-47", name.function.into()),
        ("vehicle system", "49-55", name.vehicle_system.into()),
        (
            "vehicle system instance",
            "56-59",
            name.vehicle_system_instance.into(),
        ),
        ("industry group", "60-62", name.industry_group.into()),
        (
            "arbitrary address capable",
            "63",
            name.arbitrary_address_capable.into(),
        ),
    ];
    for (field, bits, value) in rows {
        writeln!(s, "| {field} | {bits} | `0x{value:X}` |").unwrap();
    }
    let claim = 0x18EE_FF00 | u32::from(n);
    let bytes = spaced(&name.to_u64().to_le_bytes());
    writeln!(
        s,
        "\nNAME of node `0x{n:02X}`: `0x{:016X}`. Address Claimed (PGN {PGN_ADDRESS_CLAIMED}): \
         `{claim:08X}` with the NAME little-endian, `{bytes}`; Cannot Claim Address: \
         `18EEFF{NULL_ADDRESS:02X}`, the same data. A Request (PGN {PGN_REQUEST}) for it: \
         `18EAFFsa` (global) or `18EA{n:02X}sa` with data `00 EE 00`.",
        name.to_u64()
    )
    .unwrap();
    s
}

/// The node's J1939 frames of the DM family (DM1, DM2, ACK, TP.CM, TP.DT) as candump prints
/// them.
fn j1939_lines(frames: &[RawFrame]) -> Vec<String> {
    use proto::j1939::{J1939Id, PGN_ACK, PGN_DM1, PGN_DM2, PGN_TP_CM, PGN_TP_DT};
    frames
        .iter()
        .filter(|f| {
            let id = J1939Id::parse(raw_id(f));
            matches!(id.pgn, PGN_DM1 | PGN_DM2 | PGN_ACK | PGN_TP_CM | PGN_TP_DT)
        })
        .map(|f| {
            format!(
                "  vcan0  {:08X}   [{}]  {}",
                raw_id(f),
                f.data().len(),
                spaced(f.data())
            )
        })
        .collect()
}

impl Tester {
    /// Runs for `ms` with the rotor measured at `z`, returning what the node sent.
    fn run_ms(&mut self, ms: u64, z: f32) -> Vec<RawFrame> {
        self.bus.tx.clear();
        let mut sent = Vec::new();
        for _ in 0..ms * 10 {
            self.rt.step(Measurement::from_si(z, 0.0));
            self.node.poll(&mut self.bus, &mut self.bg, self.t_us);
            self.t_us += 100;
            sent.append(&mut self.bus.tx);
        }
        sent
    }

    /// Queues `op` (seq `seq`) signed with [`KEY`] and the freshness after the node's last.
    fn send_signed(&mut self, seq: u8, op: proto::Op) {
        let key = proto::auth::Key::from_bytes(KEY);
        let fresh = self.node.auth_freshness() + 1;
        let mut buf = [0u8; proto::auth::MAX_AUTH_REQUEST_LEN];
        let req = proto::Request { seq, op };
        let payload = proto::auth::encode_signed(&req, &key, node_id(), fresh, &mut buf).unwrap();
        let mut tx = isotp::Sender::<{ proto::auth::MAX_AUTH_REQUEST_LEN }>::new();
        tx.start(payload).unwrap();
        let mut out = [0u8; 8];
        let id = proto::ids::request_id(node_id()).as_raw();
        for _ in 0..4 {
            match tx.poll(self.t_us, &mut out).unwrap() {
                Some(n) => self
                    .bus
                    .rx
                    .push_back(RawFrame::new(ext(id), &out[..n]).unwrap()),
                None if tx.is_idle() => break,
                // The node asks for every consecutive frame at once.
                None => tx
                    .on_flow_control(isotp::FlowControl::CTS_ALL, self.t_us)
                    .unwrap(),
            }
        }
    }

    /// A signed `OpenSession` (token 0xD1A6), then 1.5 s without a keep-alive.
    fn open_session_and_time_out(&mut self) {
        let fresh = self.node.auth_freshness() + 1;
        let token = proto::U32Le(0xD1A6);
        self.send_signed(1, proto::Op::OpenSession { token });
        self.steps(15_000);
        assert_eq!(self.node.auth_freshness(), fresh, "the session was opened");
    }

    /// SecurityAccess level 1 in the extended session, after the power-up delay.
    fn unlock(&mut self) {
        let phys = uds::physical_request_id(node_id()).as_raw();
        self.steps(100_001); // the 10 s delay from power-up
        assert_eq!(self.request(phys, &[0x10, 0x03]).unwrap()[0], 0x50);
        let seed = self.request(phys, &[0x27, 0x01]).unwrap();
        let key = proto::auth::Key::from_bytes(KEY);
        let answer = proto::auth::security_access_key(&key, node_id(), &seed[2..]);
        let mut req = vec![0x27, 0x02];
        req.extend_from_slice(&answer);
        assert_eq!(self.request(phys, &req).unwrap(), [0x67, 0x02]);
    }

    fn j1939_request(&mut self, pgn: u32, da: u8) {
        use proto::j1939::{PGN_REQUEST, encode_request, id};
        let f = RawFrame::new(ext(id(6, PGN_REQUEST, da, 0xF9)), &encode_request(pgn)).unwrap();
        self.bus.rx.push_back(f);
    }
}

fn gen_j1939_dm() -> String {
    use controller::node::j1939::dm::{DM1_AFTER_CLAIM_US, DM1_CHANGE_MIN_US, DM1_PERIOD_US};
    use proto::j1939::{self as j, PGN_DM1, PGN_DM2, PGN_DM11, id};
    let n = node_id().get();
    let mut s = String::from(
        "| message | PGN | CAN id (node `0x80`) | sent |\n| --- | --- | --- | --- |\n",
    );
    let rows = [
        (
            "DM1 active DTCs",
            PGN_DM1,
            id(j::PRIORITY_DIAGNOSTIC, PGN_DM1, j::GLOBAL_ADDRESS, n),
            format!(
                "every {} ms from {} ms after the claim; at once on a change of state (at most \
                 once per {} ms); on request",
                DM1_PERIOD_US / 1000,
                DM1_AFTER_CLAIM_US / 1000,
                DM1_CHANGE_MIN_US / 1000
            ),
        ),
        (
            "DM2 previously active DTCs",
            PGN_DM2,
            id(j::PRIORITY_DIAGNOSTIC, PGN_DM2, j::GLOBAL_ADDRESS, n),
            "on request".to_owned(),
        ),
        (
            "Acknowledgment (to DM11, or NACK of a request)",
            j::PGN_ACK,
            id(j::PRIORITY_DIAGNOSTIC, j::PGN_ACK, j::GLOBAL_ADDRESS, n),
            "answering a DM11 request; a NACK to a request to the node's address for a PGN it \
             does not serve"
                .to_owned(),
        ),
        (
            "TP.CM_BAM",
            j::PGN_TP_CM,
            id(j::PRIORITY_TRANSPORT, j::PGN_TP_CM, j::GLOBAL_ADDRESS, n),
            "announces a DM1/DM2 of two or more DTCs".to_owned(),
        ),
        (
            "TP.DT",
            j::PGN_TP_DT,
            id(j::PRIORITY_TRANSPORT, j::PGN_TP_DT, j::GLOBAL_ADDRESS, n),
            format!(
                "its packets, {} ms apart (J1939-21: {}-{} ms)",
                j::BAM_PACKET_INTERVAL_MIN_US / 1000,
                j::BAM_PACKET_INTERVAL_MIN_US / 1000,
                j::BAM_PACKET_INTERVAL_MAX_US / 1000
            ),
        ),
    ];
    for (name, pgn, raw, when) in rows {
        writeln!(s, "| {name} | {pgn} (`{pgn:05X}`) | `{raw:08X}` | {when} |").unwrap();
    }

    let block = |s: &mut String, title: &str, lines: &[String]| {
        writeln!(s, "\n{title}:\n\n```\n{}\n```", lines.join("\n")).unwrap();
    };
    // The empty DM1 at power-up.
    let mut t = Tester::new();
    let sent = t.run_ms(300, 0.0);
    block(
        &mut s,
        "The empty DM1 (no active DTC), 250 ms after the claim",
        &j1939_lines(&sent),
    );
    // One DTC: the comm timeout.
    t.open_session_and_time_out();
    let sent = t.run_ms(1_000, 0.0);
    let lines = j1939_lines(&sent);
    block(
        &mut s,
        "One active DTC (the comm timeout U1100-87, SPN 520198 FMI 9, occurrence 1; amber lamp `04`)",
        &lines[..1],
    );
    // Two DTCs: add a touchdown; the rotor back at the centre, the clearance fault stays.
    let mut sent = t.run_ms(3, 0.29e-3);
    sent.extend(t.run_ms(400, 0.0));
    block(
        &mut s,
        "Two active DTCs (the touchdown P1A11-00 added) through BAM: TP.CM_BAM (10 bytes, 2 \
         packets, PGN 65226), then the TP.DT packets",
        &j1939_lines(&sent),
    );
    // DM2 after the faults are cleared through the project protocol and the session reopened.
    let fresh = t.node.auth_freshness() + 1;
    t.send_signed(2, proto::Op::ClearFaults);
    t.run_ms(50, 0.0);
    assert_eq!(t.node.auth_freshness(), fresh, "the faults were cleared");
    t.j1939_request(PGN_DM2, n);
    let sent = t.run_ms(400, 0.0);
    let dm2: Vec<String> = j1939_lines(&sent)
        .into_iter()
        .filter(|l| !l.contains(&format!("{:08X}", id(6, PGN_DM1, 0xFF, n))))
        .collect();
    block(
        &mut s,
        &format!(
            "DM2 after a ClearFaults, on a Request `{:08X}` `{}`: the touchdown DTC, no longer \
             active (the comm timeout's stays active until a host session passes its test)",
            id(6, j::PGN_REQUEST, n, 0xF9),
            spaced(&j::encode_request(PGN_DM2))
        ),
        &dm2,
    );

    // DM11: the policy, each case run.
    writeln!(
        s,
        "\nDM11 (Request `{:08X}` `{}`), answered from the node's address to the global address, \
         the requester's address in byte 5:\n\n| condition | answer | data |\n| --- | --- | --- |",
        id(6, j::PGN_REQUEST, n, 0xF9),
        spaced(&j::encode_request(PGN_DM11))
    )
    .unwrap();
    // (condition, landed, node holds a key, SecurityAccess unlocked)
    let cases: [(&str, bool, bool, bool); 4] = [
        ("rotor levitating", false, true, false),
        ("landed, SecurityAccess locked", true, true, false),
        (
            "landed, no key provisioned (nothing unlocks)",
            true,
            false,
            false,
        ),
        ("landed, SecurityAccess unlocked", true, true, true),
    ];
    for (cond, landed, keyed, unlocked) in cases {
        let mut t = if keyed {
            Tester::new()
        } else {
            Tester::unkeyed()
        };
        if landed {
            t.bg.land().unwrap();
            t.steps(20_000);
        } else {
            assert_eq!(
                t.rt.controller().bearing_state(),
                proto::BearingState::Levitating
            );
        }
        if unlocked {
            t.unlock();
        }
        t.j1939_request(PGN_DM11, n);
        let sent = t.run_ms(5, 0.0);
        let ack = sent
            .iter()
            .find(|f| j::J1939Id::parse(raw_id(f)).pgn == j::PGN_ACK)
            .expect("DM11 answered");
        let a = j::Ack::decode(ack.data()).unwrap();
        writeln!(s, "| {cond} | {:?} | `{}` |", a.control, spaced(ack.data())).unwrap();
    }
    s
}

fn sections() -> Vec<(&'static str, String)> {
    vec![
        ("j1939", gen_j1939()),
        ("j1939-dm", gen_j1939_dm()),
        ("addressing", gen_addressing()),
        ("dids", gen_dids()),
        ("dtcs", gen_dtcs()),
        ("dtc-status", gen_dtc_status()),
        ("nrcs", gen_nrcs()),
        ("examples", gen_examples()),
    ]
}

#[test]
fn diagnostics_doc_matches_code() {
    generated_doc::check_or_update(
        std::path::Path::new(DOC),
        &sections(),
        "cargo test -p controller --test diagnostics_doc",
    );
}

/// The examples show the node's real answers: each answer parses, and an NRC example's
/// title names its code.
#[test]
fn examples_answers_parse() {
    let phys = uds::physical_request_id(node_id()).as_raw();
    for ex in EXAMPLES
        .iter()
        .filter(|e| !e.functional && e.setup.is_empty() && !e.landed && !e.comm_timeout)
    {
        let mut t = Tester::new();
        let answer = t.request(phys, ex.request).expect("answered");
        match uds::parse_response(&answer).unwrap() {
            uds::Response::Negative { nrc, .. } => {
                assert!(
                    ex.title.contains(&format!("NRC 0x{nrc:02X}")),
                    "{}",
                    ex.title
                )
            }
            uds::Response::Positive { service, .. } => assert_eq!(service, ex.request[0]),
        }
    }
}
