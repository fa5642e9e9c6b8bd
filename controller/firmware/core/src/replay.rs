//! The determinism trace: ADC codes recorded from the simulator (`firmware-check generate`:
//! the nonlinear plant with sensor noise, a power-up on the protective bearing, the lift-off,
//! a 50 Hz disturbance, PID then CDOB), replayed through the controller. The image and the host
//! run this same function; `firmware-check` compares their outputs step by step.
//!
//! The replay is open loop: the recorded codes go in whatever the controller answers, so the
//! two runs see identical inputs and any difference is the arithmetic's.

use controller::units::AdcCode;
use controller::{Controller, Measurement, Mode, ParamError, Params, Tuning};

/// The recorded codes: per step `z_code`, `i_code` as little-endian `u16`s.
pub const TRACE: &[u8] = include_bytes!("../trace/liftoff-50hz.bin");

/// The step at which the replay (and the recording) installs [`params_after`].
pub const SWITCH_STEP: usize = 4000;

/// Parameters at the start of the trace: the shipped tuning in PID.
pub fn params_before() -> Params {
    Params {
        mode: Mode::Pid,
        ..Params::default()
    }
}

/// Parameters from [`SWITCH_STEP`] on: CDOB with `g_ob` 0.9 and a longer `tau_b` (new
/// observer coefficients, built in f64 with `tan` prewarps on each target).
pub fn params_after() -> Params {
    Params {
        mode: Mode::Cdob,
        g_ob: 0.9,
        tau_b: 0.0004,
        ..Params::default()
    }
}

/// Steps in the trace.
pub fn steps() -> usize {
    TRACE.len() / 4
}

/// The measurement of step `k`.
pub fn measurement(k: usize) -> Measurement {
    let c = &TRACE[4 * k..4 * k + 4];
    Measurement {
        z_code: AdcCode::saturating(u16::from_le_bytes([c[0], c[1]])),
        i_code: AdcCode::saturating(u16::from_le_bytes([c[2], c[3]])),
    }
}

/// What one step of the replay gives.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Output {
    /// The command, V.
    pub u: f32,
    /// The fused disturbance estimate, V.
    pub d_hat: f32,
}

/// Why a replay could not run.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ReplayError {
    /// A parameter set was refused.
    Params(ParamError),
    /// The lift-off was refused.
    Enable,
}

/// Runs the trace through a controller at power-up (landed, enabled at step 0), calling
/// `each(k, output)` after every step.
pub fn replay(mut each: impl FnMut(usize, Output)) -> Result<(), ReplayError> {
    let mut ctl = Controller::new(&params_before())
        .map_err(ReplayError::Params)?
        .landed();
    ctl.enable().map_err(|_| ReplayError::Enable)?;
    for k in 0..steps() {
        if k == SWITCH_STEP {
            let tuning = Tuning::new(&params_after(), ctl.model()).map_err(ReplayError::Params)?;
            ctl.install(tuning);
        }
        let cmd = ctl.step(measurement(k));
        each(
            k,
            Output {
                u: cmd.u_volts,
                d_hat: ctl.sample().d_hat,
            },
        );
    }
    Ok(())
}
