//! The continuous plant of one operating point and its exact zero-order-hold discretisation.
//!
//! States `x = [z, z', i]`. Without back-EMF this is eq. 1-4: `m z'' = Kxz z + Kiz i`,
//! `i' = w_pz (k_wz u - i)`. With back-EMF the coil sees `Kiz z'` (the same coefficient as the
//! current stiffness, by energy conservation): `L i' = k_amp (u - k_is i) - R i - Kiz z'`.
//! Inputs: the amplifier reference `u` (V) (where the paper's lumped `d` enters) and a force on
//! the rotor (N) (where a droplet impact enters).

use crate::nominal::PhysicalParams;
use crate::tf::{Poly, Tf};

type M3 = [[f64; 3]; 3];

/// Where a disturbance enters the plant.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Injection {
    /// Added to the amplifier reference, volts (the paper's lumped `d`, eq. 7 holds).
    Amplifier,
    /// A force on the rotor, newtons (flow impacts; DOB A sees it only through back-EMF).
    RotorForce,
}

/// Which plant output.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Output {
    /// Displacement, m.
    Displacement,
    /// Coil current, A.
    Current,
}

/// A plant sampled with a zero-order hold at period `t`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DiscretePlant {
    ad: M3,
    /// Columns for the amplifier input and the rotor force.
    bd: [[f64; 3]; 2],
    /// `det(zI - Ad) = z³ + c[2] z² + c[1] z + c[0]`.
    charpoly: [f64; 3],
}

fn continuous(p: &PhysicalParams, back_emf: bool) -> (M3, [[f64; 3]; 2]) {
    let l = p.inductance;
    let emf = if back_emf { -p.kiz / l } else { 0.0 };
    let a = [
        [0.0, 1.0, 0.0],
        [p.kxz / p.mass, 0.0, p.kiz / p.mass],
        [0.0, emf, -p.w_pz()],
    ];
    let b = [[0.0, 0.0, p.k_amp / l], [0.0, 1.0 / p.mass, 0.0]];
    (a, b)
}

/// `exp(M)` of a 5×5 matrix by scaling and squaring with a Taylor series.
fn expm5(m: &[[f64; 5]; 5]) -> [[f64; 5]; 5] {
    let norm = m
        .iter()
        .map(|r| r.iter().map(|v| v.abs()).sum::<f64>())
        .fold(0.0, f64::max);
    let mut s = 0;
    while norm / f64::from(1u32 << s) > 0.25 && s < 30 {
        s += 1;
    }
    let scale = 1.0 / f64::from(1u32 << s);
    let a: [[f64; 5]; 5] = core::array::from_fn(|i| core::array::from_fn(|j| m[i][j] * scale));
    let mul = |x: &[[f64; 5]; 5], y: &[[f64; 5]; 5]| -> [[f64; 5]; 5] {
        core::array::from_fn(|i| core::array::from_fn(|j| (0..5).map(|k| x[i][k] * y[k][j]).sum()))
    };
    let mut e: [[f64; 5]; 5] =
        core::array::from_fn(|i| core::array::from_fn(|j| f64::from(u8::from(i == j))));
    let mut term = e;
    for k in 1..=14 {
        term = mul(&term, &a);
        let inv = 1.0 / f64::from(k);
        for row in term.iter_mut() {
            for v in row.iter_mut() {
                *v *= inv;
            }
        }
        for i in 0..5 {
            for j in 0..5 {
                e[i][j] += term[i][j];
            }
        }
    }
    for _ in 0..s {
        e = mul(&e, &e);
    }
    e
}

fn mat_mul(x: &M3, y: &M3) -> M3 {
    core::array::from_fn(|i| core::array::from_fn(|j| (0..3).map(|k| x[i][k] * y[k][j]).sum()))
}

impl DiscretePlant {
    /// The exact ZOH discretisation of `p` at period `t`, with or without back-EMF.
    pub fn new(p: &PhysicalParams, back_emf: bool, t: f64) -> Self {
        let (a, b) = continuous(p, back_emf);
        let mut m = [[0.0; 5]; 5];
        for i in 0..3 {
            for j in 0..3 {
                m[i][j] = a[i][j] * t;
            }
            m[i][3] = b[0][i] * t;
            m[i][4] = b[1][i] * t;
        }
        let e = expm5(&m);
        let ad: M3 = core::array::from_fn(|i| core::array::from_fn(|j| e[i][j]));
        let bd = [
            core::array::from_fn(|i| e[i][3]),
            core::array::from_fn(|i| e[i][4]),
        ];
        let tr = ad[0][0] + ad[1][1] + ad[2][2];
        let a2 = mat_mul(&ad, &ad);
        let tr2 = a2[0][0] + a2[1][1] + a2[2][2];
        let det = ad[0][0] * (ad[1][1] * ad[2][2] - ad[1][2] * ad[2][1])
            - ad[0][1] * (ad[1][0] * ad[2][2] - ad[1][2] * ad[2][0])
            + ad[0][2] * (ad[1][0] * ad[2][1] - ad[1][1] * ad[2][0]);
        let c2 = -tr;
        let c1 = 0.5 * (tr * tr - tr2);
        Self {
            ad,
            bd,
            charpoly: [-det, c1, c2],
        }
    }

    /// The sampled state matrix `Ad` (states `[z, z', i]`): for a time-domain realisation
    /// such as the firmware image's virtual rotor.
    pub fn state_matrix(&self) -> [[f64; 3]; 3] {
        self.ad
    }

    /// The sampled input column `Bd` of `input`.
    pub fn input_column(&self, input: Injection) -> [f64; 3] {
        match input {
            Injection::Amplifier => self.bd[0],
            Injection::RotorForce => self.bd[1],
        }
    }

    /// The sampled transfer function from `input` to `output`, as a ratio of polynomials in `z`
    /// (Faddeev-LeVerrier: `adj(zI - A) = z² I + z (A + c2 I) + (A² + c2 A + c1 I)`).
    pub fn tf(&self, input: Injection, output: Output) -> Tf {
        let b = match input {
            Injection::Amplifier => self.bd[0],
            Injection::RotorForce => self.bd[1],
        };
        let row = match output {
            Output::Displacement => 0,
            Output::Current => 2,
        };
        let [_, c1, c2] = self.charpoly;
        let a = &self.ad;
        let a2 = mat_mul(a, a);
        let eye = |i: usize, j: usize| f64::from(u8::from(i == j));
        let coef = |m: &dyn Fn(usize, usize) -> f64| (0..3).map(|j| m(row, j) * b[j]).sum::<f64>();
        let n2 = coef(&eye);
        let n1 = coef(&|i, j| a[i][j] + c2 * eye(i, j));
        let n0 = coef(&|i, j| a2[i][j] + c2 * a[i][j] + c1 * eye(i, j));
        Tf {
            num: Poly::new(&[n0, n1, n2]),
            den: Poly::new(&[self.charpoly[0], self.charpoly[1], self.charpoly[2], 1.0]),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::filter::SAMPLE_PERIOD as T;
    use num_complex::Complex64;

    #[test]
    fn dc_gain_and_poles_match_the_continuous_plant() {
        let p = PhysicalParams::CENTRE;
        let d = DiscretePlant::new(&p, false, T);
        let g = d.tf(Injection::Amplifier, Output::Displacement);
        let dc = g.eval(Complex64::new(1.0, 0.0)).re;
        let want = -p.kiz * p.k_wz() / p.kxz;
        assert!((dc / want - 1.0).abs() < 1e-9, "{dc} vs {want}");
        // poles e^{pT} of +-sqrt(Kxz/m) and -w_pz
        let den = g.den;
        for s in [p.unstable_pole(), -p.unstable_pole(), -p.w_pz()] {
            let z = Complex64::new(libm::exp(s * T), 0.0);
            assert!(den.eval(z).norm() < 1e-9, "{s}");
        }
        let gi = d.tf(Injection::Amplifier, Output::Current);
        assert!((gi.eval(Complex64::new(1.0, 0.0)).re / p.k_wz() - 1.0).abs() < 1e-9);
    }

    #[test]
    fn back_emf_couples_a_force_into_the_current() {
        let p = PhysicalParams::CENTRE;
        let without = DiscretePlant::new(&p, false, T).tf(Injection::RotorForce, Output::Current);
        let with = DiscretePlant::new(&p, true, T).tf(Injection::RotorForce, Output::Current);
        let z = Complex64::from_polar(1.0, 2.0 * core::f64::consts::PI * 50.0 * T);
        assert!(without.eval(z).norm() < 1e-12);
        assert!(with.eval(z).norm() > 1e-4);
    }
}
