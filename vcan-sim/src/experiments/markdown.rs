//! Markdown tables of a [`PaperReport`] for `docs/paper-results.md` (`vcan-sim paper --markdown`),
//! so no figure in the docs is typed by hand.

use std::fmt::Write as _;

use crate::experiments::MeanStd;
use crate::experiments::report::PaperReport;

fn opt(v: Option<f64>, digits: usize) -> String {
    v.map_or_else(|| "unstable".into(), |v| format!("{v:.digits$}"))
}

fn ms(v: Option<MeanStd>) -> String {
    v.map_or_else(
        || "unstable".into(),
        |m| format!("{:.1} ± {:.1}", m.mean, m.std),
    )
}

fn pct(a: Option<f64>, b: Option<f64>) -> String {
    match (a, b) {
        (Some(a), Some(b)) if b > 0.0 => format!("{:+.0} %", -100.0 * (1.0 - a / b)),
        _ => "n/a".into(),
    }
}

/// Table 3 of the paper: `(offset µm, CDOB mean, std, DOB mean, std)`.
const TABLE3: [(i32, f64, f64, f64, f64); 3] = [
    (0, 126.7, 14.5, 196.0, 10.7),
    (-100, 189.3, 7.5, 246.3, 14.1),
    (100, 190.3, 4.0, 250.0, 5.3),
];

impl PaperReport {
    /// The generated tables.
    pub fn markdown(&self) -> String {
        let mut s = String::new();
        for (title, p) in [
            ("PID of eq. 5 (shipped gains) on the six plants", &self.pid),
            (
                "Alternative PID (proposal: all six operating-point plants stable under PID alone)",
                &self.pid_alternative,
            ),
        ] {
            let _ = writeln!(s, "\n### {title}\n");
            let _ = writeln!(
                s,
                "Gains: kp = {} V/m, ki = {} s, kd = {} s, kf = {} s. Loop: Tustin PID, ZOH, one-sample delay, plant with back-EMF.\n",
                p.kp, p.ki, p.kd, p.kf
            );
            let _ = writeln!(
                s,
                "| plant | phase margin | crossover | gain margin up | gain margin down | peak \\|S\\| |"
            );
            let _ = writeln!(s, "| --- | --- | --- | --- | --- | --- |");
            for m in &p.plants {
                let g = &m.margins;
                let _ = writeln!(
                    s,
                    "| {} | {:.1}° | {:.0} Hz | {} | {} | {:.2} |",
                    m.plant,
                    g.phase_margin_deg,
                    g.crossover_hz,
                    g.gain_margin_up_db
                        .map_or("none".into(), |v| format!("{v:.1} dB")),
                    g.gain_margin_down_db
                        .map_or("none".into(), |v| format!("{v:.1} dB")),
                    g.sensitivity_peak
                );
            }
        }
        let _ = writeln!(
            s,
            "\n### Fig. 11: peak of eq. 17, tau_a = tau_b = 0.3 ms (paper: about 1.62, falling with g_ob)\n"
        );
        let _ = writeln!(s, "| g_ob | peak \\|S\\| | at |");
        let _ = writeln!(s, "| --- | --- | --- |");
        for r in &self.sensitivity_eq17 {
            let _ = writeln!(
                s,
                "| {} | {:.3} | {} |",
                r.g_ob,
                r.peak,
                r.peak_hz
                    .map_or("no resonant peak (→ 1 as f → ∞)".into(), |f| format!(
                        "{f:.0} Hz"
                    ))
            );
        }
        let _ = writeln!(
            s,
            "\n### Fig. 12: estimate tracking, CDOB at the centre (paper: 5 Hz ≈ exact; 80 Hz untuned 0.582 and −36°, tuned ≈ 1 and −14°)\n"
        );
        let _ = writeln!(
            s,
            "| injection | f | setting | g_ob | tau_a | tau_b | \\|d_hat/d\\| | phase | \\|d1/d\\| | \\|d2/d\\| |"
        );
        let _ = writeln!(
            s,
            "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"
        );
        for r in &self.tracking {
            let _ = writeln!(
                s,
                "| {} | {} Hz | {} | {} | {} | {} | {:.3} | {:+.1}° | {:.3} | {:.3} |{}",
                r.injection.name(),
                r.freq_hz,
                r.setting,
                r.g_ob,
                r.tau_a,
                r.tau_b,
                r.amplitude_ratio,
                r.phase_deg,
                r.d1_ratio,
                r.d2_ratio,
                if r.stable { "" } else { " unstable" }
            );
        }
        self.fig12_comparison(&mut s);
        let _ = writeln!(
            s,
            "\n### Fig. 13: 50 Hz, PID then CDOB at 1.5 s (paper: about 200 µm → about 25 µm)\n"
        );
        let _ = writeln!(
            s,
            "| injection | amplitude | PID (1.0-1.5 s) | CDOB (2.5-3.0 s) |"
        );
        let _ = writeln!(s, "| --- | --- | --- | --- |");
        for f in &self.fig13 {
            let _ = writeln!(
                s,
                "| {} | {:.4} {} | {} µm | {} µm |",
                f.injection.name(),
                f.amplitude,
                f.injection.unit(),
                opt(f.pp_before_um, 1),
                opt(f.pp_after_um, 1)
            );
        }
        let _ = writeln!(s, "\nThe same amplitude on the three positions (p-p µm):\n");
        let _ = writeln!(s, "| injection | plant | PID | DOB | CDOB |");
        let _ = writeln!(s, "| --- | --- | --- | --- | --- |");
        for r in &self.rejection_50hz {
            let _ = writeln!(
                s,
                "| {} | {} | {} | {} | {} |",
                r.injection.name(),
                r.plant,
                opt(r.pid_pp_um, 1),
                opt(r.dob_pp_um, 1),
                opt(r.cdob_pp_um, 1)
            );
        }
        let _ = writeln!(
            s,
            "\n### Stability on the six plants (simulated: settles after a step, no touchdown, no fault)\n"
        );
        let _ = writeln!(
            s,
            "| plant | PID | DOB | CDOB | alternative PID | linear, tabulated point (PID/DOB/CDOB) | linear, operating point (PID/DOB/CDOB) | eq. 13 \\|G_LA Δw\\|∞ | eq. 14 \\|G_LB Δn\\|∞ |"
        );
        let _ = writeln!(s, "| --- | --- | --- | --- | --- | --- | --- | --- | --- |");
        for r in &self.stability {
            let l = |x: &crate::experiments::stability::LinearStability| {
                format!("{}/{}/{}", x.pid, x.dob, x.cdob)
            };
            let _ = writeln!(
                s,
                "| {} | {} | {} | {} | {} | {} | {} | {:.3} | {:.3} |",
                r.plant,
                r.pid,
                r.dob,
                r.cdob,
                r.pid_alternative,
                l(&r.linear_tabulated),
                l(&r.linear_operating_point),
                r.eq13_14.dob_a_norm,
                r.eq13_14.dob_b_norm
            );
        }
        let _ = writeln!(
            s,
            "\n### Figs. 15-20 and Table 3: droplet impacts, p-p µm over {} seeds (mean ± std)\n",
            self.settings.seeds.len()
        );
        let _ = writeln!(
            s,
            "| injection | offset | scaled on | PID | DOB | CDOB | CDOB vs DOB | paper DOB | paper CDOB | paper CDOB vs DOB |"
        );
        let _ = writeln!(
            s,
            "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"
        );
        for r in &self.impacts {
            let paper = TABLE3.iter().find(|t| t.0 == r.offset_um);
            let (pd, pc, pr) = paper.map_or(("".into(), "".into(), "".into()), |t| {
                (
                    format!("{:.1} ± {:.1}", t.3, t.4),
                    format!("{:.1} ± {:.1}", t.1, t.2),
                    format!("{:+.0} %", -100.0 * (1.0 - t.1 / t.3)),
                )
            });
            let _ = writeln!(
                s,
                "| {} | {:+} µm | {} | {} | {} | {} | {} | {} | {} | {} |",
                r.injection.name(),
                r.offset_um,
                r.calibrated_on.unwrap_or("none"),
                ms(r.pid_pp_um),
                ms(r.dob_pp_um),
                ms(r.cdob_pp_um),
                pct(r.cdob_pp_um.map(|m| m.mean), r.dob_pp_um.map(|m| m.mean)),
                pd,
                pc,
                pr
            );
        }
        let _ = writeln!(
            s,
            "\n### Ablation: impact pulse duration (same impulse per impact), centre, mean p-p µm over 3 seeds\n"
        );
        let _ = writeln!(s, "| injection | pulse | median peak | PID | DOB | CDOB |");
        let _ = writeln!(s, "| --- | --- | --- | --- | --- | --- |");
        for r in &self.impacts_pulse_ablation {
            let _ = writeln!(
                s,
                "| {} | {} ms | {:.3} {} | {} | {} | {} |",
                r.injection.name(),
                r.pulse_ms,
                r.median_peak,
                r.injection.unit(),
                opt(r.pid_pp_um, 1),
                opt(r.dob_pp_um, 1),
                opt(r.cdob_pp_um, 1)
            );
        }
        s
    }
}

impl PaperReport {
    /// The Fig. 12 comparison at 80 Hz: the paper's figure, the setting found, eq. 8/16 there,
    /// and the closed loop there.
    fn fig12_comparison(&self, s: &mut String) {
        let _ = writeln!(
            s,
            "\nAt 80 Hz, the settings closest to the paper's figures (eq. 8 with eq. 16, ideal nominal plant; tau_a, tau_b searched over the controller's 0.1-10 ms; hit: within {} of the figure as a complex ratio), and the closed loop run at each (the rows above):\n",
            crate::experiments::fig12_fit::HIT_TOLERANCE
        );
        let _ = writeln!(
            s,
            "| paper | figure | search | g_ob | tau_a | tau_b | eq. 8/16 | hit | closed loop, amplifier | closed loop, rotor_force |"
        );
        let _ = writeln!(
            s,
            "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"
        );
        for r in &self.fig12_80hz {
            let f = &r.fit;
            let cl = |inj| {
                r.closed_loop
                    .iter()
                    .find(|c| c.injection == inj)
                    .map_or("not run".into(), |c| {
                        format!(
                            "{:.3} at {:+.1}°{}",
                            c.ratio,
                            c.phase_deg,
                            if c.stable { "" } else { " unstable" }
                        )
                    })
            };
            let _ = writeln!(
                s,
                "| {} | {:.3} at {:+.0}° | {} | {} | {:.3} ms | {:.3} ms | {:.3} at {:+.1}° | {} | {} | {} |",
                f.figure.name,
                f.figure.ratio,
                f.figure.phase_deg,
                f.constraint.label(),
                f.g_ob,
                f.tau_a * 1e3,
                f.tau_b * 1e3,
                f.ratio,
                f.phase_deg,
                if f.hits { "yes" } else { "no" },
                cl(crate::sim::disturbance::Injection::Amplifier),
                cl(crate::sim::disturbance::Injection::RotorForce)
            );
        }
    }
}

/// Opening marker of the generated block in `docs/paper-results.md`.
pub const BEGIN_MARKER: &str = "<!-- BEGIN GENERATED: vcan-sim paper --markdown -->";
/// Closing marker of the generated block.
pub const END_MARKER: &str = "<!-- END GENERATED -->";

/// Replace the text between [`BEGIN_MARKER`] and [`END_MARKER`] in `doc` by `tables`; `None`
/// if the markers are missing or out of order.
pub fn splice(doc: &str, tables: &str) -> Option<String> {
    splice_block(doc, BEGIN_MARKER, tables)
}

/// Replace the text between `begin` and the next [`END_MARKER`] in `doc` by `tables`; `None`
/// if the markers are missing or out of order.
pub fn splice_block(doc: &str, begin: &str, tables: &str) -> Option<String> {
    let a = doc.find(begin)? + begin.len();
    let b = doc[a..].find(END_MARKER)? + a;
    Some(format!("{}\n{}{}", &doc[..a], tables, &doc[b..]))
}

#[cfg(test)]
mod tests {
    #[test]
    fn splice_replaces_only_the_generated_block() {
        let doc = format!(
            "head\n{}\nold\n{}\ntail\n",
            super::BEGIN_MARKER,
            super::END_MARKER
        );
        let out = super::splice(&doc, "new\n").unwrap();
        assert_eq!(
            out,
            format!(
                "head\n{}\nnew\n{}\ntail\n",
                super::BEGIN_MARKER,
                super::END_MARKER
            )
        );
        assert!(super::splice("no markers", "x").is_none());
    }
}
