//! `monitor`: a live view of the node's telemetry and heartbeat, redrawn in place, inside a
//! host session (the node's stored telemetry settings, streamed for the session's length).

use std::io::{IsTerminal, Write};
use std::time::{Duration, Instant, SystemTime};

use proto::ids::Kind;
use proto::messages::NodeState;
use proto::telemetry::{Channel, TelemetryFrame};
use serde::Serialize;

use super::info::{flag_names, flags_text, mode_name};
use super::log::{
    in_session, install_stop_handler, open_streaming, session_frame, step_clock, stop_requested,
};
use crate::client::Client;
use crate::error::{Error, Result};
use crate::gaps::CounterTracker;
use crate::output::si;
use crate::session::HostSession;
use crate::telemetry::{Broadcast, decode};
use crate::transport::Bus;

const REFRESH: Duration = Duration::from_millis(200);

/// One refresh of the view (also the `--json` line).
#[derive(Debug, Default, Serialize)]
struct View {
    counter: u32,
    values: Vec<(String, Option<f32>)>,
    mode: String,
    flags: Vec<&'static str>,
    faults: u16,
    uptime_s: u32,
    /// Writes the node refused by authentication since it started (`Info`'s count, then the
    /// heartbeat's steps); `None` until the node answered `Info`.
    auth_refused: Option<u32>,
    frames_per_s: f64,
    lost: u64,
    dropped: u32,
    /// Requests resent after a lost frame (keep-alives and the opening requests).
    resent: u32,
    heartbeat_age_s: Option<f64>,
    /// The node's latest J1939 DM1 (its active DTCs), if heard.
    dm1: Option<super::j1939_watch::Dm1Seen>,
    /// J1939 address claims heard (any ECU).
    j1939_claims: Vec<super::j1939_watch::ClaimSeen>,
}

fn render(v: &View) -> Vec<String> {
    let mut lines = vec![format!(
        "sample {:>10}   {:>6.0} frames/s   lost {}   socket drops {}   resent {}",
        v.counter, v.frames_per_s, v.lost, v.dropped, v.resent
    )];
    for (name, value) in &v.values {
        lines.push(format!(
            "  {:<12} {}",
            name,
            value.map_or("-".to_owned(), |x| si(f64::from(x), ""))
        ));
    }
    lines.push(format!(
        "  mode {}   flags: {}   faults 0x{:04X}   auth refused {}   uptime {} s   heartbeat {}",
        v.mode,
        flags_text(&v.flags, ","),
        v.faults,
        v.auth_refused.map_or("?".to_owned(), |n| n.to_string()),
        v.uptime_s,
        v.heartbeat_age_s
            .map_or("never seen".to_owned(), |a| format!("{a:.1} s ago"))
    ));
    lines.push(format!(
        "  {}",
        v.dm1
            .as_ref()
            .map_or("DM1 not heard".to_owned(), |d| d.text())
    ));
    let claims: Vec<String> = v
        .j1939_claims
        .iter()
        .map(|c| format!("0x{:02X}={}", c.address, c.name))
        .collect();
    lines.push(format!(
        "  J1939 claims: {}",
        if claims.is_empty() {
            "none heard".to_owned()
        } else {
            claims.join(", ")
        }
    ));
    lines
}

/// The node's count of writes refused by authentication: `Info`'s full count, then the
/// steps of the heartbeat's low byte (fewer than 256 between two heartbeats, see
/// docs/protocol.md). A step of 128 or more is an older heartbeat that arrived late and is
/// skipped; after a reboot the count starts again from the byte.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct RefusalCount {
    total: u32,
    last: u8,
}

impl RefusalCount {
    fn new(total: u32) -> Self {
        Self {
            total,
            last: total as u8,
        }
    }

    fn on_heartbeat(&mut self, byte: u8, rebooted: bool) {
        if rebooted {
            *self = Self::new(u32::from(byte));
            return;
        }
        let step = byte.wrapping_sub(self.last);
        if step < 128 {
            self.total = self.total.wrapping_add(u32::from(step));
            self.last = byte;
        }
    }
}

/// `monitor`: redraws the view every 200 ms until `duration` or Ctrl-C.
pub fn monitor<B: Bus>(
    client: &mut Client<B>,
    duration: Option<Duration>,
    json: bool,
) -> Result<()> {
    install_stop_handler();
    let (session, stride) = match open_streaming(client)? {
        Some((s, st)) => (Some(s), Some(st.decimation)),
        None => (None, None),
    };
    in_session(client, session, |client, session| {
        watch(client, session, stride, duration, json)
    })
}

fn watch<B: Bus>(
    client: &mut Client<B>,
    session: &mut Option<HostSession>,
    stride: Option<u32>,
    duration: Option<Duration>,
    json: bool,
) -> Result<()> {
    let node = client.node();
    // The view's counter is the node's control step when it answers, a sample count otherwise.
    let mut clock = step_clock(client, stride.map(|d| (d, 0)))?;
    let tty = std::io::stdout().is_terminal() && !json;
    let mut view = View {
        values: Channel::VALUES
            .iter()
            .map(|c| (format!("{} [{}]", c.name(), c.unit()), None))
            .collect(),
        mode: "?".into(),
        ..View::default()
    };
    let mut tracker: Option<CounterTracker> = None;
    let mut tracked: Option<TelemetryFrame> = None;
    let start = Instant::now();
    let stop_at = duration.map(|d| start + d);
    let (mut frames_window, mut window_start, mut last_draw) =
        (0u64, Instant::now(), Instant::now());
    let mut last_heartbeat: Option<SystemTime> = None;
    // The latest mode and flags, named only when the view is drawn.
    let mut state: Option<NodeState> = None;
    let mut drawn = 0usize;
    let mut refusals = client
        .last_info()
        .map(|i| RefusalCount::new(i.auth_refused.0));
    let mut j1939 = super::j1939_watch::J1939Watch::default();
    let mut out = std::io::stdout().lock();
    let io = |source| Error::File {
        path: "<stdout>".into(),
        source,
    };
    loop {
        let now = Instant::now();
        if stop_requested() || stop_at.is_some_and(|t| now >= t) {
            break;
        }
        let mut wake = now + REFRESH;
        if let Some(s) = session.as_mut() {
            s.tick(client)?;
            wake = wake.min(s.next_due());
        }
        if let Some(rx) = client.bus_mut().recv_until(wake)? {
            j1939.on_frame(&rx.frame);
            if session_frame(client, session, &rx.frame) {
                continue;
            }
            match decode(node, &rx.frame) {
                Ok(b @ (Broadcast::Measured(_) | Broadcast::Estimates(_))) => {
                    frames_window += 1;
                    let (Some((counter, bits)), Kind::Telemetry(f)) = (b.pair_counter(), b.kind())
                    else {
                        continue;
                    };
                    // Losses from the first frame kind seen (its counter grows by 1 a pair).
                    if *tracked.get_or_insert(f) == f {
                        tracker = tracker.or_else(|| Some(CounterTracker::new(bits, 1)));
                        if let Some(t) = tracker.as_mut() {
                            t.observe(u32::from(counter));
                        }
                    }
                    let pair = clock.pair_of(counter, bits);
                    for part in b.parts().into_iter().flatten() {
                        for (k, v) in part.values.iter().enumerate() {
                            if v.is_some() {
                                view.values[k].1 = *v;
                            }
                        }
                        if let Some(st) = part.state {
                            state = Some(st);
                        }
                        if let Some(faults) = part.faults {
                            view.faults = u16::from(faults);
                        }
                        view.counter = view.counter.max(clock.step_of(pair, part.slot));
                    }
                }
                Ok(Broadcast::Heartbeat(h)) => {
                    let rebooted = h.uptime_s.0 < view.uptime_s;
                    if let Some(r) = refusals.as_mut() {
                        r.on_heartbeat(h.auth_refused, rebooted);
                    }
                    state = Some(h.state);
                    view.faults = u16::from(h.faults);
                    view.uptime_s = h.uptime_s.0;
                    last_heartbeat = Some(rx.time);
                }
                Ok(Broadcast::FaultEvent(_)) | Err(_) => {}
            }
        }
        if last_draw.elapsed() < REFRESH {
            continue;
        }
        let window = window_start.elapsed().as_secs_f64();
        view.frames_per_s = frames_window as f64 / window.max(1e-9);
        (frames_window, window_start, last_draw) = (0, Instant::now(), Instant::now());
        if let Some(st) = state {
            view.mode = mode_name(st);
            view.flags = flag_names(st);
        }
        view.lost = tracker.as_ref().map_or(0, CounterTracker::lost);
        view.auth_refused = refusals.as_ref().map(|r| r.total);
        view.dropped = client.bus_mut().dropped();
        view.resent = client.resent();
        view.dm1 = j1939.dm1_of(node.get()).cloned();
        view.j1939_claims = j1939.claims();
        view.heartbeat_age_s = last_heartbeat.map(|t| {
            SystemTime::now()
                .duration_since(t)
                .unwrap_or_default()
                .as_secs_f64()
        });
        if tty {
            if drawn > 0 {
                write!(out, "\x1b[{drawn}A").map_err(io)?;
            }
            let lines = render(&view);
            for l in &lines {
                writeln!(out, "\x1b[2K{l}").map_err(io)?;
            }
            drawn = lines.len();
        } else if json {
            serde_json::to_writer(&mut out, &view).map_err(|e| io(std::io::Error::other(e)))?;
            writeln!(out).map_err(io)?;
        } else {
            writeln!(out, "{}", render(&view).join(" | ")).map_err(io)?;
        }
        out.flush().map_err(io)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::RefusalCount;

    #[test]
    fn refusals_count_on_from_info_by_the_heartbeat_byte() {
        let mut r = RefusalCount::new(510); // low byte 0xFE
        r.on_heartbeat(0xFE, false);
        assert_eq!(r.total, 510);
        r.on_heartbeat(0x03, false); // +5, across the wrap
        assert_eq!(r.total, 515);
        r.on_heartbeat(0x01, false); // an older heartbeat, late: skipped
        assert_eq!(r.total, 515);
        r.on_heartbeat(0x04, false);
        assert_eq!(r.total, 516);
        r.on_heartbeat(0x02, true); // rebooted: counts from the node's new count
        assert_eq!(r.total, 2);
    }
}
