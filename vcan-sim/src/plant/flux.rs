//! The electromagnet from one co-energy: force, back-EMF coefficient and inductance all
//! derived from one flux map `λ(z, i)`, so the bearing conserves energy.
//!
//! The co-energy of the bearing is
//! ```text
//! W'(z, i) = W₀(z) + Λ(z)·i + L(z)·Q_s(i) − A(z)·Q_g(i)
//! λ  = ∂W'/∂i = Λ(z) + L(z)·s(i) − A(z)·g(i)                     flux linkage, Wb
//! F  = ∂W'/∂z = F₀(z) + K₀(z)·i + L'(z)·Q_s(i) − a(z)·Q_g(i)       force, N
//! Kiz = ∂F/∂i = ∂λ/∂z = K₀(z) + L'(z)·s(i) − a(z)·g(i)            current stiffness, back-EMF
//! L_i = ∂λ/∂i        = L(z)·s'(i) − A(z)·g'(i)                    incremental inductance, H
//! Kxz = ∂F/∂z        = Kxz₀(z) + K₀'(z)·i + L''(z)·Q_s(i) − a'(z)·Q_g(i)
//! ```
//! with `F₀ = W₀'`, `K₀ = Λ'`, `a = A'`, `Q_s' = s`, `Q_g' = g`. `∂L_i/∂z = ∂Kiz/∂i` holds by
//! construction (both are `∂²λ/∂z∂i`), and the coil's voltage `dλ/dt = L_i di/dt + Kiz ż`
//! takes from the circuit exactly the field energy plus the mechanical work.
//!
//! The position profiles: `Kxz₀` (the displacement stiffness at zero current) is Fig. 5b's,
//! piecewise linear through its three points, extrapolated linearly, held beyond the
//! clearance; `K₀` (the current stiffness at zero current) likewise; `L` is the quadratic
//! through Fig. 8a's three inductances (its slope enters `Kiz`, so it must be smooth),
//! continued linearly beyond the clearance; the fall `a` is linear through its three points
//! within ±0.1 mm, its slope easing to zero over [`FALL_EASE_M`] beyond, then held (smooth at
//! the offsets, where the paper's operating points are; extrapolated linearly, it would take
//! `Kiz` negative at high current near the protective bearing). The current shapes, with
//! `y = i/I_g`:
//! ```text
//! g(i)  = 1 − (1 + y²)^(−3/2)        even, 1.5 y² near 0, → 1: Kiz's fall with |i|
//! s'(i) = 1 − β g(i)                 the inductance's saturation; s(0) = 0, s'(0) = 1
//! ```
//! `I_g` puts [`FALL_AT_TABLE_CURRENT`] of the fall at 0.4 A, so that at ±0.1 mm `Kiz`
//! levels off near two-thirds of its 0.4 A value at high current (positive over the whole
//! clearance and current range: a test); `β` makes the inductance at the centre fall with the
//! current as the centre's current stiffness does (59.00/73.46 at 0.4 A: where the flux paths
//! are symmetric the iron's saturation lowers both alike). One square root and a few
//! divisions: the plant evaluates this at every derivative.
//!
//! The fit ([`FluxMap::fit`], nalgebra): 12 figures of section 3.1 (`Kiz` at 0 A and at
//! ±0.4 A, `L` at 0 A, at −0.1 mm, the centre and +0.1 mm), 9 unknowns (`K₀` and `a` at the
//! three positions, `L`'s three coefficients). The small-signal figures are held exactly, the
//! 0.4 A ones fitted by least squares on their relative errors. The 0.4 A
//! figure cannot: `∂Kiz/∂i = ∂L/∂z ≈ −17 N/A²` at 0 A makes `Kiz` at +0.4 A and −0.4 A
//! differ by `2 L'(z) s(0.4 A)`, where the paper prints one value, so their mean is the
//! printed value and each is off by half the difference ([`FluxMap::fit_report`]).

use nalgebra::{Matrix3, SMatrix, SVector, Vector3};
use serde::Serialize;

use crate::plant::params::{
    KIZ_TABLE_CURRENT_A, KizModel, PlantParams, TABLE_OFFSET_M, ThreePoint,
};

/// Fraction of the current stiffness's fall (its high-current limit) reached at 0.4 A.
pub const FALL_AT_TABLE_CURRENT: f64 = 0.7;

impl ThreePoint {
    /// Slope on the side of `z` (per metre).
    #[inline]
    fn slope(&self, z: f64) -> f64 {
        if z >= 0.0 {
            (self.plus - self.centre) / TABLE_OFFSET_M
        } else {
            (self.centre - self.minus) / TABLE_OFFSET_M
        }
    }

    /// Piecewise-linear value at `z`, held beyond `limit` (m).
    pub fn at(&self, z: f64, limit: f64) -> f64 {
        let z = z.clamp(-limit, limit);
        self.centre + self.slope(z) * z
    }

    /// `d/dz` of [`ThreePoint::at`].
    pub fn derivative(&self, z: f64, limit: f64) -> f64 {
        if z.abs() < limit { self.slope(z) } else { 0.0 }
    }

    /// `∫₀ᶻ value(ζ) dζ`, consistent with [`ThreePoint::at`] (held beyond `limit`).
    pub fn integral(&self, z: f64, limit: f64) -> f64 {
        let zc = z.clamp(-limit, limit);
        let inner = self.centre * zc + 0.5 * self.slope(zc) * zc * zc;
        inner + self.at(zc, limit) * (z - zc)
    }

    /// `∫₀ᶻ integral(ζ) dζ`, the second integral (held beyond `limit`).
    fn double_integral(&self, z: f64, limit: f64) -> f64 {
        let zc = z.clamp(-limit, limit);
        let inner = self.centre * zc * zc / 2.0 + self.slope(zc) * zc * zc * zc / 6.0;
        let d = z - zc;
        inner + self.integral(zc, limit) * d + 0.5 * self.at(zc, limit) * d * d
    }
}

/// Distance beyond ±0.1 mm over which the fall's slope eases to zero, m (its value then
/// held): the profile stays smooth (C¹) through the offsets, where the paper's operating points
/// are, and bounded near the protective bearing.
pub const FALL_EASE_M: f64 = 0.02e-3;

/// The fall `a(z)`: linear through its three points within ±0.1 mm (a kink at the centre),
/// its slope easing linearly to zero over [`FALL_EASE_M`] beyond, then held.
#[derive(Debug, Clone, Copy)]
struct FallProfile {
    points: ThreePoint,
    /// The slope on the minus and the plus side, per metre, away from the centre.
    slopes: [f64; 2],
}

impl FallProfile {
    fn new(points: ThreePoint) -> Self {
        let t = TABLE_OFFSET_M;
        Self {
            points,
            slopes: [
                (points.minus - points.centre) / t,
                (points.plus - points.centre) / t,
            ],
        }
    }

    /// `(a, a', A = ∫₀ᶻ a)` at `z`.
    #[inline]
    fn eval(&self, z: f64) -> (f64, f64, f64) {
        let p = self.points;
        let (t, e) = (TABLE_OFFSET_M, FALL_EASE_M);
        let (outer, sign) = if z >= 0.0 {
            (p.plus, 1.0)
        } else {
            (p.minus, -1.0)
        };
        let u = z.abs();
        let m = self.slopes[usize::from(z >= 0.0)];
        let (a, da, big_a) = if u <= t {
            (p.centre + m * u, m, p.centre * u + 0.5 * m * u * u)
        } else {
            let at_t = p.centre * t + 0.5 * m * t * t;
            let d = u.min(t + e) - t;
            let a = outer + m * (d - d * d / (2.0 * e));
            let big_a = at_t + outer * d + m * (0.5 * d * d - d * d * d / (6.0 * e));
            let beyond = u - t - d;
            (a, m * (1.0 - d / e), big_a + a * beyond)
        };
        // a is even in its shape about the centre, A odd: mirrored on the minus side
        (a, sign * da, sign * big_a)
    }
}

/// The plant's local linearisation at `(z, i)`: what a system identification at that
/// operating point should find.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct LocalCoefficients {
    /// Displacement stiffness `∂F/∂z`, N/m (positive: the unstable bearing).
    pub kxz: f64,
    /// Current stiffness `∂F/∂i`, N/A (also the back-EMF coefficient `∂λ/∂z`, V·s/m).
    pub kiz: f64,
    /// Incremental inductance `∂λ/∂i`, H.
    pub inductance: f64,
}

/// One section-3.1 figure beside the fitted map's value there.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct FitPoint {
    /// What: `kiz` (N/A) or `inductance` (H).
    pub quantity: &'static str,
    /// Position, m.
    pub z_m: f64,
    /// Current, A.
    pub i_a: f64,
    /// The paper's value.
    pub printed: f64,
    /// The fitted map's value.
    pub fitted: f64,
}

/// The position profiles at one `z`.
#[derive(Debug, Clone, Copy)]
struct Profiles {
    /// `F₀`, N.
    f0: f64,
    /// `K₀ = Λ'`, N/A.
    k0: f64,
    /// `L`, H.
    l: f64,
    /// `L'`, H/m.
    dl: f64,
    /// `a = A'`, N/A.
    a: f64,
    /// `A = ∫₀ᶻ a`, Wb (the flux linkage of the fall per unit `g`).
    big_a: f64,
}

/// The current shapes at one `i`.
#[derive(Debug, Clone, Copy)]
struct Shapes {
    s: f64,
    ds: f64,
    qs: f64,
    g: f64,
    dg: f64,
    qg: f64,
}

/// The bearing's flux map fitted to one plant's tables: force, current stiffness (back-EMF
/// coefficient) and incremental inductance at any `(z, i)`.
#[derive(Debug, Clone)]
pub struct FluxMap {
    kxz: ThreePoint,
    k0: ThreePoint,
    fall: FallProfile,
    /// `L(z) = l[0] + l[1] z + l[2] z²` within the clearance.
    l: [f64; 3],
    /// `β`: the inductance's even part falls as `1 − β g(i)`.
    beta: f64,
    /// `1/I_g`, 1/A.
    inv_ig: f64,
    /// `g(0.4 A)`.
    g_table: f64,
    model: KizModel,
    clearance: f64,
    current_limit: f64,
    /// The slopes of `kxz` and `k0` on the minus and the plus side, per metre (what
    /// [`ThreePoint::at`] divides out at every call).
    kxz_slope: [f64; 2],
    k0_slope: [f64; 2],
}

impl FluxMap {
    /// The map fitted to `params`' tables.
    pub fn fit(params: &PlantParams) -> Self {
        let inv_ig = inverse_scale(1.0 - FALL_AT_TABLE_CURRENT);
        // the inductance falls as the centre's current stiffness does: 1 − β g(i) with
        // β g(0.4 A) = 1 − Kiz(0, 0.4 A)/Kiz(0, 0)
        let ratio = params.kiz_04a.centre / params.kiz_small.centre;
        let beta = ((1.0 - ratio) / FALL_AT_TABLE_CURRENT).clamp(0.0, 0.99);
        let mut map = Self {
            kxz: params.kxz,
            k0: params.kiz_small,
            fall: FallProfile::new(ThreePoint {
                minus: 0.0,
                centre: 0.0,
                plus: 0.0,
            }),
            l: [params.inductance.centre, 0.0, 0.0],
            beta,
            inv_ig,
            g_table: FALL_AT_TABLE_CURRENT,
            model: params.kiz_model,
            clearance: params.clearance_m,
            current_limit: params.current_limit_a,
            kxz_slope: [0.0; 2],
            k0_slope: [0.0; 2],
        };
        let x = solve(&map, params);
        map.k0 = ThreePoint {
            minus: x[0],
            centre: x[1],
            plus: x[2],
        };
        map.fall = FallProfile::new(ThreePoint {
            minus: x[3],
            centre: x[4],
            plus: x[5],
        });
        map.l = [x[6], x[7], x[8]];
        map.kxz_slope = [map.kxz.slope(-1.0), map.kxz.slope(1.0)];
        map.k0_slope = [map.k0.slope(-1.0), map.k0.slope(1.0)];
        map
    }

    /// The section-3.1 figures beside the map's values (the fit's residuals), for the
    /// current-stiffness model the tables describe ([`KizModel::Falling`]).
    pub fn fit_report(params: &PlantParams) -> Vec<FitPoint> {
        let map = Self::fit(&PlantParams {
            kiz_model: KizModel::Falling,
            ..params.clone()
        });
        let mut out = Vec::new();
        for (z, k0, k04, l) in table_rows(params) {
            for (i, printed) in [
                (0.0, k0),
                (KIZ_TABLE_CURRENT_A, k04),
                (-KIZ_TABLE_CURRENT_A, k04),
            ] {
                out.push(FitPoint {
                    quantity: "kiz",
                    z_m: z,
                    i_a: i,
                    printed,
                    fitted: map.kiz(z, i),
                });
            }
            out.push(FitPoint {
                quantity: "inductance",
                z_m: z,
                i_a: 0.0,
                printed: l,
                fitted: map.inductance(z, 0.0),
            });
        }
        out
    }

    #[inline(always)]
    fn profiles(&self, z: f64) -> Profiles {
        let c = self.clearance;
        let zc = z.clamp(-c, c);
        let [l0, l1, l2] = self.l;
        let dl = l1 + 2.0 * l2 * zc;
        let (a, _, big_a) = self.fall.eval(z);
        // ThreePoint::integral and ::at with the side's slope read, not divided out
        let side = usize::from(zc >= 0.0);
        let (sx, s0) = (self.kxz_slope[side], self.k0_slope[side]);
        let kxz_c = self.kxz.centre + sx * zc;
        Profiles {
            f0: self.kxz.centre * zc + 0.5 * sx * zc * zc + kxz_c * (z - zc),
            k0: self.k0.centre + s0 * zc,
            l: l0 + l1 * zc + l2 * zc * zc + dl * (z - zc),
            dl,
            a,
            big_a,
        }
    }

    #[inline(always)]
    fn shapes(&self, i: f64) -> Shapes {
        let y = i * self.inv_ig;
        let q2 = 1.0 + y * y;
        let q = q2.sqrt();
        let inv3 = 1.0 / (q2 * q);
        let g = 1.0 - inv3;
        let dg = 3.0 * y * self.inv_ig * inv3 / q2;
        // Q_g = ∫₀ⁱ g, and its integral ∫₀ⁱ Q_g (√(1+y²) − 1 = y²/(q + 1): no cancellation)
        let qg = i * (1.0 - 1.0 / q);
        let rg = i * i * (0.5 - 1.0 / (q + 1.0));
        let b = self.beta;
        let (s, ds, qs) = (i - b * qg, 1.0 - b * g, 0.5 * i * i - b * rg);
        match self.model {
            KizModel::Falling => Shapes {
                s,
                ds,
                qs,
                g,
                dg,
                qg,
            },
            // the 0.4 A value at every current: the fall held at its 0.4 A level
            KizModel::Fixed04 => Shapes {
                s,
                ds,
                qs,
                g: self.g_table,
                dg: 0.0,
                qg: self.g_table * i,
            },
        }
    }

    /// Displacement stiffness at zero current `Kxz₀(z)` (Fig. 5b), N/m.
    pub fn kxz0(&self, z: f64) -> f64 {
        self.kxz.at(z, self.clearance)
    }

    /// Force at zero current `F₀(z) = ∫₀ᶻ Kxz₀`, N.
    pub fn force_z(&self, z: f64) -> f64 {
        self.kxz.integral(z, self.clearance)
    }

    /// Magnetic force `∂W'/∂z`, N.
    pub fn force(&self, z: f64, i: f64) -> f64 {
        let (p, g) = (self.profiles(z), self.shapes(i));
        p.f0 + p.k0 * i + p.dl * g.qs - p.a * g.qg
    }

    /// Current stiffness `∂F/∂i = ∂λ/∂z` at `(z, i)`, N/A; also the back-EMF coefficient.
    pub fn kiz(&self, z: f64, i: f64) -> f64 {
        let (p, g) = (self.profiles(z), self.shapes(i));
        p.k0 + p.dl * g.s - p.a * g.g
    }

    /// Incremental inductance `∂λ/∂i` at `(z, i)`, H.
    pub fn inductance(&self, z: f64, i: f64) -> f64 {
        let (p, g) = (self.profiles(z), self.shapes(i));
        p.l * g.ds - p.big_a * g.dg
    }

    /// Flux linkage `∂W'/∂i`, Wb (up to a constant).
    pub fn flux(&self, z: f64, i: f64) -> f64 {
        let (p, g) = (self.profiles(z), self.shapes(i));
        self.k0.integral(z, self.clearance) + p.l * g.s - p.big_a * g.g
    }

    /// Co-energy `W'(z, i)`, J (up to a constant).
    pub fn coenergy(&self, z: f64, i: f64) -> f64 {
        let (p, g) = (self.profiles(z), self.shapes(i));
        self.kxz.double_integral(z, self.clearance)
            + self.k0.integral(z, self.clearance) * i
            + p.l * g.qs
            - p.big_a * g.qg
    }

    /// Field energy `W = i λ − W'`, J (up to a constant): what the coil has put in and not
    /// yet taken out as work.
    pub fn field_energy(&self, z: f64, i: f64) -> f64 {
        i * self.flux(z, i) - self.coenergy(z, i)
    }

    /// `(F, Kiz, L_i)` at `(z, i)` from one evaluation of the profiles and shapes: what the
    /// plant's derivative needs.
    #[inline]
    pub fn force_kiz_inductance(&self, z: f64, i: f64) -> (f64, f64, f64) {
        let (p, g) = (self.profiles(z), self.shapes(i));
        (
            p.f0 + p.k0 * i + p.dl * g.qs - p.a * g.qg,
            p.k0 + p.dl * g.s - p.a * g.g,
            p.l * g.ds - p.big_a * g.dg,
        )
    }

    /// The local linearisation at `(z, i)`: `∂F/∂z`, `∂F/∂i`, `∂λ/∂i`, analytic.
    pub fn local(&self, z: f64, i: f64) -> LocalCoefficients {
        let (p, g) = (self.profiles(z), self.shapes(i));
        let c = self.clearance;
        let d2l = if z.abs() < c { 2.0 * self.l[2] } else { 0.0 };
        LocalCoefficients {
            kxz: self.kxz.at(z, c) + self.k0.derivative(z, c) * i + d2l * g.qs
                - self.fall.eval(z).1 * g.qg,
            kiz: p.k0 + p.dl * g.s - p.a * g.g,
            inductance: p.l * g.ds - p.big_a * g.dg,
        }
    }

    /// Current that holds the rotor at rest at `z` (`F(z, i) = 0`), A, by bisection.
    pub fn equilibrium_current(&self, z: f64) -> f64 {
        let (mut lo, mut hi) = (-self.current_limit, self.current_limit);
        for _ in 0..80 {
            let mid = 0.5 * (lo + hi);
            if self.force(z, mid) > 0.0 {
                hi = mid;
            } else {
                lo = mid;
            }
        }
        0.5 * (lo + hi)
    }

    /// The operating point at `z`: the holding current and the local linearisation there.
    pub fn operating_point(&self, z: f64) -> (f64, LocalCoefficients) {
        let i0 = self.equilibrium_current(z);
        (i0, self.local(z, i0))
    }
}

/// `1/I` for a shape `(1 + (i/I)²)^(−3/2)` that is `value` at 0.4 A.
fn inverse_scale(value: f64) -> f64 {
    // (1 + y²)^(−3/2) = value at y = 0.4 A / I
    (value.powf(-2.0 / 3.0) - 1.0).sqrt() / KIZ_TABLE_CURRENT_A
}

/// `(z, Kiz at 0 A, Kiz at 0.4 A, L)` at the tables' three positions.
fn table_rows(p: &PlantParams) -> [(f64, f64, f64, f64); 3] {
    let (k0, k04, l) = (p.kiz_small, p.kiz_04a, p.inductance);
    [
        (-TABLE_OFFSET_M, k0.minus, k04.minus, l.minus),
        (0.0, k0.centre, k04.centre, l.centre),
        (TABLE_OFFSET_M, k0.plus, k04.plus, l.plus),
    ]
}

/// The fit: unknowns `[K₀(−), K₀(0), K₀(+), a(−), a(0), a(+), l₀, l₁, l₂]`. The six
/// small-signal figures (0 A) are held exactly: `K₀` at the three positions, and `L`'s
/// quadratic through its three points (a 3×3 solve, positions in units of the table's
/// offset); the six 0.4 A figures (`Kiz` at +0.4 A and −0.4 A, one printed value each) then
/// fix `a` by least squares on their relative errors (nalgebra's SVD). `map` supplies the
/// current shapes.
fn solve(map: &FluxMap, params: &PlantParams) -> SVector<f64, 9> {
    let shapes = FluxMap {
        model: KizModel::Falling,
        ..map.clone()
    };
    let rows = table_rows(params);
    let t = TABLE_OFFSET_M;
    let vandermonde = Matrix3::from_fn(|r, c| (rows[r].0 / t).powi(c as i32));
    let l_scaled = vandermonde
        .lu()
        .solve(&Vector3::new(rows[0].3, rows[1].3, rows[2].3))
        .expect("three distinct positions");
    let l = [l_scaled[0], l_scaled[1] / t, l_scaled[2] / (t * t)];
    let mut m = SMatrix::<f64, 6, 3>::zeros();
    let mut b = SVector::<f64, 6>::zeros();
    for (n, &(z, k0, k04, _)) in rows.iter().enumerate() {
        for (j, i) in [KIZ_TABLE_CURRENT_A, -KIZ_TABLE_CURRENT_A]
            .into_iter()
            .enumerate()
        {
            // Kiz = K₀ + L'(z) s(i) − a g(i), relative to the printed value
            let g = shapes.shapes(i);
            let row = 2 * n + j;
            m[(row, n)] = g.g / k04;
            b[row] = (k0 + (l[1] + 2.0 * l[2] * z) * g.s - k04) / k04;
        }
    }
    let a = m
        .svd(true, true)
        .solve(&b, 1e-12)
        .expect("the SVD was computed with U and V");
    SVector::<f64, 9>::from_column_slice(&[
        rows[0].1, rows[1].1, rows[2].1, a[0], a[1], a[2], l[0], l[1], l[2],
    ])
}

#[cfg(test)]
mod tests {
    use super::*;

    fn map() -> FluxMap {
        FluxMap::fit(&PlantParams::paper())
    }

    /// Positions and currents over the whole clearance and current range (and beyond the
    /// clearance, where the profiles are continued).
    fn grid() -> impl Iterator<Item = (f64, f64)> {
        (-32..=32).flat_map(|kz| {
            (-15..=15).map(move |ki| (f64::from(kz) * 1e-5 + 1.3e-7, f64::from(ki) * 0.1 + 3e-4))
        })
    }

    #[test]
    fn the_small_signal_figures_are_hit_and_the_04a_figures_on_average() {
        let p = PlantParams::paper();
        let report = FluxMap::fit_report(&p);
        assert_eq!(report.len(), 12);
        for pt in &report {
            if pt.i_a == 0.0 {
                let rel = (pt.fitted - pt.printed).abs() / pt.printed;
                assert!(rel < 1e-9, "{pt:?}");
            }
        }
        for w in report.chunks(4) {
            let (plus, minus) = (w[1], w[2]);
            let mean = 0.5 * (plus.fitted + minus.fitted);
            assert!((mean - plus.printed).abs() < 1e-6, "{plus:?} {minus:?}");
            // the odd part that dL/dz forces: +0.4 A below the printed value, −0.4 A above
            let half = 0.5 * (minus.fitted - plus.fitted);
            assert!(half > 4.0 && half < 8.0, "{plus:?} {minus:?}");
        }
        // the fitted map at the table points is the map the plant uses
        let m = map();
        assert!((m.kiz(0.0, 0.0) - 73.46).abs() < 1e-6);
        assert!((m.inductance(-0.1e-3, 0.0) - 49.13e-3).abs() < 1e-9);
        assert!((m.kxz0(0.1e-3) - 68.56e3).abs() < 1e-6);
    }

    /// `∂L/∂z = ∂Kiz/∂i` (magnetic reciprocity), by central differences of the map's own
    /// inductance and current stiffness, everywhere in range, for both current models.
    #[test]
    fn reciprocity_holds_everywhere() {
        for model in [KizModel::Falling, KizModel::Fixed04] {
            let m = FluxMap::fit(&PlantParams {
                kiz_model: model,
                ..PlantParams::paper()
            });
            let (hz, hi) = (1e-9, 1e-6);
            let mut worst: f64 = 0.0;
            for (z, i) in grid().filter(|(z, _)| z.abs() < 0.29e-3) {
                let dl_dz = (m.inductance(z + hz, i) - m.inductance(z - hz, i)) / (2.0 * hz);
                let dk_di = (m.kiz(z, i + hi) - m.kiz(z, i - hi)) / (2.0 * hi);
                let err = (dl_dz - dk_di).abs() / (1.0 + dk_di.abs());
                worst = worst.max(err);
            }
            assert!(worst < 1e-4, "{model:?}: worst relative mismatch {worst}");
        }
    }

    /// Force, current stiffness, inductance and flux linkage are derivatives of the one
    /// co-energy (central differences), and the local linearisation is the force's slopes.
    #[test]
    fn everything_derives_from_the_coenergy() {
        let m = map();
        let (hz, hi) = (1e-8, 1e-5);
        for (z, i) in grid().step_by(7) {
            let f = (m.coenergy(z + hz, i) - m.coenergy(z - hz, i)) / (2.0 * hz);
            assert!(
                (f - m.force(z, i)).abs() < 1e-5 * (1.0 + f.abs()),
                "F at {z} {i}"
            );
            let lam = (m.coenergy(z, i + hi) - m.coenergy(z, i - hi)) / (2.0 * hi);
            assert!((lam - m.flux(z, i)).abs() < 1e-8, "λ at {z} {i}");
            let local = m.local(z, i);
            let kiz = (m.force(z, i + hi) - m.force(z, i - hi)) / (2.0 * hi);
            assert!((kiz - local.kiz).abs() < 1e-5 * kiz.abs(), "Kiz at {z} {i}");
            let l = (m.flux(z, i + hi) - m.flux(z, i - hi)) / (2.0 * hi);
            assert!((l - local.inductance).abs() < 1e-8, "L at {z} {i}");
            if ((z.abs() - 0.1e-3).abs() > 2e-8) && z.abs() > 2e-8 {
                let kxz = (m.force(z + hz, i) - m.force(z - hz, i)) / (2.0 * hz);
                assert!(
                    (kxz - local.kxz).abs() < 1e-4 * kxz.abs(),
                    "Kxz at {z} {i}: {kxz} vs {}",
                    local.kxz
                );
            }
        }
    }

    /// A closed cycle in `(z, i)` returns the energy put in: `∮ (i dλ − F dz) = 0`.
    #[test]
    fn a_closed_cycle_conserves_energy() {
        let m = map();
        let n = 20_000;
        let path = |t: f64| {
            let a = 2.0 * std::f64::consts::PI * t;
            (
                0.12e-3 * a.cos() - 0.02e-3,
                0.6 * a.sin() + 0.1 * (2.0 * a).cos(),
            )
        };
        let (mut net, mut gross) = (0.0, 0.0);
        for k in 0..n {
            let (t0, t1) = (f64::from(k) / f64::from(n), f64::from(k + 1) / f64::from(n));
            let (z0, i0) = path(t0);
            let (z1, i1) = path(t1);
            let (zm, im) = path(0.5 * (t0 + t1));
            let electrical = im * (m.flux(z1, i1) - m.flux(z0, i0));
            let mechanical = m.force(zm, im) * (z1 - z0);
            net += electrical - mechanical;
            gross += electrical.abs();
        }
        assert!(gross > 1e-3, "the cycle moves energy: {gross} J");
        assert!(net.abs() < 1e-7 * gross, "{net} J of {gross} J");
    }

    /// The map stays physical over the whole range: positive current stiffness (the force
    /// grows with the current) and inductance.
    #[test]
    fn current_stiffness_and_inductance_stay_positive() {
        for model in [KizModel::Falling, KizModel::Fixed04] {
            let m = FluxMap::fit(&PlantParams {
                kiz_model: model,
                ..PlantParams::paper()
            });
            for (z, i) in grid() {
                assert!(
                    m.kiz(z, i) > 2.0,
                    "{model:?} Kiz({z}, {i}) = {}",
                    m.kiz(z, i)
                );
                let l = m.inductance(z, i);
                assert!(l > 5e-3 && l < 0.1, "{model:?} L({z}, {i}) = {l}");
            }
        }
    }

    #[test]
    fn equilibrium_current_balances_the_offset() {
        let m = map();
        assert!(m.equilibrium_current(0.0).abs() < 1e-12);
        let (i, local) = m.operating_point(0.1e-3);
        assert!(i < -0.08 && i > -0.1, "{i}");
        assert!(m.force(0.1e-3, i).abs() < 1e-9);
        assert!(local.kxz > 60e3 && local.kiz > 60.0, "{local:?}");
    }
}
