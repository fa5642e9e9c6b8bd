//! `docs/protocol.md` against the code: the tables and byte examples between
//! `<!-- BEGIN GENERATED: name -->` and `<!-- END GENERATED: name -->` are generated here and
//! must match the document exactly. `UPDATE_SPEC=1 cargo test -p proto --test spec` rewrites
//! them after a deliberate change.

use std::fmt::Write as _;

use generated_doc::spaced;

use embedded_can::{Frame, Id};
use proto::catalogue::{CATALOGUE, id};
use proto::codec::{self, MAX_RESPONSE_LEN};
use proto::ids::{self, HOST_ADDRESS};
use proto::isotp::{FlowControl, Sender};
use proto::telemetry::{ChannelMask, TelemetryFrame, bus_load, frame_bits, min_decimation};
use proto::*;

const DOC: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../docs/protocol.md");

fn node() -> NodeId {
    NodeId::DEFAULT
}

fn hex(data: &[u8]) -> String {
    data.iter().map(|b| format!("{b:02X}")).collect()
}

fn id_of(f: &RawFrame) -> u32 {
    match f.id() {
        Id::Extended(e) => e.as_raw(),
        Id::Standard(s) => s.as_raw() as u32,
    }
}

/// `cansend` argument and `candump` line of a frame.
fn cansend(f: &RawFrame) -> String {
    format!("cansend vcan0 {:08X}#{}", id_of(f), hex(f.data()))
}

fn candump(f: &RawFrame) -> String {
    format!(
        "  vcan0  {:08X}   [{}]  {}",
        id_of(f),
        f.data().len(),
        spaced(f.data())
    )
}

/// The key the examples' writes are signed with (docs/security.md: every node has its own;
/// this one exists only here).
const EXAMPLE_KEY: [u8; 16] = *b"example key 0x80";

/// The frames of request `seq`: one single frame for a read; for a write, the request signed
/// with [`EXAMPLE_KEY`] and the freshness value `seq`, as ISO-TP first and consecutive frames
/// (what a host sends, unpadded).
fn request(seq: u8, op: Op) -> Vec<RawFrame> {
    let req = Request { seq, op };
    if !proto::auth::needs_auth(&op) {
        return vec![codec::request_frame(node(), &req).unwrap()];
    }
    let key = proto::auth::Key::from_bytes(EXAMPLE_KEY);
    let mut buf = [0u8; proto::auth::MAX_AUTH_REQUEST_LEN];
    let payload = proto::auth::encode_signed(&req, &key, node(), u32::from(seq), &mut buf).unwrap();
    isotp_frames(ids::request_id(node()), payload, false)
}

/// `payload` as ISO-TP frames on `id` (flow control "all frames, no gap" granted), padded to
/// 8 bytes as the node pads what it sends, or not, as a host's `cansend` lines are.
fn isotp_frames(id: embedded_can::ExtendedId, payload: &[u8], padded: bool) -> Vec<RawFrame> {
    let mut tx = Sender::<{ MAX_RESPONSE_LEN }>::new();
    tx.start(payload).unwrap();
    let mut out = [0u8; 8];
    let mut frames = Vec::new();
    for t in 0..100 {
        match tx.poll(t, &mut out).unwrap() {
            Some(n) => {
                let data = if padded {
                    proto::frame::pad(&mut out, n)
                } else {
                    &out[..n]
                };
                frames.push(RawFrame::new(Id::Extended(id), data).unwrap());
            }
            None if tx.is_idle() => break,
            None => tx.on_flow_control(FlowControl::CTS_ALL, t).unwrap(),
        }
    }
    frames
}

/// The frames of a response, as the node sends them (flow control answered by the host).
fn response_frames(seq: u8, reply: Reply<'_>) -> Vec<RawFrame> {
    let mut buf = [0u8; MAX_RESPONSE_LEN];
    let bytes = codec::encode_response(&Response { seq, reply }, &mut buf).unwrap();
    isotp_frames(ids::response_id(node()), bytes, true)
}

fn flow_control_frame() -> RawFrame {
    let mut out = [0u8; 8];
    let n = FlowControl::CTS_ALL.encode(&mut out);
    RawFrame::new(Id::Extended(ids::request_id(node())), &out[..n]).unwrap()
}

/// The node's flow control for a multi-frame request (padded, as everything it sends).
fn node_flow_control_frame() -> RawFrame {
    let mut out = [0u8; 8];
    let n = FlowControl::CTS_ALL.encode(&mut out);
    RawFrame::new(
        Id::Extended(ids::response_id(node())),
        proto::frame::pad(&mut out, n),
    )
    .unwrap()
}

fn example(out: &mut String, title: &str, req: Vec<RawFrame>, resp: &[RawFrame]) {
    writeln!(out, "{title}:\n\n```sh").unwrap();
    writeln!(out, "{}", cansend(&req[0])).unwrap();
    if req.len() > 1 {
        writeln!(
            out,
            "# the node's flow control, then the rest of the signed request:"
        )
        .unwrap();
        writeln!(out, "{}", candump(&node_flow_control_frame())).unwrap();
        for f in &req[1..] {
            writeln!(out, "{}", cansend(f)).unwrap();
        }
    }
    if resp.len() > 1 {
        writeln!(
            out,
            "# candump vcan0 shows the first frame, the host's flow control, then the rest:"
        )
        .unwrap();
        writeln!(out, "{}", candump(&resp[0])).unwrap();
        writeln!(out, "{}", candump(&flow_control_frame())).unwrap();
        for f in &resp[1..] {
            writeln!(out, "{}", candump(f)).unwrap();
        }
    } else {
        writeln!(out, "# candump vcan0 shows the response:").unwrap();
        writeln!(out, "{}", candump(&resp[0])).unwrap();
    }
    writeln!(out, "```\n").unwrap();
}

fn gen_examples() -> String {
    let mut s = String::new();
    let g_ob = proto::catalogue::by_id(id::G_OB).unwrap();
    example(
        &mut s,
        &format!("Get `g_ob` (seq 1), factory default {}", g_ob.default),
        request(1, Op::Get { id: id::G_OB }),
        &response_frames(
            1,
            Reply::Value {
                id: id::G_OB,
                raw: g_ob.default.to_raw(),
            },
        ),
    );
    let v = Value::F32(0.5).to_raw();
    example(
        &mut s,
        "Set `g_ob` = 0.5 (seq 2; 0.5f32 = 0x3F000000); the reply carries the value now in force",
        request(
            2,
            Op::Set {
                id: id::G_OB,
                raw: v,
            },
        ),
        &response_frames(
            2,
            Reply::Value {
                id: id::G_OB,
                raw: v,
            },
        ),
    );
    example(
        &mut s,
        "Set `g_ob` = 1.5 (seq 3): refused with `OutOfRange`, nothing changes",
        request(
            3,
            Op::Set {
                id: id::G_OB,
                raw: Value::F32(1.5).to_raw(),
            },
        ),
        &response_frames(3, Reply::Error(ErrorCode::OutOfRange)),
    );
    example(
        &mut s,
        "Set `g_ob` = NaN (seq 4; 0x7FC00000): refused with `NotFinite`",
        request(
            4,
            Op::Set {
                id: id::G_OB,
                raw: Value::F32(f32::NAN).to_raw(),
            },
        ),
        &response_frames(4, Reply::Error(ErrorCode::NotFinite)),
    );
    example(
        &mut s,
        "Mode `pid` (seq 5)",
        request(5, Op::SetMode(Mode::Pid)),
        &response_frames(
            5,
            Reply::Value {
                id: id::MODE,
                raw: Value::Enum(0).to_raw(),
            },
        ),
    );
    let info = InfoReply {
        protocol_version: PROTOCOL_VERSION,
        schema_hash: U32Le(SCHEMA_HASH),
        firmware: [0, 1, 0],
        node_id: node().get(),
        param_count: CATALOGUE.len() as u8,
        uptime_s: U32Le(42),
        state: NodeState::new(Mode::Cdob, 0),
        auth_refused: U32Le(3),
    };
    example(
        &mut s,
        &format!(
            "Info (seq 6), a multi-frame response: protocol {PROTOCOL_VERSION}, schema hash 0x{SCHEMA_HASH:08X}, firmware 0.1.0, {} parameters, uptime 42 s, 3 writes refused by authentication",
            CATALOGUE.len()
        ),
        request(6, Op::Info),
        &response_frames(6, Reply::Info(info)),
    );
    let token = U32Le(0x1234_5678);
    let terms = Reply::Session(SessionReply {
        timeout_ms: U32Le(proto::catalogue::defaults::COMM_TIMEOUT_MS),
    });
    example(
        &mut s,
        "Open a session (seq 7) with the token 0x12345678; the reply carries its timeout, 1000 ms",
        request(7, Op::OpenSession { token }),
        &response_frames(7, terms),
    );
    example(
        &mut s,
        "Keep it alive (seq 8), every 250 ms at that timeout",
        request(8, Op::KeepAlive { token }),
        &response_frames(8, terms),
    );
    example(
        &mut s,
        "A second host opens a session (seq 9, token 0xCAFEF00D): refused with `SessionBusy`",
        request(
            9,
            Op::OpenSession {
                token: U32Le(0xCAFE_F00D),
            },
        ),
        &response_frames(9, Reply::Error(ErrorCode::SessionBusy)),
    );
    example(
        &mut s,
        "Close the session (seq 10)",
        request(10, Op::CloseSession { token }),
        &response_frames(10, Reply::Done),
    );
    capture_examples(&mut s);
    budget_example(&mut s);
    s
}

/// A telemetry setting over the bus budget, refused with its load.
fn budget_example(s: &mut String) {
    use proto::catalogue::defaults;
    use proto::telemetry::{BusBudget, Traffic};
    let budget = BusBudget {
        bitrate_kbps: defaults::BUS_BITRATE,
        budget_pct: defaults::BUS_BUDGET_PCT,
    };
    let refusal = budget
        .check(Traffic {
            decimation: 1,
            channels: ChannelMask(defaults::TELEMETRY_CHANNELS),
            heartbeat_ms: defaults::HEARTBEAT_MS,
        })
        .unwrap_err();
    example(
        s,
        &format!(
            "Set `telemetry_decimation` = 1 (seq 14) with every channel, at the default {} kbit/s and budget {} %: refused with `BudgetExceeded`, the load it would give ({} per-mille, 0x{:04X}), the budget and the bitrate; nothing changes",
            defaults::BUS_BITRATE,
            defaults::BUS_BUDGET_PCT,
            refusal.load_permille.0,
            refusal.load_permille.0
        ),
        request(
            14,
            Op::Set {
                id: id::TELEMETRY_DECIMATION,
                raw: Value::U32(1).to_raw(),
            },
        ),
        &response_frames(14, Reply::BudgetExceeded(refusal)),
    );
}

fn capture_examples(s: &mut String) {
    use proto::capture::{
        CHUNK_SAMPLES, CaptureChunk, CaptureState, CaptureStatus, SIGNALS, STEP_BYTES, Signal,
        Trigger,
    };
    let level = Signal::DHat.code(0.05) as u16;
    let armed = CaptureStatus {
        state: CaptureState::Armed,
        length: U16Le(2048),
        pre: U16Le(0),
        recorded: U16Le(0),
        first_counter: U32Le(0),
        gap_at: U16Le(CaptureStatus::NO_GAP),
        lost: U16Le(0),
        gaps: 0,
    };
    example(
        s,
        &format!(
            "Arm a capture (seq 11) on |d_hat| > 50 mV (level {level} codes of 100 µV = 0x{level:04X}) with 20 % before the trigger (`host-tool capture --trigger 'd_hat>0.05' --pre 20%`); the reply is its status, armed, 2048 steps long"
        ),
        request(
            11,
            Op::CaptureArm {
                trigger: Trigger::AbsDHat {
                    level: U16Le(level),
                },
                pre_percent: 20,
            },
        ),
        &response_frames(11, Reply::Capture(armed)),
    );
    let done = CaptureStatus {
        state: CaptureState::Done,
        pre: U16Le(409),
        recorded: U16Le(2048),
        first_counter: U32Le(2_995_911),
        ..armed
    };
    example(
        s,
        "Its status once done (seq 12): 409 steps before the trigger, sample 0 is step 2995911, no gap (`gap_at` 0xFFFF)",
        request(12, Op::CaptureStatus),
        &response_frames(12, Reply::Capture(done)),
    );
    let step = [1.5e-6, 0.012, -0.0304, 0.0125, 0.0061, 0.0082];
    let mut bytes = Vec::new();
    for k in 0..CHUNK_SAMPLES {
        let mut codes = [0; SIGNALS];
        for ((code, sig), v) in codes.iter_mut().zip(Signal::ALL).zip(step) {
            *code = sig.code(v * (1.0 + k as f32 / 8.0));
        }
        bytes.extend_from_slice(&proto::capture::encode_step(codes));
    }
    let names: Vec<_> = Signal::ALL
        .iter()
        .map(|s| format!("{} ({:e} {})", s.name(), s.lsb(), s.unit()))
        .collect();
    example(
        s,
        &format!(
            "Read its first {CHUNK_SAMPLES} steps (seq 13, index 0): the steps are bytes (varint length {}, then {STEP_BYTES} per step: {SIGNALS} codes, i16 LE, {}); step 0 here is z = 1.5 µm, i = 12 mA, u = -30.4 mV, d1 = 12.5 mV, d2 = 6.1 mV, d_hat = 8.2 mV",
            bytes.len(),
            names.join(", ")
        ),
        request(13, Op::CaptureRead { index: U16Le(0) }),
        &response_frames(
            13,
            Reply::CaptureChunk(CaptureChunk {
                index: U16Le(0),
                samples: &bytes,
            }),
        ),
    );
}

/// The guarded-tuning requests (docs/tuning.md): an example verdict and audit record, encoded.
fn gen_tuning_examples() -> String {
    use proto::tune::{AuditRecord, Change, CommitReply, GuardCheck, GuardVerdict, Outcome};
    let mut s = String::new();
    let f = |v: f32| Raw::from_bits(v.to_bits());
    example(
        &mut s,
        "Stage `g_ob` = 0.5 (seq 11): one staged",
        request(
            11,
            Op::Stage {
                id: id::G_OB,
                raw: Value::F32(0.5).to_raw(),
            },
        ),
        &response_frames(11, Reply::Staged(1)),
    );
    example(
        &mut s,
        "`host-tool set-model` stages the five `model_*` in turn and commits them together; \
         here its second, `model_kxz` = 69557 N/m (seq 15), the second staged",
        request(
            15,
            Op::Stage {
                id: id::MODEL_KXZ,
                raw: Value::F32(69_557.0).to_raw(),
            },
        ),
        &response_frames(15, Reply::Staged(2)),
    );
    let refused = GuardVerdict {
        plant: 4,
        check: GuardCheck::PoleRadius,
        value: f(1.0072),
        limit: f(0.9999),
    };
    example(
        &mut s,
        "Commit with a 2 s watch (seq 12), refused by the guard: plant 4 (`minus100um_0.4A`), \
         check 0 (pole radius), an example radius 1.0072 against the limit 0.9999",
        request(
            12,
            Op::Commit {
                watch_ms: U16Le(2000),
                force: false,
            },
        ),
        &response_frames(12, Reply::GuardRefused(refused)),
    );
    let passed = GuardVerdict {
        plant: 4,
        value: f(0.9931),
        ..refused
    };
    example(
        &mut s,
        "Commit with a 2 s watch (seq 13) of a set that passes: audit record 1, `Watching` \
         (outcome 1), the worst plant's pole radius (an example 0.9931)",
        request(
            13,
            Op::Commit {
                watch_ms: U16Le(2000),
                force: false,
            },
        ),
        &response_frames(
            13,
            Reply::Committed(CommitReply {
                audit: U16Le(1),
                outcome: Outcome::Watching,
                verdict: passed,
            }),
        ),
    );
    let mut changes = [Change::default(); proto::tune::MAX_STAGED];
    changes[0] = Change {
        id: id::G_OB,
        raw: Value::F32(0.5).to_raw(),
    };
    example(
        &mut s,
        "Read the newest audit record (seq 14): record 1, asked at 12.000 s, kept at 14.001 s \
         (`Applied`, outcome 0), worst window 1.2x the level before, 2000 ms watch, one change",
        request(14, Op::ReadAudit { back: 0 }),
        &response_frames(
            14,
            Reply::Audit(AuditRecord {
                number: U16Le(1),
                at_ms: U32Le(12_000),
                decided_ms: U32Le(14_001),
                outcome: Outcome::Applied,
                verdict: passed,
                ratio: f(1.2),
                faults: U16Le(0),
                watch_ms: U16Le(2000),
                count: 1,
                changes,
            }),
        ),
    );
    s
}

fn gen_ids() -> String {
    let n = node();
    let mut s = String::from(
        "| frame | id for node 0x80 | priority | PGN | DLC |\n| --- | --- | --- | --- | --- |\n",
    );
    let rows: Vec<(String, u32, usize)> = vec![
        (
            "request (host 0xF9 -> node, ISO-TP)".into(),
            ids::request_id(n).as_raw(),
            0,
        ),
        (
            "response (node -> host 0xF9, ISO-TP)".into(),
            ids::response_id(n).as_raw(),
            8,
        ),
        (
            "heartbeat".into(),
            ids::heartbeat_id(n).as_raw(),
            Heartbeat::LEN,
        ),
        (
            "fault event".into(),
            ids::fault_event_id(n).as_raw(),
            FaultEvent::LEN,
        ),
    ]
    .into_iter()
    .chain(TelemetryFrame::ALL.iter().map(|&f| {
        let names: Vec<_> = f.channels().iter().map(|c| c.name()).collect();
        (
            format!("telemetry `{}` ({})", f.name(), names.join(", ")),
            ids::telemetry_id(n, f).as_raw(),
            f.payload_len(),
        )
    }))
    .collect();
    for (name, raw, dlc) in rows {
        let pgn = (raw >> 8) & 0xFFFF;
        let pgn = if (pgn >> 8) as u8 == ids::PF_PROPRIETARY_A {
            0xEF00
        } else {
            pgn
        };
        let dlc = match dlc {
            0 => "1-8".to_string(),
            8 => "8".to_string(),
            n => format!("{n}, sent as 8"),
        };
        writeln!(
            s,
            "| {name} | `0x{raw:08X}` | {} | `0x{pgn:04X}` | {dlc} |",
            raw >> 26
        )
        .unwrap();
    }
    writeln!(
        s,
        "\nThe host's source address is `0x{HOST_ADDRESS:02X}`; node ids are `0..={}`.",
        NodeId::MAX
    )
    .unwrap();
    s
}

fn gen_catalogue() -> String {
    let mut s = String::from(
        "| key | name | type | unit | min | max | default | access | saved | doc |\n| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |\n",
    );
    for p in CATALOGUE {
        let ty = match p.ty {
            ParamType::F32 => "f32".to_string(),
            ParamType::U32 => "u32".to_string(),
            ParamType::Bool => "bool".to_string(),
            ParamType::Enum => format!("enum {}", p.choices.join("/")),
        };
        let access = if p.access == Access::ReadOnly {
            "RO"
        } else {
            "RW"
        };
        let (min, max, def) = if p.access == Access::ReadOnly {
            ("".into(), "".into(), "".into())
        } else {
            (p.min.to_string(), p.max.to_string(), p.default.to_string())
        };
        writeln!(
            s,
            "| `0x{:02X}` | `{}` | {ty} | {} | {min} | {max} | {def} | {access} | {} | {} |",
            p.id.0,
            p.name,
            p.unit,
            if p.persisted { "yes" } else { "no" },
            p.doc
        )
        .unwrap();
    }
    s
}

fn gen_errors() -> String {
    let codes = ErrorCode::ALL;
    let mut s = String::from("| code | name | meaning |\n| --- | --- | --- |\n");
    for c in codes {
        let mut buf = [0u8; 8];
        let b = codec::encode_response(
            &Response {
                seq: 0,
                reply: Reply::Error(c),
            },
            &mut buf,
        )
        .unwrap();
        writeln!(s, "| `0x{:02X}` | `{c:?}` | {c} |", b[2]).unwrap();
    }
    s
}

fn gen_bus_load() -> String {
    let mut s = String::from(
        "| decimation | rate | channels | frames/s | load at 500 kbit/s | load at 1 Mbit/s | default budget (30 % of 500 kbit/s) |\n| --- | --- | --- | --- | --- | --- | --- |\n",
    );
    let budget = proto::telemetry::BusBudget {
        bitrate_kbps: proto::catalogue::defaults::BUS_BITRATE,
        budget_pct: proto::catalogue::defaults::BUS_BUDGET_PCT,
    };
    assert_eq!(budget.budget_pct, 30, "the header names the default");
    let hb = proto::catalogue::defaults::HEARTBEAT_MS;
    let all = ChannelMask::ALL;
    let zi = ChannelMask(0b11); // z and i: the `measured` frame alone, one frame a pair
    let z = ChannelMask(1);
    let mut rows = vec![(100, all), (20, zi), (10, zi), (10, all)];
    // The fastest configurations that keep a 1 Mbit/s bus below 80 % in the worst case.
    for m in [all, zi, z] {
        if let Some(d) = min_decimation(m, hb, 1_000_000, 0.8) {
            rows.push((d, m));
        }
    }
    rows.push((1, z));
    for (d, m) in rows {
        let b = bus_load(d, m, hb);
        let (n5, w5) = b.load(500_000);
        let (n1, w1) = b.load(1_000_000);
        let names: Vec<_> = m.iter().map(|c| c.name()).collect();
        let verdict = match budget.check(proto::telemetry::Traffic {
            decimation: d,
            channels: m,
            heartbeat_ms: hb,
        }) {
            Ok(load) => format!("accepted ({load} per-mille)"),
            Err(r) => format!("refused ({} per-mille)", r.load_permille.0),
        };
        writeln!(
            s,
            "| {d} | {:.0} Hz | {} | {:.0} | {:.1} % - {:.1} % | {:.1} % - {:.1} % | {verdict} |",
            10_000.0 / d as f32,
            names.join(", "),
            b.frames_per_s,
            n5 * 100.0,
            w5 * 100.0,
            n1 * 100.0,
            w1 * 100.0
        )
        .unwrap();
    }
    let (n, w) = frame_bits(true, 8);
    let (sn, sw) = frame_bits(false, 8);
    writeln!(
        s,
        "\nWith a {hb} ms heartbeat. An extended 8-byte frame is {n} bits, {w} with worst-case stuffing (a standard one: {sn} / {sw}); loads are given nominal - worst case."
    )
    .unwrap();
    s
}

fn gen_telemetry() -> String {
    use proto::telemetry::{
        CODE_MAX, FAULTS_NOT_AVAILABLE, FieldKind, NOT_AVAILABLE, STATE_NOT_AVAILABLE,
    };
    let mut s = String::from(
        "| frame | bits | field | type | factor | offset | unit | range |\n| --- | --- | --- | --- | --- | --- | --- | --- |\n",
    );
    for f in TelemetryFrame::ALL {
        let mut id = format!(
            "`{}` `0x{:04X}`",
            f.name(),
            (ids::telemetry_id(node(), f).as_raw() >> 8) & 0xFFFF
        );
        for field in f.fields() {
            let name = match field.slot(f) {
                Some(slot) => format!("{}_{}", field.name, slot as u8),
                None => field.name.to_string(),
            };
            let bits = format!("{}-{}", field.start, field.start + field.bits - 1);
            let (ty, factor, unit, range) = match field.kind {
                FieldKind::Counter => (
                    format!("u{}", field.bits),
                    "1".to_string(),
                    "-".to_string(),
                    format!("pair number mod {}, +1 per pair", 1u32 << field.bits),
                ),
                FieldKind::Value(c, _) => {
                    let lim = f64::from(CODE_MAX) * c.per_lsb_f64();
                    let range = if c.code_offset() != 0 {
                        format!(
                            "ADC code - {}: -{CODE_MAX}..={CODE_MAX} (ADC code 0 sent as 1)",
                            c.code_offset()
                        )
                    } else {
                        format!("{:.3}..={lim:.3}, saturating at ±{CODE_MAX}", -lim)
                    };
                    (
                        format!("i{}", field.bits),
                        format!("{:e}", c.per_lsb_f64()),
                        c.unit().to_string(),
                        range,
                    )
                }
                FieldKind::State => (
                    "u8".to_string(),
                    "1".to_string(),
                    "-".to_string(),
                    format!(
                        "mode and flags, as in the heartbeat; 0x{STATE_NOT_AVAILABLE:02X} if `status` is not selected"
                    ),
                ),
                FieldKind::Faults(_) => (
                    format!("u{}", field.bits),
                    "1".to_string(),
                    "-".to_string(),
                    format!(
                        "controller fault bits 0-5; 0x{FAULTS_NOT_AVAILABLE:02X} if not available"
                    ),
                ),
            };
            writeln!(
                s,
                "| {id} | {bits} | `{name}` | {ty} | {factor} | 0 | {unit} | {range} |"
            )
            .unwrap();
            id.clear();
        }
    }
    writeln!(
        s,
        "\n`{NOT_AVAILABLE}` (`0x{:03X}`) in a value field: not available (channel not selected, not finite, or no sample).",
        NOT_AVAILABLE as u16 & 0xFFF
    )
    .unwrap();
    s
}

/// Two samples of all channels as the node sends them, with the candump lines.
fn gen_telemetry_example() -> String {
    use proto::telemetry::Slot;
    let st = NodeState::new(
        Mode::Cdob,
        NodeState::FLAG_LEVITATING_STABLE | NodeState::FLAG_SESSION,
    );
    let pair = 0x2Au8; // samples 84 and 85: steps 8400 and 8500 at decimation 100
    let z = [12.3e-6, 11.9e-6].map(|v| Channel::Displacement.encode(v));
    let i = [0.2051, 0.2066].map(|v| Channel::CoilCurrent.encode(v));
    let values = [
        (0.2104f32, 0.0123f32, 0.0131f32, 0.0125f32),
        (0.2098, -0.0042, -0.0038, -0.0041),
    ];
    let est = |slot: Slot| {
        let (u, d1, d2, dh) = values[slot as usize];
        Broadcast::Estimates(Estimates {
            slot,
            counter: pair,
            u: Channel::Command.encode(u),
            d1: Channel::D1.encode(d1),
            d2: Channel::D2.encode(d2),
            d_hat: Channel::DHat.encode(dh),
            state: st,
        })
    };
    let measured = Broadcast::Measured(Measured {
        counter: pair & 0x0F,
        z,
        i,
        faults: [0, 0],
    });
    let mut s = format!(
        "Pair 0x{pair:02X} (samples {} and {}) of all channels, CDOB, levitating and stable, in a session: z = 12.3 µm then 11.9 µm, i = 0.2051 A then 0.2066 A, u = 0.2104 V then 0.2098 V, d1/d2/d_hat = 12.3/13.1/12.5 mV then -4.2/-3.8/-4.1 mV, no faults. The first sample's estimates go out when it is taken, the rest with the second:\n\n```text\n",
        2 * u32::from(pair),
        2 * u32::from(pair) + 1
    );
    for msg in [est(Slot::First), measured, est(Slot::Second)] {
        let f: RawFrame = codec::broadcast_frame(node(), &msg).unwrap();
        writeln!(s, "{}", candump(&f)).unwrap();
    }
    s.push_str("```\n");
    s
}

/// The identification's requests (docs/sysid.md): a start and a finished status, encoded.
fn gen_sysid_examples() -> String {
    use proto::sysid::{SysidAbort, SysidPhase, SysidStatus, amplitude_code, freq_code};
    let mut s = String::new();
    let f = |v: f32| Raw::from_bits(v.to_bits());
    let settling = SysidStatus {
        phase: SysidPhase::Settling,
        abort: SysidAbort::None,
        freq_hz: f(100.0),
        amplitude_v: f(0.02),
        periods: 21,
        measured: U32Le(0),
        steps: U32Le(2100),
        ..SysidStatus::default()
    };
    example(
        &mut s,
        "Start at 100 Hz (1000 units of 0.1 Hz = 0x03E8), 20 mV (200 units of 100 µV = 0x00C8),          21 whole periods (seq 11); the reply is the status, settling, 2100 steps to correlate",
        request(
            11,
            Op::SysidStart {
                freq: freq_code(100.0).unwrap(),
                amplitude: amplitude_code(0.02).unwrap(),
                periods: 21,
            },
        ),
        &response_frames(11, Reply::Sysid(settling)),
    );
    let done = SysidStatus {
        phase: SysidPhase::Done,
        measured: U32Le(2100),
        i_re: f(0.0178),
        i_im: f(-0.0015),
        z_re: f(-1.30e-5),
        z_im: f(1.0e-6),
        u_re: f(0.0181),
        u_im: f(0.0002),
        ..settling
    };
    example(
        &mut s,
        "Its status once done (seq 12): the phasors of i (A), z (m) and u (V), f32 each",
        request(12, Op::SysidStatus),
        &response_frames(12, Reply::Sysid(done)),
    );
    example(
        &mut s,
        "A frequency beyond 0.45 fs refused (seq 13, 4600 Hz): nothing changed",
        request(
            13,
            Op::SysidStart {
                freq: freq_code(4600.0).unwrap(),
                amplitude: amplitude_code(0.02).unwrap(),
                periods: 10,
            },
        ),
        &response_frames(13, Reply::Error(proto::ErrorCode::BeyondNyquist)),
    );
    s
}

fn sections() -> Vec<(&'static str, String)> {
    vec![
        ("ids", gen_ids()),
        ("catalogue", gen_catalogue()),
        ("errors", gen_errors()),
        ("examples", gen_examples()),
        ("tuning-examples", gen_tuning_examples()),
        ("sysid-examples", gen_sysid_examples()),
        ("bus-load", gen_bus_load()),
        ("telemetry", gen_telemetry()),
        ("telemetry-example", gen_telemetry_example()),
    ]
}

#[test]
fn spec_matches_code() {
    generated_doc::check_or_update(
        std::path::Path::new(DOC),
        &sections(),
        "cargo test -p proto --test spec",
    );
}

/// The byte examples decode back to what they claim (a second, independent check of the
/// exact bytes the spec shows for `cansend`): each request's lines are reassembled, a signed
/// one's trailer verifies under the examples' key with its seq as freshness, and encoding the
/// decoded request again gives the same lines.
#[test]
fn spec_cansend_lines_decode() {
    let doc = std::fs::read_to_string(DOC).expect("docs/protocol.md");
    let key = proto::auth::Key::from_bytes(EXAMPLE_KEY);
    let (mut seen, mut signed) = (0, 0);
    let mut rx = proto::isotp::Receiver::<{ proto::auth::MAX_AUTH_REQUEST_LEN }>::new();
    let mut lines = Vec::new();
    for line in doc.lines().filter(|l| l.starts_with("cansend vcan0 ")) {
        let arg = line.trim_start_matches("cansend vcan0 ");
        let (id, data) = arg.split_once('#').unwrap();
        assert_eq!(
            u32::from_str_radix(id, 16).unwrap(),
            ids::request_id(node()).as_raw()
        );
        let data: Vec<u8> = (0..data.len())
            .step_by(2)
            .map(|i| u8::from_str_radix(&data[i..i + 2], 16).unwrap())
            .collect();
        lines.push(line.to_owned());
        let payload = match rx
            .on_frame(&data, 0)
            .unwrap_or_else(|e| panic!("{line}: {e}"))
        {
            proto::isotp::RxEvent::Complete(p) => p.to_vec(),
            _ => continue,
        };
        let (bytes, trailer) = proto::auth::split_payload(&payload).unwrap();
        let req = codec::decode_request(bytes).unwrap_or_else(|e| panic!("{line}: {e}"));
        assert_eq!(
            trailer.is_some(),
            proto::auth::needs_auth(&req.op),
            "{line}"
        );
        if let Some(t) = trailer {
            assert!(t.verifies(&key, node(), bytes), "{line}");
            assert_eq!(t.freshness, u32::from(req.seq), "{line}");
            signed += 1;
        }
        let again: Vec<String> = request(req.seq, req.op).iter().map(cansend).collect();
        assert_eq!(again, lines);
        lines.clear();
        seen += 1;
    }
    assert!(
        lines.is_empty(),
        "an incomplete request at the end: {lines:?}"
    );
    assert!(seen >= 5, "the spec should show cansend examples");
    assert!(signed >= 5, "the spec should show signed writes");
}
