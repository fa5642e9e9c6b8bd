//! The demo's printout and result: the host's requests, the p-p table from telemetry beside
//! the record, the frame counters, the plots.

use std::io::Write;

use controller::Mode;
use controller::units::METRE_PER_LSB;
use host_tool::client::Answer;

use super::{DemoArgs, DemoResult, Ran, SAMPLES_PER_S, counter_at, plots};
use crate::experiments::rejection::FIG13_SWITCH_S;

pub(super) fn report(
    args: &DemoArgs,
    bus: String,
    amplitude: f64,
    ran: Ran,
    out: &mut impl Write,
) -> anyhow::Result<DemoResult> {
    let Ran {
        recorder,
        log,
        host,
        frames,
        node,
        touchdowns,
        levitating_at_s,
        faults,
        pacing,
    } = ran;
    let t_end = args.duration;
    match levitating_at_s {
        Some(t) => writeln!(
            out,
            "power-up: rotor landed on the protective bearing at -0.3 mm; the node lifted it off \
             (levitate_at_power_up): levitating from {t:.3} s (docs/control.md, \"Lift-off and landing\")\n"
        )?,
        None => writeln!(out, "power-up: the rotor never lifted off\n")?,
    }
    writeln!(
        out,
        "host requests (sent after the telemetry sample shown; sample k is taken at (k-1) x 100 µs):"
    )?;
    for e in &host.exchanges {
        let at = e.at_counter.map_or("-".to_owned(), |c| c.to_string());
        writeln!(out, "  {at:>6}  {:<39} -> {}", e.request, e.answer)?;
    }
    let cdob_from = log
        .mode_changes
        .iter()
        .find(|(_, m)| *m == proto::Mode::Cdob)
        .map(|&(c, _)| c);
    if let Some(c) = cdob_from {
        writeln!(
            out,
            "  CDOB in force from sample {c} (taken at {:.4} s): {} sample(s) after the one the host acted on",
            f64::from(c - 1) / SAMPLES_PER_S,
            c.saturating_sub(host.switch_sent_at)
        )?;
    }

    writeln!(out, "\n   t [s]  law   p-p over 0.1 s (from telemetry)")?;
    let per = (0.1 * SAMPLES_PER_S).round() as u32;
    let mut windows = Vec::new();
    let mut first = 1;
    while f64::from(first - 1 + per) <= t_end * SAMPLES_PER_S + 0.5 {
        let last = first + per - 1;
        let (pp, n) = log.z_pp(first, last);
        let mode = log.mode_at(last).unwrap_or(Mode::Pid);
        let t = f64::from(last) / SAMPLES_PER_S;
        if n > 0 {
            let um = pp * 1e6;
            let bar = "#".repeat((um / 5.0).round().clamp(0.0, 60.0) as usize);
            writeln!(out, "  {t:6.2}  {:<5} {um:6.1} µm {bar}", mode.name())?;
            windows.push((t, mode, um));
        }
        first += per;
    }

    let w_before = (FIG13_SWITCH_S - 0.5, FIG13_SWITCH_S);
    let w_after = (t_end - 0.5, t_end);
    let tele = |w: (f64, f64)| log.z_pp(counter_at(w.0), counter_at(w.1) - 1);
    let (before, n_before) = tele(w_before);
    let (after, n_after) = tele(w_after);
    let (before, after) = (before * 1e6, after * 1e6);
    let record_liftoff_from_um = recorder
        .records()
        .first()
        .map_or(f64::NAN, |r| r.z_meas * 1e6);
    let rec_before = recorder.z_pp(w_before.0, w_before.1) * 1e6;
    let rec_after = recorder.z_pp(w_after.0, w_after.1) * 1e6;
    writeln!(
        out,
        "\n  window       law   p-p from telemetry   simulator's record   paper (Fig. 13)"
    )?;
    for (w, law, tm, n, rec, paper) in [
        (
            w_before,
            "PID",
            before,
            n_before,
            rec_before,
            "about 200 µm",
        ),
        (w_after, "CDOB", after, n_after, rec_after, "about 25 µm"),
    ] {
        writeln!(
            out,
            "  {:.1}-{:.1} s    {law:<5} {tm:6.1} µm ({n:>4} samples)  {rec:6.1} µm            {paper}",
            w.0, w.1
        )?;
    }
    let lsb_um = f64::from(METRE_PER_LSB) * 1e6;
    let diff = (before - rec_before).abs().max((after - rec_after).abs());
    let expected = ((w_before.1 - w_before.0) * SAMPLES_PER_S).round() as usize;
    if args.decimation == 1 && n_before == expected && n_after == expected {
        writeln!(
            out,
            "  telemetry and record agree within {diff:.3} µm (every sample arrived; 1 ADC LSB = {lsb_um:.3} µm)"
        )?;
    } else {
        writeln!(
            out,
            "  telemetry and record differ by up to {diff:.3} µm: the telemetry holds {n_before} and {n_after} of the {expected} samples per window (decimation {}, {} frame(s) dropped at the host), and the p-p of a subset can only be smaller",
            args.decimation, frames.host_dropped
        )?;
    }

    writeln!(
        out,
        "\nframes: host sent {} ({} requests, the rest ISO-TP flow control), host received {} ({} telemetry, {} heartbeats, {} fault events, {} undecodable), node read {}",
        frames.host_sent,
        host.exchanges.len(),
        frames.host_received,
        log.telemetry,
        log.heartbeats,
        log.fault_events,
        log.undecodable,
        frames.node_received
    )?;
    writeln!(
        out,
        "dropped: host receive queue {}, node receive queue {}, node transmit queue {}",
        frames.host_dropped,
        frames
            .node_dropped
            .map_or("n/a (SocketCAN)".to_owned(), |d| d.to_string()),
        frames.node_tx_overflow
    )?;
    writeln!(
        out,
        "node counters: requests served {}, malformed {}, refused writes {}, comm timeouts {}",
        node.rx_requests, node.rx_malformed, node.refused_writes, node.comm_timeouts
    )?;
    if let Some(p) = pacing {
        writeln!(out, "{p}")?;
    }
    if touchdowns > 0 || faults != controller::Faults::default().to_string() {
        writeln!(out, "note: touchdowns {touchdowns}, faults {faults}")?;
    }
    if !matches!(host.switch_answer, Answer::Value { .. }) {
        writeln!(
            out,
            "note: unexpected answer to the switch: {:?}",
            host.switch_answer
        )?;
    }

    let files = plots::write(&recorder, args.injection, &args.out)?;
    writeln!(out, "\nplots and data written to {}:", args.out.display())?;
    for f in &files {
        writeln!(out, "  {}", f.display())?;
    }
    Ok(DemoResult {
        amplitude,
        bus,
        windows,
        pp_before_um: before,
        pp_after_um: after,
        record_pp_um: (rec_before, rec_after),
        samples: (n_before, n_after),
        host,
        cdob_from,
        frames,
        node,
        files,
        levitating_at_s,
        record_liftoff_from_um,
    })
}
