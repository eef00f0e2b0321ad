//! The virtual controller's cell adapter: the one place where the virtual controller touches
//! `sim` (the virtual cell), paced to the wall clock.
//!
//! Everything the controller needs from the cell goes through [`VirtualCell`], so a change of
//! the simulator's API is a change here only. The cell moves the flange; the arm's joints
//! follow it here, by the robot model's kinematics ([`super::kinematics`]), and a motion the
//! arm could not make (out of reach, through a singularity, past a joint limit) is refused
//! before the cell starts it.

use std::time::Instant;

use nalgebra::Isometry3;

use crate::robot::{LinearPath, LinkError, Motion, MotionId, RobotLink, Sample};
use crate::sim::{GroundTruth, Mounted, Pacing, Scenario, SimLink};

use super::kinematics::{self, Arm, Joints, ReachError, RobotModel};

/// How far the cell may fall behind the wall clock, simulated s (see [`VirtualCell::tick`]).
pub const MAX_LAG_S: f64 = 0.25;

/// Why the cell does not take a motion.
#[derive(Debug, thiserror::Error)]
pub enum CellError {
    #[error(transparent)]
    Link(#[from] LinkError),
    #[error(transparent)]
    Reach(#[from] ReachError),
}

/// The arm's joints as of the latest tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArmJoints {
    /// The joints that put the flange where it is (`actual_q`), rad.
    pub actual: Joints,
    /// The joints of the commanded flange pose (`target_q`), rad.
    pub target: Joints,
    /// Joint speeds (`actual_qd`), rad/s.
    pub speed: Joints,
    /// Commanded joint speeds (`target_qd`), rad/s.
    pub target_speed: Joints,
}

/// The joints are worked out at most this often, s of controller time.
const JOINT_PERIOD_S: f64 = 0.002;

/// ... and while no client streams them.
const JOINT_PERIOD_IDLE_S: f64 = 0.1;

/// How many samples' joints are kept.
const RECENT: usize = 16;

/// How finely a path is checked for reach: a step per this much travel, mm.
const CHECK_STEP_MM: f64 = 5.0;
/// ... and per this much turn, rad (2°).
const CHECK_STEP_RAD: f64 = 0.035;
/// The most checking steps of one motion (a 50 m path is checked every 5 mm still, and fails
/// within its first few hundred).
const MAX_CHECK_STEPS: usize = 20_000;

/// The virtual cell behind the controller.
#[derive(Debug)]
pub struct VirtualCell {
    link: SimLink,
    rate_hz: f64,
    cb3: bool,
    start_pose: Isometry3<f64>,
    speed_factor: f64,
    /// The wall-clock instant and the simulated time the pacing counts from.
    wall_start: Option<(Instant, f64)>,
    arm: Arm,
    joints: ArmJoints,
    /// The joints of the latest samples, by sample time (a tick may bring more than one).
    recent: std::collections::VecDeque<(f64, ArmJoints)>,
    /// The commanded pose the target joints were worked out for.
    target_pose_then: Option<Isometry3<f64>>,
    /// Simulated time of the latest tick, s.
    time_s: f64,
    /// ... and of the joints' latest update.
    joints_time_s: f64,
    /// A client streams joint fields: the joints are worked out at the full rate.
    joints_streamed: bool,
}

impl VirtualCell {
    /// The built-in or file scenario `name` at `seed`, paced to the wall clock: `speed_factor`
    /// simulated seconds per wall-clock second (1 for a real-time controller), with the arm
    /// of the scenario's series (see [`VirtualCell::with_model`]).
    pub fn new(name: &str, seed: u64, speed_factor: f64) -> Result<Self, String> {
        Self::with_model(name, seed, speed_factor, None)
    }

    /// As [`VirtualCell::new`], with the arm `model` (`None`: a UR10e for an e-Series scenario, a UR10 for a CB3 one);
    /// its series must suit the scenario's rate (125 Hz CB3, else e-Series), and the
    /// scenario's start pose must be within its reach.
    pub fn with_model(
        name: &str,
        seed: u64,
        speed_factor: f64,
        model: Option<RobotModel>,
    ) -> Result<Self, String> {
        let scenario = Scenario::load(name).map_err(|e| e.to_string())?;
        let rate_hz = scenario.robot.rate_hz;
        // A CB3 scenario is one at the CB3's 125 Hz.
        let cb3 = rate_hz < 250.0;
        let model = model.unwrap_or(if cb3 {
            RobotModel::Ur10
        } else {
            RobotModel::Ur10e
        });
        if model.is_e_series() == cb3 {
            return Err(format!(
                "the {model} is {} arm, but scenario {name} is {} cell ({rate_hz} Hz): choose {}",
                if cb3 { "an e-Series" } else { "a CB3" },
                if cb3 { "a CB3" } else { "an e-Series" },
                if cb3 {
                    "UR3, UR5 or UR10"
                } else {
                    "UR3e, UR5e, UR10e or UR16e"
                }
            ));
        }
        if !(speed_factor.is_finite() && speed_factor > 0.0) {
            return Err(format!(
                "the speed factor must be a positive number, got {speed_factor}"
            ));
        }
        // The cell is stepped one controller tick at a time (see `tick`); the pacing to the
        // wall clock is done here.
        let period_s = 1.0 / rate_hz;
        let link = SimLink::new(&scenario, seed)
            .and_then(|l| l.with_pacing(Pacing::FastForward { chunk_s: period_s }))
            .map_err(|e| e.to_string())?;
        let start_pose = link.ground_truth_for_tests_and_training().base_from_flange;
        let arm = Arm::new(model);
        let start_joints = arm
            .inverse_near(&start_pose, &kinematics::TABLE_POSE)
            .ok_or_else(|| {
                let p = start_pose.translation.vector;
                format!(
                    "scenario {name}'s start pose ({:.0}, {:.0}, {:.0}) mm is out of the {model}'s \
                     reach (about {:.0} mm): choose a larger arm",
                    p.x,
                    p.y,
                    p.z,
                    model.reach_mm()
                )
            })?;
        Ok(VirtualCell {
            time_s: link.time_s(),
            joints_time_s: link.time_s(),
            joints_streamed: false,
            link,
            cb3,
            rate_hz,
            start_pose,
            speed_factor,
            wall_start: None,
            arm,
            target_pose_then: None,
            recent: std::collections::VecDeque::with_capacity(RECENT),
            joints: ArmJoints {
                actual: start_joints,
                target: start_joints,
                speed: [0.0; 6],
                target_speed: [0.0; 6],
            },
        })
    }

    /// The arm's model.
    pub fn model(&self) -> RobotModel {
        self.arm.model
    }

    /// The arm's kinematics.
    pub fn arm(&self) -> &Arm {
        &self.arm
    }

    /// The cell's time at its latest tick, s (the controller's clock).
    pub fn time_s(&self) -> f64 {
        self.time_s
    }

    /// Whether a client streams joint fields (the joints are then worked out every 2 ms).
    pub fn set_joints_streamed(&mut self, streamed: bool) {
        self.joints_streamed = streamed;
    }

    /// The joints as of the latest tick.
    pub fn joints(&self) -> ArmJoints {
        self.joints
    }

    /// The joints of the sample at `time_s` (one of the latest ticks'), else the latest.
    pub fn joints_at(&self, time_s: f64) -> ArmJoints {
        self.recent
            .iter()
            .rev()
            .find(|(t, _)| *t == time_s)
            .map_or(self.joints, |(_, j)| *j)
    }

    /// The controller rate, Hz.
    pub fn rate_hz(&self) -> f64 {
        self.rate_hz
    }

    /// Whether the scenario is a CB3 controller (software 3.x) rather than e-Series.
    pub fn is_cb3(&self) -> bool {
        self.cb3
    }

    /// The flange pose the cell starts at.
    pub fn start_pose(&self) -> Isometry3<f64> {
        self.start_pose
    }

    /// Runs one controller tick if one is due by the wall clock, appending its sample;
    /// `Ok(false)` when the cell is up to date.
    ///
    /// One tick at a time, because a real controller runs the program every tick: after a
    /// moment in which this process was not scheduled, the cell catches up tick by tick and
    /// the program still sees every sample and acts on the tick after a register changed,
    /// instead of once after the whole catch-up.
    ///
    /// A machine too busy to keep the pace falls behind by at most [`MAX_LAG_S`]; beyond, the
    /// cell's clock slips (the whole cell pauses), so the backlog never grows without end.
    pub fn tick(&mut self, out: &mut Vec<Sample>) -> Result<bool, LinkError> {
        let now = Instant::now();
        let (wall0, sim0) = *self.wall_start.get_or_insert((now, self.link.time_s()));
        let mut due_s = sim0 + now.duration_since(wall0).as_secs_f64() * self.speed_factor;
        if due_s - self.link.time_s() > MAX_LAG_S {
            due_s = self.link.time_s() + MAX_LAG_S;
            self.wall_start = Some((now, due_s));
        }
        if self.link.time_s() + 1.0 / self.rate_hz > due_s + 1e-9 {
            return Ok(false);
        }
        let before = out.len();
        self.link.poll(out)?;
        for &sample in &out[before..] {
            self.follow_joints(&sample);
            if self.recent.len() == RECENT {
                self.recent.pop_front();
            }
            self.recent.push_back((sample.time_s, self.joints));
        }
        Ok(out.len() > before)
    }

    /// The joints after the flange moved to where `sample` has it: the solution nearest the
    /// joints before (the arm moves continuously; the motions were checked to stay clear of
    /// singularities and limits when they were sent).
    fn follow_joints(&mut self, sample: &Sample) {
        // Worked out every 2 ms of controller time while a client streams joint fields (a
        // real controller's 500 Hz; a faster cell, the 10 kHz `ideal` one, keeps its latest
        // 2 ms step's in between), else every 100 ms (the state stream's 10 Hz): the inverse
        // kinematics costs, and the tracking of the nearest solution needs no more.
        self.time_s = sample.time_s;
        let dt = sample.time_s - self.joints_time_s;
        let period = if self.joints_streamed {
            JOINT_PERIOD_S
        } else {
            JOINT_PERIOD_IDLE_S
        };
        if dt < period - 1e-9 {
            return;
        }
        self.joints_time_s = sample.time_s;
        let before = self.joints;
        let actual = self
            .arm
            .inverse_near(&sample.base_from_flange, &before.actual)
            .unwrap_or(before.actual);
        // The commanded pose is still while the arm stands: its joints then stay.
        let target_pose = self.link.target_pose();
        let target = if self.target_pose_then == Some(target_pose) {
            before.target
        } else {
            self.target_pose_then = Some(target_pose);
            self.arm
                .inverse_near(&target_pose, &before.target)
                .unwrap_or(before.target)
        };
        let speed = |now: &Joints, then: &Joints| -> Joints {
            if dt > 0.0 {
                std::array::from_fn(|i| (now[i] - then[i]) / dt)
            } else {
                [0.0; 6]
            }
        };
        self.joints = ArmJoints {
            speed: speed(&actual, &before.actual),
            target_speed: speed(&target, &before.target),
            actual,
            target,
        };
    }

    /// Checks that the arm can follow `motion` from where the flange will be when the motions
    /// sent so far are done: each pose along its path has a joint solution within the joint
    /// limits, reached without a jump of a joint (a singularity).
    fn check_reach(&self, motion: &Motion) -> Result<(), ReachError> {
        let start = self.link.planned_end_pose();
        let Some(q0) = self.arm.inverse_near(&start, &self.joints.target) else {
            return kinematics::follow(&self.arm, &self.joints.target, 1, |_| start).map(|_| ());
        };
        // A target out of reach is named as such, not as the singularity of the stretched
        // arm the path meets on the way there.
        let end = match motion {
            Motion::Linear { to, .. } => Some(*to),
            Motion::Circle(_) => None,
        };
        if let Some(end) = end
            && self.arm.solutions(&end, q0[5]).is_empty()
        {
            return kinematics::follow(&self.arm, &q0, 1, |_| end).map(|_| ());
        }
        let steps = |travel_mm: f64, turn_rad: f64| {
            let n = (travel_mm / CHECK_STEP_MM + turn_rad / CHECK_STEP_RAD).ceil();
            if n.is_finite() {
                (n as usize).clamp(1, MAX_CHECK_STEPS)
            } else {
                MAX_CHECK_STEPS
            }
        };
        match motion {
            Motion::Linear {
                to,
                pivot_in_flange,
                ..
            } => {
                let path = LinearPath::new(&start, to, pivot_in_flange);
                let n = steps(
                    path.length_mm() + (to.translation.vector - start.translation.vector).norm(),
                    path.turn_rad(),
                );
                kinematics::follow(&self.arm, &q0, n, |s| path.base_from_flange(s)).map(|_| ())
            }
            Motion::Circle(c) => {
                let sweep = c.sweep_rad();
                let n = steps(c.radius_mm * sweep.abs(), 0.0);
                let rotation = start.rotation;
                kinematics::follow(&self.arm, &q0, n, |s| {
                    let pivot = c
                        .point_at(c.start_angle_rad + sweep * s)
                        .unwrap_or(c.centre);
                    let origin = pivot.coords - rotation * c.pivot_in_flange;
                    Isometry3::from_parts(origin.into(), rotation)
                })
                .map(|_| ())
            }
        }
    }

    /// The robot's tool speed and acceleration limits.
    pub fn limits(&self) -> crate::robot::Limits {
        self.link.limits()
    }

    /// The commanded flange pose now (the controller's target pose).
    pub fn target_pose(&self) -> Isometry3<f64> {
        self.link.target_pose()
    }

    /// Where the flange will be when every motion sent so far is done.
    pub fn planned_end_pose(&self) -> Isometry3<f64> {
        self.link.planned_end_pose()
    }

    /// Queues a motion the arm can make (see [`VirtualCell::check_reach`]).
    pub fn send(&mut self, motion: Motion) -> Result<MotionId, CellError> {
        motion.check(&self.link.limits()).map_err(LinkError::from)?;
        self.check_reach(&motion)?;
        Ok(self.link.send(motion)?)
    }

    /// Stops along the path.
    pub fn stop(&mut self) {
        let _ = self.link.stop();
    }

    /// Stops along the path, the pivot decelerating at `decel_mm_s2` (`stopl(a)`).
    pub fn stop_at(&mut self, decel_mm_s2: f64) {
        let _ = self.link.stop_at(decel_mm_s2);
    }

    /// A protective stop, as the safety system would raise it.
    pub fn trigger_protective_stop(&mut self) {
        self.link.trigger_protective_stop();
    }

    /// Unlocks a protective stop.
    pub fn unlock_protective_stop(&mut self) {
        self.link.unlock_protective_stop();
    }

    /// Mounts the tool or the calibration pin (by hand, in reality).
    pub fn mount(&mut self, what: Mounted) {
        self.link.mount(what);
    }

    /// Bends or shortens the tool (a collision, a worn nozzle), or repairs it with `None`.
    pub fn set_tool_fault(&mut self, fault: Option<crate::sim::ToolFault>) {
        self.link.set_tool_fault(fault);
    }

    /// The truth about the cell, for tests and training only.
    pub fn ground_truth_for_tests_and_training(&self) -> GroundTruth {
        self.link.ground_truth_for_tests_and_training()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_joints_put_the_flange_where_each_sample_has_it() {
        let mut cell = VirtualCell::new("ur10e-nominal", 1, 1000.0).expect("cell");
        cell.set_joints_streamed(true);
        let start = cell.start_pose();
        let to = Isometry3::from_parts(
            (start.translation.vector + nalgebra::Vector3::new(30.0, 20.0, -40.0)).into(),
            start.rotation,
        );
        cell.send(Motion::Linear {
            to,
            pivot_in_flange: nalgebra::Vector3::zeros(),
            speed_mm_s: 100.0,
            accel_mm_s2: 1000.0,
        })
        .expect("send");
        let mut checked = 0;
        let t0 = Instant::now();
        while checked < 300 && t0.elapsed().as_secs() < 20 {
            let mut out = Vec::new();
            if cell.tick(&mut out).expect("tick") {
                let sample = out.last().expect("sample");
                let fk = cell.arm().forward(&cell.joints_at(sample.time_s).actual);
                let d = (fk.translation.vector - sample.base_from_flange.translation.vector).norm();
                assert!(
                    d < 1e-3,
                    "tick {checked}: FK is {d} mm off ({} samples)",
                    out.len()
                );
                checked += 1;
            }
        }
        assert!(checked >= 300);
    }
}

#[cfg(test)]
mod cost {
    use super::*;

    #[test]
    #[ignore = "a measurement: cargo test --lib cell_tick_cost -- --ignored --nocapture"]
    fn cell_tick_cost() {
        let scenario = Scenario::load("ideal").unwrap();
        let mut bare = SimLink::new(&scenario, 1)
            .unwrap()
            .with_pacing(Pacing::FastForward { chunk_s: 1e-4 })
            .unwrap();
        let mut cell = VirtualCell::new("ideal", 1, 1e6).unwrap();
        let n = 20_000;
        let t = Instant::now();
        let mut out = Vec::new();
        for _ in 0..n {
            out.clear();
            bare.poll(&mut out).unwrap();
        }
        let bare_s = t.elapsed().as_secs_f64();
        let t = Instant::now();
        let mut ticks = 0;
        while ticks < n {
            out.clear();
            if cell.tick(&mut out).unwrap() {
                ticks += 1;
            }
        }
        let cell_s = t.elapsed().as_secs_f64();
        println!("bare {bare_s:.3} s, cell {cell_s:.3} s for {n} ticks");
    }
}
