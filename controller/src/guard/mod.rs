//! Guarded and transactional tuning (docs/tuning.md, "Guarded changes"): the node's stability
//! check of a candidate parameter set ([`check`]), the watch that takes a committed change back
//! when the rotor starts to shake ([`watch`]), and the bounded audit log ([`audit`]).
//!
//! **Which context runs what.** All of it runs in the background ([`crate::node::Node::poll`]),
//! never in [`crate::link::Realtime::step`]: the check is f64 work split into one stage per
//! poll (one plant of the uncertainty set, or eq. 17's peak), the watch reads the reports the
//! node already receives, and a rollback is a [`crate::Tuning`] prepared at the commit and
//! installed through the link's one-slot queue like any other change. The interrupt waits for
//! none of it.

pub mod audit;
pub mod check;
pub mod schur;
pub mod watch;

pub use audit::AuditLog;
pub use check::{
    ALL_PLANTS, Check, RADIUS_LIMIT, REGION_REACH_M, guards_law, judged, judgement, region_plants,
};
pub use watch::{Trip, Watch, WindowStats};
