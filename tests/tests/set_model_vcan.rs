//! `host-tool set-model` against a running `vcan-sim run` over real SocketCAN (signed writes):
//! a model file applied under a watch window and read back with `get`; a non-physical file
//! refused before the bus (exit 2) and a destabilising model refused by the guard (exit 3),
//! each naming the field or the plant, with the model unchanged; `--keep-loop` stages the
//! model with the PID that keeps the loop, and `get` reads the new `kp` back.

#[path = "host_tool_common/mod.rs"]
mod common;

use std::path::Path;
use std::time::Duration;

use common::{Sim, get_number, host_tool, host_tool_ok, scratch};
use vcan_tests::vcan;

fn model_file(dir: &Path, name: &str, kxz: f64, kiz: f64, mass: f64) -> String {
    let path = dir.join(name);
    let text = format!(
        r#"{{ "mass": {mass}, "kxz": {kxz}, "kiz": {kiz}, "k_wz": 0.983, "w_pz": 4980.0 }}"#
    );
    std::fs::write(&path, text).unwrap();
    path.to_str().unwrap().to_owned()
}

/// `host-tool --json set-model FILE EXTRA.. --watch 0.5`, which must succeed and apply: its
/// JSON report.
fn set_model_applied(iface: &str, file: &str, extra: &[&str], audit: &str) -> serde_json::Value {
    let mut args = vec!["--json", "set-model", file];
    args.extend_from_slice(extra);
    args.extend_from_slice(&["--watch", "0.5", "--audit-log", audit]);
    let out = host_tool_ok(iface, &args);
    let v: serde_json::Value = serde_json::from_str(out.trim()).expect("one JSON document");
    eprintln!("{v}");
    assert_eq!(v["outcome"], "applied", "{out}");
    v
}

#[test]
fn set_model_over_vcan_applies_and_refuses() {
    let iface = vcan("amb-ht-setmodel");
    let dir = scratch("set-model");
    let _sim = Sim::start(iface.name(), &dir, 120.0, &[]);
    std::thread::sleep(Duration::from_millis(500));
    let audit = dir.join("audit.jsonl");
    let audit = audit.to_str().unwrap();

    // A model close to the centre plant (as an identification there finds it): applied.
    let good = model_file(&dir, "model.json", 65_800.0, 73.2, 0.086);
    let v = set_model_applied(iface.name(), &good, &[], audit);
    assert_eq!(v["changes"].as_array().unwrap().len(), 5, "{v}");
    assert_eq!(get_number(iface.name(), "model_kxz"), 65_800.0);
    assert_eq!(get_number(iface.name(), "model_kiz") as f32, 73.2);
    assert_eq!(get_number(iface.name(), "model_w_pz"), 4980.0);

    // Not physical: refused before the bus, exit 2, naming the parameter.
    let bad = model_file(&dir, "bad.json", 65_800.0, 73.2, -0.086);
    let out = host_tool(iface.name(), &["set-model", &bad, "--audit-log", audit]);
    assert_eq!(out.status.code(), Some(2), "{out:?}");
    let text = String::from_utf8_lossy(&out.stderr);
    assert!(text.contains("model_mass"), "{text}");

    // Destabilising (Kiz 22 N/A, DOB B's inverse three times too strong): refused, exit 3.
    let weak = model_file(&dir, "weak.json", 65_800.0, 22.0, 0.086);
    let out = host_tool(iface.name(), &["set-model", &weak, "--audit-log", audit]);
    assert_eq!(out.status.code(), Some(3), "{out:?}");
    let text = String::from_utf8_lossy(&out.stderr);
    eprintln!("{text}");
    assert!(text.contains("unstable on plant"), "{text}");
    assert_eq!(
        get_number(iface.name(), "model_kiz") as f32,
        73.2,
        "unchanged"
    );
    assert_eq!(get_number(iface.name(), "model_kxz"), 65_800.0, "unchanged");

    // --keep-loop: a stiffer model (as identified at -0.1 mm) with the PID that keeps the loop,
    // one commit; kp rises by the change of Kxz/(Kiz k_wz), the node's model and PID read.
    let stiff = model_file(&dir, "stiff.json", 69_557.0, 74.244, 0.086);
    let kp = get_number(iface.name(), "kp");
    let model_gain = |kxz: f64, kiz: f64| kxz / (kiz * 0.983);
    let node_gain = model_gain(
        get_number(iface.name(), "model_kxz"),
        get_number(iface.name(), "model_kiz"),
    );
    let v = set_model_applied(iface.name(), &stiff, &["--keep-loop"], audit);
    assert_eq!(v["changes"].as_array().unwrap().len(), 8, "{v}");
    let gains = v["kept_loop"].as_array().unwrap();
    assert_eq!(gains.len(), 3, "{v}");
    assert_eq!(gains[0]["name"], "kp");
    let want = kp + model_gain(69_557.0, 74.244) - node_gain;
    let new_kp = get_number(iface.name(), "kp");
    assert!((new_kp - want).abs() < 0.01, "kp {new_kp}, want {want}");
    // both print the f32's shortest decimal
    assert_eq!(new_kp, gains[0]["new"].as_f64().unwrap());
    assert_eq!(gains[0]["old"].as_f64().unwrap(), kp);
    assert_eq!(get_number(iface.name(), "model_kxz"), 69_557.0);
}
