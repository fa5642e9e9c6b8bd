//! host-tool's library against the real `controller::node::Node` and `controller::Controller`
//! through an in-memory bus: every request kind, the refusals, backup/restore validation, and
//! the DBC against the node's telemetry frames. Runs without SocketCAN (the vcan tests in
//! `tests/` cover the same over real sockets).

use std::collections::VecDeque;
use std::time::{Duration, Instant, SystemTime};

use host_tool::client::{Answer, Client};
use host_tool::commands::params::{Reads, Writes};
use host_tool::commands::{faults, info, params, tune};
use host_tool::dbc::decode_signal;
use host_tool::error::Error;
use host_tool::session::{HostSession, Stream};
use host_tool::transport::{Bus, Received, TransportError};
use proto::ids::{Kind, classify};
use proto::{Channel, NodeId, Op, ParamId, Raw};
use socketcan::{CanFrame, EmbeddedFrame};

mod support;

use support::{Loopback, client};

fn g_ob(c: &mut Client<Loopback>) -> f64 {
    let reads = Reads::new(&["g_ob".into()]).unwrap();
    params::get(c, &reads).unwrap()[0].value.as_f64().unwrap()
}

/// `set NAME VALUE` through the library: checked against this build's catalogue, then the
/// node's, then written.
fn set(c: &mut Client<Loopback>, name: &str, value: &str) -> host_tool::Result<()> {
    params::set(c, &Writes::one(name, value)?).map(drop)
}

#[test]
fn info_lists_the_whole_catalogue_and_bus_load() {
    let mut c = client();
    let r = info::info(&mut c).unwrap();
    assert_eq!(r.protocol_version, proto::PROTOCOL_VERSION);
    assert_eq!(r.schema_hash, format!("{:08x}", proto::SCHEMA_HASH));
    assert_eq!(usize::from(r.param_count), proto::CATALOGUE.len());
    assert!(r.bus.frames_per_s > 0.0 && r.bus.load.len() == 2);
    let p = params::params(&mut c).unwrap();
    let names: Vec<&str> = p.params.iter().map(|r| r.param.name.as_str()).collect();
    let expected: Vec<&str> = proto::CATALOGUE.iter().map(|s| s.name).collect();
    assert_eq!(
        names, expected,
        "the catalogue read over the bus is proto's"
    );
}

#[test]
fn set_get_and_refusals_change_nothing() {
    let mut c = client();
    set(&mut c, "g_ob", "0.3").unwrap();
    assert!((g_ob(&mut c) - 0.3).abs() < 1e-6);
    for bad in ["1.5", "nan", "-inf"] {
        let e = set(&mut c, "g_ob", bad).unwrap_err();
        assert!(matches!(e, Error::OutOfRange(_)), "{bad}: {e}");
        assert!(e.to_string().contains("0 ..= 1"), "{e}");
    }
    assert!(matches!(
        set(&mut c, "uptime_s", "1").unwrap_err(),
        Error::ReadOnly { .. }
    ));
    assert!(matches!(
        set(&mut c, "no_such", "1").unwrap_err(),
        Error::UnknownParameter { .. }
    ));
    // The node's own check, bypassing host-tool's: an out-of-range raw value is refused.
    let id = ParamId(proto::catalogue::id::G_OB.0);
    let e = c
        .request(
            Op::Set {
                id,
                raw: Raw::from_bits(1.5f32.to_bits()),
            },
            "raw set",
        )
        .unwrap_err();
    assert!(matches!(e, Error::Refused { .. }), "{e}");
    let e = c
        .request(
            Op::Set {
                id,
                raw: Raw::from_bits(f32::NAN.to_bits()),
            },
            "raw set",
        )
        .unwrap_err();
    assert!(e.to_string().contains("not finite"), "{e}");
    assert!(
        (g_ob(&mut c) - 0.3).abs() < 1e-6,
        "refused writes changed g_ob"
    );
    assert!(
        (f64::from(c.bus_mut().in_force().params().g_ob) - 0.3).abs() < 1e-6,
        "the controller runs the new g_ob"
    );
}

#[test]
fn mode_save_load_defaults_and_faults() {
    let mut c = client();
    let r = tune::mode(
        &mut c,
        proto::Mode::Pid,
        &tune::TuneOptions {
            writes: Writes::one("mode", "pid").unwrap(),
            watch_s: 0.0,
            force: false,
            audit_log: None,
        },
    )
    .unwrap();
    assert_eq!(r.outcome, "applied");
    assert_eq!(c.bus_mut().in_force().params().mode, controller::Mode::Pid);
    set(&mut c, "g_ob", "0.25").unwrap();
    assert_eq!(c.request(Op::Save, "save").unwrap(), Answer::Done);
    set(&mut c, "g_ob", "0.9").unwrap();
    assert_eq!(c.request(Op::Load, "load").unwrap(), Answer::Done);
    assert!(
        (g_ob(&mut c) - 0.25).abs() < 1e-6,
        "load restored the saved g_ob"
    );
    assert_eq!(c.request(Op::Defaults, "defaults").unwrap(), Answer::Done);
    assert!((g_ob(&mut c) - f64::from(proto::catalogue::defaults::G_OB)).abs() < 1e-6);
    let f = faults::faults(&mut c, true).unwrap();
    assert!(f.cleared);
}

#[test]
fn restore_validates_everything_before_writing() {
    let mut c = client();
    let dir = std::env::temp_dir().join(format!("host-tool-loopback-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("backup.toml");
    set(&mut c, "g_ob", "0.4").unwrap();
    let b = params::backup(&mut c, &file).unwrap();
    assert!(b.parameters.contains_key("g_ob") && !b.parameters.contains_key("uptime_s"));

    // One good change and three bad entries: nothing at all may be written.
    let text = std::fs::read_to_string(&file).unwrap();
    assert!(
        text.contains("tau_a = 0.0003\n"),
        "f32 values are written in their shortest form: {text}"
    );
    let bad = text
        .replace("g_ob = 0.4", "g_ob = 0.8\nwarp_drive = 3\nuptime_s = 4")
        .replace("tau_a = 0.0003", "tau_a = 5.0");
    let bad_file = dir.join("bad.toml");
    std::fs::write(&bad_file, bad).unwrap();
    let e = params::Restore::read(&bad_file).unwrap_err();
    let msg = e.to_string();
    assert!(matches!(e, Error::BadFile { .. }), "{msg}");
    assert!(
        msg.contains("warp_drive") && msg.contains("tau_a") && msg.contains("read-only"),
        "{msg}"
    );
    assert!(
        (g_ob(&mut c) - 0.4).abs() < 1e-6,
        "a refused restore wrote g_ob"
    );

    // The same file as JSON, valid: applied.
    set(&mut c, "g_ob", "0.1").unwrap();
    let doc = params::read_backup(&file).unwrap();
    let json = dir.join("backup.json");
    std::fs::write(&json, serde_json::to_string(&doc).unwrap()).unwrap();
    params::restore(&mut c, &params::Restore::read(&json).unwrap()).unwrap();
    assert!((g_ob(&mut c) - 0.4).abs() < 1e-6);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn dbc_decodes_the_nodes_telemetry() {
    let mut c = client();
    // The node streams only inside a host session: every channel at 100 Hz.
    let stream = Stream {
        decimation: 100,
        channels: proto::ChannelMask::ALL.0,
    };
    let _session = HostSession::open(&mut c, Some(stream)).expect("session opens");
    // Off centre (+100 and -148 codes), so every channel carries a value that is not zero
    // and a wrong factor or bit position shows.
    c.bus_mut().held_at = controller::Measurement {
        z_code: controller::units::AdcCode::new(2148).unwrap(),
        i_code: controller::units::AdcCode::new(1900).unwrap(),
    };
    for _ in 0..50 {
        c.bus_mut().advance();
    }
    let db = host_tool::schema::database();
    let frames = c.bus_mut().sent_by_node.clone();
    let (mut checked, mut values, mut nonzero) = (0, 0, 0);
    for f in &frames {
        let Some(addr) = classify(f.id()) else {
            continue;
        };
        let Kind::Telemetry(_) = addr.kind else {
            continue;
        };
        let socketcan::Id::Extended(id) = f.id() else {
            unreachable!()
        };
        // J1939: the DBC's message is the one with this frame's PGN, whatever the source.
        let msg = db
            .messages
            .iter()
            .find(|m| m.id >> 8 == id.as_raw() >> 8)
            .expect("telemetry PGN in the DBC");
        assert_eq!(usize::from(msg.dlc), f.data().len());
        let (_, b) = proto::codec::decode_broadcast(f).unwrap();
        let signal = |name: &str| {
            let s = msg.signals.iter().find(|s| s.name == name).unwrap();
            decode_signal(s, f.data()).unwrap()
        };
        assert_eq!(signal("counter"), f64::from(b.pair_counter().unwrap().0));
        // Every value field the frame carries, by the sample's slot (`z_0`, `u_1`, ...).
        for part in b.parts().into_iter().flatten() {
            for c in Channel::VALUES {
                let name = format!("{}_{}", c.name(), part.slot as u8);
                if !msg.signals.iter().any(|s| s.name == name) {
                    continue;
                }
                let got = signal(&name);
                nonzero += usize::from(part.values[c as usize].is_some_and(|v| v != 0.0));
                match part.values[c as usize] {
                    Some(v) => assert!(
                        (got - f64::from(v)).abs() <= 1e-6 * f64::from(v).abs() + 1e-12,
                        "{name}: {got} vs {v}"
                    ),
                    None => assert_eq!(got, -2048.0 * c.per_lsb_f64()),
                }
                values += 1;
            }
        }
        checked += 1;
    }
    // 50 ms at the default 100 Hz: 5 samples, three frames a pair.
    assert!(checked >= 6, "only {checked} telemetry frames in 50 ms");
    assert!(values >= 5 * 6, "only {values} values checked");
    assert!(
        nonzero >= 5 * 3,
        "only {nonzero} values not zero: the scales are untested"
    );
}
/// A bus where a node of another protocol version answers every request with its `Info`.
struct OtherProtocol {
    pending: VecDeque<CanFrame>,
}

impl Bus for OtherProtocol {
    fn iface(&self) -> &str {
        "fake"
    }
    fn send(&mut self, frame: &CanFrame, _timeout: Duration) -> Result<(), TransportError> {
        let req: proto::Request = postcard::from_bytes(&frame.data()[1..]).expect("a request");
        let info = proto::InfoReply {
            protocol_version: 9,
            schema_hash: proto::U32Le(0xDEAD_BEEF),
            firmware: [9, 9, 9],
            node_id: NodeId::DEFAULT.get(),
            param_count: 1,
            uptime_s: proto::U32Le(1),
            state: proto::NodeState(0),
            auth_refused: proto::U32Le(0),
        };
        let resp = proto::Response {
            seq: req.seq,
            reply: proto::Reply::Info(info),
        };
        let bytes = postcard::to_allocvec(&resp).unwrap();
        self.pending.extend(support::response_frames(&bytes));
        Ok(())
    }
    fn recv_until(&mut self, _deadline: Instant) -> Result<Option<Received>, TransportError> {
        Ok(self.pending.pop_front().map(|frame| Received {
            frame,
            time: SystemTime::now(),
        }))
    }
}

#[test]
fn a_node_of_another_protocol_is_refused_naming_both_versions() {
    let mut c = Client::new(
        OtherProtocol {
            pending: VecDeque::new(),
        },
        NodeId::DEFAULT,
        Duration::from_millis(100),
    );
    let e = info::info(&mut c).unwrap_err();
    assert!(
        matches!(
            e,
            Error::ProtocolMismatch {
                node_version: 9,
                ..
            }
        ),
        "{e}"
    );
    let msg = e.to_string();
    assert!(
        msg.contains("version 9") && msg.contains(&format!("version {}", proto::PROTOCOL_VERSION)),
        "{msg}"
    );
    assert_eq!(e.exit(), host_tool::Exit::Protocol);
}

/// A bus on which nobody answers.
struct Silent;

impl Bus for Silent {
    fn iface(&self) -> &str {
        "vcan9"
    }
    fn send(&mut self, _frame: &CanFrame, _timeout: Duration) -> Result<(), TransportError> {
        Ok(())
    }
    fn recv_until(&mut self, deadline: Instant) -> Result<Option<Received>, TransportError> {
        std::thread::sleep(deadline.saturating_duration_since(Instant::now()));
        Ok(None)
    }
}

#[test]
fn a_silent_node_is_reported_after_the_timeout() {
    let mut c = Client::new(Silent, NodeId::DEFAULT, Duration::from_millis(50));
    let t0 = Instant::now();
    let e = info::info(&mut c).unwrap_err();
    assert!(t0.elapsed() >= Duration::from_millis(50));
    assert!(matches!(e, Error::Silent { .. }), "{e}");
    let msg = e.to_string();
    assert!(
        msg.contains("did not answer") && msg.contains("vcan9") && msg.contains("0.050 s"),
        "{msg}"
    );
    assert_eq!(e.exit(), host_tool::Exit::Silent);
}

#[test]
fn a_second_session_is_refused_until_the_first_closes() {
    let mut c = client();
    let first = HostSession::open(&mut c, None).expect("session opens");
    assert_eq!(
        first.period(),
        Duration::from_millis(250),
        "at the 1 s default"
    );
    match HostSession::open(&mut c, None) {
        Err(Error::Refused { reason, .. }) => {
            assert_eq!(reason, proto::ErrorCode::SessionBusy.to_string())
        }
        other => panic!("a second session: {other:?}"),
    }
    first.close(&mut c).expect("closes");
    let second = HostSession::open(&mut c, None).expect("free again after the close");
    second.close(&mut c).unwrap();
}

#[test]
fn enable_and_land_report_the_bearing_state_and_refusals_exit_3() {
    use host_tool::commands::bearing;
    let mut c = client();
    // a levitating node: enable is a no-op, land starts a landing
    assert_eq!(bearing::enable(&mut c).unwrap().bearing_state, "levitating");
    assert_eq!(bearing::land(&mut c).unwrap().bearing_state, "landing");
    let e = bearing::enable(&mut c).unwrap_err();
    assert!(
        matches!(e, Error::Refused { .. }) && e.to_string().contains("bearing"),
        "{e}"
    );
    assert_eq!(e.exit(), host_tool::exit::Exit::Refused);
    assert_eq!(
        c.bus_mut().in_force().bearing_state(),
        controller::BearingState::Landing,
        "the refusal changed nothing"
    );
    // the loopback's rotor stays at the centre, so the landing fails its tracking check and
    // the coil goes off with LIFTOFF latched: enable is then refused until the faults clear
    for _ in 0..300 {
        c.bus_mut().advance();
    }
    assert_eq!(bearing::land(&mut c).unwrap().bearing_state, "landed");
    let e = bearing::enable(&mut c).unwrap_err();
    assert!(e.to_string().contains("fault"), "{e}");
    faults::faults(&mut c, true).unwrap();
    assert_eq!(bearing::enable(&mut c).unwrap().bearing_state, "lift_off");
}
