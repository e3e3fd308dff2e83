//! The files a controller run reads: a parameter config over a preset, external noise and
//! a WieLeft/WieRight schedule. Errors name the file and line.

use std::path::Path;

use peristalsis_models::controller::{ControllerParams, Preset, WieSchedule};

use super::usage;
use crate::error::PipelineError;

/// The preset's parameters with the TOML file at `config` over them. Keys and types are
/// checked on the file's own text first, so an unknown key or a bad value names its line.
pub fn load_params(
    preset: Preset,
    config: Option<&Path>,
) -> Result<ControllerParams, PipelineError> {
    let base = preset.params();
    let Some(path) = config else {
        return Ok(base);
    };
    let text = std::fs::read_to_string(path)
        .map_err(|e| usage(format!("{}: cannot read the config: {e}", path.display())))?;
    let bad = |e: toml::de::Error| {
        usage(format!(
            "{}: invalid controller config: {}",
            path.display(),
            e.to_string().trim_end()
        ))
    };
    // Over the closed-loop defaults: catches unknown keys and wrong types with spans.
    toml::from_str::<ControllerParams>(&text).map_err(bad)?;
    let user: toml::Table = toml::from_str(&text).map_err(bad)?;
    let mut table = match toml::Value::try_from(&base) {
        Ok(toml::Value::Table(t)) => t,
        _ => return Err(usage("serialising the preset parameters failed")),
    };
    for (k, v) in user {
        table.insert(k, v);
    }
    toml::Value::Table(table)
        .try_into()
        .map_err(|e: toml::de::Error| bad(e))
}

/// Reads an external noise file (format of `--noise-file`), expecting at least `needed`
/// numbers.
pub fn read_noise_file(path: &Path, needed: usize) -> Result<Vec<f64>, PipelineError> {
    let text = std::fs::read_to_string(path).map_err(|e| {
        usage(format!(
            "{}: cannot read the noise file: {e}",
            path.display()
        ))
    })?;
    let mut out = Vec::with_capacity(needed);
    for (i, line) in text.lines().enumerate() {
        let line = line.split('#').next().unwrap_or("");
        for tok in line
            .split(|c: char| c.is_whitespace() || c == ',' || c == ';')
            .filter(|t| !t.is_empty())
        {
            match tok.parse::<f64>() {
                Ok(v) if v.is_finite() => out.push(v),
                _ => {
                    return Err(usage(format!(
                        "{}: line {}: `{tok}` is not a finite number (expected whitespace- or \
                         comma-separated standard normals)",
                        path.display(),
                        i + 1
                    )));
                }
            }
        }
    }
    if out.len() < needed {
        return Err(usage(format!(
            "{}: {} numbers, the run needs {needed} (steps x 6 x worm_length, step-major)",
            path.display(),
            out.len()
        )));
    }
    Ok(out)
}

/// Reads a `t,wie_left,wie_right` schedule.
pub fn read_schedule_file(path: &Path) -> Result<WieSchedule, PipelineError> {
    let text = std::fs::read_to_string(path).map_err(|e| {
        usage(format!(
            "{}: cannot read the schedule file: {e}",
            path.display()
        ))
    })?;
    let (mut time, mut left, mut right) = (Vec::new(), Vec::new(), Vec::new());
    for (i, raw) in text.lines().enumerate() {
        let line = raw.split('#').next().unwrap_or("").trim();
        if line.is_empty() {
            continue;
        }
        let cells: Vec<&str> = line.split([',', ';', '\t']).map(str::trim).collect();
        let nums: Option<Vec<f64>> = cells
            .iter()
            .map(|c| c.parse::<f64>().ok().filter(|v| v.is_finite()))
            .collect();
        match (nums, cells.len()) {
            (Some(v), 3) => {
                if let Some(&last) = time.last()
                    && v[0] <= last
                {
                    return Err(usage(format!(
                        "{}: line {}: t = {} does not increase (previous {last})",
                        path.display(),
                        i + 1,
                        v[0]
                    )));
                }
                time.push(v[0]);
                left.push(v[1]);
                right.push(v[2]);
            }
            (None, 3) if time.is_empty() && cells.iter().any(|c| c.parse::<f64>().is_err()) => {
                // A header line.
            }
            _ => {
                return Err(usage(format!(
                    "{}: line {}: `{}`: expected three numbers `t,wie_left,wie_right`",
                    path.display(),
                    i + 1,
                    raw.trim()
                )));
            }
        }
    }
    if time.is_empty() {
        return Err(usage(format!(
            "{}: no rows: expected lines `t,wie_left,wie_right`",
            path.display()
        )));
    }
    Ok(WieSchedule::Table {
        time,
        left,
        right,
        linear: false,
    })
}
