//! Stage 5, outputs of one trial: its folder (`tracks.parquet`, `derived.parquet`,
//! `fit.json`, `derived.json`, `summary.md`, `report.html`) and its Rerun recording, written
//! atomically.

use std::path::{Path, PathBuf};

use polars::prelude::*;

use crate::error::PipelineError;
use crate::output;
use crate::record::{self, RecordingInput};
use crate::trial::summary::metadata_markdown;
use crate::trial::{Analysis, AnalyzeOptions};

impl Analysis {
    /// Writes the Rerun recording of this analysis to `path` (atomically).
    pub fn write_recording(&self, path: &Path) -> Result<(), PipelineError> {
        self.write_recording_with(path, |_| Ok(()))
    }

    /// As [`write_recording`](Self::write_recording), with `extra` logging more entities
    /// into the same recording (`simulate` adds the simulated body under `/sim`).
    pub fn write_recording_with(
        &self,
        path: &Path,
        extra: impl FnOnce(&re_sdk::RecordingStream) -> Result<(), record::RecordError>,
    ) -> Result<(), PipelineError> {
        let d = &self.derived;
        let curves = self.head_curves();
        // One summary serves both text documents (it holds the fit rows too).
        let summary = self.summary();
        let fit_md = peristalsis_reports::fit_table_markdown(&summary.fits, summary.reference);
        let metadata_md = metadata_markdown(&summary);
        let input = RecordingInput {
            trial_id: self.trial_id(),
            time_s: &d.time_s,
            frame: &d.frame,
            markers: &d.markers,
            x_m: &d.x_m,
            y_m: &d.y_m,
            segment_strain: &d.segment_strain,
            marker_velocity_mps: &d.marker_velocity_mps,
            contact: &d.contact,
            gait_phase: &self.gait.phases,
            head_x_m: d.head_x_m(),
            head_velocity_mps: d.head_velocity_mps(),
            fitted: &curves,
            fit_table_markdown: &fit_md,
            metadata_markdown: &metadata_md,
            video: record::VideoLayer::of_trial(&self.trial),
        };
        record::write_rrd_with(path, &input, extra).map_err(|e| PipelineError::Output {
            path: path.to_path_buf(),
            message: e.to_string(),
        })
    }

    /// Writes `<out>/<trial>/{tracks.parquet, derived.parquet, cycles.parquet, fit.json,
    /// derived.json, summary.md, <trial>.rrd}`
    /// atomically: everything goes to a temporary folder that replaces the old one at the end.
    pub fn write(
        &self,
        out_dir: &Path,
        options: &AnalyzeOptions,
    ) -> Result<PathBuf, PipelineError> {
        self.write_with(out_dir, options, |_| Ok(()))
    }

    /// As [`write`](Self::write), with `extra` adding files to the trial folder before it is
    /// renamed into place.
    pub fn write_with(
        &self,
        out_dir: &Path,
        options: &AnalyzeOptions,
        extra: impl FnOnce(&Path) -> Result<(), PipelineError>,
    ) -> Result<PathBuf, PipelineError> {
        let trial_id = self.trial_id().to_string();
        let summary_md = peristalsis_reports::trial_markdown(&self.summary());
        output::write_trial_dir(out_dir, &trial_id, |dir| {
            let mut tracks = self
                .trial
                .tracks
                .to_dataframe()
                .map_err(|e| output::polars_err(dir, e))?;
            output::write_parquet(&dir.join("tracks.parquet"), &mut tracks)?;
            let mut derived = derived_frame(self).map_err(|e| output::polars_err(dir, e))?;
            output::write_parquet(&dir.join("derived.parquet"), &mut derived)?;
            let mut cycles =
                crate::trial::gait::cycles_frame(self).map_err(|e| output::polars_err(dir, e))?;
            output::write_parquet(&dir.join("cycles.parquet"), &mut cycles)?;
            let json = serde_json::to_string_pretty(&self.fit_json()).map_err(|e| {
                PipelineError::Output {
                    path: dir.join("fit.json"),
                    message: e.to_string(),
                }
            })?;
            output::write_file(&dir.join("fit.json"), json.as_bytes())?;
            let json = serde_json::to_string_pretty(&self.derived_json()).map_err(|e| {
                PipelineError::Output {
                    path: dir.join("derived.json"),
                    message: e.to_string(),
                }
            })?;
            output::write_file(&dir.join("derived.json"), json.as_bytes())?;
            output::write_file(&dir.join("summary.md"), summary_md.as_bytes())?;
            if options.write_rrd {
                self.write_recording(&dir.join(format!("{trial_id}.rrd")))?;
            }
            if options.write_report {
                let path = dir.join(crate::output::REPORT_FILE);
                let html = crate::trial::report::trial_html(self, &path)?;
                output::write_file(&path, html.as_bytes())?;
            }
            extra(dir)?;
            Ok(())
        })
    }
}

/// `derived.parquet`: one row per frame and marker (head to tail), with the marker's
/// velocity, local strain, contact and gait phase, and the segment from this marker to the
/// next one (null for the tail marker).
pub fn derived_frame(a: &Analysis) -> PolarsResult<DataFrame> {
    let d = &a.derived;
    let (nf, nm) = (d.n_frames(), d.markers.len());
    let n = nf * nm;
    let opt = |v: f64| v.is_finite().then_some(v);
    let mut frame = Vec::with_capacity(n);
    let mut time = Vec::with_capacity(n);
    let mut marker = Vec::with_capacity(n);
    let mut x = Vec::with_capacity(n);
    let mut y = Vec::with_capacity(n);
    let mut v = Vec::with_capacity(n);
    let mut strain = Vec::with_capacity(n);
    let mut contact = Vec::with_capacity(n);
    let mut phase = Vec::with_capacity(n);
    let mut seg_len = Vec::with_capacity(n);
    let mut seg_strain = Vec::with_capacity(n);
    let mut seg_rest = Vec::with_capacity(n);
    for f in 0..nf {
        for m in 0..nm {
            frame.push(d.frame[f]);
            time.push(d.time_s[f]);
            marker.push(d.markers[m].as_str());
            x.push(opt(d.x_m[m][f]));
            y.push(opt(d.y_m[m][f]));
            v.push(opt(d.marker_velocity_mps[m][f]));
            strain.push(opt(d.marker_strain[m][f]));
            contact.push(d.x_m[m][f].is_finite().then_some(d.contact[m][f]));
            phase.push(crate::trial::gait::phase_name(a, m, f));
            let seg = (m + 1 < nm).then_some(m);
            seg_len.push(seg.and_then(|s| opt(d.segment_length_m[s][f])));
            seg_strain.push(seg.and_then(|s| opt(d.segment_strain[s][f])));
            seg_rest.push(seg.map(|s| d.segment_rest_length_m[s]));
        }
    }
    let trial = vec![a.trial_id(); n];
    DataFrame::new(
        n,
        vec![
            Column::new("trial".into(), trial),
            Column::new("frame".into(), frame),
            Column::new("time_s".into(), time),
            Column::new("marker".into(), marker),
            Column::new("x_m".into(), x),
            Column::new("y_m".into(), y),
            Column::new("velocity_mps".into(), v),
            Column::new("local_strain".into(), strain),
            Column::new("contact".into(), contact),
            Column::new("phase".into(), phase),
            Column::new("segment_length_m".into(), seg_len),
            Column::new("segment_strain".into(), seg_strain),
            Column::new("segment_rest_length_m".into(), seg_rest),
        ],
    )
}
