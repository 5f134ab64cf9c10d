//! The real-time profile (issue 14, DESIGN §12): `--rt strict` gives each stage its
//! SCHED_FIFO priority, its cores and locked memory, read back from the kernel into the
//! report's `target`; without the capabilities (as `nobody`), `strict` exits 2 naming what it
//! cannot have and `best-effort` warns and flies.

mod common;

use common::*;

// One flight at a time (`fly_alone`): a `--rt strict` flight's stages lock their memory and
// run at SCHED_FIFO on the stages' core, and while they start they can starve another
// flight's stages there past the hang timeout (seen: all five of a best-effort flight
// killed as hung at once).
use std::os::unix::fs::PermissionsExt;
use std::process::Command;

// 3 s at 1 kHz: long enough for what the kernel gave each stage to be read back, and for
// the steady state (the middle second, 20 heartbeats) to give its page-fault figure.
const STAND: &str = "name = \"stand\"\nprofile = \"static\"\nduration_s = 3.0\nrate_hz = 1000\n";

/// A folder `nobody` can write in, and the scenario in it.
fn setup(tag: &str) -> (TempDir, std::path::PathBuf) {
    let tmp = TempDir::new(tag);
    std::fs::set_permissions(tmp.path(), std::fs::Permissions::from_mode(0o777)).unwrap();
    let scenario = tmp.path().join("stand.toml");
    std::fs::write(&scenario, STAND).unwrap();
    (tmp, scenario)
}

fn is_root() -> bool {
    // SAFETY: a plain query.
    unsafe { libc::geteuid() == 0 }
}

/// As `nobody`, without any capability (setpriv drops them with the uid).
fn as_nobody(tmp: &TempDir) -> Command {
    let mut c = Command::new("setpriv");
    c.args(["--reuid=65534", "--regid=65534", "--clear-groups", "--"]).arg(exe("supervisor"));
    c.env("HEXAD_RUNS_DIR", tmp.path().join("r")).env("RUST_LOG", "warn");
    c
}

#[test]
fn strict_gives_each_stage_its_priority_cores_and_locked_memory() {
    let _alone = fly_alone();
    if !is_root() {
        eprintln!("skipped: needs CAP_SYS_NICE and CAP_IPC_LOCK (root here)");
        return;
    }
    let (tmp, scenario) = setup("rt");
    let out_dir = tmp.path().join("out");
    let out = supervisor_cmd(tmp.path())
        .args(["run", scenario.to_str().unwrap(), "--pace", "realtime", "--rt", "strict", "--quiet", "--out", out_dir.to_str().unwrap()])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let report = tests::Contract::Report.assert_file_kept(&out_dir.join("report.json"));
    let target = &report["target"];
    assert_eq!(target["rt"], "strict");
    let cores = bus::rt::usable_cores();
    let stages = target["stages"].as_array().unwrap();
    assert_eq!(stages.len(), 6, "the supervisor and five stages: {target}");
    for s in stages {
        let name = s["name"].as_str().unwrap();
        let stage = icd::stage::Stage::from_name(name).unwrap();
        let want = icd::rt::placement(stage, &cores);
        let cpus: Vec<usize> = s["cpus"].as_array().unwrap().iter().map(|c| c.as_u64().unwrap() as usize).collect();
        assert_eq!(cpus, want.cpus, "{name}");
        match want.fifo_priority {
            Some(p) => {
                assert_eq!((s["policy"].as_str(), s["priority"].as_i64()), (Some("SCHED_FIFO"), Some(p as i64)), "{name}");
                // Everything it maps is locked: at least its text, stack and shared memory.
                assert!(s["locked_kb"].as_u64().unwrap() > 1024, "{name}: {s}");
                assert!(s["minor_faults_steady"].is_u64(), "{name}: a steady-state figure: {s}");
            }
            None => assert_eq!(s["policy"], "SCHED_OTHER", "{name}"),
        }
    }
}

#[test]
fn strict_without_the_capabilities_exits_2_naming_them_and_best_effort_flies() {
    let _alone = fly_alone();
    if !is_root() {
        eprintln!("skipped: needs root to become nobody");
        return;
    }
    let (tmp, scenario) = setup("rtn");
    let strict = as_nobody(&tmp)
        .args(["run", scenario.to_str().unwrap(), "--pace", "realtime", "--rt", "strict", "--quiet", "--out"])
        .arg(tmp.path().join("strict"))
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&strict.stderr);
    assert_eq!(strict.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("SCHED_FIFO priority 50") && stderr.contains("mlockall"), "{stderr}");
    assert!(!tmp.path().join("strict").join("report.json").exists(), "nothing flew");

    // Flying needs the stage executables, which `nobody` cannot reach under a private
    // folder (a clone in a mktemp -d folder, mode 0700): then only the refusal is shown.
    let reachable = Command::new("setpriv")
        .args(["--reuid=65534", "--regid=65534", "--clear-groups", "--", "test", "-x"])
        .arg(exe("hexad-sensor-emulator"))
        .status()
        .is_ok_and(|s| s.success());
    if !reachable {
        eprintln!("best-effort half skipped: {} is not reachable by nobody", exe("hexad-sensor-emulator").display());
        return;
    }
    let out_dir = tmp.path().join("best");
    let best = as_nobody(&tmp)
        .args([
            "run",
            scenario.to_str().unwrap(),
            "--pace",
            "realtime",
            "--rt",
            "best-effort",
            "--quiet",
            "--out",
            out_dir.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&best.stderr);
    assert_eq!(best.status.code(), Some(0), "{stderr}");
    assert!(stderr.contains("warning: --rt best-effort: without SCHED_FIFO"), "{stderr}");
    let report = tests::Contract::Report.assert_file_kept(&out_dir.join("report.json"));
    assert_eq!(report["target"]["rt"], "best-effort");
    for s in report["target"]["stages"].as_array().unwrap() {
        assert_eq!(s["policy"], "SCHED_OTHER", "what it got, not what it asked for: {s}");
    }
}

#[test]
fn the_profile_needs_realtime_pace() {
    let (tmp, scenario) = setup("rtf");
    let out = supervisor_cmd(tmp.path()).args(["run", scenario.to_str().unwrap(), "--rt", "best-effort", "--quiet"]).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("needs --pace realtime"));
}
