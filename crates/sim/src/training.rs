//! What only the virtual cell can do, for training and the tests: its simulated technician
//! mounts the pin or the tool and jogs the pin near A, B, C, D; the trainer bends the tool,
//! dirties a lens, knocks a beam or pulls the cable; its ground truth is there to compare
//! results with. A robot has none of it: the app holds any robot link, and this beside it
//! for the virtual cell.

use nalgebra::Isometry3;

use crate::geometry::Beam;
use crate::procedure::{JogStation, PinGeometry};
use crate::robot::{LinkError, LinkState, Motion, MotionId, RobotLink, SafetyStatus, Sample};

use super::technician::{self, Technician};
use super::{GroundTruth, Misalignment, Mounted, Scenario, SimLink, ToolFault};

/// The trainer's and the simulated technician's hands on the virtual cell.
pub trait Training {
    /// The technician mounts the calibration pin or the tool.
    fn mount(&mut self, what: Mounted);
    /// The trainer bends or shortens the tool, or repairs it (`None`).
    fn set_tool_fault(&mut self, fault: Option<ToolFault>);
    /// Dirty lenses on the X and Y receivers, the Y beam turned in its plane (the sensor
    /// knocked), degrees (0: aligned), and the safety system's state the trainer picked.
    fn set_cell_faults(
        &mut self,
        dirty_lens: [bool; 2],
        y_beam_turned_deg: f64,
        safety: SafetyStatus,
    );
    /// The truth about the cell (never for the estimators).
    fn ground_truth(&self) -> GroundTruth;
    /// The trainer pulls the cable: from now on every call fails as a lost link.
    fn pull_cable(&mut self);
    /// Where the technician jogs the pin near A, B, C, D, and the pin.
    fn jog_stations(&mut self) -> ([JogStation; 4], PinGeometry);
}

/// The virtual cell as the app holds it: the link, its technician and its scenario.
pub struct TrainingCell {
    pub link: SimLink,
    pub technician: Technician,
    pub scenario: Scenario,
    /// The TCF its (imagined) robot program uses: the taught one until a TCF is applied, as
    /// a UR robot's registers hold the last published one; and how many were applied.
    pub program_tcf: Isometry3<f64>,
    pub publications: i32,
}

impl TrainingCell {
    /// Applies an accepted TCF to the cell's program, as Apply does on a robot; the
    /// publication's number.
    pub fn publish_tcf(&mut self, tcf: &Isometry3<f64>) -> i32 {
        self.program_tcf = *tcf;
        self.publications += 1;
        self.publications
    }
}

impl Training for TrainingCell {
    fn mount(&mut self, what: Mounted) {
        self.link.mount(what);
    }

    fn set_tool_fault(&mut self, fault: Option<ToolFault>) {
        self.link.set_tool_fault(fault);
    }

    fn set_cell_faults(
        &mut self,
        dirty_lens: [bool; 2],
        y_beam_turned_deg: f64,
        safety: SafetyStatus,
    ) {
        // Only a change acts: a protective stop the cell raised itself stays until the
        // trainer picks a state.
        if self.link.safety_status() != safety {
            self.link.set_safety(safety);
        }
        self.link.set_dirty_lens(Beam::X, dirty_lens[0]);
        self.link.set_dirty_lens(Beam::Y, dirty_lens[1]);
        self.link.set_misalignment(
            Beam::Y,
            (y_beam_turned_deg != 0.0).then_some(Misalignment {
                in_plane_deg: y_beam_turned_deg,
                out_of_plane_deg: 0.0,
            }),
        );
    }

    fn ground_truth(&self) -> GroundTruth {
        self.link.ground_truth_for_tests_and_training()
    }

    fn pull_cable(&mut self) {
        self.link.cut_link("the cable was pulled (training)");
    }

    fn jog_stations(&mut self) -> ([JogStation; 4], PinGeometry) {
        let pin = technician::pin_geometry(&self.scenario);
        let truth = self.link.ground_truth_for_tests_and_training();
        (self.technician.jog_stations(&truth, &pin), pin)
    }
}

impl RobotLink for TrainingCell {
    fn send(&mut self, motion: Motion) -> Result<MotionId, LinkError> {
        self.link.send(motion)
    }
    fn stop(&mut self) -> Result<(), LinkError> {
        self.link.stop()
    }
    fn poll(&mut self, out: &mut Vec<Sample>) -> Result<(), LinkError> {
        self.link.poll(out)
    }
    fn link_state(&self) -> LinkState {
        self.link.link_state()
    }
}
