//! The one interface to a robot: send a motion, stop, read samples and status, read the link state.
//!
//! No simulation and no protocol code lives here: `sim::SimLink` and the UR link implement
//! [`RobotLink`]. Units: mm, radians, seconds; poses are `base_from_flange` isometries in mm.

mod motion;
pub mod ur_pose;

pub use motion::{
    CircleMotion, Direction, Limits, LinearPath, Motion, MotionError, PlaneAxes, UR_MAX_ACCEL_MM_S2,
};

use nalgebra::Isometry3;
use thiserror::Error;

/// Identifies one commanded motion. Ids increase by one per accepted motion, starting at 1.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct MotionId(pub u64);

/// The controller's digital inputs, raw as wired: bit `n` is set when input `n` is high.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct DigitalInputs(pub u32);

impl DigitalInputs {
    /// Whether input `bit` is electrically high (bits beyond 31 read low).
    pub fn is_high(self, bit: u8) -> bool {
        bit < 32 && self.0 & (1u32 << bit) != 0
    }

    /// The same inputs with `bit` set to `high` (bits beyond 31 are ignored).
    pub fn with(self, bit: u8, high: bool) -> Self {
        if bit >= 32 {
            return self;
        }
        if high {
            Self(self.0 | (1u32 << bit))
        } else {
            Self(self.0 & !(1u32 << bit))
        }
    }
}

/// What the robot arm is doing as a machine (a subset of UR's robot modes).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RobotMode {
    /// Arm powered off: no motion possible.
    PowerOff,
    /// Powered, brakes engaged.
    Idle,
    /// Powered, brakes released, ready to move.
    Running,
}

/// UR's words for the mode, as the pendant shows them.
impl std::fmt::Display for RobotMode {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            RobotMode::PowerOff => "powered off",
            RobotMode::Idle => "idle (brakes on)",
            RobotMode::Running => "running",
        })
    }
}

/// The safety controller's verdict (UR's safety status, the states a technician must tell
/// apart: each has its own cause and its own way out).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SafetyStatus {
    /// No safety event: motions are accepted.
    #[default]
    Normal,
    /// The reduced safety limits apply: motions are accepted (the robot may run slower).
    Reduced,
    /// A protective stop: the robot stopped; motions are refused until it is unlocked.
    ProtectiveStop,
    /// A safeguard input (door, light curtain, scanner) stopped the robot until it is reset.
    SafeguardStop,
    /// An emergency stop button is pressed (the pendant's or the robot's own).
    EmergencyStop,
    /// The cell's emergency stop input is open.
    SystemEmergencyStop,
    /// The robot is beyond its safety limits and may only be moved back in (recovery mode).
    Recovery,
    /// A safety limit or check was violated: the safety system must be restarted.
    Violation,
    /// The safety system reports a fault: it must be restarted.
    Fault,
}

impl SafetyStatus {
    /// Every state, normal first.
    pub const ALL: [SafetyStatus; 9] = [
        SafetyStatus::Normal,
        SafetyStatus::Reduced,
        SafetyStatus::ProtectiveStop,
        SafetyStatus::SafeguardStop,
        SafetyStatus::EmergencyStop,
        SafetyStatus::SystemEmergencyStop,
        SafetyStatus::Recovery,
        SafetyStatus::Violation,
        SafetyStatus::Fault,
    ];

    /// Whether the robot accepts motions in this state (normal and reduced).
    pub fn allows_motion(self) -> bool {
        matches!(self, SafetyStatus::Normal | SafetyStatus::Reduced)
    }

    /// What the technician does to get out of this state.
    pub fn remedy(self) -> &'static str {
        match self {
            SafetyStatus::Normal | SafetyStatus::Reduced => "nothing to clear",
            SafetyStatus::ProtectiveStop => {
                "inspect the cause, then unlock the protective stop on the teach pendant                  (UR allows it 5 s after the stop)"
            }
            SafetyStatus::SafeguardStop => {
                "close the safeguard (door, light curtain) and reset it, then retry"
            }
            SafetyStatus::EmergencyStop => {
                "release the emergency stop button, then power on and release the brakes"
            }
            SafetyStatus::SystemEmergencyStop => {
                "release the cell's emergency stop and reset it, then power on and release                  the brakes"
            }
            SafetyStatus::Recovery => {
                "move the robot back within its safety limits on the teach pendant (recovery                  mode)"
            }
            SafetyStatus::Violation => {
                "check the safety configuration and what crossed its limits, then restart                  safety on the teach pendant"
            }
            SafetyStatus::Fault => {
                "read the fault in the teach pendant's log, then restart safety (call service                  if it comes back)"
            }
        }
    }
}

/// UR's words for the safety status, as the pendant shows them.
impl std::fmt::Display for SafetyStatus {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            SafetyStatus::Normal => "normal",
            SafetyStatus::Reduced => "reduced mode",
            SafetyStatus::ProtectiveStop => "protective stop",
            SafetyStatus::SafeguardStop => "safeguard stop",
            SafetyStatus::EmergencyStop => "emergency stop",
            SafetyStatus::SystemEmergencyStop => "system emergency stop",
            SafetyStatus::Recovery => "recovery mode",
            SafetyStatus::Violation => "safety violation",
            SafetyStatus::Fault => "safety fault",
        })
    }
}

/// Which commanded motions are executing or over, as of one sample.
///
/// Motions execute in the order they were sent. A motion is *over* when it reached its target
/// or was aborted by a stop; all motions with a smaller id are over too. To wait for "my
/// motion N": wait until [`MotionStatus::is_over`]`(N)`, then ask [`MotionStatus::outcome`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct MotionStatus {
    /// The motion being executed now (also while it decelerates after a stop).
    pub executing: Option<MotionId>,
    /// The most recent motion that is over (completed or aborted).
    pub last_over: Option<MotionId>,
    /// The range of motions aborted by the most recent stop (first, last), inclusive.
    pub last_aborted: Option<(MotionId, MotionId)>,
    /// Whether the flange is commanded to move at this sample.
    pub moving: bool,
}

/// How a motion ended, or that it has not ended yet.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MotionOutcome {
    /// Sent, not started yet (queued behind others).
    Pending,
    /// Executing now.
    Executing,
    /// Reached its target.
    Completed,
    /// Ended early by a stop (possibly never started).
    Aborted,
}

impl MotionStatus {
    /// Whether motion `id` is over (completed or aborted).
    pub fn is_over(&self, id: MotionId) -> bool {
        self.last_over.is_some_and(|last| last >= id)
    }

    /// How motion `id` ended. Reliable for motions sent after the stop before the most recent
    /// one; older aborted motions read as completed.
    pub fn outcome(&self, id: MotionId) -> MotionOutcome {
        if self.executing == Some(id) {
            MotionOutcome::Executing
        } else if !self.is_over(id) {
            MotionOutcome::Pending
        } else if self
            .last_aborted
            .is_some_and(|(first, last)| first <= id && id <= last)
        {
            MotionOutcome::Aborted
        } else {
            MotionOutcome::Completed
        }
    }
}

/// One controller sample, as the robot reports it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    /// Controller time of the sample, s (a multiple of the controller period).
    pub time_s: f64,
    /// The reported actual flange pose in the base frame (mm).
    pub base_from_flange: Isometry3<f64>,
    /// Digital inputs, raw as wired.
    pub inputs: DigitalInputs,
    /// Robot mode.
    pub robot_mode: RobotMode,
    /// Safety status.
    pub safety: SafetyStatus,
    /// Which commanded motion is executing or over.
    pub motion: MotionStatus,
}

/// Whether the link to the robot works.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum LinkState {
    /// Connected: samples arrive, motions can be sent.
    Connected,
    /// The link was lost; `reason` says why. Nothing works until a new link is made.
    Lost { reason: String },
}

/// Why the link refused a request.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum LinkError {
    /// The connection is gone.
    #[error("robot link lost: {reason}; reconnect and restart the procedure")]
    Lost { reason: String },
    /// The robot's safety system holds it (a protective, safeguard or emergency stop, a
    /// violation, a fault).
    #[error("robot stopped by its safety system ({status}): {}", status.remedy())]
    SafetyStop { status: SafetyStatus },
    /// The robot is not powered and running.
    #[error("robot is {mode}, not running; power it on and release the brakes")]
    NotRunning { mode: RobotMode },
    /// The motion itself is not executable.
    #[error("motion refused: {0}")]
    Motion(#[from] MotionError),
}

/// The one interface to a robot, real or simulated. Object safe and `Send`.
pub trait RobotLink: Send {
    /// Queues a motion after the ones already sent; returns its id.
    fn send(&mut self, motion: Motion) -> Result<MotionId, LinkError>;
    /// Decelerates the executing motion to rest along its path and drops the queue.
    /// Samples keep arriving while the robot decelerates.
    fn stop(&mut self) -> Result<(), LinkError>;
    /// Appends the samples that arrived since the last call to `out`.
    fn poll(&mut self, out: &mut Vec<Sample>) -> Result<(), LinkError>;
    /// The state of the link.
    fn link_state(&self) -> LinkState;

    /// Waits a moment after a poll that brought nothing new, so a loop over a real-time link
    /// does not spin; a simulated link whose time only moves when polled need not wait.
    fn wait_after_empty_poll(&mut self) {
        std::thread::sleep(std::time::Duration::from_millis(1));
    }

    /// The latest sample, waited for up to `within`: a poll alone may come back empty from
    /// a live robot that was polled a moment ago. `None` if the robot stayed silent.
    fn next_sample(&mut self, within: std::time::Duration) -> Result<Option<Sample>, LinkError> {
        let start = std::time::Instant::now();
        let mut samples = Vec::new();
        loop {
            self.poll(&mut samples)?;
            if let Some(sample) = samples.pop() {
                return Ok(Some(sample));
            }
            if start.elapsed() >= within {
                return Ok(None);
            }
            std::thread::sleep(std::time::Duration::from_millis(1));
        }
    }
}
