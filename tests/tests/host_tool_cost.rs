//! What host-tool's one-shot commands cost on a real bus, counted by `candump` beside them:
//! a `get` is `Info` and one `Get` per name (no catalogue read with this build's schema),
//! `--block-size`/`--stmin` shape the node's multi-frame answer, and `log` refuses to
//! overwrite its files without `--force`.
//!
//! Wire facts are written out here, independently of `proto`: node 0x80's requests are
//! `0x18EF80F9`, its answers `0x18EFF980`, both ISO-TP (PCI high nibble 0 single, 1 first,
//! 2 consecutive, 3 flow control); a request's payload is `seq, op, ...` with op 0 `Info`,
//! 1 `Get`, 3 `Describe`.

#[path = "host_tool_common/mod.rs"]
mod common;

use std::process::Command;
use std::time::Duration;

use common::{Sim, host_tool, scratch};
use vcan_tests::run;
use vcan_tests::{DEFAULT_TIMEOUT, LogLine, bin_path, candump_log, vcan};

const REQUEST_ID: u32 = 0x18EF_80F9;
const RESPONSE_ID: u32 = 0x18EF_F980;
const OP_INFO: u8 = 0;
const OP_GET: u8 = 1;
const OP_DESCRIBE: u8 = 3;

/// A frame of the conversation as candump saw it.
#[derive(Debug, Clone)]
struct Seen {
    t: f64,
    request: bool,
    data: Vec<u8>,
}

impl Seen {
    fn pci(&self) -> u8 {
        self.data[0] >> 4
    }
    /// The op of a single-frame request.
    fn op(&self) -> Option<u8> {
        (self.request && self.pci() == 0).then(|| self.data[2])
    }
}

/// Runs `host-tool --node 0x80 ARGS` on `iface` (the node id in hex, as the docs write it)
/// while `candump` records the request and response ids; returns stdout and the frames.
fn counted(iface: &str, args: &[&str]) -> (String, Vec<Seen>) {
    let filters = [
        format!("{REQUEST_ID:08X}:1FFFFFFF"),
        format!("{RESPONSE_ID:08X}:1FFFFFFF"),
    ];
    let candump = candump_log(iface, None, &[&filters[0], &filters[1]]);
    let out = run(
        Command::new(bin_path("host-tool"))
            .args(["--iface", iface, "--node", "0x80", "--timeout", "3"])
            .args(args),
        Duration::from_secs(120),
    );
    assert!(
        out.status.success(),
        "host-tool {args:?}: {}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    // Every frame of the command is on the bus by now; give candump a moment to print it.
    std::thread::sleep(Duration::from_millis(500));
    let dump = candump.terminate(DEFAULT_TIMEOUT);
    let text = String::from_utf8_lossy(&dump.stdout).into_owned();
    let frames = text
        .lines()
        .map(|l| {
            let line = LogLine::parse(l).unwrap_or_else(|e| panic!("candump line {l}: {e}"));
            let id = line.frame.id;
            assert!(id == REQUEST_ID || id == RESPONSE_ID, "{l}");
            Seen {
                t: line.timestamp,
                request: id == REQUEST_ID,
                data: line.frame.data.clone(),
            }
        })
        .collect();
    (String::from_utf8_lossy(&out.stdout).into_owned(), frames)
}

/// Frames an `Info` exchange costs: the request, the answer's first frame, the consecutive
/// frames its length calls for, and the host's flow controls (read from the capture).
fn info_frames(frames: &[Seen]) -> usize {
    let ff = frames
        .iter()
        .find(|f| !f.request && f.pci() == 1)
        .expect("Info's answer is multi-frame");
    let len = (usize::from(ff.data[0] & 0x0F) << 8) | usize::from(ff.data[1]);
    let cfs = (len - 6).div_ceil(7);
    let fcs = frames.iter().filter(|f| f.request && f.pci() == 3).count();
    1 + 1 + cfs + fcs
}

#[test]
fn a_get_costs_info_and_one_get_per_name() {
    let iface = vcan("amb-ht-cost");
    let dir = scratch("cost");
    let sim = Sim::start(iface.name(), &dir, 120.0, &[]);

    let (out, frames) = counted(iface.name(), &["get", "kp"]);
    assert!(out.starts_with("kp = "), "{out}");
    let ops: Vec<u8> = frames.iter().filter_map(Seen::op).collect();
    assert_eq!(ops, [OP_INFO, OP_GET], "requests of `get kp`: {frames:?}");
    let fcs: Vec<&Seen> = frames
        .iter()
        .filter(|f| f.request && f.pci() == 3)
        .collect();
    assert_eq!(fcs.len(), 1, "one flow control");
    assert_eq!(
        fcs[0].data,
        [0x30, 0x00, 0x00],
        "default flow control: no limit, no gap"
    );
    assert_eq!(frames.len(), info_frames(&frames) + 2, "{frames:?}");
    assert!(frames.len() <= 8, "a get costs {} frames", frames.len());

    let (out, frames) = counted(iface.name(), &["--json", "get", "kp", "ki", "kd"]);
    let names: Vec<String> = out
        .lines()
        .map(|l| {
            let v: serde_json::Value = serde_json::from_str(l).expect("one JSON object a line");
            v["name"].as_str().unwrap().to_owned()
        })
        .collect();
    assert_eq!(names, ["kp", "ki", "kd"]);
    let ops: Vec<u8> = frames.iter().filter_map(Seen::op).collect();
    assert_eq!(ops, [OP_INFO, OP_GET, OP_GET, OP_GET]);
    assert_eq!(frames.len(), info_frames(&frames) + 3 * 2);
    assert!(!ops.contains(&OP_DESCRIBE));

    let _ = sim.stop(Duration::from_secs(60));
}

#[test]
fn block_size_and_stmin_shape_the_nodes_answer() {
    let iface = vcan("amb-ht-fc");
    let dir = scratch("fc");
    let sim = Sim::start(iface.name(), &dir, 120.0, &[]);

    // One consecutive frame per block, 2 ms apart.
    let (_, frames) = counted(
        iface.name(),
        &["--block-size", "1", "--stmin", "2", "get", "kp"],
    );
    let info: Vec<&Seen> = frames
        .iter()
        .take_while(|f| f.op() != Some(OP_GET))
        .collect();
    let cfs: Vec<&Seen> = info.iter().copied().filter(|f| f.pci() == 2).collect();
    let fcs: Vec<&Seen> = info
        .iter()
        .copied()
        .filter(|f| f.request && f.pci() == 3)
        .collect();
    assert!(cfs.len() >= 2, "{frames:?}");
    assert_eq!(
        fcs.len(),
        cfs.len(),
        "block size 1: a flow control after the first frame and after each consecutive frame but the last"
    );
    assert!(fcs.iter().all(|f| f.data == [0x30, 0x01, 0x02]), "{fcs:?}");
    // Each consecutive frame follows its flow control, never two in a row.
    let kinds: Vec<u8> = info.iter().map(|f| f.pci()).collect();
    assert!(!kinds.windows(2).any(|w| w == [2, 2]), "{kinds:?}");

    // No block limit, 5 ms apart: the gaps between consecutive frames show the STmin.
    let (_, frames) = counted(iface.name(), &["--stmin", "5ms", "get", "kp"]);
    let times: Vec<f64> = frames
        .iter()
        .take_while(|f| f.op() != Some(OP_GET))
        .filter(|f| f.pci() == 2)
        .map(|f| f.t)
        .collect();
    let gaps: Vec<f64> = times.windows(2).map(|w| w[1] - w[0]).collect();
    assert!(!gaps.is_empty(), "{frames:?}");
    // Sent by the node's clock at least 5 ms apart; capture jitter is well under a millisecond.
    assert!(gaps.iter().all(|&g| g >= 0.004), "gaps {gaps:?} s");

    let _ = sim.stop(Duration::from_secs(60));
}

#[test]
fn log_refuses_to_overwrite_without_force() {
    let iface = vcan("amb-ht-force");
    let dir = scratch("force");
    let sim = Sim::start(iface.name(), &dir, 120.0, &[]);
    let csv = dir.join("t.csv");
    let dump = dir.join("t.log");
    std::fs::write(&csv, "precious\n").unwrap();
    let args = [
        "log",
        "--duration",
        "0.5",
        "--csv",
        csv.to_str().unwrap(),
        "--candump",
        dump.to_str().unwrap(),
    ];
    let out = host_tool(iface.name(), &args);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("exists") && err.contains("--force"), "{err}");
    assert_eq!(std::fs::read_to_string(&csv).unwrap(), "precious\n");
    assert!(!dump.exists());

    let out = host_tool(iface.name(), &[&args[..], &["--force"]].concat());
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = std::fs::read_to_string(&csv).unwrap();
    assert!(
        !text.starts_with("precious") && text.lines().count() > 1,
        "the CSV was rewritten with samples: {text:.80}"
    );
    assert!(dump.exists());
    let _ = sim.stop(Duration::from_secs(60));
}
