//! The virtual cell: robot, tool and cross-laser sensor, imperfections included, seeded so the
//! same scenario and seed give the same samples bit for bit.
//!
//! Drive it through [`SimLink`] as a [`crate::robot::RobotLink`]. The truth about the cell is
//! reachable only through [`SimLink::ground_truth_for_tests_and_training`].
#![forbid(unsafe_code)]

use tcfcal_core::{geometry, procedure, robot, signal};

pub mod arm;
mod link;
pub mod motion;
pub mod noise;
pub mod scenario;
pub mod sensor;
pub mod technician;
pub mod tool;
pub mod training;

pub use arm::{ArmSpec, HiddenError};
pub use link::{GroundTruth, MAX_LAG_WALL_S, Pacing, SimError, SimLink};
pub use scenario::{Scenario, ScenarioError};
pub use sensor::{BeamFaults, BeamLine, Chatter, LatencyJumps, Misalignment};
pub use tool::{Mounted, TipShape, ToolBody, ToolFault};
