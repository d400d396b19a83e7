//! The Gresho and Kelvin-Helmholtz figures of the run summary (issue 13):
//! printed, sane, and the same after a checkpoint resume. The metrics
//! themselves are checked on hand-made particles in src/accuracy.rs.

use crate::common::{dir, ok, read, s};

/// The number after `label` in the summary line starting with it.
fn figure(summary: &str, label: &str, skip: usize) -> f64 {
    summary
        .lines()
        .find_map(|l| l.trim().strip_prefix(label))
        .and_then(|r| r.split_whitespace().nth(skip))
        .unwrap_or_else(|| panic!("no `{label}` line in\n{summary}"))
        .trim_end_matches(',')
        .parse()
        .unwrap_or_else(|e| panic!("`{label}` in\n{summary}: {e}"))
}

#[test]
fn gresho_summary_reports_the_vphi_error() {
    let d = dir("gresho-l1");
    let out = ok(&[
        "run",
        "gresho",
        "--n",
        "32",
        "--t-end",
        "0.05",
        "--quiet",
        "--out",
        s(&d),
    ]);
    let l1 = figure(&out, "v_phi L1 error", 0);
    assert!(l1 > 0.0 && l1 < 0.1, "{l1}\n{out}");
    assert!(
        out.contains("particles with r < 0.5, Gresho-Chan vortex"),
        "{out}"
    );
}

/// The KH lines after an uninterrupted run and after one resumed from a
/// checkpoint agree, as does DIR/kh_mode.csv (one row per step from t = 0).
#[test]
fn kh_summary_survives_a_resume() {
    let a = dir("kh-straight");
    let b = dir("kh-restarted");
    let base = ["run", "kh", "--n", "32", "--t-end", "0.15", "--quiet"];
    let mut straight = base.to_vec();
    straight.extend(["--out", s(&a)]);
    let out_a = ok(&straight);
    let mut first = base.to_vec();
    first.extend([
        "--out",
        s(&b),
        "--checkpoint-every",
        "20",
        "--max-steps",
        "50",
    ]);
    ok(&first);
    let out_b = ok(&["resume", s(&b), "--max-steps", "1000000"]);
    let kh_lines = |out: &str| -> Vec<String> {
        out.lines()
            .filter(|l| l.trim().starts_with("KH "))
            .map(str::to_string)
            .collect()
    };
    assert_eq!(kh_lines(&out_a).len(), 2, "{out_a}");
    assert_eq!(kh_lines(&out_a), kh_lines(&out_b));
    let (band, outer) = (
        figure(&out_a, "KH mixed shares", 1),
        figure(&out_a, "KH mixed shares", 3),
    );
    assert!(
        (0.0..=1.0).contains(&band) && (0.0..=1.0).contains(&outer),
        "{out_a}"
    );
    // n = 32: 32 x 16 outer particles, 45 x 22 in the band.
    assert!(
        out_a.contains("of the 990 band particles") && out_a.contains("of the 512 outer ones"),
        "{out_a}"
    );
    let rate = figure(&out_a, "KH mode growth", 1);
    assert!(rate.is_finite(), "{out_a}");
    assert!(out_a.contains("linear theory 5.9238"), "{out_a}");
    let mode = read(&a.join("kh_mode.csv"));
    assert_eq!(mode, read(&b.join("kh_mode.csv")));
    let steps = figure(&out_a, "steps", 0) as usize;
    let mut lines = mode.lines();
    assert_eq!(lines.next(), Some("t,amplitude"));
    assert!(lines.next().unwrap().starts_with("0.0,"));
    assert_eq!(mode.lines().count(), steps + 2, "{mode}");
}
