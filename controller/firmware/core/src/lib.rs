//! The target-independent half of the Cortex-M4F image (`controller/firmware/image`).
//!
//! Everything here is `no_std`, heap-free and builds for the host too, so the host's tests
//! exercise the same code the image runs and `firmware-check` can compare the two:
//!
//! - [`plant`]: the virtual rotor, the simulator's linearised centre plant in f32 (exact ZOH),
//!   its numbers generated from one source ([`generated`], checked against the simulator).
//! - [`mailbox`]: a RAM mailbox implementing `embedded_can::nb::Can`: the board has no CAN
//!   controller, so the node talks to the image's own scripted host through it.
//! - [`host`]: the scripted host: real requests encoded with `proto`, ISO-TP reassembly and flow
//!   control, responses decoded and checked.
//! - [`lockin`]: the 50 Hz amplitude of the displacement (a single-bin DFT over whole periods).
//! - [`replay`]: the determinism trace (recorded from the simulator) through the controller.
//! - [`report`]: the measured items and the machine-readable lines the image prints.
//! - [`store`]: the non-volatile record the image boots from (levitate only on `Enable`).
#![cfg_attr(not(test), no_std)]
#![deny(missing_docs)]

pub mod generated;
pub mod host;
pub mod lockin;
pub mod mailbox;
pub mod plant;
pub mod replay;
pub mod report;
pub mod store;
