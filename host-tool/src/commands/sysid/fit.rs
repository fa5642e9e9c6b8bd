//! The model fitted to the measured `i/u` and `z/u` (least squares, `nalgebra`).
//!
//! The model is eq. 1-4 with the coil's motion-induced voltage, which eq. 1-4 leave out but
//! which a real coil (and the simulator's) has: with the rotor moving, `i/u` is not the
//! clamped-rotor amplifier `G_w` (at 100-200 Hz it differs by ~15 %), so a fit of `G_w` alone
//! to `i/u` would bias `ω_pz`. States `[z, ż, i]`:
//!
//! ```text
//! m z̈ = Kxz z + Kiz i
//! di/dt = ω_pz (k_wz u − i) − β ż        (β = k_e / L, the back-EMF per inductance)
//! ```
//!
//! `G_w = k_wz ω_pz / (s + ω_pz)` is the amplifier with the rotor held, `G_d = Kiz / (m s² −
//! Kxz)`; the mass is given (weighed; only `Kxz/m` and `Kiz/m` are identifiable). The loop
//! samples at 10 kHz and the plant applies the command of step `k` over step `k+1`: the model
//! is discretised exactly (zero-order hold, matrix exponential) with that one-step delay, so
//! nothing of the sampling is left to bias the fit up to 0.45 fs.
//!
//! Levenberg-Marquardt on the five parameters (`k_wz, ω_pz, Kxz, Kiz, β`, each scaled by its
//! start), each point's residual divided by its expected error ([`RELATIVE_FLOOR`] of the
//! measured magnitude, or the sensor chain's noise where that is larger: [`noise`]), started
//! from two linear least-squares fits: `G_w` to `i/u` and `G_d` to `(z/u)/(i/u)`.

use nalgebra::{DMatrix, DVector, Matrix3, Matrix4, Vector3};
use serde::Serialize;

/// A complex number (nalgebra's num-complex).
pub type Complex64 = nalgebra::Complex<f64>;

/// Sampling period of the loop, s.
pub const SAMPLE_PERIOD_S: f64 = 1e-4;

/// The start's fit of `G_d` uses the frequencies up to this, Hz.
const START_MAX_HZ: f64 = 500.0;

/// One measured frequency: the plant's responses there.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Response {
    /// Frequency, Hz.
    pub freq_hz: f64,
    /// `i/u`, A/V.
    pub i_u: Complex64,
    /// `z/u`, m/V.
    pub z_u: Complex64,
    /// Expected noise of `i/u` from the sensor chain, A/V (see [`noise`]).
    pub sigma_i_u: f64,
    /// Expected noise of `z/u` from the sensor chain, m/V.
    pub sigma_z_u: f64,
}

/// The fit's floor on every point's error: 1 % of the measured magnitude (what the model
/// cannot be expected to match better: the current stiffness's dependence on the current,
/// the plant's nonlinearity at the excitation's amplitude).
pub const RELATIVE_FLOOR: f64 = 0.01;

/// Expected noise of a ratio `x/u` whose phasor `X` was correlated over `steps` steps, for a
/// sensor whose noise is about one ADC code (`lsb`, rms): `lsb · sqrt(2/N) / |U|`.
pub fn noise(lsb: f64, steps: u32, u_amp: f64) -> f64 {
    lsb * (2.0 / f64::from(steps.max(1))).sqrt() / u_amp.max(f64::MIN_POSITIVE)
}

/// The fitted model.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Model {
    /// Rotor mass, kg (given, not fitted).
    pub mass: f64,
    /// Displacement stiffness, N/m (positive: the unstable bearing).
    pub kxz: f64,
    /// Current stiffness, N/A.
    pub kiz: f64,
    /// Amplifier DC gain, A/V.
    pub k_wz: f64,
    /// Amplifier bandwidth, rad/s.
    pub w_pz: f64,
    /// Back-EMF per inductance `β`, A/m.
    pub back_emf: f64,
}

impl Model {
    fn from_params(mass: f64, p: &[f64; 5]) -> Self {
        Self {
            mass,
            k_wz: p[0],
            w_pz: p[1],
            kxz: p[2],
            kiz: p[3],
            back_emf: p[4],
        }
    }

    fn params(&self) -> [f64; 5] {
        [self.k_wz, self.w_pz, self.kxz, self.kiz, self.back_emf]
    }

    /// The discrete responses `(i/u, z/u)` of the sampled loop at `freq_hz`.
    pub fn response(&self, freq_hz: f64) -> (Complex64, Complex64) {
        self.discrete().at(freq_hz)
    }

    fn discrete(&self) -> Discrete {
        let (m, w, k) = (self.mass, self.w_pz, self.k_wz);
        // augmented [[A, B], [0, 0]] T: its exponential holds Φ and Γ (zero-order hold)
        let t = SAMPLE_PERIOD_S;
        #[rustfmt::skip]
        let aug = Matrix4::new(
            0.0, 1.0, 0.0, 0.0,
            self.kxz / m, 0.0, self.kiz / m, 0.0,
            0.0, -self.back_emf, -w, w * k,
            0.0, 0.0, 0.0, 0.0,
        ) * t;
        let e = aug.exp();
        Discrete {
            phi: e.fixed_view::<3, 3>(0, 0).into_owned(),
            gamma: e.fixed_view::<3, 1>(0, 3).into_owned(),
        }
    }
}

struct Discrete {
    phi: Matrix3<f64>,
    gamma: Vector3<f64>,
}

impl Discrete {
    /// `C (zI − Φ)⁻¹ Γ z⁻¹` for the outputs `i` and `z`, `z = e^{jωT}`.
    fn at(&self, freq_hz: f64) -> (Complex64, Complex64) {
        let zc = Complex64::from_polar(1.0, 2.0 * std::f64::consts::PI * freq_hz * SAMPLE_PERIOD_S);
        let a = Matrix3::<Complex64>::from_fn(|r, c| {
            let d = if r == c { zc } else { Complex64::new(0.0, 0.0) };
            d - Complex64::new(self.phi[(r, c)], 0.0)
        });
        let b = self.gamma.map(|g| Complex64::new(g, 0.0));
        let x = a.lu().solve(&b).unwrap_or_else(Vector3::zeros);
        let delay = zc.inv();
        (x[2] * delay, x[0] * delay)
    }
}

/// How well the model fits.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct FitQuality {
    /// RMS of the residuals of `i/u`, each relative to its expected error's scale (the
    /// measured magnitude, or the noise over [`RELATIVE_FLOOR`] where larger).
    pub rms_i_u: f64,
    /// The same for `z/u`.
    pub rms_z_u: f64,
    /// Levenberg-Marquardt iterations.
    pub iterations: u32,
}

/// Why the fit failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FitError {
    /// Fewer points than parameters.
    #[error("{0} frequencies measured: the fit needs at least 5 (use more --points)")]
    TooFewPoints(usize),
    /// The linear start gave no physical model.
    #[error(
        "the responses give no physical start ({0}): is the rotor levitating, the amplitude large enough?"
    )]
    NoStart(String),
}

/// The start: `G_w` fitted to `i/u`, `G_d` to `(z/u)/(i/u)`, linear least squares, delay
/// and back-EMF ignored.
fn start(points: &[Response], mass: f64) -> Result<Model, FitError> {
    // i/u ≈ k w / (jω + w):  H jω = (k w) − w H
    let n = points.len();
    let mut a = DMatrix::<f64>::zeros(2 * n, 2);
    let mut y = DVector::<f64>::zeros(2 * n);
    for (r, p) in points.iter().enumerate() {
        let w = 2.0 * std::f64::consts::PI * p.freq_hz;
        // the loop's delay (one step and the hold's half) taken out, roughly
        let i_u = p.i_u * Complex64::from_polar(1.0, 1.5 * w * SAMPLE_PERIOD_S);
        let h = i_u * (1.0 / i_u.norm());
        let lhs = i_u * Complex64::new(0.0, w) * (1.0 / i_u.norm());
        a[(2 * r, 0)] = 1.0 / i_u.norm();
        a[(2 * r, 1)] = -h.re;
        a[(2 * r + 1, 1)] = -h.im;
        y[2 * r] = lhs.re;
        y[2 * r + 1] = lhs.im;
    }
    let kw = lstsq(a, y)?;
    let w_pz = kw[1];
    let k_wz = kw[0] / w_pz;
    // z/i ≈ Kiz / (m (jω)² − Kxz):  Kiz Re(i/z) + Kxz = −m ω², rows scaled by |z/i|, from
    // the points below START_MAX_HZ (above, the samples' aliases of the coil current's
    // sample-and-hold images move z/i by a few degrees; the exact fit that follows has them)
    let low: Vec<&Response> = points
        .iter()
        .filter(|p| p.freq_hz <= START_MAX_HZ)
        .collect();
    if low.len() < 2 {
        return Err(FitError::NoStart(format!(
            "fewer than 2 frequencies below {START_MAX_HZ} Hz"
        )));
    }
    let mut a = DMatrix::<f64>::zeros(low.len(), 2);
    let mut y = DVector::<f64>::zeros(low.len());
    for (r, p) in low.iter().enumerate() {
        let w = 2.0 * std::f64::consts::PI * p.freq_hz;
        let h = p.z_u / p.i_u;
        let s = h.norm();
        a[(r, 0)] = s;
        a[(r, 1)] = h.inv().re * s;
        y[r] = -mass * w * w * s;
    }
    let g = lstsq(a, y)?;
    let m = Model {
        mass,
        kxz: g[0],
        kiz: g[1],
        k_wz,
        w_pz,
        back_emf: 0.0,
    };
    if [m.kxz, m.kiz, m.k_wz, m.w_pz]
        .iter()
        .all(|v| v.is_finite() && *v > 0.0)
    {
        Ok(m)
    } else {
        Err(FitError::NoStart(format!("{m:?}")))
    }
}

fn lstsq(a: DMatrix<f64>, y: DVector<f64>) -> Result<DVector<f64>, FitError> {
    a.svd(true, true)
        .solve(&y, 1e-12)
        .map_err(|e| FitError::NoStart(e.to_string()))
}

/// The residuals of `model`: relative to the measured magnitudes, `[re, im]` of `i/u` then of
/// `z/u`, per point.
fn residuals(model: &Model, points: &[Response]) -> DVector<f64> {
    let d = model.discrete();
    let mut r = DVector::zeros(4 * points.len());
    for (k, p) in points.iter().enumerate() {
        let (hi, hz) = d.at(p.freq_hz);
        // each point weighted by its expected error: the relative floor, or the sensor
        // chain's noise where the response is small (z/u above 1 kHz is a fraction of a code)
        let ei = (hi - p.i_u) / p.i_u.norm().hypot(p.sigma_i_u / RELATIVE_FLOOR);
        let ez = (hz - p.z_u) / p.z_u.norm().hypot(p.sigma_z_u / RELATIVE_FLOOR);
        r[4 * k] = ei.re;
        r[4 * k + 1] = ei.im;
        r[4 * k + 2] = ez.re;
        r[4 * k + 3] = ez.im;
    }
    r
}

/// Fits the model to `points` with the rotor mass `mass` given.
pub fn fit(points: &[Response], mass: f64) -> Result<(Model, FitQuality), FitError> {
    if points.len() < 5 {
        return Err(FitError::TooFewPoints(points.len()));
    }
    let m0 = start(points, mass)?;
    // scale of each parameter: its start (β: what a coil of this amplifier would have)
    let mut scale = m0.params();
    scale[4] = m0.kiz * m0.w_pz * m0.k_wz / controller::nominal::K_AMP;
    let to_model = |q: &DVector<f64>| {
        let mut p = [0.0; 5];
        for j in 0..5 {
            p[j] = q[j] * scale[j];
        }
        Model::from_params(mass, &p)
    };
    let mut q = DVector::from_fn(5, |j, _| m0.params()[j] / scale[j]);
    let mut r = residuals(&to_model(&q), points);
    let mut cost = r.norm_squared();
    let mut lambda: f64 = 1e-3;
    let mut iterations = 0;
    for _ in 0..200 {
        iterations += 1;
        let mut jac = DMatrix::<f64>::zeros(r.len(), 5);
        for j in 0..5 {
            let h = 1e-6 * q[j].abs().max(1e-3);
            let mut qh = q.clone();
            qh[j] += h;
            let rh = residuals(&to_model(&qh), points);
            jac.set_column(j, &((rh - &r) / h));
        }
        let jtj = jac.transpose() * &jac;
        let jtr = jac.transpose() * &r;
        let mut improved = false;
        for _ in 0..20 {
            let mut a = jtj.clone();
            for j in 0..5 {
                a[(j, j)] += lambda * jtj[(j, j)].max(1e-12);
            }
            let Some(step) = a.lu().solve(&(-&jtr)) else {
                lambda *= 10.0;
                continue;
            };
            let qn = &q + &step;
            let rn = residuals(&to_model(&qn), points);
            let cn = rn.norm_squared();
            if cn.is_finite() && cn < cost {
                let small = step.norm() < 1e-10 * (1.0 + q.norm());
                q = qn;
                r = rn;
                let gain = cost - cn;
                cost = cn;
                lambda = (lambda / 3.0).max(1e-12);
                improved = !small && gain > 1e-14 * cost.max(1e-300);
                break;
            }
            lambda *= 4.0;
        }
        if !improved {
            break;
        }
    }
    let model = to_model(&q);
    let n = points.len() as f64;
    let rms = |off: usize| {
        let s: f64 = (0..points.len())
            .map(|k| r[4 * k + off].powi(2) + r[4 * k + off + 1].powi(2))
            .sum();
        (s / n).sqrt()
    };
    Ok((
        model,
        FitQuality {
            rms_i_u: rms(0),
            rms_z_u: rms(2),
            iterations,
        },
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn truth() -> Model {
        let p = controller::nominal::PhysicalParams::MINUS_100UM;
        Model {
            mass: p.mass,
            kxz: p.kxz,
            kiz: p.kiz,
            k_wz: p.k_wz(),
            w_pz: p.w_pz(),
            back_emf: p.kiz / p.inductance,
        }
    }

    /// Responses computed from a known model, with 1 % of multiplicative noise, are fitted
    /// back to it; the start alone (no back-EMF, the delay approximated) is off by more.
    #[test]
    fn the_fit_recovers_a_known_model() {
        let t = truth();
        let points: Vec<Response> = (0..30)
            .map(|k| {
                let f = 10.0 * 200f64.powf(f64::from(k) / 29.0);
                let (i_u, z_u) = t.response(f);
                let wobble = Complex64::new(1.0 + 0.01 * (f64::from(k) * 1.7).sin(), 0.0);
                Response {
                    freq_hz: f,
                    i_u: i_u * wobble,
                    z_u: z_u * wobble.conj(),
                    sigma_i_u: 0.0,
                    sigma_z_u: 0.0,
                }
            })
            .collect();
        let (m, q) = fit(&points, t.mass).unwrap();
        let rel = |a: f64, b: f64| (a - b).abs() / b.abs();
        assert!(rel(m.w_pz, t.w_pz) < 0.01, "{m:?} {q:?}");
        assert!(rel(m.kiz, t.kiz) < 0.01, "{m:?}");
        assert!(rel(m.kxz, t.kxz) < 0.01, "{m:?}");
        assert!(rel(m.k_wz, t.k_wz) < 0.01, "{m:?}");
        assert!(rel(m.back_emf, t.back_emf) < 0.05, "{m:?}");
        let s = start(&points, t.mass).unwrap();
        assert!(
            rel(s.w_pz, t.w_pz) > 0.02,
            "the start is off by more: {s:?}"
        );
    }

    #[test]
    fn too_few_points_are_refused() {
        let t = truth();
        let (i_u, z_u) = t.response(100.0);
        let p = Response {
            freq_hz: 100.0,
            i_u,
            z_u,
            sigma_i_u: 0.0,
            sigma_z_u: 0.0,
        };
        assert_eq!(fit(&[p; 4], t.mass), Err(FitError::TooFewPoints(4)));
    }
}
