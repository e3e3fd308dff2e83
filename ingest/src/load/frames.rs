//! Frame numbers and times of the rows.

use super::*;

/// The frame number of each row: the export's frame column, else the 0-based row.
pub(super) fn frame_numbers(raw: &WinAnalyzeExport, n: usize) -> Vec<u32> {
    match &raw.frame {
        Some(frames) => (0..n)
            .map(|i| {
                frames
                    .get(i)
                    .copied()
                    .unwrap_or_else(|| u32::try_from(i).unwrap_or(u32::MAX))
            })
            .collect(),
        None => (0..n)
            .map(|i| u32::try_from(i).unwrap_or(u32::MAX))
            .collect(),
    }
}

/// Frame times from 0 s: the export's time column (a warning when its step disagrees with
/// the frame rate), else frames over the sidecar's or the file's frame rate (an error when
/// there is none); strictly increasing, or an error naming both lines.
pub(super) fn frame_times(
    raw: &WinAnalyzeExport,
    meta: &TrialMeta,
    frame: &[u32],
    source: &Path,
    meta_source: &Option<PathBuf>,
    warnings: &mut Vec<String>,
) -> Result<Vec<f64>, IngestError> {
    let n = frame.len();
    let file_rate = raw.dialect.metadata.frame_rate_hz();
    let rate = meta.frame_rate_hz.or(file_rate);
    if let (Some(given), Some(file)) = (meta.frame_rate_hz, file_rate)
        && given != file
    {
        warnings.push(format!(
            "the sidecar's frame_rate_hz = {given} overrides the export's frame rate {file} Hz"
        ));
    }
    let time_s: Vec<f64> = match &raw.time {
        Some(time) => {
            let seconds = time.seconds();
            let t0 = seconds.first().copied().unwrap_or(0.0);
            let time_s: Vec<f64> = (0..n)
                .map(|i| seconds.get(i).map_or(f64::NAN, |t| t - t0))
                .collect();
            if let Some(rate) = rate {
                let mut dts: Vec<f64> = time_s
                    .iter()
                    .zip(time_s.iter().skip(1))
                    .map(|(a, b)| b - a)
                    .collect();
                let mut frame_steps: Vec<f64> = frame
                    .iter()
                    .zip(frame.iter().skip(1))
                    .map(|(a, b)| f64::from(b.saturating_sub(*a)))
                    .collect();
                let frames_per_step = median(&mut frame_steps).unwrap_or(1.0);
                if let Some(dt) = median(&mut dts)
                    && (dt * rate / frames_per_step - 1.0).abs() > 0.01
                {
                    warnings.push(format!(
                        "the time column's median step {dt} s does not match the frame rate \
                         {rate} Hz; the time column is used"
                    ));
                }
            }
            time_s
        }
        None => {
            let Some(rate) = rate else {
                return Err(IngestError::MissingTime {
                    path: source.to_path_buf(),
                    header_line: raw.dialect.header_line,
                    sidecar: meta_source.clone(),
                });
            };
            let f0 = frame.first().copied().unwrap_or(0);
            frame
                .iter()
                .map(|&f| f64::from(f.saturating_sub(f0)) / rate)
                .collect()
        }
    };
    for (i, w) in time_s.windows(2).enumerate() {
        if let [a, b] = w
            && (b.is_nan() || a.is_nan() || b <= a)
        {
            let line = |r: usize| raw.row_lines.get(r).copied().unwrap_or(r + 1);
            return Err(IngestError::NotIncreasing {
                path: source.to_path_buf(),
                line: line(i + 1),
                column: 1,
                previous_line: line(i),
                what: "time",
                previous: format!("{a} s"),
                found: format!("{b} s"),
            });
        }
    }
    Ok(time_s)
}
