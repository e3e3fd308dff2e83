//! `peristalsis synth`: a synthetic trial from a known model (marker export, MCAP, video
//! or frames; sidecar and ground truth beside it).

use std::path::PathBuf;

use anyhow::Context as _;
use clap::{Args, ValueEnum};
use peristalsis_ingest::winanalyze::{
    LineEnding, NameStyle, Separator, Unit, UnitStyle, WriteOptions, write_winanalyze,
};
use peristalsis_ingest::{AxisSign, TrialMeta};

use crate::output::write_atomic;
use crate::synth::export::{ExportLayout, to_export};
use crate::synth::{SynthSpec, SynthTrial, generate};

/// Field separator on the command line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum SeparatorArg {
    /// `;`
    Semicolon,
    /// tab
    Tab,
    /// `,`
    Comma,
}

/// Length unit of the written export.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum UnitArg {
    /// Pixels (the sidecar gets `metres_per_unit` from `--px-per-m`).
    Px,
    /// Millimetres.
    Mm,
    /// Centimetres.
    Cm,
    /// Metres.
    M,
}

/// How point name and axis are joined in the header.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum NameStyleArg {
    /// `P1 X`
    Space,
    /// `P1_X`
    Underscore,
    /// `P1.X`
    Dot,
}

/// File format of a synthetic trial.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum SynthFormat {
    /// WINanalyze CSV plus a `<stem>.toml` sidecar.
    Csv,
    /// MCAP (`peristalsis.MarkerFrame`, zstd chunks) with the metadata inside as the
    /// `peristalsis.trial` record; no sidecar.
    Mcap,
    /// The trial filmed: H.264 MP4 (ffmpeg), plus the sidecar and `<stem>.centres.tsv`.
    Mp4,
    /// The trial filmed: MJPEG AVI (ffmpeg), plus the sidecar and `<stem>.centres.tsv`.
    Avi,
    /// The trial filmed as a folder of 8-bit PNG frames (`--out` names the folder).
    Png,
    /// The trial filmed as a folder of 16-bit TIFF frames (`--out` names the folder).
    Tiff,
}

impl SynthFormat {
    /// The video formats, rendered by [`crate::synth_video`].
    fn video(self) -> Option<crate::synth::video::VideoFormat> {
        use crate::synth::video::VideoFormat;
        match self {
            Self::Csv | Self::Mcap => None,
            Self::Mp4 => Some(VideoFormat::Mp4),
            Self::Avi => Some(VideoFormat::Avi),
            Self::Png => Some(VideoFormat::Png),
            Self::Tiff => Some(VideoFormat::Tiff),
        }
    }
}

/// `peristalsis synth`.
#[derive(Debug, Args)]
pub struct SynthArgs {
    /// Export to write (`.csv`, `.mcap`, `.mp4`, `.avi`, or a folder for `--format png`);
    /// the sidecar goes to `<stem>.toml` (not for MCAP), the ground truth and the command
    /// line to `<stem>.truth.json`, a video's true marker centres to `<stem>.centres.tsv`.
    #[arg(long)]
    pub out: PathBuf,
    /// File format (default: from the extension of `--out`: `.mcap`, `.mp4`, `.avi`, else
    /// CSV).
    #[arg(long, value_enum)]
    pub format: Option<SynthFormat>,
    /// Video frame width, pixels (video formats).
    #[arg(long, default_value_t = 960)]
    pub frame_width: usize,
    /// Video frame height, pixels (video formats).
    #[arg(long, default_value_t = 360)]
    pub frame_height: usize,
    /// Sidecar whose robot geometry and calibration the synthetic trial uses (default: the
    /// thesis' Table 1 robot). Its marker list, frame rate and calibration are ignored.
    #[arg(long, value_name = "TOML")]
    pub meta: Option<PathBuf>,
    /// Trial id written to the sidecar (default: the file stem).
    #[arg(long)]
    pub trial_id: Option<String>,
    /// Ground-truth strain efficiency Q_strain.
    #[arg(long, default_value_t = 0.54)]
    pub q_strain: f64,
    /// Ground-truth slip Q_slip.
    #[arg(long, default_value_t = 0.30)]
    pub q_slip: f64,
    /// Ground-truth strain clipping plane (omit for none).
    #[arg(long)]
    pub eps_floor: Option<f64>,
    /// Cam angle of the head actuator at t = 0, degrees.
    #[arg(long, default_value_t = 40.0)]
    pub cam_phase_deg: f64,
    /// Motor speed, rpm (sidecar `robot.motor_rpm`; overrides `--meta`).
    #[arg(long, default_value_t = 54.0)]
    pub rpm: f64,
    /// Number of markers (default: one per actuator, 12).
    #[arg(long)]
    pub markers: Option<usize>,
    /// Tracking noise, 1 sigma on x and y, millimetres.
    #[arg(long, default_value_t = 0.5)]
    pub noise_mm: f64,
    /// Autocorrelated tracking noise: AR(1) with this lag-one correlation per frame, in
    /// [0, 1), keeping the marginal sigma of `--noise-mm` (0: white noise).
    #[arg(long, value_name = "RHO", default_value_t = 0.0, value_parser = parse_rho)]
    pub noise_ar1: f64,
    /// Frame rate, Hz.
    #[arg(long, default_value_t = 100.0)]
    pub fps: f64,
    /// Duration, s.
    #[arg(long, default_value_t = 20.0)]
    pub duration_s: f64,
    /// Number of dropouts (runs of missing samples on random markers).
    #[arg(long, default_value_t = 0)]
    pub dropouts: usize,
    /// Length of each dropout, frames.
    #[arg(long, default_value_t = 5)]
    pub dropout_frames: usize,
    /// Random seed.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Field separator.
    #[arg(long, value_enum, default_value = "semicolon")]
    pub separator: SeparatorArg,
    /// Write numbers with a decimal comma (not with `--separator comma`).
    #[arg(long)]
    pub decimal_comma: bool,
    /// Length unit of the export.
    #[arg(long, value_enum, default_value = "mm")]
    pub unit: UnitArg,
    /// Pixels per metre for `--unit px`.
    #[arg(long, default_value_t = 1000.0)]
    pub px_per_m: f64,
    /// Units in a row under the header instead of brackets.
    #[arg(long)]
    pub unit_row: bool,
    /// Header name style.
    #[arg(long, value_enum, default_value = "space")]
    pub name_style: NameStyleArg,
    /// Frame column only (no time column); the frame rate goes to a `Frame rate:` line.
    #[arg(long)]
    pub no_time: bool,
    /// Start with a UTF-8 byte-order mark.
    #[arg(long)]
    pub bom: bool,
    /// CRLF line endings.
    #[arg(long)]
    pub crlf: bool,
    /// Leave `robot.segment_rest_length_m` out of the sidecar, so `analyze` uses its
    /// default, the design spacing (by default the sidecar records the true spacing).
    #[arg(long)]
    pub estimate_rest_length: bool,
    /// Flip x so the robot travels toward -x in the file (sidecar keeps `x_sign = "auto"`).
    #[arg(long)]
    pub reverse_x: bool,
    /// Generate a stance/swing gait with a known duty factor, stride, slip and body wave
    /// instead of the continuum model (which `--q-strain`, `--q-slip`, `--eps-floor` and
    /// `--cam-phase-deg` describe); the cycle is `60 / --rpm` s, neighbouring markers anchor
    /// `n_waves / n_actuators` of a cycle apart. With `--format mcap` the file also carries
    /// actuator commands and power on the topics its record names.
    #[arg(long, conflicts_with_all = ["q_strain", "q_slip", "eps_floor", "cam_phase_deg"])]
    pub stance_swing: bool,
    /// Stance time over cycle time, in (0, 1) [default: 0.6; --stance-swing].
    #[arg(long, requires = "stance_swing")]
    pub duty_factor: Option<f64>,
    /// Advance per cycle, millimetres [default: 30; --stance-swing].
    #[arg(long, requires = "stance_swing")]
    pub stride_mm: Option<f64>,
    /// Backward slide of each anchored marker per stance, millimetres [default: 1;
    /// --stance-swing].
    #[arg(long, requires = "stance_swing")]
    pub stance_slip_mm: Option<f64>,
    /// Duration of each speed-up and slow-down, centred on the change, s [default: 0.06;
    /// --stance-swing].
    #[arg(long, requires = "stance_swing")]
    pub ramp_s: Option<f64>,
    /// Height of a foot in swing, millimetres [default: 10; --stance-swing].
    #[arg(long, requires = "stance_swing")]
    pub lift_mm: Option<f64>,
    /// The head's first stance onset, s [default: 0.25; --stance-swing].
    #[arg(long, requires = "stance_swing")]
    pub first_onset_s: Option<f64>,
    /// How long each anchoring lags its actuator's command, s [default: 0.05;
    /// --stance-swing with --format mcap].
    #[arg(long, requires = "stance_swing")]
    pub command_delay_s: Option<f64>,
    /// Mean power drawn, W [default: 4; --stance-swing with --format mcap].
    #[arg(long, requires = "stance_swing")]
    pub power_w: Option<f64>,
    /// The robot's mass, kg, written to the sidecar as `robot.mass_kg` (the cost of
    /// transport needs it).
    #[arg(long)]
    pub mass_kg: Option<f64>,
}

/// Runs `peristalsis synth`: the trial generated from the model, then written as a video
/// or frames folder, or as a marker export (CSV or MCAP) with its sidecar and truth.
pub fn run(args: &SynthArgs) -> anyhow::Result<()> {
    if args.decimal_comma && args.separator == SeparatorArg::Comma {
        return Err(crate::PipelineError::Usage(
            "--decimal-comma needs --separator semicolon or tab".into(),
        )
        .into());
    }
    let stem = args
        .out
        .file_stem()
        .and_then(|s| s.to_str())
        .unwrap_or("trial")
        .to_string();
    let format = output_format(args);
    let meta = synth_meta(args, &stem, format)?;
    let n_markers = args.markers.unwrap_or(meta.robot.n_actuators);
    let spec = synth_spec(args, &meta, n_markers);
    let trial = if args.stance_swing {
        let gait = stance_swing(args);
        crate::synth::gait::check(&gait, 60.0 / meta.robot.motor_rpm)
            .map_err(crate::PipelineError::Usage)?;
        if n_markers > meta.robot.n_actuators {
            return Err(crate::PipelineError::Usage(format!(
                "--markers {n_markers}: a stance/swing trial has one marker per actuator, at most {}",
                meta.robot.n_actuators
            ))
            .into());
        }
        crate::synth::gait::generate_stance_swing(&spec, &gait)
    } else {
        generate(&spec)
    };
    if let Some(video) = format.video() {
        if text_flags(args) || args.unit != UnitArg::Mm || args.no_time || args.reverse_x {
            return Err(crate::PipelineError::Usage(
                "--separator, --decimal-comma, --unit-row, --bom, --crlf, --name-style, --unit, \
                 --no-time and --reverse-x describe a marker export and do not apply to video \
                 formats"
                    .into(),
            )
            .into());
        }
        return write_video_trial(args, &trial, meta, video, &stem);
    }
    write_marker_trial(args, &trial, &meta, format, &stem)?;
    outln!(
        "wrote {} ({} frames, {} markers)",
        args.out.display(),
        trial.time_s.len(),
        n_markers
    );
    Ok(())
}

/// The sidecar of the synthetic trial: `--meta` (markers, actuators, rate and calibration
/// left to synth) or Table 1, with the flags' rpm, id, time column, unit scale and the
/// design rest length unless `--estimate-rest-length`; the mass, and for a stance/swing
/// MCAP the topics of its commands and power.
fn synth_meta(args: &SynthArgs, stem: &str, format: SynthFormat) -> anyhow::Result<TrialMeta> {
    let mut meta = match &args.meta {
        Some(path) => {
            let mut m = TrialMeta::from_file(path)?;
            m.markers = None;
            m.marker_actuators = None;
            m.frame_rate_hz = None;
            // The export's units and axes are synth's own choice (flags below).
            m.calibration = peristalsis_ingest::Calibration::default();
            m
        }
        None => TrialMeta::default(),
    };
    meta.robot.motor_rpm = args.rpm;
    meta.trial_id = Some(args.trial_id.clone().unwrap_or_else(|| stem.to_owned()));
    if args.no_time {
        meta.frame_rate_hz = None;
    }
    if args.unit == UnitArg::Px {
        meta.calibration.metres_per_unit = Some(1.0 / args.px_per_m);
    }
    meta.calibration.x_sign = AxisSign::Auto;
    if !args.estimate_rest_length {
        meta.robot.segment_rest_length_m =
            Some(meta.robot.rest_length_m / meta.robot.n_actuators as f64);
    }
    if args.mass_kg.is_some() {
        meta.robot.mass_kg = args.mass_kg;
    }
    if args.stance_swing && format == SynthFormat::Mcap {
        use peristalsis_ingest::mcap_io::signals::{COMMAND_TOPIC, POWER_TOPIC};
        meta.gait.command_topic = Some(COMMAND_TOPIC.to_owned());
        meta.gait.power_topic = Some(POWER_TOPIC.to_owned());
    }
    meta.validate(&args.out)
        .context("synthetic trial settings")?;
    Ok(meta)
}

/// The model and noise the trial is generated from.
fn synth_spec(args: &SynthArgs, meta: &TrialMeta, n_markers: usize) -> SynthSpec {
    SynthSpec {
        meta: meta.clone(),
        q_strain: args.q_strain,
        q_slip: args.q_slip,
        eps_floor: args.eps_floor,
        cam_phase_rad: args.cam_phase_deg.to_radians(),
        noise_sigma_m: args.noise_mm * 1e-3,
        noise_ar1: args.noise_ar1,
        frame_rate_hz: args.fps,
        duration_s: args.duration_s,
        dropouts: args.dropouts,
        dropout_frames: args.dropout_frames,
        n_markers,
        start_x_m: 1.0,
        seed: args.seed,
    }
}

/// The stance/swing gait of the flags, defaults where a flag is not given.
fn stance_swing(args: &SynthArgs) -> crate::synth::gait::StanceSwing {
    let d = crate::synth::gait::StanceSwing::default();
    crate::synth::gait::StanceSwing {
        duty_factor: args.duty_factor.unwrap_or(d.duty_factor),
        stride_m: args.stride_mm.map_or(d.stride_m, |v| v * 1e-3),
        stance_slip_m: args.stance_slip_mm.map_or(d.stance_slip_m, |v| v * 1e-3),
        ramp_s: args.ramp_s.unwrap_or(d.ramp_s),
        lift_m: args.lift_mm.map_or(d.lift_m, |v| v * 1e-3),
        first_onset_s: args.first_onset_s.unwrap_or(d.first_onset_s),
        command_delay_s: args.command_delay_s.unwrap_or(d.command_delay_s),
        mean_power_w: args.power_w.unwrap_or(d.mean_power_w),
        mass_kg: args.mass_kg,
    }
}

/// `--format`, else the output's extension (`.mcap`, `.mp4`, `.avi`), else CSV.
fn output_format(args: &SynthArgs) -> SynthFormat {
    let extension = args
        .out
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    args.format.unwrap_or(match extension.as_deref() {
        Some("mcap") => SynthFormat::Mcap,
        Some("mp4") => SynthFormat::Mp4,
        Some("avi") => SynthFormat::Avi,
        _ => SynthFormat::Csv,
    })
}

/// Whether any flag describing CSV text differs from its default.
fn text_flags(args: &SynthArgs) -> bool {
    args.separator != SeparatorArg::Semicolon
        || args.decimal_comma
        || args.unit_row
        || args.bom
        || args.crlf
        || args.name_style != NameStyleArg::Space
}

/// The CSV text the flags describe.
fn write_options(args: &SynthArgs) -> WriteOptions {
    WriteOptions {
        separator: match args.separator {
            SeparatorArg::Semicolon => Separator::Semicolon,
            SeparatorArg::Tab => Separator::Tab,
            SeparatorArg::Comma => Separator::Comma,
        },
        decimal_comma: args.decimal_comma,
        bom: args.bom,
        line_ending: if args.crlf {
            LineEnding::CrLf
        } else {
            LineEnding::Lf
        },
        unit_style: if args.unit_row {
            UnitStyle::UnitRow
        } else {
            UnitStyle::Brackets
        },
        name_style: match args.name_style {
            NameStyleArg::Space => NameStyle::Space,
            NameStyleArg::Underscore => NameStyle::Underscore,
            NameStyleArg::Dot => NameStyle::Dot,
        },
        ..WriteOptions::default()
    }
}

/// The marker export's layout: unit, scale, axis sign and time column of the flags.
fn export_layout(args: &SynthArgs, stem: &str) -> ExportLayout {
    let (unit, per_metre) = match args.unit {
        UnitArg::Px => (Unit::Px, args.px_per_m),
        UnitArg::Mm => (Unit::Mm, 1000.0),
        UnitArg::Cm => (Unit::Cm, 100.0),
        UnitArg::M => (Unit::M, 1.0),
    };
    ExportLayout {
        unit,
        per_metre,
        x_sign: if args.reverse_x { -1.0 } else { 1.0 },
        with_time: !args.no_time,
        frame_rate_hz: args.fps,
        title: format!("WINanalyze export (synthetic) {stem}"),
    }
}

/// Writes the marker export (CSV with its sidecar, or MCAP with the sidecar as its trial
/// record) and `<stem>.truth.json`.
fn write_marker_trial(
    args: &SynthArgs,
    trial: &SynthTrial,
    meta: &TrialMeta,
    format: SynthFormat,
    stem: &str,
) -> anyhow::Result<()> {
    let export = to_export(trial, &export_layout(args, stem));
    let sidecar = toml::to_string_pretty(meta).context("serialising the sidecar")?;
    let command: Vec<String> = std::env::args().collect();
    let truth = serde_json::json!({
        "truth": trial.truth,
        "command": shell_words(&command),
    });
    match format {
        SynthFormat::Csv => {
            let bytes = write_winanalyze(&export, &write_options(args));
            write_atomic(&args.out, &bytes)?;
            write_atomic(&args.out.with_extension("toml"), sidecar.as_bytes())?;
        }
        SynthFormat::Mp4 | SynthFormat::Avi | SynthFormat::Png | SynthFormat::Tiff => {
            unreachable!("video formats are written by write_video_trial")
        }
        SynthFormat::Mcap => {
            if text_flags(args) {
                return Err(crate::PipelineError::Usage(
                    "--separator, --decimal-comma, --unit-row, --bom, --crlf and --name-style \
                     describe CSV text and do not apply to --format mcap"
                        .into(),
                )
                .into());
            }
            let table: toml::Table = toml::from_str(&sidecar).context("sidecar as a table")?;
            let record = peristalsis_ingest::mcap_io::toml_to_record(&table);
            peristalsis_ingest::mcap_io::write_mcap_file_with_signals(
                &args.out,
                &export,
                Some(&record),
                Some(args.fps),
                &peristalsis_ingest::McapWriteOptions::default(),
                &signal_topics(trial, meta),
            )?;
        }
    }
    write_atomic(
        &args.out.with_extension("truth.json"),
        serde_json::to_string_pretty(&truth)
            .context("serialising the truth")?
            .as_bytes(),
    )?;
    Ok(())
}

/// The command and power topics of a stance/swing trial, on the topics its sidecar names
/// (none for other trials).
fn signal_topics(
    trial: &SynthTrial,
    meta: &TrialMeta,
) -> Vec<peristalsis_ingest::mcap_io::SignalTopic> {
    use peristalsis_ingest::mcap_io::{SignalKind, SignalTopic};
    let (Some(signals), Some(command), Some(power)) = (
        &trial.signals,
        &meta.gait.command_topic,
        &meta.gait.power_topic,
    ) else {
        return Vec::new();
    };
    let rows = |i: usize| signals.command.iter().map(|c| c[i]).collect::<Vec<f64>>();
    vec![
        SignalTopic {
            topic: command.clone(),
            kind: SignalKind::Command,
            time_s: signals.time_s.clone(),
            values: (0..signals.time_s.len()).map(rows).collect(),
        },
        SignalTopic {
            topic: power.clone(),
            kind: SignalKind::Power,
            time_s: signals.time_s.clone(),
            values: signals.power_w.iter().map(|&p| vec![p]).collect(),
        },
    ]
}

/// The video formats of `synth`: frames rendered from the trial, the sidecar (scale,
/// tracking settings; frame rate only for image folders, videos carry theirs), the truth and
/// the true centres.
fn write_video_trial(
    args: &SynthArgs,
    trial: &SynthTrial,
    mut meta: TrialMeta,
    format: crate::synth::video::VideoFormat,
    stem: &str,
) -> anyhow::Result<()> {
    use crate::synth::video::{Camera, VideoFormat, centres_tsv, write_video};
    let render = peristalsis_ingest::video::RenderParams {
        width: args.frame_width,
        height: args.frame_height,
        ..Default::default()
    };
    if !(64..=8192).contains(&render.width) || !(32..=8192).contains(&render.height) {
        return Err(crate::PipelineError::Usage(
            "--frame-width must be 64 to 8192 and --frame-height 32 to 8192 pixels".into(),
        )
        .into());
    }
    let camera = Camera::framing(trial, render);
    // The fixed camera sees the whole run; a long or fast run squeezes the markers together
    // until neighbours touch, which no tracker separates.
    let spacing = camera.min_spacing_px(trial);
    if spacing < 1.4 * camera.render.marker_diameter_px {
        return Err(crate::PipelineError::Usage(format!(
            "the run does not fit the frame at a trackable scale: neighbouring markers come \
             {spacing:.1} px close (markers are {} px wide); shorten --duration-s, lower --rpm \
             or widen --frame-width",
            camera.render.marker_diameter_px
        ))
        .into());
    }
    meta.calibration.metres_per_unit = Some(1.0 / camera.px_per_m);
    meta.tracking.marker_diameter_px = camera.render.marker_diameter_px;
    meta.frame_rate_hz = matches!(format, VideoFormat::Png | VideoFormat::Tiff).then_some(args.fps);
    let centres = write_video(trial, &camera, format, &args.out, args.seed)?;
    // The [tracking] table in full, defaults too: the sidecar shows what there is to tune.
    let sidecar = format!(
        "{}\n[tracking]\n{}",
        toml::to_string_pretty(&meta).context("serialising the sidecar")?,
        toml::to_string_pretty(&meta.tracking).context("serialising [tracking]")?
    );
    let base = args.out.with_extension("");
    let beside = |ext: &str| PathBuf::from(format!("{}.{ext}", base.display()));
    write_atomic(&beside("toml"), sidecar.as_bytes())?;
    write_atomic(&beside("centres.tsv"), centres_tsv(&centres).as_bytes())?;
    let command: Vec<String> = std::env::args().collect();
    let truth = serde_json::json!({
        "truth": trial.truth,
        "camera": {
            "px_per_m": camera.px_per_m,
            "origin_m": [camera.origin_m.0, camera.origin_m.1],
            "width_px": camera.render.width,
            "height_px": camera.render.height,
            "marker_diameter_px": camera.render.marker_diameter_px,
            "exposure_share": camera.exposure_share,
            "noise_sigma": camera.render.noise_sigma,
        },
        "command": shell_words(&command),
    });
    write_atomic(
        &beside("truth.json"),
        serde_json::to_string_pretty(&truth)
            .context("serialising the truth")?
            .as_bytes(),
    )?;
    outln!(
        "wrote {} ({} frames of {} x {} px, {} markers; trial id {stem})",
        args.out.display(),
        trial.time_s.len(),
        camera.render.width,
        camera.render.height,
        trial.markers.len()
    );
    Ok(())
}

/// `--noise-ar1`: a correlation in [0, 1) (1 would be a random walk with no marginal sigma).
fn parse_rho(text: &str) -> Result<f64, String> {
    let rho: f64 = text
        .parse()
        .map_err(|_| format!("`{text}` is not a number"))?;
    if (0.0..1.0).contains(&rho) {
        Ok(rho)
    } else {
        Err(format!("{rho} is outside [0, 1)"))
    }
}

fn shell_words(args: &[String]) -> String {
    let mut out: Vec<String> = Vec::with_capacity(args.len());
    for (i, a) in args.iter().enumerate() {
        let a = if i == 0 {
            "peristalsis".to_string()
        } else {
            a.clone()
        };
        if a.chars()
            .all(|c| c.is_ascii_alphanumeric() || "-_./=:+".contains(c))
        {
            out.push(a);
        } else {
            out.push(format!("'{}'", a.replace('\'', "'\\''")));
        }
    }
    out.join(" ")
}
