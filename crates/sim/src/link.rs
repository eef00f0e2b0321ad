//! `SimLink`: the virtual cell stepping at the controller rate behind the `RobotLink` trait,
//! fast-forward for tests and benchmarks or paced to the wall clock for demos.
//!
//! Ground truth is reachable only through [`SimLink::ground_truth_for_tests_and_training`];
//! estimators must never call it. Noise is translational only: a UR's orientation noise is far
//! below what the beams can see.

use std::time::Instant;

use nalgebra::{Isometry3, Point3, Translation3, Unit, UnitQuaternion, Vector3};
use thiserror::Error;

use super::arm::{ArmErrors, HiddenError};
use super::motion::Executor;
use super::noise::{OuNoise3, Rng};
use super::scenario::{Scenario, ScenarioError, TipKind};
use super::sensor::{self, BeamFaults, BeamLine, Chatter, LoadLatency, Misalignment, Receiver};
use super::tool::{Mounted, PlacedBody, TipShape, ToolBody, ToolFault};
use crate::robot::{
    DigitalInputs, Limits, LinkError, LinkState, Motion, MotionId, RobotLink, RobotMode,
    SafetyStatus, Sample,
};
use crate::signal::{Beam, SensorWiring};

/// Independent random streams, one per noise source.
const STREAM_PATH: u64 = 1;
const STREAM_REPORT: u64 = 2;
const STREAM_DROP: u64 = 3;
const STREAM_RX_X: u64 = 4;
const STREAM_RX_Y: u64 = 5;
const STREAM_LOAD: u64 = 6;

/// How simulated time relates to the wall clock.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Pacing {
    /// Each `poll` advances simulated time by `chunk_s`, as fast as the CPU allows.
    FastForward {
        /// Simulated time per poll, s.
        chunk_s: f64,
    },
    /// `poll` returns the samples up to wall-clock time × `speed_factor`.
    RealTime {
        /// Simulated seconds per wall-clock second.
        speed_factor: f64,
    },
}

/// How far a [`Pacing::RealTime`] cell may fall behind the wall clock, in wall-clock s: a
/// computer too slow for the speed factor (the 10 kHz `ideal` cell at 20x is 200,000
/// samples a second) then runs the cell slower but in step, and a poll after a long pause
/// does not simulate seconds of backlog at once (the app's idle status fell seconds behind).
pub const MAX_LAG_WALL_S: f64 = 0.25;

/// Why a virtual cell cannot be built.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum SimError {
    /// The scenario is unusable.
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    /// The scenario's beams are parallel (no sensor frame).
    #[error("the scenario's beams are parallel; check sensor.epsilon_deg")]
    ParallelBeams,
    /// A pacing parameter is not positive.
    #[error("pacing {what} must be a positive number, got {value}")]
    BadPacing { what: &'static str, value: f64 },
}

/// The truth about the cell: for tests and the training view only, never for estimators.
#[derive(Debug, Clone, PartialEq)]
pub struct GroundTruth {
    /// Sensor frame of the actual beams (faults included), docs/method.md section 1.
    pub base_from_sensor: Isometry3<f64>,
    /// The actual X beam.
    pub x_beam: BeamLine,
    /// The actual Y beam.
    pub y_beam: BeamLine,
    /// Angle between the beams, rad.
    pub epsilon_rad: f64,
    /// Length of the common perpendicular (Y beam above X beam along sensor z), mm.
    pub skew_mm: f64,
    /// What is on the flange.
    pub mounted: Mounted,
    /// Frame of the mounted body's tool point (tip), fault included. For the pin: the centre of
    /// its end face, axes parallel to the flange.
    pub flange_from_tool: Isometry3<f64>,
    /// The tool's frame without its fault (the reference state).
    pub flange_from_tool_good: Isometry3<f64>,
    /// The tool's fault.
    pub tool_fault: Option<ToolFault>,
    /// The mounted body.
    pub body: ToolBody,
    /// Faults of the X and Y beams.
    pub beam_faults: [BeamFaults; 2],
    /// Mean input latency, s.
    pub latency_s: f64,
    /// The true (not reported) flange pose at the latest sample.
    pub base_from_flange: Isometry3<f64>,
    /// How far the arm's own errors (lost motion, drift, kinematic error, vibration) put the
    /// true flange from what its encoders report, at the latest sample.
    pub arm_error: HiddenError,
    /// Time of the latest sample, s.
    pub time_s: f64,
}

/// The virtual cell behind [`RobotLink`].
#[derive(Debug, Clone)]
pub struct SimLink {
    period_s: f64,
    /// Index of the next controller tick to simulate.
    next_tick: u64,
    executor: Executor,
    path_noise: OuNoise3,
    path_prev: Vector3<f64>,
    path_now: Vector3<f64>,
    /// The arm's hidden errors and their values at the previous and the latest tick.
    arm: Option<ArmErrors>,
    arm_prev: HiddenError,
    arm_now: HiddenError,
    load_latency: Option<LoadLatency>,
    report_noise: OuNoise3,
    drop_probability: f64,
    drop_rng: Rng,
    origin: Point3<f64>,
    plane_normal: Unit<Vector3<f64>>,
    nominal_beams: [BeamLine; 2],
    beams: [BeamLine; 2],
    beam_faults: [BeamFaults; 2],
    receivers: [Receiver; 2],
    wiring: SensorWiring,
    tool: ToolBody,
    pin: ToolBody,
    flange_from_tool_good: Isometry3<f64>,
    flange_from_pin: Isometry3<f64>,
    tool_fault: Option<ToolFault>,
    mounted: Mounted,
    /// `flange_from_mounted` and body of what is on the flange, kept current.
    mounted_frame: Isometry3<f64>,
    mounted_body: ToolBody,
    safety: SafetyStatus,
    mode: RobotMode,
    link: LinkState,
    pacing: Pacing,
    ff_until_s: f64,
    wall_start: Option<(Instant, f64)>,
    true_flange: Isometry3<f64>,
}

impl SimLink {
    /// A cell from a scenario and a seed, fast-forward in 10 ms chunks, tool mounted.
    pub fn new(scenario: &Scenario, seed: u64) -> Result<Self, SimError> {
        scenario.validate(&scenario.name)?;
        let r = &scenario.robot;
        let period_s = 1.0 / r.rate_hz;
        let limits = Limits {
            max_speed_mm_s: r.max_speed_mm_s,
            max_accel_mm_s2: r.max_accel_mm_s2,
            max_angular_speed_rad_s: r.max_angular_speed_deg_s.to_radians(),
            max_angular_accel_rad_s2: r.max_angular_accel_deg_s2.to_radians(),
            stop_decel_mm_s2: r.stop_decel_mm_s2,
        };
        let rotvec = Vector3::from(r.start_rotvec_deg).map(f64::to_radians);
        let start = Isometry3::from_parts(
            Translation3::from(Vector3::from(r.start_position_mm)),
            UnitQuaternion::from_scaled_axis(rotvec),
        );
        let n = &scenario.noise;
        let path_noise = OuNoise3::new(
            n.path_sigma_mm,
            n.path_corr_time_ms * 1e-3,
            period_s,
            Rng::new(seed, STREAM_PATH),
        );
        let report_noise = OuNoise3::new(
            n.report_sigma_mm,
            n.report_corr_time_ms * 1e-3,
            period_s,
            Rng::new(seed, STREAM_REPORT),
        );

        let s = &scenario.sensor;
        let origin = Point3::from(Vector3::from(s.origin_mm));
        let (tilt, azimuth) = (
            s.plane_tilt_deg.to_radians(),
            s.plane_tilt_azimuth_deg.to_radians(),
        );
        let p = Vector3::new(
            tilt.sin() * azimuth.cos(),
            tilt.sin() * azimuth.sin(),
            tilt.cos(),
        );
        let tilt_rotation =
            crate::geometry::least_turn(&Vector3::z_axis(), &Unit::new_normalize(p));
        let yaw = s.x_beam_yaw_deg.to_radians();
        let n_dir = tilt_rotation * Vector3::new(yaw.cos(), yaw.sin(), 0.0);
        let o_dir = p.cross(&n_dir);
        let eps = s.epsilon_deg.to_radians();
        let m_dir = n_dir * eps.cos() + o_dir * eps.sin();
        let half_skew = 0.5 * s.skew_mm;
        let nominal_beams = [
            BeamLine {
                point: origin - p * half_skew,
                direction: Unit::new_normalize(n_dir),
                diameter_mm: s.x_beam_diameter_mm,
            },
            BeamLine {
                point: origin + p * half_skew,
                direction: Unit::new_normalize(m_dir),
                diameter_mm: s.y_beam_diameter_mm,
            },
        ];
        let receiver = |stream| {
            Receiver::new(
                s.threshold,
                s.latency_ms * 1e-3,
                s.jitter_ms * 1e-3,
                Rng::new(seed, stream),
            )
        };

        let t = &scenario.tool;
        let tool = ToolBody {
            diameter_mm: t.diameter_mm,
            length_mm: t.length_mm,
            tip: match t.tip {
                TipKind::Flat => TipShape::Flat,
                TipKind::Conical => TipShape::Conical {
                    length_mm: t.cone_length_mm,
                },
            },
            taper_mm: t.taper_mm,
            bow_mm: t.bow_mm,
        };
        let (psi, theta) = (t.tilt_azimuth_deg.to_radians(), t.tilt_deg.to_radians());
        let flange_from_tool_good = Isometry3::from_parts(
            Translation3::from(Vector3::from(t.tcp_mm)),
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), psi)
                * UnitQuaternion::from_axis_angle(&Vector3::x_axis(), theta)
                * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), -psi),
        );
        let pin = ToolBody {
            diameter_mm: scenario.pin.diameter_mm,
            length_mm: scenario.pin.length_mm,
            tip: TipShape::Flat,
            taper_mm: 0.0,
            bow_mm: [0.0, 0.0],
        };
        let flange_from_pin = Isometry3::translation(0.0, 0.0, scenario.pin.length_mm);

        let mut link = Self {
            period_s,
            next_tick: 0,
            executor: Executor::new(start, limits),
            path_prev: path_noise.value(),
            path_now: path_noise.value(),
            path_noise,
            arm: ArmErrors::new(&scenario.arm, start, period_s),
            arm_prev: HiddenError::default(),
            arm_now: HiddenError::default(),
            load_latency: s
                .latency_jumps
                .map(|j| LoadLatency::new(j, Rng::new(seed, STREAM_LOAD))),
            report_noise,
            drop_probability: n.drop_probability,
            drop_rng: Rng::new(seed, STREAM_DROP),
            origin,
            plane_normal: Unit::new_normalize(p),
            nominal_beams,
            beams: nominal_beams,
            beam_faults: [scenario.faults.x_beam, scenario.faults.y_beam],
            receivers: [receiver(STREAM_RX_X), receiver(STREAM_RX_Y)],
            wiring: SensorWiring {
                x_beam_input: s.x_beam_input,
                y_beam_input: s.y_beam_input,
                active_low: s.active_low,
            },
            tool,
            pin,
            flange_from_tool_good,
            flange_from_pin,
            tool_fault: scenario.faults.tool,
            mounted: Mounted::Tool,
            mounted_frame: flange_from_tool_good,
            mounted_body: tool,
            safety: SafetyStatus::Normal,
            mode: RobotMode::Running,
            link: LinkState::Connected,
            pacing: Pacing::FastForward { chunk_s: 0.010 },
            ff_until_s: 0.0,
            wall_start: None,
            true_flange: start,
        };
        link.update_beams();
        link.update_mount();
        if sensor::base_from_sensor(&link.beams[0], &link.beams[1]).is_none() {
            return Err(SimError::ParallelBeams);
        }
        Ok(link)
    }

    /// A cell from a built-in scenario name or a scenario file path.
    pub fn from_scenario(name_or_path: &str, seed: u64) -> Result<Self, SimError> {
        Self::new(&Scenario::load(name_or_path)?, seed)
    }

    /// The same cell with another pacing.
    pub fn with_pacing(mut self, pacing: Pacing) -> Result<Self, SimError> {
        let (what, value) = match pacing {
            Pacing::FastForward { chunk_s } => ("chunk_s", chunk_s),
            Pacing::RealTime { speed_factor } => ("speed_factor", speed_factor),
        };
        if !(value.is_finite() && value > 0.0) {
            return Err(SimError::BadPacing { what, value });
        }
        self.pacing = pacing;
        self.wall_start = None;
        Ok(self)
    }

    /// The controller period, s.
    pub fn period_s(&self) -> f64 {
        self.period_s
    }

    /// Simulated time, s: that of the latest sample (zero before the first). A motion sent
    /// now starts at this time.
    pub fn time_s(&self) -> f64 {
        self.next_tick.saturating_sub(1) as f64 * self.period_s
    }

    /// The commanded flange pose now, without noise: what a controller reports as its
    /// target pose.
    pub fn target_pose(&self) -> Isometry3<f64> {
        self.executor.target_pose()
    }

    /// Where the commanded flange will be when every motion sent so far is done: where a
    /// controller plans the next motion from.
    pub fn planned_end_pose(&self) -> Isometry3<f64> {
        self.executor.planned_end()
    }

    /// Stops along the path as [`RobotLink::stop`] does, decelerating the pivot at
    /// `decel_mm_s2` (a controller's `stopl(a)`) instead of the robot's stop deceleration.
    pub fn stop_at(&mut self, decel_mm_s2: f64) -> Result<(), LinkError> {
        self.check_link()?;
        self.executor.stop_at(decel_mm_s2);
        Ok(())
    }

    /// How the receivers are wired (what the technician wired, not ground truth).
    pub fn wiring(&self) -> SensorWiring {
        self.wiring
    }

    /// The robot's limits.
    pub fn limits(&self) -> Limits {
        *self.executor.limits()
    }

    /// The truth about the cell. For tests and the training view only.
    pub fn ground_truth_for_tests_and_training(&self) -> GroundTruth {
        let [x_beam, y_beam] = self.beams;
        // Beams are never parallel: checked at construction, misalignments are bounded.
        let base_from_sensor =
            sensor::base_from_sensor(&x_beam, &y_beam).unwrap_or_else(Isometry3::identity);
        let (p, q) =
            sensor::closest_points(&x_beam, &y_beam).unwrap_or((x_beam.point, x_beam.point));
        GroundTruth {
            base_from_sensor,
            x_beam,
            y_beam,
            epsilon_rad: x_beam
                .direction
                .dot(&y_beam.direction)
                .clamp(-1.0, 1.0)
                .acos(),
            skew_mm: (q - p).dot(&(base_from_sensor.rotation * Vector3::z())),
            mounted: self.mounted,
            flange_from_tool: self.mounted_frame,
            flange_from_tool_good: self.flange_from_tool_good,
            tool_fault: self.tool_fault,
            body: self.mounted_body,
            beam_faults: self.beam_faults,
            latency_s: self.receivers[0].latency_s,
            base_from_flange: self.true_flange,
            arm_error: self.arm_now,
            time_s: self.time_s(),
        }
    }

    /// Mounts the tool or the calibration pin (by hand, in reality).
    pub fn mount(&mut self, what: Mounted) {
        self.mounted = what;
        self.update_mount();
    }

    /// Applies (or with `None` removes) a tool fault.
    pub fn set_tool_fault(&mut self, fault: Option<ToolFault>) {
        self.tool_fault = fault;
        self.update_mount();
    }

    /// A dirty lens: the receiver reads blocked all the time.
    pub fn set_dirty_lens(&mut self, beam: Beam, dirty: bool) {
        self.beam_faults[index(beam)].dirty_lens = dirty;
    }

    /// A chattering receiver (or `None` for a good one).
    pub fn set_chatter(&mut self, beam: Beam, chatter: Option<Chatter>) {
        self.beam_faults[index(beam)].chatter = chatter;
    }

    /// A misaligned beam (or `None` for the aligned one).
    pub fn set_misalignment(&mut self, beam: Beam, misalignment: Option<Misalignment>) {
        self.beam_faults[index(beam)].misalignment = misalignment;
        self.update_beams();
    }

    /// A protective stop: the robot decelerates and refuses motions until unlocked.
    pub fn trigger_protective_stop(&mut self) {
        self.executor.stop();
        self.safety = SafetyStatus::ProtectiveStop;
    }

    /// The safety system's state now.
    pub fn safety_status(&self) -> SafetyStatus {
        self.safety
    }

    /// The safety system's state, as a trainer sets it: a stop decelerates the robot and
    /// refuses motions until the state is normal (or reduced) again.
    pub fn set_safety(&mut self, status: SafetyStatus) {
        if !status.allows_motion() && self.safety.allows_motion() {
            self.executor.stop();
        }
        self.safety = status;
    }

    /// Unlocks a protective stop (on the teach pendant, in reality).
    pub fn unlock_protective_stop(&mut self) {
        if self.safety == SafetyStatus::ProtectiveStop {
            self.safety = SafetyStatus::Normal;
        }
    }

    /// Sets the robot mode (power off, brakes on, ...); leaving `Running` stops the robot.
    pub fn set_robot_mode(&mut self, mode: RobotMode) {
        if mode != RobotMode::Running {
            self.executor.stop();
        }
        self.mode = mode;
    }

    /// Cuts the link: every later call fails with [`LinkError::Lost`].
    pub fn cut_link(&mut self, reason: &str) {
        self.link = LinkState::Lost {
            reason: reason.to_owned(),
        };
    }

    fn update_beams(&mut self) {
        for i in 0..2 {
            self.beams[i] = match &self.beam_faults[i].misalignment {
                Some(m) => {
                    sensor::misaligned(&self.nominal_beams[i], m, &self.origin, &self.plane_normal)
                }
                None => self.nominal_beams[i],
            };
        }
    }

    fn update_mount(&mut self) {
        (self.mounted_frame, self.mounted_body) = match self.mounted {
            Mounted::Tool => {
                let frame = match &self.tool_fault {
                    Some(f) => self.flange_from_tool_good * f.transform(),
                    None => self.flange_from_tool_good,
                };
                let mut body = self.tool;
                if let Some(f) = &self.tool_fault {
                    body.length_mm = (body.length_mm + f.length_change_mm).max(1e-3);
                }
                (frame, body)
            }
            Mounted::Pin => (self.flange_from_pin, self.pin),
        };
    }

    /// The flange pose the encoders see at `t` within the current tick interval: commanded
    /// plus path noise (what the controller reports, before its report noise).
    fn seen_flange_at(&self, t: f64, t_prev: f64) -> Isometry3<f64> {
        let mut pose = self.executor.pose_at(t);
        let a = ((t - t_prev) / self.period_s).clamp(0.0, 1.0);
        pose.translation.vector += self.path_prev + (self.path_now - self.path_prev) * a;
        pose
    }

    /// The true flange pose at `t` within the current tick interval: what the encoders see,
    /// moved by the arm's hidden errors.
    fn true_flange_at(&self, t: f64, t_prev: f64) -> Isometry3<f64> {
        let seen = self.seen_flange_at(t, t_prev);
        match self.arm {
            None => seen,
            Some(_) => {
                let a = ((t - t_prev) / self.period_s).clamp(0.0, 1.0);
                self.arm_prev.lerp(&self.arm_now, a).apply(&seen)
            }
        }
    }

    fn senses_blocked(&self, i: usize, base_from_flange: &Isometry3<f64>, t: f64) -> bool {
        let faults = &self.beam_faults[i];
        if faults.dirty_lens {
            return true;
        }
        let body = PlacedBody::new(&self.mounted_body, &(base_from_flange * self.mounted_frame));
        let beam = &self.beams[i];
        let light_lost = (faults.light_loss_per_min * t.max(0.0) / 60.0).min(0.99);
        self.receivers[i].senses_blocked(
            sensor::blocked_fraction(beam, &body),
            beam.diameter_mm,
            light_lost,
        )
    }

    /// Simulates one controller tick; returns its sample unless it was dropped.
    fn tick(&mut self) -> Option<Sample> {
        let k = self.next_tick;
        self.next_tick += 1;
        let t = k as f64 * self.period_s;
        let t_prev = t - self.period_s;
        self.executor.advance(t);
        self.path_prev = self.path_now;
        self.path_now = self.path_noise.step();
        if let Some(arm) = &mut self.arm {
            self.arm_prev = self.arm_now;
            self.arm_now = arm.step(t, &self.executor.pose_at(t));
            if k == 0 {
                self.arm_prev = self.arm_now;
            }
        }
        let seen = self.seen_flange_at(t, t_prev);
        let true_flange = self.true_flange_at(t, t_prev);
        let mut inputs = DigitalInputs::default();
        for (i, beam) in Beam::BOTH.into_iter().enumerate() {
            let now = self.senses_blocked(i, &true_flange, t);
            let chatter = self.beam_faults[i].chatter;
            if k == 0 {
                // Power-on state: no edge, no latency.
                self.receivers[i].sensed = now;
                self.receivers[i].switched(f64::NEG_INFINITY, now, None, None);
            } else {
                if now != self.receivers[i].sensed {
                    let t_c = self.crossing(i, t_prev, t, now);
                    let load = self.load_latency.as_mut().map(|l| l.at(t_c));
                    self.receivers[i].switched(t_c, now, chatter.as_ref(), load);
                }
                self.receivers[i].maybe_glitch(t_prev, t, chatter.as_ref());
            }
            let blocked = self.receivers[i].output_at(t);
            let bit = match beam {
                Beam::X => self.wiring.x_beam_input,
                Beam::Y => self.wiring.y_beam_input,
            };
            inputs = inputs.with(bit, blocked != self.wiring.active_low);
        }
        self.true_flange = true_flange;
        // The controller reports what its encoders see, with its own noise: not the arm's
        // hidden errors.
        let mut reported = seen;
        reported.translation.vector += self.report_noise.step();
        if self.drop_rng.chance(self.drop_probability) {
            return None;
        }
        Some(Sample {
            time_s: t,
            base_from_flange: reported,
            inputs,
            robot_mode: self.mode,
            safety: self.safety,
            motion: self.executor.status(),
        })
    }

    /// The instant in `(t0, t1]` where receiver `i` switches to `to`, by bisection.
    fn crossing(&self, i: usize, t0: f64, t1: f64, to: bool) -> f64 {
        let (mut lo, mut hi) = (t0, t1);
        while hi - lo > 1e-10 {
            let mid = 0.5 * (lo + hi);
            if self.senses_blocked(i, &self.true_flange_at(mid, t0), mid) == to {
                hi = mid;
            } else {
                lo = mid;
            }
        }
        hi
    }

    fn check_link(&self) -> Result<(), LinkError> {
        match &self.link {
            LinkState::Connected => Ok(()),
            LinkState::Lost { reason } => Err(LinkError::Lost {
                reason: reason.clone(),
            }),
        }
    }

    /// Simulates up to simulated time `until_s`, appending the samples.
    fn run_until(&mut self, until_s: f64, out: &mut Vec<Sample>) {
        while (self.next_tick as f64) * self.period_s <= until_s + 1e-9 {
            if let Some(s) = self.tick() {
                out.push(s);
            }
        }
    }
}

fn index(beam: Beam) -> usize {
    match beam {
        Beam::X => 0,
        Beam::Y => 1,
    }
}

impl RobotLink for SimLink {
    fn send(&mut self, motion: Motion) -> Result<MotionId, LinkError> {
        self.check_link()?;
        if !self.safety.allows_motion() {
            return Err(LinkError::SafetyStop {
                status: self.safety,
            });
        }
        if self.mode != RobotMode::Running {
            return Err(LinkError::NotRunning { mode: self.mode });
        }
        Ok(self.executor.send(motion)?)
    }

    fn stop(&mut self) -> Result<(), LinkError> {
        self.check_link()?;
        self.executor.stop();
        Ok(())
    }

    fn poll(&mut self, out: &mut Vec<Sample>) -> Result<(), LinkError> {
        self.check_link()?;
        match self.pacing {
            Pacing::FastForward { chunk_s } => {
                self.ff_until_s = self.ff_until_s.max(self.time_s()) + chunk_s;
                self.run_until(self.ff_until_s, out);
            }
            Pacing::RealTime { speed_factor } => {
                let now = Instant::now();
                let (wall0, sim0) = *self.wall_start.get_or_insert((now, self.time_s()));
                let mut until = sim0 + now.duration_since(wall0).as_secs_f64() * speed_factor;
                let most = self.time_s() + MAX_LAG_WALL_S * speed_factor;
                if until > most {
                    // Too far behind (a busy computer, or a long time between polls): the
                    // cell's clock slips instead of simulating the whole backlog at once.
                    until = most;
                    self.wall_start = Some((now, until));
                }
                self.run_until(until, out);
            }
        }
        Ok(())
    }

    fn link_state(&self) -> LinkState {
        self.link.clone()
    }
}
