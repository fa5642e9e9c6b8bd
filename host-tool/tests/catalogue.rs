//! Which catalogue host-tool uses, and what a `get` or `set` costs on the bus: with a node of
//! this build's schema, the compiled-in catalogue (no `Describe` at all); with a node of
//! another schema, its catalogue read once, checked against its hash, cached by hash and
//! taken from the cache next time; a damaged cache file is ignored with a warning.

mod support;

use std::time::Duration;

use host_tool::catalogue_cache::CatalogueCache;
use host_tool::client::Client;
use host_tool::commands::params::{self, Reads, Writes};
use host_tool::error::Error;
use host_tool::node_catalogue::CatalogueSource;
use proto::{NodeId, Op, Reply, Response};
use support::{Loopback, OtherNode, client, describes, scratch};

fn names(list: &[&str]) -> Reads {
    Reads::new(&list.iter().map(|s| s.to_string()).collect::<Vec<_>>()).unwrap()
}

/// Frames of an ISO-TP message of `len` bytes: a single frame, or a first frame and
/// consecutive frames of 7 bytes after its 6.
fn frames_of(len: usize) -> usize {
    if len <= 7 {
        1
    } else {
        1 + (len - 6).div_ceil(7)
    }
}

/// Length of the node's encoded `Info` answer (the only multi-frame answer a `get` needs).
fn info_len(c: &mut Client<Loopback>) -> usize {
    let info = c.info().unwrap();
    let mut buf = [0u8; proto::codec::MAX_RESPONSE_LEN];
    proto::codec::encode_response(
        &Response {
            seq: 0,
            reply: Reply::Info(info),
        },
        &mut buf,
    )
    .unwrap()
    .len()
}

#[test]
fn a_get_with_this_builds_schema_costs_info_and_one_get_per_name() {
    let mut probe = client();
    let info_frames = frames_of(info_len(&mut probe));
    // Info: the request, the answer, and the host's one flow control when it is multi-frame.
    let info_cost = 1 + info_frames + usize::from(info_frames > 1);
    // Get: a single-frame request and a single-frame answer.
    let get_cost = 2;

    for list in [&["kp"][..], &["kp", "ki", "kd"]] {
        let mut c = client();
        let values = params::get(&mut c, &names(list)).unwrap();
        let got: Vec<&str> = values.iter().map(|v| v.name.as_str()).collect();
        assert_eq!(got, list, "values in the order asked");
        let lb = c.bus_mut();
        let frames = lb.conversation().len();
        assert_eq!(
            frames,
            info_cost + get_cost * list.len(),
            "get {list:?}: {frames} frames"
        );
        assert_eq!(
            describes(&lb.requests()),
            0,
            "no Describe with this build's schema"
        );
        assert_eq!(c.node_catalogue().unwrap().source, CatalogueSource::BuiltIn);
    }
    // A set: Info, the node's freshness read once (a Get), and a signed Set per value: its
    // first frame, the node's flow control, two consecutive frames and the answer.
    let mut c = client();
    params::set(&mut c, &Writes::parse(&["kp=2100".into()]).unwrap()).unwrap();
    assert_eq!(c.bus_mut().conversation().len(), info_cost + get_cost + 5);
    assert_eq!(c.bus_mut().in_force().params().kp, 2100.0);
}

#[test]
fn values_come_back_in_the_order_given_and_writes_apply_in_order() {
    let mut c = client();
    let writes = Writes::parse(&["kd=0.0012".into(), "kp=2100".into(), "mode=pid".into()]).unwrap();
    let written = params::set(&mut c, &writes).unwrap();
    let order: Vec<&str> = written.iter().map(|v| v.name.as_str()).collect();
    assert_eq!(order, ["kd", "kp", "mode"]);
    let sets: Vec<u8> = c
        .bus_mut()
        .requests()
        .iter()
        .filter_map(|r| match r.op {
            Op::Set { id, .. } => Some(id.0),
            _ => None,
        })
        .collect();
    use proto::catalogue::id;
    assert_eq!(
        sets,
        [id::KD.0, id::KP.0, id::MODE.0],
        "sent in the order given"
    );
    let p = c.bus_mut().in_force().params();
    assert_eq!(
        (p.kd, p.kp, p.mode),
        (0.0012, 2100.0, controller::Mode::Pid)
    );
    let read = params::get(&mut c, &names(&["mode", "kp", "kd"])).unwrap();
    let shown: Vec<String> = read.iter().map(|v| v.value.to_string()).collect();
    assert_eq!(shown, ["\"pid\"", "2100.0", "0.0012"]);
}

fn other_client(node: OtherNode, cache: &CatalogueCache) -> Client<OtherNode> {
    Client::new(node, NodeId::DEFAULT, Duration::from_millis(200))
        .with_catalogue_cache(cache.clone())
}

#[test]
fn another_schema_is_read_once_then_taken_from_the_cache() {
    let dir = scratch("catalogue-cache");
    let cache = CatalogueCache::at(&dir);
    let node = OtherNode::new();
    let (hash, count) = (node.hash, node.entries.len());
    assert_ne!(hash, proto::SCHEMA_HASH);

    // First contact: the whole catalogue is read and cached under the node's hash.
    let mut c = other_client(node, &cache);
    let v = params::get(&mut c, &names(&["kp"])).unwrap();
    assert_eq!(v[0].value, 2050.0);
    let file = dir.join(format!("{hash:08x}.json"));
    assert_eq!(
        c.node_catalogue().unwrap().source,
        CatalogueSource::Read {
            cached_to: Some(file.clone())
        }
    );
    assert_eq!(describes(&c.bus_mut().received), count);

    // Next time: from the cache, not one Describe.
    let mut c = other_client(OtherNode::new(), &cache);
    params::get(&mut c, &names(&["kp", "g_ob"])).unwrap();
    assert_eq!(describes(&c.bus_mut().received), 0);
    assert_eq!(
        c.node_catalogue().unwrap().source,
        CatalogueSource::Cached(file.clone())
    );
    // The node's catalogue is the one that counts: its narrower g_ob range refuses 0.95 (which
    // this build would allow) before anything is sent; its wider kp range allows 150000.
    let e = params::set(&mut c, &Writes::one("g_ob", "0.95").unwrap()).unwrap_err();
    assert!(
        matches!(e, Error::OutOfRange(_)) && e.to_string().contains("0 ..= 0.9"),
        "{e}"
    );
    assert!(
        !c.bus_mut()
            .received
            .iter()
            .any(|r| matches!(r.op, Op::Set { .. })),
        "a value the node's catalogue refuses was sent"
    );
    // `params` lists the node's whole catalogue, the entry this build does not know included.
    let all = params::params(&mut c).unwrap();
    assert_eq!(all.params.len(), count);
    assert!(all.params.iter().any(|r| r.param.name == "notch_hz"));

    // A damaged file: ignored with a warning, read again, and replaced by a good one.
    std::fs::write(&file, "{ \"format\": 1, \"params\": [").unwrap();
    let mut c = other_client(OtherNode::new(), &cache);
    params::get(&mut c, &names(&["kp"])).unwrap();
    let nc = c.node_catalogue().unwrap().clone();
    assert!(
        matches!(nc.source, CatalogueSource::Read { .. }),
        "{:?}",
        nc.source
    );
    assert_eq!(nc.warnings.len(), 1, "{:?}", nc.warnings);
    assert!(nc.warnings[0].contains("ignoring the cached catalogue"));
    assert_eq!(describes(&c.bus_mut().received), count);
    assert_eq!(
        cache.load(hash).unwrap().map(|c| c.params.len()),
        Some(count)
    );

    // A valid file whose content was edited (kp's range widened): its hash gives it away.
    let text = std::fs::read_to_string(&file).unwrap();
    let widened = text.replacen(
        &format!("\"max_bits\": {}", 200_000.0f32.to_bits()),
        &format!("\"max_bits\": {}", 1.0e9f32.to_bits()),
        1,
    );
    assert_ne!(widened, text);
    std::fs::write(&file, widened).unwrap();
    let mut c = other_client(OtherNode::new(), &cache);
    params::get(&mut c, &names(&["kp"])).unwrap();
    let nc = c.node_catalogue().unwrap().clone();
    assert!(nc.warnings[0].contains("hash to"), "{:?}", nc.warnings);
    assert_eq!(describes(&c.bus_mut().received), count);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_catalogue_that_does_not_explain_the_nodes_hash_is_a_protocol_mismatch() {
    let dir = scratch("catalogue-lie");
    let cache = CatalogueCache::at(&dir);
    let mut node = OtherNode::new();
    node.hash ^= 1; // messages or entries other than the ones it serves
    let hash = node.hash;
    let mut c = other_client(node, &cache);
    let e = params::get(&mut c, &names(&["kp"])).unwrap_err();
    assert!(matches!(e, Error::ProtocolMismatch { .. }), "{e}");
    assert_eq!(e.exit(), host_tool::Exit::Protocol);
    assert_eq!(
        cache.load(hash),
        Ok(None),
        "an unverified catalogue was cached"
    );
    assert!(
        !c.bus_mut()
            .received
            .iter()
            .any(|r| matches!(r.op, Op::Get { .. })),
        "asked a node of unknown messages for a value"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_write_refused_midway_names_what_is_in_force_and_what_is_not() {
    let mut node = OtherNode::new();
    node.refuse_writes_to = Some(proto::catalogue::id::KD.0);
    let mut c = other_client(node, &CatalogueCache::disabled());
    let writes = Writes::parse(&["kp=2100".into(), "kd=0.001".into(), "ki=0.06".into()]).unwrap();
    let e = params::set(&mut c, &writes).unwrap_err();
    let Error::PartlyApplied {
        applied,
        not_applied,
        source,
    } = &e
    else {
        panic!("{e}");
    };
    assert_eq!(applied, &["kp = 2100.0 V/m"]);
    assert_eq!(not_applied, &["kd", "ki"]);
    assert!(matches!(**source, Error::Refused { .. }), "{source}");
    assert_eq!(e.exit(), host_tool::Exit::Refused);
    let msg = e.to_string();
    assert!(
        msg.contains("in force before it failed: kp = 2100.0 V/m")
            && msg.contains("not applied: kd, ki"),
        "{msg}"
    );
    let set_ids: Vec<u8> = c
        .bus_mut()
        .received
        .iter()
        .filter_map(|r| match r.op {
            Op::Set { id, .. } => Some(id.0),
            _ => None,
        })
        .collect();
    use proto::catalogue::id;
    assert_eq!(
        set_ids,
        [id::KP.0, id::KD.0],
        "ki was sent after the refusal"
    );
    let json = serde_json::to_value(host_tool::output::ErrorReport::of(&e)).unwrap();
    assert_eq!(json["applied"][0], "kp = 2100.0 V/m");
    assert_eq!(json["not_applied"][1], "ki");
}
