//! The node's authentication policy for writes: freshness, lockout, verification budget.
//!
//! [`Guard::check`] decides whether an authenticated request ([`proto::auth`]) may be served.
//! It runs in the background context (the node's `poll`), never in the 10 kHz step, and does
//! at most [`MAX_VERIFY_PER_POLL`] MAC computations per poll ([`Guard::start_poll`] opens a
//! new budget): everything before the MAC is a comparison, so a flood of bad requests costs a
//! bounded few MACs per poll and the loop is never late because of it.
//!
//! The checks, cheapest first, each with its own typed refusal ([`AuthError`]):
//! 1. no key provisioned: [`AuthError::NotProvisioned`] (a node without a key serves no
//!    write); no trailer: [`AuthError::Unauthenticated`];
//! 2. trailer for another node: [`AuthError::WrongNode`];
//! 3. lockout in force: [`AuthError::LockedOut`] (no MAC computed: guessing costs the
//!    attacker time, not the node);
//! 4. freshness not above the last accepted one: [`AuthError::StaleFreshness`];
//! 5. this poll's MAC budget spent: [`AuthError::Busy`] (nothing counted against the sender);
//! 6. MAC wrong: [`AuthError::BadMac`].
//!
//! **Freshness across restarts without wearing flash.** The node persists a high-water mark
//! `reserved`, not every accepted value: accepting a value above `reserved` first stores
//! `reserved = value + FRESHNESS_BLOCK` (one write per [`FRESHNESS_BLOCK`] accepted
//! requests), and a restart treats every value up to the stored `reserved` as used. If that
//! write fails the request is refused ([`AuthError::Storage`]) and nothing is accepted.
//!
//! **Lockout.** A bad MAC or a stale freshness value counts as a failure; an unauthenticated
//! or wrong-node request does not (it proves nothing and costs nothing). After
//! [`LOCKOUT_THRESHOLD`] consecutive failures writes are refused for `lockout_s(level)` =
//! 1 s, 2 s, 4 s, ... [`MAX_LOCKOUT_S`], the level rising with each lockout; once a lockout
//! expires a single further failure starts the next, longer one. Requests refused during a
//! lockout do not extend it, so the rightful host gets in as soon as it ends. A correct
//! request resets failures and level. The level and whether a lockout was in force are
//! persisted when they change (never per failure), and a restart starts that lockout again
//! from the beginning: resetting the node never shortens it. Reads are never locked.
//! `docs/security.md` and `docs/performance.md` give the arithmetic.

use proto::NodeId;
use proto::auth::{AuthTrailer, Key};

/// MAC verifications per poll at most.
pub const MAX_VERIFY_PER_POLL: u8 = 2;
/// Freshness values reserved per write of the high-water mark.
pub const FRESHNESS_BLOCK: u32 = 1024;
/// Consecutive failures that engage the first lockout.
pub const LOCKOUT_THRESHOLD: u16 = 8;
/// Lockout level at which the delay stops growing.
pub const MAX_LOCKOUT_LEVEL: u8 = 10;
/// The longest lockout, s (at [`MAX_LOCKOUT_LEVEL`]).
pub const MAX_LOCKOUT_S: u64 = lockout_s(MAX_LOCKOUT_LEVEL);

/// Length of a lockout of `level` (1..), s: doubling from 1 s, capped at level
/// [`MAX_LOCKOUT_LEVEL`].
pub const fn lockout_s(level: u8) -> u64 {
    let l = if level > MAX_LOCKOUT_LEVEL {
        MAX_LOCKOUT_LEVEL
    } else {
        level
    };
    if l == 0 { 0 } else { 1 << (l - 1) }
}

/// Why an authenticated request was refused. Each changes nothing.
#[non_exhaustive]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AuthError {
    /// The node holds no key: it serves no write until provisioned.
    NotProvisioned,
    /// No authentication trailer.
    Unauthenticated,
    /// The trailer names another node.
    WrongNode,
    /// Writes are locked after repeated failures; `remaining_s` until they open (rounded up).
    LockedOut {
        /// Seconds until the lockout ends.
        remaining_s: u32,
    },
    /// The freshness value is not above the last one accepted (a replay or an old capture).
    StaleFreshness,
    /// This poll's verification budget is spent: retry (not counted as a failure).
    Busy,
    /// The MAC does not verify under the node's key.
    BadMac,
    /// The freshness high-water mark could not be stored: nothing accepted.
    Storage,
}

/// What the node persists of the guard (the security record).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct GuardState {
    /// Every freshness value up to this one counts as used after a restart.
    pub reserved: u32,
    /// Lockout level (0: none so far since the last correct request).
    pub level: u8,
    /// Whether a lockout was in force (or failures had reached the threshold) when stored.
    pub locked: bool,
}

impl GuardState {
    /// Length of [`GuardState::to_bytes`].
    pub const LEN: usize = 6;

    /// The record body: `reserved` (u32 LE), level, locked (0/1).
    pub fn to_bytes(&self) -> [u8; Self::LEN] {
        let r = self.reserved.to_le_bytes();
        [r[0], r[1], r[2], r[3], self.level, self.locked as u8]
    }

    /// Parses [`GuardState::to_bytes`]; `None` for anything else.
    pub fn from_bytes(b: &[u8]) -> Option<Self> {
        let b: &[u8; Self::LEN] = b.try_into().ok()?;
        let locked = match b[5] {
            0 => false,
            1 => true,
            _ => return None,
        };
        (b[4] <= MAX_LOCKOUT_LEVEL).then_some(GuardState {
            reserved: u32::from_le_bytes([b[0], b[1], b[2], b[3]]),
            level: b[4],
            locked,
        })
    }
}

/// Refusals counted by kind (all wrap).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct AuthCounters {
    /// Writes without a trailer (or to a node without a key).
    pub unauthenticated: u32,
    /// Trailers naming another node.
    pub wrong_node: u32,
    /// Requests refused during a lockout.
    pub locked_out: u32,
    /// Stale or reused freshness values.
    pub stale: u32,
    /// MACs that did not verify.
    pub bad_mac: u32,
    /// Lockouts engaged.
    pub lockouts: u32,
}

/// The authentication state of one node (see the module docs).
#[derive(Debug)]
pub struct Guard {
    node: NodeId,
    key: Option<Key>,
    /// The highest freshness value accepted (or reserved before a restart).
    last: u32,
    state: GuardState,
    failures: u16,
    locked_until_us: Option<u64>,
    verified_this_poll: u8,
    counters: AuthCounters,
}

impl Guard {
    /// The guard of `node` with `key` (none: every write is refused), restored from the
    /// stored `state` at power-up time `now_us`: freshness values up to `state.reserved` are
    /// used, and a stored lockout starts again in full.
    pub fn new(node: NodeId, key: Option<Key>, state: GuardState, now_us: u64) -> Self {
        let mut g = Guard {
            node,
            key,
            last: state.reserved,
            state,
            failures: 0,
            locked_until_us: None,
            verified_this_poll: 0,
            counters: AuthCounters::default(),
        };
        if state.locked {
            g.failures = LOCKOUT_THRESHOLD;
            g.locked_until_us = Some(now_us + lockout_s(state.level.max(1)) * 1_000_000);
        }
        g
    }

    /// Whether the node holds a key.
    pub fn has_key(&self) -> bool {
        self.key.is_some()
    }

    /// A new poll: its verification budget is available again.
    pub fn start_poll(&mut self) {
        self.verified_this_poll = 0;
    }

    /// The highest freshness value accepted so far (a host signs with a larger one).
    pub fn last_freshness(&self) -> u32 {
        self.last
    }

    /// What is persisted now.
    pub fn state(&self) -> GuardState {
        self.state
    }

    /// Refusals by kind.
    pub fn counters(&self) -> AuthCounters {
        self.counters
    }

    /// Seconds until the lockout in force ends (rounded up); 0 when writes are open.
    pub fn lockout_remaining_s(&self, now_us: u64) -> u32 {
        match self.locked_until_us {
            Some(t) if now_us < t => (t - now_us).div_ceil(1_000_000).min(u32::MAX as u64) as u32,
            _ => 0,
        }
    }

    /// Checks `request` (its encoded bytes) and its `trailer` at `now_us`. On success the
    /// freshness value is consumed (never accepted again); `persist` stores the guard's state
    /// when it changes (a new freshness block, a lockout engaged or cleared), and a failing
    /// store refuses the request. Refusals change nothing but the counters and the lockout.
    pub fn check(
        &mut self,
        request: &[u8],
        trailer: Option<&AuthTrailer>,
        now_us: u64,
        mut persist: impl FnMut(&GuardState) -> bool,
    ) -> Result<(), AuthError> {
        // Both counted as unauthenticated: neither proves anything nor costs a MAC.
        let (key, t) = match (self.key.as_ref(), trailer) {
            (Some(key), Some(t)) => (key, t),
            (key, _) => {
                self.counters.unauthenticated = self.counters.unauthenticated.wrapping_add(1);
                return Err(if key.is_none() {
                    AuthError::NotProvisioned
                } else {
                    AuthError::Unauthenticated
                });
            }
        };
        if t.node != self.node.get() {
            self.counters.wrong_node = self.counters.wrong_node.wrapping_add(1);
            return Err(AuthError::WrongNode);
        }
        let remaining_s = self.lockout_remaining_s(now_us);
        if remaining_s > 0 {
            self.counters.locked_out = self.counters.locked_out.wrapping_add(1);
            return Err(AuthError::LockedOut { remaining_s });
        }
        if t.freshness <= self.last {
            self.counters.stale = self.counters.stale.wrapping_add(1);
            self.fail(now_us, &mut persist);
            return Err(AuthError::StaleFreshness);
        }
        if self.verified_this_poll >= MAX_VERIFY_PER_POLL {
            return Err(AuthError::Busy);
        }
        self.verified_this_poll += 1;
        if !t.verifies(key, self.node, request) {
            self.counters.bad_mac = self.counters.bad_mac.wrapping_add(1);
            self.fail(now_us, &mut persist);
            return Err(AuthError::BadMac);
        }
        // Accepted: reserve a new block first if the value is past the stored mark.
        let mut next = self.state;
        if t.freshness > next.reserved {
            next.reserved = t.freshness.saturating_add(FRESHNESS_BLOCK);
        }
        next.level = 0;
        next.locked = false;
        if next != self.state && !persist(&next) {
            return Err(AuthError::Storage);
        }
        self.state = next;
        self.last = t.freshness;
        self.failures = 0;
        self.locked_until_us = None;
        Ok(())
    }

    fn fail(&mut self, now_us: u64, persist: &mut impl FnMut(&GuardState) -> bool) {
        self.failures = self.failures.saturating_add(1);
        if self.failures < LOCKOUT_THRESHOLD {
            return;
        }
        let level = self.state.level.saturating_add(1).min(MAX_LOCKOUT_LEVEL);
        self.locked_until_us = Some(now_us + lockout_s(level) * 1_000_000);
        self.counters.lockouts = self.counters.lockouts.wrapping_add(1);
        let next = GuardState {
            level,
            locked: true,
            ..self.state
        };
        // The lockout holds in RAM even if the store fails; the record catches up at the
        // next change.
        if persist(&next) {
            self.state = next;
        } else {
            self.state.level = level;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::vec::Vec;

    const NODE: NodeId = NodeId::DEFAULT;
    const REQ: &[u8] = &[1, 6, 2]; // any bytes: the guard does not decode them

    fn key() -> Key {
        Key::from_bytes([0x5A; 16])
    }

    fn signed(f: u32) -> AuthTrailer {
        AuthTrailer::sign(&key(), NODE, REQ, f)
    }

    fn bad(f: u32) -> AuthTrailer {
        let mut t = signed(f);
        t.mac[0] ^= 1;
        t
    }

    /// A guard and the records it stored.
    struct Bench {
        g: Guard,
        stored: Vec<GuardState>,
        fail_store: bool,
        t_us: u64,
    }

    impl Bench {
        fn new(state: GuardState) -> Self {
            Bench {
                g: Guard::new(NODE, Some(key()), state, 0),
                stored: Vec::new(),
                fail_store: false,
                t_us: 0,
            }
        }

        fn check(&mut self, t: Option<&AuthTrailer>) -> Result<(), AuthError> {
            self.g.start_poll();
            let (stored, fail) = (&mut self.stored, self.fail_store);
            self.g.check(REQ, t, self.t_us, |s| {
                if !fail {
                    stored.push(*s);
                }
                !fail
            })
        }
    }

    #[test]
    fn accepts_once_and_in_order_only() {
        let mut b = Bench::new(GuardState::default());
        assert_eq!(b.check(Some(&signed(1))), Ok(()));
        assert_eq!(b.check(Some(&signed(1))), Err(AuthError::StaleFreshness));
        assert_eq!(b.check(Some(&signed(5))), Ok(()));
        assert_eq!(b.check(Some(&signed(3))), Err(AuthError::StaleFreshness));
        assert_eq!(b.g.last_freshness(), 5);
        assert_eq!(b.g.counters().stale, 2);
    }

    #[test]
    fn typed_refusals() {
        let mut b = Bench::new(GuardState::default());
        assert_eq!(b.check(None), Err(AuthError::Unauthenticated));
        let other = AuthTrailer {
            node: 0x81,
            ..signed(1)
        };
        assert_eq!(b.check(Some(&other)), Err(AuthError::WrongNode));
        assert_eq!(b.check(Some(&bad(1))), Err(AuthError::BadMac));
        // Signed for another request: the MAC covers the request bytes.
        let for_other = AuthTrailer::sign(&key(), NODE, &[1, 6, 3], 1);
        assert_eq!(b.check(Some(&for_other)), Err(AuthError::BadMac));
        let c = b.g.counters();
        assert_eq!((c.unauthenticated, c.wrong_node, c.bad_mac), (1, 1, 2));
        // None of that consumed the freshness value.
        assert_eq!(b.check(Some(&signed(1))), Ok(()));
        // A node without a key refuses everything, signed or not.
        let mut keyless = Guard::new(NODE, None, GuardState::default(), 0);
        assert_eq!(
            keyless.check(REQ, Some(&signed(9)), 0, |_| true),
            Err(AuthError::NotProvisioned)
        );
        assert_eq!(
            keyless.check(REQ, None, 0, |_| true),
            Err(AuthError::NotProvisioned)
        );
        assert_eq!(keyless.counters().unauthenticated, 2);
    }

    #[test]
    fn freshness_is_reserved_in_blocks_and_survives_a_restart() {
        let mut b = Bench::new(GuardState::default());
        for f in 1..=FRESHNESS_BLOCK + 2 {
            assert_eq!(b.check(Some(&signed(f))), Ok(()), "{f}");
        }
        // One write for the first block, one when the block ran out.
        let marks: Vec<u32> = b.stored.iter().map(|s| s.reserved).collect();
        assert_eq!(
            marks,
            [1 + FRESHNESS_BLOCK, FRESHNESS_BLOCK + 2 + FRESHNESS_BLOCK]
        );
        // Restart from the stored record: every value up to the mark is used.
        let mut r = Bench::new(*b.stored.last().unwrap());
        assert_eq!(r.check(Some(&signed(2))), Err(AuthError::StaleFreshness));
        let mark = 2 * FRESHNESS_BLOCK + 2;
        assert_eq!(r.check(Some(&signed(mark))), Err(AuthError::StaleFreshness));
        assert_eq!(r.check(Some(&signed(mark + 1))), Ok(()));
    }

    #[test]
    fn a_failed_store_accepts_nothing() {
        let mut b = Bench::new(GuardState::default());
        b.fail_store = true;
        assert_eq!(b.check(Some(&signed(1))), Err(AuthError::Storage));
        assert_eq!(b.g.last_freshness(), 0);
        b.fail_store = false;
        assert_eq!(b.check(Some(&signed(1))), Ok(()));
    }

    #[test]
    fn mac_budget_per_poll() {
        let mut g = Guard::new(NODE, Some(key()), GuardState::default(), 0);
        g.start_poll();
        let mut macs = 0;
        for f in 1..=10 {
            match g.check(REQ, Some(&bad(f)), 0, |_| true) {
                Err(AuthError::BadMac) => macs += 1,
                Err(AuthError::Busy) => {}
                other => panic!("{other:?}"),
            }
        }
        assert_eq!(macs, MAX_VERIFY_PER_POLL);
        // Busy is not a failure: a correct request in the next poll gets in.
        g.start_poll();
        assert_eq!(g.check(REQ, Some(&signed(1)), 0, |_| true), Ok(()));
    }

    #[test]
    fn lockout_grows_does_not_extend_and_ends_for_the_right_key() {
        let mut b = Bench::new(GuardState::default());
        for f in 1..LOCKOUT_THRESHOLD as u32 {
            assert_eq!(b.check(Some(&bad(f))), Err(AuthError::BadMac));
        }
        assert_eq!(b.check(Some(&bad(99))), Err(AuthError::BadMac));
        assert_eq!(b.g.counters().lockouts, 1);
        assert_eq!(b.g.lockout_remaining_s(b.t_us), 1);
        assert_eq!(
            b.check(Some(&signed(100))),
            Err(AuthError::LockedOut { remaining_s: 1 })
        );
        // Refusals during the lockout do not extend it.
        b.t_us = 999_999;
        for _ in 0..1000 {
            assert!(matches!(
                b.check(Some(&bad(7))),
                Err(AuthError::LockedOut { .. })
            ));
        }
        b.t_us = 1_000_000;
        // One more failure after it ends starts the next, twice as long.
        assert_eq!(b.check(Some(&bad(101))), Err(AuthError::BadMac));
        assert_eq!(b.g.lockout_remaining_s(b.t_us), 2);
        assert_eq!(b.g.state().level, 2);
        b.t_us += 2_000_000;
        assert_eq!(b.check(Some(&signed(100))), Ok(()), "right key right after");
        assert_eq!(
            b.g.state(),
            GuardState {
                reserved: 100 + FRESHNESS_BLOCK,
                level: 0,
                locked: false
            }
        );
        assert_eq!(lockout_s(MAX_LOCKOUT_LEVEL + 5), MAX_LOCKOUT_S);
        assert_eq!(MAX_LOCKOUT_S, 512);
    }

    #[test]
    fn a_restart_keeps_the_lockout() {
        let mut b = Bench::new(GuardState::default());
        for f in 1..=LOCKOUT_THRESHOLD as u32 {
            let _ = b.check(Some(&bad(f)));
        }
        let stored = *b.stored.last().unwrap();
        assert_eq!(
            stored,
            GuardState {
                reserved: 0,
                level: 1,
                locked: true
            }
        );
        // Power-cycled half a second into the lockout: it starts again in full.
        let mut g = Guard::new(NODE, Some(key()), stored, 0);
        g.start_poll();
        assert_eq!(
            g.check(REQ, Some(&signed(1)), 500_000, |_| true),
            Err(AuthError::LockedOut { remaining_s: 1 })
        );
        // And a single failure after it relocks at the next level.
        g.start_poll();
        assert_eq!(
            g.check(REQ, Some(&bad(2)), 1_000_000, |_| true),
            Err(AuthError::BadMac)
        );
        assert_eq!(g.lockout_remaining_s(1_000_000), 2);
    }

    #[test]
    fn state_record_roundtrip() {
        let s = GuardState {
            reserved: 0xDEAD_BEEF,
            level: 3,
            locked: true,
        };
        assert_eq!(GuardState::from_bytes(&s.to_bytes()), Some(s));
        let mut b = s.to_bytes();
        b[5] = 2;
        assert_eq!(GuardState::from_bytes(&b), None);
        b[5] = 0;
        b[4] = MAX_LOCKOUT_LEVEL + 1;
        assert_eq!(GuardState::from_bytes(&b), None);
        assert_eq!(GuardState::from_bytes(&b[..5]), None);
    }
}
