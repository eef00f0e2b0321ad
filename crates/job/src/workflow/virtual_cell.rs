//! The whole job on the virtual cell: the simulated technician jogs the pin, commissioning,
//! the reference calibration with the taught TCF, then faults and recalibrations, with the
//! ground truth beside every result for the benchmark, the tests and training.

use nalgebra::Isometry3;

use super::Identifiers;
use super::job::{self, Commissioning, Job, JobError as RunError, StudyRun, Unwatched};
use super::record::{NoRecord, RunRecorder};
use crate::geometry::TcfDeviation;
use crate::procedure::sensor_body::SensorBody;
use crate::procedure::{
    CalibrationKind, CalibrationPlan, CalibrationResult, CalibrationSettings, CommissioningPlan,
    CommissioningResult, ProcedureError, Recording,
};
use crate::sim::technician::{self, Technician};
use crate::sim::{Mounted, Scenario, SimError, SimLink, ToolFault};

/// Why the job on the virtual cell could not go on.
#[derive(Debug, thiserror::Error)]
pub enum JobError {
    #[error(transparent)]
    Sim(#[from] SimError),
    #[error("commissioning failed: {0}")]
    Commissioning(RunError),
    #[error("the reference calibration failed: {0}")]
    Reference(RunError),
}

/// A commissioned virtual cell with its reference tool calibrated.
#[derive(Clone)]
pub struct VirtualCell {
    pub scenario: Scenario,
    pub seed: u64,
    pub link: SimLink,
    pub technician: Technician,
    pub commissioning: CommissioningResult,
    pub reference: CalibrationResult,
    pub settings: CalibrationSettings,
    /// The technician's estimate of the tool's half-width, mm (off the truth by a little).
    pub half_width_guess_mm: f64,
    /// What the commissioning and the reference calibration ran and saw (for their traces).
    pub commissioning_run: (CommissioningPlan, Recording),
    pub reference_run: (CalibrationPlan, Recording),
}

/// One recalibration (or check) on the virtual cell, with the truth beside it.
pub struct Recalibration {
    pub fault: Option<ToolFault>,
    pub plan: CalibrationPlan,
    pub result: Result<CalibrationResult, ProcedureError>,
    pub recording: Recording,
    /// The true tool frame during the run.
    pub truth: Isometry3<f64>,
    /// The run's trace.
    pub trace: Option<crate::files::trace::TraceFile>,
}

impl Recalibration {
    /// The applied result's error against the truth.
    pub fn error(&self) -> Option<TcfDeviation> {
        let result = self.result.as_ref().ok()?;
        Some(TcfDeviation::between(&result.flange_from_tool, &self.truth))
    }
}

/// A repeat study on the virtual cell, with the truth beside it.
pub struct RepeatRun {
    pub fault: Option<ToolFault>,
    pub plan: CalibrationPlan,
    pub run: StudyRun,
    /// The true tool frame during the study.
    pub truth: Isometry3<f64>,
}

pub use super::job::tool_guard;

/// The virtual cell's runs as the job records them: where, and under which names.
struct Records<'a> {
    recorder: &'a mut dyn RunRecorder,
    ids: &'a Identifiers,
    source: String,
    watch: Unwatched,
}

impl Records<'_> {
    fn job<'l>(&'l mut self, link: &'l mut SimLink) -> Job<'l> {
        Job {
            link,
            stop: None,
            watch: &mut self.watch,
            recorder: &mut *self.recorder,
            ids: self.ids,
            source: &self.source,
        }
    }
}

impl VirtualCell {
    /// Builds the cell, commissions the sensor with the pin and calibrates the reference tool.
    pub fn commission(
        scenario: Scenario,
        seed: u64,
        settings: CalibrationSettings,
    ) -> Result<Self, JobError> {
        Self::commission_recorded(
            scenario,
            seed,
            settings,
            &mut NoRecord,
            &Identifiers::default(),
        )
    }

    /// The same, each run recorded by `recorder` under `ids`.
    pub fn commission_recorded(
        scenario: Scenario,
        seed: u64,
        settings: CalibrationSettings,
        recorder: &mut dyn RunRecorder,
        ids: &Identifiers,
    ) -> Result<Self, JobError> {
        let mut link = SimLink::new(&scenario, seed)?;
        let mut technician = Technician::new(seed);
        let mut records = Records {
            recorder,
            ids,
            source: Self::source_of(&scenario, seed),
            watch: Unwatched,
        };
        let wiring = link.wiring();
        link.mount(Mounted::Pin);
        let pin = technician::pin_geometry(&scenario);
        let stations = technician.jog_stations(&link.ground_truth_for_tests_and_training(), &pin);
        // The virtual cell's housing is the default one (`SensorBody`'s defaults are its
        // sensor's), checked as the app checks it.
        let request = Commissioning {
            stations,
            pin,
            wiring,
            housing: SensorBody::default(),
            first_move: None,
        };
        let run = records.job(&mut link).commission(&request);
        let commissioning = run.result.map_err(JobError::Commissioning)?;
        let commissioning_plan = job::commissioning_plan(stations, pin, wiring);
        link.mount(Mounted::Tool);
        // The reference is calibrated with a good tool (a new nozzle); a fault the scenario
        // starts with is what the tool suffers afterwards.
        let initial_fault = link.ground_truth_for_tests_and_training().tool_fault;
        link.set_tool_fault(None);
        let taught = technician.taught_tcf(&link);
        let half_width = technician.half_width_guess(&scenario);
        let plan = job::reference_plan(&commissioning, wiring, taught, half_width, settings);
        let reference = records.job(&mut link).calibrate(plan.clone());
        let reference_recording = reference.recording;
        let reference = reference.result.map_err(JobError::Reference)?;
        link.set_tool_fault(initial_fault);
        Ok(VirtualCell {
            scenario,
            seed,
            link,
            technician,
            commissioning,
            reference,
            settings,
            half_width_guess_mm: half_width,
            commissioning_run: (commissioning_plan, run.recording),
            reference_run: (plan, reference_recording),
        })
    }

    /// The cell in words, for the traces of its runs.
    pub fn source(&self) -> String {
        Self::source_of(&self.scenario, self.seed)
    }

    fn source_of(scenario: &Scenario, seed: u64) -> String {
        format!("virtual cell, scenario {}, seed {seed}", scenario.name)
    }

    /// The plan of a recalibration or check against the reference, starting from `current`
    /// (the TCF the robot has now: the reference's, or the last calibration's).
    pub fn plan(&self, kind: CalibrationKind, current: Isometry3<f64>) -> CalibrationPlan {
        job::calibration_plan(
            kind,
            &self.commissioning,
            &self.reference,
            self.link.wiring(),
            current,
            self.half_width_guess_mm,
            self.settings,
        )
    }

    /// Applies `fault` to the tool (`None`: the good tool) and runs a calibration of `kind`
    /// starting from the TCF `current`.
    pub fn recalibrate(
        &mut self,
        fault: Option<ToolFault>,
        kind: CalibrationKind,
        current: Isometry3<f64>,
    ) -> Recalibration {
        self.recalibrate_recorded(fault, kind, current, &mut NoRecord, &Identifiers::default())
    }

    /// The same, the run recorded by `recorder` under `ids`.
    pub fn recalibrate_recorded(
        &mut self,
        fault: Option<ToolFault>,
        kind: CalibrationKind,
        current: Isometry3<f64>,
        recorder: &mut dyn RunRecorder,
        ids: &Identifiers,
    ) -> Recalibration {
        let truth = self.with_fault(fault);
        let plan = self.plan(kind, current);
        let mut records = Records {
            recorder,
            ids,
            source: self.source(),
            watch: Unwatched,
        };
        let run = records.job(&mut self.link).calibrate(plan.clone());
        Recalibration {
            fault,
            plan,
            result: run.result.map_err(|e| match e {
                RunError::Procedure(e) => e,
                RunError::Refused(why) => ProcedureError::Setup(why),
            }),
            recording: run.recording,
            truth,
            trace: run.trace,
        }
    }

    /// Applies `fault` to the tool and runs a repeat study of `runs` calibrations of `kind`
    /// from the TCF `current`, recorded by `recorder` under `ids` as one study.
    #[allow(clippy::too_many_arguments)] // recalibrate's arguments, with the count and progress
    pub fn repeat_study(
        &mut self,
        fault: Option<ToolFault>,
        kind: CalibrationKind,
        current: Isometry3<f64>,
        runs: usize,
        progress: impl FnMut(usize),
        recorder: &mut dyn RunRecorder,
        ids: &Identifiers,
    ) -> RepeatRun {
        let truth = self.with_fault(fault);
        let plan = self.plan(kind, current);
        let mut records = Records {
            recorder,
            ids,
            source: self.source(),
            watch: Unwatched,
        };
        let run = records
            .job(&mut self.link)
            .repeat_study(&plan, runs, progress);
        RepeatRun {
            fault,
            plan,
            run,
            truth,
        }
    }

    /// Applies `fault` to the tool; the true tool frame with it.
    fn with_fault(&mut self, fault: Option<ToolFault>) -> Isometry3<f64> {
        self.link.set_tool_fault(fault);
        self.link
            .ground_truth_for_tests_and_training()
            .flange_from_tool
    }
}
