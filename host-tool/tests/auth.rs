//! host-tool signing writes for a node with a key, through the in-memory bus and the real
//! node: the right key succeeds (multi-frame requests), no key and a wrong key are refused
//! with the node's typed errors and change nothing, a freshness value another host used is
//! recovered from, and reads need no key.

use std::time::Duration;

use host_tool::client::Client;
use host_tool::commands::params::{self, Reads, Writes};
use host_tool::error::Error;
use proto::NodeId;
use proto::auth::Key;

mod support;

use support::Loopback;

fn key() -> Key {
    Key::from_bytes(*b"host-tool test k")
}

fn keyed_client(client_key: Option<Key>) -> Client<Loopback> {
    let mut bus = Loopback::new();
    bus.node = controller::node::Node::new(NodeId::DEFAULT, Default::default());
    bus.node.set_security_key(Some(key()));
    Client::new(bus, NodeId::DEFAULT, Duration::from_secs(2)).with_key(client_key)
}

fn g_ob(c: &mut Client<Loopback>) -> f64 {
    let reads = Reads::new(&["g_ob".into()]).unwrap();
    params::get(c, &reads).unwrap()[0].value.as_f64().unwrap()
}

fn set_g_ob(c: &mut Client<Loopback>, v: &str) -> host_tool::Result<()> {
    params::set(c, &Writes::one("g_ob", v)?).map(drop)
}

#[test]
fn the_right_key_signs_every_write() {
    let mut c = keyed_client(Some(key()));
    for v in ["0.3", "0.4", "0.5"] {
        set_g_ob(&mut c, v).unwrap();
    }
    assert!((g_ob(&mut c) - 0.5).abs() < 1e-6);
    // Three writes, three freshness values, each above the last.
    assert_eq!(c.bus_mut().node.auth_freshness(), 3);
    let counted = c.bus_mut().node.auth_counters();
    assert_eq!((counted.bad_mac, counted.stale), (0, 0));
}

#[test]
fn no_key_is_refused_with_what_to_do_and_changes_nothing() {
    let mut c = keyed_client(None);
    let e = set_g_ob(&mut c, "0.3").unwrap_err();
    assert!(matches!(e, Error::Refused { .. }), "{e}");
    let msg = e.to_string();
    assert!(
        msg.contains("not authenticated") && msg.contains("--key-file"),
        "{msg}"
    );
    assert!(
        (g_ob(&mut c) - 0.7).abs() < 1e-6,
        "reads work, g_ob unchanged"
    );
}

#[test]
fn a_wrong_key_is_a_bad_mac() {
    let mut c = keyed_client(Some(Key::from_bytes([0; 16])));
    let e = set_g_ob(&mut c, "0.3").unwrap_err();
    assert!(e.to_string().contains("not this node's"), "{e}");
    assert_eq!(c.bus_mut().node.auth_counters().bad_mac, 1);
    assert!((g_ob(&mut c) - 0.7).abs() < 1e-6);
}

#[test]
fn another_hosts_writes_in_between_are_recovered_from() {
    let mut c = keyed_client(Some(key()));
    set_g_ob(&mut c, "0.3").unwrap();
    // A second host with the same key writes twice: this client's next value is now stale.
    let bus = std::mem::take(c.bus_mut());
    let mut other = Client::new(bus, NodeId::DEFAULT, Duration::from_secs(2)).with_key(Some(key()));
    set_g_ob(&mut other, "0.4").unwrap();
    set_g_ob(&mut other, "0.45").unwrap();
    *c.bus_mut() = std::mem::take(other.bus_mut());
    set_g_ob(&mut c, "0.6").unwrap();
    assert!((g_ob(&mut c) - 0.6).abs() < 1e-6);
    assert_eq!(
        c.bus_mut().node.auth_counters().stale,
        1,
        "one stale try, then re-read"
    );
}
