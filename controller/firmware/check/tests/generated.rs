//! The image's numbers from the simulator: the committed table is a fresh generation.

use firmware_check::repo_root;
use firmware_check::table::{GENERATED_PATH, generated_source, linear_model};

#[test]
fn the_images_plant_table_is_the_simulators_linear_model() {
    let committed = std::fs::read_to_string(repo_root().join(GENERATED_PATH)).unwrap();
    assert!(
        committed == generated_source(),
        "{GENERATED_PATH} differs from the simulator's linear model: \
         run `cargo run -p firmware-check -- generate` and commit it"
    );
}

#[test]
fn the_linear_model_rejects_50_hz_as_docs_control_says() {
    // the ratios the image must reproduce are those of the control report: CDOB better than
    // DOB better than PID at the amplifier input
    let (_, e) = linear_model();
    assert!(e.disturbance_v > 0.0 && e.disturbance_v.is_finite());
    assert!(e.ratio_cdob < e.ratio_dob && e.ratio_dob < 1.0, "{e:?}");
}
