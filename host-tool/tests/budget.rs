//! The bus budget from the host's side, against the real node in memory: `set` refuses a
//! telemetry setting over the node's budget before sending (with the load the node would
//! compute), the node refuses it too when host-tool's check is bypassed, and `info` reports
//! the load against the node's bus.

use host_tool::commands::params::Writes;
use host_tool::commands::{info, params};
use host_tool::error::Error;
use proto::catalogue::id;
use proto::ids::{Kind, classify};
use proto::{Op, Raw, Value};
use socketcan::EmbeddedFrame;

mod support;

use support::{Dir, Loopback, client};

/// The `Set` requests the node received (signed, so each starts with an ISO-TP first frame:
/// PCI and length, seq, op 2 = Set; a single frame would be PCI, seq, op).
fn sets(lb: &Loopback) -> usize {
    lb.log
        .iter()
        .filter(|l| l.dir == Dir::ToNode && !l.lost)
        .filter(|l| classify(l.frame.id()).is_some_and(|a| a.kind == Kind::Request))
        .filter(|l| match l.frame.data() {
            [pci, _, _, op, ..] if pci >> 4 == 1 => *op == 2,
            [pci, _, op, ..] if pci >> 4 == 0 => *op == 2,
            _ => false,
        })
        .count()
}

fn set(
    c: &mut host_tool::client::Client<Loopback>,
    args: &[&str],
) -> host_tool::Result<Vec<params::ValueReport>> {
    let args: Vec<String> = args.iter().map(|s| s.to_string()).collect();
    params::set(c, &Writes::parse(&args)?)
}

#[test]
fn decimation_1_at_500_kbits_is_refused_before_sending_with_the_load() {
    let mut c = client();
    let e = set(&mut c, &["telemetry_decimation", "1"]).unwrap_err();
    let Error::OverBudget { by, refusal, .. } = &e else {
        panic!("{e:?}")
    };
    assert!(by.contains("host-tool's check"), "{by}");
    assert_eq!(refusal.load_permille.0, 4804);
    let text = e.to_string();
    assert!(text.contains("480.4 %") && text.contains("30 %"), "{text}");
    assert_eq!(e.exit().code(), 3);
    assert_eq!(sets(c.bus_mut()), 0, "nothing was sent");
    assert_eq!(c.bus_mut().node.config().telemetry_decimation, 100);
}

#[test]
fn the_node_refuses_it_too_with_the_same_load() {
    let mut c = client();
    c.info().unwrap();
    let e = c
        .request(
            Op::Set {
                id: id::TELEMETRY_DECIMATION,
                raw: Raw::from_bits(1),
            },
            "set telemetry_decimation = 1",
        )
        .unwrap_err();
    let Error::OverBudget { by, refusal, .. } = &e else {
        panic!("{e:?}")
    };
    assert_eq!(by, "node 128");
    assert_eq!(refusal.load_permille.0, 4804);
    assert!(e.to_string().contains("480.4 %"), "{e}");
    assert_eq!(c.bus_mut().node.config().telemetry_decimation, 100);
}

#[test]
fn the_default_setting_is_accepted_and_within_budget() {
    let mut c = client();
    let r = info::info(&mut c).unwrap();
    assert!(r.bus.within_budget);
    assert_eq!((r.bus.load_permille, r.bus.bus_bitrate_kbps), (52, 500));
    assert!(
        r.bus.human().contains("within the budget"),
        "{}",
        r.bus.human()
    );
    let written = set(&mut c, &["telemetry_decimation", "100"]).unwrap();
    assert_eq!(written[0].value, serde_json::json!(100));
    assert_eq!(sets(c.bus_mut()), 1);
}

#[test]
fn several_writes_are_checked_in_order_and_names_select_channels() {
    let mut c = client();
    // 1 kHz of z, i and d_hat at 500 kbit/s: 48 % worst case; at 1 Mbit/s 24 %.
    let e = set(
        &mut c,
        &["telemetry_decimation=10", "telemetry_channels=z,i,d_hat"],
    )
    .unwrap_err();
    assert!(matches!(e, Error::OverBudget { .. }), "{e}");
    assert!(e.to_string().contains("telemetry_decimation = 10"), "{e}");
    assert_eq!(sets(c.bus_mut()), 0);
    let written = set(
        &mut c,
        &[
            "bus_bitrate=1000",
            "telemetry_channels=z,i,d_hat",
            "telemetry_decimation=10",
        ],
    )
    .unwrap();
    assert_eq!(written.len(), 3);
    let cfg = *c.bus_mut().node.config();
    assert_eq!(cfg.telemetry_channels.0, 0b10_0011);
    assert_eq!((cfg.telemetry_decimation, cfg.bus_bitrate_kbps), (10, 1000));
    let r = info::info(&mut c).unwrap();
    assert_eq!((r.bus.load_permille, r.bus.within_budget), (242, true));
    // Lowering the bitrate now would put the stream over: refused before sending.
    let e = set(&mut c, &["bus_bitrate", "500"]).unwrap_err();
    assert!(matches!(e, Error::OverBudget { .. }), "{e}");
    assert_eq!(c.bus_mut().node.config().bus_bitrate_kbps, 1000);
    // An unknown channel name is a usage error that lists the valid ones.
    let e = set(&mut c, &["telemetry_channels", "z,dhat"]).unwrap_err();
    assert_eq!(e.exit().code(), 2, "{e}");
    assert!(
        e.to_string().contains("z, i, u, d1, d2, d_hat, status"),
        "{e}"
    );
    assert_eq!(
        Value::U32(c.bus_mut().node.config().telemetry_channels.0),
        Value::U32(0b10_0011)
    );
}
