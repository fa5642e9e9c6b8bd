//! `vcan-sim demo` on the in-process bus: the host switches the mode over the protocol, and
//! the peak-to-peak it computes from the telemetry matches the simulator's record.

use controller::units::METRE_PER_LSB;
use host_tool::client::Answer;
use proto::Value;
use proto::catalogue::id;
use vcan_sim::demo::{DemoArgs, run};

/// The command line's defaults with plots to `out`, and the node's key in a file of the test's
/// own (`--key-file`), not in the user's development key folder.
fn demo_args(out: std::path::PathBuf) -> DemoArgs {
    static TEST: std::sync::atomic::AtomicU32 = std::sync::atomic::AtomicU32::new(0);
    let n = TEST.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let dir = std::env::temp_dir().join(format!("vcan-sim-demo-keys-{}", std::process::id()));
    let key_file = dir.join(format!("node-{n}.key"));
    let _ = std::fs::remove_file(&key_file);
    host_tool::keys::write_key_file(&key_file, &host_tool::keys::generate().unwrap()).unwrap();
    DemoArgs {
        key_file: Some(key_file),
        ..DemoArgs::new(out)
    }
}

#[test]
fn host_switches_to_cdob_and_telemetry_matches_the_record() {
    let dir = std::env::temp_dir().join(format!("vcan-sim-demo-test-{}", std::process::id()));
    let args = DemoArgs {
        duration: 2.2, // 0.5 s windows on both sides of the 1.5 s switch, CDOB settled by 1.7 s
        ..demo_args(dir.clone())
    };
    let mut text = Vec::new();
    let r = run(&args, &mut text).expect("demo runs");
    let text = String::from_utf8(text).unwrap();

    // The switch went over the protocol and was answered with the mode now in force.
    assert_eq!(
        r.host.switch_answer,
        Answer::Value {
            id: id::MODE.0,
            raw: proto::Mode::Cdob as u32
        },
        "{text}"
    );
    assert_eq!(
        r.host.mode_read_back,
        Some(Value::Enum(proto::Mode::Cdob as u8))
    );
    assert_eq!(r.host.switch_sent_at, 15_000);
    // Signed, three frames: the first frame, the node's flow control a poll later, the two
    // consecutive frames; parked in the poll after step 15002 while the guard checks the
    // switch (`Check::STAGES` polls), served after step 15023, CDOB from step 15024 on
    // (virtual time, exact).
    assert_eq!(
        r.cdob_from,
        Some(15_003 + controller::guard::Check::STAGES as u32),
        "{text}"
    );

    // Every 10 kHz sample of both windows arrived and agrees with the record.
    assert_eq!(r.samples, (5_000, 5_000));
    let lsb_um = f64::from(METRE_PER_LSB) * 1e6;
    let (rec_before, rec_after) = r.record_pp_um;
    assert!((r.pp_before_um - rec_before).abs() <= lsb_um, "{text}");
    assert!((r.pp_after_um - rec_after).abs() <= lsb_um, "{text}");
    assert!(text.contains("telemetry and record agree within"), "{text}");

    // PID near the calibrated 200 µm, CDOB far below it.
    assert!((180.0..220.0).contains(&r.pp_before_um), "{text}");
    assert!(r.pp_after_um < r.pp_before_um / 5.0, "{text}");

    // Nothing lost, nothing refused; every request served.
    assert_eq!(r.frames.host_dropped, 0);
    assert_eq!(r.frames.node_dropped, Some(0));
    assert_eq!(r.frames.node_tx_overflow, 0);
    assert_eq!(r.node.rx_malformed, 0);
    assert_eq!(r.node.refused_writes, 0);
    assert_eq!(r.node.comm_timeouts, 0);
    // Every exchange shown, and the client's one read of `auth_freshness` before its first
    // signed write.
    assert_eq!(r.node.rx_requests as usize, r.host.exchanges.len() + 1);
    assert!(text.contains("bus: in-process"), "{text}");

    // It powers up landed and the node lifts the rotor off, well before the PID window.
    let lifted = r.levitating_at_s.expect("lifted off");
    assert!(lifted > 0.1 && lifted < 0.5, "{text}");
    assert!(
        text.contains(&format!("levitating from {lifted:.3} s")),
        "{text}"
    );
    assert!(
        r.record_liftoff_from_um < -290.0,
        "starts on the bearing: {text}"
    );
    assert!(r.files.iter().all(|f| f.exists()));
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn a_missing_interface_names_the_fix() {
    let args = DemoArgs {
        iface: Some("nosuchcan9".into()),
        ..demo_args(std::env::temp_dir().join("vcan-sim-demo-unused"))
    };
    let err = run(&args, &mut Vec::new()).unwrap_err().to_string();
    assert!(
        err.contains("ip link add dev nosuchcan9 type vcan") || err.contains("modprobe"),
        "{err}"
    );
}

#[test]
fn the_demo_injects_a_sensor_fault_and_refuses_a_bus_fault() {
    let dir = std::env::temp_dir().join(format!("vcan-sim-demo-inject-{}", std::process::id()));
    let args = DemoArgs {
        duration: 2.0,
        inject: vec!["current-sensor@1.7s".parse().unwrap()],
        ..demo_args(dir.clone())
    };
    let mut text = Vec::new();
    run(&args, &mut text).expect("demo runs");
    let text = String::from_utf8(text).unwrap();
    assert!(text.contains("injected: current-sensor@1.7s"), "{text}");
    // docs/faults.md: latched, DOB A ignored, the rotor levitates on without a touchdown.
    let note = text
        .lines()
        .find(|l| l.starts_with("note: touchdowns"))
        .unwrap_or("");
    assert!(
        note.contains("touchdowns 0") && note.contains("current_sensor"),
        "{text}"
    );
    let _ = std::fs::remove_dir_all(dir);

    let args = DemoArgs {
        inject: vec!["reboot@1s".parse().unwrap()],
        ..demo_args(std::env::temp_dir().join("vcan-sim-demo-unused"))
    };
    let err = run(&args, &mut Vec::new()).unwrap_err().to_string();
    assert!(err.contains("vcan-sim run --inject"), "{err}");
}
