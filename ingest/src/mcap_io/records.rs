//! The metadata records: the `peristalsis.trial` record as TOML and back, the
//! `winanalyze.metadata` record as a WINanalyze header block and back.

use std::collections::BTreeMap;
use std::path::Path;

use crate::error::IngestError;
use crate::winanalyze::Metadata;

/// The trial record as TOML text: `key = value` per entry, values that are not TOML taken
/// as strings. Checked here so that an error names the record, not a temporary file.
pub fn record_to_toml(
    record: &BTreeMap<String, String>,
    path: &Path,
) -> Result<String, IngestError> {
    let mut text = String::new();
    for (key, value) in record {
        let valid_key = !key.is_empty()
            && key.split('.').all(|part| {
                !part.is_empty()
                    && part
                        .chars()
                        .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
            });
        if !valid_key {
            return Err(IngestError::McapTrialRecord {
                path: path.to_path_buf(),
                message: format!(
                    "key `{key}` is not a trial.toml key; expected dotted names such as \
                     `robot.n_actuators`"
                ),
            });
        }
        let line = format!("{key} = {value}\n");
        if toml::from_str::<toml::Table>(&line).is_ok() {
            text.push_str(&line);
        } else {
            let quoted = toml::Value::String(value.clone()).to_string();
            text.push_str(&format!("{key} = {quoted}\n"));
        }
    }
    toml::from_str::<toml::Table>(&text).map_err(|e| IngestError::McapTrialRecord {
        path: path.to_path_buf(),
        message: e.to_string(),
    })?;
    Ok(text)
}

/// Flattens a TOML table into the record form: dotted keys, TOML value text.
pub fn toml_to_record(table: &toml::Table) -> BTreeMap<String, String> {
    fn walk(prefix: &str, table: &toml::Table, out: &mut BTreeMap<String, String>) {
        for (k, v) in table {
            let key = if prefix.is_empty() {
                k.clone()
            } else {
                format!("{prefix}.{k}")
            };
            match v {
                toml::Value::Table(t) => walk(&key, t, out),
                other => {
                    out.insert(key, other.to_string());
                }
            }
        }
    }
    let mut out = BTreeMap::new();
    walk("", table, &mut out);
    out
}

/// The title and `Key: value` lines of a `winanalyze.metadata` record.
pub(super) fn metadata_from_record(record: &BTreeMap<String, String>) -> Metadata {
    let mut titles: BTreeMap<usize, String> = BTreeMap::new();
    let mut pairs: BTreeMap<usize, (String, String)> = BTreeMap::new();
    for (k, v) in record {
        let mut parts = k.split('.');
        match (parts.next(), parts.next(), parts.next()) {
            (Some("title"), Some(n), None) => {
                if let Ok(n) = n.parse() {
                    titles.insert(n, v.clone());
                }
            }
            (Some("pair"), Some(n), Some(which)) => {
                if let Ok(n) = n.parse::<usize>() {
                    let e = pairs.entry(n).or_default();
                    if which == "key" {
                        e.0 = v.clone();
                    } else if which == "value" {
                        e.1 = v.clone();
                    }
                }
            }
            _ => {}
        }
    }
    Metadata {
        title: titles.into_values().collect(),
        pairs: pairs.into_values().collect(),
    }
}

/// The `winanalyze.metadata` record of a header block (`title.<n>`, `pair.<n>.key` /
/// `pair.<n>.value`).
pub(super) fn metadata_to_record(meta: &Metadata) -> BTreeMap<String, String> {
    let mut out = BTreeMap::new();
    for (i, t) in meta.title.iter().enumerate() {
        out.insert(format!("title.{i:04}"), t.clone());
    }
    for (i, (k, v)) in meta.pairs.iter().enumerate() {
        out.insert(format!("pair.{i:04}.key"), k.clone());
        out.insert(format!("pair.{i:04}.value"), v.clone());
    }
    out
}
