//! The axial magnetic bearing controller of a maglev hydrogen recirculation pump.
//!
//! `no_std`, no heap. Implements the cascade-structured disturbance observer (CDOB) of Zheng,
//! Liu and Zhou on top of the incomplete-differential PID of their eq. 5, stepped at 10 kHz.
//!
//! - [`units`]: ADC codes in, SI inside ([`units::AdcCode`], [`units::VOLT_PER_LSB`]).
//! - [`nominal`]: the physical model of section 3.1 and the nominal model the observers invert;
//!   Table 2's identified model as a documented alternative.
//! - [`filter`]: Tustin second-order sections, coefficients apart from state.
//! - [`pid`], [`dob`]: eq. 5; DOB A, DOB B and eq. 8.
//! - [`Controller`]: modes, bumpless switching, atomic parameter swaps, supervision ([`Faults`]).
//! - [`link`]: the controller split for a target: [`link::Realtime`] (the 10 kHz interrupt) and
//!   [`link::Background`] (where [`node::Node`] runs), joined by lock-free queues.
//! - [`supervisor`]: landed, lift-off, levitating, landing; the "levitating and stable" interlock.
//! - [`sysid`]: system identification: the stepped sine at the amplifier input and its
//!   on-board correlation.
//! - [`security`]: the node key's store and its provisioning (authenticated writes).
//! - [`analysis`]: frequency responses, eq. 17, eq. 13-14, margins, estimate tracking (f64).
//!
//! ```
//! use controller::{Controller, Measurement, Params};
//! let mut ctl = Controller::new(&Params::default()).unwrap();
//! let cmd = ctl.step(Measurement::from_si(10e-6, 0.0));
//! assert!(cmd.u_volts < 0.0); // rotor high: pull it back
//! ```
#![cfg_attr(not(any(test, feature = "std")), no_std)]
#![deny(missing_docs)]

pub mod analysis;
pub mod capture;
mod controller;
pub mod dob;
pub mod faults;
pub mod filter;
pub mod guard;
pub mod link;
pub mod node;
pub mod nominal;
pub mod params;
pub mod pid;
pub mod security;
pub mod supervisor;
pub mod sysid;
pub mod tf;
pub mod units;

pub use controller::{Command, Controller, Measurement, Sample, Tuning};
pub use faults::Faults;
pub use nominal::NominalModel;
pub use params::{Field, Mode, ParamError, Params};
pub use supervisor::BearingState;

/// Control sampling rate of the loop, Hz.
pub const SAMPLE_RATE_HZ: f32 = 10_000.0;
