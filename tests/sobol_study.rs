//! `[sensitivity] method = "sobol"` in a study: the pick-freeze design runs beside the
//! Monte-Carlo variants, never among them, and its first-order and total indices of each
//! metric appear in summary.json and the reports.
//!
//! The case has a known answer: the peak valve-spring force is `F0 + k·(lift + dynamic
//! overshoot)`, with the preload F0 ~ 200 ± 10 N and the rate k ~ 30 ± 1.25 N/mm both
//! drawn as normals with sd = tol/3 truncated at ±tol; over the 8 mm lift both give
//! 10/3 N of standard deviation, so the force is (nearly) additive with equal shares:
//! S1 = ST = 0.5 for each.

mod common;

use std::path::PathBuf;
use std::process::Command;

const EXE: &str = env!("CARGO_BIN_EXE_valvetol");

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("valvetol_sobol_{name}_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("scratch folder");
    d
}

#[test]
fn sobol_indices_of_the_spring_force_split_equally_and_leave_the_monte_carlo_alone() {
    let dir = scratch("spring");
    let base = common::stiff_direct_acting("1000", "{ nominal = 200, tol = 10 }", "").replacen(
        "rate_n_per_mm = 30",
        "rate_n_per_mm = { nominal = 30, tol = 1.25 }",
        1,
    );
    // 128 base rows: (2 + 2)·128 = 512 design variants.
    let with = format!("{base}\n[sensitivity]\nmethod = \"sobol\"\nbase_samples = 128\n");
    let (a, b) = (dir.join("plain.toml"), dir.join("sobol.toml"));
    std::fs::write(&a, &base).unwrap();
    std::fs::write(&b, &with).unwrap();
    let run = |study: &PathBuf, out: &str| {
        let o = Command::new(EXE)
            .args([
                "run",
                &study.display().to_string(),
                "--out",
                &dir.join(out).display().to_string(),
                "--quiet",
                "--backend",
                "cpu",
            ])
            .output()
            .expect("valvetol");
        assert_eq!(
            o.status.code(),
            Some(0),
            "{}",
            String::from_utf8_lossy(&o.stderr)
        );
        dir.join(out)
    };
    let (plain, sobol) = (run(&a, "plain"), run(&b, "sobol"));
    // The design never enters variants.csv or the ordinary statistics.
    assert!(
        std::fs::read(plain.join("variants.csv")).unwrap()
            == std::fs::read(sobol.join("variants.csv")).unwrap(),
        "the Sobol design changed variants.csv"
    );
    let read = |d: &PathBuf| -> serde_json::Value {
        serde_json::from_str(&std::fs::read_to_string(d.join("summary.json")).unwrap()).unwrap()
    };
    let (sp, ss) = (read(&plain), read(&sobol));
    assert_eq!(ss["samples"], 16);
    assert_eq!(
        sp["speeds"][0]["metrics"], ss["speeds"][0]["metrics"],
        "the Sobol design changed the Monte-Carlo statistics"
    );
    assert!(sp["speeds"][0].get("sobol").is_none());

    let x = &ss["speeds"][0]["sobol"]["valve_spring_force_max_n"];
    assert_eq!(x["rows"], 128);
    let order: Vec<_> = ss["tolerances"]
        .as_array()
        .unwrap()
        .iter()
        .map(|t| t["parameter"].clone())
        .collect();
    assert_eq!(x["parameters"], serde_json::Value::Array(order));
    assert_eq!(x["parameters"].as_array().unwrap().len(), 2);
    for i in 0..2 {
        let input = &x["inputs"][i];
        let f = |k: &str| input[k].as_f64().unwrap_or(f64::NAN);
        eprintln!(
            "{}: S1 {:.4} ± {:.4}, ST {:.4} ± {:.4}",
            x["parameters"][i],
            f("first_order"),
            f("first_order_se"),
            f("total"),
            f("total_se")
        );
        // Exact 0.5 each within 4 bootstrap standard errors (a Gaussian error leaves that
        // band with probability 6e-5). The SEs are bounded too, so the bands have teeth:
        // for this additive case Jansen's terms are c²(a_i − b_i)²/2 with a_i − b_i about
        // normal, whose relative spread is √2, so ST's SE is about 0.5·√(2/128) = 0.063
        // (below 0.09 with the truncation and V's own noise); Saltelli's first-order
        // estimator is noisier (measured 0.07 here) — below 0.15.
        assert!(
            f("first_order_se") < 0.15 && f("total_se") < 0.09,
            "{input}"
        );
        assert!(
            (f("first_order") - 0.5).abs() < 4.0 * f("first_order_se"),
            "{input}"
        );
        assert!((f("total") - 0.5).abs() < 4.0 * f("total_se"), "{input}");
    }
    let md = std::fs::read_to_string(sobol.join("summary.md")).unwrap();
    let html = std::fs::read_to_string(sobol.join("report.html")).unwrap();
    assert!(
        md.contains("| Sobol indices of |"),
        "summary.md lacks the Sobol table"
    );
    assert!(
        html.contains("<h3>Sobol indices</h3>"),
        "report.html lacks the Sobol table"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
