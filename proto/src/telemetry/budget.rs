//! The bus budget: the share of its bus a node may fill with what it sends unasked
//! (telemetry and heartbeat), worst case with bit stuffing. The node refuses a setting that
//! would exceed it and `host-tool` refuses it before sending; both call [`BusBudget::check`],
//! so they agree to the per-mille.
//!
//! Every frame of the node is an extended (29-bit id) data frame of 8 bytes. Its length on
//! the wire ([`super::frame_bits`]) is
//!
//! - nominal: `54 + 8 n` bits that stuffing can touch (SOF 1, identifier 11, SRR 1, IDE 1,
//!   identifier 18, RTR 1, r1 r0 2, DLC 4, data `8 n`, CRC 15) plus 13 that it cannot (CRC
//!   delimiter 1, ACK slot and delimiter 2, EOF 7, intermission 3): `67 + 8 n`, 131 for
//!   `n = 8`;
//! - worst case: one stuff bit after every 4 bits of the stuffable part past the first,
//!   `floor((54 + 8 n - 1) / 4)` more: 160 bits for `n = 8`.
//!
//! The load is computed from the worst case, in exact integer arithmetic and rounded up to
//! the next per-mille, so a setting is within its budget exactly when its load in per-mille
//! is at most ten times the budget in percent.
//!
//! A bitrate of 0 is a virtual bus without one (vcan, the simulator's in-process bus): it
//! takes anything, and nothing is refused (`vcan-sim demo` streams every 10 kHz sample so).

use postcard_schema::Schema;
use serde::{Deserialize, Serialize};

use super::bus_load::{frame_bits, frames_per_pair};
use super::{ChannelMask, LOOP_RATE_HZ};
use crate::wire::U16Le;

/// The node's bus and the share of it the node may fill.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BusBudget {
    /// Bus bitrate, kbit/s (`bus_bitrate`); 0: a virtual bus, no budget.
    pub bitrate_kbps: u32,
    /// Share of the bus the node's telemetry and heartbeat may take, % (`bus_budget_pct`).
    pub budget_pct: u32,
}

/// What the node sends unasked: its telemetry stream and its heartbeat.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Traffic {
    /// One telemetry sample every this many control steps (0 counts as 1).
    pub decimation: u32,
    /// Channels streamed (none: no telemetry frames).
    pub channels: ChannelMask,
    /// Heartbeat period, ms (0: no heartbeat).
    pub heartbeat_ms: u32,
}

/// Worst-case load of `traffic` on a bus of `bitrate_kbps`, per-mille, rounded up
/// (`u32::MAX` for a bitrate of 0).
pub fn worst_case_permille(traffic: Traffic, bitrate_kbps: u32) -> u32 {
    if bitrate_kbps == 0 {
        return u32::MAX;
    }
    let (_, bits) = frame_bits(true, crate::frame::PADDED_LEN);
    let bits = u64::from(bits);
    let decimation = u64::from(traffic.decimation.max(1));
    let pair_frames = u64::from(frames_per_pair(traffic.channels));
    // Bits per second as a fraction num / den: telemetry is LOOP_RATE / (2 decimation) pairs
    // a second, the heartbeat 1000 / heartbeat_ms frames.
    let telemetry = u64::from(LOOP_RATE_HZ) * pair_frames * bits;
    let (num, den) = match u64::from(traffic.heartbeat_ms) {
        0 => (telemetry, 2 * decimation),
        hb => (
            telemetry * hb + 1000 * bits * 2 * decimation,
            2 * decimation * hb,
        ),
    };
    // per-mille = bits/s / (kbit/s); every factor is far below 2^20, so nothing overflows.
    let den = den * u64::from(bitrate_kbps);
    num.div_ceil(den).min(u64::from(u32::MAX)) as u32
}

impl BusBudget {
    /// Whether the bus is a virtual one without a bitrate (no budget).
    pub const fn is_virtual(&self) -> bool {
        self.bitrate_kbps == 0
    }

    /// The budget in per-mille.
    pub const fn budget_permille(&self) -> u32 {
        self.budget_pct.saturating_mul(10)
    }

    /// The worst-case load of `traffic` in per-mille if it is within the budget, else the
    /// refusal that says by how much it is not. On a virtual bus (bitrate 0) always `Ok(0)`.
    pub fn check(&self, traffic: Traffic) -> Result<u32, BudgetRefusal> {
        if self.is_virtual() {
            return Ok(0);
        }
        let load = worst_case_permille(traffic, self.bitrate_kbps);
        if load <= self.budget_permille() {
            Ok(load)
        } else {
            Err(BudgetRefusal {
                load_permille: U16Le(load.min(u32::from(u16::MAX)) as u16),
                budget_pct: self.budget_pct.min(u32::from(u8::MAX)) as u8,
                bitrate_kbps: U16Le(self.bitrate_kbps.min(u32::from(u16::MAX)) as u16),
            })
        }
    }
}

/// A setting refused because the node's traffic would exceed its bus budget (the answer
/// [`crate::Reply::BudgetExceeded`]): nothing changed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Schema)]
pub struct BudgetRefusal {
    /// Worst-case load the setting would give, per-mille of the bus (saturating at 65535).
    pub load_permille: U16Le,
    /// The budget, % of the bus.
    pub budget_pct: u8,
    /// The bus bitrate the load is computed for, kbit/s.
    pub bitrate_kbps: U16Le,
}

impl core::fmt::Display for BudgetRefusal {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        let load = self.load_permille.0;
        write!(
            f,
            "telemetry and heartbeat would load the {} kbit/s bus to {}{}.{} % worst case with bit \
             stuffing, over the budget of {} % (bus_budget_pct); nothing changed",
            self.bitrate_kbps.0,
            if load == u16::MAX { "at least " } else { "" },
            load / 10,
            load % 10,
            self.budget_pct
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::catalogue::defaults;
    use crate::telemetry::bus_load;

    const DEFAULT: BusBudget = BusBudget {
        bitrate_kbps: defaults::BUS_BITRATE,
        budget_pct: defaults::BUS_BUDGET_PCT,
    };

    fn traffic(decimation: u32, channels: u32, heartbeat_ms: u32) -> Traffic {
        Traffic {
            decimation,
            channels: ChannelMask(channels),
            heartbeat_ms,
        }
    }

    #[test]
    fn agrees_with_the_bus_load_calculator() {
        for (d, m, hb) in [
            (100, 0x7F, 100),
            (10, 0x03, 100),
            (1, 0x01, 0),
            (7, 0x40, 33),
        ] {
            for kbps in [125, 500, 1000] {
                let exact = bus_load(d, ChannelMask(m), hb).load(kbps * 1000).1 * 1000.0;
                let permille = worst_case_permille(traffic(d, m, hb), kbps);
                assert!(
                    permille as f32 >= exact - 1e-3 && (permille as f32) < exact + 1.0,
                    "{d} {m:#x} {hb} at {kbps}: {permille} vs {exact}"
                );
            }
        }
    }

    #[test]
    fn the_default_setting_is_within_the_default_budget() {
        let t = traffic(
            defaults::TELEMETRY_DECIMATION,
            defaults::TELEMETRY_CHANNELS,
            defaults::HEARTBEAT_MS,
        );
        // 150 telemetry + 10 heartbeat frames/s of 160 bits: 25,600 bit/s, 51.2 per-mille.
        assert_eq!(DEFAULT.check(t), Ok(52));
    }

    #[test]
    fn decimation_1_at_500_kbits_is_refused_with_its_load() {
        // Displacement alone: 5,000 frames/s + 10 heartbeats of 160 bits = 801,600 bit/s.
        let r = DEFAULT.check(traffic(1, 0x01, 100)).unwrap_err();
        assert_eq!(r.load_permille, U16Le(1604));
        assert_eq!((r.budget_pct, r.bitrate_kbps), (30, U16Le(500)));
        let text = std::format!("{r}");
        assert!(text.contains("160.4 %"), "{text}");
        assert!(text.contains("30 %"), "{text}");
        // Every channel: 15,000 frames/s.
        let r = DEFAULT.check(traffic(1, 0x7F, 100)).unwrap_err();
        assert_eq!(r.load_permille, U16Le(4804));
    }

    #[test]
    fn the_budget_is_inclusive_and_exact() {
        // 300 per-mille of 500 kbit/s is 150,000 bit/s: 937.5 frames/s of 160 bits. Channel
        // z alone with no heartbeat, decimation d: 5000 / d frames/s.
        let at = |d| worst_case_permille(traffic(d, 0x01, 0), 500);
        assert_eq!(at(5), 320); // 1000 frames/s
        assert_eq!(at(6), 267);
        assert!(DEFAULT.check(traffic(5, 0x01, 0)).is_err());
        assert_eq!(DEFAULT.check(traffic(6, 0x01, 0)), Ok(267));
        // Exactly at the budget: 937.5 frames/s is d = 16/3, not an integer; 25 % of
        // 640 kbit/s is 160,000 bit/s = 1000 frames/s at d = 5: accepted.
        let b = BusBudget {
            bitrate_kbps: 640,
            budget_pct: 25,
        };
        assert_eq!(b.check(traffic(5, 0x01, 0)), Ok(250));
    }

    #[test]
    fn no_channels_leaves_the_heartbeat_and_extremes_saturate() {
        assert_eq!(worst_case_permille(traffic(1, 0, 100), 500), 4); // 1600 bit/s: 3.2
        assert_eq!(worst_case_permille(traffic(1, 0, 0), 500), 0);
        assert_eq!(worst_case_permille(traffic(1, 0x7F, 10), 0), u32::MAX);
        let r = BusBudget {
            bitrate_kbps: 10,
            budget_pct: 1,
        }
        .check(traffic(1, 0x7F, 10))
        .unwrap_err();
        assert_eq!(r.load_permille, U16Le(u16::MAX));
        assert!(std::format!("{r}").contains("at least 6553.5 %"));
        let virtual_bus = BusBudget {
            bitrate_kbps: 0,
            budget_pct: 1,
        };
        assert_eq!(virtual_bus.check(traffic(1, 0x7F, 10)), Ok(0));
    }
}
