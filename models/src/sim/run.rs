//! The fixed-step run and its outputs.

use super::actuation;
use super::build::{BarSide, Robot};
use super::params::{SimError, SimParams};

/// What a line strip of [`BodyFrames`] draws.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StripKind {
    /// A mesh bar; its points are the piece joints from start node to end node.
    Bar(BarSide),
    /// A hoop actuator (top node to foot).
    Actuator,
    /// An axial return spring (front node to back node).
    AxialSpring,
}

/// One line strip: `n_points` consecutive points starting at `first_point` of each frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Strip {
    /// What it draws.
    pub kind: StripKind,
    /// Segment it belongs to (0 = head).
    pub segment: usize,
    /// Index of its first point within a frame.
    pub first_point: usize,
    /// Number of points.
    pub n_points: usize,
}

/// The body as line strips per output sample, for drawing.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct BodyFrames {
    /// The strips (the same in every frame).
    pub strips: Vec<Strip>,
    /// Points per frame.
    pub points_per_frame: usize,
    /// Point x per frame, m, frame-major: `x_m[frame * points_per_frame + point]`.
    pub x_m: Vec<f64>,
    /// Point y per frame, m, laid out like `x_m`.
    pub y_m: Vec<f64>,
}

impl BodyFrames {
    /// Points of strip `strip` in frame `frame`, as `(x_m, y_m)` pairs.
    pub fn strip_points(&self, frame: usize, strip: &Strip) -> Vec<(f64, f64)> {
        let base = frame * self.points_per_frame + strip.first_point;
        (base..base + strip.n_points)
            .map(|i| (self.x_m[i], self.y_m[i]))
            .collect()
    }
}

/// Outputs of one simulation, sampled at `output_rate_hz`. Per-foot and per-segment series
/// are indexed `[segment][sample]`, head first; +x is the direction of travel, y is up, the
/// ground is y = 0.
#[derive(Debug, Clone, PartialEq)]
pub struct SimRun {
    /// The parameters of the run.
    pub params: SimParams,
    /// Sample times, s (the first sample is the built state at t = 0).
    pub time_s: Vec<f64>,
    /// Foot (lower node) x per segment, m: the marker tracks.
    pub foot_x_m: Vec<Vec<f64>>,
    /// Foot y per segment, m (node centre; the foot ball touches the ground at
    /// `foot_radius_m`).
    pub foot_y_m: Vec<Vec<f64>>,
    /// Whether each foot touches the ground.
    pub foot_contact: Vec<Vec<bool>>,
    /// Number of bar pieces (feet not counted) touching the ground per sample.
    pub bar_ground_contacts: Vec<usize>,
    /// Centre of mass x, m.
    pub com_x_m: Vec<f64>,
    /// Centre of mass y, m.
    pub com_y_m: Vec<f64>,
    /// Commanded actuator rest length (eq. 7-1 with the start-up ramp), m.
    pub actuator_command_m: Vec<Vec<f64>>,
    /// Actual actuator length (top node to foot), m.
    pub actuator_length_m: Vec<Vec<f64>>,
    /// Axial length of each segment (front node to back node), m.
    pub segment_length_m: Vec<Vec<f64>>,
    /// Largest separation of the two ends of any pin joint per sample, m: how far the
    /// iterative solver lets the mesh come apart (should stay far below the bar length).
    pub joint_error_m: Vec<f64>,
    /// The body as line strips per sample.
    pub body: BodyFrames,
    /// Time steps integrated.
    pub steps: usize,
}

/// Runs the simulation of ch. 7: validates `params`, builds the body, and integrates with a
/// fixed step. Deterministic: the same parameters give bit-identical outputs on one machine.
pub fn simulate(params: &SimParams) -> Result<SimRun, SimError> {
    params.validate()?;
    let mut robot = Robot::build(params);
    let n = params.n_segments;
    let dt = params.time_step_s;
    let steps = (params.duration_s / dt).round() as usize;
    let every = ((1.0 / params.output_rate_hz) / dt).round().max(1.0) as usize;
    let n_samples = steps / every + 1;

    let mut run = SimRun {
        params: params.clone(),
        time_s: Vec::with_capacity(n_samples),
        foot_x_m: vec![Vec::with_capacity(n_samples); n],
        foot_y_m: vec![Vec::with_capacity(n_samples); n],
        foot_contact: vec![Vec::with_capacity(n_samples); n],
        bar_ground_contacts: Vec::with_capacity(n_samples),
        com_x_m: Vec::with_capacity(n_samples),
        com_y_m: Vec::with_capacity(n_samples),
        actuator_command_m: vec![Vec::with_capacity(n_samples); n],
        actuator_length_m: vec![Vec::with_capacity(n_samples); n],
        segment_length_m: vec![Vec::with_capacity(n_samples); n],
        joint_error_m: Vec::with_capacity(n_samples),
        body: strips(&robot),
        steps,
    };
    let mut commands = vec![params.built_height_m(); n];
    record(&robot, &mut run, 0.0, &commands);
    for step in 1..=steps {
        let t = step as f64 * dt;
        // The implicit springs aim at the end of the step, so command the end-of-step value.
        for (i, c) in commands.iter_mut().enumerate() {
            *c = actuation::command_m(params, i, t);
            robot.set_actuator_rest_m(i, *c, params);
        }
        robot.apply_torsion();
        let hooks = robot.hooks;
        robot.world.step_with_events(&hooks, &());
        if !robot.world.quarantine().is_empty() {
            return Err(SimError::Unstable {
                time_s: t,
                reason: "rapier quarantined non-finite bodies".into(),
            });
        }
        if step % every == 0 {
            record(&robot, &mut run, t, &commands);
            let head_y = run.foot_y_m[0].last().copied().unwrap_or(f64::NAN);
            let com_y = run.com_y_m.last().copied().unwrap_or(f64::NAN);
            if !head_y.is_finite() || !com_y.is_finite() || com_y.abs() > 100.0 {
                return Err(SimError::Unstable {
                    time_s: t,
                    reason: format!("centre of mass at y = {com_y} m"),
                });
            }
        }
    }
    Ok(run)
}

fn strips(robot: &Robot) -> BodyFrames {
    let mut strips = Vec::new();
    let mut next = 0;
    for bar in &robot.bars {
        let n_points = bar.pieces.len() + 1;
        strips.push(Strip {
            kind: StripKind::Bar(bar.side),
            segment: bar.segment,
            first_point: next,
            n_points,
        });
        next += n_points;
    }
    for seg in 0..robot.actuators.len() {
        for kind in [StripKind::Actuator, StripKind::AxialSpring] {
            strips.push(Strip {
                kind,
                segment: seg,
                first_point: next,
                n_points: 2,
            });
            next += 2;
        }
    }
    BodyFrames {
        strips,
        points_per_frame: next,
        x_m: Vec::new(),
        y_m: Vec::new(),
    }
}

fn record(robot: &Robot, run: &mut SimRun, t: f64, commands: &[f64]) {
    use rapier2d_f64::prelude::Vector;
    let bodies = &robot.world.bodies;
    run.time_s.push(t);
    for (i, foot) in robot.foot_points.iter().enumerate() {
        let p = foot.world(bodies);
        run.foot_x_m[i].push(p.x);
        run.foot_y_m[i].push(p.y);
        run.foot_contact[i].push(robot.foot_in_contact(i));
        let (top, bottom) = robot.actuator_ends[i];
        let (a, b) = (top.world(bodies), bottom.world(bodies));
        run.actuator_command_m[i].push(commands[i]);
        run.actuator_length_m[i].push((a - b).length());
        let (front, back) = (
            robot.k_nodes[i].world(bodies),
            robot.k_nodes[i + 1].world(bodies),
        );
        run.segment_length_m[i].push((front - back).length());
    }
    run.bar_ground_contacts.push(robot.bar_contact_count());
    let com = robot.centre_of_mass();
    run.com_x_m.push(com.x);
    run.com_y_m.push(com.y);
    run.joint_error_m.push(robot.max_pin_gap_m());

    let frame = &mut run.body;
    let mut push = |v: Vector| {
        frame.x_m.push(v.x);
        frame.y_m.push(v.y);
    };
    let h = robot.half_piece_m;
    for bar in &robot.bars {
        for (j, &piece) in bar.pieces.iter().enumerate() {
            let pose = bodies.get(piece).map(|b| *b.position());
            let at = |x: f64| {
                pose.map_or(Vector::splat(f64::NAN), |p| {
                    p.transform_point(Vector::new(x, 0.0))
                })
            };
            if j == 0 {
                push(at(-h));
            }
            push(at(h));
        }
    }
    for i in 0..robot.actuators.len() {
        let (top, bottom) = robot.actuator_ends[i];
        push(top.world(bodies));
        push(bottom.world(bodies));
        push(robot.k_nodes[i].world(bodies));
        push(robot.k_nodes[i + 1].world(bodies));
    }
}
