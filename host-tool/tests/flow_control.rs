//! `--block-size` and `--stmin`: the flow control host-tool sends after a first frame, and
//! what the node does with it (for gateways that cannot take a whole answer back to back).

mod support;

use std::time::Duration;

use host_tool::client::Client;
use host_tool::isotp::FlowControl;
use proto::{NodeId, Op};
use socketcan::EmbeddedFrame;
use support::{Dir, Logged, Loopback};

/// The frames of the answer to one `Describe` of the longest descriptor, with the flow
/// controls the host sent.
fn describe_with(flow: FlowControl) -> Vec<Logged> {
    let mut c = Client::new(Loopback::new(), NodeId::DEFAULT, Duration::from_secs(2))
        .with_key(Some(support::key()))
        .with_flow_control(flow);
    // The entry with the longest doc string gives the longest answer.
    let index = proto::CATALOGUE
        .iter()
        .enumerate()
        .max_by_key(|(_, s)| s.doc.len())
        .map(|(i, _)| i as u8)
        .unwrap();
    c.request(Op::Describe { index }, "describe").unwrap();
    let lb = c.bus_mut();
    let first_ff = lb
        .conversation()
        .iter()
        .position(|l| l.dir == Dir::ToHost && l.frame.data()[0] >> 4 == 1)
        .expect("a multi-frame answer");
    lb.conversation()[first_ff..]
        .iter()
        .map(|l| (*l).clone())
        .collect()
}

fn pci(l: &Logged) -> u8 {
    l.frame.data()[0] >> 4
}

#[test]
fn block_size_makes_the_host_send_flow_control_after_every_block() {
    let whole = describe_with(FlowControl::default());
    let cfs = whole.iter().filter(|l| pci(l) == 2).count();
    let fcs: Vec<&Logged> = whole.iter().filter(|l| pci(l) == 3).collect();
    assert!(
        cfs > 8,
        "only {cfs} consecutive frames: pick a longer answer"
    );
    assert_eq!(fcs.len(), 1, "no block limit: one flow control");
    assert_eq!(fcs[0].frame.data(), &[0x30, 0, 0]);

    for bs in [1u8, 3, 4] {
        let log = describe_with(FlowControl {
            block_size: bs,
            st_min: 0,
        });
        let fcs: Vec<&Logged> = log.iter().filter(|l| pci(l) == 3).collect();
        assert_eq!(
            fcs.len(),
            1 + (cfs - 1) / usize::from(bs),
            "block size {bs}: a flow control after the first frame and after every full block still followed by more"
        );
        assert!(fcs.iter().all(|l| l.frame.data() == [0x30, bs, 0]));
        // The node never sends more than a block between two flow controls.
        let mut run = 0;
        for l in &log {
            match pci(l) {
                3 => run = 0,
                2 => {
                    run += 1;
                    assert!(run <= bs, "block size {bs}: {run} frames in one block");
                }
                _ => {}
            }
        }
    }
}

#[test]
fn st_min_spaces_the_nodes_consecutive_frames() {
    let gaps = |st_min: u8| -> Vec<u64> {
        let log = describe_with(FlowControl {
            block_size: 0,
            st_min,
        });
        let times: Vec<u64> = log
            .iter()
            .filter(|l| pci(l) == 2)
            .map(|l| l.at_us)
            .collect();
        times.windows(2).map(|w| w[1] - w[0]).collect()
    };
    let back_to_back = gaps(0);
    assert!(
        back_to_back.iter().any(|&g| g < 1000),
        "without STmin the node sends within a millisecond: {back_to_back:?}"
    );
    for (st_min, at_least_us) in [(2u8, 2000u64), (5, 5000), (0xF5, 500)] {
        let g = gaps(st_min);
        assert!(
            g.iter().all(|&gap| gap >= at_least_us),
            "STmin 0x{st_min:02X}: gaps {g:?} µs"
        );
    }
}

#[test]
fn st_min_bytes_and_durations() {
    let d = |b| {
        FlowControl {
            block_size: 0,
            st_min: b,
        }
        .separation()
    };
    assert_eq!(d(0), Duration::ZERO);
    assert_eq!(d(0x7F), Duration::from_millis(127));
    assert_eq!(d(0xF1), Duration::from_micros(100));
    assert_eq!(d(0xF9), Duration::from_micros(900));
    assert_eq!(d(0x80), Duration::from_millis(127), "reserved: the longest");
    assert_eq!(FlowControl::parse_st_min("900us"), Ok(0xF9));
    assert_eq!(FlowControl::parse_st_min("127"), Ok(0x7F));
    assert_eq!(FlowControl::parse_st_min(" 7 ms"), Ok(7));
}
