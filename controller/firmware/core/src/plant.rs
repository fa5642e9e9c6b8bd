//! The virtual rotor the image levitates: the linearised centre plant of the simulator
//! (`controller::analysis::DiscretePlant` of `PhysicalParams::CENTRE` with back-EMF, the model
//! `vcan-sim`'s control report takes its 50 Hz figures from), sampled exactly (ZOH) at 100 µs
//! and rounded to f32, with the protective bearing at ±0.3 mm.
//!
//! States `x = [z (m), z' (m/s), i (A)]`; the input is the amplifier reference in volts
//! (command plus the disturbance, which enters at the amplifier input: the paper's lumped `d`).
//! Like the simulator, the command computed from the samples of step `k` drives the plant from
//! `k + 1` on (the one-sample computation delay).

use controller::Measurement;
use controller::supervisor::BEARING_M;

/// A sampled linear plant `x(k+1) = A x(k) + B u(k)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlantTable {
    /// State matrix, rows of `[z, z', i]`.
    pub a: [[f32; 3]; 3],
    /// Input column for the amplifier reference, per volt.
    pub b: [f32; 3],
}

/// The rotor on the virtual bearing.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Rotor {
    table: PlantTable,
    x: [f32; 3],
    /// Amplifier reference held over the current period, V.
    held: f32,
    touchdowns: u32,
}

impl Rotor {
    /// At rest on the protective bearing at -0.3 mm, the coil without current (a power-up).
    pub const fn landed(table: PlantTable) -> Self {
        Self {
            table,
            x: [-BEARING_M, 0.0, 0.0],
            held: 0.0,
            touchdowns: 0,
        }
    }

    /// The ADC codes of the present state (12-bit, as the controller's sensors give them).
    pub fn measurement(&self) -> Measurement {
        Measurement::from_si(self.x[0], self.x[2])
    }

    /// Displacement, m.
    pub fn z(&self) -> f32 {
        self.x[0]
    }

    /// Coil current, A.
    pub fn current(&self) -> f32 {
        self.x[2]
    }

    /// Times the rotor hit the protective bearing after it had left it.
    pub fn touchdowns(&self) -> u32 {
        self.touchdowns
    }

    /// One period: the held reference plus `disturbance_v` drives the plant, then `command_v`
    /// (computed this period) is held for the next one. An inelastic stop at ±0.3 mm.
    pub fn advance(&mut self, command_v: f32, disturbance_v: f32) {
        let (a, b) = (&self.table.a, &self.table.b);
        let u = self.held + disturbance_v;
        let x = self.x;
        let mut next = [0.0f32; 3];
        for (r, n) in next.iter_mut().enumerate() {
            *n = a[r][0] * x[0] + a[r][1] * x[1] + a[r][2] * x[2] + b[r] * u;
        }
        if next[0].abs() >= BEARING_M {
            if x[0].abs() < BEARING_M {
                self.touchdowns += 1;
            }
            next[0] = BEARING_M.copysign(next[0]);
            if next[1] * next[0] > 0.0 {
                next[1] = 0.0;
            }
        }
        self.x = next;
        self.held = command_v;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::generated::PLANT;

    #[test]
    fn resting_rotor_stays_on_the_bearing_and_falls_back_onto_it() {
        let mut r = Rotor::landed(PLANT);
        for _ in 0..1000 {
            r.advance(0.0, 0.0);
        }
        assert_eq!(r.z(), -BEARING_M);
        assert_eq!(r.touchdowns(), 0);
        // unstable: a small push from the centre ends on a bearing
        let mut r = Rotor::landed(PLANT);
        r.x = [1e-6, 0.0, 0.0];
        for _ in 0..1000 {
            r.advance(0.0, 0.0);
        }
        assert_eq!(r.z(), BEARING_M);
        assert_eq!(r.touchdowns(), 1);
    }

    #[test]
    fn positive_reference_pushes_the_rotor_up_after_the_delay() {
        let mut r = Rotor::landed(PLANT);
        r.x = [0.0; 3];
        r.advance(1.0, 0.0); // the held reference of this period is still 0
        assert_eq!(r.x, [0.0; 3]);
        r.advance(1.0, 0.0);
        assert!(r.current() > 0.0 && r.z() > 0.0, "{:?}", r.x);
    }
}
