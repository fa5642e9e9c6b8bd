//! `host-tool monitor` against a running `vcan-sim run`: the `--json` view carries the live
//! telemetry, state and rates, and on a terminal the view is redrawn in place.

#[path = "host_tool_common/mod.rs"]
mod common;

use std::io::{Read, Write};
use std::os::fd::OwnedFd;
use std::path::Path;
use std::process::{Child, ExitStatus, Stdio};
use std::time::{Duration, Instant};

use common::{Sim, host_tool_command, host_tool_ok, scratch};
use serde_json::Value;
use vcan_tests::vcan;

/// The node's `info --json` report.
fn info(iface: &str) -> Value {
    serde_json::from_str(host_tool_ok(iface, &["--json", "info"]).trim()).expect("info --json")
}

/// Telemetry frames per second the node is configured for, from its `info` bus-load figure,
/// which counts heartbeats too (the monitor's rate does not). The monitor counts the status
/// channel's frames as telemetry, as the bus-load figure does when the channel is selected.
fn expected_telemetry_frames_per_s(info: &Value) -> f64 {
    let bus = &info["bus"];
    let heartbeat_ms = bus["heartbeat_ms"].as_f64().unwrap();
    let heartbeats = if heartbeat_ms > 0.0 {
        1000.0 / heartbeat_ms
    } else {
        0.0
    };
    bus["frames_per_s"].as_f64().unwrap() - heartbeats
}

/// The value of the channel named `name` (e.g. `z [m]`) in one `--json` view.
fn channel(view: &Value, name: &str) -> Option<f64> {
    view["values"]
        .as_array()
        .expect("values")
        .iter()
        .find(|pair| pair[0] == name)
        .unwrap_or_else(|| panic!("no channel {name} in {view}"))[1]
        .as_f64()
}

fn json_view(iface: &str) {
    let info = info(iface);
    let mode = info["mode"].as_str().unwrap();
    let expected = expected_telemetry_frames_per_s(&info);
    let text = host_tool_ok(iface, &["--json", "monitor", "--duration", "3"]);
    let views: Vec<Value> = text
        .lines()
        .map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("{e}: {l}")))
        .collect();
    // One view per 200 ms refresh: 15 in 3 s, fewer if the emulated CPU is slow.
    assert!(views.len() >= 5, "{} views: {text}", views.len());

    let counters: Vec<u64> = views
        .iter()
        .map(|v| v["counter"].as_u64().unwrap())
        .collect();
    assert!(
        counters.windows(2).all(|w| w[1] > w[0]),
        "sample counters advance from view to view: {counters:?}"
    );
    for v in &views[1..] {
        let z = channel(v, "z [m]").expect("displacement shown");
        assert!(z.abs() < 10e-6, "levitating near the setpoint: {v}");
        assert!(channel(v, "i [A]").is_some(), "coil current shown: {v}");
        assert_eq!(v["mode"], mode, "{v}");
        assert_eq!(v["lost"], 0, "no sample lost: {v}");
        assert_eq!(v["dropped"], 0, "no frame dropped by the socket: {v}");
    }
    let last = views.last().unwrap();
    let age = last["heartbeat_age_s"]
        .as_f64()
        .expect("a heartbeat was seen");
    assert!((0.0..2.0).contains(&age), "heartbeat age {age} s: {last}");
    assert!(last["uptime_s"].as_u64().unwrap() > 0, "{last}");

    // The rate shown is the rate on the bus: the median view within a factor 1.5 of the
    // configured one (views are 200 ms windows on a loaded, emulated machine).
    let mut rates: Vec<f64> = views[1..]
        .iter()
        .map(|v| v["frames_per_s"].as_f64().unwrap())
        .collect();
    rates.sort_by(f64::total_cmp);
    let median = rates[rates.len() / 2];
    assert!(
        median > expected / 1.5 && median < expected * 1.5,
        "monitor shows {median:.0} frames/s, the node is configured for {expected:.0}: {rates:?}"
    );
    let _ = writeln!(
        std::io::stdout().lock(), // past libtest's capture: the figures show on a pass
        "monitor: {} views, median {median:.0} frames/s (configured {expected:.0})",
        views.len()
    );
}

/// On a terminal the view is drawn once and then redrawn in place: every refresh moves the
/// cursor up over the previous drawing and clears each line it rewrites.
fn redrawn_in_place(iface: &str, dir: &Path) {
    // An 80 x 24 terminal, as a person's would be at the least.
    let size = nix::pty::Winsize {
        ws_row: 24,
        ws_col: 80,
        ws_xpixel: 0,
        ws_ypixel: 0,
    };
    let pty = nix::pty::openpty(Some(&size), None).expect("openpty");
    let mut cmd = host_tool_command(iface, &["monitor", "--duration", "2"]);
    cmd.stdout(Stdio::from(pty.slave));
    // Read the terminal while the monitor writes, or a full pty buffer would block it.
    let master: OwnedFd = pty.master;
    let reader = std::thread::spawn(move || {
        let mut file = std::fs::File::from(master);
        let mut bytes = Vec::new();
        let mut buf = [0u8; 4096];
        // Once the monitor has exited and closed its end, the master reads EIO.
        while let Ok(n) = file.read(&mut buf) {
            if n == 0 {
                break;
            }
            bytes.extend_from_slice(&buf[..n]);
        }
        bytes
    });
    // Standard error to a file: nothing to drain while it runs, all of it kept for a failure.
    let stderr_path = dir.join("monitor-tty.stderr");
    let mut child = cmd
        .stdin(Stdio::null())
        .stderr(std::fs::File::create(&stderr_path).expect("stderr file"))
        .spawn()
        .expect("start host-tool monitor");
    drop(cmd); // closes our copy of the terminal's slave end
    let status = wait_or_kill(&mut child, Duration::from_secs(60));
    assert!(
        status.success(),
        "monitor on a terminal failed ({status}): {}",
        std::fs::read_to_string(&stderr_path).unwrap_or_default()
    );
    let screen = String::from_utf8(reader.join().unwrap()).expect("UTF-8 on the terminal");

    let clears = screen.matches("\x1b[2K").count();
    // Cursor-up sequences: ESC [ digits A.
    let ups: Vec<usize> = screen
        .split("\x1b[")
        .skip(1)
        .filter_map(|s| {
            let digits = s.bytes().take_while(u8::is_ascii_digit).count();
            (digits > 0 && s[digits..].starts_with('A')).then(|| s[..digits].parse().unwrap())
        })
        .collect();
    assert!(ups.len() >= 3, "redrawn at least 3 times: {screen:?}");
    let height = ups[0];
    assert!(
        ups.iter().all(|&u| u == height),
        "every redraw goes back over the same height: {ups:?}"
    );
    assert_eq!(
        clears,
        (ups.len() + 1) * height,
        "each drawing clears and rewrites all {height} lines"
    );
    assert!(
        screen.contains("frames/s") && screen.contains("z [m]"),
        "{screen:?}"
    );
}

/// Waits for `child` to exit; kills it and panics after `timeout`.
fn wait_or_kill(child: &mut Child, timeout: Duration) -> ExitStatus {
    let start = Instant::now();
    loop {
        if let Some(status) = child.try_wait().expect("wait for host-tool") {
            return status;
        }
        if start.elapsed() > timeout {
            let _ = child.kill();
            panic!("host-tool monitor still running after {timeout:?}");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

#[test]
fn monitor_shows_live_telemetry_and_redraws_in_place() {
    let iface = vcan("amb-ht-mon");
    let dir = scratch("monitor");
    let sim = Sim::start(iface.name(), &dir, 30.0, &[]);
    json_view(iface.name());
    redrawn_in_place(iface.name(), &dir);
    drop(sim);
}
