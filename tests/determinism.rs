//! Determinism: the same seed gives a bit-identical variants.csv, whatever the thread
//! count; a run with fewer samples gives exactly the first rows of a larger one.

mod common;

use valvetol::report;

fn csv_of(text: &str, threads: usize) -> String {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("pool");
    pool.install(|| {
        let out = common::run(text);
        String::from_utf8(report::variants_csv(&out).expect("csv")).expect("utf8")
    })
}

fn study(samples: u64) -> String {
    common::stiff_direct_acting(
        "[1500, 2300]",
        "{ nominal = 150, tol = 20 }",
        "\n[lash]\nclearance_mm = { nominal = 0.1, tol = 0.03 }\n",
    )
    .replace("samples = 16", &format!("samples = {samples}"))
    .replace("mass_g = 60", "mass_g = { mean = 60, sd = 1 }")
}

#[test]
fn same_seed_gives_identical_rows_on_any_thread_count() {
    let a = csv_of(&study(20), 1);
    let b = csv_of(&study(20), 2);
    assert_eq!(a, b, "variants.csv differs between 1 and 2 threads");
    assert_eq!(a.lines().count(), 1 + 20 * 2);
}

#[test]
fn fewer_samples_give_the_same_first_rows() {
    let small = csv_of(&study(9), 2);
    let large = csv_of(&study(21), 2);
    let n = small.lines().count();
    let head: Vec<&str> = large.lines().take(n).collect();
    assert_eq!(
        small.lines().collect::<Vec<_>>(),
        head,
        "prefix rows differ"
    );
    // And the draws really scatter (a constant column would make this test vacuous).
    let col = large
        .lines()
        .nth(1)
        .unwrap()
        .split(',')
        .nth(3)
        .unwrap()
        .to_string();
    assert!(large
        .lines()
        .skip(3)
        .any(|l| l.split(',').nth(3).unwrap() != col));
}
