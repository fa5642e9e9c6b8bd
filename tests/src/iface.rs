//! vcan interfaces by name: created over netlink (root, as in the VM) or taken from the
//! `VCAN_IFACES` pool of existing interfaces, and receiver counting from `/proc/net/can`.

use std::collections::HashMap;
use std::sync::{Mutex, OnceLock};
use std::time::Duration;

use socketcan::nl::Mtu;
use socketcan::{CanFdSocket, CanInterface, CanSocket, Socket};

use crate::DEFAULT_TIMEOUT;

/// Classic CAN (MTU 16) or CAN FD (MTU 72).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum IfaceKind {
    /// Classic CAN only.
    Classic,
    /// CAN FD and classic frames.
    Fd,
}

/// A vcan interface that is up and ready. Deleted on drop when this process created it.
#[derive(Debug)]
pub struct Iface {
    name: String,
    kind: IfaceKind,
    created: Option<CanInterface>,
}

/// Classic vcan interface for the name `name` (see [`Iface::get`]).
pub fn vcan(name: &str) -> Iface {
    Iface::get(name, IfaceKind::Classic)
}

/// CAN FD vcan interface (MTU 72) for the name `name` (see [`Iface::get`]).
pub fn vcan_fd(name: &str) -> Iface {
    Iface::get(name, IfaceKind::Fd)
}

impl Iface {
    /// Gets an interface for `name`, up and with the MTU of `kind`; panics with the reason when
    /// it cannot.
    ///
    /// With `VCAN_IFACES` set, takes the next unused interface of that list (the same one
    /// again for the same `name` within this process) and only checks or sets its MTU.
    /// Otherwise uses the interface `name`, creating it over netlink when missing (needs root,
    /// as in the VM).
    pub fn get(name: &str, kind: IfaceKind) -> Self {
        assert!(
            !name.is_empty() && name.len() < 16,
            "interface name {name:?} must have 1 to 15 characters"
        );
        let (actual, create) = match pool_entry(name) {
            Some(actual) => (actual, false),
            None => (name.to_owned(), true),
        };
        let created = match CanInterface::open(&actual) {
            Ok(existing) => {
                configure(&existing, &actual, kind);
                None
            }
            Err(_) if create => {
                let new = CanInterface::create_vcan(&actual, None).unwrap_or_else(|e| {
                    panic!(
                        "cannot create vcan interface {actual}: {e} (needs root and the vcan \
                         module; tools/vcan-run uses a VM where the kernel has none)"
                    )
                });
                configure(&new, &actual, kind);
                Some(new)
            }
            Err(e) => panic!("interface {actual} from VCAN_IFACES cannot be opened: {e}"),
        };
        Self {
            name: actual,
            kind,
            created,
        }
    }

    /// The real interface name, to give to sockets and tools.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// Classic or FD.
    pub fn kind(&self) -> IfaceKind {
        self.kind
    }

    /// A classic raw socket bound to this interface, with [`DEFAULT_TIMEOUT`] as read timeout.
    pub fn socket(&self) -> CanSocket {
        let s = CanSocket::open(&self.name)
            .unwrap_or_else(|e| panic!("cannot open a CAN socket on {}: {e}", self.name));
        s.set_read_timeout(DEFAULT_TIMEOUT)
            .expect("set read timeout");
        s
    }

    /// An FD-enabled raw socket bound to this interface (receives classic and FD frames), with
    /// [`DEFAULT_TIMEOUT`] as read timeout.
    pub fn fd_socket(&self) -> CanFdSocket {
        let s = CanFdSocket::open(&self.name)
            .unwrap_or_else(|e| panic!("cannot open a CAN FD socket on {}: {e}", self.name));
        s.set_read_timeout(DEFAULT_TIMEOUT)
            .expect("set read timeout");
        s
    }
}

impl Drop for Iface {
    fn drop(&mut self) {
        if let Some(iface) = self.created.take() {
            // Best effort: the VM is thrown away anyway, a host keeps a stale link otherwise.
            let _ = iface.delete();
        }
    }
}

fn configure(iface: &CanInterface, name: &str, kind: IfaceKind) {
    let want = match kind {
        IfaceKind::Classic => Mtu::Standard,
        IfaceKind::Fd => Mtu::Fd,
    };
    let details = iface
        .details()
        .unwrap_or_else(|e| panic!("cannot read details of {name}: {e}"));
    if details.mtu != Some(want) {
        // vcan refuses an MTU change while up.
        let changed = iface
            .bring_down()
            .and_then(|()| iface.set_mtu(want))
            .map_err(|e| e.to_string());
        if let Err(e) = changed {
            panic!(
                "interface {name} needs MTU {} ({kind:?}): {e}; as root: ip link set {name} mtu {}",
                want as u32, want as u32
            );
        }
    }
    if !details.is_up || details.mtu != Some(want) {
        iface.bring_up().unwrap_or_else(|e| {
            panic!("cannot bring {name} up: {e}; as root: ip link set {name} up")
        });
    }
}

/// The `VCAN_IFACES` entry for `name`, or `None` when the variable is unset.
fn pool_entry(name: &str) -> Option<String> {
    let pool = std::env::var("VCAN_IFACES").ok()?;
    let pool: Vec<String> = pool
        .split(',')
        .map(str::trim)
        .filter(|s| !s.is_empty())
        .map(str::to_owned)
        .collect();
    static TAKEN: OnceLock<Mutex<HashMap<String, String>>> = OnceLock::new();
    let mut taken = TAKEN
        .get_or_init(Default::default)
        .lock()
        .unwrap_or_else(|p| p.into_inner());
    if let Some(actual) = taken.get(name) {
        return Some(actual.clone());
    }
    let free = pool
        .iter()
        .find(|p| !taken.values().any(|t| t == *p))
        .unwrap_or_else(|| {
            panic!(
                "VCAN_IFACES has {} interfaces, all in use; {name} needs one more",
                pool.len()
            )
        })
        .clone();
    taken.insert(name.to_owned(), free.clone());
    Some(free)
}

/// Number of CAN receivers (raw socket filters, ISO-TP and BCM sockets) registered on `iface`,
/// summed over the kernel's receive lists in `/proc/net/can/rcvlist_*`.
pub fn receivers(iface: &str) -> usize {
    const LISTS: [&str; 6] = ["all", "fil", "inv", "sff", "eff", "err"];
    LISTS
        .iter()
        .filter_map(|l| std::fs::read_to_string(format!("/proc/net/can/rcvlist_{l}")).ok())
        .map(|text| {
            text.lines()
                // Entries start with the device name; "(dev: no entry)" lines do not.
                .filter(|line| line.split_whitespace().next() == Some(iface))
                .count()
        })
        .sum()
}

/// Waits until at least `count` receivers listen on `iface` (see [`receivers`]), e.g. until a
/// spawned `candump` has bound its socket; panics after `timeout`.
pub fn wait_for_receivers(iface: &str, count: usize, timeout: Duration) {
    crate::wait_until(
        &format!("{count} CAN receiver(s) on {iface}"),
        timeout,
        || receivers(iface) >= count,
    );
}
