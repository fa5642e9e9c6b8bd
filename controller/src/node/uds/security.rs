//! `27` SecurityAccess, level 1 (`27 01` requestSeed, `27 02` sendKey).
//!
//! **Seed.** 16 bytes, AES-128-CMAC under the node's key of a purpose byte
//! ([`proto::uds::TAG_SEED`]), the node id, a counter that never repeats within a power cycle,
//! the clock and an entropy pool (the firmware's TRNG through [`Node::add_entropy`], and the
//! low bits of every step's measurement). A CMAC is a pseudo-random function: without the key
//! nobody can predict a seed, and a seed never repeats while its input does not.
//!
//! **Key.** The full 16-byte [`proto::auth::security_access_key`] of the seed: CMAC of
//! `TAG_SECURITY_ACCESS || node id || seed`, compared in constant time. A seed answers one
//! `27 02` only, right or wrong.
//!
//! **Lockout.** The third wrong key in a row is NRC 0x36 and starts a 10 s delay during which
//! `27 01` is NRC 0x37. The delay also runs for 10 s from every power-up, so a reset (or a
//! power cycle) never shortens it and the rate of guesses stays at most three per 10 s
//! without a non-volatile attempt counter.

use proto::auth::{Key, TAG_SECURITY_ACCESS};
use proto::uds::{Nrc, TAG_SEED};

use super::services::{Outcome, exact_len, positive, sub_function};
use crate::capture::RingStore;
use crate::node::Node;
use crate::node::storage::Storage;

/// Length of a seed and of a key, bytes.
pub const SEED_LEN: usize = 16;
/// Wrong keys in a row that start the delay.
pub const MAX_ATTEMPTS: u8 = 3;
/// The delay after [`MAX_ATTEMPTS`] wrong keys, and after power-up, µs.
pub const DELAY_US: u64 = 10_000_000;

/// Security-access state that is not reset by a session change (the lockout and the seed
/// generator); the unlocked level itself lives with the session.
#[derive(Debug, Clone)]
pub(crate) struct Guard {
    key: Option<Key>,
    /// The seed of the last `27 01`, until one `27 02` consumes it.
    seed: Option<[u8; SEED_LEN]>,
    attempts: u8,
    /// `27 01` is refused before this time (µs); `None` until the first poll sets the
    /// power-up delay.
    delay_until_us: Option<u64>,
    counter: u32,
    pool: u64,
    /// End of a lockout delay after too many wrong keys (µs; not the power-up delay).
    lockout_until: Option<u64>,
    /// A key was tried in this operation cycle (the lockout's test has run).
    tried: bool,
}

impl Default for Guard {
    fn default() -> Self {
        Guard {
            key: None,
            seed: None,
            attempts: 0,
            delay_until_us: None,
            counter: 0,
            pool: 0x6A09_E667_F3BC_C908,
            lockout_until: None,
            tried: false,
        }
    }
}

impl Guard {
    /// Mixes 8 bytes of entropy into the pool (a multiply and a rotate: cheap in any context).
    pub fn mix(&mut self, word: u64) {
        self.pool = (self.pool ^ word)
            .wrapping_mul(0x9E37_79B9_7F4A_7C15)
            .rotate_left(29);
    }

    /// The lockout DTC's test: failing during a lockout, passing once keys were tried
    /// without one, not run before.
    pub fn lockout_result(&self, now_us: u64) -> Option<bool> {
        if self.lockout_until.is_some_and(|t| now_us < t) {
            Some(true)
        } else {
            self.tried.then_some(false)
        }
    }

    fn delay_active(&mut self, now_us: u64) -> bool {
        let until = *self.delay_until_us.get_or_insert(now_us + DELAY_US);
        now_us < until
    }
}

impl<S: Storage, R: RingStore> Node<S, R> {
    /// The node's provisioned key (from its `controller::security::KeyStore` at boot: local
    /// code, never a bus request); without one, `27 01` is NRC 0x22 and nothing can unlock.
    /// With one, every state-changing protocol request must be signed with it (`node::auth`).
    pub fn set_security_key(&mut self, key: Option<Key>) {
        self.set_write_key(key.clone());
        self.uds.guard.key = key;
    }

    /// Entropy for the seeds (a TRNG word at boot or now and then; any bytes help, none hurt).
    pub fn add_entropy(&mut self, bytes: &[u8]) {
        for chunk in bytes.chunks(8) {
            let mut w = [0u8; 8];
            w[..chunk.len()].copy_from_slice(chunk);
            self.uds.guard.mix(u64::from_le_bytes(w));
        }
    }

    /// `27`: SecurityAccess level 1 (extended session only, checked by the caller).
    pub(super) fn security_access(&mut self, b: &[u8], out: &mut [u8]) -> Result<Outcome, Nrc> {
        let (sub, suppress) = sub_function(b)?;
        match sub {
            0x01 => {
                exact_len(b, 2)?;
                if self.uds.state.unlocked {
                    // Already unlocked: the all-zero seed (ISO 14229-1).
                    let mut data = [0u8; 1 + SEED_LEN];
                    data[0] = 0x01;
                    return positive(out, 0x27, &data, suppress);
                }
                let now = self.now_us;
                if self.uds.guard.delay_active(now) {
                    return Err(Nrc::RequiredTimeDelayNotExpired);
                }
                let seed = self.fresh_seed().ok_or(Nrc::ConditionsNotCorrect)?;
                self.uds.guard.seed = Some(seed);
                let mut data = [0u8; 1 + SEED_LEN];
                data[0] = 0x01;
                data[1..].copy_from_slice(&seed);
                positive(out, 0x27, &data, suppress)
            }
            0x02 => {
                exact_len(b, 2 + SEED_LEN)?;
                let seed = self
                    .uds
                    .guard
                    .seed
                    .take()
                    .ok_or(Nrc::RequestSequenceError)?;
                self.uds.guard.tried = true;
                let node = self.id.get();
                let right = self.uds.guard.key.as_ref().is_some_and(|k| {
                    k.verify_cmac(&[&[TAG_SECURITY_ACCESS, node], &seed], &b[2..])
                });
                if right {
                    self.uds.guard.attempts = 0;
                    self.uds.guard.lockout_until = None;
                    self.uds.state.unlocked = true;
                    return positive(out, 0x27, &[0x02], suppress);
                }
                let g = &mut self.uds.guard;
                g.attempts += 1;
                if g.attempts >= MAX_ATTEMPTS {
                    g.attempts = 0;
                    g.delay_until_us = Some(self.now_us + DELAY_US);
                    g.lockout_until = g.delay_until_us;
                    return Err(Nrc::ExceedNumberOfAttempts);
                }
                Err(Nrc::InvalidKey)
            }
            _ => Err(Nrc::SubFunctionNotSupported),
        }
    }

    fn fresh_seed(&mut self) -> Option<[u8; SEED_LEN]> {
        let node = self.id.get();
        let now = self.now_us;
        let g = &mut self.uds.guard;
        let key = g.key.as_ref()?;
        g.counter = g.counter.wrapping_add(1);
        let seed = key.cmac(&[
            &[TAG_SEED, node],
            &g.counter.to_le_bytes(),
            &now.to_le_bytes(),
            &g.pool.to_le_bytes(),
        ]);
        // The seed feeds the pool back: the next one differs even at the same clock.
        g.mix(u64::from_le_bytes([
            seed[0], seed[1], seed[2], seed[3], seed[4], seed[5], seed[6], seed[7],
        ]));
        Some(seed)
    }

    /// Starts the power-up delay at the first poll (called every poll; cheap).
    pub(super) fn arm_security_delay(&mut self) {
        let now = self.now_us;
        self.uds.guard.delay_active(now);
    }
}
