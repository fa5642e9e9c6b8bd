//! Valid requests waiting to be served: the poll's work is bounded by cost, not only by the
//! number of frames.
//!
//! A write to a control parameter (`Set` of one, `SetMode`, `Load`, `Defaults`) rebuilds every
//! coefficient ([`Background::prepare`](crate::link::Background::prepare): f64, `tan`
//! prewarps), some tens of microseconds on the target; the other requests cost about as much as
//! an error reply. So a poll does at most one rebuild: requests are served in the order they
//! arrived, and when the next one needs a rebuild and this poll's is spent (by an earlier
//! request, the boot parameters or the comm-timeout fallback) or the loop has not yet installed
//! the tuning queued before, it and everything behind it wait for the next poll. The queue holds [`REQUEST_QUEUE`] requests; one more is refused at once with
//! [`ErrorCode::Busy`](proto::ErrorCode::Busy) and changes nothing. A poll therefore reads at most
//! `MAX_RX_PER_POLL` frames, serves at most `REQUEST_QUEUE` requests and rebuilds at most once,
//! however many frames arrive.

use heapless::Deque;
use proto::{Op, Request};

use super::settings;

/// Requests that can wait for their turn (one poll's worth of frames).
pub const REQUEST_QUEUE: usize = super::MAX_RX_PER_POLL;

/// Whether serving `op` rebuilds the controller's coefficients (a control write).
pub fn rebuilds(op: &Op) -> bool {
    match op {
        Op::Set { id, .. } => settings::is_control(*id),
        Op::SetMode(_) | Op::Load | Op::Defaults | Op::Commit { .. } => true,
        _ => false,
    }
}

/// Whether `op` writes (what `refused_writes` counts when it is refused).
pub fn is_write(op: &Op) -> bool {
    matches!(
        op,
        Op::Set { .. }
            | Op::SetMode(_)
            | Op::Load
            | Op::Defaults
            | Op::Stage { .. }
            | Op::Commit { .. }
            | Op::Discard
            | Op::SysidStart { .. }
    )
}

/// The queue and this poll's rebuild.
#[derive(Debug, Default)]
pub struct Inbox {
    pending: Deque<Request, REQUEST_QUEUE>,
    rebuilt: bool,
}

impl Inbox {
    /// A new poll: its one rebuild is available again if `rebuild_possible` (no tuning still
    /// waiting for the loop).
    pub fn start_poll(&mut self, rebuild_possible: bool) {
        self.rebuilt = !rebuild_possible;
    }

    /// Queues a request behind the others; gives it back if the queue is full.
    pub fn push(&mut self, r: Request) -> Result<(), Request> {
        self.pending.push_back(r)
    }

    /// Takes this poll's rebuild for work outside the queue; `false` if it is spent.
    pub fn take_rebuild(&mut self) -> bool {
        !core::mem::replace(&mut self.rebuilt, true)
    }

    /// The next request to serve in this poll: `None` when none waits, or when the next one
    /// needs a rebuild and this poll's is spent.
    pub fn next_to_serve(&mut self) -> Option<Request> {
        let head = self.pending.front()?;
        if rebuilds(&head.op) && !self.take_rebuild() {
            return None;
        }
        self.pending.pop_front()
    }

    /// Requests waiting.
    pub fn len(&self) -> usize {
        self.pending.len()
    }

    /// Whether none waits.
    pub fn is_empty(&self) -> bool {
        self.pending.is_empty()
    }
}
