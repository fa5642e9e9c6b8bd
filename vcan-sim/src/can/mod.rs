//! The CAN side of the simulated pump: its 10 kHz loop with the controller's node beside the
//! controller ([`pump_loop`]), wall-clock pacing ([`pace`]), the node's flash in a file
//! ([`storage`]), the in-process bus ([`inproc_bus`]), a counting socket wrapper ([`count`]), injected bus and storage faults ([`fault_bus`], [`inject`]) and the pump with them in-process ([`faulty_pump`]),
//! the node's key ([`provision`]), the levitated start's setpoint ramp ([`ramp`]), and `vcan-sim run` on SocketCAN ([`run`]).

pub mod count;
pub mod fault_bus;
pub mod faulty_pump;
pub mod inject;
pub mod inproc_bus;
pub mod pace;
pub mod provision;
pub mod pump_loop;
pub mod ramp;
pub mod run;
pub mod storage;
