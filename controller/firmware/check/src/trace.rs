//! Records the determinism trace ([`firmware_core::replay`]) from the simulator.
//!
//! The nonlinear centre plant with back-EMF and the default sensor noise, powered up on the
//! protective bearing with the real controller enabled at once; a 50 Hz disturbance at the
//! amplifier from 0.3 s; at [`SWITCH_STEP`] the controller gets
//! [`params_after`] exactly as the replay installs it. What the controller was given at every
//! step is kept: those codes are the trace.

use controller::{Controller, Mode, Tuning};
use firmware_core::replay::{SWITCH_STEP, params_after, params_before};
use vcan_sim::plant::cases::PlantCase;
use vcan_sim::plant::sensor::Codes;
use vcan_sim::sim::disturbance::{Disturbances, Injection, Signal};
use vcan_sim::sim::{ControlLaw, LawReport, SimConfig, Simulation, Start};

/// Path of the trace, from the repository's root.
pub const TRACE_PATH: &str = "controller/firmware/core/trace/liftoff-50hz.bin";

/// Steps recorded (0.8 s).
pub const STEPS: usize = 8000;

/// The controller, recording what it is given.
struct Recording {
    ctl: Controller,
    codes: Vec<Codes>,
}

impl ControlLaw for Recording {
    fn control(&mut self, codes: Codes) -> f64 {
        if self.codes.len() == SWITCH_STEP {
            let tuning = Tuning::new(&params_after(), self.ctl.model()).expect("valid");
            self.ctl.install(tuning);
        }
        self.codes.push(codes);
        self.ctl.control(codes)
    }

    fn report(&self) -> LawReport {
        self.ctl.report()
    }
}

/// The trace's bytes: per step `z_code`, `i_code`, little-endian `u16`s.
pub fn record() -> Vec<u8> {
    assert_eq!(params_before().mode, Mode::Pid);
    let mut ctl = Controller::new(&params_before()).expect("valid").landed();
    ctl.enable().expect("landed and no fault");
    let config = SimConfig {
        start: Start::LandedMinus,
        plant: PlantCase::Centre.params(),
        disturbances: Disturbances::single(Injection::Amplifier, Signal::sine(0.05, 50.0, 0.3)),
        record_every: 0,
        ..SimConfig::default()
    };
    let mut sim = Simulation::new(
        config,
        Recording {
            ctl,
            codes: Vec::with_capacity(STEPS),
        },
    );
    for _ in 0..STEPS {
        sim.step();
    }
    sim.law()
        .codes
        .iter()
        .flat_map(|c| [c.z.to_le_bytes(), c.i.to_le_bytes()].concat())
        .collect()
}
