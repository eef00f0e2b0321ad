//! The arm's kinematics per UR robot model: UR's published Denavit–Hartenberg parameters, the
//! forward kinematics (joints to flange pose), the analytic inverse (up to eight joint
//! solutions of a flange pose), joint limits and reach.
//!
//! The virtual cell's flange motion stays the truth of where the tool is; these give the
//! joints that put the flange there (`actual_q`, `target_q`), `get_inverse_kin`, `movej`'s
//! target, and the check that a motion stays within the arm's reach and joint limits.
//!
//! Sources:
//! - The DH parameters: Universal Robots, "DH parameters for calculations of kinematics and
//!   dynamics" (universal-robots.com, articles/ur/application-installation), the same table
//!   as UR's ROS description (`Universal_Robots_ROS2_Description/config/<model>/
//!   default_kinematics.yaml`). Standard DH: `alpha = [π/2, 0, 0, π/2, −π/2, 0]`, `a = [0,
//!   a2, a3, 0, 0, 0]`, `d = [d1, 0, 0, d4, d5, d6]`; the base frame is the pendant's Base
//!   and the last frame is the tool flange (TCP at zero offset).
//! - The joint ranges: ±360° on every joint (UR user manuals, technical specifications;
//!   `config/<model>/joint_limits.yaml` of UR's ROS description, "max_position: 360").
//! - The joint speed limits: the user manuals' technical specifications (UR3/UR3e: base,
//!   shoulder, elbow 180°/s, wrists 360°/s; UR5/UR5e: 180°/s; UR10/UR10e: base and shoulder
//!   120°/s, the others 180°/s; UR16e as the UR10e), also in `joint_limits.yaml`.
//! - The inverse: the closed form for UR's offset wrist (K. P. Hawkins, "Analytic Inverse
//!   Kinematics for the Universal Robots UR-5/UR-10 Arms", 2013), derived again here from the
//!   DH chain; every solution is checked by the forward kinematics before it is returned.
//!
//! Units are the house's: mm and rad; the DH table is in UR's metres and converted once.

use std::f64::consts::{FRAC_PI_2, PI, TAU};

use nalgebra::{Isometry3, Matrix4, Rotation3, Translation3, UnitQuaternion, Vector3};

/// Joint angles, rad: base, shoulder, elbow, wrist 1, wrist 2, wrist 3.
pub type Joints = [f64; 6];

/// A UR robot model whose kinematics the virtual controller knows.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum RobotModel {
    Ur3,
    Ur5,
    Ur10,
    Ur3e,
    Ur5e,
    Ur10e,
    Ur16e,
}

impl RobotModel {
    /// Every model, CB3 first.
    pub const ALL: [RobotModel; 7] = [
        RobotModel::Ur3,
        RobotModel::Ur5,
        RobotModel::Ur10,
        RobotModel::Ur3e,
        RobotModel::Ur5e,
        RobotModel::Ur10e,
        RobotModel::Ur16e,
    ];

    /// The name as UR writes it, e.g. `UR10e`.
    pub fn name(self) -> &'static str {
        match self {
            RobotModel::Ur3 => "UR3",
            RobotModel::Ur5 => "UR5",
            RobotModel::Ur10 => "UR10",
            RobotModel::Ur3e => "UR3e",
            RobotModel::Ur5e => "UR5e",
            RobotModel::Ur10e => "UR10e",
            RobotModel::Ur16e => "UR16e",
        }
    }

    /// The model for a name (`UR10e`, `ur10e`), if known.
    pub fn from_name(name: &str) -> Option<RobotModel> {
        RobotModel::ALL
            .into_iter()
            .find(|m| m.name().eq_ignore_ascii_case(name.trim()))
    }

    /// Whether this is an e-Series arm (software 5.x) rather than a CB3 one (3.x).
    pub fn is_e_series(self) -> bool {
        matches!(
            self,
            RobotModel::Ur3e | RobotModel::Ur5e | RobotModel::Ur10e | RobotModel::Ur16e
        )
    }

    /// The model the dashboard's `get robot model` names: the family without the "e" (UR's
    /// Client Library matches the reply as `UR<n>`; an e-Series tells itself apart by its
    /// software version, not by this reply).
    pub fn family(self) -> &'static str {
        match self {
            RobotModel::Ur3 | RobotModel::Ur3e => "UR3",
            RobotModel::Ur5 | RobotModel::Ur5e => "UR5",
            RobotModel::Ur10 | RobotModel::Ur10e => "UR10",
            RobotModel::Ur16e => "UR16",
        }
    }

    /// UR's DH parameters, metres: `[d1, a2, a3, d4, d5, d6]`.
    fn dh_m(self) -> [f64; 6] {
        match self {
            RobotModel::Ur3 => [0.1519, -0.24365, -0.21325, 0.11235, 0.08535, 0.0819],
            RobotModel::Ur5 => [0.089159, -0.425, -0.39225, 0.10915, 0.09465, 0.0823],
            RobotModel::Ur10 => [0.1273, -0.612, -0.5723, 0.163941, 0.1157, 0.0922],
            RobotModel::Ur3e => [0.15185, -0.24355, -0.2132, 0.13105, 0.08535, 0.0921],
            RobotModel::Ur5e => [0.1625, -0.425, -0.3922, 0.1333, 0.0997, 0.0996],
            RobotModel::Ur10e => [0.1807, -0.6127, -0.57155, 0.17415, 0.11985, 0.11655],
            RobotModel::Ur16e => [0.1807, -0.4784, -0.36, 0.17415, 0.11985, 0.11655],
        }
    }

    /// The joints' speed limits, rad/s.
    pub fn max_joint_speed_rad_s(self) -> Joints {
        let deg = |d: [f64; 6]| d.map(f64::to_radians);
        match self {
            RobotModel::Ur3 | RobotModel::Ur3e => deg([180.0, 180.0, 180.0, 360.0, 360.0, 360.0]),
            RobotModel::Ur5 | RobotModel::Ur5e => deg([180.0; 6]),
            RobotModel::Ur10 | RobotModel::Ur10e | RobotModel::Ur16e => {
                deg([120.0, 120.0, 180.0, 180.0, 180.0, 180.0])
            }
        }
    }

    /// How far the flange can be from the shoulder axis's foot, mm: the stretched arm (a
    /// bound for messages; reach itself is decided by the inverse kinematics).
    pub fn reach_mm(self) -> f64 {
        let [_, a2, a3, d4, d5, d6] = self.dh_m();
        (a2.abs() + a3.abs() + (d4 * d4 + (d5 + d6) * (d5 + d6)).sqrt()) * 1000.0
    }
}

impl std::fmt::Display for RobotModel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Every joint's range, rad: ±360° (UR user manuals).
pub const JOINT_LIMIT_RAD: f64 = TAU;

/// The kinematics of one arm.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Arm {
    pub model: RobotModel,
    d1: f64,
    a2: f64,
    a3: f64,
    d4: f64,
    d5: f64,
    d6: f64,
}

/// One DH link's transform: `Rz(θ) Tz(d) Tx(a) Rx(α)`.
fn dh_link(theta: f64, d: f64, a: f64, alpha: f64) -> Matrix4<f64> {
    let (st, ct) = theta.sin_cos();
    let (sa, ca) = alpha.sin_cos();
    Matrix4::new(
        ct,
        -st * ca,
        st * sa,
        a * ct,
        st,
        ct * ca,
        -ct * sa,
        a * st,
        0.0,
        sa,
        ca,
        d,
        0.0,
        0.0,
        0.0,
        1.0,
    )
}

fn isometry(m: &Matrix4<f64>) -> Isometry3<f64> {
    let r = m.fixed_view::<3, 3>(0, 0).into_owned();
    let rotation = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r));
    Isometry3::from_parts(Translation3::new(m[(0, 3)], m[(1, 3)], m[(2, 3)]), rotation)
}

/// `angle` moved by whole turns to lie nearest `near`.
fn nearest_turn(angle: f64, near: f64) -> f64 {
    angle + ((near - angle) / TAU).round() * TAU
}

impl Arm {
    pub fn new(model: RobotModel) -> Arm {
        let [d1, a2, a3, d4, d5, d6] = model.dh_m().map(|x| x * 1000.0);
        Arm {
            model,
            d1,
            a2,
            a3,
            d4,
            d5,
            d6,
        }
    }

    /// The DH table in UR's units, as the controller's kinematics info lists it: `a`, `d`
    /// (metres) and `alpha` (rad) per joint.
    pub fn dh_m(&self) -> ([f64; 6], [f64; 6], [f64; 6]) {
        let links = self.links();
        (
            links.map(|(_, a, _)| a / 1000.0),
            links.map(|(d, _, _)| d / 1000.0),
            links.map(|(_, _, alpha)| alpha),
        )
    }

    fn links(&self) -> [(f64, f64, f64); 6] {
        // (d, a, alpha) per joint.
        [
            (self.d1, 0.0, FRAC_PI_2),
            (0.0, self.a2, 0.0),
            (0.0, self.a3, 0.0),
            (self.d4, 0.0, FRAC_PI_2),
            (self.d5, 0.0, -FRAC_PI_2),
            (self.d6, 0.0, 0.0),
        ]
    }

    /// The flange pose in the base frame (mm) at joints `q`.
    pub fn forward(&self, q: &Joints) -> Isometry3<f64> {
        let mut m = Matrix4::identity();
        for (theta, (d, a, alpha)) in q.iter().zip(self.links()) {
            m *= dh_link(*theta, d, a, alpha);
        }
        isometry(&m)
    }

    /// Every joint solution of flange pose `base_from_flange` (mm), each joint in (−π, π]
    /// (add whole turns to taste: see [`Arm::inverse_near`]), each checked by the forward
    /// kinematics. Empty when the pose is out of reach. At a wrist singularity (wrist 2 at 0
    /// or π) wrist 3 is taken as `q6_hint`.
    pub fn solutions(&self, base_from_flange: &Isometry3<f64>, q6_hint: f64) -> Vec<Joints> {
        let mut out = self.candidates(base_from_flange, q6_hint);
        out.retain(|q| self.matches(q, base_from_flange));
        out
    }

    /// The closed form's candidates, not checked yet (the controller's tick checks only the
    /// one it picks).
    fn candidates(&self, base_from_flange: &Isometry3<f64>, q6_hint: f64) -> Vec<Joints> {
        let m = base_from_flange.to_homogeneous();
        let (x_axis, y_axis, z_axis) = (
            Vector3::new(m[(0, 0)], m[(1, 0)], m[(2, 0)]),
            Vector3::new(m[(0, 1)], m[(1, 1)], m[(2, 1)]),
            Vector3::new(m[(0, 2)], m[(1, 2)], m[(2, 2)]),
        );
        let p06 = base_from_flange.translation.vector;
        if !p06.iter().chain(z_axis.iter()).all(|v| v.is_finite()) {
            return Vec::new();
        }
        // The wrist-2 centre (frame 5's origin) lies d4 off the plane of the shoulder axis.
        let p05 = p06 - z_axis * self.d6;
        let r = p05.x.hypot(p05.y);
        if r < self.d4 {
            return Vec::new();
        }
        let phi = p05.y.atan2(p05.x);
        let alpha = (self.d4 / r).asin();
        let mut out = Vec::new();
        for q1 in [phi + alpha, phi + PI - alpha] {
            let (s1, c1) = q1.sin_cos();
            // cos q5 from the flange's offset along joint 2's axis.
            let c5 = (p06.x * s1 - p06.y * c1 - self.d4) / self.d6;
            if c5.abs() > 1.0 + 1e-9 {
                continue;
            }
            let q5_abs = c5.clamp(-1.0, 1.0).acos();
            for q5 in [q5_abs, -q5_abs] {
                let s5 = q5.sin();
                let m20 = x_axis.x * s1 - x_axis.y * c1;
                let m21 = y_axis.x * s1 - y_axis.y * c1;
                let q6 = if s5.abs() < 1e-9 {
                    q6_hint
                } else {
                    (-m21 / s5).atan2(m20 / s5)
                };
                // Frame 4 from the flange and the wrist's last two joints.
                let t01 = dh_link(q1, self.d1, 0.0, FRAC_PI_2);
                let t45 = dh_link(q5, self.d5, 0.0, -FRAC_PI_2);
                let t56 = dh_link(q6, self.d6, 0.0, 0.0);
                let (Some(t01_inv), Some(t46_inv)) =
                    ((t01).try_inverse(), (t45 * t56).try_inverse())
                else {
                    continue;
                };
                let t14 = t01_inv * m * t46_inv;
                let q234 = t14[(1, 0)].atan2(t14[(0, 0)]);
                let (px, py) = (t14[(0, 3)], t14[(1, 3)]);
                let c3 = (px * px + py * py - self.a2 * self.a2 - self.a3 * self.a3)
                    / (2.0 * self.a2 * self.a3);
                if c3.abs() > 1.0 + 1e-9 {
                    continue;
                }
                let q3_abs = c3.clamp(-1.0, 1.0).acos();
                for q3 in [q3_abs, -q3_abs] {
                    let (s3, c3) = q3.sin_cos();
                    let q2 = py.atan2(px) - (self.a3 * s3).atan2(self.a2 + self.a3 * c3);
                    let q4 = q234 - q2 - q3;
                    let wrap = |a: f64| nearest_turn(a, 0.0);
                    out.push([q1, q2, q3, q4, q5, q6].map(wrap));
                }
            }
        }
        out
    }

    /// Whether `q` puts the flange at `pose` (within 1 µm and 1 µrad).
    fn matches(&self, q: &Joints, pose: &Isometry3<f64>) -> bool {
        let fk = self.forward(q);
        (fk.translation.vector - pose.translation.vector).norm() < 1e-3
            && fk.rotation.angle_to(&pose.rotation) < 1e-6
    }

    /// The joint solution of `base_from_flange` nearest `near` (each joint moved by whole
    /// turns to lie nearest it, within ±360°): what `get_inverse_kin(x, qnear)` gives, and
    /// how the joints follow the flange. `None` when the pose is out of reach.
    pub fn inverse_near(&self, base_from_flange: &Isometry3<f64>, near: &Joints) -> Option<Joints> {
        let best = |sols: Vec<Joints>| self.nearest(sols, near);
        // The nearest candidate, checked; should it fail the check (a numerical edge), the
        // nearest of those that pass.
        match best(self.candidates(base_from_flange, near[5])) {
            Some(q) if self.matches(&q, base_from_flange) => Some(q),
            Some(_) => best(self.solutions(base_from_flange, near[5])),
            None => None,
        }
    }

    fn nearest(&self, sols: Vec<Joints>, near: &Joints) -> Option<Joints> {
        sols.into_iter()
            .filter_map(|q| {
                let mut moved = q;
                for (j, n) in moved.iter_mut().zip(near) {
                    *j = nearest_turn(*j, *n);
                    // Within the ±360° range: the whole turn on the other side if needed.
                    if *j > JOINT_LIMIT_RAD {
                        *j -= TAU;
                    } else if *j < -JOINT_LIMIT_RAD {
                        *j += TAU;
                    }
                }
                within_limits(&moved).then_some(moved)
            })
            .min_by(|a, b| distance(a, near).total_cmp(&distance(b, near)))
    }
}

/// Whether every joint is within its ±360° range.
pub fn within_limits(q: &Joints) -> bool {
    q.iter()
        .all(|j| j.is_finite() && j.abs() <= JOINT_LIMIT_RAD + 1e-9)
}

/// The largest joint difference, rad.
pub fn distance(a: &Joints, b: &Joints) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

/// The joints UR's robots show in their "home" pose for work on a table (shoulder lifted,
/// elbow up, wrist pointing down): where the joint solution of the start pose is sought.
pub const TABLE_POSE: Joints = [0.0, -FRAC_PI_2, FRAC_PI_2, -FRAC_PI_2, -FRAC_PI_2, 0.0];

/// Why a path is refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ReachError {
    /// A pose on the path has no joint solution.
    #[error(
        "the {model} cannot reach the flange pose at ({x:.1}, {y:.1}, {z:.1}) mm, \
         {percent:.0}% along the path (its reach is about {reach:.0} mm)"
    )]
    OutOfReach {
        model: RobotModel,
        x: f64,
        y: f64,
        z: f64,
        percent: f64,
        reach: f64,
    },
    /// The joints would pass a joint limit or jump (a singularity) along the path.
    #[error(
        "the {model}'s joint {joint} would turn {step_deg:.0}° within {percent:.0}% of the \
         path: the path passes through or near a singularity or a joint limit"
    )]
    Singular {
        model: RobotModel,
        joint: usize,
        step_deg: f64,
        percent: f64,
    },
}

/// The joints along a path of flange poses `pose_at(s)`, s from 0 to 1 in `steps` steps,
/// followed from `start`; the joints at its end, or why the arm cannot follow it.
///
/// A joint that has to turn more than `MAX_STEP_RAD` between two neighbouring poses means
/// a singularity on the way (a real arm's joint speeds explode there and it protective-stops):
/// refused as well.
pub fn follow(
    arm: &Arm,
    start: &Joints,
    steps: usize,
    pose_at: impl Fn(f64) -> Isometry3<f64>,
) -> Result<Joints, ReachError> {
    /// The most a joint may turn between two poses of the path's checking steps.
    const MAX_STEP_RAD: f64 = 0.35;
    let steps = steps.max(1);
    let mut q = *start;
    for i in 1..=steps {
        let s = i as f64 / steps as f64;
        let pose = pose_at(s);
        let Some(next) = arm.inverse_near(&pose, &q) else {
            let p = pose.translation.vector;
            return Err(ReachError::OutOfReach {
                model: arm.model,
                x: p.x,
                y: p.y,
                z: p.z,
                percent: s * 100.0,
                reach: arm.model.reach_mm(),
            });
        };
        if let Some((joint, step)) = next
            .iter()
            .zip(&q)
            .map(|(a, b)| (a - b).abs())
            .enumerate()
            .max_by(|a, b| a.1.total_cmp(&b.1))
            && step > MAX_STEP_RAD
        {
            return Err(ReachError::Singular {
                model: arm.model,
                joint: joint + 1,
                step_deg: step.to_degrees(),
                percent: s * 100.0,
            });
        }
        q = next;
    }
    Ok(q)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The flange pose of UR's DH chain worked out by hand for the zero pose: every joint at 0
    /// stretches the arm along −x (a2, a3 negative), the wrist offsets d4 along −y (after
    /// joint 1's α = 90°) ... as UR's DH article draws it.
    #[test]
    fn the_zero_pose_is_the_stretched_arm_of_the_dh_table() {
        for model in RobotModel::ALL {
            let [d1, a2, a3, d4, d5, d6] = model.dh_m().map(|x| x * 1000.0);
            let fk = Arm::new(model).forward(&[0.0; 6]);
            let p = fk.translation.vector;
            // x: a2 + a3; y: −(d4 + d6) (joint 2..4 axes along −y, then wrist 2 offset); z:
            // d1 − d5.
            assert!((p.x - (a2 + a3)).abs() < 1e-9, "{model} x {}", p.x);
            assert!((p.y - -(d4 + d6)).abs() < 1e-9, "{model} y {}", p.y);
            assert!((p.z - (d1 - d5)).abs() < 1e-9, "{model} z {}", p.z);
        }
    }

    #[test]
    fn every_solution_of_a_pose_puts_the_flange_there_and_one_is_the_joints_it_came_from() {
        let qs = [
            [0.3, -1.2, 1.4, -1.8, -1.5, 0.7],
            [-2.0, -0.5, -1.0, 0.5, 1.0, -3.0],
            [1.0, -2.5, 2.0, -1.0, 0.3, 2.0],
        ];
        for model in RobotModel::ALL {
            let arm = Arm::new(model);
            for q in qs {
                let pose = arm.forward(&q);
                let sols = arm.solutions(&pose, 0.0);
                assert!(sols.len() >= 4, "{model}: {} solutions", sols.len());
                for s in &sols {
                    let fk = arm.forward(s);
                    assert!((fk.translation.vector - pose.translation.vector).norm() < 1e-6);
                    assert!(fk.rotation.angle_to(&pose.rotation) < 1e-9);
                }
                let back = arm.inverse_near(&pose, &q).expect("reachable");
                assert!(distance(&back, &q) < 1e-9, "{model}: {back:?} vs {q:?}");
            }
        }
    }

    #[test]
    fn a_pose_beyond_the_stretched_arm_has_no_solution() {
        let arm = Arm::new(RobotModel::Ur10e);
        let far = Isometry3::from_parts(
            Translation3::new(50_000.0, 0.0, 350.0),
            UnitQuaternion::from_scaled_axis(Vector3::new(PI, 0.0, 0.0)),
        );
        assert!(arm.solutions(&far, 0.0).is_empty());
        let edge = Isometry3::from_parts(
            Translation3::new(arm.model.reach_mm() + 50.0, 0.0, 180.0),
            UnitQuaternion::identity(),
        );
        assert!(arm.solutions(&edge, 0.0).is_empty());
    }

    #[test]
    fn a_straight_path_out_of_reach_is_refused_where_it_leaves_the_reach() {
        let arm = Arm::new(RobotModel::Ur10e);
        let down = UnitQuaternion::from_scaled_axis(Vector3::new(PI, 0.0, 0.0));
        let start = Isometry3::from_parts(Translation3::new(500.0, -200.0, 350.0), down);
        let q0 = arm
            .inverse_near(&start, &TABLE_POSE)
            .expect("start reachable");
        let to = Vector3::new(50_000.0, 0.0, 350.0);
        // 5 mm steps, as the cell checks a path.
        let err = follow(&arm, &q0, 10_000, |s| {
            let p = start.translation.vector * (1.0 - s) + to * s;
            Isometry3::from_parts(p.into(), down)
        })
        .expect_err("out of reach");
        // The UR10e reaches about 1.3 m: the path leaves its reach within its first 3%, the
        // arm stretched straight (the elbow's singularity) just before.
        let (ReachError::OutOfReach { percent, .. } | ReachError::Singular { percent, .. }) = err;
        assert!(percent > 0.5 && percent < 3.0, "{percent}");
        let near = Vector3::new(700.0, -100.0, 300.0);
        let q = follow(&arm, &q0, 100, |s| {
            let p = start.translation.vector * (1.0 - s) + near * s;
            Isometry3::from_parts(p.into(), down)
        })
        .expect("within reach");
        assert!((arm.forward(&q).translation.vector - near).norm() < 1e-6);
    }
}
