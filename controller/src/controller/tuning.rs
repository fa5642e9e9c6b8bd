//! Tunings: every coefficient the step needs, built from a parameter set outside the loop.
//!
//! Which context computes what: [`Tuning::new`] validates the parameters and builds the
//! coefficients (f64, `tan` prewarps, divisions: the background context's work, e.g.
//! [`crate::link::Background::prepare`]); [`Controller::install`](super::Controller::install)
//! swaps a finished one in between two steps (a copy of a few hundred bytes and two
//! comparisons: what a 10 kHz interrupt affords, done by [`crate::link::Realtime::step`]). The
//! step never builds anything.

use crate::dob::ObserverCoeffs;
use crate::filter::SAMPLE_PERIOD;
use crate::nominal::NominalModel;
use crate::params::{Field, ParamError, Params};
use crate::pid::PidCoeffs;
use crate::supervisor;

/// Everything built from a [`Params`]: swapped as one value.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct Coefficients {
    pub(super) pid: PidCoeffs,
    pub(super) obs: ObserverCoeffs,
    /// Command limit, volts (`current_limit / k_wz`).
    pub(super) u_max: f32,
    /// Command limit during lift-off and landing, V.
    pub(super) u_lift: f32,
    /// Nominal holding command per metre of reference, V/m (lift-off feed-forward).
    pub(super) ff_per_m: f32,
}

impl Coefficients {
    fn build(p: &Params, model: &NominalModel) -> Result<Self, ParamError> {
        p.validate()?;
        if !model.is_valid() {
            return Err(ParamError::InvalidModel);
        }
        let t = SAMPLE_PERIOD;
        let pid = PidCoeffs::new(p.kp.into(), p.ki.into(), p.kd.into(), p.kf.into(), t).map_err(
            |source| ParamError::Unrealisable {
                field: Field::Kf,
                source,
            },
        )?;
        let obs =
            ObserverCoeffs::new(model, p.tau_a.into(), p.tau_b.into(), t).map_err(|source| {
                ParamError::Unrealisable {
                    field: Field::TauA,
                    source,
                }
            })?;
        Ok(Self {
            pid,
            obs,
            u_max: (f64::from(p.current_limit) / model.k_wz) as f32,
            u_lift: (f64::from(supervisor::LIFTOFF_CURRENT_A) / model.k_wz) as f32,
            ff_per_m: (-model.kxz / (model.kiz * model.k_wz)) as f32,
        })
    }
}

/// A validated parameter set with every coefficient built for one nominal model: ready to be
/// installed between two steps.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Tuning {
    pub(super) params: Params,
    pub(super) model: NominalModel,
    pub(super) coeffs: Coefficients,
}

impl Tuning {
    /// Validates `params` and builds every coefficient for `model` (f64: not for the 10 kHz
    /// context).
    pub fn new(params: &Params, model: &NominalModel) -> Result<Self, ParamError> {
        Ok(Self {
            params: *params,
            model: *model,
            coeffs: Coefficients::build(params, model)?,
        })
    }

    /// The parameters it was built from.
    pub fn params(&self) -> &Params {
        &self.params
    }

    /// The nominal model it was built for.
    pub fn model(&self) -> &NominalModel {
        &self.model
    }
}
