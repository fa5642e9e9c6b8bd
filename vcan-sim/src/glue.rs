//! The real controller as the simulator's control law.

use controller::units::AdcCode;
use controller::{Controller, Measurement};

use crate::sensor::Codes;
use crate::sim::{ControlLaw, LawReport};

impl ControlLaw for Controller {
    fn control(&mut self, codes: Codes) -> f64 {
        let m = Measurement {
            z_code: AdcCode::saturating(codes.z),
            i_code: AdcCode::saturating(codes.i),
        };
        f64::from(self.step(m).u_volts)
    }

    fn report(&self) -> LawReport {
        let s = self.sample();
        LawReport {
            d1: f64::from(s.d1),
            d2: f64::from(s.d2),
            d_hat: f64::from(s.d_hat),
            faulted: !self.faults().is_empty(),
        }
    }
}
