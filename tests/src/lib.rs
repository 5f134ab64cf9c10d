//! End-to-end tests of hexad live in `tests/`: they launch the real stage executables
//! (built by `cargo build --release`) through the supervisor and check what a user sees.
//!
//! This library is what those tests share that is not test scaffolding: the output
//! contracts of the project as JSON Schemas (`schemas/` at the top of the repository,
//! compiled in), and validation of a file the CLI wrote against them. The project carries
//! its own contracts: nothing here reads anything outside the repository.

use serde_json::Value;
use std::sync::OnceLock;

/// An output file kind of the CLI and its schema (`schemas/<name>.schema.json`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Contract {
    Report,
    Compare,
    Bench,
    Drills,
    CampaignSummary,
    CampaignRun,
}

/// Every schema file, by the name other schemas refer to it with.
const SCHEMAS: &[(&str, &str)] = &[
    ("report", include_str!("../../schemas/report.schema.json")),
    ("compare", include_str!("../../schemas/compare.schema.json")),
    ("bench", include_str!("../../schemas/bench.schema.json")),
    ("drills", include_str!("../../schemas/drills.schema.json")),
    ("campaign-summary", include_str!("../../schemas/campaign-summary.schema.json")),
    ("campaign-run", include_str!("../../schemas/campaign-run.schema.json")),
];

/// The base every schema's `$id` sits under (`.invalid`: never fetched, resolved here).
pub const SCHEMA_BASE: &str = "https://hexad.invalid/schemas/";

impl Contract {
    pub const ALL: [Contract; 6] =
        [Contract::Report, Contract::Compare, Contract::Bench, Contract::Drills, Contract::CampaignSummary, Contract::CampaignRun];

    pub fn name(self) -> &'static str {
        match self {
            Contract::Report => "report",
            Contract::Compare => "compare",
            Contract::Bench => "bench",
            Contract::Drills => "drills",
            Contract::CampaignSummary => "campaign-summary",
            Contract::CampaignRun => "campaign-run",
        }
    }

    /// The schema as JSON.
    pub fn schema(self) -> Value {
        let text = SCHEMAS.iter().find(|(n, _)| *n == self.name()).map(|(_, t)| *t).expect("every contract has a schema");
        serde_json::from_str(text).unwrap_or_else(|e| panic!("schemas/{}.schema.json is not JSON: {e}", self.name()))
    }

    /// The validator of this contract, built once per process (building one resolves every
    /// schema of the project: most of a millisecond).
    fn validator(self) -> &'static jsonschema::Validator {
        static BUILT: [OnceLock<jsonschema::Validator>; 6] = [const { OnceLock::new() }; 6];
        let slot = Contract::ALL.iter().position(|c| *c == self).expect("a contract of ALL");
        BUILT[slot].get_or_init(|| {
            let mut registry = jsonschema::Registry::new();
            for c in Contract::ALL {
                let uri = format!("{SCHEMA_BASE}{}.schema.json", c.name());
                registry = registry.add(uri.as_str(), c.schema()).unwrap_or_else(|e| panic!("schema {}: {e}", c.name()));
            }
            let registry = registry.prepare().expect("the schemas form a registry");
            jsonschema::options()
                .with_draft(jsonschema::Draft::Draft202012)
                .with_registry(&registry)
                .build(&self.schema())
                .unwrap_or_else(|e| panic!("schemas/{}.schema.json is not a valid schema: {e}", self.name()))
        })
    }

    /// Every way `instance` breaks the contract (empty: it keeps it).
    pub fn violations(self, instance: &Value) -> Vec<String> {
        self.validator().iter_errors(instance).map(|e| format!("{}: {e}", e.instance_path())).collect()
    }

    /// Panics with every violation when `instance` breaks the contract.
    pub fn assert_kept(self, instance: &Value, what: &str) {
        let v = self.violations(instance);
        assert!(v.is_empty(), "{what} breaks schemas/{}.schema.json:\n  {}", self.name(), v.join("\n  "));
    }

    /// Reads a JSON file the CLI wrote and checks it (a `.jsonl` file: every line).
    pub fn assert_file_kept(self, path: &std::path::Path) -> Value {
        let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        if path.extension().is_some_and(|e| e == "jsonl") {
            let lines: Vec<Value> = text
                .lines()
                .filter(|l| !l.trim().is_empty())
                .map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("{}: {e}", path.display())))
                .collect();
            for (i, line) in lines.iter().enumerate() {
                self.assert_kept(line, &format!("{} line {}", path.display(), i + 1));
            }
            return Value::Array(lines);
        }
        let value: Value = serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        self.assert_kept(&value, &path.display().to_string());
        value
    }
}
