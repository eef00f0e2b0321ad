//! Whole jobs made of procedures, as a technician does them on a cell (commission the sensor,
//! calibrate the reference tool, recalibrate or check the tool after a fault), and the job's
//! vocabulary that the app, the session file, the history and the report share: the cell, the
//! names, the commissioned sensor, the reference tool; the offline analysis of a trace.

pub mod bench;
pub mod cell;
pub mod commissioned;
pub mod identifiers;
pub mod job;
pub mod measured_for;
pub mod record;
pub mod reference;
pub mod repeat;
pub mod trace_analysis;
pub mod ur_setup;
pub mod virtual_cell;

pub use cell::{CellChoice, InjectedFaults};
pub use commissioned::{Commissioned, CommissionedError, FrameDifference, POINT_SIGMA_MM};
pub use identifiers::Identifiers;
pub use measured_for::MeasuredFor;
pub use record::{NoRecord, NotRecorded, RunRecord, RunRecorder};
pub use reference::ReferenceTool;
