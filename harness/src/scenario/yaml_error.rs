//! The YAML library's errors as the user needs them: file, line and column, and for an
//! unknown key or value the nearest valid one (Levenshtein distance); for a value of the
//! wrong type, its field, the type due, the range and the default.

use std::path::Path;

use super::{Scenario, ScenarioError};

/// `field` is the dotted path of the field being read when the error happened (`.` or
/// `None` at the top level).
pub(super) fn parse_error(
    error: &serde_saphyr::Error,
    path: &Path,
    field: Option<&str>,
) -> ScenarioError {
    let (line, column) = error
        .location()
        .map(|l| (l.line(), l.column()))
        .unwrap_or((0, 0));
    let message = match error.without_snippet() {
        serde_saphyr::Error::SerdeUnknownField {
            field, expected, ..
        } => unknown_key_message("key", field, expected),
        serde_saphyr::Error::SerdeUnknownVariant {
            variant, expected, ..
        } => unknown_key_message("value", variant, expected),
        other => {
            let text = strip_location(&first_line(&other.to_string()));
            parse_unknown_field(&text).unwrap_or_else(|| {
                let message = plain_message(&text);
                match field.filter(|f| *f != "." && !f.is_empty()) {
                    Some(field) if message == text => wrong_value(field, &text),
                    Some(field) if text.starts_with("expected mapping start") => format!(
                        "`{field}` must be a section of `key: value` lines{}",
                        default_scenario()
                            .and_then(|d| default_of(&d, field))
                            .and_then(|d| d
                                .as_object()
                                .map(|o| o.keys().cloned().collect::<Vec<_>>()))
                            .map_or_else(String::new, |keys| format!(
                                " (its keys: {}; docs/scenario.md describes them)",
                                keys.join(", ")
                            ))
                    ),
                    _ => message,
                }
            })
        }
    };
    ScenarioError::Parse {
        path: path.to_owned(),
        line,
        column,
        message,
    }
}

/// Some errors reach us already rendered ("unknown field `x`, expected one of `a`, `b`").
fn parse_unknown_field(text: &str) -> Option<String> {
    let rest = &text[text.find("unknown field `")? + "unknown field `".len()..];
    let (found, rest) = rest.split_once('`')?;
    let expected: Vec<&str> = rest.split('`').skip(1).step_by(2).collect();
    Some(unknown_key_message("key", found, &expected))
}

/// The YAML library's wording where it speaks of itself rather than of the file.
fn plain_message(text: &str) -> String {
    if let Some(rest) = text.strip_prefix("duplicate mapping key: ") {
        let key = rest.split(',').next().unwrap_or(rest).trim();
        return format!("`{key}` appears twice in the same section; keep one of them");
    }
    if text.starts_with("expected mapping start") {
        return "expected `key: value` lines here; check the indentation (a section's keys \
                are indented under it, and the file's top level holds keys such as `name:` and \
                `part:`)"
            .into();
    }
    if text.starts_with("missing field `") {
        return format!(
            "{text}, which is required here; if the file has it, check its indentation (it \
             must be indented under its section)"
        );
    }
    text.to_owned()
}

/// A value the field cannot hold: the field, what it must be, its range and its default.
fn wrong_value(field: &str, library: &str) -> String {
    let defaults = default_scenario();
    let default = defaults.as_ref().and_then(|d| default_of(d, field));
    // The library's words where it names a type, else the default's type.
    let due = expected_type(library).or_else(|| default.as_ref().map(|d| type_of(d).to_owned()));
    let mut message = format!("`{field}`: {library}");
    if let Some(due) = due {
        message = format!("`{field}` must be {due} ({library})");
    }
    let plain = field_without_index(field);
    if let Some(range) = defaults
        .as_ref()
        .and_then(|d| super::ranges::range_of(d, &plain))
    {
        message.push_str(&format!("; its range is {}", range.describe()));
    }
    match default {
        _ if REQUIRED.contains(&field) => message.push_str("; it is required"),
        Some(default) => message.push_str(&format!("; the default is {default}")),
        None => message.push_str("; docs/scenario.md describes it"),
    }
    message
}

/// A JSON value's type, in words.
fn type_of(value: &serde_json::Value) -> &'static str {
    match value {
        serde_json::Value::Bool(_) => "true or false",
        serde_json::Value::Number(n) if n.is_u64() => "a whole number, 0 or more",
        serde_json::Value::Number(_) => "a number",
        serde_json::Value::String(_) => "a string",
        serde_json::Value::Array(_) => "a list",
        serde_json::Value::Object(_) => "a section of `key: value` lines",
        serde_json::Value::Null => "a value",
    }
}

/// The type the library expected, in words, from its message.
fn expected_type(library: &str) -> Option<String> {
    let words = [
        ("u8", "a whole number, 0 or more"),
        ("u16", "a whole number, 0 or more"),
        ("u32", "a whole number, 0 or more"),
        ("u64", "a whole number, 0 or more"),
        ("usize", "a whole number, 0 or more"),
        ("i32", "a whole number"),
        ("i64", "a whole number"),
        ("floating point", "a number"),
        ("f64", "a number"),
        ("a boolean", "true or false"),
        ("boolean", "true or false"),
        ("bool", "true or false"),
        ("a string", "a string"),
    ];
    if let Some(length) = library
        .split("expected an array of length ")
        .nth(1)
        .and_then(|rest| rest.split(|c: char| !c.is_ascii_digit()).next())
    {
        return Some(format!("a list of {length} values"));
    }
    let due = library
        .rsplit("expected ")
        .next()
        .filter(|_| library.contains("expected "))
        .or_else(|| library.strip_prefix("invalid "))?;
    words
        .iter()
        .find(|(name, _)| due.trim() == *name)
        .map(|(_, words)| (*words).to_owned())
}

/// `a.b[2].c` as `a.b.c`: the ranges name an array's elements by the array.
fn field_without_index(field: &str) -> String {
    let mut plain = String::with_capacity(field.len());
    let mut depth = 0;
    for c in field.chars() {
        match c {
            '[' => depth += 1,
            ']' => depth -= 1,
            _ if depth == 0 => plain.push(c),
            _ => {}
        }
    }
    plain
}

/// The smallest scenario, every other field at its default.
fn default_scenario() -> Option<Scenario> {
    serde_saphyr::from_str("name: default\npart: {kind: gear, clearance_mm: 0.3}\n").ok()
}

/// The fields that smallest scenario has to give: they have no default.
const REQUIRED: [&str; 3] = ["name", "part.kind", "part.clearance_mm"];

/// The default value of `field` (dotted, `[i]` for an element), as JSON.
fn default_of(defaults: &Scenario, field: &str) -> Option<serde_json::Value> {
    let mut value = serde_json::to_value(defaults).ok()?;
    for segment in field.split('.') {
        let (key, indices) = match segment.find('[') {
            Some(i) => (&segment[..i], &segment[i..]),
            None => (segment, ""),
        };
        value = value.get(key)?.clone();
        for index in indices
            .split(['[', ']'])
            .filter(|s| !s.is_empty())
            .map(str::parse::<usize>)
        {
            value = value.get(index.ok()?)?.clone();
        }
    }
    (!value.is_null()).then_some(value)
}

/// "... at line 2, column 1": the location is already in the message's prefix.
fn strip_location(text: &str) -> String {
    match text.rfind(" at line ") {
        Some(i) => text[..i].to_owned(),
        None => text.to_owned(),
    }
}

fn first_line(text: &str) -> String {
    text.lines().next().unwrap_or_default().to_owned()
}

/// Keys that moved to another section: (old key, a key of the section it was in, where it
/// is now). An older scenario file is told where each went instead of offered a near miss.
const COLLECT_OSCILLATION: &str = "`manifold_policy.collect.oscillation`: a list of two \
     (stage 1, stage 2) of `{amplitude_deg: [alpha, beta, gamma], frequency_hz: [alpha, \
     beta, gamma]}` (docs/scenario.md)";
const CONTACT_OSCILLATION: &str = "`manifold.contact.oscillation`: a list of two (shallow, \
     deep) of `{amplitude_deg: [alpha, beta, gamma], frequency_hz: [alpha, beta, gamma]}` \
     (docs/scenario.md)";

const MOVED_KEYS: &[(&str, &str, &str)] = &[
    (
        "kind",
        "pitch_mm",
        "each strategy's own search now: `strategies: {NAME: {search: probe}}` (the \
         built-in `direct`, `manifold`, `measured` and `oracle` search with the spiral, \
         `probe` with the probe; docs/strategies.md)",
    ),
    (
        "kind",
        "scale",
        "each strategy's own projection now: `strategies: {NAME: {projection: exact}}` \
         (the built-in `manifold` uses the paper's mlp; docs/strategies.md)",
    ),
    (
        "solver",
        "composition",
        "each strategy's own solver now: `strategies: {NAME: {solver: point_to_plane}}` \
         (the built-in `manifold` uses the paper's mean; docs/strategies.md)",
    ),
    (
        "search",
        "wiggle",
        "`search:` (a top-level section now, its keys unchanged)",
    ),
    (
        "approach_height_mm",
        "wiggle",
        "`search.approach_height_mm`",
    ),
    (
        "approach_speed_mm_s",
        "wiggle",
        "`search.approach_speed_mm_s`",
    ),
    ("search_stiffness", "wiggle", "`search.stiffness`"),
    (
        "tilt_amplitude_deg",
        "pitch_mm",
        "`search.oscillation.amplitude_deg`, beside `search.oscillation.frequency_hz` (both \
         required; docs/scenario.md)",
    ),
    (
        "tilt_frequency_hz",
        "pitch_mm",
        "`search.oscillation.frequency_hz`, beside `search.oscillation.amplitude_deg` (both \
         required; docs/scenario.md)",
    ),
    ("rotation_amplitude_deg", "t_obs_s", COLLECT_OSCILLATION),
    ("rotation_frequency_hz", "t_obs_s", COLLECT_OSCILLATION),
    (
        "rotation_amplitude_deg",
        "force_threshold_n",
        CONTACT_OSCILLATION,
    ),
    (
        "rotation_frequency_hz",
        "force_threshold_n",
        CONTACT_OSCILLATION,
    ),
    (
        "rotation_amplitude_deg",
        "push_force_n",
        "`direct.wiggle.oscillation.amplitude_deg` (per axis), beside \
         `direct.wiggle.oscillation.frequency_hz` (docs/scenario.md)",
    ),
    (
        "frequency_hz",
        "push_force_n",
        "`direct.wiggle.oscillation.frequency_hz`, per axis alpha, beta, gamma: the old \
         `[f1, f2, f3]` is `[f2, f1, f3]` there (docs/scenario.md)",
    ),
];

pub(crate) fn unknown_key_message(what: &str, found: &str, expected: &[&str]) -> String {
    if let Some((_, _, now)) = MOVED_KEYS
        .iter()
        .find(|(old, section, _)| *old == found && expected.contains(section))
    {
        return format!("`{found}` has moved: it is {now}");
    }
    let nearest = expected
        .iter()
        .min_by_key(|candidate| edit_distance(found, candidate));
    match nearest {
        Some(best) => format!(
            "unknown {what} `{found}`; did you mean `{best}`? (valid: {})",
            expected.join(", ")
        ),
        None => format!("unknown {what} `{found}`: none are allowed here"),
    }
}

/// Levenshtein distance, for suggesting the key a typo meant.
pub(crate) fn edit_distance(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut row: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut diagonal = row[0];
        row[0] = i + 1;
        for (j, cb) in b.iter().enumerate() {
            let substitute = diagonal + usize::from(ca != *cb);
            diagonal = row[j + 1];
            row[j + 1] = substitute.min(row[j] + 1).min(row[j + 1] + 1);
        }
    }
    row[b.len()]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn edit_distance_counts_single_edits() {
        assert_eq!(edit_distance("kitten", "sitting"), 3);
        assert_eq!(edit_distance("", "abc"), 3);
        assert_eq!(edit_distance("same", "same"), 0);
    }
}
