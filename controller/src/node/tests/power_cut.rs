//! Power cut at every byte operation of a save: the node starts with the old or the new
//! parameter set, never a mix, never factory defaults while a valid slot exists; the same for
//! the security record (freshness high-water mark and lockout) and the DTC memory.

use super::*;
use crate::security::GuardState;
use storage::{PowerCut, RecordKind, load_record, save_record};

fn params_record(g_ob: f32, kp: f32, decimation: u32) -> Vec<u8> {
    let mut buf = [0u8; storage::RECORD_MAX];
    let entries = [
        (id::G_OB, Value::F32(g_ob).to_raw()),
        (id::KP, Value::F32(kp).to_raw()),
        (id::TELEMETRY_DECIMATION, Value::U32(decimation).to_raw()),
    ];
    let n = storage::encode_record(entries.into_iter(), &mut buf);
    buf[..n].to_vec()
}

/// Byte operations of a save of `payload` onto `before`.
fn ops(before: &MemStorage, kind: RecordKind, payload: &[u8]) -> usize {
    let mut probe = PowerCut {
        inner: before.clone(),
        budget: usize::MAX,
    };
    save_record(&mut probe, kind, payload).unwrap();
    usize::MAX - probe.budget
}

#[test]
fn a_cut_save_boots_the_old_or_the_new_set() {
    let kp0 = Params::default().kp;
    let (old, new) = ((0.3, kp0 * 0.9, 20), (0.7, kp0 * 1.1, 40));
    let mut before = MemStorage::default();
    save_record(
        &mut before,
        RecordKind::Params,
        &params_record(0.1, kp0, 10),
    )
    .unwrap();
    save_record(
        &mut before,
        RecordKind::Params,
        &params_record(old.0, old.1, old.2),
    )
    .unwrap();
    let payload = params_record(new.0, new.1, new.2);
    let total = ops(&before, RecordKind::Params, &payload);
    let mut first_new = None;
    for cut in 0..=total {
        let mut store = PowerCut {
            inner: before.clone(),
            budget: cut,
        };
        let _ = save_record(&mut store, RecordKind::Params, &payload);
        let node = Node::new(NODE, store.inner);
        let p = node.boot_params();
        let got = (p.g_ob, p.kp, node.config().telemetry_decimation);
        assert_eq!(
            node.flags() & NodeState::FLAG_STORE_DEFAULTED,
            0,
            "cut {cut}"
        );
        if got == new {
            first_new.get_or_insert(cut);
        } else {
            assert_eq!(got, old, "cut after {cut} of {total} byte operations");
            assert!(first_new.is_none(), "old again at cut {cut} after new");
        }
    }
    // The old set up to the last CRC byte (after the whole erase and the program of the
    // header and payload); the new one from there (only 0xFF padding may be left to program).
    let switch = first_new.unwrap();
    let page = storage::Geometry::DEFAULT.page_size;
    assert!(switch > page + 12 + payload.len() + 3, "{switch}");
    assert!(
        total - switch < storage::Geometry::DEFAULT.program_unit,
        "{switch} {total}"
    );
}

#[test]
fn a_cut_security_record_keeps_the_old_or_the_new_state() {
    let old = GuardState {
        reserved: 2048,
        level: 0,
        locked: false,
    };
    let new = GuardState {
        reserved: 2048,
        level: 3,
        locked: true,
    };
    let mut before = MemStorage::default();
    save_record(&mut before, RecordKind::Security, &old.to_bytes()).unwrap();
    let total = ops(&before, RecordKind::Security, &new.to_bytes());
    assert_eq!(
        total,
        256 + 24,
        "one page erased, 22 bytes programmed in 8-byte units"
    );
    for cut in 0..=total {
        let mut store = PowerCut {
            inner: before.clone(),
            budget: cut,
        };
        let _ = save_record(&mut store, RecordKind::Security, &new.to_bytes());
        let mut buf = [0u8; 16];
        let n = load_record(&mut store.inner, RecordKind::Security, &mut buf).unwrap();
        let got = GuardState::from_bytes(&buf[..n]).unwrap();
        assert!(got == old || got == new, "cut {cut}: {got:?}");
        if cut <= 256 + 12 + GuardState::LEN + 3 {
            assert_eq!(got, old, "cut {cut}: new before its CRC was complete");
        }
    }
}

/// The DTC memory's record, cut at every byte operation of its save: a node started from the
/// flash afterwards holds the old or the new DTC memory, whole.
#[test]
fn a_cut_dtc_record_boots_the_old_or_the_new_memory() {
    use crate::node::uds::dtc::RECORD_LEN;
    let encode = |b: &Bench| {
        let mut rec = [0u8; RECORD_LEN];
        b.node.dtcs().encode(&mut rec);
        rec
    };
    // Old: what a fresh node stores; new: after a host session timed out (the comm DTC).
    let mut b = Bench::new();
    b.steps(10);
    let old = encode(&b);
    assert!(matches!(b.open_session(0xD1A6), Reply::Session { .. }));
    b.steps(15_000);
    let new = encode(&b);
    assert_ne!(old, new, "the timeout is in the DTC memory");
    let mut before = MemStorage::default();
    save_record(&mut before, RecordKind::Dtc, &old).unwrap();
    let total = ops(&before, RecordKind::Dtc, &new);
    // What a node boots with from each record whole (a power-up starts a new operation cycle,
    // so that is not the record's bytes).
    let mut after = before.clone();
    save_record(&mut after, RecordKind::Dtc, &new).unwrap();
    let (old, new_record) = (encode(&Bench::with_storage(before.clone())), new);
    let new = encode(&Bench::with_storage(after));
    assert_ne!(old, new);
    let (mut saw_old, mut saw_new) = (false, false);
    for cut in 0..=total {
        let mut store = PowerCut {
            inner: before.clone(),
            budget: cut,
        };
        let _ = save_record(&mut store, RecordKind::Dtc, &new_record);
        let booted = encode(&Bench::with_storage(store.inner));
        assert!(booted == old || booted == new, "cut {cut}: a mix");
        saw_old |= booted == old;
        saw_new |= booted == new;
    }
    assert!(
        saw_old && saw_new,
        "cuts before and after the record completed"
    );
}
