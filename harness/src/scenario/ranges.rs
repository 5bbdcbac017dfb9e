//! A scenario's numbers and their ranges. Each section's settings struct declares the
//! ranges of its own fields ([`policies::ranges::Ranged`], next to the fields); this
//! module visits the sections under their keys. A test checks that every number a
//! scenario holds has a range, so a new field cannot be forgotten.

use policies::ranges::{Fields, NumericField, Range};

use super::Scenario;

/// The range of the numeric field at dotted `path` in `s`, if it has one.
pub(super) fn range_of(s: &Scenario, path: &str) -> Option<Range> {
    part_fields(s)
        .into_iter()
        .chain(setting_fields(s))
        .find(|f| f.path == path)
        .map(|f| f.range)
}

/// The part's numbers: checked first, as everything else is judged against them.
pub(super) fn part_fields(s: &Scenario) -> Vec<NumericField> {
    let mut f = Fields::default();
    f.section("part", &s.part);
    f.into_fields()
}

/// Every other numeric field (the seeds excepted: any u64 is a seed).
pub(super) fn setting_fields(s: &Scenario) -> Vec<NumericField> {
    let mut f = Fields::default();
    f.count("trials", s.trials as usize, 1, 1_000_000);
    f.section("hole", &s.hole);
    f.section("success", &s.success);
    f.section("search", &s.search);
    f.section("direct", &s.direct);
    f.section("manifold_policy", &s.manifold_policy);
    f.section("manifold", &s.manifold);
    f.section("projection", &s.projection);
    f.section("physics", &s.physics);
    f.section("control", &s.control);
    f.section("pybullet", &s.pybullet);
    f.section("robot", &s.robot);
    f.section("controller", &s.controller);
    f.section("sensor", &s.sensor);
    f.section("log", &s.log);
    f.into_fields()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::tests::parse;

    /// Whether the range declared at `field` covers the number at `leaf`: the same path,
    /// an element of it (`field[i]`, `field[i][j]`), or, for a field that ends in an index
    /// (`base[i]`, `base[a..b]`), an element of `base` at that index or within that range.
    fn covers(field: &str, leaf: &str) -> bool {
        let only_indices = |rest: &str| {
            rest.is_empty()
                || (rest.starts_with('[')
                    && rest
                        .chars()
                        .all(|c| c.is_ascii_digit() || c == '[' || c == ']'))
        };
        if leaf.strip_prefix(field).is_some_and(only_indices) {
            return true;
        }
        let (Some(open), true) = (field.rfind('['), field.ends_with(']')) else {
            return false;
        };
        let (base, spec) = (&field[..open], &field[open + 1..field.len() - 1]);
        let Some(rest) = leaf.strip_prefix(base).and_then(|r| r.strip_prefix('[')) else {
            return false;
        };
        let Some((index, after)) = rest.split_once(']') else {
            return false;
        };
        let Ok(i) = index.parse::<usize>() else {
            return false;
        };
        let inside = match spec.split_once("..") {
            Some((a, b)) => (a.parse().unwrap_or(usize::MAX)..b.parse().unwrap_or(0)).contains(&i),
            None => spec.parse() == Ok(i),
        };
        inside && only_indices(after)
    }

    #[test]
    fn a_range_covers_its_elements_and_its_index_range_only() {
        assert!(covers("search.stiffness", "search.stiffness[3]"));
        assert!(covers("a.stiffness", "a.stiffness[1][4]"));
        assert!(!covers("search.speed", "search.speed_mm_s"));
        assert!(covers("physics.solimp[0..2]", "physics.solimp[1]"));
        assert!(!covers("physics.solimp[0..2]", "physics.solimp[2]"));
        assert!(covers("physics.solimp[2]", "physics.solimp[2]"));
        assert!(covers(
            "c.oscillation[1].frequency_hz",
            "c.oscillation[1].frequency_hz[2]"
        ));
        assert!(!covers(
            "c.oscillation[1].frequency_hz",
            "c.oscillation[0].frequency_hz[2]"
        ));
    }

    fn numeric_leaves(value: &serde_json::Value, path: String, out: &mut Vec<String>) {
        match value {
            serde_json::Value::Object(map) => {
                for (k, v) in map {
                    let sep = if path.is_empty() { "" } else { "." };
                    numeric_leaves(v, format!("{path}{sep}{k}"), out);
                }
            }
            serde_json::Value::Array(items) => {
                for (i, v) in items.iter().enumerate() {
                    numeric_leaves(v, format!("{path}[{i}]"), out);
                }
            }
            serde_json::Value::Number(_) => out.push(path),
            _ => {}
        }
    }

    #[test]
    fn every_number_a_scenario_holds_has_a_range() {
        // Every optional part section present, so its numbers are visited too.
        let s = parse(
            "name: t\npart:\n  kind: gear\n  clearance_mm: 0.3\n  block_mm: [60, 60]\n  \
             polygon: [[0, 0], [10, 0], [0, 10]]\n  cross: {}\n  gear: {}\n  extrusion: {}\n",
        );
        // The polygon and the other sections are refused by Part::build for a gear, not
        // by serde: the scenario itself parses.
        let s = s.unwrap();
        let mut leaves = Vec::new();
        numeric_leaves(
            &serde_json::to_value(&s).unwrap(),
            String::new(),
            &mut leaves,
        );
        let fields: Vec<String> = part_fields(&s)
            .into_iter()
            .chain(setting_fields(&s))
            .map(|f| f.path)
            .collect();
        let seeds = [
            "seed",
            "manifold.seed",
            "projection.mlp.seed",
            "projection.mlp_boundary.seed",
        ];
        let missing: Vec<&String> = leaves
            .iter()
            .filter(|leaf| !seeds.contains(&leaf.as_str()))
            .filter(|leaf| !fields.iter().any(|f| covers(f, leaf)))
            .collect();
        assert!(leaves.len() > 150, "{}", leaves.len());
        assert!(missing.is_empty(), "numbers without a range: {missing:?}");
    }

    #[test]
    fn the_defaults_lie_in_their_ranges() {
        let s = parse("name: t\npart: {kind: cross, clearance_mm: 0.1}\n").unwrap();
        for field in part_fields(&s).into_iter().chain(setting_fields(&s)) {
            for v in &field.values {
                assert!(field.range.holds(*v), "{} = {v}", field.path);
            }
        }
    }
}
