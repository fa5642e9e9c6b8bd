//! Output for people (text) or scripts (`--json`): every command's result implements [`Report`].

use std::io::{self, Write};

use serde::Serialize;

use crate::error::Error;

/// A command's result: serialisable for `--json`, with a text form for people.
pub trait Report: Serialize {
    /// The text shown without `--json`.
    fn human(&self) -> String;
}

/// Prints a result on stdout, as JSON (one document, one line) or as text.
pub fn emit<R: Report>(json: bool, report: &R) -> io::Result<()> {
    let mut out = io::stdout().lock();
    if json {
        serde_json::to_writer(&mut out, report).map_err(io::Error::other)?;
        out.write_all(b"\n")?;
    } else {
        let text = report.human();
        out.write_all(text.as_bytes())?;
        if !text.ends_with('\n') {
            out.write_all(b"\n")?;
        }
    }
    out.flush()
}

/// Prints a result like [`emit`], with `resent`, the requests that had to be sent again
/// because an answer was lost ([`crate::client::Client::resent`]): under `--json` as the
/// field `resent` of the result's object (every command's result is one), in text on
/// stderr when there were any ([`resent_note`]).
pub fn emit_counted<R: Report>(json: bool, report: &R, resent: u32) -> io::Result<()> {
    if !json {
        return emit(false, report);
    }
    let v = with_resent(report, resent).map_err(io::Error::other)?;
    let mut out = io::stdout().lock();
    serde_json::to_writer(&mut out, &v).map_err(io::Error::other)?;
    out.write_all(b"\n")?;
    out.flush()
}

/// `report` as JSON with the field `resent` added (a report that is no object is wrapped:
/// `{"result": ..., "resent": n}`).
pub fn with_resent<R: Serialize>(report: &R, resent: u32) -> serde_json::Result<serde_json::Value> {
    let v = serde_json::to_value(report)?;
    Ok(match v {
        serde_json::Value::Object(mut m) => {
            m.insert("resent".into(), resent.into());
            serde_json::Value::Object(m)
        }
        other => serde_json::json!({ "result": other, "resent": resent }),
    })
}

/// The stderr line that says how many requests had to be resent; `None` when none had.
pub fn resent_note(resent: u32) -> Option<String> {
    (resent > 0).then(|| {
        format!(
            "host-tool: {resent} request{} resent after a lost frame (of the request or its answer; --retries sets how often at most)",
            if resent == 1 { "" } else { "s" },
        )
    })
}

/// The JSON document printed on stdout for a failed command under `--json`.
#[derive(Debug, Serialize)]
pub struct ErrorReport {
    /// Error class (see [`Error::kind`]).
    pub error: &'static str,
    /// The message a person would see.
    pub message: String,
    /// The process exit status.
    pub exit: u8,
    /// Of several writes, those in force when one failed (`name = value unit`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub applied: Option<Vec<String>>,
    /// ... and those not applied (the failed one first).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub not_applied: Option<Vec<String>>,
}

impl ErrorReport {
    /// The report of `e`.
    pub fn of(e: &Error) -> Self {
        let (applied, not_applied) = match e {
            Error::PartlyApplied {
                applied,
                not_applied,
                ..
            } => (Some(applied.clone()), Some(not_applied.clone())),
            _ => (None, None),
        };
        Self {
            error: e.kind(),
            message: describe(e),
            exit: e.exit().code(),
            applied,
            not_applied,
        }
    }
}

/// An error with its causes, `message: cause: cause`, each cause once: a message that
/// already ends with its cause's text (most of ours do) does not get it again.
pub fn describe(e: &dyn std::error::Error) -> String {
    let mut text = e.to_string();
    let mut cause = e.source();
    while let Some(c) = cause {
        let part = c.to_string();
        if !text.ends_with(&part) {
            text.push_str(": ");
            text.push_str(&part);
        }
        cause = c.source();
    }
    text
}

/// Formats an SI value with an engineering prefix-free, fixed significant-digit style.
pub fn si(value: f64, unit: &str) -> String {
    let v = if value == 0.0 || (1e-3..1e5).contains(&value.abs()) {
        format!("{value:.6}")
            .trim_end_matches('0')
            .trim_end_matches('.')
            .to_owned()
    } else {
        format!("{value:.4e}")
    };
    if unit.is_empty() {
        v
    } else {
        format!("{v} {unit}")
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn describe_names_each_cause_once() {
        let io = || std::io::Error::new(std::io::ErrorKind::NotFound, "no such file");
        let keys = crate::keys::KeyFileError::Io {
            path: "/k".into(),
            source: io(),
        };
        assert_eq!(super::describe(&keys), "key file /k: no such file");
        // a message that does not carry its cause gets it appended
        #[derive(Debug, thiserror::Error)]
        #[error("opening")]
        struct Opening(#[source] std::io::Error);
        assert_eq!(super::describe(&Opening(io())), "opening: no such file");
    }

    use super::*;

    #[test]
    fn the_resent_count_goes_into_the_json_object_and_a_note() {
        #[derive(Serialize)]
        struct R {
            name: &'static str,
        }
        let v = with_resent(&R { name: "g_ob" }, 3).unwrap();
        assert_eq!(v, serde_json::json!({"name": "g_ob", "resent": 3}));
        let v = with_resent(&vec![1, 2], 0).unwrap();
        assert_eq!(v, serde_json::json!({"result": [1, 2], "resent": 0}));
        assert_eq!(resent_note(0), None);
        let one = resent_note(1).unwrap();
        assert!(
            one.starts_with("host-tool: 1 request resent after a lost frame"),
            "{one}"
        );
        let two = resent_note(2).unwrap();
        assert!(two.starts_with("host-tool: 2 requests resent"), "{two}");
    }

    #[test]
    fn si_formatting() {
        assert_eq!(si(0.7, ""), "0.7");
        assert_eq!(si(0.0003, "s"), "3.0000e-4 s");
        assert_eq!(si(12.5, "A"), "12.5 A");
        assert_eq!(si(0.0, "m"), "0 m");
    }
}
