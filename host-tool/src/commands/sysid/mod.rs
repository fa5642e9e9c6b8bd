//! `host-tool sysid`: the plant's frequency response measured through the node in closed loop
//! (paper, section 3.2), and the nominal model fitted to it (docs/sysid.md).
//!
//! For each of `--points` log-spaced frequencies the node adds a sine of `--amplitude` volts
//! to the amplifier input, waits `sysid_settle_ms` and correlates the coil current `i`, the
//! displacement `z` and the total amplifier input `u` with it over whole periods
//! (`Op::SysidStart`, `Op::SysidStatus`). `i/u` and `z/u` are ratios of those phasors: the
//! plant's own responses, whatever the feedback adds to `u`. [`fit`] fits the model to them;
//! the outputs are `sysid.json` (points, fit, residuals), `model.json` (for `set-model`) and
//! Bode plots measured beside fitted (`bode_i_u.svg`, `bode_z_u.svg`).
//!
//! The identification holds a host session: if host-tool dies, the node's comm timeout stops
//! the excitation. Ctrl-C or an error stops it at once (`Op::SysidStop`).

pub mod fit;
mod plot;

use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::time::Duration;

use indicatif::{ProgressBar, ProgressStyle};
use proto::U32Le;
use proto::messages::Op;
use proto::sysid::{self, SysidPhase, SysidStatus};
use serde::Serialize;

use crate::client::{Answer, Client};
use crate::error::{Error, Result};
use crate::output::Report;
use crate::session::HostSession;
use crate::transport::Bus;
use fit::{Complex64, FitQuality, Model, Response};

/// How often host-tool asks for the status while a frequency runs.
pub const STATUS_PERIOD: Duration = Duration::from_millis(20);

/// What to measure.
#[derive(Debug, Clone)]
pub struct SysidOptions {
    /// Lowest frequency, Hz.
    pub from_hz: f64,
    /// Highest frequency, Hz.
    pub to_hz: f64,
    /// Frequencies, log-spaced.
    pub points: u32,
    /// Excitation amplitude, V.
    pub amplitude_v: f64,
    /// Fewest whole periods per frequency.
    pub periods: u8,
    /// Shortest correlation per frequency, s (more periods where the frequency allows).
    pub min_time_s: f64,
    /// Rotor mass, kg (given, not fitted).
    pub mass_kg: f64,
    /// Output folder.
    pub output: PathBuf,
    /// Pause between status requests (0 in a simulation).
    pub status_period: Duration,
    /// Show the progress bar (when stderr is a terminal).
    pub progress: bool,
}

impl SysidOptions {
    /// Checks the flags before anything is sent: what is wrong and what would do.
    pub fn check(&self) -> Result<()> {
        let bad = |name: &str, value: String, expected: String| {
            Err(Error::BadValue {
                name: name.to_owned(),
                value,
                expected,
            })
        };
        let max = f64::from(sysid::MAX_FREQ_HZ);
        let min = f64::from(sysid::MIN_FREQ_HZ);
        for (name, f) in [("--from", self.from_hz), ("--to", self.to_hz)] {
            if !(min..=max).contains(&f) {
                return bad(
                    name,
                    f.to_string(),
                    format!(
                        "a frequency in Hz, {min} ..= {max} (0.45 of the 10 kHz sampling rate)"
                    ),
                );
            }
        }
        if self.to_hz < self.from_hz {
            return bad(
                "--to",
                self.to_hz.to_string(),
                format!("at least --from ({} Hz)", self.from_hz),
            );
        }
        if !(5..=200).contains(&self.points) {
            return bad(
                "--points",
                self.points.to_string(),
                "5 ..= 200 frequencies (the fit has 5 parameters)".into(),
            );
        }
        if !(self.amplitude_v > 0.0 && self.amplitude_v <= 0.5) {
            return bad(
                "--amplitude",
                self.amplitude_v.to_string(),
                "volts at the amplifier input, above 0 and at most 0.5 (the node bounds it further by sysid_max_amplitude)".into(),
            );
        }
        if self.periods == 0 {
            return bad("--periods", "0".into(), "1 ..= 255 whole periods".into());
        }
        if !(self.min_time_s >= 0.0 && self.min_time_s <= 10.0) {
            return bad(
                "--min-time",
                self.min_time_s.to_string(),
                "seconds, 0 ..= 10".into(),
            );
        }
        if !(self.mass_kg > 0.0 && self.mass_kg.is_finite()) {
            return bad(
                "--mass",
                self.mass_kg.to_string(),
                "the rotor's mass in kg, above 0".into(),
            );
        }
        Ok(())
    }

    /// The frequencies, log-spaced from `from_hz` to `to_hz`.
    pub fn frequencies(&self) -> Vec<f64> {
        let n = self.points.max(2);
        let ratio = self.to_hz / self.from_hz;
        (0..n)
            .map(|k| self.from_hz * ratio.powf(f64::from(k) / f64::from(n - 1)))
            .collect()
    }

    /// Whole periods at `freq_hz`: at least `periods`, more to last `min_time_s`, at most 255.
    pub fn periods_at(&self, freq_hz: f64) -> u8 {
        let want = (freq_hz * self.min_time_s).ceil().min(255.0) as u8;
        want.max(self.periods)
    }
}

/// One measured frequency.
#[derive(Debug, Clone, Serialize)]
pub struct Point {
    /// The frequency the node excited, Hz.
    pub freq_hz: f64,
    /// Whole periods correlated.
    pub periods: u8,
    /// Phasor amplitudes of `i` (A), `z` (m), `u` (V).
    pub i_amp: f64,
    /// Displacement amplitude, m.
    pub z_amp: f64,
    /// Amplifier input amplitude, V.
    pub u_amp: f64,
    /// Measured `i/u`: magnitude, A/V.
    pub i_u_mag: f64,
    /// Measured `i/u`: phase, degrees.
    pub i_u_deg: f64,
    /// Measured `z/u`: magnitude, m/V.
    pub z_u_mag: f64,
    /// Measured `z/u`: phase, degrees.
    pub z_u_deg: f64,
    /// Fitted `i/u` magnitude, A/V.
    pub fit_i_u_mag: f64,
    /// Fitted `i/u` phase, degrees.
    pub fit_i_u_deg: f64,
    /// Fitted `z/u` magnitude, m/V.
    pub fit_z_u_mag: f64,
    /// Fitted `z/u` phase, degrees.
    pub fit_z_u_deg: f64,
    /// `|fit − measured| / |measured|` of `i/u`.
    pub residual_i_u: f64,
    /// `|fit − measured| / |measured|` of `z/u`.
    pub residual_z_u: f64,
    #[serde(skip)]
    response: Response,
}

/// The result: every point, the fitted model and how well it fits.
#[derive(Debug, Clone, Serialize)]
pub struct SysidReport {
    /// Node id.
    pub node: u8,
    /// Excitation amplitude, V.
    pub amplitude_v: f64,
    /// The fitted model.
    pub model: Model,
    /// Residuals.
    pub quality: FitQuality,
    /// The points.
    pub points: Vec<Point>,
    /// Files written.
    pub files: Vec<String>,
}

impl Report for SysidReport {
    fn human(&self) -> String {
        let m = &self.model;
        let q = &self.quality;
        format!(
            "node {}: {} frequencies {:.1} ..= {:.1} Hz at {} V\n\
             fitted (mass {:.4} kg given): k_wz {:.4} A/V, w_pz {:.1} rad/s ({:.1} Hz), \
             Kxz {:.1} N/mm, Kiz {:.2} N/A, back-EMF/L {:.0} A/m\n\
             residuals rms: i/u {:.2} %, z/u {:.2} % ({} iterations)\nwritten: {}",
            self.node,
            self.points.len(),
            self.points.first().map_or(0.0, |p| p.freq_hz),
            self.points.last().map_or(0.0, |p| p.freq_hz),
            self.amplitude_v,
            m.mass,
            m.k_wz,
            m.w_pz,
            m.w_pz / (2.0 * std::f64::consts::PI),
            m.kxz / 1e3,
            m.kiz,
            m.back_emf,
            100.0 * q.rms_i_u,
            100.0 * q.rms_z_u,
            q.iterations,
            self.files.join(", ")
        )
    }
}

/// Measures every frequency, fits, writes the outputs into `opts.output`.
pub fn sysid<B: Bus>(client: &mut Client<B>, opts: &SysidOptions) -> Result<SysidReport> {
    opts.check()?;
    std::fs::create_dir_all(&opts.output).map_err(|source| Error::File {
        path: opts.output.clone(),
        source,
    })?;
    let freqs = opts.frequencies();
    let bar = if opts.progress && std::io::stderr().is_terminal() {
        let bar = ProgressBar::new(freqs.len() as u64);
        bar.set_style(
            ProgressStyle::with_template(
                "sysid {bar:40} {pos}/{len} frequencies {msg} ({eta} left)",
            )
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
        );
        bar
    } else {
        ProgressBar::hidden()
    };
    let session = HostSession::open(client, None)?;
    let measured = measure_all(client, &session, opts, &freqs, &bar);
    // stop whatever runs (an error, Ctrl-C's unwinding) before the session ends
    let stopped = client.request(Op::SysidStop, "sysid stop").map(|_| ());
    let closed = session.close(client);
    bar.finish_and_clear();
    let mut points = measured?;
    stopped?;
    closed?;
    let responses: Vec<Response> = points.iter().map(|p| p.response).collect();
    let (model, quality) =
        fit::fit(&responses, opts.mass_kg).map_err(|e| Error::Sysid(e.to_string()))?;
    for p in &mut points {
        let (hi, hz) = model.response(p.freq_hz);
        p.fit_i_u_mag = hi.norm();
        p.fit_i_u_deg = hi.arg().to_degrees();
        p.fit_z_u_mag = hz.norm();
        p.fit_z_u_deg = hz.arg().to_degrees();
        p.residual_i_u = (hi - p.response.i_u).norm() / p.response.i_u.norm();
        p.residual_z_u = (hz - p.response.z_u).norm() / p.response.z_u.norm();
    }
    let mut report = SysidReport {
        node: client.node().get(),
        amplitude_v: opts.amplitude_v,
        model,
        quality,
        points,
        files: Vec::new(),
    };
    report.files = write_outputs(&report, &opts.output)?;
    Ok(report)
}

fn measure_all<B: Bus>(
    client: &mut Client<B>,
    session: &HostSession,
    opts: &SysidOptions,
    freqs: &[f64],
    bar: &ProgressBar,
) -> Result<Vec<Point>> {
    let mut points = Vec::with_capacity(freqs.len());
    for &f in freqs {
        bar.set_message(format!("{f:.1} Hz"));
        points.push(measure_one(client, session, opts, f)?);
        bar.inc(1);
    }
    Ok(points)
}

fn measure_one<B: Bus>(
    client: &mut Client<B>,
    session: &HostSession,
    opts: &SysidOptions,
    freq_hz: f64,
) -> Result<Point> {
    let periods = opts.periods_at(freq_hz);
    let (Some(freq), Some(amplitude)) = (
        sysid::freq_code(freq_hz),
        sysid::amplitude_code(opts.amplitude_v),
    ) else {
        return Err(Error::Sysid(format!("{freq_hz} Hz does not encode")));
    };
    let start = Op::SysidStart {
        freq,
        amplitude,
        periods,
    };
    let answer = client.request(start, "sysid start")?;
    let mut status = expect_status(client, answer)?;
    loop {
        match status.phase {
            SysidPhase::Done => break,
            SysidPhase::Aborted => {
                return Err(Error::Sysid(format!(
                    "the node stopped the excitation at {freq_hz:.1} Hz: {:?}",
                    status.abort
                )));
            }
            SysidPhase::Idle => {
                return Err(Error::Sysid(format!(
                    "the node forgot the identification at {freq_hz:.1} Hz (did it restart?)"
                )));
            }
            _ => {}
        }
        // the session stays alive while the node measures
        client.request(
            Op::KeepAlive {
                token: U32Le(session.token()),
            },
            "keep-alive",
        )?;
        if !opts.status_period.is_zero() {
            std::thread::sleep(opts.status_period);
        }
        let answer = client.request(Op::SysidStatus, "sysid status")?;
        status = expect_status(client, answer)?;
    }
    Ok(point(&status))
}

fn expect_status<B: Bus>(client: &Client<B>, answer: Answer) -> Result<SysidStatus> {
    match answer {
        Answer::Sysid(s) => Ok(s),
        other => Err(Error::BadAnswer {
            node: client.node().get(),
            what: "sysid".into(),
            detail: format!("expected the identification's status, got {other:?}"),
        }),
    }
}

fn point(s: &SysidStatus) -> Point {
    let [i, z, u] = s
        .phasors()
        .map(|(re, im)| Complex64::new(re.into(), im.into()));
    let steps = s.steps.0;
    let response = Response {
        freq_hz: f64::from(SysidStatus::f(s.freq_hz)),
        i_u: i / u,
        z_u: z / u,
        sigma_i_u: fit::noise(controller::units::AMPERE_PER_LSB.into(), steps, u.norm()),
        sigma_z_u: fit::noise(controller::units::METRE_PER_LSB.into(), steps, u.norm()),
    };
    Point {
        freq_hz: response.freq_hz,
        periods: s.periods,
        i_amp: i.norm(),
        z_amp: z.norm(),
        u_amp: u.norm(),
        i_u_mag: response.i_u.norm(),
        i_u_deg: response.i_u.arg().to_degrees(),
        z_u_mag: response.z_u.norm(),
        z_u_deg: response.z_u.arg().to_degrees(),
        fit_i_u_mag: 0.0,
        fit_i_u_deg: 0.0,
        fit_z_u_mag: 0.0,
        fit_z_u_deg: 0.0,
        residual_i_u: 0.0,
        residual_z_u: 0.0,
        response,
    }
}

/// The model as `set-model` reads it (`model.json`).
pub use super::set_model::ModelValues as ModelFile;

fn write_outputs(report: &SysidReport, dir: &Path) -> Result<Vec<String>> {
    let mut files = Vec::new();
    let write = |name: &str, text: String, files: &mut Vec<String>| {
        let path = dir.join(name);
        std::fs::write(&path, text).map_err(|source| Error::File {
            path: path.clone(),
            source,
        })?;
        files.push(path.display().to_string());
        Ok::<(), Error>(())
    };
    let m = &report.model;
    let model = ModelFile {
        mass: m.mass,
        kxz: m.kxz,
        kiz: m.kiz,
        k_wz: m.k_wz,
        w_pz: m.w_pz,
        back_emf: Some(m.back_emf),
    };
    write("sysid.json", pretty(report), &mut files)?;
    write("model.json", pretty(&model), &mut files)?;
    for (name, which) in [
        ("bode_i_u.svg", plot::Which::IU),
        ("bode_z_u.svg", plot::Which::ZU),
    ] {
        let path = dir.join(name);
        plot::bode(&report.points, which, &path).map_err(|e| Error::File {
            path: path.clone(),
            source: std::io::Error::other(e),
        })?;
        files.push(path.display().to_string());
    }
    Ok(files)
}

fn pretty<T: Serialize>(v: &T) -> String {
    serde_json::to_string_pretty(v).unwrap_or_default() + "\n"
}

#[cfg(test)]
mod tests {
    use super::*;

    fn opts() -> SysidOptions {
        SysidOptions {
            from_hz: 10.0,
            to_hz: 2000.0,
            points: 40,
            amplitude_v: 0.02,
            periods: 10,
            min_time_s: 0.2,
            mass_kg: 0.086,
            output: PathBuf::from("sysid"),
            status_period: Duration::ZERO,
            progress: false,
        }
    }

    #[test]
    fn bad_flags_are_refused_naming_the_flag() {
        assert!(opts().check().is_ok());
        type Change = fn(&mut SysidOptions);
        let cases: [(&str, Change); 8] = [
            ("--to", |o| o.to_hz = 4600.0),
            ("--from", |o| o.from_hz = 0.5),
            ("--to", |o| o.to_hz = 5.0),
            ("--points", |o| o.points = 4),
            ("--amplitude", |o| o.amplitude_v = 0.0),
            ("--amplitude", |o| o.amplitude_v = f64::NAN),
            ("--periods", |o| o.periods = 0),
            ("--mass", |o| o.mass_kg = -1.0),
        ];
        for (flag, change) in cases {
            let mut o = opts();
            change(&mut o);
            let e = o.check().unwrap_err();
            assert!(
                matches!(e, Error::BadValue { ref name, .. } if name == flag),
                "{e}"
            );
            assert_eq!(e.exit(), crate::exit::Exit::Usage);
        }
    }

    #[test]
    fn frequencies_are_log_spaced_and_periods_fill_the_time() {
        let o = opts();
        let f = o.frequencies();
        assert_eq!(f.len(), 40);
        assert!((f[0] - 10.0).abs() < 1e-9 && (f[39] - 2000.0).abs() < 1e-6);
        let r = f[1] / f[0];
        assert!(f.windows(2).all(|w| (w[1] / w[0] - r).abs() < 1e-9));
        assert_eq!(o.periods_at(10.0), 10);
        assert_eq!(o.periods_at(100.0), 20);
        assert_eq!(o.periods_at(2000.0), 255);
    }
}
