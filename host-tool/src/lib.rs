//! Library behind the `host-tool` command line: talks to an AMB controller node over SocketCAN.
//!
//! The binary is a thin shell: it parses [`cli::Cli`], calls [`commands::run`] and turns the
//! result into an exit status (see [`exit::Exit`] and the table below). Everything else lives
//! here so tests and the simulator can drive it without a subprocess.
//!
//! Layers, bottom up: [`transport`] (a SocketCAN socket with deadlines, kernel timestamps and
//! the `SO_RXQ_OVFL` drop counter, behind the [`transport::Bus`] trait), [`isotp`] (the host's
//! own ISO 15765-2), [`client`] (requests matched to responses by sequence number, retries,
//! protocol check), [`session`] (the host session of `monitor` and `log`), [`catalogue`] (parameters, parsing and range checks),
//! [`node_catalogue`]/[`catalogue_cache`] (which catalogue a node serves: this build's when the
//! schema hash matches, else cached by hash or read once), [`telemetry`],
//! [`keys`] (node key files), [`candump`], [`schema`]/[`dbc`] (the DBC generated from `proto`), and [`commands`].
//!
//! # Exit status
//! | code | meaning |
//! | --- | --- |
//! | 0 | success |
//! | 1 | local failure (file I/O, unexpected error) |
//! | 2 | usage error (bad command line, unparsable value, malformed backup file or log CSV) |
//! | 3 | request refused (out of range, not finite, read-only, unknown parameter, refused by the node) |
//! | 4 | transport failure (CAN interface missing or down, socket error) |
//! | 5 | node silent (no answer within `--timeout`, after `--retries` more attempts; `scan`: no node heard) |
//! | 6 | protocol mismatch (other protocol version or schema, undecodable answer) |
//! | 7 | frames lost while logging (sample-counter gaps or socket drops) |
#![deny(missing_docs)]

pub mod candump;
pub mod catalogue;
pub mod catalogue_cache;
pub mod cli;
pub mod client;
pub mod commands;
pub mod dbc;
pub mod error;
pub mod exit;
pub mod gaps;
pub mod isotp;
pub mod keys;
pub mod node_catalogue;
pub mod output;
pub mod schema;
pub mod session;
pub mod telemetry;
pub mod transport;

pub use error::{Error, Result};
pub use exit::Exit;
