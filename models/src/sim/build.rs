//! Builds the multibody of ch. 7 (Fig. 23) in rapier: a chain of braided-mesh elements
//! (Fig. 20), each a four-bar rhombus whose vertical diagonal is the hoop actuator and whose
//! horizontal diagonal is the axial return spring.
//!
//! Layout (side view, +x = direction of travel, segment 0 = head): segment `i` has a top node
//! `T_i`, a bottom node `B_i` (its foot) and shares its front and back nodes `K_i`, `K_{i+1}`
//! with its neighbours. Its four bars `K_i-T_i`, `T_i-K_{i+1}`, `K_i-B_i`, `B_i-K_{i+1}` are
//! each split into `pieces_per_bar` rigid pieces joined by torsional springs. The "modified"
//! four-bar: the mesh strands run straight through the crossing nodes (`T_{i-1}-K_i-B_i` and
//! `B_{i-1}-K_i-T_i`), so the bars meeting there are joined by torsional springs too, and
//! the two strands cross on a free pin; at `T_i`, `B_i` and the end nodes the bars are pinned.
//!
//! Springs: the hoop actuators and axial springs are rapier spring joints (a force-based
//! position motor on the distance of the two anchors, integrated implicitly by the solver).
//! The torsional springs (Table 2, 6 N m/rad) follow `SimParams::torsion_model`:
//! - `SpringPair` (default): two linear spring joints across each torsional pin
//!   ([`add_spring_pair`]), implicit like the actuators, so stable and within 10 % of the
//!   converged speeds at the 1 ms step (docs/science/simulation.md, "Torsional springs").
//! - `Explicit`: the torque `-k theta` (theta = bending from the straight, as-built strand)
//!   applied to the two pieces before every step, and an implicit pin damper `c + k dt`
//!   (force-based velocity motor). Converges only at 0.25 ms: the torque stays fixed over
//!   the solver substeps while the 1.3 g pieces bend at ~450 Hz.
//! - `RapierMotor`: rapier's angular position motor. In rapier2d-f64 0.36.1 the 2-D angular
//!   position motor has no position stiffness (a pinned piece under a constant torque creeps
//!   at a constant rate, as under a damper of about `2 k dt`), so this mesh is free-hinged.

use rapier2d_f64::prelude::*;

use super::params::{SimParams, TorsionModel};

/// Which bar of a segment.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BarSide {
    /// Front node to top node.
    FrontTop,
    /// Top node to back node.
    BackTop,
    /// Front node to foot.
    FrontBottom,
    /// Foot to back node.
    BackBottom,
}

/// One bar: its pieces in order from its start node to its end node.
#[derive(Debug, Clone)]
pub(crate) struct Bar {
    pub segment: usize,
    pub side: BarSide,
    pub pieces: Vec<RigidBodyHandle>,
}

/// A point fixed on a body: the body and the point in its local frame.
#[derive(Debug, Clone, Copy)]
pub(crate) struct BodyPoint {
    pub body: RigidBodyHandle,
    pub local: Vector,
}

impl BodyPoint {
    pub(crate) fn world(&self, bodies: &RigidBodySet) -> Vector {
        bodies.get(self.body).map_or(Vector::splat(f64::NAN), |b| {
            b.position().transform_point(self.local)
        })
    }
}

/// A torsional spring between two pieces: bending `theta = angle(b) - angle(a) - rest_rad`.
#[derive(Debug, Clone, Copy)]
pub(crate) struct TorsionSpring {
    pub a: RigidBodyHandle,
    pub b: RigidBodyHandle,
    pub rest_rad: f64,
}

/// The built world and the handles the run needs.
pub(crate) struct Robot {
    pub world: PhysicsWorld,
    pub hooks: super::friction::SlipFriction,
    pub ground: ColliderHandle,
    /// Foot collider of each segment, head first.
    pub feet: Vec<ColliderHandle>,
    /// Bar piece colliders.
    pub bar_colliders: Vec<ColliderHandle>,
    /// Foot node of each segment.
    pub foot_points: Vec<BodyPoint>,
    /// Hoop actuator joint of each segment and its two ends (top, bottom).
    pub actuators: Vec<ImpulseJointHandle>,
    pub actuator_ends: Vec<(BodyPoint, BodyPoint)>,
    /// The front/back nodes `K_0 ..= K_N`.
    pub k_nodes: Vec<BodyPoint>,
    pub bars: Vec<Bar>,
    pub pieces: Vec<RigidBodyHandle>,
    pub half_piece_m: f64,
    /// Both ends of every pin joint (free or torsional), to measure joint drift.
    pub pins: Vec<(BodyPoint, BodyPoint)>,
    /// The torsional springs (their torques are applied by [`Robot::apply_torsion`]).
    pub torsion_springs: Vec<TorsionSpring>,
    /// Their stiffness, N m/rad.
    pub torsion_stiffness_nm_per_rad: f64,
}

impl std::fmt::Debug for Robot {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Robot")
            .field("pieces", &self.pieces.len())
            .field("bars", &self.bars.len())
            .finish_non_exhaustive()
    }
}

/// `x` wrapped into `(-pi, pi]`.
fn wrap_angle_rad(x: f64) -> f64 {
    use std::f64::consts::{PI, TAU};
    let y = x.rem_euclid(TAU);
    if y > PI { y - TAU } else { y }
}

/// A torsional spring of stiffness `k_nm_per_rad` and damping `c_nms_per_rad` at the pin
/// joining `a` and `b` (the same world point), as two rapier linear spring joints, which
/// rapier integrates implicitly. In the frame of `a` at construction (`t` along `a`'s axis,
/// `n` normal to it) the springs run from `pin - l t +- l n` on `a` to `pin + l t +- l n` on
/// `b`, rest length `2 l`: a relative rotation `theta` about the pin changes their lengths by
/// `-+ l theta` to first order, so each of stiffness `k / (2 l^2)` gives the pair `k` (and
/// the damping likewise); their forces cancel at rest. Second-order terms soften the pair
/// by 3 % at 1 rad.
pub(crate) fn add_spring_pair(
    world: &mut PhysicsWorld,
    a: BodyPoint,
    b: BodyPoint,
    k_nm_per_rad: f64,
    c_nms_per_rad: f64,
    lever_m: f64,
) {
    let (Some(body_a), Some(body_b)) = (world.bodies.get(a.body), world.bodies.get(b.body)) else {
        return;
    };
    let (pose_a, pose_b) = (*body_a.position(), *body_b.position());
    let pin = pose_a.transform_point(a.local);
    let angle = body_a.rotation().angle();
    let t = Vector::new(angle.cos(), angle.sin());
    let normal = Vector::new(-t.y, t.x);
    let per_m2 = 1.0 / (2.0 * lever_m * lever_m);
    for side in [-1.0, 1.0] {
        let from = pin - t * lever_m + normal * (side * lever_m);
        let to = pin + t * lever_m + normal * (side * lever_m);
        let spring =
            SpringJointBuilder::new(2.0 * lever_m, k_nm_per_rad * per_m2, c_nms_per_rad * per_m2)
                .local_anchor1(pose_a.inverse_transform_point(from))
                .local_anchor2(pose_b.inverse_transform_point(to))
                .contacts_enabled(false)
                .build();
        world.impulse_joints.insert(a.body, b.body, spring, true);
    }
}

const GROUND_GROUP: Group = Group::GROUP_1;
const BODY_GROUP: Group = Group::GROUP_2;

/// Indices of a segment's bars in [`Robot::bars`] (four per segment, in [`BarSide`] order).
const FT: usize = 0;
const BT: usize = 1;
const FB: usize = 2;
const BB: usize = 3;

/// A new world with the simulation's gravity, time step, solver and contact settings.
fn new_world(p: &SimParams) -> PhysicsWorld {
    let mut world = PhysicsWorld::new();
    world.gravity = Vector::new(0.0, -p.gravity_mps2);
    let ip = &mut world.integration_parameters;
    ip.dt = p.time_step_s;
    ip.num_solver_iterations = p.solver_substeps;
    // Bodies are centimetre-sized: rapier scales its tolerances by this.
    ip.length_unit = 0.05;
    // The friction hook must see every step's contacts.
    ip.contact_recycling = false;
    ip.static_contact_softness.natural_frequency = p.contact_natural_frequency_hz;
    world
}

/// The dimensions of the body as built.
#[derive(Debug, Clone, Copy)]
struct Layout {
    /// Segments.
    n: usize,
    /// Pieces per bar.
    m: usize,
    /// Height of a segment, m.
    h0: f64,
    /// Length of a segment, m.
    e0: f64,
    /// Half the length of a bar piece, m.
    half_piece: f64,
    /// Mass of a bar piece, kg.
    piece_mass: f64,
    /// Height of the body's axis above the ground, m.
    axis_y: f64,
}

impl Layout {
    /// The dimensions of `p`'s body: segments at the built height, the mass spread evenly
    /// over the pieces, standing on its feet.
    fn new(p: &SimParams) -> Self {
        let n = p.n_segments;
        let h0 = p.built_height_m();
        let e0 = p.built_segment_length_m();
        let m = p.pieces_per_bar;
        let bar_len = p.bar_length_m();
        let half_piece = 0.5 * bar_len / m as f64;
        let piece_mass = p.total_mass_kg / (4 * n * m) as f64;
        let axis_y = 0.5 * h0 + p.foot_radius_m;
        Self {
            n,
            m,
            h0,
            e0,
            half_piece,
            piece_mass,
            axis_y,
        }
    }

    /// Front/back node `K_i`.
    fn k(&self, i: usize) -> Vector {
        Vector::new(-(i as f64) * self.e0, self.axis_y)
    }

    /// Top node `T_i`.
    fn top(&self, i: usize) -> Vector {
        Vector::new(-(i as f64 + 0.5) * self.e0, self.axis_y + 0.5 * self.h0)
    }

    /// Foot node `B_i`.
    fn bottom(&self, i: usize) -> Vector {
        Vector::new(-(i as f64 + 0.5) * self.e0, self.axis_y - 0.5 * self.h0)
    }

    /// The start node of `bar` on its first piece.
    fn start(&self, bar: &Bar) -> BodyPoint {
        BodyPoint {
            body: bar.pieces[0],
            local: Vector::new(-self.half_piece, 0.0),
        }
    }

    /// The end node of `bar` on its last piece.
    fn end(&self, bar: &Bar) -> BodyPoint {
        BodyPoint {
            body: bar.pieces[self.m - 1],
            local: Vector::new(self.half_piece, 0.0),
        }
    }
}

/// Bar `side` ([`FT`], [`BT`], [`FB`], [`BB`]) of segment `seg`.
fn bar_of(bars: &[Bar], seg: usize, side: usize) -> &Bar {
    &bars[4 * seg + side]
}

/// The world while it is built, with the pins and torsional springs added so far.
struct Assembly<'p> {
    p: &'p SimParams,
    world: PhysicsWorld,
    /// Both ends of every pin joint added.
    pins: Vec<(BodyPoint, BodyPoint)>,
    /// The explicit torsional springs added.
    torsion_springs: Vec<TorsionSpring>,
    /// Explicit model: implicit damper on every torsional pin, the given damping plus k dt
    /// (module doc).
    torsion_damping: f64,
    /// Lever of the spring pairs, m: a quarter of a bar piece.
    spring_pair_lever_m: f64,
}

/// What the bars add: the bars, their piece colliders and every piece, in building order.
struct BarPieces {
    bars: Vec<Bar>,
    bar_colliders: Vec<ColliderHandle>,
    pieces: Vec<RigidBodyHandle>,
}

/// What the segments add, one per segment, head first (and `K_0 ..= K_N`).
struct Segments {
    feet: Vec<ColliderHandle>,
    foot_points: Vec<BodyPoint>,
    actuators: Vec<ImpulseJointHandle>,
    actuator_ends: Vec<(BodyPoint, BodyPoint)>,
    k_nodes: Vec<BodyPoint>,
}

impl<'p> Assembly<'p> {
    /// An assembly of `world` for `p`'s body.
    fn new(p: &'p SimParams, world: PhysicsWorld, layout: &Layout) -> Self {
        let (n, m) = (layout.n, layout.m);
        let bar_len = p.bar_length_m();
        Self {
            p,
            world,
            pins: Vec::with_capacity(4 * n * m + 3 * n),
            torsion_springs: Vec::with_capacity(4 * n * m + 2 * n),
            torsion_damping: p.torsion_damping_nms_per_rad
                + p.torsion_stiffness_nm_per_rad * p.time_step_s,
            spring_pair_lever_m: 0.25 * bar_len / m as f64,
        }
    }

    /// The ground: a fixed 2 km slab with its top at y = 0, colliding with the body only,
    /// its contacts handed to the slip-friction hook.
    fn add_ground(&mut self) -> ColliderHandle {
        let p = self.p;
        let world = &mut self.world;
        let ground_body = world.insert_body(RigidBodyBuilder::fixed());
        world.colliders.insert_with_parent(
            ColliderBuilder::cuboid(1.0e3, 0.5)
                .translation(Vector::new(0.0, -0.5))
                .friction(p.kinetic_friction)
                .collision_groups(InteractionGroups::new(
                    GROUND_GROUP,
                    BODY_GROUP,
                    InteractionTestMode::And,
                ))
                .active_hooks(ActiveHooks::MODIFY_SOLVER_CONTACTS),
            ground_body,
            &mut world.bodies,
        )
    }

    /// A pin joint between `a` and `b` (the same world point); `springy` makes it a
    /// torsional spring of `SimParams::torsion_model` (the spring pair is added after the
    /// pin).
    fn pin(&mut self, a: BodyPoint, b: BodyPoint, springy: bool) {
        let p = self.p;
        let world = &mut self.world;
        self.pins.push((a, b));
        let rot_a = world
            .bodies
            .get(a.body)
            .map_or(0.0, |x| x.rotation().angle());
        let rot_b = world
            .bodies
            .get(b.body)
            .map_or(0.0, |x| x.rotation().angle());
        // Frames aligned in world space at construction: joint angle 0 = as built.
        let mut builder = GenericJointBuilder::new(JointAxesMask::LOCKED_REVOLUTE_AXES)
            .local_frame1(Pose::new(a.local, 0.0))
            .local_frame2(Pose::new(b.local, rot_a - rot_b))
            .contacts_enabled(false);
        match (springy, p.torsion_model) {
            // The spring pair is added after the pin (below).
            (false, _) | (true, TorsionModel::SpringPair) => {}
            (true, TorsionModel::Explicit) => {
                builder = builder
                    .motor_velocity(JointAxis::AngX, 0.0, self.torsion_damping)
                    .motor_model(JointAxis::AngX, MotorModel::ForceBased);
                self.torsion_springs.push(TorsionSpring {
                    a: a.body,
                    b: b.body,
                    rest_rad: rot_b - rot_a,
                });
            }
            (true, TorsionModel::RapierMotor) => {
                // rapier's angular position motor, which in 0.36.1 acts as a damper of
                // about 2 k dt instead of a spring (module doc).
                builder = builder
                    .motor_position(
                        JointAxis::AngX,
                        0.0,
                        p.torsion_stiffness_nm_per_rad,
                        p.torsion_damping_nms_per_rad,
                    )
                    .motor_model(JointAxis::AngX, MotorModel::ForceBased);
            }
        }
        world
            .impulse_joints
            .insert(a.body, b.body, builder.build(), true);
        if springy && p.torsion_model == TorsionModel::SpringPair {
            add_spring_pair(
                world,
                a,
                b,
                p.torsion_stiffness_nm_per_rad,
                p.torsion_damping_nms_per_rad,
                self.spring_pair_lever_m,
            );
        }
    }

    /// The four bars of every segment, head first, each as `m` capsule pieces from its start
    /// node to its end node, consecutive pieces joined by torsional springs.
    fn add_bars(&mut self, layout: &Layout, body_groups: InteractionGroups) -> BarPieces {
        let p = self.p;
        let (n, m, half_piece) = (layout.n, layout.m, layout.half_piece);
        let mut bars = Vec::with_capacity(4 * n);
        let mut bar_colliders = Vec::with_capacity(4 * n * m);
        let mut pieces = Vec::with_capacity(4 * n * m);
        for seg in 0..n {
            for (side, from, to) in [
                (BarSide::FrontTop, layout.k(seg), layout.top(seg)),
                (BarSide::BackTop, layout.top(seg), layout.k(seg + 1)),
                (BarSide::FrontBottom, layout.k(seg), layout.bottom(seg)),
                (BarSide::BackBottom, layout.bottom(seg), layout.k(seg + 1)),
            ] {
                let dir = to - from;
                let angle = dir.y.atan2(dir.x);
                let mut handles = Vec::with_capacity(m);
                for j in 0..m {
                    let centre = from + dir * ((j as f64 + 0.5) / m as f64);
                    let world = &mut self.world;
                    let body = world.insert_body(
                        RigidBodyBuilder::dynamic()
                            .translation(centre)
                            .rotation(angle)
                            .can_sleep(false),
                    );
                    let collider = world.colliders.insert_with_parent(
                        ColliderBuilder::capsule_x(half_piece, p.bar_radius_m)
                            .mass(layout.piece_mass)
                            .friction(p.kinetic_friction)
                            .collision_groups(body_groups),
                        body,
                        &mut world.bodies,
                    );
                    bar_colliders.push(collider);
                    if let Some(&prev) = handles.last() {
                        self.pin(
                            BodyPoint {
                                body: prev,
                                local: Vector::new(half_piece, 0.0),
                            },
                            BodyPoint {
                                body,
                                local: Vector::new(-half_piece, 0.0),
                            },
                            true,
                        );
                    }
                    handles.push(body);
                    pieces.push(body);
                }
                bars.push(Bar {
                    segment: seg,
                    side,
                    pieces: handles,
                });
            }
        }
        BarPieces {
            bars,
            bar_colliders,
            pieces,
        }
    }

    /// Per segment, head first: the pins at the top node and at the foot, the foot ball,
    /// the hoop actuator (top to foot) and the axial return spring (front to back node).
    fn add_segments(
        &mut self,
        layout: &Layout,
        bars: &[Bar],
        body_groups: InteractionGroups,
    ) -> Segments {
        let p = self.p;
        let n = layout.n;
        let mut feet = Vec::with_capacity(n);
        let mut foot_points = Vec::with_capacity(n);
        let mut actuators = Vec::with_capacity(n);
        let mut actuator_ends = Vec::with_capacity(n);
        let mut k_nodes = Vec::with_capacity(n + 1);
        for seg in 0..n {
            // Pins at the top node and at the foot.
            let (t1, t2) = (
                layout.end(bar_of(bars, seg, FT)),
                layout.start(bar_of(bars, seg, BT)),
            );
            self.pin(t1, t2, false);
            let (b1, b2) = (
                layout.end(bar_of(bars, seg, FB)),
                layout.start(bar_of(bars, seg, BB)),
            );
            self.pin(b1, b2, false);
            let world = &mut self.world;
            // The foot: a ball on the node, larger than the bar capsules.
            let foot = world.colliders.insert_with_parent(
                ColliderBuilder::ball(p.foot_radius_m)
                    .translation(b1.local)
                    .density(0.0)
                    .friction(p.kinetic_friction)
                    .collision_groups(body_groups),
                b1.body,
                &mut world.bodies,
            );
            feet.push(foot);
            foot_points.push(b1);
            // Hoop actuator across the segment, top to foot.
            let actuator = SpringJointBuilder::new(
                layout.h0,
                p.actuator_stiffness_n_per_m,
                p.actuator_damping_ns_per_m,
            )
            .local_anchor1(t1.local)
            .local_anchor2(b1.local)
            .contacts_enabled(false)
            .build();
            actuators.push(
                world
                    .impulse_joints
                    .insert(t1.body, b1.body, actuator, true),
            );
            actuator_ends.push((t1, b1));
            // Axial return spring from the front node to the back node.
            let (kf, kb) = (
                layout.start(bar_of(bars, seg, FT)),
                layout.end(bar_of(bars, seg, BT)),
            );
            let axial = SpringJointBuilder::new(
                p.axial_rest_length_m,
                p.axial_stiffness_n_per_m,
                p.axial_damping_ns_per_m,
            )
            .local_anchor1(kf.local)
            .local_anchor2(kb.local)
            .contacts_enabled(false)
            .build();
            world.impulse_joints.insert(kf.body, kb.body, axial, true);
            k_nodes.push(kf);
        }
        k_nodes.push(layout.end(bar_of(bars, n - 1, BT)));
        Segments {
            feet,
            foot_points,
            actuators,
            actuator_ends,
            k_nodes,
        }
    }

    /// The crossing nodes: head and tail ends are pins; interior nodes carry the two
    /// straight strands (torsional springs) crossing on a pin.
    fn add_crossings(&mut self, layout: &Layout, bars: &[Bar]) {
        let n = layout.n;
        let (h1, h2) = (
            layout.start(bar_of(bars, 0, FT)),
            layout.start(bar_of(bars, 0, FB)),
        );
        self.pin(h1, h2, false);
        let (e1, e2) = (
            layout.end(bar_of(bars, n - 1, BT)),
            layout.end(bar_of(bars, n - 1, BB)),
        );
        self.pin(e1, e2, false);
        for node in 1..n {
            let (ahead, behind) = (node - 1, node);
            // T_{i-1} -> K_i -> B_i and B_{i-1} -> K_i -> T_i.
            let s1 = (
                layout.end(bar_of(bars, ahead, BT)),
                layout.start(bar_of(bars, behind, FB)),
            );
            let s2 = (
                layout.end(bar_of(bars, ahead, BB)),
                layout.start(bar_of(bars, behind, FT)),
            );
            self.pin(s1.0, s1.1, true);
            self.pin(s2.0, s2.1, true);
            self.pin(s1.0, s2.0, false);
        }
    }
}

impl Robot {
    /// Builds the undeformed body (every segment at the relaxed height, strands straight),
    /// standing on its feet on flat ground at y = 0, head at x = 0. The order of the steps
    /// is the order of insertion into rapier, which numbers the handles and so fixes the
    /// results: ground, bars, segments (pins, foot, actuator, axial spring), crossings.
    pub(crate) fn build(p: &SimParams) -> Self {
        let layout = Layout::new(p);
        let mut assembly = Assembly::new(p, new_world(p), &layout);
        let ground = assembly.add_ground();
        let body_groups =
            InteractionGroups::new(BODY_GROUP, GROUND_GROUP, InteractionTestMode::And);
        let BarPieces {
            bars,
            bar_colliders,
            pieces,
        } = assembly.add_bars(&layout, body_groups);
        let Segments {
            feet,
            foot_points,
            actuators,
            actuator_ends,
            k_nodes,
        } = assembly.add_segments(&layout, &bars, body_groups);
        assembly.add_crossings(&layout, &bars);
        let Assembly {
            world,
            pins,
            torsion_springs,
            ..
        } = assembly;
        Self {
            world,
            hooks: super::friction::SlipFriction {
                static_friction: p.static_friction,
                kinetic_friction: p.kinetic_friction,
                stick_speed_mps: p.stick_speed_mps,
            },
            ground,
            feet,
            bar_colliders,
            foot_points,
            actuators,
            actuator_ends,
            k_nodes,
            bars,
            pieces,
            half_piece_m: layout.half_piece,
            pins,
            torsion_springs,
            torsion_stiffness_nm_per_rad: p.torsion_stiffness_nm_per_rad,
        }
    }

    /// Sets the torques of the torsional springs from the current poses (explicit; their
    /// dampers are implicit, see the module doc). Replaces all user torques of the pieces.
    pub(crate) fn apply_torsion(&mut self) {
        if self.torsion_springs.is_empty() {
            return;
        }
        let bodies = &mut self.world.bodies;
        for &h in &self.pieces {
            if let Some(b) = bodies.get_mut(h) {
                b.reset_torques(false);
            }
        }
        let k = self.torsion_stiffness_nm_per_rad;
        for s in &self.torsion_springs {
            let angle = |h: RigidBodyHandle| bodies.get(h).map_or(0.0, |b| b.rotation().angle());
            let theta = wrap_angle_rad(angle(s.b) - angle(s.a) - s.rest_rad);
            let torque = k * theta;
            if let Some(b) = bodies.get_mut(s.a) {
                b.add_torque(torque, false);
            }
            if let Some(b) = bodies.get_mut(s.b) {
                b.add_torque(-torque, false);
            }
        }
    }

    /// Sets the rest length of actuator `i`.
    pub(crate) fn set_actuator_rest_m(&mut self, i: usize, rest_m: f64, p: &SimParams) {
        if let Some(joint) = self.world.impulse_joints.get_mut(self.actuators[i], false) {
            joint.data.set_motor_position(
                JointAxis::LinX,
                rest_m,
                p.actuator_stiffness_n_per_m,
                p.actuator_damping_ns_per_m,
            );
        }
    }

    /// Whether `collider` has an active contact with the ground.
    fn touches_ground(&self, collider: ColliderHandle) -> bool {
        self.world
            .narrow_phase
            .contact_pair(self.ground, collider)
            .is_some_and(|pair| pair.has_any_active_contact())
    }

    /// Whether foot `i` has an active contact with the ground.
    pub(crate) fn foot_in_contact(&self, i: usize) -> bool {
        self.touches_ground(self.feet[i])
    }

    /// Number of bar-piece colliders (feet excluded) with an active ground contact.
    pub(crate) fn bar_contact_count(&self) -> usize {
        self.bar_colliders
            .iter()
            .filter(|&&c| self.touches_ground(c))
            .count()
    }

    /// Largest separation of the two ends of any pin joint, m: the solver's joint drift.
    pub(crate) fn max_pin_gap_m(&self) -> f64 {
        let bodies = &self.world.bodies;
        self.pins
            .iter()
            .map(|(a, b)| (a.world(bodies) - b.world(bodies)).length())
            .fold(0.0, f64::max)
    }

    /// Mass-weighted centre of mass of the body, m.
    pub(crate) fn centre_of_mass(&self) -> Vector {
        let (mut sum, mut mass) = (Vector::ZERO, 0.0);
        for &h in &self.pieces {
            if let Some(b) = self.world.bodies.get(h) {
                sum += b.center_of_mass() * b.mass();
                mass += b.mass();
            }
        }
        if mass > 0.0 {
            sum / mass
        } else {
            Vector::splat(f64::NAN)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Half the length of the test piece, m.
    const HALF_M: f64 = 0.04;

    /// A world without gravity, with the simulation's step settings, holding a 1.3 g, 8 cm
    /// piece pinned at one end to a fixed body by a revolute joint that `configure` may add
    /// to (a motor); returns the world, the fixed body and the piece.
    fn pinned_piece(
        configure: impl FnOnce(GenericJointBuilder) -> GenericJointBuilder,
    ) -> (PhysicsWorld, RigidBodyHandle, RigidBodyHandle) {
        let mut world = PhysicsWorld::new();
        world.gravity = Vector::ZERO;
        world.integration_parameters.dt = 1e-3;
        world.integration_parameters.num_solver_iterations = 8;
        world.integration_parameters.length_unit = 0.05;
        let fixed = world.insert_body(RigidBodyBuilder::fixed());
        let piece = world.insert_body(
            RigidBodyBuilder::dynamic()
                .translation(Vector::new(HALF_M, 0.0))
                .can_sleep(false),
        );
        world.colliders.insert_with_parent(
            ColliderBuilder::capsule_x(HALF_M, 0.003).mass(0.19 / 144.0),
            piece,
            &mut world.bodies,
        );
        let pin = configure(
            GenericJointBuilder::new(JointAxesMask::LOCKED_REVOLUTE_AXES)
                .local_frame1(Pose::new(Vector::ZERO, 0.0))
                .local_frame2(Pose::new(Vector::new(-HALF_M, 0.0), 0.0)),
        )
        .build();
        world.impulse_joints.insert(fixed, piece, pin, true);
        (world, fixed, piece)
    }

    /// Angle of the pinned piece held by a spring pair of 6 N m/rad after `steps` ms under
    /// the constant torque `torque_nm`.
    fn deflection_rad(torque_nm: f64, steps: usize) -> f64 {
        let (mut world, fixed, piece) = pinned_piece(|pin| pin);
        let a = BodyPoint {
            body: fixed,
            local: Vector::ZERO,
        };
        let b = BodyPoint {
            body: piece,
            local: Vector::new(-HALF_M, 0.0),
        };
        add_spring_pair(&mut world, a, b, 6.0, 0.001, 0.25 * 0.2437 / 3.0);
        for _ in 0..steps {
            if let Some(body) = world.bodies.get_mut(piece) {
                body.reset_torques(false);
                body.add_torque(torque_nm, true);
            }
            world.step();
        }
        world
            .bodies
            .get(piece)
            .map_or(f64::NAN, |b| b.rotation().angle())
    }

    #[test]
    fn rapier_angular_position_motor_has_no_stiffness() {
        // Guards the finding behind `TorsionModel`: in rapier2d-f64 0.36.1 a force-based 2-D
        // angular position motor (k = 600 N m/rad) lets a pinned piece under 0.08 N m creep
        // at a constant rate (a damper) instead of holding 0.08 / 600 rad. If rapier fixes
        // this, the test fails: revisit the torsion model and docs/science/simulation.md.
        let (mut world, _, piece) = pinned_piece(|pin| {
            pin.motor_position(JointAxis::AngX, 0.0, 600.0, 0.0)
                .motor_model(JointAxis::AngX, MotorModel::ForceBased)
        });
        let mut angle_at = Vec::new();
        for step in 1..=2000 {
            if let Some(b) = world.bodies.get_mut(piece) {
                b.reset_forces(true);
                let tip = b.position().transform_point(Vector::new(HALF_M, 0.0));
                b.add_force_at_point(Vector::new(0.0, 1.0), tip, true);
            }
            world.step();
            if step % 1000 == 0 {
                angle_at.push(
                    world
                        .bodies
                        .get(piece)
                        .map_or(0.0, |b| b.rotation().angle()),
                );
            }
        }
        // A spring would hold 1.3e-4 rad; the motor has crept to ~0.067 rad after 1 s and
        // doubles it by 2 s.
        assert!(angle_at[0] > 0.03, "{angle_at:?}");
        assert!(
            (angle_at[1] / angle_at[0] - 2.0).abs() < 0.1,
            "{angle_at:?}"
        );
    }

    #[test]
    fn spring_pair_is_a_torsional_spring_of_k() {
        // Guards the Table 2 torsional spring: 0.03 N m on 6 N m/rad holds 0.005 rad, without
        // the creep of rapier's angular position motor (1 s and 2 s agree).
        let one = deflection_rad(0.03, 1000);
        let two = deflection_rad(0.03, 2000);
        assert!((one - 0.005).abs() < 0.05 * 0.005, "{one}");
        assert!((two - one).abs() < 1e-3 * one, "{one} then {two}");
        // Large bending (0.5 rad expected): the pair softens by a few per cent only.
        let large = deflection_rad(3.0, 2000);
        assert!(large > 0.5 && large < 0.5 * 1.06, "{large}");
    }
}
