//! Screen 1, the cell: the cell chosen and the names of the job, the virtual cell's injected
//! faults, and what is known about the connected cell (what it is, what it was connected
//! with, the robot's live state, the beams).

use super::{CellChoice, CellInfo, Identifiers, InjectedFaults, RobotStatus};

/// Screen 1's state.
#[derive(Debug, Clone, Default)]
pub struct CellScreen {
    /// The cell to connect to (the virtual cell or a UR robot's form).
    pub choice: CellChoice,
    /// The cell, sensor and tool names.
    pub identifiers: Identifiers,
    /// The virtual cell's injected faults (the trainer's panel).
    pub faults: InjectedFaults,
    /// The connected cell (`None`: not connected).
    pub connected: Option<CellInfo>,
    /// The cell choice the connected cell was connected with (what a measurement is for).
    pub connected_with: Option<CellChoice>,
    /// The robot's live state while connected (mode, safety, flange, sample rate).
    pub status: Option<RobotStatus>,
    /// The latest beam states (X, Y blocked) and when they were read.
    pub beams: Option<(f64, [bool; 2])>,
}

impl CellScreen {
    /// The worker read the beams (and the robot's state) at `time_s`.
    pub(super) fn beams_read(&mut self, time_s: f64, blocked: [bool; 2], status: RobotStatus) {
        self.beams = Some((time_s, blocked));
        self.status = Some(status);
    }

    /// The link is gone: nothing is connected and the robot's state is unknown.
    pub(super) fn link_lost(&mut self) {
        self.connected = None;
        self.status = None;
    }
}
