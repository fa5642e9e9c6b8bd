//! The implemented discrete loop around a sampled plant: closed-loop poles, PID margins,
//! disturbance-estimate tracking and disturbance-to-displacement responses.
//!
//! Timing is the controller's: `z(k)`, `i(k)` sampled, `u(k)` computed, applied (held) from
//! `k+1` to `k+2`. So the loop is `C(z) · z⁻¹ · P_zoh(z)`, exact at the sampling instants.

use super::plant::{DiscretePlant, Injection, Output};
use super::roots::spectral_radius;
use crate::dob::ObserverCoeffs;
use crate::filter::SAMPLE_PERIOD;
use crate::nominal::NominalModel;
use crate::params::{Field, Mode, ParamError, Params};
use crate::pid::PidCoeffs;
use crate::tf::{Poly, Tf};
use num_complex::Complex64;

/// The controller's linear law: PID, observers and the compensation weights `(wa, wb)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Law {
    /// PID.
    pub pid: PidCoeffs,
    /// Observers.
    pub obs: ObserverCoeffs,
    /// Weights of `d1` and `d2` in the compensation.
    pub weights: (f64, f64),
}

impl Law {
    /// The law the controller runs for `params` (its mode and `g_ob`) with observers for `model`.
    pub fn new(params: &Params, model: &NominalModel) -> Result<Self, ParamError> {
        params.validate()?;
        let t = SAMPLE_PERIOD;
        let pid = PidCoeffs::new(
            params.kp.into(),
            params.ki.into(),
            params.kd.into(),
            params.kf.into(),
            t,
        )
        .map_err(|source| ParamError::Unrealisable {
            field: Field::Kf,
            source,
        })?;
        let obs = ObserverCoeffs::new(model, params.tau_a.into(), params.tau_b.into(), t).map_err(
            |source| ParamError::Unrealisable {
                field: Field::TauA,
                source,
            },
        )?;
        let g = f64::from(params.g_ob);
        let weights = match params.mode {
            Mode::Pid => (0.0, 0.0),
            Mode::Dob => (0.0, 1.0),
            Mode::Cdob => (g, 1.0 - g),
        };
        Ok(Self { pid, obs, weights })
    }
}

fn z_of(w: f64) -> Complex64 {
    Complex64::from_polar(1.0, w * SAMPLE_PERIOD)
}

/// Characteristic polynomial of the closed loop (roots = closed-loop poles in `z`):
/// `z DA DB DC DP - (wa NA DB + wb NB DA) DC DP + (NC DB + wb NBi DC) NPo DA + wa NAi NPa DB DC`
/// from `u (1 - z⁻¹ (wa QA + wb QB)) = -(C + wb QBi) y - wa QAi i`, `y = z⁻¹ Po u`,
/// `i = z⁻¹ Pa u` over the common denominator.
pub fn characteristic(law: &Law, plant: &DiscretePlant) -> Poly {
    let [ai, au, bz, bu] = law.obs.tf_z();
    let c = law.pid.tf_z();
    let po = plant.tf(Injection::Amplifier, Output::Displacement);
    let pa = plant.tf(Injection::Amplifier, Output::Current);
    let (wa, wb) = law.weights;
    let z = Poly::new(&[0.0, 1.0]);
    let (da, db, dc, dp) = (au.den, bu.den, c.den, po.den);
    let t0 = z.mul(&da).mul(&db).mul(&dc).mul(&dp);
    let t1 = au
        .num
        .mul(&db)
        .scale(wa)
        .add(&bu.num.mul(&da).scale(wb))
        .mul(&dc)
        .mul(&dp)
        .scale(-1.0);
    let t2 = c
        .num
        .mul(&db)
        .add(&bz.num.mul(&dc).scale(wb))
        .mul(&po.num)
        .mul(&da);
    let t3 = ai.num.mul(&pa.num).mul(&db).mul(&dc).scale(wa);
    t0.add(&t1).add(&t2).add(&t3)
}

/// Largest closed-loop pole magnitude (< 1: stable).
pub fn closed_loop_radius(law: &Law, plant: &DiscretePlant) -> f64 {
    spectral_radius(&characteristic(law, plant))
}

/// True if the closed loop of `law` around `plant` is asymptotically stable.
pub fn is_stable(law: &Law, plant: &DiscretePlant) -> bool {
    closed_loop_radius(law, plant) < 1.0
}

/// The PID loop gain `C(z) z⁻¹ Po(z)` at `w` rad/s (negative feedback: `u = C (z_ref - z)`).
pub fn pid_loop_gain(pid: &PidCoeffs, plant: &DiscretePlant, w: f64) -> Complex64 {
    let zz = z_of(w);
    pid.tf_z().eval(zz)
        * plant
            .tf(Injection::Amplifier, Output::Displacement)
            .eval(zz)
        / zz
}

/// The PID loop gain as one discrete transfer function `C(z) Po(z) / z`.
pub fn pid_loop_tf(pid: &PidCoeffs, plant: &DiscretePlant) -> Tf {
    let delay = Tf::new(&[1.0], &[0.0, 1.0]);
    pid.tf_z()
        .series(&plant.tf(Injection::Amplifier, Output::Displacement))
        .series(&delay)
}

/// Stability margins of a loop gain.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Margins {
    /// Highest gain crossover, Hz.
    pub crossover_hz: f64,
    /// Phase margin at that crossover, degrees.
    pub phase_margin_deg: f64,
    /// Factor by which the gain may grow before instability, dB (`+inf` if none).
    pub gain_margin_db: f64,
    /// Factor by which the gain may shrink before instability, dB (negative; `-inf` if none).
    /// An open-loop unstable plant always has one.
    pub lower_gain_margin_db: f64,
    /// Peak of the sensitivity `|1 / (1 + L)|`.
    pub sensitivity_peak: f64,
}

/// Margins of `L(w)` sampled from 1 Hz to just below Nyquist (log grid, crossings refined by
/// bisection).
pub fn margins(l: impl Fn(f64) -> Complex64) -> Margins {
    let nyq = core::f64::consts::PI / SAMPLE_PERIOD;
    let (w0, w1) = (2.0 * core::f64::consts::PI, nyq * 0.9999);
    let n = 3000;
    let grid = |k: usize| w0 * libm::pow(w1 / w0, k as f64 / n as f64);
    let bisect = |mut a: f64, mut b: f64, f: &dyn Fn(f64) -> f64| {
        let fa = f(a);
        for _ in 0..60 {
            let m = 0.5 * (a + b);
            if (f(m) > 0.0) == (fa > 0.0) {
                a = m;
            } else {
                b = m;
            }
        }
        0.5 * (a + b)
    };
    let mag = |w: f64| l(w).norm() - 1.0;
    let im = |w: f64| l(w).im;
    let mut out = Margins {
        crossover_hz: f64::NAN,
        phase_margin_deg: f64::NAN,
        gain_margin_db: f64::INFINITY,
        lower_gain_margin_db: f64::NEG_INFINITY,
        sensitivity_peak: 0.0,
    };
    let mut prev = l(w0);
    for k in 1..=n {
        let (wa, wb) = (grid(k - 1), grid(k));
        let cur = l(wb);
        out.sensitivity_peak = out.sensitivity_peak.max(1.0 / (1.0 + cur).norm());
        if (prev.norm() - 1.0) * (cur.norm() - 1.0) <= 0.0 && prev.norm() != cur.norm() {
            let wc = bisect(wa, wb, &mag);
            let ph = l(wc).arg().to_degrees();
            out.crossover_hz = wc / (2.0 * core::f64::consts::PI);
            out.phase_margin_deg = 180.0 + ph;
            if out.phase_margin_deg > 180.0 {
                out.phase_margin_deg -= 360.0;
            }
        }
        if prev.im * cur.im <= 0.0 && prev.im != cur.im {
            let wp = bisect(wa, wb, &im);
            let v = l(wp);
            if v.re < 0.0 {
                let gm = -20.0 * libm::log10(v.norm());
                if gm >= 0.0 {
                    out.gain_margin_db = out.gain_margin_db.min(gm);
                } else {
                    out.lower_gain_margin_db = out.lower_gain_margin_db.max(gm);
                }
            }
        }
        prev = cur;
    }
    out
}

/// Margins of the PID of `params` around `plant` with the one-sample delay.
pub fn pid_margins(pid: &PidCoeffs, plant: &DiscretePlant) -> Margins {
    let l = pid_loop_tf(pid, plant);
    margins(|w| l.eval(z_of(w)))
}

struct Responses {
    c: Complex64,
    qai: Complex64,
    qa: Complex64,
    qbi: Complex64,
    qb: Complex64,
    po: Complex64,
    pa: Complex64,
    zi: Complex64,
}

fn responses(law: &Law, plant: &DiscretePlant, w: f64) -> Responses {
    let zz = z_of(w);
    let [ai, au, bz, bu] = law.obs.tf_z();
    let ev = |t: &Tf| t.eval(zz);
    Responses {
        c: ev(&law.pid.tf_z()),
        qai: ev(&ai),
        qa: ev(&au),
        qbi: ev(&bz),
        qb: ev(&bu),
        po: ev(&plant.tf(Injection::Amplifier, Output::Displacement)),
        pa: ev(&plant.tf(Injection::Amplifier, Output::Current)),
        zi: 1.0 / zz,
    }
}

/// Closed-loop response at `w` to a unit disturbance at `injection`:
/// `(v, y, i, c)` = applied command, displacement, current, compensation.
fn closed(law: &Law, plant: &DiscretePlant, inj: Injection, w: f64) -> [Complex64; 4] {
    let r = responses(law, plant, w);
    let zz = z_of(w);
    let (yd, id) = (
        plant.tf(inj, Output::Displacement).eval(zz),
        plant.tf(inj, Output::Current).eval(zz),
    );
    let (wa, wb) = law.weights;
    let q = wa * r.qa + wb * r.qb;
    let h = r.c * r.po + wa * r.qai * r.pa + wb * r.qbi * r.po;
    let delta = 1.0 + r.zi * (h - q);
    let v = -r.zi * ((r.c + wb * r.qbi) * yd + wa * r.qai * id) / delta;
    let y = r.po * v + yd;
    let i = r.pa * v + id;
    let c = wa * (r.qai * i - r.qa * v) + wb * (r.qbi * y - r.qb * v);
    [v, y, i, c]
}

/// The disturbance `d` that an estimate is compared with, per unit of the injected one, at
/// `w` rad/s: 1 at the amplifier; for a rotor force its amplifier-referred equivalent
/// `P_F / P_u` (the amplifier input that moves the rotor the same way).
fn amplifier_referred(plant: &DiscretePlant, inj: Injection, w: f64) -> Complex64 {
    match inj {
        Injection::Amplifier => Complex64::new(1.0, 0.0),
        Injection::RotorForce => {
            let zz = z_of(w);
            plant.tf(inj, Output::Displacement).eval(zz)
                / plant
                    .tf(Injection::Amplifier, Output::Displacement)
                    .eval(zz)
        }
    }
}

/// Tracking of the estimate that the law subtracts, at `freq_hz`, in closed loop:
/// `(amplitude ratio, phase in degrees)` of `d̂ / d`. For a rotor force `d` is its
/// amplifier-referred equivalent `d_eq = F · P_F / P_u` (the amplifier input that moves the
/// rotor the same way).
pub fn tracking(law: &Law, plant: &DiscretePlant, inj: Injection, freq_hz: f64) -> (f64, f64) {
    let w = 2.0 * core::f64::consts::PI * freq_hz;
    let [_, _, _, c] = closed(law, plant, inj, w);
    let d_ref = amplifier_referred(plant, inj, w);
    let t = c / d_ref;
    (t.norm(), t.arg().to_degrees())
}

/// Tracking of the fused estimate `g_ob d1 + (1 - g_ob) d2` while `law` runs (which may be PID,
/// the observers then only watch): `(amplitude ratio, phase in degrees)` of `d̂ / d`.
pub fn estimate_tracking(
    law: &Law,
    plant: &DiscretePlant,
    inj: Injection,
    freq_hz: f64,
    g_ob: f64,
) -> (f64, f64) {
    let w = 2.0 * core::f64::consts::PI * freq_hz;
    let [v, y, i, _] = closed(law, plant, inj, w);
    let r = responses(law, plant, w);
    let d1 = r.qai * i - r.qa * v;
    let d2 = r.qbi * y - r.qb * v;
    let d_ref = amplifier_referred(plant, inj, w);
    let t = (g_ob * d1 + (1.0 - g_ob) * d2) / d_ref;
    (t.norm(), t.arg().to_degrees())
}

/// Displacement per unit disturbance (m/V or m/N) at `freq_hz`, in closed loop.
pub fn disturbance_to_displacement(
    law: &Law,
    plant: &DiscretePlant,
    inj: Injection,
    freq_hz: f64,
) -> Complex64 {
    closed(law, plant, inj, 2.0 * core::f64::consts::PI * freq_hz)[1]
}
