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

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::params::Writes;
use super::tune::{TuneOptions, TuneReport, tune};
use crate::client::Client;
use crate::error::{Error, Result};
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
    /// Local audit log.
    pub audit_log: Option<PathBuf>,
}

/// `set-model`: the model of `opts.file` to the node as one guarded transaction.
pub fn set_model<B: Bus>(client: &mut Client<B>, opts: &SetModelOptions) -> Result<TuneReport> {
    let (_, writes) = model_writes(&opts.file)?;
    tune(
        client,
        &TuneOptions {
            writes,
            watch_s: opts.watch_s,
            force: opts.force,
            audit_log: opts.audit_log.clone(),
        },
    )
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
