//! Which cell a job runs on (the virtual cell or a UR arm) and the faults a trainer injects
//! into the virtual one.

use crate::sim::ToolFault;
use crate::workflow::ur_setup::UrSetup;

/// Which robot the job works with.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case", tag = "kind")]
pub enum CellChoice {
    /// The built-in virtual cell.
    Virtual {
        scenario: String,
        seed: u64,
        /// Simulated seconds per wall-clock second; `None`: as fast as the computer can.
        speed_factor: Option<f64>,
    },
    /// A Universal Robots controller on the network.
    Ur(Box<UrSetup>),
}

impl CellChoice {
    /// Which cell this is, in words, for what is measured on it: the virtual cell's scenario
    /// and seed (its sensor and tool), or the robot's address. The pace is not part of it.
    pub fn site(&self) -> String {
        match self {
            CellChoice::Virtual { scenario, seed, .. } => {
                format!("the virtual cell {scenario}, seed {seed}")
            }
            CellChoice::Ur(setup) => format!("the UR robot at {}", setup.address.trim()),
        }
    }

    /// Which of this choice's connection settings differ from those the cell was connected
    /// with, in words ("scenario", "speed"); they take effect at the next Connect.
    pub fn differs_from_connected(&self, connected: &CellChoice) -> Vec<&'static str> {
        match (self, connected) {
            (
                CellChoice::Virtual {
                    scenario,
                    seed,
                    speed_factor,
                },
                CellChoice::Virtual {
                    scenario: s,
                    seed: d,
                    speed_factor: f,
                },
            ) => [
                (scenario != s, "scenario"),
                (seed != d, "seed"),
                (speed_factor != f, "speed"),
            ]
            .into_iter()
            .filter_map(|(differs, name)| differs.then_some(name))
            .collect(),
            (CellChoice::Ur(now), CellChoice::Ur(then)) => now.connection_differs(then),
            _ => vec!["cell type"],
        }
    }
}

impl Default for CellChoice {
    fn default() -> Self {
        CellChoice::Virtual {
            scenario: "ur10e-nominal".into(),
            seed: 1,
            speed_factor: Some(4.0),
        }
    }
}

/// Faults the trainer injects into the virtual cell.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
#[serde(default)]
pub struct InjectedFaults {
    /// The bent or worn tool (`None`: the good tool).
    pub tool: Option<ToolFault>,
    /// Dirty lens on the X and Y receivers.
    pub dirty_lens: [bool; 2],
    /// The Y beam turned in the beam plane (the sensor knocked), degrees; zero: aligned.
    pub y_beam_turned_deg: f64,
    /// The robot's safety system (a safeguard opened, an emergency stop pressed, ...).
    pub safety: crate::robot::SafetyStatus,
}
