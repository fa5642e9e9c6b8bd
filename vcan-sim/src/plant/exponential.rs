//! The exponential integrator ([`crate::plant::integrator::Integrator::Exponential`]): one control
//! period of the plant from one derivative evaluation.
//!
//! The plant `ẋ = f(x, u, w)` (`x = [z, ż, i]`, command `u`, disturbances
//! `w = [F_d, d]`) is split, per 5 µm cell of `z`, into its linearisation at the cell's
//! equilibrium (`z_c`, at rest, holding current `i₀(z_c)`) and a remainder:
//! `ẋ = A x + B u + E w + r(t)`. Over a period `h`, with `u` held (zero-order hold, as the
//! PWM does), `w` replaced by its least-squares affine fit `w₀ + Δw τ` (τ = (t − t_k)/h:
//! [`crate::sim::disturbance::Disturbances::affine`]) and `r` extrapolated linearly from its values
//! at this period's start and the last one's (second-order exponential Adams–Bashforth,
//! Cox–Matthews ETD2), the solution is exact:
//! ```text
//! x_{k+1} = x_k + Ψ₀ f(x_k, u, w₀) + Ψ₁ (E Δw + r_k − r_{k−1})
//! Ψ₀ = ∫₀ʰ e^{A s} ds,   Ψ₁ = ∫₀ʰ e^{A (h − s)} s/h ds
//! ```
//! (`Φ x_k + Ψ₀ (B u + E w₀ + r_k)` is `x_k + Ψ₀ f(x_k)` since `Ψ₀ A = Φ − I`). `Φ`, `Ψ₀` and
//! `Ψ₁` are blocks of one 9×9 matrix exponential (nalgebra's Padé), computed the first time a
//! rotor enters a cell and kept for every run of the same plant (`shared_cells`).
//!
//! The stiff parts of the plant, the coil's `R_eff / L ≈ 5000 /s` (h·λ = 0.5) and the unstable
//! 139 Hz pole, are in `A` and integrated exactly; the remainder (the current stiffness falling
//! with |i|, `L` and `Kxz` varying inside a cell, the back-EMF's change with `Kiz`) is small
//! and smooth. The plant is linear on each side of the protective bearing's edge too: pressed
//! into it (deeper than 0.2 µm plus a period's travel at both ends, the spring and damper
//! pushing out), a period is integrated the same way on a contact slot linearised 1 µm deep,
//! the stiff contact (15,000 rad/s, h·ω = 1.5) in `A`: an unstable run that ends on the
//! bearing costs what a levitating one does. What is not smooth is not integrated here: a
//! period that starts or ends near the bearing's edge (within 5 µm plus a period's travel
//! outside it, 0.2 µm plus a period's travel inside), on another piece than it started, or
//! with the amplifier at its supply or current limit at either end, is redone by RK4 with
//! [`FALLBACK_SUBSTEPS`] (5, half the reference's) and restarts the extrapolation.
//! (Integrating the supply's
//! clamped pieces the same way was tried: the paper's impact means moved 11-14 % from the
//! reference's, beyond `tests/integrator_accuracy.rs`'s 10 %, so those periods stay RK4's.)

use std::collections::HashMap;
use std::sync::{Arc, LazyLock, Mutex, OnceLock};

use nalgebra::{Matrix3, SMatrix, Vector3};

use crate::plant::params::PlantParams;
use crate::plant::{DisturbanceValue, Plant, PlantState};
use crate::sim::disturbance::{Disturbances, PhasorCache};

/// Width of a linearisation cell, m. `Kxz` has its kink at `z = 0`, a cell boundary.
pub const CELL_M: f64 = 5e-6;
/// Distance from the protective bearing inside which a period goes to the reference, m (on
/// top of what the rotor covers in the period).
pub const CONTACT_MARGIN_M: f64 = 5e-6;
/// Depth into the protective bearing (on top of what the rotor covers in the period) beyond
/// which a period is integrated on the contact's linear piece, m.
pub const CONTACT_DEPTH_M: f64 = 0.2e-6;
/// Depth at which the contact pieces are linearised, m (a landed rotor rests about 1.2 µm in).
const CONTACT_LINEARISATION_M: f64 = 1e-6;
/// RK4 substeps of a period the exponential step does not take (h = 20 µs: the coil's
/// h·λ = 0.1, the contact's h·ω = 0.3; half the reference's 10, and the paper's figures stay
/// within `tests/integrator_accuracy.rs`'s tolerances of the reference's).
pub const FALLBACK_SUBSTEPS: u32 = 5;

/// The linearisation of one cell and its integrals over a period.
#[derive(Debug, Clone)]
struct Cell {
    /// `∂f/∂x` at the cell's equilibrium.
    a: Matrix3<f64>,
    /// `∂f/∂u`.
    b: Vector3<f64>,
    /// `∂f/∂w` (columns: rotor force, amplifier voltage).
    e: SMatrix<f64, 3, 2>,
    psi0: Matrix3<f64>,
    psi1: Matrix3<f64>,
}

/// The remainder at the start of the last exponential step, in that step's cell.
#[derive(Debug, Clone, Copy)]
struct History {
    cell: usize,
    /// The piece: a remainder carries over to another cell of the same kind only.
    piece: Piece,
    /// When the period starts: the extrapolation holds only for the very next period.
    t_next: f64,
    r: Vector3<f64>,
    /// What `r` was computed from, to recompute it in a new cell.
    x: Vector3<f64>,
    f: Vector3<f64>,
    u: f64,
    /// `∂f/∂u` at `x` (the coil row): shifts `r` to this period's command.
    gain: f64,
    w0: DisturbanceValue,
}

/// The linear piece of the plant a period is integrated on: where the rotor is with respect
/// to the protective bearing (the amplifier inside its limits on both).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Piece {
    /// Clear of it, in z-cell `k`.
    Free(usize),
    /// Pressed into it on the side of this sign (the contact spring and damper pushing back).
    Contact(bool),
}

impl Piece {
    /// Same piece up to the z-cell: the linearisation cell may change within a period, the
    /// piece may not.
    fn same_kind(self, other: Piece) -> bool {
        match (self, other) {
            (Piece::Free(_), Piece::Free(_)) => true,
            (a, b) => a == b,
        }
    }
}

/// The state of the exponential integrator of one plant.
#[derive(Debug, Clone)]
pub struct ExponentialStepper {
    h: f64,
    /// Free z-cells of the bearing's clearance.
    z_cells: usize,
    /// Per slot ([`ExponentialStepper::slot`]): the cell, once a rotor was there. Shared by
    /// every stepper of the same plant and period ([`shared_cells`]).
    cells: CellTable,
    history: Option<History>,
    phasors: PhasorCache,
    fallbacks: u64,
    steps: u64,
}

/// Outcome of [`ExponentialStepper::step`].
pub enum StepResult {
    /// The state at the end of the period.
    Done(PlantState),
    /// The period is near a kink: integrate it with the reference.
    Fallback,
}

fn vec(s: &PlantState) -> Vector3<f64> {
    Vector3::new(s.z, s.v, s.i)
}

fn state(x: &Vector3<f64>) -> PlantState {
    PlantState {
        z: x[0],
        v: x[1],
        i: x[2],
    }
}

impl ExponentialStepper {
    /// A stepper for periods of `h` seconds on the plant of `params`.
    pub fn new(h: f64, params: &PlantParams) -> Self {
        let z_cells = 2 * (params.clearance_m / CELL_M).ceil() as usize;
        Self {
            h,
            z_cells,
            // the free cells, then the two contact slots
            cells: shared_cells(h, params, z_cells + 2),
            history: None,
            phasors: PhasorCache::default(),
            fallbacks: 0,
            steps: 0,
        }
    }

    /// The period, s.
    pub fn period(&self) -> f64 {
        self.h
    }

    /// Forget the extrapolation (after the state was set from outside).
    pub fn reset(&mut self) {
        self.history = None;
    }

    /// `(periods stepped, of which handed to the reference)`.
    pub fn counts(&self) -> (u64, u64) {
        (self.steps, self.fallbacks)
    }

    fn z_cell(&self, z: f64) -> Option<usize> {
        let k = z / CELL_M + (self.z_cells / 2) as f64;
        // truncation is `floor` for k ≥ 0 (and no libm call)
        (k >= 0.0 && k < self.z_cells as f64).then_some(k as usize)
    }

    fn slot(&self, piece: Piece) -> usize {
        match piece {
            Piece::Free(k) => k,
            Piece::Contact(positive) => self.z_cells + usize::from(!positive),
        }
    }

    /// The piece `s` is on with the command `u` and the amplifier disturbance `d`; `None`
    /// within reach of a kink (the protective bearing's edge, the amplifier's supply and
    /// current limits). `free_ok`: the rotor may be taken as clear of the bearing (the contact
    /// tally agrees).
    fn piece(&self, plant: &Plant, s: &PlantState, u: f64, d: f64, free_ok: bool) -> Option<Piece> {
        let p = plant.params();
        let drive = p.k_amp * (u + d - p.k_is * s.i);
        if drive.abs() >= p.supply_v || s.i.abs() >= p.current_limit_a {
            return None;
        }
        let travel = s.v.abs() * self.h;
        let pen = s.z.abs() - p.clearance_m;
        if free_ok && pen < -(CONTACT_MARGIN_M + travel) {
            return self.z_cell(s.z).map(Piece::Free);
        }
        let positive = s.z > 0.0;
        // pressed in deeper than a period's travel, the spring and damper pushing out
        let outward = if positive { s.v } else { -s.v };
        let push = p.contact_stiffness * pen + p.contact_damping * outward;
        (pen > CONTACT_DEPTH_M + travel && push > 0.0).then_some(Piece::Contact(positive))
    }

    fn cell(&self, plant: &Plant, piece: Piece) -> &Cell {
        let slot = self.slot(piece);
        let half = (self.z_cells / 2) as f64;
        let h = self.h;
        self.cells[slot].get_or_init(|| linearise(plant, piece, half, h))
    }

    /// One period from `t0` with the command `u` held; [`StepResult::Fallback`] where the
    /// period is near a kink (the caller integrates it with the reference and the
    /// extrapolation restarts).
    pub fn step(&mut self, plant: &Plant, t0: f64, u: f64, dist: &Disturbances) -> StepResult {
        self.steps += 1;
        let s = plant.state();
        let (w0, dw) = dist.affine_cached(t0, self.h, &mut self.phasors);
        let Some(piece) = self.piece(plant, &s, u, w0.amplifier_v, !plant.in_contact()) else {
            return self.fall_back();
        };
        let slot = self.slot(piece);
        let x = vec(&s);
        let (f, gain) = plant.derivative_and_gain(&s, u, w0);
        let f = vec(&f);
        let history = self.history;
        let self_h = self.h;
        let cell = self.cell(plant, piece);
        let r = f - cell.a * x - cell.b * u - cell.e * w(&w0);
        let dr = match history {
            Some(h) if (h.t_next - t0).abs() < 1e-3 * self_h && h.piece.same_kind(piece) => {
                // the last remainder as it would have been under this period's command: the
                // derivative is affine in `u` with the slope `gain` there, the cell's with
                // `b`; without this the remainder jumps with every new command (by the
                // inductance's departure from the cell's, which the current changes), and the
                // extrapolation turns the jump into a slope: first order
                let shift = (Vector3::new(0.0, 0.0, h.gain) - cell.b) * (u - h.u);
                if h.cell == slot {
                    r - (h.r + shift)
                } else {
                    r - (h.f - cell.a * h.x - cell.b * h.u - cell.e * w(&h.w0) + shift)
                }
            }
            // no last period to extrapolate from (the start, after the reference took a
            // period, or the last was on another piece: a held command that moves the supply
            // across its clamp between periods makes the remainder jump): predict the end with the remainder held, and interpolate the remainder
            // between the start and the predicted end instead (Cox–Matthews ETD2RK, second
            // order too, one more derivative evaluation)
            _ => {
                let x_end = x + cell.psi0 * f + cell.psi1 * (cell.e * w(&dw));
                let w_end = DisturbanceValue {
                    rotor_force_n: w0.rotor_force_n + dw.rotor_force_n,
                    amplifier_v: w0.amplifier_v + dw.amplifier_v,
                };
                let f_end = vec(&plant.derivative(&state(&x_end), u, w_end));
                f_end - cell.a * x_end - cell.b * u - cell.e * w(&w_end) - r
            }
        };
        let x1 = x + cell.psi0 * f + cell.psi1 * (cell.e * w(&dw) + dr);
        let end = state(&x1);
        let free_ok = matches!(piece, Piece::Free(_));
        let end_piece = self.piece(plant, &end, u, w0.amplifier_v + dw.amplifier_v, free_ok);
        if !end_piece.is_some_and(|e| e.same_kind(piece)) {
            return self.fall_back();
        }
        self.history = Some(History {
            cell: slot,
            piece,
            t_next: t0 + self.h,
            r,
            x,
            f,
            u,
            gain,
            w0,
        });
        StepResult::Done(end)
    }

    fn fall_back(&mut self) -> StepResult {
        self.fallbacks += 1;
        self.history = None;
        StepResult::Fallback
    }
}

/// The cells of one plant, filled as rotors visit them.
type CellTable = Arc<[OnceLock<Cell>]>;

/// Plants whose cells are kept for the next stepper of the same plant; past this many, the
/// table starts again (the steppers holding a table keep it).
const SHARED_PLANTS: usize = 256;

/// The cell table of the plant of `params` at period `h`, shared by every stepper of that
/// plant: a sweep's repetitions of one pump, the paper's seeds of one case, run on any
/// thread. A cell is a pure function of the plant, the piece and `h`, so whichever stepper
/// builds it first, every run gets the same cell and the same results; a run no longer pays
/// the ~10 µs matrix exponential of each cell it visits when a run of the same pump did.
fn shared_cells(h: f64, params: &PlantParams, slots: usize) -> CellTable {
    static TABLES: LazyLock<Mutex<HashMap<String, CellTable>>> = LazyLock::new(Mutex::default);
    // Debug prints every f64 in its shortest round-trip form: equal keys, equal plants
    let key = format!("{h:?} {params:?}");
    let mut tables = TABLES
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner);
    if let Some(t) = tables.get(&key) {
        return Arc::clone(t);
    }
    if tables.len() >= SHARED_PLANTS {
        tables.clear();
    }
    let table: CellTable = (0..slots).map(|_| OnceLock::new()).collect();
    tables.insert(key, Arc::clone(&table));
    table
}

fn w(d: &DisturbanceValue) -> nalgebra::Vector2<f64> {
    nalgebra::Vector2::new(d.rotor_force_n, d.amplifier_v)
}

/// The plant linearised on `piece` by central differences of its derivative, and the period
/// integrals of that linear system. A free cell is linearised at rest at its centre with its
/// holding current, a contact slot at rest pressed 1 µm into the bearing without current.
/// `half`: the index of the free cell that starts at `z = 0`.
#[cold]
#[inline(never)]
fn linearise(plant: &Plant, piece: Piece, half: f64, h: f64) -> Cell {
    let p = plant.params();
    let (z_c, i_c) = match piece {
        Piece::Free(k) => {
            let z_c = (k as f64 - half + 0.5) * CELL_M;
            (z_c, plant.flux().equilibrium_current(z_c))
        }
        Piece::Contact(positive) => {
            let z = p.clearance_m + CONTACT_LINEARISATION_M;
            (if positive { z } else { -z }, 0.0)
        }
    };
    // the command that holds i_c: k_amp (u − k_is i) = R i
    let u_c = i_c * (p.k_is + p.resistance_ohm / p.k_amp);
    let x_c = PlantState {
        z: z_c,
        v: 0.0,
        i: i_c,
    };
    let no_w = DisturbanceValue::default();
    let f = |s: PlantState, u: f64, d: DisturbanceValue| vec(&plant.derivative(&s, u, d));
    // steps small against the cell and the current's scale, large against rounding
    let (dz, dv, di, du, dd) = (1e-9, 1e-6, 1e-6, 1e-6, 1e-6);
    let mut a = Matrix3::zeros();
    let cols = [
        PlantState {
            z: dz,
            ..PlantState::default()
        },
        PlantState {
            v: dv,
            ..PlantState::default()
        },
        PlantState {
            i: di,
            ..PlantState::default()
        },
    ];
    for (j, (dx, step)) in cols.iter().zip([dz, dv, di]).enumerate() {
        let plus = PlantState {
            z: x_c.z + dx.z,
            v: x_c.v + dx.v,
            i: x_c.i + dx.i,
        };
        let minus = PlantState {
            z: x_c.z - dx.z,
            v: x_c.v - dx.v,
            i: x_c.i - dx.i,
        };
        a.set_column(
            j,
            &((f(plus, u_c, no_w) - f(minus, u_c, no_w)) / (2.0 * step)),
        );
    }
    let b = (f(x_c, u_c + du, no_w) - f(x_c, u_c - du, no_w)) / (2.0 * du);
    let force = |n: f64| DisturbanceValue {
        rotor_force_n: n,
        amplifier_v: 0.0,
    };
    let volts = |v: f64| DisturbanceValue {
        rotor_force_n: 0.0,
        amplifier_v: v,
    };
    let mut e = SMatrix::<f64, 3, 2>::zeros();
    e.set_column(
        0,
        &((f(x_c, u_c, force(dd)) - f(x_c, u_c, force(-dd))) / (2.0 * dd)),
    );
    e.set_column(
        1,
        &((f(x_c, u_c, volts(dd)) - f(x_c, u_c, volts(-dd))) / (2.0 * dd)),
    );
    // exp of [[A h, I h, 0], [0, 0, I], [0, 0, 0]]: blocks Φ, Ψ₀, Ψ₁ in its first block row
    let mut g = SMatrix::<f64, 9, 9>::zeros();
    g.fixed_view_mut::<3, 3>(0, 0).copy_from(&(a * h));
    g.fixed_view_mut::<3, 3>(0, 3)
        .copy_from(&(Matrix3::identity() * h));
    g.fixed_view_mut::<3, 3>(3, 6)
        .copy_from(&Matrix3::identity());
    let m = g.exp();
    Cell {
        a,
        b,
        e,
        psi0: m.fixed_view::<3, 3>(0, 3).into_owned(),
        psi1: m.fixed_view::<3, 3>(0, 6).into_owned(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plant::integrator::Integrator;
    use crate::sim::disturbance::{Injection, Signal};

    const T: f64 = crate::sim::CONTROL_PERIOD_S;

    /// The smooth large-motion case of the plant's RK4 convergence test (a PD on the true
    /// state every 100 µs, a 3 N force at 300 rad/s, from 20 µm), run for `periods` of
    /// 100 µs by `plant`'s integrator stepping `per_period` times per control period.
    fn smooth_run(mut plant: Plant, per_period: u32, periods: u32) -> (PlantState, u64) {
        plant.set_state(PlantState {
            z: 20e-6,
            v: 0.0,
            i: 0.0,
        });
        let dist = Disturbances::single(
            Injection::RotorForce,
            Signal::Sine {
                amplitude: 3.0,
                freq_hz: 300.0 / (2.0 * std::f64::consts::PI),
                phase_rad: 0.0,
                t0: 0.0,
            },
        );
        let h = T / f64::from(per_period);
        for k in 0..periods {
            let s = plant.state();
            let u = -(1.2e4 * s.z + 15.0 * s.v) / 232.0 * 236.0 / 73.46;
            for j in 0..per_period {
                let t = f64::from(k) * T + f64::from(j) * h;
                match plant.integrator() {
                    Integrator::Exponential => plant.step_period(t, u, &dist),
                    Integrator::Rk4 { substeps } => {
                        plant.advance(t, h, substeps, u, &|t| dist.value(t))
                    }
                }
            }
        }
        let fallbacks = plant.exponential_counts().map_or(0, |c| c.1);
        (plant.state(), fallbacks)
    }

    /// Second order, and at the control period a ten-thousandth of the motion: the error
    /// against RK4 with 80 substeps per period falls by about 4 each time the period halves
    /// (25, 12.5, 6.25 µs), and at 100 µs it is below 1e-4 of the motion in every state
    /// (observed 1.9e-5 in z, 6.1e-5 in ż, 4.1e-5 in i).
    #[test]
    fn exponential_is_second_order_against_a_fine_reference() {
        let params = PlantParams::paper();
        let periods = 25;
        let (fine, _) = smooth_run(
            Plant::new(params.clone(), 0.0).with_integrator(Integrator::Rk4 { substeps: 80 }),
            1,
            periods,
        );
        assert!(
            fine.z.abs() > 50e-6 && fine.z.abs() < 0.2e-3,
            "a large motion clear of the bearing: {fine:?}"
        );
        let err = |n: u32| {
            let p = Plant::new(params.clone(), 0.0).with_exponential_period(T / f64::from(n));
            let (s, fallbacks) = smooth_run(p, n, periods);
            assert_eq!(fallbacks, 0, "no kink on the way");
            [
                (s.z - fine.z).abs() / fine.z.abs(),
                (s.v - fine.v).abs() / fine.v.abs(),
                (s.i - fine.i).abs() / fine.i.abs(),
            ]
        };
        let e1 = err(1);
        assert!(e1.iter().all(|&e| e < 1e-4), "at 100 µs: {e1:?}");
        // the order where it shows (the current's error at 50 µs happens to nearly cancel):
        // observed ratios 3.9-4.0 in z and ż, 3.1-3.6 in i
        let (e4, e8, e16) = (err(4), err(8), err(16));
        for k in 0..3 {
            assert!(
                e8[k] < e4[k] / 3.0 && e16[k] < e8[k] / 3.0,
                "second order: {e4:?} {e8:?} {e16:?}"
            );
        }
    }

    /// A period at the amplifier's limits is RK4's (at [`FALLBACK_SUBSTEPS`]), to the bit, also
    /// on the protective bearing: the landed rotor driven by +2 V (supply and current limit), and a rotor at
    /// the centre under ±2 V commands (the supply limit, far from the bearing).
    #[test]
    fn a_period_near_a_kink_is_the_references() {
        let params = PlantParams::paper();
        let dist = Disturbances::none();
        type Command = fn(u32) -> f64;
        let cases: [(Plant, Command); 2] = [
            (Plant::landed(params.clone(), 1.0), |_| 2.0),
            (Plant::new(params.clone(), 0.0), |k| {
                if k % 2 == 0 { 2.0 } else { -2.0 }
            }),
        ];
        for (plant, command) in cases {
            let mut fast = plant.clone().with_integrator(Integrator::Exponential);
            let mut reference = plant.with_integrator(Integrator::Rk4 {
                substeps: FALLBACK_SUBSTEPS,
            });
            for k in 0..20 {
                let t = f64::from(k) * T;
                fast.step_period(t, command(k), &dist);
                reference.step_period(t, command(k), &dist);
                assert_eq!(fast.state(), reference.state(), "period {k}");
            }
            assert_eq!(fast.exponential_counts(), Some((20, 20)));
        }
    }

    /// The contact piece: the landed rotor pressed into the protective bearing and driven
    /// inside the amplifier's limits (+0.05 V for 5 ms, pressing it in, then −0.1 V, pulling
    /// against the bearing's magnetic pull, which holds it), integrated exponentially, not by
    /// the reference, and within 9 nm, 3 % of the speed and 3 % of the current of RK4 at 160
    /// substeps (relative to the clearance and to the run's peak speed and current; the largest
    /// over the run).
    #[test]
    fn exponential_follows_the_reference_in_contact() {
        let params = PlantParams::paper();
        let dist = Disturbances::none();
        let plant = Plant::landed(params.clone(), 1.0);
        let mut fast = plant.clone().with_integrator(Integrator::Exponential);
        let mut fine = plant.with_integrator(Integrator::Rk4 { substeps: 160 });
        let (mut worst, mut peak) = ([0.0f64; 3], [0.0f64; 2]);
        for k in 0..100 {
            let t = f64::from(k) * T;
            let u = if k < 50 { 0.05 } else { -0.1 };
            fast.step_period(t, u, &dist);
            fine.step_period(t, u, &dist);
            let (a, b) = (fast.state(), fine.state());
            assert!(b.z > params.clearance_m, "pressed in throughout: {b:?}");
            peak = [peak[0].max(b.v.abs()), peak[1].max(b.i.abs())];
            worst = [
                worst[0].max((a.z - b.z).abs()),
                worst[1].max((a.v - b.v).abs()),
                worst[2].max((a.i - b.i).abs()),
            ];
        }
        let (steps, fallbacks) = fast.exponential_counts().unwrap();
        assert!(
            fallbacks * 10 < steps,
            "exponential in contact: {fallbacks} of {steps} periods by the reference"
        );
        let rel = [
            worst[0] / params.clearance_m,
            worst[1] / peak[0],
            worst[2] / peak[1],
        ];
        // observed: 5 nm, 2 % of a 2.6 mm/s peak speed (the stiff contact's 2.4 kHz
        // oscillation, 1.5 rad a period), 1.1 % of the current (the inductance there moves by
        // about 20 % per 0.1 A: the cell's, at zero current, is not the run's)
        assert!(rel[0] < 3e-5 && rel[1] < 0.03 && rel[2] < 0.03, "{rel:?}");
    }

    /// Steppers of one plant share their cells, of another plant do not, and a run on cells
    /// another run built is that run to the bit.
    #[test]
    fn steppers_of_one_plant_share_their_cells() {
        let params = PlantParams {
            mass_kg: 0.0861, // a plant no other test builds: its table starts empty
            ..PlantParams::paper()
        };
        let other = PlantParams {
            mass_kg: 0.0862,
            ..params.clone()
        };
        let a = ExponentialStepper::new(T, &params);
        assert!(a.cells.iter().all(|c| c.get().is_none()), "a fresh table");
        let b = ExponentialStepper::new(T, &params);
        let c = ExponentialStepper::new(T, &other);
        assert!(Arc::ptr_eq(&a.cells, &b.cells));
        assert!(!Arc::ptr_eq(&a.cells, &c.cells));
        let run = || {
            let plant = Plant::new(params.clone(), 0.0).with_integrator(Integrator::Exponential);
            smooth_run(plant, 1, 25).0
        };
        let cold = run();
        assert!(a.cells.iter().filter(|c| c.get().is_some()).count() > 5);
        assert_eq!(run(), cold);
    }
}
