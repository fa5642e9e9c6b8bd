//! Latched fault flags (a small bitflags-like set) and the supervision thresholds.
//!
//! What the loop does on each fault (see [`crate::Controller::step`]):
//!
//! | fault | detection | reaction |
//! | --- | --- | --- |
//! | [`Faults::SENSOR_RANGE`] | displacement code at a rail or outside 0.25-2.75 V by more than [`SENSOR_MARGIN_V`] | the sample is not used; the last command is held for up to [`SENSOR_HOLD_SAMPLES`] (glitch ride-through), then the command is 0 V: without a position there is no way to levitate, and no current is the only command whose effect is known (the rotor lands on the protective bearing, which is built for it). All states are reset and the bearing is landed; the node lifts off again once the fault is cleared (`crate::node::recovery`). |
//! | [`Faults::CLEARANCE`] | `|z| >= ` [`CLEARANCE_TRIP_M`] (at or within 30 µm of the ±0.3 mm protective bearing) | drop to PID; the integrator and both observers are reset on every such sample (contact forces wind them up with nothing the model knows); P and D (its history kept) lift the rotor off a passing contact; a rotor still on the bearing after [`crate::supervisor::STUCK_ON_BEARING_SAMPLES`] is landed (coil off) for a lift-off. |
//! | [`Faults::NON_FINITE`] | a non-finite PID output or estimate | all states reset, the last (finite) command is repeated for this step, drop to PID. |
//! | [`Faults::SATURATION`] | command at the limit for [`SATURATION_TRIP_SAMPLES`] consecutive samples | drop to PID and reset the observers (if a diverging estimate drives the saturation, removing it is the recovery). |
//! | [`Faults::CURRENT_SENSOR`] | current code at a rail or `|i| >` [`CURRENT_TRIP_A`] | DOB A is ignored: CDOB runs as DOB (`g_ob` treated as 0). |
//! | [`Faults::LIFTOFF`] | the rotor does not break away or does not follow the lift-off or landing reference ([`crate::supervisor`]) | coil off: landed. |
//!
//! While landed, lifting or landing, contact on the resting (landing) side is expected and does
//! not trip [`Faults::CLEARANCE`]; any fault during lift-off or landing switches the coil off.
//!
//! Faults latch until [`crate::Controller::clear_faults`]; so does the drop to PID. After a
//! clear the requested mode resumes bumplessly; a condition still present trips again at once.

use core::fmt;

/// Extra margin beyond the sensor's 0.25-2.75 V output before a reading counts as invalid, V
/// (0.05 V is 12 µm, about 68 codes).
pub const SENSOR_MARGIN_V: f32 = 0.05;
/// Invalid displacement samples bridged by holding the last command (1 ms).
pub const SENSOR_HOLD_SAMPLES: u32 = 10;
/// Displacement magnitude taken as contact with the protective bearing, m.
pub const CLEARANCE_TRIP_M: f32 = 0.27e-3;
/// Consecutive saturated samples that make a saturation fault (50 ms).
pub const SATURATION_TRIP_SAMPLES: u32 = 500;
/// Current magnitude beyond which the current sensor is taken as faulty, A.
pub const CURRENT_TRIP_A: f32 = 1.45;

/// A set of faults.
#[derive(Clone, Copy, Default, PartialEq, Eq, Hash)]
pub struct Faults(u16);

impl Faults {
    /// Displacement sensor output outside its valid range.
    pub const SENSOR_RANGE: Self = Self(1 << 0);
    /// Rotor at the protective bearing.
    pub const CLEARANCE: Self = Self(1 << 1);
    /// A non-finite value inside the loop.
    pub const NON_FINITE: Self = Self(1 << 2);
    /// Sustained command saturation.
    pub const SATURATION: Self = Self(1 << 3);
    /// Current sensor output invalid.
    pub const CURRENT_SENSOR: Self = Self(1 << 4);
    /// Lift-off or landing failed: no break-away, or the rotor did not follow the reference.
    pub const LIFTOFF: Self = Self(1 << 5);

    /// Every flag with its name.
    pub const ALL: [(Self, &'static str); 6] = [
        (Self::SENSOR_RANGE, "sensor_range"),
        (Self::CLEARANCE, "clearance"),
        (Self::NON_FINITE, "non_finite"),
        (Self::SATURATION, "saturation"),
        (Self::CURRENT_SENSOR, "current_sensor"),
        (Self::LIFTOFF, "liftoff"),
    ];

    /// No fault.
    pub const fn empty() -> Self {
        Self(0)
    }

    /// The raw bits (wire form).
    pub const fn bits(self) -> u16 {
        self.0
    }

    /// From raw bits, dropping unknown ones.
    pub const fn from_bits_truncate(bits: u16) -> Self {
        Self(bits & 0x3f)
    }

    /// True if no flag is set.
    pub const fn is_empty(self) -> bool {
        self.0 == 0
    }

    /// True if every flag of `o` is set.
    pub const fn contains(self, o: Self) -> bool {
        self.0 & o.0 == o.0
    }

    /// True if any flag of `o` is set.
    pub const fn intersects(self, o: Self) -> bool {
        self.0 & o.0 != 0
    }

    /// Sets the flags of `o`.
    pub fn insert(&mut self, o: Self) {
        self.0 |= o.0;
    }

    /// Clears the flags of `o`.
    pub fn remove(&mut self, o: Self) {
        self.0 &= !o.0;
    }

    /// Union.
    pub const fn union(self, o: Self) -> Self {
        Self(self.0 | o.0)
    }

    /// Names of the set flags.
    pub fn names(self) -> impl Iterator<Item = &'static str> {
        Self::ALL
            .into_iter()
            .filter(move |(f, _)| self.contains(*f))
            .map(|(_, n)| n)
    }
}

impl core::ops::BitOr for Faults {
    type Output = Self;
    fn bitor(self, o: Self) -> Self {
        self.union(o)
    }
}

impl fmt::Debug for Faults {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "Faults(")?;
        for (k, n) in self.names().enumerate() {
            if k > 0 {
                write!(f, " | ")?;
            }
            f.write_str(n)?;
        }
        write!(f, ")")
    }
}

impl fmt::Display for Faults {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.is_empty() {
            return f.write_str("none");
        }
        for (k, n) in self.names().enumerate() {
            if k > 0 {
                f.write_str(",")?;
            }
            f.write_str(n)?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn set_operations() {
        let mut f = Faults::empty();
        assert!(f.is_empty());
        f.insert(Faults::CLEARANCE | Faults::SATURATION);
        assert!(f.contains(Faults::CLEARANCE) && !f.contains(Faults::NON_FINITE));
        f.remove(Faults::CLEARANCE);
        assert_eq!(f, Faults::SATURATION);
        assert_eq!(Faults::from_bits_truncate(0xffff).bits(), 0x3f);
        extern crate std;
        assert_eq!(
            std::format!("{}", Faults::SENSOR_RANGE | Faults::NON_FINITE),
            "sensor_range,non_finite"
        );
    }
}
