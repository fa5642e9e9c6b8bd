//! The node's stability guard: before a change to `τ_a`, `τ_b`, `g_ob`, the PID gains (or the
//! nominal model) takes effect, the discrete closed loop it would run is checked on every
//! plant of the uncertainty set ([`PhysicalParams::SIX`], with back-EMF: the paper's six
//! operating points) and eq. 17's sensitivity peak of the nominal design against
//! `guard_peak_limit`.
//!
//! The check is a state machine with bounded work per [`Check::step`]: one plant's exact ZOH
//! sampling and the loop's characteristic polynomial, or that polynomial's pole radius (by
//! the Schur-Cohn test, [`super::schur`], no root finding), or a slice of eq. 17's magnitude.
//! The node runs one step per poll, so a change is decided [`Check::STAGES`] polls after it
//! arrived. Its findings agree with `controller::analysis` (`closed_loop_radius`,
//! `sensitivity_peak`) to 1e-5 and 0.5 % (tested).

use super::schur;
use crate::analysis::{DiscretePlant, Law, characteristic};
use crate::dob::{g_la, g_lb};
use crate::filter::SAMPLE_PERIOD;
use crate::nominal::{NominalModel, PhysicalParams};
use crate::params::{Mode, ParamError, Params};
use crate::tf::{Poly, Tf};
use proto::Raw;
use proto::tune::{GuardCheck, GuardVerdict, PLANT_EQ17};

/// Largest closed-loop pole magnitude the guard accepts on any plant: below 1 is stable; the
/// shipped design's slowest pole (its integral action) sits at 0.9961.
pub const RADIUS_LIMIT: f32 = 0.9999;

/// The set the guard judges for a change from `before` to `after`: `after` as it runs, or, when
/// the change does not alter the law running now (`g_ob` under PID or DOB, `τ_a` under DOB,
/// the observers under PID), `after` in CDOB, where the new values take effect.
pub fn judged(before: &Params, after: &Params) -> Params {
    let running = |p: &Params| match p.mode {
        Mode::Pid => (0.0, 0.0, 0.0, 0.0),
        Mode::Dob => (0.0, 1.0, 0.0, p.tau_b),
        Mode::Cdob => (p.g_ob, 1.0 - p.g_ob, p.tau_a, p.tau_b),
    };
    if running(before) == running(after) {
        Params {
            mode: Mode::Cdob,
            ..*after
        }
    } else {
        *after
    }
}

/// Whether a change from `before` to `after` touches the law's parameters: `g_ob`, `τ_a`,
/// `τ_b` and the PID gains (the candidate is then checked with the mode it runs, on all six
/// plants). A mode switch or a setpoint move alone is judged on the operating region instead
/// ([`judgement`]); the current limit is not judged.
pub fn guards_law(before: &Params, after: &Params) -> bool {
    let law = |p: &Params| (p.g_ob, p.tau_a, p.tau_b, p.kp, p.ki, p.kd, p.kf);
    law(before) != law(after)
}

/// Every plant of [`PhysicalParams::SIX`] (one bit each, in its order).
pub const ALL_PLANTS: u8 = (1 << PhysicalParams::SIX.len()) - 1;

/// Axial offset of each plant of [`PhysicalParams::SIX`], m.
const PLANT_OFFSETS_M: [f32; 6] = [0.0, -1e-4, 1e-4, 0.0, -1e-4, 1e-4];

/// How far from the operating region an offset plant is still judged, m. The six plants sample
/// ±0.1 mm every 0.1 mm; an offset plant is left out only while the region stays within
/// 25 µm of the centre. (On the 0.4 A plants interpolated between the centre and ±0.1 mm the
/// conventional DOB's pole radius stays at the centre's 0.99611 up to 62.5 µm and crosses 1
/// near 80 µm: docs/tuning.md, "Guarded mode switches".)
pub const REGION_REACH_M: f32 = 75e-6;

/// The plants of the operating region `[lo, hi]` (m): the centre plants always (the nominal
/// model's operating point), an offset plant when the region comes within
/// [`REGION_REACH_M`] of its offset.
pub fn region_plants(lo: f32, hi: f32) -> u8 {
    let mut mask = 0;
    for (k, &g) in PLANT_OFFSETS_M.iter().enumerate() {
        if g == 0.0 || (lo - REGION_REACH_M <= g && g <= hi + REGION_REACH_M) {
            mask |= 1 << k;
        }
    }
    mask
}

/// What the guard judges for a change from `before` to `after` with the rotor at `z_m` (m;
/// the node passes the setpoint while the rotor levitates, else its measured position): the set and the plants (a mask of [`PhysicalParams::SIX`]), or `None` when the
/// change is not guarded (the current limit alone).
///
/// - A change of the law's parameters ([`guards_law`]): [`judged`] on all six plants, since
///   the rotor may be put anywhere in ±0.1 mm while they are in force.
/// - A switch of the mode or a move of the setpoint: `after` as it runs, on the plants of the
///   operating region, the span of the setpoint before and after and `z_m`
///   ([`region_plants`]). The conventional DOB, unstable on the 0.4 A offsets, is so allowed
///   at the centre and refused at an offset, and a setpoint move under it is judged again.
pub fn judgement(before: &Params, after: &Params, z_m: f32) -> Option<(Params, u8)> {
    if guards_law(before, after) {
        return Some((judged(before, after), ALL_PLANTS));
    }
    if before.mode == after.mode && before.z_ref == after.z_ref {
        return None;
    }
    let z = if z_m.is_finite() { z_m } else { 0.0 };
    let lo = before.z_ref.min(after.z_ref).min(z);
    let hi = before.z_ref.max(after.z_ref).max(z);
    Some((*after, region_plants(lo, hi)))
}

/// Bisection steps of a plant's pole radius over `[0, 2]`: to 2e-6.
const RADIUS_STEPS: u32 = 20;
/// Points of eq. 17's magnitude per poll, and polls of them: 256 log-spaced points from 1 Hz
/// to 100 kHz, then one poll refining the largest.
const PEAK_POINTS_PER_STAGE: usize = 32;
const PEAK_STAGES: usize = 8;
const PEAK_POINTS: usize = PEAK_POINTS_PER_STAGE * PEAK_STAGES;
/// Golden-section steps of the refinement.
const PEAK_REFINE_STEPS: u32 = 30;

/// A check in progress of one candidate set.
#[derive(Clone, Debug)]
pub struct Check {
    law: Law,
    params: Params,
    peak_limit: f32,
    /// The plants judged (a mask of [`PhysicalParams::SIX`]).
    plants: u8,
    next: usize,
    worst: Option<GuardVerdict>,
    /// The loop's characteristic polynomial of the plant under check (between its two stages).
    loop_poly: Poly,
    /// Eq. 17's low-passes, built once.
    lowpass: Option<(Tf, Tf, f64)>,
    /// The largest `|S|` so far and where (point index).
    peak: (f64, usize),
}

fn verdict(plant: u8, check: GuardCheck, value: f32, limit: f32) -> GuardVerdict {
    GuardVerdict {
        plant,
        check,
        value: Raw::from_bits(value.to_bits()),
        limit: Raw::from_bits(limit.to_bits()),
    }
}

fn peak_w(k: f64) -> f64 {
    let tau = 2.0 * core::f64::consts::PI;
    tau * libm::pow(10.0, 5.0 * k / (PEAK_POINTS - 1) as f64)
}

impl Check {
    /// Steps of a whole check: two per plant of the six (the loop polynomial, then its pole
    /// radius), then eq. 17's peak in 8 polls of 32 points and one refinement.
    pub const STAGES: usize = 2 * PhysicalParams::SIX.len() + PEAK_STAGES + 1;

    /// Starts checking `params` with observers for `model`; `Err` when the set does not even
    /// build (nothing to check: the write is refused as invalid).
    pub fn new(params: &Params, model: &NominalModel, peak_limit: f32) -> Result<Self, ParamError> {
        // Eq. 17 is the observers' design; PID alone has no fusion to judge.
        let lowpass = match params.mode {
            Mode::Pid => None,
            Mode::Dob => Some(0.0),
            Mode::Cdob => Some(f64::from(params.g_ob)),
        }
        .map(|g| (g_la(params.tau_a.into()), g_lb(params.tau_b.into()), g));
        Ok(Self {
            law: Law::new(params, model)?,
            params: *params,
            peak_limit,
            plants: ALL_PLANTS,
            next: 0,
            worst: None,
            loop_poly: Poly::new(&[1.0]),
            lowpass,
            peak: (0.0, 0),
        })
    }

    /// The same check on the plants of `mask` only (a mask of [`PhysicalParams::SIX`]; the
    /// others' stages pass at once). At least the centre is judged.
    pub fn on_plants(mut self, mask: u8) -> Self {
        self.plants = (mask & ALL_PLANTS) | 1;
        self
    }

    /// The candidate under check.
    pub fn params(&self) -> &Params {
        &self.params
    }

    fn sensitivity(&self, w: f64) -> f64 {
        match &self.lowpass {
            Some((la, lb, g)) => (1.0 - (*g * la.freq(w) + (1.0 - *g) * lb.freq(w))).norm(),
            None => 1.0,
        }
    }

    /// Runs the next stage. `Some(verdict)` when the check is decided: the first failing
    /// finding, or the worst passing one (the largest pole radius) when all pass.
    pub fn step(&mut self) -> Option<GuardVerdict> {
        let stage = self.next;
        self.next += 1;
        let plants = 2 * PhysicalParams::SIX.len();
        let found = if stage < plants {
            if self.plants & (1 << (stage / 2)) == 0 {
                return None; // outside the region judged
            }
            let (_, plant) = PhysicalParams::SIX[stage / 2];
            if stage.is_multiple_of(2) {
                let sampled = DiscretePlant::new(&plant, true, SAMPLE_PERIOD);
                self.loop_poly = characteristic(&self.law, &sampled);
                return None;
            }
            let r = schur::radius(&self.loop_poly, 0.0, 2.0, RADIUS_STEPS) as f32;
            verdict((stage / 2) as u8, GuardCheck::PoleRadius, r, RADIUS_LIMIT)
        } else if stage < plants + PEAK_STAGES {
            let first = (stage - plants) * PEAK_POINTS_PER_STAGE;
            for k in first..first + PEAK_POINTS_PER_STAGE {
                let v = self.sensitivity(peak_w(k as f64));
                if v > self.peak.0 {
                    self.peak = (v, k);
                }
            }
            return None;
        } else {
            // golden section between the neighbours of the largest point
            let k = self.peak.1 as f64;
            let (mut a, mut b) = (peak_w((k - 1.0).max(0.0)), peak_w(k + 1.0));
            let g = 0.5 * (libm::sqrt(5.0) - 1.0);
            for _ in 0..PEAK_REFINE_STEPS {
                let (c, d) = (b - g * (b - a), a + g * (b - a));
                if self.sensitivity(c) > self.sensitivity(d) {
                    b = d;
                } else {
                    a = c;
                }
            }
            let peak = self.peak.0.max(self.sensitivity(0.5 * (a + b)));
            verdict(
                PLANT_EQ17,
                GuardCheck::SensitivityPeak,
                peak as f32,
                self.peak_limit,
            )
        };
        if !found.passed() {
            return Some(found);
        }
        if found.check == GuardCheck::PoleRadius
            && self.worst.is_none_or(|w| found.value() > w.value())
        {
            self.worst = Some(found);
        }
        if self.next >= Self::STAGES {
            return self.worst.or(Some(found));
        }
        None
    }

    /// Runs every remaining stage at once (tests, and owners with time to spare).
    pub fn run(mut self) -> GuardVerdict {
        loop {
            if let Some(v) = self.step() {
                return v;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proto::tune::PLANT_NAMES;

    fn check(p: Params) -> GuardVerdict {
        Check::new(&p, &NominalModel::centre(), 1.7).unwrap().run()
    }

    #[test]
    fn plant_names_follow_the_six() {
        for (i, (name, _)) in PhysicalParams::SIX.iter().enumerate() {
            assert_eq!(PLANT_NAMES[i], *name);
        }
    }

    #[test]
    fn the_shipped_set_passes_with_its_slowest_pole() {
        let v = check(Params::default());
        assert!(v.passed(), "{v:?}");
        assert_eq!(v.check, GuardCheck::PoleRadius);
        assert!((v.value() - 0.9961).abs() < 5e-4, "{v:?}");
    }

    /// The conventional DOB's fusion (`g_ob = 0`) is unstable on the 0.4 A offsets
    /// (docs/control.md): refused, naming the first failing plant and its pole radius.
    #[test]
    fn a_destabilising_fusion_names_the_failing_plant() {
        let v = check(Params {
            g_ob: 0.0,
            ..Params::default()
        });
        assert!(!v.passed());
        assert_eq!(PLANT_NAMES[v.plant as usize], "minus100um_0.4A");
        assert_eq!(v.check, GuardCheck::PoleRadius);
        assert!(v.value() > 1.005 && v.value() < 1.01, "{v:?}");
    }

    #[test]
    fn the_peak_limit_refuses_on_its_own() {
        let p = Params {
            g_ob: 0.3,
            tau_a: 3e-3,
            tau_b: 1e-4,
            ..Params::default()
        };
        let v = Check::new(&p, &NominalModel::centre(), 1.2).unwrap().run();
        assert_eq!(v.plant, PLANT_EQ17);
        assert!(!v.passed() && v.value() > 1.3, "{v:?}");
        assert!(check(p).passed());
    }

    /// The node's bounded check finds what the analysis finds (roots, fine peak search) on the
    /// shipped set, the destabilising one and a lopsided one. (Not at `τ_b` = 10 ms, where
    /// DOB B's fourfold pole near 0.99 clusters with others: the Schur-Cohn radius is 0.99807,
    /// the root finder's 0.99555; docs/tuning.md.)
    #[test]
    fn agrees_with_the_analysis() {
        use crate::analysis::{closed_loop_radius, sensitivity_peak};
        for (g, ta, tb) in [(0.7, 3e-4, 3e-4), (0.0, 3e-4, 3e-4), (0.3, 3e-3, 1e-4)] {
            let p = Params {
                g_ob: g,
                tau_a: ta,
                tau_b: tb,
                ..Params::default()
            };
            let mut c = Check::new(&p, &NominalModel::centre(), 10.0).unwrap();
            let law = c.law;
            let mut radii = [0.0f32; 6];
            let mut peak = 0.0;
            for stage in 0..Check::STAGES {
                let v = c.step();
                if stage % 2 == 1 && stage < 12 {
                    radii[stage / 2] = schur::radius(&c.loop_poly, 0.0, 2.0, RADIUS_STEPS) as f32;
                }
                if let Some(v) = v.filter(|_| stage == Check::STAGES - 1) {
                    assert!(v.passed() || g == 0.0);
                }
                peak = c.peak.0;
            }
            for (i, (name, plant)) in PhysicalParams::SIX.iter().enumerate() {
                let want =
                    closed_loop_radius(&law, &DiscretePlant::new(plant, true, SAMPLE_PERIOD));
                assert!(
                    (f64::from(radii[i]) - want).abs() < 1e-5,
                    "{g} {ta} {tb} {name}: {} vs {want}",
                    radii[i]
                );
            }
            let want = sensitivity_peak(f64::from(g), ta.into(), tb.into()).value;
            assert!(
                peak <= want + 1e-9 && peak > want * 0.995,
                "peak {peak} vs {want}"
            );
        }
    }

    #[test]
    fn one_stage_per_step() {
        let mut c = Check::new(&Params::default(), &NominalModel::centre(), 1.7).unwrap();
        for _ in 1..Check::STAGES {
            assert!(c.step().is_none());
        }
        assert!(c.step().is_some());
    }

    #[test]
    fn the_region_takes_the_offset_plants_beyond_25_um() {
        assert_eq!(region_plants(0.0, 0.0), 0b001_001, "the centre plants");
        assert_eq!(region_plants(-2.4e-5, 2.4e-5), 0b001_001);
        assert_eq!(region_plants(-1e-4, 0.0), 0b011_011);
        assert_eq!(region_plants(0.0, 3e-5), 0b101_101);
        assert_eq!(region_plants(-1e-4, 1e-4), ALL_PLANTS);
    }

    #[test]
    fn a_switch_or_a_move_is_judged_on_its_region_a_law_change_everywhere() {
        let a = Params::default();
        let dob = Params {
            mode: Mode::Dob,
            ..a
        };
        assert_eq!(judgement(&a, &dob, 1e-6), Some((dob, 0b001_001)));
        // the rotor measured at −0.1 mm, or the setpoint moving there
        assert_eq!(judgement(&a, &dob, -1e-4), Some((dob, 0b011_011)));
        let moved = Params {
            z_ref: -1e-4,
            ..dob
        };
        assert_eq!(judgement(&dob, &moved, 0.0), Some((moved, 0b011_011)));
        let law = Params { g_ob: 0.5, ..a };
        assert_eq!(judgement(&a, &law, 0.0), Some((law, ALL_PLANTS)));
        assert_eq!(
            judgement(
                &a,
                &Params {
                    current_limit: 0.3,
                    ..a
                },
                0.0
            ),
            None
        );
        // DOB on the centre plants passes; on the region of −0.1 mm it fails there
        let on = |mask| {
            Check::new(&dob, &NominalModel::centre(), 1.7)
                .unwrap()
                .on_plants(mask)
                .run()
        };
        assert!(on(0b001_001).passed());
        let v = on(0b011_011);
        assert_eq!(PLANT_NAMES[v.plant as usize], "minus100um_0.4A");
        assert!(!v.passed());
    }

    #[test]
    fn only_the_law_is_guarded() {
        let a = Params::default();
        assert!(!guards_law(&a, &Params { z_ref: -1e-4, ..a }));
        assert!(guards_law(&a, &Params { tau_a: 2e-4, ..a }));
        assert!(guards_law(&a, &Params { kp: 2000.0, ..a }));
        assert!(!guards_law(
            &a,
            &Params {
                mode: Mode::Dob,
                ..a
            }
        ));
    }
}
