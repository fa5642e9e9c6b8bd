//! What later tests rely on is in place wherever the vcan tests run (host or VM): can-utils,
//! iproute2's `ip`, the workspace's binaries in `AMB_BIN_DIR`, and receiver counting.

use std::process::Command;

use vcan_tests::{bin_path, can_util, is_executable, receivers, vcan};

#[test]
fn can_utils_used_by_the_tests_are_installed() {
    for tool in [
        "cansend",
        "candump",
        "cangen",
        "canplayer",
        "log2asc",
        "isotpsend",
        "isotprecv",
        "isotpdump",
    ] {
        assert!(is_executable(&can_util(tool)), "{tool} is not executable");
    }
}

#[test]
fn ip_is_iproute2_and_creates_vcan_links() {
    // busybox's ip cannot create vcan links; the runner must provide iproute2's.
    let version = Command::new("ip").arg("-V").output().expect("ip runs");
    let text = String::from_utf8_lossy(&version.stdout);
    assert!(text.contains("iproute2"), "ip is not iproute2's: {text}");
    let iface = vcan("amb-ip");
    let show = Command::new("ip")
        .args(["-details", "link", "show", iface.name()])
        .output()
        .expect("ip link show runs");
    let text = String::from_utf8_lossy(&show.stdout);
    assert!(
        text.contains("vcan"),
        "{} is not a vcan link: {text}",
        iface.name()
    );
    assert!(text.contains("mtu 16"), "classic vcan has MTU 16: {text}");
}

#[test]
fn workspace_binaries_are_in_amb_bin_dir() {
    for bin in ["vcan-sim", "host-tool"] {
        let path = bin_path(bin);
        assert!(is_executable(&path), "{} is not executable", path.display());
    }
}

#[test]
fn an_open_raw_socket_counts_as_one_receiver() {
    // `wait_for_receivers` relies on this count to know when a peer process listens.
    let iface = vcan("amb-recv");
    assert_eq!(
        receivers(iface.name()),
        0,
        "a fresh interface has no receivers"
    );
    let socket = iface.socket();
    assert_eq!(
        receivers(iface.name()),
        1,
        "an open raw socket is one receiver"
    );
    drop(socket);
    assert_eq!(receivers(iface.name()), 0, "a closed socket is no receiver");
}
