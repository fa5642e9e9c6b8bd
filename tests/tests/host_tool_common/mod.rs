//! Shared by the `host_tool_*` and `protocol_*` vcan tests: a running `vcan-sim run` node, the
//! `host-tool` binary, and reading the node's broadcasts with a plain socket.
//!
//! Wire facts used here are written out independently of `proto` on purpose (the tests check
//! the implementation against the documented protocol): node 128's heartbeat is
//! `0x18FFA080`, 8 bytes `[version, state, faults LE16, uptime LE32]`, with the comm-timeout
//! flag in bit 2 of the state byte; telemetry frame `f` of a sample pair is
//! `0x1CFFB080 + (f << 8)`, the first (`measured`) holding, as little-endian bit fields, a 4-bit
//! pair counter, then z, i of the first and z, i of the second sample (12 bits each, two's
//! complement, from bits 4, 16, 28, 40), `z` the ADC code minus 2048 at
//! 0.6 mm x 3 V / (2.5 V x 4096) = 1.7578125e-7 m per code, -2048 meaning "not available".
#![allow(dead_code)] // each test file uses a different part

use std::path::PathBuf;
use std::process::{Command, Output};
use std::time::{Duration, Instant};

use socketcan::{CanFilter, CanSocket, EmbeddedFrame, Id, Socket, SocketOptions};
use vcan_tests::{Background, bin_path, run};

/// The node id `vcan-sim run` uses by default (the factory id).
pub const NODE: u8 = 0x80;
/// Heartbeat id of [`NODE`].
pub const HEARTBEAT_ID: u32 = heartbeat_id(NODE);
/// Heartbeat id of node `node`: `0x18FFA0nn`.
pub const fn heartbeat_id(node: u8) -> u32 {
    0x18FF_A000 | node as u32
}
/// Telemetry id of the `measured` frame (z, i and faults of both samples of a pair) of [`NODE`].
pub const TELEMETRY_Z_ID: u32 = 0x1CFF_B080;
/// Comm-timeout flag in the state byte.
pub const FLAG_COMM_TIMEOUT: u8 = 1 << 2;

/// host-tool's answer timeout in the tests: generous, the VM emulates the CPU.
pub const ANSWER_TIMEOUT_S: &str = "3";

/// A scratch folder for one test.
pub fn scratch(test: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("amb-{test}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("create scratch folder");
    dir
}

/// A `vcan-sim run` node on an interface.
pub struct Sim {
    /// The process.
    pub proc: Background,
}

impl Sim {
    /// Starts `vcan-sim run` on `iface` for `duration_s` simulated seconds with `extra`
    /// arguments, storing parameters in `dir`, and waits for its first heartbeat. The rotor
    /// starts levitated (`--start levitated`) unless `extra` says `--start`: these tests are
    /// about the protocol on a levitating pump; `host_tool_liftoff.rs` tests the power-up
    /// from the bearing (the simulator's default).
    pub fn start(iface: &str, dir: &std::path::Path, duration_s: f64, extra: &[&str]) -> Sim {
        Self::start_node(iface, NODE, dir, duration_s, extra)
    }

    /// [`Sim::start`] for node id `node`.
    pub fn start_node(
        iface: &str,
        node: u8,
        dir: &std::path::Path,
        duration_s: f64,
        extra: &[&str],
    ) -> Sim {
        let sock = socket(iface);
        let mut cmd = Command::new(bin_path("vcan-sim"));
        cmd.args([
            "run",
            "--iface",
            iface,
            "--node",
            &node.to_string(),
            "--duration",
            &duration_s.to_string(),
            "--json",
        ])
        // Under CPU emulation: 2 RK4 substeps (still accurate for the amplifier pole), the node
        // polled every 0.5 ms, 2 ms batches, 20 ms of lag before a batch counts as late; a flag
        // in `extra` replaces its default here.
        .args(
            [
                ("--status-every", "0"),
                ("--substeps", "2"),
                ("--poll-every", "5"),
                ("--batch", "20"),
                ("--slack-ms", "20"),
                ("--start", "levitated"),
            ]
            .into_iter()
            .filter(|(flag, _)| !extra.contains(flag))
            .flat_map(|(flag, value)| [flag, value]),
        )
        .arg("--store")
        .arg(dir.join("params.bin"))
        .args(extra);
        let mut sim = Sim {
            proc: Background::spawn(&mut cmd),
        };
        let hb = next_frame(&sock, heartbeat_id(node), Duration::from_secs(30));
        if hb.is_none() {
            panic!(
                "no heartbeat from vcan-sim within 30 s; stderr: {}",
                sim.proc.stderr_so_far()
            );
        }
        if let Some(status) = sim.proc.try_status() {
            panic!(
                "vcan-sim ended early ({status}): {}",
                sim.proc.stderr_so_far()
            );
        }
        sim
    }

    /// Waits for the run to end by itself and returns its JSON summary.
    pub fn finish(self, timeout: Duration) -> serde_json::Value {
        summary_of(self.proc.finish(timeout))
    }

    /// Stops the run with SIGTERM (handled like Ctrl-C's SIGINT) and returns its JSON summary.
    pub fn stop(self, timeout: Duration) -> serde_json::Value {
        summary_of(self.proc.terminate(timeout))
    }
}

/// The JSON summary a successful `vcan-sim run --json` printed last.
fn summary_of(out: Output) -> serde_json::Value {
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "vcan-sim failed ({}): {}",
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
    let line = stdout
        .lines()
        .rev()
        .find(|l| l.starts_with('{'))
        .unwrap_or_else(|| {
            panic!(
                "no JSON summary from vcan-sim: {stdout} / {}",
                String::from_utf8_lossy(&out.stderr)
            )
        });
    serde_json::from_str(line).expect("vcan-sim summary is JSON")
}

/// A raw socket on `iface` with a short read timeout.
pub fn socket(iface: &str) -> CanSocket {
    let s = CanSocket::open(iface).unwrap_or_else(|e| panic!("open {iface}: {e}"));
    s.set_read_timeout(Duration::from_millis(200))
        .expect("read timeout");
    s
}

/// A socket on `iface` that receives only frames with extended id `id`: a watcher that reads
/// one answer must not sit behind a buffer full of telemetry (an unfiltered socket overflows
/// while a test spawns a process under CPU emulation, and the answer is the frame it drops).
pub fn socket_for(iface: &str, id: u32) -> CanSocket {
    let s = socket(iface);
    // linux/can.h: CAN_EFF_FLAG marks the extended format, CAN_EFF_MASK its 29 id bits.
    const EFF_FLAG: u32 = 0x8000_0000;
    const EFF_MASK: u32 = 0x1FFF_FFFF;
    s.set_filters(&[CanFilter::new(id | EFF_FLAG, EFF_MASK | EFF_FLAG)])
        .expect("receive filter");
    s
}

/// The payload of the next frame with extended id `id` within `timeout`.
pub fn next_frame(sock: &CanSocket, id: u32, timeout: Duration) -> Option<Vec<u8>> {
    let start = Instant::now();
    while start.elapsed() < timeout {
        if let Ok(f) = sock.read_frame()
            && let Id::Extended(e) = f.id()
            && e.as_raw() == id
        {
            return Some(f.data().to_vec());
        }
    }
    None
}

/// A `host-tool` command against `iface` (node [`NODE`]) with `args`, not yet started.
pub fn host_tool_command(iface: &str, args: &[&str]) -> Command {
    host_tool_command_for(iface, NODE, args)
}

/// A `host-tool` command against node `node` on `iface` with `args`, not yet started.
pub fn host_tool_command_for(iface: &str, node: u8, args: &[&str]) -> Command {
    let mut cmd = Command::new(bin_path("host-tool"));
    cmd.args([
        "--iface",
        iface,
        "--node",
        &node.to_string(),
        "--timeout",
        ANSWER_TIMEOUT_S,
    ])
    .args(args);
    cmd
}

/// Runs `host-tool` against `iface` (node [`NODE`]) with `args`.
pub fn host_tool(iface: &str, args: &[&str]) -> Output {
    run(
        &mut host_tool_command(iface, args),
        Duration::from_secs(120),
    )
}

/// Runs `host-tool` and requires success; returns stdout.
pub fn host_tool_ok(iface: &str, args: &[&str]) -> String {
    let out = host_tool(iface, args);
    assert!(
        out.status.success(),
        "host-tool {args:?} failed ({}): {}{}",
        out.status,
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// `host-tool --json get NAME` as a number.
pub fn get_number(iface: &str, name: &str) -> f64 {
    let text = host_tool_ok(iface, &["--json", "get", name]);
    let v: serde_json::Value = serde_json::from_str(text.trim()).expect("get --json prints JSON");
    v["value"]
        .as_f64()
        .unwrap_or_else(|| panic!("{name} is not a number: {text}"))
}

/// Makes the node stream its stored telemetry settings (all channels at 100 Hz by default)
/// without a host session, as `telemetry_at_power_up` does: a test that watches the rotor with
/// a plain socket needs a stream that no host holds (the factory default is a quiet bus).
pub fn stream_without_session(iface: &str) {
    host_tool_ok(iface, &["set", "telemetry_at_power_up", "true"]);
}

/// The 12-bit two's complement field at bits `start..start + 12` of an 8-byte frame.
pub fn code12(data: &[u8], start: u32) -> i16 {
    let w = u64::from_le_bytes(data[..8].try_into().expect("8 bytes"));
    (((w >> start) << 52) as i64 >> 52) as i16
}

/// The displacement (m) of the later sample in the next displacement telemetry frame.
pub fn next_z(sock: &CanSocket) -> f32 {
    let data =
        next_frame(sock, TELEMETRY_Z_ID, Duration::from_secs(10)).expect("displacement telemetry");
    assert_eq!(data.len(), 8, "measured frame is 8 bytes");
    let code = code12(&data, 28);
    assert_ne!(code, -2048, "z not available");
    (f64::from(code) * 1.757_812_5e-7) as f32
}

/// Standard error of the simulator so far (for failure messages).
pub fn stderr_of(sim: &Sim) -> String {
    sim.proc.stderr_so_far()
}
