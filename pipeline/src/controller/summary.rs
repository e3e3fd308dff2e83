//! What a controller run says for people: the key parameters, `summary.md` and the
//! report's data.

use peristalsis_models::controller::{
    BodyKinematics, ControllerParams, ControllerRun, StateArray, WaveMeasures,
};
use serde_json::Value;

use super::{METRES_PER_UNIT, SECONDS_PER_STEP};

pub(crate) fn key_parameters(p: &ControllerParams) -> Vec<(String, String)> {
    let mut v: Vec<(String, String)> = vec![
        (
            "worm_length / circumcision".into(),
            format!("{} / {}", p.worm_length, p.circumcision),
        ),
        (
            "wie_left / wie_right".into(),
            format!("{} / {}", p.wie_left, p.wie_right),
        ),
        (
            "wee_long / wee_hoop".into(),
            format!("{} / {}", p.wee_long, p.wee_hoop),
        ),
        (
            "we_lml / lml_offset".into(),
            format!("{} / {}", p.we_lml, p.lml_offset),
        ),
        (
            "wei / wie_cross / wii".into(),
            format!("{} / {} / {}", p.wei, p.wie_cross, p.wii),
        ),
        (
            "sense_strength / cpg_strength".into(),
            format!("{} / {}", p.sense_strength, p.cpg_strength),
        ),
        (
            "dec_start / dec_center / dec_min".into(),
            format!("{} / {} / {}", p.dec_start, p.dec_center, p.dec_min),
        ),
        (
            "alpha / tau / dt".into(),
            format!("{} / {} / {}", p.alpha, p.tau, p.dt),
        ),
        ("noise ne / ni".into(), format!("{} / {}", p.ne, p.ni)),
    ];
    v.push(("blend".into(), short_debug(&p.blend)));
    v.push(("wie_schedule".into(), short_debug(&p.wie_schedule)));
    v.push(("tube".into(), short_debug(&p.tube)));
    v
}

/// A single-line `Debug` text, long data (per-element profiles, tables) cut.
fn short_debug<T: std::fmt::Debug>(x: &T) -> String {
    let s = format!("{x:?}");
    if s.chars().count() > 120 {
        let cut: String = s.chars().take(117).collect();
        format!("{cut}...")
    } else {
        s
    }
}

#[allow(clippy::too_many_arguments)]
pub(crate) fn run_summary_markdown(
    id: &str,
    preset: &str,
    p: &ControllerParams,
    run: &ControllerRun,
    wave: Option<&WaveMeasures>,
    speed_mps: f64,
    activation_pct: f64,
    json: &Value,
    warnings: &[String],
) -> String {
    let mut s = format!("# Controller run {id}\n\n");
    s.push_str(&format!(
        "Wilson-Cowan soft-body controller (ch. 8, 10, appendix), preset `{preset}`, {} steps of \
         {} elements. Scale: 1 element unit = {} mm, 1 step = {} ms (132 body elements at rest \
         length {} = 0.33 m).\n\n## Parameters\n\n",
        run.steps,
        run.n_elements,
        METRES_PER_UNIT * 1e3,
        SECONDS_PER_STEP * 1e3,
        p.rest_length
    ));
    s.push_str("| parameter | value |\n|---|---|\n");
    for (k, v) in key_parameters(p) {
        s.push_str(&format!("| {k} | `{}` |\n", v.replace('|', "\\|")));
    }
    s.push_str(&format!(
        "| noise | `{}` |\n\n## Measures\n\n| measure | value |\n|---|---|\n",
        json["noise"]
    ));
    s.push_str(&format!(
        "| mean speed (no slip at the widest point) | {speed_mps:.5} m/s |\n| mean activation \
         (E_long + E_circ, body elements) | {activation_pct:.2} % |\n"
    ));
    match wave {
        Some(w) => s.push_str(&format!(
            "| temporal frequency (+ head to tail) | {:+.5} cycles/step = {:+.3} Hz |\n| \
             spatial frequency | {:.3} waves/body length |\n| wave speed | {:+.5} body \
             lengths/step = {:+.3} body lengths/s |\n",
            w.temporal_frequency,
            w.temporal_frequency / SECONDS_PER_STEP,
            w.spatial_frequency,
            w.wave_speed,
            w.wave_speed / SECONDS_PER_STEP
        )),
        None => s.push_str("| wave measures | not available |\n"),
    }
    if let Some(w) = json.get("tube_windows").filter(|w| !w.is_null()) {
        let f = |k: &str, m: &str| w[k][m].as_f64().unwrap_or(f64::NAN);
        s.push_str(&format!(
            "| activation before / in the tube | {:.2} % / {:.2} % |\n| speed before / in the \
             tube | {:.5} / {:.5} m/s |\n",
            f("before_tube", "mean_activation_pct"),
            f("in_tube", "mean_activation_pct"),
            f("before_tube", "mean_speed_mps"),
            f("in_tube", "mean_speed_mps"),
        ));
    }
    s.push_str("\n## Thesis claims\n\n| claim (thesis) | this run |\n|---|---|\n");
    let (wl, wr) = (p.wie_left, p.wie_right);
    let direction = match wave {
        Some(w) if w.temporal_frequency > 0.0 => "head to tail",
        Some(w) if w.temporal_frequency < 0.0 => "tail to head",
        Some(_) => "static",
        None => "not measured",
    };
    let expected = if wl < wr {
        "head to tail (weaker WieLeft, toward the tail)"
    } else if wl > wr {
        "tail to head (weaker WieRight, toward the head)"
    } else {
        "static (equal inhibition)"
    };
    s.push_str(&format!(
        "| waves travel toward the weaker inhibition; equal inhibition gives a static wave \
         (Fig. 38, 39) | WieLeft {wl}, WieRight {wr}: expected {expected}, measured {direction} \
         |\n| the sum of the weights raises the spatial frequency (Fig. 39) | sum {}: {} \
         waves/body (compare runs or `controller sweep`) |\n",
        wl + wr,
        wave.map_or("-".into(), |w| format!("{:.3}", w.spatial_frequency))
    ));
    s.push_str(
        "| in the narrowing tube the closed loop lowers its mean activation relative to the \
         open loop, with little speed loss (Fig. 41, 42) | compare `run.json` of the \
         `--tube` runs of both presets (docs/science/controller.md) |\n",
    );
    if !warnings.is_empty() {
        s.push_str("\n## Warnings\n\n");
        for w in warnings {
            s.push_str(&format!("- {w}\n"));
        }
    }
    s
}

pub(crate) fn run_report(
    id: &str,
    p: &ControllerParams,
    run: &ControllerRun,
    kin: &BodyKinematics,
    wave: Option<&WaveMeasures>,
    warnings: &[String],
) -> peristalsis_reports::ControllerReport {
    let n = run.n_elements;
    let head_first = |a: StateArray| -> Vec<Vec<f64>> {
        (0..n)
            .rev()
            .map(|e| (0..run.steps).map(|s| run.get(a, s, e)).collect())
            .collect()
    };
    // Speed and activation exist from the first analysed row on: NaN before.
    let pad = |v: &[f64], scale: f64| -> Vec<f64> {
        let mut out = vec![f64::NAN; run.steps - kin.steps];
        out.extend(v.iter().map(|x| x * scale));
        out
    };
    peristalsis_reports::ControllerReport {
        title: id.to_string(),
        parameters: key_parameters(p),
        warnings: warnings.to_vec(),
        run: Some(peristalsis_reports::ControllerRun {
            time_s: run
                .time
                .iter()
                .map(|t| (t - 1.0) * SECONDS_PER_STEP)
                .collect(),
            e_long: head_first(StateArray::ELong),
            e_circ: head_first(StateArray::EHoop),
            speed_mps: pad(&kin.speed_smoothed, METRES_PER_UNIT / SECONDS_PER_STEP),
            mean_activation_percent: pad(&kin.activation_pct_smoothed, 1.0),
            wave: wave.map(|w| peristalsis_reports::WaveMeasures {
                temporal_frequency_hz: w.temporal_frequency / SECONDS_PER_STEP,
                spatial_frequency_per_body: w.spatial_frequency,
                wave_speed_body_lengths_per_s: w.wave_speed / SECONDS_PER_STEP,
            }),
        }),
        sweep: None,
    }
}
