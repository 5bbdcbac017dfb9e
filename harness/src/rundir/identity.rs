//! A run is one experiment: run.json records the resolved scenario it was started with
//! (every default and command-line override applied) and its SHA-256, and the harness
//! version. A resume whose scenario.yaml no longer resolves to the same scenario, or
//! whose harness version differs, is refused naming each key that differs: trials of two
//! settings in one results.jsonl would be one table of two experiments.

use std::collections::BTreeMap;

use serde_json::Value;
use sha2::Digest as _;

use crate::scenario::Scenario;

/// The resolved scenario as JSON (object keys sorted, so its text is canonical).
fn resolved(scenario: &Scenario) -> anyhow::Result<Value> {
    serde_json::to_value(scenario)
        .map_err(|e| anyhow::anyhow!("the scenario does not serialise as JSON: {e}"))
}

pub(crate) fn sha256_hex(bytes: &[u8]) -> String {
    sha2::Sha256::digest(bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

/// run.json's fields that pin the experiment: `scenario`, `scenario_sha256` and
/// `harness_version`.
pub fn fields(scenario: &Scenario) -> anyhow::Result<Vec<(&'static str, Value)>> {
    let value = resolved(scenario)?;
    let hash = sha256_hex(value.to_string().as_bytes());
    Ok(vec![
        ("scenario", value),
        ("scenario_sha256", Value::String(hash)),
        ("harness_version", Value::String(crate::VERSION.to_owned())),
    ])
}

/// Why a run directory cannot be resumed as the experiment it was started as.
#[derive(Debug, thiserror::Error)]
pub enum IdentityError {
    #[error(
        "{run_json}: the run was started with another scenario than its scenario.yaml now \
         gives ({changes}); a resumed run must be the same experiment, so restore those \
         values, or start a new run with the edited file"
    )]
    ScenarioChanged { run_json: String, changes: String },
    #[error(
        "{run_json}: its `scenario` no longer matches its `scenario_sha256`: run.json was \
         edited after the run started, so what the run was cannot be known; start a new run"
    )]
    RecordEdited { run_json: String },
    #[error(
        "{run_json}: the run was started by harness {recorded}, this is {current}: results \
         of two versions are not one experiment; resume it with harness {recorded}, or start \
         a new run"
    )]
    Version {
        run_json: String,
        recorded: String,
        current: String,
    },
}

/// Checks that `scenario` (as loaded from the run directory) is the experiment run.json
/// records. `Ok(false)` for a run.json written before these fields existed (nothing to
/// compare with).
pub fn check(
    run_json: &std::path::Path,
    info: &Value,
    scenario: &Scenario,
) -> Result<bool, IdentityError> {
    let name = run_json.display().to_string();
    let (Some(recorded), Some(hash)) = (info.get("scenario"), info["scenario_sha256"].as_str())
    else {
        return Ok(false);
    };
    if sha256_hex(recorded.to_string().as_bytes()) != hash {
        return Err(IdentityError::RecordEdited { run_json: name });
    }
    let recorded_version = info["harness_version"].as_str().unwrap_or("(none)");
    if recorded_version != crate::VERSION {
        return Err(IdentityError::Version {
            run_json: name,
            recorded: recorded_version.to_owned(),
            current: crate::VERSION.to_owned(),
        });
    }
    // An unserialisable scenario cannot have been recorded; compare it as null.
    let now = resolved(scenario).unwrap_or(Value::Null);
    let changes = differences(recorded, &now);
    if changes.is_empty() {
        return Ok(true);
    }
    Err(IdentityError::ScenarioChanged {
        run_json: name,
        changes: changes.join(", "),
    })
}

/// `key: old → new` for every leaf that differs (a key on one side only shows as absent).
fn differences(old: &Value, new: &Value) -> Vec<String> {
    let (mut before, mut after) = (BTreeMap::new(), BTreeMap::new());
    leaves("", old, &mut before);
    leaves("", new, &mut after);
    let keys: std::collections::BTreeSet<&String> = before.keys().chain(after.keys()).collect();
    keys.into_iter()
        .filter(|k| before.get(*k) != after.get(*k))
        .map(|k| {
            let show =
                |v: Option<&&Value>| v.map_or_else(|| "absent".to_owned(), |v| v.to_string());
            format!("`{k}`: {} → {}", show(before.get(k)), show(after.get(k)))
        })
        .collect()
}

/// Every non-object value under `value`, by its dotted key.
fn leaves<'a>(prefix: &str, value: &'a Value, out: &mut BTreeMap<String, &'a Value>) {
    match value {
        Value::Object(map) if !map.is_empty() => {
            for (key, child) in map {
                let path = if prefix.is_empty() {
                    key.clone()
                } else {
                    format!("{prefix}.{key}")
                };
                leaves(&path, child, out);
            }
        }
        _ => {
            out.insert(prefix.to_owned(), value);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scenario(text: &str) -> Scenario {
        Scenario::parse(text, std::path::Path::new("s.yaml")).unwrap()
    }

    fn info(s: &Scenario) -> Value {
        Value::Object(
            fields(s)
                .unwrap()
                .into_iter()
                .map(|(k, v)| (k.to_owned(), v))
                .collect(),
        )
    }

    #[test]
    fn an_edited_scenario_is_refused_naming_each_changed_key() {
        let base = "name: s\nseed: 3\ntrials: 4\npart: {kind: gear, clearance_mm: 0.3}\n";
        let started = scenario(base);
        let record = info(&started);
        let path = std::path::Path::new("runs/r/run.json");
        assert!(check(path, &record, &started).unwrap());
        // The copy the run directory keeps reads back as the same experiment.
        let copy = serde_saphyr::to_string(&started).unwrap();
        assert!(check(path, &record, &scenario(&copy)).unwrap());
        let edited =
            scenario("name: s\nseed: 4\ntrials: 2\npart: {kind: gear, clearance_mm: 0.5}\n");
        let err = check(path, &record, &edited).unwrap_err().to_string();
        for change in [
            "`seed`: 3 → 4",
            "`trials`: 4 → 2",
            "`part.clearance_mm`: 0.3 → 0.5",
        ] {
            assert!(err.contains(change), "{change} missing from: {err}");
        }
        assert!(err.starts_with("runs/r/run.json: "), "{err}");
    }

    #[test]
    fn an_edited_record_or_another_version_is_refused_and_an_old_record_is_not_checked() {
        let started = scenario("name: s\npart: {kind: gear, clearance_mm: 0.3}\n");
        let path = std::path::Path::new("run.json");
        let mut record = info(&started);
        record["scenario"]["seed"] = Value::from(99);
        assert!(matches!(
            check(path, &record, &started),
            Err(IdentityError::RecordEdited { .. })
        ));
        let mut record = info(&started);
        record["harness_version"] = Value::from("0.0.1");
        assert!(matches!(
            check(path, &record, &started),
            Err(IdentityError::Version { .. })
        ));
        assert!(!check(path, &serde_json::json!({"seed": 1}), &started).unwrap());
    }
}
