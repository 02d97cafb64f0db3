//! A variant's results do not depend on the width of the block that integrates it: the
//! CPU kernel is one generic code instantiated at several widths (a lone variant in a
//! one-lane block, full blocks of `cpu::LANES` and of `cpu::WIDE_LANES`), and each lane performs the same IEEE
//! operations in the same order at every width. So a variant integrated alone must give
//! the metric bits and the recording bits of the same variant integrated as lane `k` of a
//! full block beside other variants — compared here bit for bit (`to_bits`, so NaN and
//! the sign of zero count), for every lane of a block, over the shipped studies that
//! between them have every element law (contacts, springs, friction and rotation, gas,
//! hydraulic lash adjusters) and every train layout.

use valvetol::integrate::{self, cpu, cpu::Recording};
use valvetol::metrics::Status;

fn bits(x: &[f64]) -> Vec<u64> {
    x.iter().map(|v| v.to_bits()).collect()
}

fn rows(x: &[Vec<f64>]) -> Vec<Vec<u64>> {
    x.iter().map(|r| bits(r)).collect()
}

/// Every field of a recording as bits.
fn recording_bits(r: &Recording) -> Vec<Vec<Vec<u64>>> {
    vec![
        vec![bits(&r.time), bits(&r.cam_angle_deg), bits(&r.cam_lift)],
        rows(&r.position),
        rows(&r.velocity),
        rows(&r.acceleration),
        rows(&r.force),
        rows(&r.pressure),
    ]
}

fn check_study(file: &str) {
    check_width(file, cpu::LANES);
    check_width(file, cpu::WIDE_LANES);
}

/// A full block of `width` variants, lane by lane against each variant alone.
fn check_width(file: &str, width: usize) {
    let path = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("studies")
        .join(file);
    let text = std::fs::read_to_string(&path).unwrap();
    let mut study = valvetol::study::Study::parse(&text, &path).unwrap();
    // Two revolutions, one measured: every metric and the recording are exercised, at a
    // test's cost.
    study.samples = width as u64;
    study.revolutions = 2;
    study.settling_revolutions = 1;
    let model = valvetol::model::Model::new(&study).unwrap();
    let plans = valvetol::runner::plans(&study, &model).unwrap();
    let exc = model.excitation(&plans[0], study.profile_error_order);
    let tol = study.tolerances();
    let variants = integrate::prepare(&study, &model, &tol, 0..width as u64);
    assert!(
        variants.iter().all(|v| v.setup_error.is_none()),
        "{file}: every variant sets up"
    );
    let layout = &valvetol::metrics::MetricLayout::for_study(&study, &model).unwrap();
    let every = 7; // not a divisor of the revolution: the sample grid is exercised too
    let blank = || Recording {
        every,
        ..Default::default()
    };
    let nets: Vec<_> = variants.iter().map(|v| &v.network).collect();
    let errs: Vec<_> = variants.iter().map(|v| v.errors).collect();
    let init: Vec<&[f64]> = variants.iter().map(|v| v.initial_u.as_slice()).collect();
    let mut block_recs: Vec<Recording> = (0..width).map(|_| blank()).collect();
    let block = cpu::integrate_block_recorded(&nets, &errs, &init, &exc, layout, &mut block_recs);
    assert_eq!(block.len(), width);
    let mut ok = 0;
    for (k, v) in variants.iter().enumerate() {
        let mut alone = blank();
        let (status, metrics) = cpu::integrate_recorded(
            &v.network,
            &v.errors,
            &v.initial_u,
            &exc,
            layout,
            &mut alone,
        );
        assert_eq!(status, block[k].0, "{file}: lane {k}'s status");
        assert_eq!(
            bits(&metrics),
            bits(&block[k].1),
            "{file}: lane {k}'s metrics alone and in a full block of {width}"
        );
        assert!(
            !alone.time.is_empty(),
            "{file}: lane {k} recorded something"
        );
        assert_eq!(
            recording_bits(&alone),
            recording_bits(&block_recs[k]),
            "{file}: lane {k}'s recording alone and in a full block of {width}"
        );
        ok += usize::from(status == Status::Ok);
    }
    // The comparison means something only where the variants integrate.
    assert!(ok > 0, "{file}: some variant integrates");
}

#[test]
fn rocker_roller_alone_equals_lane_of_full_block() {
    check_study("seed000_healthy.toml");
    check_study("seed000_profile_error.toml");
}

#[test]
fn rotation_and_hla_alone_equal_lane_of_full_block() {
    check_study("seed001_rotation.toml");
    check_study("seed001_direct_acting_hla.toml");
}

#[test]
fn desmodromic_and_gas_alone_equal_lane_of_full_block() {
    check_study("seed002_desmodromic_high.toml");
    check_study("seed003_direct_acting_turbo.toml");
}

#[test]
fn finger_follower_and_pushrod_alone_equal_lane_of_full_block() {
    check_study("seed004_finger_follower.toml");
    check_study("pushrod_ohv_example.toml");
}
