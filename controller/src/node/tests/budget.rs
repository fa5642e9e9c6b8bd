//! The bus budget: a telemetry or bus setting that would put the node's telemetry and
//! heartbeat over `bus_budget_pct` of `bus_bitrate` is refused with the load it would give,
//! and changes nothing.

use super::*;
use proto::catalogue::defaults;
use proto::telemetry::BudgetRefusal;

fn accepted(r: Reply<'static>) {
    assert!(matches!(r, Reply::Value { .. }), "accepted: {r:?}");
}

fn over(r: Reply<'static>) -> BudgetRefusal {
    match r {
        Reply::BudgetExceeded(b) => b,
        r => panic!("refused over the budget: {r:?}"),
    }
}

#[test]
fn decimation_1_at_500_kbits_is_refused_with_its_load() {
    let mut b = Bench::new();
    assert_eq!(b.get(id::BUS_BITRATE), Value::U32(500));
    assert_eq!(b.get(id::BUS_BUDGET_PCT), Value::U32(30));
    let before = *b.node.config();
    let r = over(b.set(id::TELEMETRY_DECIMATION, Value::U32(1)));
    // Every channel (the default) at 10 kHz: 15,000 frames/s and 10 heartbeats of 160 bits.
    assert_eq!(r.load_permille.0, 4804);
    assert_eq!((r.budget_pct, r.bitrate_kbps.0), (30, 500));
    assert_eq!(*b.node.config(), before, "nothing changed");
    assert_eq!(
        b.get(id::TELEMETRY_DECIMATION),
        Value::U32(defaults::TELEMETRY_DECIMATION)
    );
    assert_eq!(b.get(id::REFUSED_WRITES), Value::U32(1));
    // z alone: 5,000 frames/s, still 160 % of the bus.
    accepted(b.set(id::TELEMETRY_CHANNELS, Value::U32(1)));
    let r = over(b.set(id::TELEMETRY_DECIMATION, Value::U32(1)));
    assert_eq!(r.load_permille.0, 1604);
}

#[test]
fn the_default_setting_is_within_the_budget() {
    let mut b = Bench::new();
    let c = *b.node.config();
    assert_eq!(c, NodeConfig::default());
    assert_eq!(
        c.bus_budget().check(c.traffic(c.stored_telemetry())),
        Ok(52)
    );
    accepted(b.set(
        id::TELEMETRY_DECIMATION,
        Value::U32(defaults::TELEMETRY_DECIMATION),
    ));
    accepted(b.set(id::TELEMETRY_CHANNELS, Value::U32(0x7F)));
    // The fastest z-and-i stream within 30 % of 500 kbit/s: decimation 6 (267 + 4 per-mille).
    accepted(b.set(id::TELEMETRY_CHANNELS, Value::U32(0b11)));
    accepted(b.set(id::TELEMETRY_DECIMATION, Value::U32(6)));
    assert_eq!(
        over(b.set(id::TELEMETRY_DECIMATION, Value::U32(5)))
            .load_permille
            .0,
        324
    );
    assert_eq!(b.node.config().telemetry_decimation, 6);
}

#[test]
fn a_bus_or_budget_change_that_puts_the_setting_over_is_refused() {
    let mut b = Bench::new();
    accepted(b.set(id::TELEMETRY_CHANNELS, Value::U32(0b11)));
    accepted(b.set(id::TELEMETRY_DECIMATION, Value::U32(10)));
    // 500 frames/s + 10 heartbeats: 164 per-mille of 500 kbit/s, 327 of 250 (326.4 rounded up).
    let r = over(b.set(id::BUS_BITRATE, Value::U32(250)));
    assert_eq!((r.load_permille.0, r.bitrate_kbps.0), (327, 250));
    assert_eq!(b.get(id::BUS_BITRATE), Value::U32(500));
    let r = over(b.set(id::BUS_BUDGET_PCT, Value::U32(15)));
    assert_eq!((r.load_permille.0, r.budget_pct), (164, 15));
    assert_eq!(b.get(id::BUS_BUDGET_PCT), Value::U32(30));
    // A faster heartbeat is traffic too: 10 ms adds 100 frames/s (32 per-mille).
    accepted(b.set(id::BUS_BUDGET_PCT, Value::U32(17)));
    let r = over(b.set(id::HEARTBEAT_MS, Value::U32(10)));
    assert_eq!(r.load_permille.0, 192);
    // A virtual bus (vcan, in-process) takes anything.
    accepted(b.set(id::BUS_BITRATE, Value::U32(0)));
    accepted(b.set(id::TELEMETRY_DECIMATION, Value::U32(1)));
    let r = over(b.set(id::BUS_BITRATE, Value::U32(1000)));
    assert_eq!(r.load_permille.0, 802); // 5000 + 10 heartbeats of 160 bits, of 1 Mbit/s
    accepted(b.set(id::TELEMETRY_DECIMATION, Value::U32(10)));
    // A faster bus makes room.
    accepted(b.set(id::BUS_BITRATE, Value::U32(1000)));
    accepted(b.set(id::HEARTBEAT_MS, Value::U32(10)));
    accepted(b.set(id::TELEMETRY_DECIMATION, Value::U32(6))); // 150 per-mille
    assert_eq!(
        over(b.set(id::TELEMETRY_DECIMATION, Value::U32(5)))
            .load_permille
            .0,
        176
    );
}

#[test]
fn a_session_stream_is_held_to_the_budget_too() {
    let mut b = Bench::new();
    b.open_session(0x5E55);
    accepted(b.set(id::TELEMETRY_CHANNELS, Value::U32(0x7F)));
    let r = over(b.set(id::TELEMETRY_DECIMATION, Value::U32(10)));
    assert_eq!(r.load_permille.0, 484);
    assert_eq!(
        b.node.telemetry().decimation,
        defaults::TELEMETRY_DECIMATION
    );
    accepted(b.set(id::TELEMETRY_DECIMATION, Value::U32(20)));
    assert_eq!(b.node.telemetry().decimation, 20);
    // 244 per-mille of 500 kbit/s: a budget of 20 % would not hold the session's stream,
    // although the stored setting (100 Hz) fits it.
    let r = over(b.set(id::BUS_BUDGET_PCT, Value::U32(20)));
    assert_eq!(r.load_permille.0, 244);
    assert_eq!(b.node.config().bus_budget_pct, 30);
}

#[test]
fn load_and_defaults_are_checked_and_boot_holds_a_stored_setting_to_it() {
    let mut b = Bench::new();
    assert_eq!(b.reply(Op::Save), Reply::Done); // 500 kbit/s, 30 %
    accepted(b.set(id::BUS_BITRATE, Value::U32(1000)));
    b.open_session(0x5E55);
    accepted(b.set(id::TELEMETRY_CHANNELS, Value::U32(0x7F)));
    accepted(b.set(id::TELEMETRY_DECIMATION, Value::U32(10))); // 242 per-mille of 1 Mbit/s
    // Loading the saved 500 kbit/s (or the factory's) would put the session's stream at
    // 484 per-mille: refused, nothing changes.
    let before = *b.node.config();
    assert_eq!(over(b.reply(Op::Load)).load_permille.0, 484);
    assert_eq!(over(b.reply(Op::Defaults)).bitrate_kbps.0, 500);
    assert_eq!(*b.node.config(), before);
    assert_eq!(b.close_session(0x5E55), Reply::Done);
    assert_eq!(b.reply(Op::Load), Reply::Done);
    assert_eq!(b.node.config().bus_bitrate_kbps, 500);

    // A record over its own budget (from a firmware without one) boots with the factory
    // telemetry setting.
    let mut buf = [0u8; storage::RECORD_MAX];
    let entries = [(id::TELEMETRY_DECIMATION, Value::U32(1).to_raw())];
    let n = storage::encode_record(entries.into_iter(), &mut buf);
    let mut store = MemStorage::default();
    storage::save_record(&mut store, storage::RecordKind::Params, &buf[..n]).unwrap();
    let b2 = Bench::with_storage(store);
    assert_eq!(*b2.node.config(), NodeConfig::default());
}
