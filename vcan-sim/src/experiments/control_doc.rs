//! The design tables of `docs/control.md`, computed by `controller::analysis` (the linear,
//! discrete loop the controller implements), so no figure there is typed by hand.
//! `vcan-sim control-tables --update-doc docs/control.md` rewrites them; the test
//! `tests/control_doc.rs` fails when the committed doc differs from what this code computes.
//!
//! Each table sits between `<!-- BEGIN GENERATED: control NAME -->` and [`END_MARKER`].

use std::fmt::Write as _;

use controller::analysis::{
    DiscretePlant, Injection, Law, closed_loop_radius, disturbance_to_displacement, eq13_14_for,
    pid_margins, sensitivity_peak, tracking,
};
use controller::filter::SAMPLE_PERIOD as T;
use controller::nominal::{NominalModel, PhysicalParams};
use controller::{Mode, Params};

pub use crate::experiments::markdown::END_MARKER;

/// The tables, by block name, in the order of the doc.
pub const BLOCKS: [&str; 7] = [
    "shipped",
    "centre_margins",
    "six_plants",
    "eq17",
    "eq13_14",
    "tracking",
    "rejection_50hz",
];

/// The opening marker of block `name`.
pub fn begin_marker(name: &str) -> String {
    format!("<!-- BEGIN GENERATED: control {name} -->")
}

fn law(mode: Mode, g_ob: f32) -> Law {
    let p = Params {
        mode,
        g_ob,
        ..Params::default()
    };
    Law::new(&p, &NominalModel::centre()).expect("shipped settings are valid")
}

fn model_name(emf: bool) -> &'static str {
    if emf {
        "with back-EMF"
    } else {
        "eq. 1-4 (no back-EMF)"
    }
}

/// The markdown of block `name` (`None` for an unknown name).
pub fn block(name: &str) -> Option<String> {
    Some(match name {
        "shipped" => shipped(),
        "centre_margins" => centre_margins(),
        "six_plants" => six_plants(),
        "eq17" => eq17(),
        "eq13_14" => eq13_14(),
        "tracking" => tracking_table(),
        "rejection_50hz" => rejection(),
        _ => return None,
    })
}

/// `x` (an `f32` setting scaled to a display unit) without float noise: at most 4 decimals.
fn num(x: f64) -> String {
    let s = format!("{x:.4}");
    s.trim_end_matches('0').trim_end_matches('.').to_owned()
}

fn shipped() -> String {
    let p = Params::default();
    let k_wz = PhysicalParams::CENTRE.k_wz();
    let mut s = String::from("| | value |\n| --- | --- |\n");
    let _ = writeln!(s, "| mode | {} |", p.mode.name().to_uppercase());
    let _ = writeln!(s, "| `g_ob` | {} |", num(p.g_ob.into()));
    let _ = writeln!(s, "| `tau_a` | {} ms |", num(f64::from(p.tau_a) * 1e3));
    let _ = writeln!(s, "| `tau_b` | {} ms |", num(f64::from(p.tau_b) * 1e3));
    let _ = writeln!(s, "| `kp` | {} V/m |", num(p.kp.into()));
    let _ = writeln!(s, "| `ki` (integral time) | {} s |", num(p.ki.into()));
    let _ = writeln!(
        s,
        "| `kd` (derivative time) | {} ms |",
        num(f64::from(p.kd) * 1e3)
    );
    let _ = writeln!(
        s,
        "| `kf` (derivative filter) | {} µs (T/2 = {} µs) |",
        num(f64::from(p.kf) * 1e6),
        num(T / 2.0 * 1e6)
    );
    let _ = writeln!(
        s,
        "| `current_limit` | {} A ({:.3} V of command) |",
        num(p.current_limit.into()),
        f64::from(p.current_limit) / k_wz
    );
    s
}

fn centre_margins() -> String {
    let pid = law(Mode::Pid, 0.0).pid;
    let mut s = String::from(
        "| plant model | phase margin | crossover | gain margin | lower gain margin | max \\|S\\| |\n\
         | --- | --- | --- | --- | --- | --- |\n",
    );
    for emf in [false, true] {
        let m = pid_margins(&pid, &DiscretePlant::new(&PhysicalParams::CENTRE, emf, T));
        let _ = writeln!(
            s,
            "| {} | {:.1}° | {:.0} Hz | {:+.2} dB | {:.2} dB | {:.2} |",
            model_name(emf),
            m.phase_margin_deg,
            m.crossover_hz,
            m.gain_margin_db,
            m.lower_gain_margin_db,
            m.sensitivity_peak
        );
    }
    s
}

fn six_plants() -> String {
    let pid = law(Mode::Pid, 0.0).pid;
    let mut s = String::from(
        "| plant | model | PID PM | crossover | GM | lower GM | PID | DOB (`g_ob`=0) | CDOB (0.7) |\n\
         | --- | --- | --- | --- | --- | --- | --- | --- | --- |\n",
    );
    for emf in [false, true] {
        for (name, p) in PhysicalParams::SIX {
            let plant = DiscretePlant::new(&p, emf, T);
            let m = pid_margins(&pid, &plant);
            let r = [(Mode::Pid, 0.0), (Mode::Dob, 0.0), (Mode::Cdob, 0.7)]
                .map(|(mode, g)| closed_loop_radius(&law(mode, g), &plant));
            // an unstable loop (radius ≥ 1) in bold
            let cell = |x: f64| {
                if x < 1.0 {
                    format!("{x:.4}")
                } else {
                    format!("**{x:.4}**")
                }
            };
            let _ = writeln!(
                s,
                "| {name} | {} | {:.1}° | {:.0} Hz | {:+.2} | {:.2} | {} | {} | {} |",
                if emf { "back-EMF" } else { "eq. 1-4" },
                m.phase_margin_deg,
                m.crossover_hz,
                m.gain_margin_db,
                m.lower_gain_margin_db,
                cell(r[0]),
                cell(r[1]),
                cell(r[2])
            );
        }
    }
    s
}

fn eq17() -> String {
    let g_ob = [0.0, 0.3, 0.5, 0.7, 1.0];
    let mut s = String::from("| `g_ob` |");
    for g in g_ob {
        let _ = write!(s, " {g} |");
    }
    s += "\n| --- |";
    s += &" --- |".repeat(g_ob.len());
    s += "\n| peak |";
    for g in g_ob {
        let p = sensitivity_peak(g, 3e-4, 3e-4);
        // a peak at the top of the sweep is no resonance: |S| → 1 from below as f → ∞
        if p.hz > 0.5e6 {
            let _ = write!(s, " {:.4} (→ ∞) |", p.value);
        } else {
            let _ = write!(s, " {:.4} ({:.0} Hz) |", p.value, p.hz);
        }
    }
    // the implemented (Tustin, prewarped) filters of DOB B alone, up to Nyquist
    let obs = law(Mode::Dob, 0.0).obs;
    let d = controller::analysis::peak(|w| {
        if w * T >= std::f64::consts::PI {
            return 0.0;
        }
        (1.0 - obs.responses(w, T)[3]).norm()
    });
    let _ = writeln!(
        s,
        "\n\nThe implemented discrete filters at `g_ob` = 0: peak {:.4} at {:.0} Hz.",
        d.value, d.hz
    );
    s
}

fn eq13_14() -> String {
    let mut s = String::from(
        "| plant | \\|\\|G_LA Δ_w\\|\\|∞ | at | \\|\\|G_LB Δ_n\\|\\|∞ | at | both ≤ 1 |\n\
         | --- | --- | --- | --- | --- | --- |\n",
    );
    for (name, p) in PhysicalParams::SIX {
        let c = eq13_14_for(&NominalModel::centre(), &p, 3e-4, 3e-4);
        let _ = writeln!(
            s,
            "| {name} | {:.3} | {:.0} Hz | {:.3} | {:.0} Hz | {} |",
            c.dob_a.value,
            c.dob_a.hz,
            c.dob_b.value,
            c.dob_b.hz,
            c.holds()
        );
    }
    s
}

fn tracking_table() -> String {
    let plant = DiscretePlant::new(&PhysicalParams::CENTRE, false, T);
    let mut s =
        String::from("| law | 5 Hz ratio / phase | 80 Hz ratio / phase |\n| --- | --- | --- |\n");
    for (label, mode, g) in [
        ("DOB (`g_ob` 0)", Mode::Dob, 0.0),
        ("CDOB 0.7", Mode::Cdob, 0.7),
        ("CDOB 1.0", Mode::Cdob, 1.0),
    ] {
        let at = |hz| tracking(&law(mode, g), &plant, Injection::Amplifier, hz);
        let (r5, p5) = at(5.0);
        let (r80, p80) = at(80.0);
        let _ = writeln!(s, "| {label} | {r5:.4} / {p5:.2}° | {r80:.4} / {p80:.2}° |");
    }
    // the settings that reach the paper's Fig. 12 figures (docs/paper-results.md)
    use crate::experiments::fig12_fit::{Constraint, TUNED, UNTUNED, fit};
    for (figure, constraint) in [
        (UNTUNED, Constraint::PaperGob),
        (TUNED, Constraint::FreeGob),
    ] {
        let f = fit(&figure, constraint);
        let law = Law::new(
            &crate::experiments::tracking::setting_of(&f).params,
            &NominalModel::centre(),
        )
        .expect("the fit is inside the controller's ranges");
        let at = |hz| tracking(&law, &plant, Injection::Amplifier, hz);
        let (r5, p5) = at(5.0);
        let (r80, p80) = at(80.0);
        let _ = writeln!(
            s,
            "| CDOB {}, Fig. 12 {} fit ({} / {} ms) | {r5:.4} / {p5:.2}° | {r80:.4} / {p80:.2}° |",
            f.g_ob,
            figure.name,
            num(f.tau_a * 1e3),
            num(f.tau_b * 1e3)
        );
    }
    s
}

fn rejection() -> String {
    let mut s =
        String::from("| injection | plant model | DOB | CDOB (0.7) |\n| --- | --- | --- | --- |\n");
    for inj in [Injection::Amplifier, Injection::RotorForce] {
        for emf in [false, true] {
            let plant = DiscretePlant::new(&PhysicalParams::CENTRE, emf, T);
            let amp =
                |mode, g| disturbance_to_displacement(&law(mode, g), &plant, inj, 50.0).norm();
            let pid = amp(Mode::Pid, 0.0);
            let (dob, cdob) = (amp(Mode::Dob, 0.0) / pid, amp(Mode::Cdob, 0.7) / pid);
            let _ = writeln!(
                s,
                "| {} | {} | {dob:.3} ({:.1} µm) | {cdob:.3} ({:.1} µm) |",
                match inj {
                    Injection::Amplifier => "amplifier",
                    Injection::RotorForce => "rotor force",
                },
                if emf { "back-EMF" } else { "eq. 1-4" },
                200.0 * dob,
                200.0 * cdob
            );
        }
    }
    // DOB A alone (g_ob = 1 while PID runs) against a rotor force, back-EMF plant
    let plant = DiscretePlant::new(&PhysicalParams::CENTRE, true, T);
    let seen = |hz| {
        controller::analysis::estimate_tracking(
            &law(Mode::Pid, 0.0),
            &plant,
            Injection::RotorForce,
            hz,
            1.0,
        )
        .0
    };
    let _ = writeln!(
        s,
        "\nDOB A's estimate of a rotor force (back-EMF plant, relative to the equivalent disturbance): {:.1} % at 5 Hz, {:.1} % at 80 Hz.",
        100.0 * seen(5.0),
        100.0 * seen(80.0)
    );
    s
}

/// `doc` with every block of [`BLOCKS`] regenerated; an error names a block whose markers are
/// missing.
pub fn update(doc: &str) -> Result<String, String> {
    let mut out = doc.to_owned();
    for name in BLOCKS {
        let tables = block(name).expect("a known block");
        out = crate::experiments::markdown::splice_block(&out, &begin_marker(name), &tables)
            .ok_or_else(|| {
                format!(
                    "no generated block `{name}`: add the lines {} and {END_MARKER}",
                    begin_marker(name)
                )
            })?;
    }
    Ok(out)
}
