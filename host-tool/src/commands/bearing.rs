//! `enable` and `land`: lift the rotor off its protective bearing, or set it down.

use proto::catalogue::id;
use proto::messages::Op;
use proto::{BearingState, Value};
use serde::Serialize;

use crate::client::{Answer, Client};
use crate::error::{Error, Result};
use crate::output::Report;
use crate::transport::Bus;

/// The report of `enable` and `land`: the bearing's state after the request.
#[derive(Debug, Serialize)]
pub struct BearingReport {
    /// Node id.
    pub node: u8,
    /// `enable` or `land`.
    pub request: &'static str,
    /// The bearing's state after the request (`landed`, `lift_off`, `levitating`, `landing`).
    pub bearing_state: &'static str,
}

impl Report for BearingReport {
    fn human(&self) -> String {
        let note = match (self.request, self.bearing_state) {
            ("enable", "lift_off") => ": lifting off (levitating in about 0.2 s)",
            ("land", "landing") => ": landing (on the bearing in about 0.2 s)",
            _ => "",
        };
        format!(
            "node {}: {}: bearing {}{note}",
            self.node, self.request, self.bearing_state
        )
    }
}

/// `enable`: lift off (refused while a fault is latched or while landing; exit 3).
pub fn enable<B: Bus>(client: &mut Client<B>) -> Result<BearingReport> {
    bearing_request(client, Op::Enable, "enable")
}

/// `land`: a controlled set-down on the protective bearing (never refused).
pub fn land<B: Bus>(client: &mut Client<B>) -> Result<BearingReport> {
    bearing_request(client, Op::Land, "land")
}

fn bearing_request<B: Bus>(
    client: &mut Client<B>,
    op: Op,
    what: &'static str,
) -> Result<BearingReport> {
    client.info()?;
    let node = client.node().get();
    let bad = |detail: String| Error::BadAnswer {
        node,
        what: what.into(),
        detail,
    };
    match client.request(op, what)? {
        Answer::Value { id: key, raw } if key == id::BEARING_STATE.0 => {
            let state = match Value::from_raw(proto::ParamType::Enum, proto::Raw::from_bits(raw)) {
                Some(Value::Enum(i)) => BearingState::from_index(u32::from(i)),
                _ => None,
            }
            .ok_or_else(|| bad(format!("bearing state {raw} is no state")))?;
            Ok(BearingReport {
                node,
                request: what,
                bearing_state: state.name(),
            })
        }
        other => Err(bad(format!("expected the bearing state, got {other:?}"))),
    }
}
