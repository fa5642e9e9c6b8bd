//! A lost frame is retried: the request again, with the same sequence number, up to
//! `--retries` times, then the node counts as silent (exit 5). The node serves a repeated
//! request again (it keeps no record of sequence numbers), which is safe because every
//! request is idempotent.

mod support;

use std::time::Duration;

use host_tool::client::{Answer, Client, DEFAULT_RETRIES};
use host_tool::commands::params::{self, Reads};
use host_tool::error::Error;
use proto::catalogue::id;
use proto::ids::{Kind, classify};
use proto::{NodeId, Op, Raw, Request};
use socketcan::{CanFrame, EmbeddedFrame};
use support::{Dir, Loopback};

/// A client of a fresh node that waits `ms` for each answer.
fn quick(ms: u64, retries: u8) -> Client<Loopback> {
    Client::new(Loopback::new(), NodeId::DEFAULT, Duration::from_millis(ms))
        .with_key(Some(support::key()))
        .with_retries(retries)
}

/// Loses the `n`-th ISO-TP frame (from 0) of the conversation going `dir` whose PCI kind
/// (high nibble of the first byte) is `pci`.
fn lose_nth(lb: &mut Loopback, dir: Dir, pci: u8, n: usize) {
    let mut seen = 0;
    lb.loss = Some(Box::new(move |d, f: &CanFrame| {
        let iso_tp =
            classify(f.id()).is_some_and(|a| matches!(a.kind, Kind::Request | Kind::Response));
        if d != dir || !iso_tp || f.data().first().map(|b| b >> 4) != Some(pci) {
            return false;
        }
        seen += 1;
        seen == n + 1
    }));
}

fn get_kp(c: &mut Client<Loopback>) -> host_tool::Result<f64> {
    let reads = Reads::new(&["kp".into()]).unwrap();
    Ok(params::get(c, &reads)?[0].value.as_f64().unwrap())
}

#[test]
fn each_kind_of_lost_frame_is_retried_once_and_the_answer_arrives() {
    // (what is lost, direction, PCI kind, which one): the Get's answer, a consecutive frame
    // of the Info answer, the host's flow control, the Info request itself.
    let cases = [
        ("the answer to get", Dir::ToHost, 0x0, 0),
        ("a consecutive frame of info", Dir::ToHost, 0x2, 0),
        ("the host's flow control", Dir::ToNode, 0x3, 0),
        ("the info request", Dir::ToNode, 0x0, 0),
    ];
    for (what, dir, pci, n) in cases {
        let mut c = quick(300, DEFAULT_RETRIES);
        lose_nth(c.bus_mut(), dir, pci, n);
        let kp = get_kp(&mut c).unwrap_or_else(|e| panic!("{what}: {e}"));
        assert_eq!(kp, 2050.0, "{what}");
        assert_eq!(c.resent(), 1, "{what}: one request sent again");
        let lost = c.bus_mut().log.iter().filter(|l| l.lost).count();
        assert_eq!(lost, 1, "{what}");
    }
}

#[test]
fn a_retry_carries_the_same_sequence_number_and_the_node_serves_it_again() {
    let mut c = quick(300, DEFAULT_RETRIES);
    c.info().unwrap();
    // A first write, so the client knows the node's freshness (it reads it once).
    let set = |v: f32| Op::Set {
        id: id::G_OB,
        raw: Raw::from_bits(v.to_bits()),
    };
    c.request(set(0.5), "set g_ob").unwrap();
    let before = c.bus_mut().node.counters().rx_requests;
    let sets_before = c.bus_mut().requests().len();
    lose_nth(c.bus_mut(), Dir::ToHost, 0x0, 0); // the first answer of the next Set
    let r = c
        .request(
            Op::Set {
                id: id::G_OB,
                raw: Raw::from_bits(0.4f32.to_bits()),
            },
            "set g_ob",
        )
        .unwrap();
    assert!(matches!(r, Answer::Value { .. }), "{r:?}");
    let sets: Vec<Request> = c
        .bus_mut()
        .requests()
        .into_iter()
        .skip(sets_before)
        .filter(|r| matches!(r.op, Op::Set { .. }))
        .collect();
    assert_eq!(sets.len(), 2, "sent twice");
    assert_eq!(
        sets[0], sets[1],
        "the retry is the same request, same seq (signed again with a new freshness value)"
    );
    // The node served both (it keeps no record of seq numbers) and the state is that of one.
    assert_eq!(c.bus_mut().node.counters().rx_requests, before + 2);
    assert_eq!(c.bus_mut().in_force().params().g_ob, 0.4);
}

#[test]
fn a_node_that_never_answers_is_silent_after_every_retry() {
    for retries in [0, DEFAULT_RETRIES, 5] {
        let mut c = quick(30, retries);
        c.bus_mut().loss = Some(Box::new(|d, _| d == Dir::ToHost));
        let e = get_kp(&mut c).unwrap_err();
        let attempts = u32::from(retries) + 1;
        assert!(
            matches!(e, Error::Silent { attempts: a, .. } if a == attempts),
            "{retries}: {e}"
        );
        assert_eq!(e.exit(), host_tool::Exit::Silent);
        assert!(
            e.to_string().contains(&format!("{attempts} time(s) asked")),
            "{e}"
        );
        let infos = c
            .bus_mut()
            .requests()
            .iter()
            .filter(|r| matches!(r.op, Op::Info))
            .count();
        assert_eq!(infos, attempts as usize, "retries {retries}");
        assert_eq!(c.resent(), u32::from(retries));
    }
}
