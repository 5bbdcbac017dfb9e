//! The YAML library's errors as the user needs them: file, line and column, and for an
//! unknown key or value the nearest valid one (Levenshtein distance).

use std::path::Path;

use super::ScenarioError;

pub(super) fn parse_error(error: &serde_saphyr::Error, path: &Path) -> ScenarioError {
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
            parse_unknown_field(&text).unwrap_or_else(|| plain_message(&text))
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
const MOVED_KEYS: [(&str, &str, &str); 7] = [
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
