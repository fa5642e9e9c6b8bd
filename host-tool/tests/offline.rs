//! What can be checked without the bus is checked before the interface is opened: every test
//! here names an interface that does not exist, so a check done after opening it would report
//! the missing interface (exit 4) instead.

mod support;

use clap::Parser;
use host_tool::Exit;
use host_tool::cli::Cli;
use host_tool::error::Error;

const NO_IFACE: &str = "nosuchcan7";

fn run(args: &[&str]) -> Error {
    let cli = Cli::try_parse_from([&["host-tool", "--iface", NO_IFACE][..], args].concat())
        .unwrap_or_else(|e| panic!("{args:?}: {e}"));
    match host_tool::commands::run(&cli) {
        Ok(exit) => panic!("{args:?} succeeded ({exit:?}) without a bus"),
        Err(e) => e,
    }
}

#[test]
fn bad_values_are_refused_before_the_bus() {
    for (args, exit, says) in [
        (&["set-gob", "2"][..], Exit::Refused, "0 ..= 1"),
        (&["set-gob", "nan"], Exit::Refused, "NaN"),
        (&["set", "kp=2000", "kd=1"], Exit::Refused, "kd = 1 refused"),
        (
            &["set", "kp", "abc"],
            Exit::Usage,
            "not a valid value for kp",
        ),
        (&["set", "uptime_s=1"], Exit::Refused, "read-only"),
        (&["set", "warp=9"], Exit::Refused, "no parameter `warp`"),
        (&["set", "kp=1", "kp=2"], Exit::Usage, "kp given twice"),
        (&["set", "kp=1", "kd"], Exit::Usage, "NAME=VALUE"),
        (&["get", "kp", "kpp"], Exit::Refused, "no parameter `kpp`"),
        (&["did", "write", "g_ob", "nan"], Exit::Refused, "NaN"),
        (&["did", "write", "g_ob", "1.5"], Exit::Refused, "0 ..= 1"),
        (&["did", "write", "F195", "x"], Exit::Refused, "read-only"),
    ] {
        let e = run(args);
        assert_eq!(e.exit(), exit, "{args:?}: {e}");
        assert!(e.to_string().contains(says), "{args:?}: {e}");
    }
}

/// `--watch` of the guarded changes is checked while parsing the command line, before the bus.
#[test]
fn watch_windows_out_of_range_are_refused_by_the_parser() {
    for args in [
        &["tune", "--set", "g_ob=0.5", "--watch", "100"][..],
        &["mode", "dob", "--watch", "61"],
        &["set-model", "model.json", "--watch", "nan"],
    ] {
        let e = Cli::try_parse_from([&["host-tool", "--iface", NO_IFACE][..], args].concat())
            .expect_err("refused");
        assert_eq!(e.exit_code(), 2, "{args:?}: {e}");
        assert!(e.to_string().contains("seconds in 0..=60"), "{args:?}: {e}");
    }
}

#[test]
fn files_are_checked_before_the_bus() {
    let dir = support::scratch("offline");
    let e = run(&["restore", "/nonexistent/backup.toml"]);
    assert!(matches!(e, Error::File { .. }), "{e}");
    assert!(e.to_string().contains("/nonexistent/backup.toml"), "{e}");

    let bad = dir.join("bad.toml");
    std::fs::write(&bad, "[parameters]\ng_ob = 3\n").unwrap();
    let e = run(&["restore", bad.to_str().unwrap()]);
    assert_eq!(e.exit(), Exit::Usage, "{e}");

    // set-model: the file read and every value checked against the catalogue first.
    let e = run(&["set-model", "/nonexistent/model.json"]);
    assert!(matches!(e, Error::File { .. }), "{e}");
    let model = dir.join("model.json");
    let text = r#"{ "mass": 0.086, "kxz": 69557.0, "kiz": 0.0, "k_wz": 0.983, "w_pz": 4345.7 }"#;
    std::fs::write(&model, text).unwrap();
    let e = run(&["set-model", model.to_str().unwrap()]);
    assert_eq!(e.exit(), Exit::Usage, "{e}");
    assert!(e.to_string().contains("model_kiz = 0 refused"), "{e}");
    let e = run(&["set-model", model.to_str().unwrap(), "--keep-loop"]);
    assert_eq!(
        e.exit(),
        Exit::Usage,
        "--keep-loop checks the file first too: {e}"
    );
    std::fs::write(&model, text.replace(r#""kiz": 0.0"#, r#""kiz": 74.2"#)).unwrap();
    for keep in [&[][..], &["--keep-loop"]] {
        let e = run(&[&["set-model", model.to_str().unwrap()][..], keep].concat());
        assert_eq!(
            e.exit(),
            Exit::Transport,
            "a good model gets as far as the bus ({keep:?}): {e}"
        );
    }

    let e = run(&["backup", "/nonexistent/dir/backup.toml"]);
    assert!(e.to_string().contains("does not exist"), "{e}");

    // log refuses to overwrite without --force, and only then opens the bus.
    let csv = dir.join("t.csv");
    let dump = dir.join("t.log");
    std::fs::write(&csv, "precious").unwrap();
    let args = [
        "log",
        "--csv",
        csv.to_str().unwrap(),
        "--candump",
        dump.to_str().unwrap(),
    ];
    let e = run(&args);
    assert!(matches!(e, Error::WouldOverwrite { .. }), "{e}");
    assert!(e.to_string().contains("--force"), "{e}");
    assert_eq!(e.exit(), Exit::Usage);
    assert_eq!(std::fs::read_to_string(&csv).unwrap(), "precious");
    assert!(!dump.exists(), "log created a file before refusing");
    let e = run(&[&args[..], &["--force"]].concat());
    assert_eq!(
        e.exit(),
        Exit::Transport,
        "with --force the bus is next: {e}"
    );
    assert_eq!(
        std::fs::read_to_string(&csv).unwrap(),
        "precious",
        "nothing written before the bus"
    );
    let e = run(&[
        "log",
        "--csv",
        csv.to_str().unwrap(),
        "--candump",
        csv.to_str().unwrap(),
        "--force",
    ]);
    assert!(e.to_string().contains("two different files"), "{e}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn good_values_get_as_far_as_the_bus() {
    // The same commands with valid input fail only for the missing interface.
    for args in [
        &["set-gob", "0.5"][..],
        &["set", "kp=2000", "kd=0.0012"],
        &["set", "z_ref", "-0.0001"],
        &["get", "kp", "ki", "kd"],
        &["--node", "0x81", "info"],
    ] {
        let e = run(args);
        assert_eq!(e.exit(), Exit::Transport, "{args:?}: {e}");
    }
}

#[test]
fn capture_arguments_are_checked_before_the_bus() {
    for (args, says) in [
        (&["capture", "--trigger", "d_hat>5"][..], "1e-4 to 3.2767 V"),
        (&["capture", "--trigger", "z>0"], "1e-8 to 0.00032767 m"),
        (
            &["capture", "--trigger", "i>0.1"],
            "d_hat>LEVEL (V) or z>LEVEL (m)",
        ),
        (&["capture", "--pre", "120%"], "from 0% to 100%"),
    ] {
        let e = Cli::try_parse_from([&["host-tool", "--iface", NO_IFACE][..], args].concat())
            .expect_err("refused by the parser");
        assert_eq!(e.exit_code(), Exit::Usage.code() as i32, "{args:?}");
        assert!(e.to_string().contains(says), "{args:?}: {e}");
    }
    let dir = support::scratch("offline-capture");
    let existing = dir.join("cap.csv");
    std::fs::write(&existing, "keep me").unwrap();
    let out = existing.to_str().unwrap();
    let e = run(&["capture", "-o", out]);
    assert!(matches!(e, Error::WouldOverwrite { .. }), "{e}");
    assert_eq!(std::fs::read_to_string(&existing).unwrap(), "keep me");
    let e = run(&[
        "capture",
        "--trigger",
        "d_hat>0.05",
        "--pre",
        "20%",
        "-o",
        out,
        "--force",
    ]);
    assert_eq!(e.exit(), Exit::Transport, "{e}");
    std::fs::remove_dir_all(&dir).unwrap();
}
