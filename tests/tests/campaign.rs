//! `supervisor campaign` as a user meets it (issue 12, DESIGN §10): the outputs keep their
//! contracts, a run flown alone — and through the process graph — gives exactly the
//! campaign's figures, and shards merge to the unsharded campaign byte for byte.

mod common;

use common::*;
use serde_json::Value;
use std::path::Path;
use tests::Contract;

/// Three runs, drawn by weight from seed 9: a fault-free flight, an adjacent pair, a single
/// fault (runs 0 to 2); shards of two fly runs 0 and 2, and run 1.
const CAMPAIGN: &str = "name = \"t\"\nruns = 3\nseed = 9\nscenario = \"gto-nominal\"\n\
    [[family]]\nname = \"single\"\nweight = 2.0\nfaults = 1\nkinds = [\"bias\", \"scale\"]\nbias_mg = [0.3, 10.0]\nscale_ppm = [300.0, 10000.0]\nstart_s = [60.0, 600.0]\n\
    [[family]]\nname = \"adjacent\"\nfaults = 2\ngeometry = \"adjacent\"\nkinds = [\"bias\"]\nbias_mg = [0.2, 0.5]\nstart_s = [100.0, 100.0]\n\
    [[family]]\nname = \"none\"\nfaults = 0\n";

/// One campaign flown for the three checks below (each takes its outputs).
#[test]
fn a_campaign_keeps_its_contracts_reruns_exactly_and_merges_from_shards() {
    let tmp = TempDir::new("campaign");
    let file = tmp.path().join("t.toml");
    std::fs::write(&file, CAMPAIGN).unwrap();
    let out = tmp.path().join("all");
    run_ok(tmp.path(), &["campaign", file.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet", "--jobs", "2"]);
    outputs_keep_their_contracts(&out);
    a_run_flown_alone_and_through_the_graph_gives_the_campaigns_figures(&tmp, &file, &out);
    shards_merge_to_the_unsharded_campaign_byte_for_byte(&tmp, &file, &out);
}

fn run_ok(tmp: &Path, args: &[&str]) -> String {
    let out = supervisor_cmd(tmp).args(args).output().unwrap();
    let text = String::from_utf8_lossy(&out.stdout).to_string();
    assert_eq!(out.status.code(), Some(0), "{args:?}: {text}{}", String::from_utf8_lossy(&out.stderr));
    text
}

fn lines(path: &Path) -> Vec<Value> {
    Contract::CampaignRun.assert_file_kept(path).as_array().unwrap().clone()
}

fn outputs_keep_their_contracts(out: &Path) {
    let runs = lines(&out.join("runs.jsonl"));
    let ids: Vec<u64> = runs.iter().map(|r| r["run"].as_u64().unwrap()).collect();
    assert_eq!(ids, [0, 1, 2], "every run once, sorted by run");
    let drawn: Vec<&str> = runs.iter().map(|r| r["family"].as_str().unwrap()).collect();
    assert_eq!(drawn, ["none", "adjacent", "single"], "the draw this test was written for");
    let summary = Contract::CampaignSummary.assert_file_kept(&out.join("summary.json"));
    assert_eq!(summary["runs"], 3);
    let families = summary["families"].as_object().unwrap();
    assert_eq!(families.keys().collect::<Vec<_>>(), ["adjacent", "none", "single"]);
    let flown_in: u64 = families.values().map(|f| f["runs"].as_u64().unwrap()).sum();
    assert_eq!(flown_in, 3);
    for r in &runs {
        // Three flights of a full GTO ascent each, the twin's tests counted frame by frame.
        assert_eq!(r["tests"], 480_000, "{r}");
        let (wo, wi, ff) =
            (r["without_apogee_km"].as_f64().unwrap(), r["with_apogee_km"].as_f64().unwrap(), r["fault_free_apogee_km"].as_f64().unwrap());
        assert_eq!(r["harm"], wi.abs() > wo.abs() + 1.0);
        assert_eq!(r["at_floor"], wi.abs() <= ff.abs() + 2.0);
        if r["family"] == "none" {
            // No fault: the classical and proposed flights fly the twin's very samples.
            assert!((wi - ff).abs() < 1e-9 && r["faults"].as_array().unwrap().is_empty(), "{r}");
        }
    }
    let timing: Value = read_json(&out.join("timing.json"));
    assert_eq!((timing["runs"].as_u64(), timing["flights"].as_u64(), timing["jobs"].as_u64()), (Some(3), Some(9), Some(2)));
    assert!(timing["flights_per_cpu_s"].as_f64().unwrap() > 0.0 && timing["cpu_s"].as_f64().unwrap() > 0.0);
    let md = std::fs::read_to_string(out.join("summary.md")).unwrap();
    assert!(md.contains("False alarms") && md.contains("fly it alone") && md.contains("--run"), "{md}");
}

/// The strongest check of a campaign's figures: a run flown alone gives the campaign's line,
/// and its scenario flown by `supervisor compare` through the process graph gives the same
/// apogee errors to the last bit.
fn a_run_flown_alone_and_through_the_graph_gives_the_campaigns_figures(tmp: &TempDir, file: &Path, out: &Path) {
    let runs = lines(&out.join("runs.jsonl"));
    let r =
        runs.iter().find(|r| r["family"] == "adjacent").or_else(|| runs.iter().find(|r| r["family"] == "single")).expect("a faulty run");
    let id = r["run"].as_u64().unwrap().to_string();
    let alone = tmp.path().join("alone");
    run_ok(tmp.path(), &["campaign", file.to_str().unwrap(), "--run", &id, "--out", alone.to_str().unwrap()]);
    let dir = alone.join(format!("run-{id}"));
    let again: Value = read_json(&dir.join("run.json"));
    assert_eq!(&again, r, "the run flown alone is the campaign's line");
    let graph = tmp.path().join("graph");
    run_ok(tmp.path(), &["compare", dir.join("scenario.toml").to_str().unwrap(), "--quiet", "--out", graph.to_str().unwrap()]);
    let cmp = Contract::Compare.assert_file_kept(&graph.join("compare.json"));
    let apogee = |side: &str| cmp[side]["injection"]["error"]["apogee_km"].as_f64().unwrap();
    assert_eq!(apogee("without").to_bits(), r["without_apogee_km"].as_f64().unwrap().to_bits(), "classical flight, graph vs campaign");
    assert_eq!(apogee("with").to_bits(), r["with_apogee_km"].as_f64().unwrap().to_bits(), "proposed flight, graph vs campaign");
    // … and the digests of the run flown alone (in lockstep) are the graph's.
    let lockstep = Contract::Compare.assert_file_kept(&dir.join("compare.json"));
    for side in ["without", "with"] {
        assert_eq!(lockstep[side]["nav_digest"], cmp[side]["nav_digest"], "{side}");
    }
}

fn shards_merge_to_the_unsharded_campaign_byte_for_byte(tmp: &TempDir, file: &Path, out: &Path) {
    let f = file.to_str().unwrap();
    let (a, b) = (tmp.path().join("shard-0"), tmp.path().join("shard-1"));
    run_ok(tmp.path(), &["campaign", f, "--shard", "0/2", "--out", a.to_str().unwrap(), "--quiet"]);
    // The second shard as a Slurm job array's task sees it.
    let o = supervisor_cmd(tmp.path())
        .args(["campaign", f, "--out", b.to_str().unwrap(), "--quiet"])
        .env("SLURM_ARRAY_TASK_ID", "1")
        .env("SLURM_ARRAY_TASK_COUNT", "2")
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(0), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(lines(&b.join("runs.jsonl")).iter().map(|r| r["run"].as_u64().unwrap()).collect::<Vec<_>>(), [1]);
    let merged = tmp.path().join("merged");
    run_ok(tmp.path(), &["campaign", "merge", a.to_str().unwrap(), b.to_str().unwrap(), "--out", merged.to_str().unwrap()]);
    for name in ["runs.jsonl", "summary.json"] {
        assert_eq!(std::fs::read(merged.join(name)).unwrap(), std::fs::read(out.join(name)).unwrap(), "{name}: merged vs unsharded");
    }
    // A shard missing, or one given twice, is refused naming the runs.
    for (dirs, says) in [(vec![&a], "1 missing [1]"), (vec![&a, &b, &b], "1 twice [1]")] {
        let mut args = vec!["campaign".to_string(), "merge".to_string()];
        args.extend(dirs.iter().map(|d| d.to_str().unwrap().to_string()));
        args.extend(["--out".to_string(), tmp.path().join("bad").to_str().unwrap().to_string()]);
        let o = supervisor_cmd(tmp.path()).args(&args).output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{err}");
        assert!(err.contains(says), "{err}");
    }
}

#[test]
fn a_bad_campaign_file_is_bad_input_naming_the_field() {
    let tmp = TempDir::new("badcampaign");
    let file = tmp.path().join("c.toml");
    for (text, field) in [
        (CAMPAIGN.replace("runs = 3", "runs = -3"), "runs"),
        (CAMPAIGN.replace("bias_mg = [0.2, 0.5]", "bias_mg = [0.2, \"x\"]"), "family[2].bias_mg[2]"),
        (CAMPAIGN.replace("scenario = \"gto-nominal\"", "scenario = \"sine-bias-3mg\""), "scenario"),
        (CAMPAIGN.replace("start_s = [60.0, 600.0]", "start_s = [60.0, 6000.0]"), "family[1].start_s"),
    ] {
        std::fs::write(&file, text).unwrap();
        let o = supervisor_cmd(tmp.path())
            .args(["campaign", file.to_str().unwrap(), "--quiet", "--out", tmp.path().join("o").to_str().unwrap()])
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{err}");
        assert!(err.contains("c.toml") && err.contains(field), "want {field}: {err}");
    }
    let o = supervisor_cmd(tmp.path()).args(["campaign", file.to_str().unwrap(), "--shard", "2/2"]).output().unwrap();
    assert_eq!(o.status.code(), Some(2));
}
