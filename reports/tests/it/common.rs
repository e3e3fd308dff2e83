//! Synthetic report inputs (second-prototype-like numbers) and a tiny HTML structure
//! extractor for the structure snapshots.

use std::collections::BTreeMap;
use std::f64::consts::TAU;

use peristalsis_reports::{
    BatchReport, BatchRow, ComparisonReport, ComparisonRun, ControllerReport, ControllerRun,
    ControllerSweep, Estimate, FitRow, FittedCurve, GaitBars, GaitSummary, SimulationReport,
    SourceKind, SummaryRow, ThesisReference, TrialReport, TrialSummary, WaveMeasures,
};

pub fn fit_row(variant: &str, q_strain: f64, q_slip: f64) -> FitRow {
    FitRow {
        variant: variant.into(),
        failure: None,
        q_strain: Some(Estimate {
            value: q_strain,
            std_error: Some(0.01),
            ci95: Some([q_strain - 0.03, q_strain + 0.03]),
        }),
        q_slip: Some(Estimate {
            value: q_slip,
            std_error: Some(0.02),
            ci95: Some([q_slip - 0.05, q_slip + 0.05]),
        }),
        eps_floor: (variant == "both_clip").then_some(Estimate {
            value: -0.05,
            std_error: Some(0.003),
            ci95: None,
        }),
        rmse_position_m: Some(0.0012),
        rmse_velocity_mps: 0.011,
        r2_position: Some(0.998),
        r2_velocity: 0.91,
        model_speed_mps: Some(0.07),
        iterations: 120,
        stance: None,
    }
}

pub fn summary(id: &str, n_frames: usize, markers: usize) -> TrialSummary {
    TrialSummary {
        trial_id: id.into(),
        source: format!("archive/{id}.csv"),
        metadata: vec![
            ("sidecar".into(), "trial.toml".into()),
            ("motor".into(), "54 rpm".into()),
        ],
        warnings: vec!["gap in `P3`: 0.2 s excluded".into()],
        n_frames,
        duration_s: n_frames as f64 / 100.0,
        markers: (1..=markers).map(|k| format!("P{k}")).collect(),
        mean_speed_mps: 0.0667,
        body_length_m: 0.3,
        body_lengths_per_min: 13.3,
        cycle_frequency_hz: 0.9,
        cycle_note: "strain spectrum".into(),
        cycle_time_s: 1.111,
        stride_length_m: 0.074,
        predicted_stride_m: 0.1,
        efficiency: 0.74,
        phase_lag_deg: (60.0, 60.0),
        slip_fraction: 0.04,
        rest_length_note: "from the sidecar".into(),
        fits: vec![
            fit_row("slip", 1.0, 0.3),
            fit_row("both", 0.54, 0.30),
            fit_row("both_clip", 0.55, 0.09),
        ],
        reference: ThesisReference::SecondPrototype,
        confidence: None,
        tracking: None,
        gait: Some(gait_summary(markers)),
    }
}

/// A gait of `markers` markers: 10 cycles each, duty 0.6, 30 mm strides, a wave of 6
/// markers per wavelength running head to tail.
pub fn gait_summary(markers: usize) -> GaitSummary {
    use peristalsis_reports::gait::{GaitCycle, GaitMeasures, GaitWave, MarkerGait, Spread};
    let s = |mean: f64, sd: f64, n: usize| Spread { mean, sd, n };
    let measures = |n: usize| GaitMeasures {
        duty_factor: s(0.6, 0.005, n),
        cycle_time_s: s(1.111, 0.008, n),
        stride_length_m: s(0.03, 0.0003, n),
        stance_slip_m: s(0.001, 0.0004, n),
        swing_speed_mps: s(0.07, 0.0015, n),
        slip_ratio: s(0.85, 0.002, n),
    };
    GaitSummary {
        settings: "A marker is anchored while its forward speed is below half its swing speed."
            .into(),
        complete_cycles: 10 * markers,
        partial_cycles: 2 * markers,
        overall: measures(10 * markers),
        predicted_stride_m: 0.197,
        fitted_q_slip: vec![("both".into(), 0.3)],
        wave: GaitWave {
            lag_s: s(0.185, 0.007, 10 * markers),
            wave_speed_mps: s(0.1487, 0.006, 10 * markers),
            wavelength_m: s(0.165, 0.007, 10 * markers),
            markers_per_wave: s(6.0, 0.24, 10 * markers),
            direction: "head to tail".into(),
            design_cycle_time_s: 1.111,
            design_lag_s: 0.185,
            design_wave_speed_mps: 0.1485,
            design_wavelength_m: 0.165,
            design_markers_per_wave: 6.0,
        },
        contact_agreement: 0.98,
        markers: (1..=markers)
            .map(|k| MarkerGait {
                marker: format!("P{k}"),
                threshold_mps: 0.037,
                complete_cycles: 10,
                partial_cycles: 2,
                measures: measures(10),
                contact_agreement: 0.98,
            })
            .collect(),
        cycles: (1..=markers)
            .flat_map(|k| {
                (0..10).map(move |j| GaitCycle {
                    marker: format!("P{k}"),
                    cycle: j,
                    start_s: 0.25 + j as f64 * 1.111,
                    cycle_time_s: 1.111,
                    duty_factor: 0.6,
                    stride_length_m: 0.03,
                    stance_slip_m: 0.001,
                    swing_speed_mps: 0.07,
                    slip_ratio: 0.85,
                })
            })
            .collect(),
        commands: None,
        transport: None,
    }
}

/// The stance bars of [`gait_summary`] over `n_frames` frames at 100 fps.
pub fn gait_bars(n_frames: usize, markers: usize) -> GaitBars {
    let end = n_frames as f64 / 100.0;
    GaitBars {
        markers: (1..=markers).map(|k| format!("P{k}")).collect(),
        stance_s: (0..markers)
            .map(|k| {
                (0..)
                    .map(|j| 0.25 + k as f64 * 0.185 + j as f64 * 1.111)
                    .take_while(|&t| t < end)
                    .map(|t| (t, (t + 0.667).min(end)))
                    .collect()
            })
            .collect(),
        unknown_s: vec![Vec::new(); markers],
        time_range_s: (0.0, end),
    }
}

/// A trial of `markers` markers over `n_frames` frames at 100 fps: a travelling strain wave
/// of 0.9 Hz, two waves over 12 actuators.
pub fn trial(id: &str, n_frames: usize, markers: usize) -> TrialReport {
    let time_s: Vec<f64> = (0..n_frames).map(|i| i as f64 / 100.0).collect();
    let phase = |k: usize, t: f64| TAU * 0.9 * t - TAU * 2.0 * k as f64 / 12.0;
    let x_m: Vec<Vec<f64>> = (0..markers)
        .map(|k| {
            time_s
                .iter()
                .map(|&t| 0.0667 * t + 0.01 * phase(k, t).sin() - 0.0275 * k as f64)
                .collect()
        })
        .collect();
    let segment_strain: Vec<Vec<f64>> = (0..markers.saturating_sub(1))
        .map(|k| time_s.iter().map(|&t| 0.2 * phase(k, t).cos()).collect())
        .collect();
    let contact: Vec<Vec<bool>> = (0..markers)
        .map(|k| time_s.iter().map(|&t| phase(k, t).cos() < -0.3).collect())
        .collect();
    let head_velocity_mps: Vec<f64> = time_s
        .iter()
        .map(|&t| 0.0667 + 0.01 * TAU * 0.9 * phase(0, t).cos())
        .collect();
    let fitted = ["slip", "both", "both_clip"]
        .iter()
        .enumerate()
        .map(|(i, v)| FittedCurve {
            variant: (*v).into(),
            head_x_m: x_m.first().map_or_else(Vec::new, |x| {
                x.iter().map(|x| x + 0.001 * i as f64).collect()
            }),
            head_velocity_mps: head_velocity_mps.iter().map(|v| v * 0.95).collect(),
        })
        .collect();
    TrialReport {
        summary: summary(id, n_frames, markers),
        measured_strain_velocity_mps: Some(head_velocity_mps.iter().map(|v| v * 1.05).collect()),
        time_s,
        x_m,
        segment_strain,
        contact,
        head_velocity_mps,
        fitted,
        tracking: None,
        gait_bars: Some(gait_bars(n_frames, markers)),
    }
}

pub fn simulation() -> SimulationReport {
    let trial = trial("sim-waves-1", 500, 12);
    let t = trial.time_s.clone();
    let length = |i: usize| -> Vec<f64> {
        t.iter()
            .map(|&t| 0.2 + 0.05 * (TAU * t - TAU * i as f64 / 12.0).sin())
            .collect()
    };
    SimulationReport {
        parameters: vec![
            ("segments".into(), "12".into()),
            ("actuator stiffness".into(), "640 N/m".into()),
        ],
        body: vec![
            ("total mass".into(), "0.19 kg".into()),
            ("feet".into(), "13".into()),
        ],
        actuator_length_m: (0..12).map(length).collect(),
        actuator_command_m: (0..12)
            .map(|i| length(i).iter().map(|v| v * 1.1).collect())
            .collect(),
        centre_of_mass_x_m: t.iter().map(|t| 0.05 * t).collect(),
        actuator_time_s: t,
        trial,
    }
}

pub fn batch_row(id: &str, q_strain: f64, q_slip: f64, speed_mps: f64) -> BatchRow {
    let mut fits = BTreeMap::new();
    for (v, qs) in [("both", q_strain), ("both_clip", q_strain + 0.02)] {
        let mut m = BTreeMap::new();
        m.insert("q_strain".to_string(), Some(qs));
        m.insert("q_strain_se".to_string(), Some(0.01));
        m.insert("q_slip".to_string(), Some(q_slip));
        m.insert("q_slip_se".to_string(), Some(0.01));
        m.insert("eps_floor".to_string(), (v == "both_clip").then_some(-0.05));
        m.insert("rmse_position_m".to_string(), Some(0.0015));
        m.insert("rmse_velocity_mps".to_string(), Some(0.012));
        fits.insert(v.to_string(), m);
    }
    BatchRow {
        summary: SummaryRow {
            id: id.into(),
            source: format!("archive/{id}.csv"),
            status: "ok".into(),
            error: None,
            frames: Some(1200),
            duration_s: Some(12.0),
            speed_mps: Some(speed_mps),
            body_lengths_per_min: Some(speed_mps * 60.0 / 0.3),
            efficiency: Some(0.7),
            fits,
            gait: BTreeMap::from([
                ("gait_duty_factor_mean".to_string(), Some(0.6)),
                ("gait_stride_length_m_mean".to_string(), Some(0.03)),
            ]),
            warnings: String::new(),
        },
        report_href: Some(format!("{id}/report.html")),
    }
}

pub fn failed_row(id: &str, error: &str) -> BatchRow {
    BatchRow {
        summary: SummaryRow {
            id: id.into(),
            source: format!("archive/{id}.csv"),
            status: "failed".into(),
            error: Some(error.into()),
            ..SummaryRow::default()
        },
        report_href: None,
    }
}

pub fn batch() -> BatchReport {
    BatchReport {
        title: "archive".into(),
        rows: vec![
            batch_row("run-03", 0.52, 0.28, 0.065),
            batch_row("run-01", 0.54, 0.30, 0.067),
            failed_row("run-02", "row 14: 3 columns, header has 7"),
            batch_row("run-04", 0.57, 0.33, 0.061),
        ],
    }
}

fn run(id: &str, kind: SourceKind, speed: f64, cycle: f64) -> ComparisonRun {
    let time_s: Vec<f64> = (0..400).map(|i| i as f64 / 50.0).collect();
    ComparisonRun {
        id: id.into(),
        kind,
        parameters: format!("{} run", kind.name()),
        mean_speed_mps: speed,
        body_lengths_per_min: speed * 200.0,
        cycle_time_s: cycle,
        stride_length_m: speed * cycle,
        efficiency: 0.7,
        slip_fraction: 0.05,
        mean_activation_percent: (kind == SourceKind::Controller).then_some(31.0),
        fits: if kind == SourceKind::Controller {
            Vec::new()
        } else {
            vec![fit_row("both", 0.5, 0.3), fit_row("both_clip", 0.55, 0.1)]
        },
        head_x_m: time_s
            .iter()
            .map(|t| 1.0 + speed * t + 0.005 * (TAU * t / cycle).sin())
            .collect(),
        head_velocity_mps: time_s
            .iter()
            .map(|t| speed + 0.005 * TAU / cycle * (TAU * t / cycle).cos())
            .collect(),
        time_s,
        gait: BTreeMap::from([
            ("gait_complete_cycles".to_string(), Some(40.0)),
            ("gait_duty_factor_mean".to_string(), Some(0.6)),
            ("gait_duty_factor_sd".to_string(), Some(0.01)),
            ("gait_stride_length_m_mean".to_string(), Some(speed * cycle)),
        ]),
        gait_direction: Some("head_to_tail".into()),
        report_href: Some(format!("../{id}/report.html")),
    }
}

pub fn comparison() -> ComparisonReport {
    ComparisonReport {
        title: "Thesis comparison".into(),
        runs: vec![
            run("p2-trial", SourceKind::Trial, 0.0667, 1.11),
            run("sim-1-wave", SourceKind::Simulation, 0.05, 1.0),
            run("closed-loop", SourceKind::Controller, 0.02, 2.0),
        ],
    }
}

/// A travelling wave over 150 elements and `steps` steps, 1.5 waves on the body.
pub fn controller_run(steps: usize) -> ControllerRun {
    let time_s: Vec<f64> = (0..steps).map(|i| i as f64).collect();
    let wave = |offset: f64| -> Vec<Vec<f64>> {
        (0..150)
            .map(|e| {
                time_s
                    .iter()
                    .map(|&t| {
                        (0.5 + 0.6 * (TAU * (t / 120.0 - 1.5 * e as f64 / 150.0) + offset).sin())
                            .clamp(-0.1, 1.0)
                    })
                    .collect()
            })
            .collect()
    };
    ControllerRun {
        e_long: wave(0.0),
        e_circ: wave(std::f64::consts::PI),
        speed_mps: time_s
            .iter()
            .map(|t| 0.01 + 0.002 * (t / 100.0).sin())
            .collect(),
        mean_activation_percent: time_s.iter().map(|t| 30.0 + (t / 300.0).cos()).collect(),
        wave: Some(WaveMeasures {
            temporal_frequency_hz: 1.0 / 120.0,
            spatial_frequency_per_body: 1.5,
            wave_speed_body_lengths_per_s: 1.0 / 180.0,
        }),
        time_s,
    }
}

pub fn sweep(n: usize) -> ControllerSweep {
    let w: Vec<f64> = (0..n)
        .map(|i| 1.0 + 9.0 * i as f64 / (n - 1) as f64)
        .collect();
    ControllerSweep {
        temporal_frequency_hz: w
            .iter()
            .map(|l| w.iter().map(|r| 0.002 * (r - l)).collect())
            .collect(),
        spatial_frequency_per_body: w
            .iter()
            .map(|l| w.iter().map(|r| 0.1 * (l + r)).collect())
            .collect(),
        wie_left: w.clone(),
        wie_right: w,
    }
}

pub fn controller() -> ControllerReport {
    ControllerReport {
        title: "closed-loop".into(),
        parameters: vec![
            ("WieLeft".into(), "1.5".into()),
            ("WieRight".into(), "8".into()),
        ],
        warnings: Vec::new(),
        run: Some(controller_run(1800)),
        sweep: Some(sweep(8)),
    }
}

/// Decodes the few entities the templates produce.
pub fn unescape(s: &str) -> String {
    s.replace("&lt;", "<")
        .replace("&gt;", ">")
        .replace("&quot;", "\"")
        .replace("&#x27;", "'")
        .replace("&#x2f;", "/")
        .replace("&#39;", "'")
        .replace("&amp;", "&")
}

/// One start tag: name and attributes.
#[derive(Debug, Clone)]
pub struct Tag {
    pub name: String,
    pub attrs: Vec<(String, String)>,
    pub self_closing: bool,
    pub closing: bool,
    /// Byte offset of `<`.
    pub at: usize,
    /// Byte offset after `>`.
    pub end: usize,
}

impl Tag {
    pub fn attr(&self, name: &str) -> Option<&str> {
        self.attrs
            .iter()
            .find(|(k, _)| k == name)
            .map(|(_, v)| v.as_str())
    }
}

/// All tags of `html` in order (no comments, no CDATA: the reports have none). Text inside
/// `<style>` is skipped.
pub fn tags(html: &str) -> Vec<Tag> {
    let mut out = Vec::new();
    let mut i = 0;
    while let Some(off) = html[i..].find('<') {
        let at = i + off;
        let Some(close) = html[at..].find('>') else {
            break;
        };
        let end = at + close + 1;
        let inner = &html[at + 1..end - 1];
        i = end;
        if inner.starts_with('!') {
            continue;
        }
        let closing = inner.starts_with('/');
        let inner = inner.trim_start_matches('/');
        let self_closing = inner.ends_with('/');
        let inner = inner.trim_end_matches('/');
        let name_end = inner
            .find(|c: char| c.is_whitespace())
            .unwrap_or(inner.len());
        let name = inner[..name_end].to_ascii_lowercase();
        let mut attrs = Vec::new();
        let mut rest = &inner[name_end..];
        loop {
            rest = rest.trim_start();
            let Some(eq) = rest.find('=') else { break };
            let key = rest[..eq].trim().to_string();
            let after = &rest[eq + 1..];
            if let Some(stripped) = after.strip_prefix('"') {
                let q = stripped.find('"').unwrap_or(stripped.len());
                attrs.push((key, unescape(&stripped[..q])));
                rest = &stripped[(q + 1).min(stripped.len())..];
            } else {
                let q = after.find(char::is_whitespace).unwrap_or(after.len());
                attrs.push((key, unescape(&after[..q])));
                rest = &after[q..];
            }
        }
        out.push(Tag {
            name,
            attrs,
            self_closing,
            closing,
            at,
            end,
        });
        if !closing && (out.last().map(|t| t.name.as_str()) == Some("style")) {
            if let Some(s) = html[i..].find("</style>") {
                i += s;
            }
        }
    }
    out
}

/// Text between a start tag and its end tag (tags stripped).
pub fn text_of(html: &str, tags: &[Tag], start: usize) -> String {
    let name = &tags[start].name;
    let mut depth = 0;
    for t in &tags[start + 1..] {
        if &t.name == name {
            if t.closing {
                if depth == 0 {
                    let inner = &html[tags[start].end..t.at];
                    return unescape(&strip_tags(inner))
                        .split_whitespace()
                        .collect::<Vec<_>>()
                        .join(" ");
                }
                depth -= 1;
            } else if !t.self_closing {
                depth += 1;
            }
        }
    }
    String::new()
}

fn strip_tags(s: &str) -> String {
    let mut out = String::new();
    let mut inside = false;
    for c in s.chars() {
        match c {
            '<' => inside = true,
            '>' => {
                inside = false;
                out.push(' ');
            }
            _ if !inside => out.push(c),
            _ => {}
        }
    }
    out
}

const VOID: [&str; 6] = ["meta", "br", "img", "input", "link", "hr"];

/// Checks that every non-void element is closed in order; returns the first problem.
pub fn check_balanced(html: &str) -> Result<(), String> {
    let mut stack: Vec<String> = Vec::new();
    for t in tags(html) {
        if t.self_closing || VOID.contains(&t.name.as_str()) {
            continue;
        }
        if t.closing {
            match stack.pop() {
                Some(open) if open == t.name => {}
                other => {
                    return Err(format!("</{}> at byte {} closes {:?}", t.name, t.at, other));
                }
            }
        } else {
            stack.push(t.name.clone());
        }
    }
    if stack.is_empty() {
        Ok(())
    } else {
        Err(format!("unclosed: {stack:?}"))
    }
}

/// The structure of a page, one line per item: title, headings, figures (kind and name,
/// with whether they hold an SVG), tables (id and headers), links.
pub fn structure(html: &str) -> String {
    let tags = tags(html);
    let mut out = Vec::new();
    for (i, t) in tags.iter().enumerate() {
        if t.closing {
            continue;
        }
        match t.name.as_str() {
            "title" | "h1" | "h2" | "h3" => {
                out.push(format!("{} {}", t.name, text_of(html, &tags, i)));
            }
            "figure" => {
                let svgs = tags[i + 1..]
                    .iter()
                    .take_while(|x| !(x.closing && x.name == "figure"))
                    .filter(|x| !x.closing && x.name == "svg")
                    .count();
                out.push(format!(
                    "figure {} {} svg={svgs}",
                    t.attr("class").unwrap_or(""),
                    t.attr("data-plot").unwrap_or("")
                ));
            }
            "table" => {
                let headers: Vec<String> = tags[i + 1..]
                    .iter()
                    .enumerate()
                    .take_while(|(_, x)| !(x.closing && x.name == "thead"))
                    .filter(|(_, x)| !x.closing && x.name == "th")
                    .map(|(j, _)| text_of(html, &tags, i + 1 + j))
                    .collect();
                out.push(format!(
                    "table {}: {}",
                    t.attr("id").unwrap_or(""),
                    headers.join(" | ")
                ));
            }
            "a" => out.push(format!("a {}", t.attr("href").unwrap_or(""))),
            _ => {}
        }
    }
    out.join("\n") + "\n"
}

/// The inner markup of the figure with `data-plot="name"`.
pub fn figure<'a>(html: &'a str, name: &str) -> Option<&'a str> {
    let key = format!("data-plot=\"{name}\"");
    let start = html.find(&key)?;
    let end = html[start..].find("</figure>")? + start;
    Some(&html[start..end])
}

/// Size of `needle` occurrences.
pub fn count(haystack: &str, needle: &str) -> usize {
    haystack.matches(needle).count()
}
