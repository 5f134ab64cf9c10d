//! `supervisor paper` (SU-7): every case of DESIGN §5 flown under both schemes, beside the
//! paper's numbers, as a user runs it — in lockstep, its twelve flights a core each at a
//! time (9 s here against 19 s through the graph, 2026-12-25). The figures are the
//! graph's: lockstep, the in-process pipeline and the graph fly bit for bit alike
//! (`graph.rs`), and `supervisor run` and `compare` fly the graph in `cli.rs`.

mod common;

use common::*;
use supervisor::compare::CASES;
use tests::Contract;

/// Each case is written (compare-<case>.json keeping the contract, paper.md with the paper's
/// numbers beside ours) and each reproduces the paper's claim. Our trajectories are not the
/// paper's, so the bar is the claim's shape, case by case:
/// - T1, T2, T2b, T3: in-flight calibration reduces the apogee error by at least the
///   paper's own factor (T1 14.5×, T2 12.1× — T2b is held to T2's table — T3 4.7×);
/// - T5, the ambiguous adjacent pair: held, so never worse than the classical scheme by
///   more than the 1 km of issue 12's do-no-harm rule;
/// - F4 (a test stand, no orbit): the 3 mg bias estimated within 2 % within 10 s of its
///   onset at 100 s, the paper's figure 4 — the correction in force at 110 s (the first,
///   after 1.25 s of data, has a σ of ~45 µg: 2 % of 3 mg is 1.3 σ of it).
#[test]
fn paper_flies_every_case_beside_the_papers_numbers() {
    let tmp = TempDir::new("paper");
    let out_dir = tmp.path().join("out");
    let out = supervisor_cmd(tmp.path())
        .args(["paper", "--quiet", "--transport", "lockstep", "--out", out_dir.to_str().unwrap()])
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert_eq!(out.status.code(), Some(0), "{stdout}{}", String::from_utf8_lossy(&out.stderr));
    let md = std::fs::read_to_string(out_dir.join("paper.md")).expect("paper.md");
    for case in CASES {
        let json = Contract::Compare.assert_file_kept(&out_dir.join(format!("compare-{}.json", case.id)));
        assert!(md.contains(&format!("## {} — ", case.id)), "paper.md lacks {}", case.id);
        let apogee = |scheme: &str| json[scheme]["injection"]["error"]["apogee_km"].as_f64();
        match (case.id, case.paper) {
            ("F4", _) => {
                let c0_mg = c0_in_force_10_s_after_the_onset_mg(&json);
                assert!((c0_mg - 3.0).abs() < 0.06, "F4: {c0_mg} mg");
            }
            ("T5", Some(_)) => {
                let (without, with) = (apogee("without").unwrap(), apogee("with").unwrap());
                assert!(with.abs() <= without.abs() + 1.0, "T5: {with} km with, {without} km without");
            }
            (id, Some(paper)) => {
                // The paper's apogee errors appear beside ours.
                assert!(md.contains(&format!("{:.2}", paper.without[2][0])), "{id}: the paper's figure is not in paper.md");
                let (without, with) = (apogee("without").unwrap(), apogee("with").unwrap());
                let ours = without.abs() / with.abs();
                assert!(ours >= paper.reduction(), "{id}: {ours:.1}× against the paper's {:.1}×", paper.reduction());
            }
            (id, None) => panic!("{id}: a case without the paper's numbers"),
        }
    }
}
