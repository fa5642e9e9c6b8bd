//! `host-tool sysid` against a running `vcan-sim run` over real SocketCAN: the fitted model
//! against the simulator plant's own small-signal model at the centre (from its flux map,
//! `vcan_sim::plant::linear::SmallSignal`), and a frequency beyond Nyquist refused before the
//! bus.

#[path = "host_tool_common/mod.rs"]
mod common;

use std::time::Duration;

use common::{Sim, host_tool, host_tool_ok, scratch};
use vcan_sim::plant::cases::PlantCase;
use vcan_sim::plant::linear::SmallSignal;
use vcan_tests::vcan;

#[test]
fn sysid_over_vcan_recovers_the_centre_plant() {
    let iface = vcan("amb-ht-sysid");
    let dir = scratch("sysid");
    let _sim = Sim::start(iface.name(), &dir, 120.0, &[]);
    std::thread::sleep(Duration::from_millis(500));
    let out_dir = dir.join("sysid");
    // 12 frequencies, 0.1 s each at least: about 4 s of excitation under CPU emulation
    let out = host_tool_ok(
        iface.name(),
        &[
            "--json",
            "sysid",
            "--from",
            "20",
            "--to",
            "1500",
            "--points",
            "12",
            "--min-time",
            "0.1",
            "--amplitude",
            "0.02",
            "-o",
            out_dir.to_str().unwrap(),
        ],
    );
    let v: serde_json::Value = serde_json::from_str(out.trim()).expect("one JSON document");
    let m = &v["model"];
    let truth = SmallSignal::at(&PlantCase::Centre.params(), 0.0);
    let rel = |name: &str, t: f64| {
        let got = m[name].as_f64().unwrap();
        (got - t) / t
    };
    let (e_w, e_kiz, e_kxz) = (
        rel("w_pz", truth.w_pz),
        rel("kiz", truth.kiz),
        rel("kxz", truth.kxz),
    );
    eprintln!(
        "over vcan: w_pz {:+.2} %, Kiz {:+.2} %, Kxz {:+.2} % ({m})",
        100.0 * e_w,
        100.0 * e_kiz,
        100.0 * e_kxz
    );
    assert!(e_w.abs() < 0.03, "{out}");
    assert!(e_kiz.abs() < 0.03, "{out}");
    assert!(e_kxz.abs() < 0.05, "{out}");
    for f in ["sysid.json", "model.json", "bode_i_u.svg", "bode_z_u.svg"] {
        assert!(out_dir.join(f).exists(), "{f}");
    }

    // beyond Nyquist: refused before anything is sent, exit 2 (usage)
    let bad = host_tool(iface.name(), &["sysid", "--to", "4600", "-o", "/tmp/x"]);
    assert_eq!(bad.status.code(), Some(2), "{bad:?}");
    let text = String::from_utf8_lossy(&bad.stderr);
    assert!(text.contains("--to") && text.contains("4500"), "{text}");
}
