//! `peristalsis convert`: WINanalyze CSV, MCAP and canonical tracks Parquet into each other.
//!
//! * CSV and MCAP carry the raw marker table in file units plus the trial metadata (the
//!   sidecar beside a CSV, the `peristalsis.trial` record inside an MCAP), so converting
//!   between them loses nothing: the calibrated tracks of the result equal those of the
//!   input (tested). Timestamps are integer nanoseconds in MCAP.
//! * Parquet is the canonical `tracks.parquet` table (metres, +x forward, head first).
//!   Converting to it applies the calibration; converting from it writes metres with an
//!   identity calibration and the marker order in the metadata, so the tracks read back
//!   unchanged.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use clap::ValueEnum;
use peristalsis_ingest::mcap_io::{self, toml_to_record};
use peristalsis_ingest::winanalyze::{
    Dialect, Metadata, PointTrack, Separator, TextFormat, TimeColumn, TimeUnit, Unit,
    WinAnalyzeExport, WriteOptions, write_winanalyze,
};
use peristalsis_ingest::{LoadOptions, McapWriteOptions, Tracks, TrialMeta, read_tracks_parquet};

use crate::error::PipelineError;
use crate::output::{self, write_atomic};

/// Output format of `convert`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Format {
    /// MCAP with `peristalsis.MarkerFrame` messages, chunks and a summary section.
    Mcap,
    /// WINanalyze CSV (semicolon, decimal point, units in brackets) plus a `.toml` sidecar.
    Csv,
    /// The canonical tracks table (`tracks.parquet`: metres, head first).
    Parquet,
}

impl Format {
    fn extension(self) -> &'static str {
        match self {
            Self::Mcap => "mcap",
            Self::Csv => "csv",
            Self::Parquet => "parquet",
        }
    }
}

/// One conversion: the input, the target and how to write it.
#[derive(Debug, Clone)]
pub struct Conversion {
    /// A marker export, MCAP recording, video or `tracks.parquet`.
    pub input: PathBuf,
    /// Target format.
    pub to: Format,
    /// Output file (None: the input's path with the new extension).
    pub out: Option<PathBuf>,
    /// Trial metadata of the input (None: the sidecar beside it).
    pub meta: Option<PathBuf>,
    /// MCAP chunking and compression.
    pub mcap: McapWriteOptions,
    /// Convert the messages of a damaged MCAP input before the damage.
    pub salvage: bool,
    /// Overwrite existing output files.
    pub force: bool,
}

/// What the input holds: the raw table (file units) and the metadata as a record.
struct Source {
    table: WinAnalyzeExport,
    /// Trial metadata in record form (dotted keys, TOML values).
    record: BTreeMap<String, String>,
    /// Trial id (for the record when none is set).
    trial_id: String,
}

fn input_kind(path: &Path) -> &'static str {
    if mcap_io::is_mcap_file(path) {
        "mcap"
    } else if path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("parquet"))
    {
        "parquet"
    } else {
        "csv"
    }
}

fn toml_record(path: &Path, text: &str) -> Result<BTreeMap<String, String>, PipelineError> {
    // Validate as a sidecar first so errors name the file and the key.
    TrialMeta::from_toml_str(text, path)?;
    let table: toml::Table = toml::from_str(text).map_err(|e| {
        PipelineError::Ingest(peristalsis_ingest::IngestError::Sidecar {
            path: path.to_path_buf(),
            message: e.to_string(),
        })
    })?;
    Ok(toml_to_record(&table))
}

/// The canonical tracks as a metre table with an identity calibration.
fn table_from_tracks(tracks: &Tracks) -> WinAnalyzeExport {
    WinAnalyzeExport::in_memory(
        Dialect::in_memory(
            TextFormat::default(),
            Separator::Semicolon,
            Some(Unit::M),
            Metadata::default(),
        ),
        Some(TimeColumn {
            unit: TimeUnit::S,
            values: tracks.time_s.clone(),
        }),
        Some(tracks.frame.clone()),
        tracks
            .markers
            .iter()
            .zip(tracks.x_m.iter().zip(&tracks.y_m))
            .map(|(name, (x, y))| {
                PointTrack::new(name.clone(), Some(Unit::M), x.clone(), y.clone())
            })
            .collect(),
    )
}

/// A source that is already calibrated (metres, +x forward, head first): its record drops
/// the keys that map file units to metres.
fn calibrated_source(tracks: Tracks, mut record: BTreeMap<String, String>) -> Source {
    for key in [
        "calibration.metres_per_unit",
        "calibration.origin_x",
        "calibration.origin_y",
        "calibration.scale_points_px",
        "calibration.scale_distance_m",
        "individual",
        "min_confidence",
    ] {
        record.remove(key);
    }
    record.insert("calibration.x_sign".into(), "\"+1\"".into());
    record.insert("calibration.y_sign".into(), "1.0".into());
    let names = toml::Value::Array(
        tracks
            .markers
            .iter()
            .map(|m| toml::Value::String(m.clone()))
            .collect(),
    );
    record.insert("markers".into(), names.to_string());
    Source {
        table: table_from_tracks(&tracks),
        record,
        trial_id: tracks.trial,
    }
}

fn read_source(job: &Conversion) -> Result<Source, PipelineError> {
    let input = &job.input;
    // Read once; each branch uses it as a layer, a record or both.
    let sidecar = peristalsis_ingest::read_sidecar(input, job.meta.as_deref())?;
    let sidecar_record = match &sidecar {
        Some((path, text)) => toml_record(path, text)?,
        None => BTreeMap::new(),
    };
    match input_kind(input) {
        "mcap" => {
            let (trial, raw) = peristalsis_ingest::load_mcap(
                input,
                Vec::new(),
                sidecar,
                &LoadOptions {
                    salvage: job.salvage,
                    ..Default::default()
                },
            )?;
            let mut record = raw.trial_record.clone().unwrap_or_default();
            record.extend(sidecar_record);
            Ok(Source {
                table: raw.table,
                record,
                trial_id: trial.tracks.trial,
            })
        }
        "parquet" => Ok(calibrated_source(
            read_tracks_parquet(input)?,
            sidecar_record,
        )),
        _ => {
            if peristalsis_ingest::video::is_video_input(input) {
                // Tracked first, as `analyze` does: what travels on is the calibrated robot.
                let trial = peristalsis_ingest::load_trial(input, job.meta.as_deref())?;
                return Ok(calibrated_source(trial.tracks, sidecar_record));
            }
            let table = peristalsis_ingest::read_winanalyze_file(input)?;
            if table.dialect.format != peristalsis_ingest::TextFormat::WinAnalyze {
                // A tracker's file (pixels, y down, several individuals, scores): what
                // travels on is the calibrated robot, as `analyze` sees it.
                let (meta, meta_source) =
                    peristalsis_ingest::resolve_meta(input, job.meta.as_deref())?;
                let trial =
                    peristalsis_ingest::trial_from_export(&table, input, meta, meta_source)?;
                return Ok(calibrated_source(trial.tracks, sidecar_record));
            }
            let meta = match &sidecar {
                Some((path, text)) => TrialMeta::from_toml_str(text, path)?,
                None => TrialMeta::default(),
            };
            let trial_id = meta.trial_id.unwrap_or_else(|| stem(input));
            Ok(Source {
                table,
                record: sidecar_record,
                trial_id,
            })
        }
    }
}

fn stem(path: &Path) -> String {
    path.file_stem()
        .map_or_else(|| "trial".to_owned(), |s| s.to_string_lossy().into_owned())
}

fn refuse_existing(path: &Path, force: bool) -> Result<(), PipelineError> {
    if path.exists() && !force {
        return Err(PipelineError::Usage(format!(
            "{}: exists; pass --force to overwrite",
            path.display()
        )));
    }
    Ok(())
}

/// Runs a conversion; returns the files written.
pub fn convert(job: &Conversion) -> Result<Vec<PathBuf>, PipelineError> {
    let out = output_path(job)?;
    let mut written = vec![out.clone()];
    match job.to {
        Format::Parquet => write_parquet_tracks(job, &out)?,
        Format::Mcap => write_mcap(job, &out)?,
        Format::Csv => written.extend(write_csv(job, &out)?),
    }
    Ok(written)
}

/// `--out`, else the input with the target's extension; never the input itself, never an
/// existing file without `--force`.
fn output_path(job: &Conversion) -> Result<PathBuf, PipelineError> {
    let out = job
        .out
        .clone()
        .unwrap_or_else(|| job.input.with_extension(job.to.extension()));
    let same = |a: &Path, b: &Path| match (a.canonicalize(), b.canonicalize()) {
        (Ok(a), Ok(b)) => a == b,
        _ => false,
    };
    if same(&out, &job.input) {
        return Err(PipelineError::Usage(format!(
            "{}: the output would overwrite the input; pass --out",
            out.display()
        )));
    }
    refuse_existing(&out, job.force)?;
    Ok(out)
}

/// The calibrated canonical table, written to a temporary file renamed onto `out`.
fn write_parquet_tracks(job: &Conversion, out: &Path) -> Result<(), PipelineError> {
    let tracks = if input_kind(&job.input) == "parquet" {
        read_tracks_parquet(&job.input)?
    } else {
        peristalsis_ingest::load_trial_with(
            &job.input,
            job.meta.as_deref(),
            &LoadOptions {
                salvage: job.salvage,
                ..Default::default()
            },
        )?
        .tracks
    };
    let mut df = tracks
        .to_dataframe()
        .map_err(|e| output::polars_err(out, e))?;
    let tmp = tempfile::NamedTempFile::new_in(parent(out)).map_err(|e| PipelineError::Output {
        path: out.to_path_buf(),
        message: e.to_string(),
    })?;
    output::write_parquet(tmp.path(), &mut df)?;
    output::set_public(tmp.path(), 0o644).map_err(|e| PipelineError::Output {
        path: out.to_path_buf(),
        message: e.to_string(),
    })?;
    tmp.persist(out).map_err(|e| PipelineError::Output {
        path: out.to_path_buf(),
        message: e.error.to_string(),
    })?;
    Ok(())
}

/// The raw table and the trial record as MCAP.
fn write_mcap(job: &Conversion, out: &Path) -> Result<(), PipelineError> {
    let source = read_source(job)?;
    let mut record = source.record;
    record
        .entry("trial_id".into())
        .or_insert_with(|| toml::Value::String(source.trial_id.clone()).to_string());
    peristalsis_ingest::write_mcap_file(out, &source.table, Some(&record), None, &job.mcap)?;
    Ok(())
}

/// The raw table as WINanalyze CSV, and the trial record as the sidecar beside it (returned
/// when written).
fn write_csv(job: &Conversion, out: &Path) -> Result<Option<PathBuf>, PipelineError> {
    let source = read_source(job)?;
    let sidecar = out.with_extension("toml");
    if !source.record.is_empty() {
        refuse_existing(&sidecar, job.force)?;
    }
    let bytes = write_winanalyze(&source.table, &WriteOptions::default());
    write_atomic(out, &bytes)?;
    if source.record.is_empty() {
        return Ok(None);
    }
    let text = mcap_io::record_to_toml(&source.record, &job.input)?;
    // Normalise dotted keys into tables, as a hand-written sidecar would be.
    let table: toml::Table = toml::from_str(&text).map_err(|e| {
        PipelineError::Usage(format!("{}: trial metadata: {e}", job.input.display()))
    })?;
    let pretty = toml::to_string_pretty(&table)
        .map_err(|e| PipelineError::Usage(format!("trial metadata: {e}")))?;
    write_atomic(&sidecar, pretty.as_bytes())?;
    Ok(Some(sidecar))
}

fn parent(path: &Path) -> PathBuf {
    path.parent()
        .filter(|p| !p.as_os_str().is_empty())
        .map_or_else(|| PathBuf::from("."), Path::to_path_buf)
}
