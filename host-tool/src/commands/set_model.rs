//! `set-model FILE`: the identified nominal model to the node (docs/sysid.md, "set-model").
//!
//! FILE is the `model.json` that `sysid` writes, the `sysid.json` beside it (its `model`), or
//! a small file written by hand with the same keys:
//!
//! ```json
//! { "mass": 0.086, "kxz": 69557.0, "kiz": 74.244, "k_wz": 0.983, "w_pz": 4345.7 }
//! ```
//!
//! SI units (kg, N/m positive for the unstable bearing, N/A, A/V, rad/s); `back_emf` (A/m),
//! which `sysid` fits too, may be there and is not sent: the observers invert eq. 1-4, which
//! have no back-EMF term. Every value is checked against the catalogue (`model_*`: finite,
//! positive, a range a real bearing can have) before the bus is opened; then the five go to
//! the node as one guarded transaction ([`super::tune`]): host-tool's check with the new
//! model, `Stage` of each, one `Commit` (the node's guard, the observers rebuilt in the
//! background and installed at one period boundary) under a watch window.
//!
//! `--keep-loop` keeps the loop the PID was designed for (docs/sysid.md, "Keeping the designed
//! loop"): within the observers' band the loop follows `C + 1/G_n`, so a new nominal model
//! with the old PID is another loop. host-tool reads the node's PID and model, retunes `kp`,
//! `ki`, `kd` so that `C' + 1/G_n' = C + 1/G_n` ([`controller::analysis::keep_loop`]), and
//! stages the model and the gains in the same transaction: never a new model with old gains.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use controller::NominalModel;
use controller::analysis::{PidGains, keep_loop};

use super::params::Writes;
use super::tune::{TuneOptions, TuneReport, node_law, tune};
use crate::client::Client;
use crate::error::{Error, Result};
use crate::output::Report;
use crate::transport::Bus;

/// The model as a file holds it (what `sysid` writes as `model.json`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelValues {
    /// Rotor mass, kg.
    pub mass: f64,
    /// Displacement stiffness `Kxz`, N/m, positive.
    pub kxz: f64,
    /// Current stiffness `Kiz`, N/A.
    pub kiz: f64,
    /// Amplifier DC gain, A/V.
    pub k_wz: f64,
    /// Amplifier bandwidth (clamped rotor), rad/s.
    pub w_pz: f64,
    /// Back-EMF per inductance, A/m: read, not sent (the observers have no such term).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub back_emf: Option<f64>,
}

impl ModelValues {
    /// The catalogue's `model_*` names with their values.
    pub fn assignments(&self) -> [(&'static str, f64); 5] {
        [
            ("model_mass", self.mass),
            ("model_kxz", self.kxz),
            ("model_kiz", self.kiz),
            ("model_k_wz", self.k_wz),
            ("model_w_pz", self.w_pz),
        ]
    }

    /// The model the observers would invert.
    pub fn nominal(&self) -> NominalModel {
        NominalModel {
            mass: self.mass,
            kxz: self.kxz,
            kiz: self.kiz,
            k_wz: self.k_wz,
            w_pz: self.w_pz,
        }
    }

    /// The five writes, each checked against this build's catalogue; the error names the
    /// file and the first value refused.
    pub fn writes(&self, path: &Path) -> Result<Writes> {
        let args: Vec<String> = self
            .assignments()
            .iter()
            .map(|(name, v)| format!("{name}={v}"))
            .collect();
        Writes::parse(&args).map_err(|e| Error::BadFile {
            path: path.to_owned(),
            message: format!("not a model the node accepts: {e}"),
        })
    }
}

/// Reads a model file: `model.json`, `sysid.json` (its `model`), or the same keys by hand.
pub fn parse_model(path: &Path, text: &str) -> Result<ModelValues> {
    let bad = |message: String| Error::BadFile {
        path: path.to_owned(),
        message,
    };
    let value: serde_json::Value = serde_json::from_str(text)
        .map_err(|e| bad(format!("not JSON ({e}); expected {EXPECTED}")))?;
    let model = match value.get("model") {
        Some(inner) if value.get("points").is_some() => inner.clone(), // sysid.json
        _ => value,
    };
    serde_json::from_value(model).map_err(|e| bad(format!("{e}; expected {EXPECTED}")))
}

const EXPECTED: &str = "an object with mass (kg), kxz (N/m), kiz (N/A), k_wz (A/V), w_pz (rad/s) \
     (host-tool sysid's model.json or sysid.json)";

/// Reads and checks `path` (no bus): the writes `set-model` sends.
pub fn model_writes(path: &Path) -> Result<(ModelValues, Writes)> {
    let text = std::fs::read_to_string(path).map_err(|source| Error::File {
        path: path.to_owned(),
        source,
    })?;
    let model = parse_model(path, &text)?;
    let writes = model.writes(path)?;
    Ok((model, writes))
}

/// What `set-model` is asked to do.
#[derive(Debug, Clone)]
pub struct SetModelOptions {
    /// The model file.
    pub file: PathBuf,
    /// Watch window, s.
    pub watch_s: f64,
    /// Apply even if a guard refuses (only under a watch).
    pub force: bool,
    /// Retune the PID so the loop stays the one it was designed for ([`kept_loop_writes`]).
    pub keep_loop: bool,
    /// Local audit log.
    pub audit_log: Option<PathBuf>,
}

/// One PID gain that `--keep-loop` changes.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct GainChange {
    /// Catalogue name (`kp`, `ki`, `kd`).
    pub name: &'static str,
    /// The node's value.
    pub old: f64,
    /// The value staged with the model.
    pub new: f64,
}

/// The `set-model` report: the transaction, and the PID change with `--keep-loop`.
#[derive(Debug, Serialize)]
pub struct SetModelReport {
    /// The PID change staged with the model (empty without `--keep-loop`).
    pub kept_loop: Vec<GainChange>,
    /// The transaction.
    #[serde(flatten)]
    pub tune: TuneReport,
}

impl Report for SetModelReport {
    fn human(&self) -> String {
        let gains: String = self
            .kept_loop
            .iter()
            .map(|g| {
                format!(
                    "  keep the loop: {} {} -> {} ({:+.2} %)\n",
                    g.name,
                    g.old as f32,
                    g.new as f32,
                    100.0 * (g.new / g.old - 1.0)
                )
            })
            .collect();
        format!("{gains}{}", self.tune.human())
    }
}

/// The PID for `new` that keeps the loop the node's `pid` makes with its model `old`, as
/// changes of `kp`, `ki`, `kd` (`kf` is kept), each the shortest decimal of the f32 the node
/// holds (what `get` prints: 0.05, not 0.05000000074505806).
pub fn kept_loop_gains(pid: &PidGains, old: &NominalModel, new: &NominalModel) -> Vec<GainChange> {
    let k = keep_loop(pid, old, new);
    let dec = |v: f64| (v as f32).to_string().parse().unwrap_or(v);
    [
        ("kp", pid.kp, k.kp),
        ("ki", pid.ki, k.ki),
        ("kd", pid.kd, k.kd),
    ]
    .into_iter()
    .map(|(name, old, new)| GainChange {
        name,
        old: dec(old),
        new: dec(new),
    })
    .collect()
}

/// The model's writes and, for `gains`, the PID's, checked against the catalogue together:
/// a design that asks for a gain out of its range is refused naming it (nothing sent).
pub fn kept_loop_writes(path: &Path, model: &ModelValues, gains: &[GainChange]) -> Result<Writes> {
    let args: Vec<String> = model
        .assignments()
        .iter()
        .map(|(name, v)| format!("{name}={v}"))
        .chain(gains.iter().map(|g| format!("{}={}", g.name, g.new as f32)))
        .collect();
    Writes::parse(&args).map_err(|e| Error::BadFile {
        path: path.to_owned(),
        message: format!(
            "--keep-loop: the PID that keeps the loop with this model is not one the node \
             accepts ({}): {e}",
            gains
                .iter()
                .map(|g| format!("{} {} -> {}", g.name, g.old as f32, g.new as f32))
                .collect::<Vec<_>>()
                .join(", ")
        ),
    })
}

/// `set-model`: the model of `opts.file` to the node as one guarded transaction (with the
/// PID that keeps the loop, under `--keep-loop`).
pub fn set_model<B: Bus>(client: &mut Client<B>, opts: &SetModelOptions) -> Result<SetModelReport> {
    let (model, mut writes) = model_writes(&opts.file)?;
    let mut kept_loop = Vec::new();
    if opts.keep_loop {
        let (params, old) = node_law(client)?;
        let pid = PidGains {
            kp: params.kp.into(),
            ki: params.ki.into(),
            kd: params.kd.into(),
            kf: params.kf.into(),
        };
        kept_loop = kept_loop_gains(&pid, &old, &model.nominal());
        writes = kept_loop_writes(&opts.file, &model, &kept_loop)?;
    }
    let tune = tune(
        client,
        &TuneOptions {
            writes,
            watch_s: opts.watch_s,
            force: opts.force,
            audit_log: opts.audit_log.clone(),
        },
    )?;
    Ok(SetModelReport { kept_loop, tune })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<ModelValues> {
        parse_model(Path::new("m.json"), text)
    }

    fn message(e: Error) -> String {
        match e {
            Error::BadFile { message, .. } => message,
            other => panic!("{other:?}"),
        }
    }

    const MODEL: &str =
        r#"{ "mass": 0.086, "kxz": 69557.0, "kiz": 74.244, "k_wz": 0.983, "w_pz": 4345.7 }"#;

    #[test]
    fn reads_a_model_file_and_its_writes() {
        let m = parse(MODEL).unwrap();
        assert_eq!((m.kxz, m.kiz, m.back_emf), (69557.0, 74.244, None));
        let w = m.writes(Path::new("m.json")).unwrap();
        let names: Vec<&str> = w.items().iter().map(|(n, _)| n.as_str()).collect();
        assert_eq!(
            names,
            [
                "model_mass",
                "model_kxz",
                "model_kiz",
                "model_k_wz",
                "model_w_pz"
            ]
        );
        assert_eq!(w.items()[4].1, "4345.7");
    }

    fn shipped() -> PidGains {
        PidGains {
            kp: 2050.0,
            ki: 0.05,
            kd: 1.3e-3,
            kf: 5e-5,
        }
    }

    /// `--keep-loop` stages the model and the three gains in one set; the stiffer model
    /// raises kp by the change of `Kxz/(Kiz k_wz)`.
    #[test]
    fn keep_loop_stages_the_model_and_the_gains_together() {
        let m = parse(MODEL).unwrap();
        let gains = kept_loop_gains(&shipped(), &NominalModel::centre(), &m.nominal());
        let c = NominalModel::centre();
        let d0 = m.kxz / (m.kiz * m.k_wz) - c.kxz / (c.kiz * c.k_wz);
        assert_eq!(gains[0].name, "kp");
        assert!((gains[0].new - 2050.0 - d0).abs() < 1e-3, "{gains:?}");
        let w = kept_loop_writes(Path::new("m.json"), &m, &gains).unwrap();
        let names: Vec<&str> = w.items().iter().map(|(n, _)| n.as_str()).collect();
        assert_eq!(names[5..], ["kp", "ki", "kd"]);
        assert_eq!(names.len(), 8);
        let text = SetModelReport {
            kept_loop: gains,
            tune: TuneReport {
                changes: vec![],
                host_check: super::super::tune::HostCheck {
                    plants: vec![],
                    sensitivity_peak: 1.0,
                    peak_limit: 2.0,
                },
                node_verdict: String::new(),
                audit: 1,
                outcome: "applied",
                ratio: 0.0,
            },
        }
        .human();
        assert!(
            text.contains("keep the loop: kp 2050 -> 2094.95 (+2.19 %)"),
            "{text}"
        );
    }

    /// A model so far from the node's that the kept loop needs a kp beyond the catalogue's
    /// 10^5 V/m (each model value in range) is refused before anything is sent, naming it.
    #[test]
    fn keep_loop_refuses_a_gain_out_of_range() {
        let m = parse(&MODEL.replace("74.244", "10.0").replace("69557.0", "1e6")).unwrap();
        m.writes(Path::new("m.json")).unwrap();
        let gains = kept_loop_gains(&shipped(), &NominalModel::centre(), &m.nominal());
        assert!(gains[0].new > 1e5, "{gains:?}");
        let e = message(kept_loop_writes(Path::new("m.json"), &m, &gains).unwrap_err());
        assert!(e.starts_with("--keep-loop:") && e.contains("kp"), "{e}");
    }

    /// What `sysid` writes as `model.json` reads back as it was.
    #[test]
    fn reads_what_sysid_writes() {
        let m = ModelValues {
            back_emf: Some(1374.0),
            ..parse(MODEL).unwrap()
        };
        let text = serde_json::to_string_pretty(&m).unwrap();
        assert_eq!(parse(&text).unwrap(), m);
    }

    #[test]
    fn reads_the_model_of_sysid_json_with_its_back_emf() {
        let text = format!(r#"{{ "node": 128, "points": [], "model": {} }}"#, {
            MODEL.replace('}', r#", "back_emf": 1374.0 }"#)
        });
        let m = parse(&text).unwrap();
        assert_eq!((m.w_pz, m.back_emf), (4345.7, Some(1374.0)));
    }

    #[test]
    fn refuses_what_is_not_a_model_naming_the_field() {
        let e = message(parse("{ mass: 1 }").unwrap_err());
        assert!(e.starts_with("not JSON"), "{e}");
        let e = message(parse(&MODEL.replace(r#""kiz": 74.244, "#, "")).unwrap_err());
        assert!(e.contains("missing field `kiz`"), "{e}");
        let e = message(parse(&MODEL.replace("kxz", "kxx")).unwrap_err());
        assert!(e.contains("unknown field `kxx`"), "{e}");
        let e = message(parse(&MODEL.replace("0.086", "\"heavy\"")).unwrap_err());
        assert!(e.contains("invalid type"), "{e}");
        // JSON has no NaN, and a number beyond f64 does not parse
        let e = message(parse(&MODEL.replace("0.086", "NaN")).unwrap_err());
        assert!(e.starts_with("not JSON"), "{e}");
        let e = message(parse(&MODEL.replace("0.086", "1e999")).unwrap_err());
        assert!(e.starts_with("not JSON"), "{e}");
    }

    #[test]
    fn refuses_a_model_that_is_not_physical_naming_the_parameter() {
        for (from, to, name) in [
            ("0.086", "-0.086", "model_mass"),
            ("74.244", "0", "model_kiz"),
            ("69557.0", "-65580", "model_kxz"),
            ("4345.7", "50000", "model_w_pz"),
            ("0.983", "1e300", "model_k_wz"),
        ] {
            let m = parse(&MODEL.replace(from, to)).unwrap();
            let e = message(m.writes(Path::new("m.json")).unwrap_err());
            assert!(e.contains(name), "{from} -> {to}: {e}");
        }
    }
}
