//! The generated blocks of the project's Markdown docs (`docs/protocol.md`,
//! `docs/diagnostics.md`), checked against the code by the crates' doc tests.
//!
//! A block sits between `<!-- BEGIN GENERATED: name -->` (a line of its own) and
//! `<!-- END GENERATED: name -->`; everything outside the blocks is prose and left alone.
//! [`check_or_update`] is the whole test: it regenerates every block and fails when the
//! committed document differs, or rewrites it when `UPDATE_SPEC` is set (after a deliberate
//! change, to be reviewed as a diff).

use std::path::Path;

/// `doc` with the body of its generated block `name` replaced by `body`; `None` when the
/// document lacks either marker of that block.
pub fn splice(doc: &str, name: &str, body: &str) -> Option<String> {
    let begin = format!("<!-- BEGIN GENERATED: {name} -->\n");
    let end = format!("<!-- END GENERATED: {name} -->");
    let a = doc.find(&begin)? + begin.len();
    let b = a + doc[a..].find(&end)?;
    Some(format!("{}{}{}", &doc[..a], body, &doc[b..]))
}

/// Regenerates each `(name, body)` block of the document at `path`: with `UPDATE_SPEC` set in
/// the environment the document is rewritten; otherwise this panics (a failing test) when the
/// document lacks a block or any block differs from its body. `rerun` is the command that
/// regenerates the document, quoted in the failure.
pub fn check_or_update(path: &Path, sections: &[(&str, String)], rerun: &str) {
    let shown = path.display();
    let original =
        std::fs::read_to_string(path).unwrap_or_else(|e| panic!("cannot read {shown}: {e}"));
    let mut doc = original.clone();
    for (name, body) in sections {
        doc = splice(&doc, name, body)
            .unwrap_or_else(|| panic!("{shown} lacks the generated section {name}"));
    }
    if std::env::var_os("UPDATE_SPEC").is_some() {
        std::fs::write(path, &doc).unwrap_or_else(|e| panic!("cannot write {shown}: {e}"));
        return;
    }
    assert!(
        doc == original,
        "{shown} drifted from the code; rerun `UPDATE_SPEC=1 {rerun}` and review the diff"
    );
}

/// Bytes as upper-case hex pairs separated by spaces (`01 A2 FF`), as the docs print frames.
pub fn spaced(data: &[u8]) -> String {
    data.iter()
        .map(|b| format!("{b:02X}"))
        .collect::<Vec<_>>()
        .join(" ")
}

#[cfg(test)]
mod tests {
    use super::*;

    const DOC: &str = "intro\n<!-- BEGIN GENERATED: t -->\nold\n<!-- END GENERATED: t -->\nend\n";

    #[test]
    fn splice_replaces_only_the_block() {
        let out = splice(DOC, "t", "new\n").unwrap();
        assert_eq!(
            out,
            "intro\n<!-- BEGIN GENERATED: t -->\nnew\n<!-- END GENERATED: t -->\nend\n"
        );
        assert_eq!(splice(&out, "t", "old\n").unwrap(), DOC);
    }

    #[test]
    fn splice_needs_both_markers() {
        assert!(splice(DOC, "other", "x").is_none());
        assert!(splice("<!-- BEGIN GENERATED: t -->\nno end\n", "t", "x").is_none());
    }

    #[test]
    fn spaced_formats_bytes() {
        assert_eq!(spaced(&[0x01, 0xA2, 0xFF]), "01 A2 FF");
        assert_eq!(spaced(&[]), "");
    }
}
