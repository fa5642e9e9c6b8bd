//! `vcan-sim paper --json --out DIR --update-doc COPY` end to end: one JSON object with the
//! agreed keys and shapes, the SVG plots, and the generated tables of
//! `docs/paper-results.md` exactly as this code computes them (so the figures in the doc are
//! the code's, not typed in).

use std::process::Command;

#[test]
fn paper_json_has_the_agreed_keys() {
    let dir = std::env::temp_dir().join(format!("vcan-sim-paper-{}", std::process::id()));
    let doc = concat!(env!("CARGO_MANIFEST_DIR"), "/../docs/paper-results.md");
    let committed = std::fs::read_to_string(doc).expect("docs/paper-results.md");
    std::fs::create_dir_all(&dir).unwrap();
    let regenerated = dir.join("paper-results.md");
    std::fs::write(&regenerated, &committed).unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_vcan-sim"))
        .args(["paper", "--json", "--quiet", "--out"])
        .arg(&dir)
        .arg("--update-doc")
        .arg(&regenerated)
        .output()
        .expect("run vcan-sim");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("one JSON object");
    // the plots of Figs. 11, 12, 13, 15-17 and 18-20
    let files: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .collect();
    for fig in [
        "fig11_", "fig12_", "fig13_", "fig15_", "fig16_", "fig17_", "fig18_", "fig19_", "fig20_",
    ] {
        assert!(
            files
                .iter()
                .any(|f| f.starts_with(fig) && f.ends_with(".svg")),
            "{fig}*.svg in {files:?}"
        );
    }
    let fresh = std::fs::read_to_string(&regenerated).unwrap();
    assert!(
        fresh == committed,
        "docs/paper-results.md's generated tables differ from what the code computes now: run \
         `cargo run --release -p vcan-sim -- paper --quiet --update-doc docs/paper-results.md` \
         and review the diff"
    );
    std::fs::remove_dir_all(&dir).ok();
    let pid = &v["pid"];
    for k in ["kp", "ki", "kd", "kf", "phase_margin_deg", "crossover_hz"] {
        assert!(pid[k].is_number(), "pid.{k}");
    }
    let sens = v["sensitivity_eq17"].as_array().unwrap();
    let g: Vec<f64> = sens.iter().map(|r| r["g_ob"].as_f64().unwrap()).collect();
    assert_eq!(g, [0.0, 0.3, 0.5, 0.7, 1.0]);
    for r in sens {
        assert_eq!(r["tau_a"].as_f64(), Some(0.0003));
        assert!(r["peak"].is_number() && r.get("peak_hz").is_some());
    }
    let tracking = v["tracking"].as_array().unwrap();
    let settings: std::collections::BTreeSet<&str> = tracking
        .iter()
        .map(|r| r["setting"].as_str().unwrap())
        .collect();
    assert!(settings.contains("shipped"), "{settings:?}");
    assert_eq!(
        tracking.len(),
        2 * 2 * settings.len(),
        "2 freqs x 2 injections per setting"
    );
    let fig12 = v["fig12_80hz"].as_array().unwrap();
    assert_eq!(fig12.len(), 6, "2 figures x 3 searches");
    for r in fig12 {
        let f = &r["fit"];
        for k in ["g_ob", "tau_a", "tau_b", "ratio", "phase_deg", "miss"] {
            assert!(f[k].is_number(), "fig12_80hz.fit.{k}");
        }
        // every fit's setting ran in closed loop, on both injections
        assert!(settings.contains(r["setting"].as_str().unwrap()), "{r}");
        assert_eq!(r["closed_loop"].as_array().unwrap().len(), 2, "{r}");
    }
    for r in tracking {
        for k in [
            "freq_hz",
            "g_ob",
            "tau_a",
            "tau_b",
            "amplitude_ratio",
            "phase_deg",
        ] {
            assert!(r[k].is_number(), "tracking.{k}");
        }
        assert!(["amplifier", "rotor_force"].contains(&r["injection"].as_str().unwrap()));
    }
    let rej = v["rejection_50hz"].as_array().unwrap();
    assert_eq!(rej.len(), 6);
    for r in rej {
        for k in ["pid_pp_um", "dob_pp_um", "cdob_pp_um"] {
            assert!(r[k].is_number() || r[k].is_null());
        }
    }
    let centre_amp = rej
        .iter()
        .find(|r| r["plant"] == "centre" && r["injection"] == "amplifier")
        .unwrap();
    assert!((centre_amp["pid_pp_um"].as_f64().unwrap() - 200.0).abs() < 5.0);
    let stab = v["stability"].as_array().unwrap();
    let names: Vec<&str> = stab.iter().map(|r| r["plant"].as_str().unwrap()).collect();
    assert_eq!(
        names,
        [
            "centre",
            "minus100um",
            "plus100um",
            "centre_0.4A",
            "minus100um_0.4A",
            "plus100um_0.4A"
        ]
    );
    for r in stab {
        assert!(r["pid"].is_boolean() && r["dob"].is_boolean() && r["cdob"].is_boolean());
    }
    let imp = v["impacts"].as_array().unwrap();
    assert_eq!(imp.len(), 6, "3 offsets x 2 injections");
    for r in imp {
        assert!(r["seeds"].as_u64().unwrap() >= 3);
        assert!([0, -100, 100].contains(&r["offset_um"].as_i64().unwrap()));
        for k in ["pid_pp_um", "dob_pp_um", "cdob_pp_um"] {
            let m = &r[k];
            assert!(
                m.is_null() || (m["mean"].is_number() && m["std"].is_number()),
                "impacts.{k}: {m}"
            );
        }
    }
}
