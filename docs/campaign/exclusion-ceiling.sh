#!/usr/bin/env bash
# The ceiling of the single-fault family's at-floor fraction for any correction that cannot
# tell the faulty sensor's own drift (after the onset) from its fault: each single-fault run
# of a campaign flown again fault-free with the faulty sensor commanded out of the solution
# from the onset (perfect, instant exclusion), its apogee error held against the run's
# fault-free twin with the same rule as the campaign's `at_floor` (|x| <= |fault_free| + 2 km).
#
#   docs/campaign/exclusion-ceiling.sh CAMPAIGN.toml CAMPAIGN_OUT_DIR [SUPERVISOR]
#
# Prints "ceiling: K of N" and writes the flights under CAMPAIGN_OUT_DIR/exclusion-ceiling/.
set -euo pipefail
campaign=$1
out=$2
supervisor=${3:-target/release/supervisor}
work="$out/exclusion-ceiling"
rm -rf "$work" && mkdir -p "$work"

# The base scenario as the campaign writes it for one run (every key explicit), its fault
# removed: each run below only changes the seed and adds the command.
"$supervisor" campaign "$campaign" --run 0 --out "$work/template" > /dev/null
sed '/^\[\[fault\]\]/,$d' "$work/template/run-0/scenario.toml" > "$work/base.toml"

python3 - "$out/runs.jsonl" "$work" <<'EOF'
import json, re, sys
runs, work = sys.argv[1], sys.argv[2]
base = open(f"{work}/base.toml").read()
for line in open(runs):
    r = json.loads(line)
    if r["family"] != "single":
        continue
    f = r["faults"][0]
    text = re.sub(r"^seed = \d+$", f"seed = {r['seed']}", base, flags=re.M)
    text += f'[[command]]\nat_s = {f["start_s"]}\naction = "isolate"\nsensor = {f["sensor"]}\n'
    open(f"{work}/run-{r['run']}.toml", "w").write(text)
    open(f"{work}/run-{r['run']}.twin", "w").write(str(r["fault_free_apogee_km"]))
EOF

ls "$work"/run-*.toml | xargs -P "$(nproc)" -I{} sh -c \
  '"$0" run "$1" --transport lockstep --quiet --out "${1%.toml}" > /dev/null 2>&1' "$supervisor" {}

python3 - "$work" <<'EOF'
import glob, json, sys
work = sys.argv[1]
ok = n = 0
for path in glob.glob(f"{work}/run-*.toml"):
    stem = path[:-len(".toml")]
    report = json.load(open(f"{stem}/report.json"))
    excluded = report["injection"]["error"]["apogee_km"]
    twin = float(open(f"{stem}.twin").read())
    n += 1
    ok += abs(excluded) <= abs(twin) + 2.0
print(f"ceiling: {ok} of {n} single-fault runs at floor with the faulty sensor excluded from its onset")
EOF
