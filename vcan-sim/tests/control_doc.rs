//! The design tables of `docs/control.md` must equal what `controller::analysis` computes now
//! (`vcan_sim::experiments::control_doc`): a changed margin, pole radius or tracking figure fails here.

#[test]
fn control_md_tables_match_the_analysis() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../docs/control.md");
    let committed = std::fs::read_to_string(path).expect("docs/control.md");
    let fresh = vcan_sim::experiments::control_doc::update(&committed)
        .expect("every generated block present");
    assert!(
        fresh == committed,
        "docs/control.md's generated tables differ from what the code computes now: run \
         `cargo run -p vcan-sim -- control-tables --update-doc docs/control.md` and review the diff"
    );
}

#[test]
fn every_block_is_generated() {
    for name in vcan_sim::experiments::control_doc::BLOCKS {
        let b = vcan_sim::experiments::control_doc::block(name).unwrap();
        // a header, its rule and at least one row
        assert!(b.lines().count() >= 3, "{name}: {b}");
    }
    assert!(vcan_sim::experiments::control_doc::block("nonsense").is_none());
}
