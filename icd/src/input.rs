//! Strict parsing of every input file (scenario, ground calibration, campaign, resume and
//! run files): an error names the file, the field path and what is allowed, never only the
//! bad value. One home for it, so every file kind reports its errors the same way.
//!
//! Field paths read as the file does: tables and keys joined by `.`, an entry of an array of
//! tables counted from 1 as the file lists them (`fault[2].magnitude` is the `magnitude` of
//! the second `[[fault]]`). The whole file is `(file)`.

use serde::de::DeserializeOwned;

/// A bad input file: which file, which field, and what is allowed.
#[derive(Debug, Clone, PartialEq)]
pub struct InputError {
    pub file: String,
    pub field: String,
    pub message: String,
}

impl std::fmt::Display for InputError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}: {}: {}", self.file, self.field, self.message)
    }
}

impl std::error::Error for InputError {}

impl InputError {
    pub fn new(file: &str, field: impl Into<String>, message: impl Into<String>) -> Self {
        InputError { file: file.to_string(), field: field.into(), message: message.into() }
    }
}

/// The field path of what serde was reading when it failed (see the module note).
fn render_path(path: &serde_path_to_error::Path) -> String {
    use serde_path_to_error::Segment;
    let mut out = String::new();
    for seg in path.iter() {
        match seg {
            Segment::Seq { index } => out += &format!("[{}]", index + 1),
            Segment::Map { key } => {
                if !out.is_empty() {
                    out.push('.');
                }
                out += key;
            }
            Segment::Enum { .. } | Segment::Unknown => {}
        }
    }
    out
}

fn join(path: &str, key: &str) -> String {
    if path.is_empty() { key.to_string() } else { format!("{path}.{key}") }
}

/// The text between the first pair of backticks after `after` in a serde/toml message.
fn quoted_after<'a>(message: &'a str, after: &str) -> Option<&'a str> {
    let rest = &message[message.find(after)? + after.len()..];
    let start = rest.find('`')? + 1;
    let len = rest[start..].find('`')?;
    Some(&rest[start..start + len])
}

/// serde's "expected u32" and the like, said as what the field allows.
fn allowed(expected: &str) -> String {
    let e = expected.trim();
    let plain = match e {
        "u8" | "u16" | "u32" | "u64" | "usize" => "a whole number ≥ 0".to_string(),
        "i8" | "i16" | "i32" | "i64" => "a whole number".to_string(),
        "f32" | "f64" => "a number".to_string(),
        "a boolean" => "true or false".to_string(),
        "a sequence" => "an array (for tables: [[name]] entries)".to_string(),
        _ if e.starts_with("struct ") => "a table".to_string(),
        // serde's own words where they already say it ("a string", "one of …").
        _ => e.to_string(),
    };
    match e {
        "u32" => format!("{plain} (at most {})", u32::MAX),
        "u8" => format!("{plain} (at most {})", u8::MAX),
        _ => plain,
    }
}

/// Rewrites serde's wording ("invalid type: string \"a\", expected f64") as
/// "got string \"a\": want a number"; other messages are kept as they are.
fn humane(message: &str) -> String {
    let m = message.trim();
    for prefix in ["invalid type: ", "invalid value: "] {
        if let Some(rest) = m.strip_prefix(prefix) {
            if let Some((got, expected)) = rest.rsplit_once(", expected ") {
                return format!("got {got}: want {}", allowed(expected));
            }
        }
    }
    m.to_string()
}

/// Line (from 1) of a byte offset: the newlines before it, plus one (an offset at a line's
/// start is on that line, not the one before).
fn line_of(text: &str, offset: usize) -> usize {
    text.as_bytes()[..offset.min(text.len())].iter().filter(|&&b| b == b'\n').count() + 1
}

/// How many `[[name]]` headers stand in `text` before `offset`: which entry of that array
/// of tables `offset` is in.
fn array_entry_before(text: &str, name: &str, offset: usize) -> usize {
    let header = format!("[[{name}]]");
    text[..offset.min(text.len())].lines().filter(|l| l.trim_start().starts_with(&header)).count()
}

/// Table kinds a file's top level expects (`[name]` or `[[name]]`): checked before the
/// typed parse, whose own message for the wrong kind ("invalid type: map, expected f64")
/// would not say what is wrong.
#[derive(Debug, Clone, Copy)]
pub struct TableKinds {
    pub tables: &'static [&'static str],
    pub arrays: &'static [&'static str],
}

impl TableKinds {
    pub const NONE: TableKinds = TableKinds { tables: &[], arrays: &[] };
}

/// Parses a TOML file strictly into `T` (which should deny unknown fields): every error
/// names the file, the field path and what is allowed.
pub fn from_toml<T: DeserializeOwned>(text: &str, origin: &str, kinds: TableKinds) -> Result<T, InputError> {
    // First as plain TOML: syntax errors and duplicate keys are the parser's, with a span.
    let doc: toml::Table = toml::from_str(text).map_err(|e| toml_syntax_error(text, origin, &e))?;
    for name in kinds.tables {
        if let Some(v) = doc.get(*name).filter(|v| !v.is_table()) {
            let got = if v.is_array() { format!("an array ([[{name}]] entries)") } else { format!("a {}", v.type_str()) };
            return Err(InputError::new(origin, *name, format!("got {got}: want one table [{name}]")));
        }
    }
    for name in kinds.arrays {
        if let Some(v) = doc.get(*name).filter(|v| !v.is_array()) {
            let got = if v.is_table() { format!("a single table [{name}]") } else { format!("a {}", v.type_str()) };
            return Err(InputError::new(origin, *name, format!("got {got}: want an array of tables, each headed [[{name}]]")));
        }
    }
    let de = toml::Deserializer::new(text);
    serde_path_to_error::deserialize(de).map_err(|e| {
        let path = render_path(e.path());
        let inner = e.inner();
        let message = inner.message().trim().to_string();
        let field = match quoted_after(&message, "missing field ") {
            Some(key) => join(&path, key),
            None if path.is_empty() => "(file)".to_string(),
            None => path,
        };
        let line = inner.span().map(|s| format!(" (line {})", line_of(text, s.start))).unwrap_or_default();
        InputError::new(origin, field, format!("{}{line}", humane(&message)))
    })
}

/// A TOML syntax error or a duplicate key, with the key's path where the parser names it.
fn toml_syntax_error(text: &str, origin: &str, err: &toml::de::Error) -> InputError {
    let message = err.message().trim().to_string();
    let start = err.span().map(|s| s.start);
    let line = start.map(|s| format!(" (line {})", line_of(text, s))).unwrap_or_default();
    let field = match quoted_after(&message, "duplicate key ") {
        Some(key) => match quoted_after(&message, " in table ") {
            Some(table) => {
                let n = start.map_or(0, |s| array_entry_before(text, table, s));
                if n > 0 { format!("{table}[{n}].{key}") } else { format!("{table}.{key}") }
            }
            None => key.to_string(),
        },
        None => "(file)".to_string(),
    };
    let message =
        if field != "(file)" { format!("given twice: a key may appear once in its table{line}") } else { format!("{message}{line}") };
    InputError::new(origin, field, message)
}

/// Parses a JSON file strictly into `T`: every error names the file and the field path.
/// Every file of ours is one object (serde would also read a struct from an array).
pub fn from_json<T: DeserializeOwned>(text: &str, origin: &str) -> Result<T, InputError> {
    if !text.trim_start().starts_with('{') {
        return Err(InputError::new(origin, "(file)", "want one JSON object { … }"));
    }
    let mut de = serde_json::Deserializer::from_str(text);
    let value: T = serde_path_to_error::deserialize(&mut de).map_err(|e| {
        let path = render_path(e.path());
        let inner = e.inner();
        let message = inner.to_string();
        let field = match quoted_after(&message, "missing field ") {
            Some(key) => join(&path, key),
            None if path.is_empty() => "(file)".to_string(),
            None => path,
        };
        // serde_json appends " at line L column C" itself.
        InputError::new(origin, field, humane(&message))
    })?;
    de.end().map_err(|e| InputError::new(origin, "(file)", format!("{e}: want one JSON value and nothing after it")))?;
    Ok(value)
}

/// The rule for a name a file gives (a scenario's, a campaign's, a family's): it becomes a
/// folder and a key in reports, so 1 to 64 characters of A-Z a-z 0-9 - _ . and nothing
/// else.
pub fn is_valid_name(name: &str) -> bool {
    !name.is_empty() && name.len() <= 64 && name.chars().all(|c| c.is_ascii_alphanumeric() || "-_.".contains(c))
}

/// What [`is_valid_name`] allows, as an error says it.
pub const VALID_NAME: &str = "want 1 to 64 characters of A-Z a-z 0-9 - _ .";

/// Reads a file; a failure names it.
pub fn read_file(path: &std::path::Path, what: &str) -> Result<String, InputError> {
    std::fs::read_to_string(path)
        .map_err(|e| InputError::new(&path.display().to_string(), "(file)", format!("cannot read the {what}: {e}")))
}

/// What the edge tests of every file kind share (`scenario::tests_edges`, the campaign's).
#[cfg(test)]
pub(crate) mod edge_checks {
    use super::InputError;

    /// The fields a parse refused, in the order said; `[]` when it was taken.
    pub(crate) fn fields_refused<T>(parsed: Result<T, Vec<InputError>>) -> Vec<String> {
        parsed.err().unwrap_or_default().into_iter().map(|e| e.field).collect()
    }

    /// Every value of `ok` is taken (no error at all), every value of `bad` refused for
    /// `field` alone, once; `refused(v)` parses the file with the field set to `v`.
    pub(crate) fn assert_edges(field: &str, refused: impl Fn(&str) -> Vec<String>, ok: &[&str], bad: &[&str]) {
        for v in ok {
            assert_eq!(refused(v), Vec::<String>::new(), "{field} = {v} is within its limits");
        }
        for v in bad {
            assert_eq!(refused(v), [field.to_string()], "{field} = {v} is past its limit");
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde::Deserialize;

    #[derive(Debug, Deserialize, Default, PartialEq)]
    #[serde(deny_unknown_fields, default)]
    struct Inner {
        noise: f64,
    }

    #[derive(Debug, Deserialize, PartialEq)]
    #[serde(deny_unknown_fields)]
    struct Entry {
        sensor: u32,
        magnitude: Option<f64>,
    }

    #[derive(Debug, Deserialize, PartialEq)]
    #[serde(deny_unknown_fields)]
    struct Doc {
        name: String,
        #[serde(default)]
        rate_hz: u32,
        #[serde(default)]
        inner: Inner,
        #[serde(default, rename = "entry")]
        entries: Vec<Entry>,
    }

    const KINDS: TableKinds = TableKinds { tables: &["inner"], arrays: &["entry"] };

    fn err(text: &str) -> InputError {
        from_toml::<Doc>(text, "d.toml", KINDS).expect_err("must be rejected")
    }

    #[test]
    fn paths_count_entries_from_one_as_the_file_reads() {
        let e = err("name = 'x'\n[[entry]]\nsensor = 1\n[[entry]]\nsensor = 2\nmagnitude = 'big'\n");
        assert_eq!((e.file.as_str(), e.field.as_str()), ("d.toml", "entry[2].magnitude"));
        assert!(e.message.contains("want a number") && e.message.contains("line 6"), "{e}");
    }

    /// Every expectation serde can state for our files' fields, said as what the file
    /// allows (SU-5: "what is allowed"), with the limit of the narrow counts; anything else
    /// is kept as serde said it.
    #[test]
    fn each_expected_type_is_said_as_what_the_field_allows() {
        let whole = "a whole number ≥ 0";
        for (serde_says, user_reads) in [
            ("u16", whole.to_string()),
            ("u64", whole.to_string()),
            ("usize", whole.to_string()),
            ("u32", format!("{whole} (at most 4294967295)")),
            ("u8", format!("{whole} (at most 255)")),
            ("i8", "a whole number".into()),
            ("i64", "a whole number".into()),
            ("f32", "a number".into()),
            (" f64 ", "a number".into()),
            ("a boolean", "true or false".into()),
            ("a string", "a string".into()),
            ("a sequence", "an array (for tables: [[name]] entries)".into()),
            ("struct Fault", "a table".into()),
            ("a struct", "a struct".into()),
            ("one of `gto`, `polar`", "one of `gto`, `polar`".into()),
        ] {
            assert_eq!(allowed(serde_says), user_reads, "serde's {serde_says:?}");
        }
    }

    /// An error about the file as a whole (its root is of the wrong kind, a JSON file cut
    /// short) names no field of it: the field is "(file)", never an empty path.
    #[test]
    fn an_error_of_the_whole_file_is_said_of_the_file() {
        let e = from_toml::<Vec<u32>>("a = 1\n", "f.toml", TableKinds::NONE).unwrap_err();
        assert_eq!(e.field, "(file)", "{e}");
        assert!(e.message.starts_with("got map: want an array"), "{e}");
        let e = from_json::<Doc>("{\"name\": \"x\"", "f.json").unwrap_err();
        assert_eq!(e.field, "(file)", "{e}");
        assert!(e.message.contains("EOF while parsing"), "{e}");
    }

    /// An unknown key's error gives the key's own line, at the top level, in a table and in
    /// the n-th entry of an array of tables (toml's span starts at the key's line; counted as
    /// the lines before it, it had named the line before).
    #[test]
    fn an_unknown_key_is_said_at_its_own_line() {
        let e = err("name = 'x'\nrate_hz = 3\nbogus = 1\n");
        assert_eq!(e.field, "bogus");
        assert!(e.message.ends_with("(line 3)"), "{e}");
        let e = err("name = 'x'\n[inner]\nnoise = 1.0\n\"bogus\" = 1\n");
        assert_eq!(e.field, "inner.bogus");
        assert!(e.message.ends_with("(line 4)"), "{e}");
        let e = err("name = 'x'\n[[entry]]\nsensor = 1\nbogus = 2\n[[entry]]\nsensor = 2\nbogus = 3\n");
        assert_eq!(e.field, "entry[1].bogus");
        assert!(e.message.ends_with("(line 4)"), "{e}");
    }

    /// A name: 1 to 64 characters of A-Z a-z 0-9 - _ . (it becomes a folder and a key).
    #[test]
    fn a_name_has_1_to_64_of_the_allowed_characters() {
        for ok in ["a", "A-z_0.9", &"n".repeat(64)] {
            assert!(is_valid_name(ok), "{ok:?}");
        }
        for bad in ["", "a b", &"n".repeat(65), "é", "a/b", "..\u{0}"] {
            assert!(!is_valid_name(bad), "{bad:?}");
        }
    }

    /// What a user reads on stderr: the file, the field path and what is allowed, in that order.
    #[test]
    fn an_error_reads_file_field_then_what_is_allowed() {
        let e = InputError::new("s.toml", "fault[2].magnitude", "want a number");
        assert_eq!(e.to_string(), "s.toml: fault[2].magnitude: want a number");
    }

    #[test]
    fn a_negative_count_names_its_field_and_what_is_allowed() {
        let e = err("name = 'x'\nrate_hz = -5\n");
        assert_eq!(e.field, "rate_hz");
        assert!(e.message.contains("-5") && e.message.contains("whole number ≥ 0"), "{e}");
    }

    #[test]
    fn missing_keys_are_named_with_their_table() {
        assert_eq!(err("rate_hz = 3\n").field, "name");
        assert_eq!(err("name = 'x'\n[[entry]]\nmagnitude = 1.0\n").field, "entry[1].sensor");
    }

    #[test]
    fn duplicate_keys_are_named_with_their_table_and_entry() {
        assert_eq!(err("name = 'x'\nrate_hz = 1\nrate_hz = 2\n").field, "rate_hz");
        assert_eq!(err("name = 'x'\n[inner]\nnoise = 1.0\nnoise = 2.0\n").field, "inner.noise");
        let e = err("name = 'x'\n[[entry]]\nsensor = 1\n[[entry]]\nsensor = 1\nsensor = 2\n");
        assert_eq!(e.field, "entry[2].sensor", "{e}");
        assert!(e.message.contains("given twice"), "{e}");
    }

    #[test]
    fn the_wrong_table_kind_says_which_kind_is_wanted() {
        let e = err("name = 'x'\n[[inner]]\nnoise = 1.0\n");
        assert_eq!(e.field, "inner");
        assert!(e.message.contains("want one table [inner]"), "{e}");
        let e = err("name = 'x'\n[entry]\nsensor = 1\n");
        assert_eq!(e.field, "entry");
        assert!(e.message.contains("[[entry]]"), "{e}");
        assert_eq!(err("name = 'x'\ninner = 3\n").field, "inner");
    }

    /// A value where a list of values belongs (a campaign's `kinds`, say) is told what is
    /// allowed in the file's own terms: an array (where a list of tables belongs, the
    /// `[[name]]` entries: `the_wrong_table_kind_says_which_kind_is_wanted`).
    #[test]
    fn a_value_where_an_array_belongs_says_an_array_is_wanted() {
        #[derive(Debug, Deserialize)]
        #[allow(dead_code)]
        struct Listed {
            values: Vec<f64>,
        }
        let e = from_toml::<Listed>("values = 3\n", "l.toml", TableKinds { tables: &[], arrays: &[] }).unwrap_err();
        assert_eq!(e.field, "values");
        assert!(e.message.contains("want an array (for tables: [[name]] entries)"), "{e}");
    }

    #[test]
    fn unknown_keys_and_syntax_errors_are_named() {
        let e = err("name = 'x'\n[inner]\nnoisy = 1.0\n");
        assert_eq!(e.field, "inner.noisy");
        assert!(e.message.contains("unknown field") && e.message.contains("noise"), "{e}");
        let e = err("name = 'x\n");
        assert_eq!(e.field, "(file)");
        assert!(e.message.contains("line 1"), "{e}");
    }

    #[test]
    fn json_errors_name_the_path() {
        #[derive(Debug, Deserialize)]
        #[serde(deny_unknown_fields)]
        #[allow(dead_code)]
        struct J {
            list: Vec<Entry>,
        }
        let e = from_json::<J>(r#"{"list": [{"sensor": 1, "magnitude": null}, {"sensor": "two", "magnitude": 1}]}"#, "j.json").unwrap_err();
        assert_eq!(e.field, "list[2].sensor");
        let e = from_json::<J>(r#"{"list": []} trailing"#, "j.json").unwrap_err();
        assert_eq!(e.field, "(file)");
        let e = from_json::<J>(r#"{"list": [{"magnitude": 1}]}"#, "j.json").unwrap_err();
        assert_eq!(e.field, "list[1].sensor");
    }
}
