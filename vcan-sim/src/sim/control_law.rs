//! The real controller as the simulator's control law: a [`Controller`] on its own, or the
//! interrupt's half of a split one ([`Realtime`], with the CAN node on the other half).

use controller::link::Realtime;
use controller::units::AdcCode;
use controller::{Controller, Measurement};

use crate::plant::sensor::Codes;
use crate::sim::{ControlLaw, LawReport};

fn measurement(codes: Codes) -> Measurement {
    Measurement {
        z_code: AdcCode::saturating(codes.z),
        i_code: AdcCode::saturating(codes.i),
    }
}

fn report(ctl: &Controller) -> LawReport {
    let s = ctl.sample();
    LawReport {
        d1: f64::from(s.d1),
        d2: f64::from(s.d2),
        d_hat: f64::from(s.d_hat),
        faulted: !ctl.faults().is_empty(),
    }
}

impl ControlLaw for Controller {
    fn control(&mut self, codes: Codes) -> f64 {
        f64::from(self.step(measurement(codes)).u_volts)
    }

    fn report(&self) -> LawReport {
        report(self)
    }
}

/// The interrupt's work per period: the queued changes, the step, the report to the node.
impl ControlLaw for Realtime<'_> {
    fn control(&mut self, codes: Codes) -> f64 {
        f64::from(self.step(measurement(codes)).u_volts)
    }

    fn report(&self) -> LawReport {
        report(self.controller())
    }
}
