//! The host side of the Cortex-M4F image (`controller/firmware/image`).
//!
//! - [`table`]: the image's plant table and expected 50 Hz figures, from the simulator's
//!   linear model (`controller::analysis` on `PhysicalParams::CENTRE` with back-EMF), written
//!   to `firmware-core/src/generated.rs`; a test fails when the committed file drifts.
//! - [`trace`]: records the determinism trace from the simulator.
//! - [`image`]: builds the image, runs it under `qemu-system-arm -M mps2-an386 -icount
//!   shift=6`, reads the static flash and RAM from the ELF.
//! - [`report`]: parses the image's report lines ([`firmware_core::report`]).
//! - [`doc`]: the generated section of `docs/performance.md`.
//!
//! The binary (`cargo run -p firmware-check -- --help`) regenerates the table, the trace and
//! the documented figures; the tests in `tests/` run the image and hold it to them.

pub mod doc;
pub mod image;
pub mod report;
pub mod table;
pub mod trace;

use std::path::PathBuf;

/// The repository's root.
pub fn repo_root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../..")
}
