//! The job every cell shares, real or virtual, as one piece of code that the window's worker
//! and every command run: commission the sensor with the pin (checked against the motion
//! guard and the sensor's housing, and on a robot the first move from where the flange is,
//! before anything moves), calibrate the reference tool with its taught TCF, recalibrate or
//! check against it, the repeat study; each run's trace, and its record for the history
//! through [`RunRecorder`].

use std::time::Duration;

use nalgebra::Isometry3;

use super::Identifiers;
use super::record::{NotRecorded, RunKind, RunOutcome, RunRecord, RunRecorder, Tolerance};
use super::repeat::{MAX_RUNS, RepeatStudy};
use crate::files::results::CalibrationReport;
use crate::files::trace::{ProcedureTrace, TraceFile};
use crate::geometry::SensorFrame;
use crate::procedure::sensor_body::{HousingGuard, SensorBody};
use crate::procedure::stations_check::{self, FirstMove};
use crate::procedure::{
    CalibrationKind, CalibrationPlan, CalibrationResult, CalibrationSettings, CommissioningPlan,
    CommissioningResult, CommissioningSettings, JogStation, MotionGuard, PinGeometry, Plan,
    ProcedureError, Recording, RunStop, RunView, Runner, ToolGuess, drive,
};
use crate::robot::{Motion, RobotLink, Sample};
use crate::signal::SensorWiring;

/// The guard for tool procedures at a commissioned sensor.
pub fn tool_guard(commissioning: &CommissioningResult) -> MotionGuard {
    guard_at(&commissioning.frame)
}

/// The guard for tool procedures at the sensor `frame`.
pub fn guard_at(frame: &SensorFrame) -> MotionGuard {
    MotionGuard::around(frame.origin(), frame.z_axis())
}

/// The commissioning from the four jog stations, with the default sweeps.
pub fn commissioning_plan(
    stations: [JogStation; 4],
    pin: PinGeometry,
    wiring: SensorWiring,
) -> CommissioningPlan {
    CommissioningPlan {
        stations,
        pin,
        wiring,
        settings: CommissioningSettings::default(),
    }
}

/// The reference calibration: the tool in its known-good state and the TCF the robot
/// program was taught with; it learns how this tool's tip is detected.
pub fn reference_plan(
    commissioning: &CommissioningResult,
    wiring: SensorWiring,
    taught: Isometry3<f64>,
    half_width_mm: f64,
    settings: CalibrationSettings,
) -> CalibrationPlan {
    CalibrationPlan {
        kind: CalibrationKind::Reference,
        frame: commissioning.frame,
        wiring,
        guess: ToolGuess {
            flange_from_tool: taught,
            half_width_mm,
        },
        reference: Some(taught),
        tip_detection_height_mm: commissioning.pin_detection_height_mm,
        settings,
    }
}

/// A recalibration or check against the reference, starting from `current` (the TCF the
/// robot has now: the reference's, or the last calibration's).
pub fn calibration_plan(
    kind: CalibrationKind,
    commissioning: &CommissioningResult,
    reference: &CalibrationResult,
    wiring: SensorWiring,
    current: Isometry3<f64>,
    half_width_mm: f64,
    settings: CalibrationSettings,
) -> CalibrationPlan {
    CalibrationPlan {
        kind,
        frame: commissioning.frame,
        wiring,
        guess: ToolGuess {
            flange_from_tool: current,
            half_width_mm,
        },
        reference: Some(reference.flange_from_tool),
        tip_detection_height_mm: reference.tip_detection_height_mm,
        settings,
    }
}

/// What a commissioning needs: where the technician jogged the pin, the pin, the wiring, the
/// sensor's housing the pin must clear, and on a robot how the first move is checked.
#[derive(Debug, Clone, PartialEq)]
pub struct Commissioning {
    pub stations: [JogStation; 4],
    pub pin: PinGeometry,
    pub wiring: SensorWiring,
    pub housing: SensorBody,
    /// On a robot: the first move, from wherever the flange is, checked before it is made.
    /// `None` on the virtual cell, whose technician has just jogged the pin to the stations.
    pub first_move: Option<FirstMoveCheck>,
}

impl Commissioning {
    /// The virtual cell's commissioning at these stations: its housing (the default one),
    /// the flange at the stations.
    pub fn at_stations(stations: [JogStation; 4], pin: PinGeometry, wiring: SensorWiring) -> Self {
        Commissioning {
            stations,
            pin,
            wiring,
            housing: SensorBody::default(),
            first_move: None,
        }
    }
}

/// How the first move of a commissioning on a robot is checked.
#[derive(Debug, Clone, PartialEq)]
pub struct FirstMoveCheck {
    /// The arm's model (the dashboard's `get robot model`) for the reach check; `None`: unknown.
    pub model: Option<String>,
    /// The first move as the screen showed it before Start: the run makes no longer or faster
    /// one, and makes it at the speed shown.
    pub shown: Option<FirstMove>,
}

/// How much longer than the one shown before Start the first move may be, mm: what the
/// flange's reported pose may wander while the technician mounts the pin, not a jog.
pub const FIRST_MOVE_SLACK_MM: f64 = 10.0;

/// How long a look at where the robot is waits for its next sample: many RTDE periods,
/// short beside a technician's reaction.
const FRESH_SAMPLE_LIMIT: Duration = Duration::from_secs(1);

/// Why a job's run gave no result.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum JobError {
    /// Refused before anything moved; the text says what to do.
    #[error("{0}")]
    Refused(String),
    #[error(transparent)]
    Procedure(#[from] ProcedureError),
}

/// One run of the job: its result, what it recorded, its trace (none for a refusal before it
/// started) and whether the history kept it.
#[derive(Debug)]
pub struct JobRun<T> {
    pub result: Result<T, JobError>,
    pub recording: Recording,
    pub trace: Option<TraceFile>,
    /// `Ok` also when there was nothing to record (a stop, a refusal).
    pub recorded: Result<(), NotRecorded>,
}

/// A repeat study as the job ran it: the study, its first run's recording and trace, and
/// whether the history kept it.
#[derive(Debug)]
pub struct StudyRun {
    pub study: RepeatStudy,
    pub recording: Recording,
    pub trace: Option<TraceFile>,
    pub recorded: Result<(), NotRecorded>,
}

/// Who follows a run as it goes: the window's live plots and progress, the command line.
pub trait Watch {
    /// Each batch of samples, with the run as recorded so far.
    fn samples(&mut self, _run: &dyn RunView, _samples: &[Sample]) {}
    /// The run has ended, as recorded.
    fn finished(&mut self, _run: &dyn RunView) {}
    /// A line for the technician (the first move as it will run).
    fn note(&mut self, _line: &str) {}
}

/// Nobody watches (the benchmark, the tests).
#[derive(Debug, Clone, Copy, Default)]
pub struct Unwatched;

impl Watch for Unwatched {}

/// The job on one cell: the link it moves, the operator's Stop, who watches, where the runs
/// are recorded and under which names, and the cell in words for the traces.
pub struct Job<'a> {
    pub link: &'a mut dyn RobotLink,
    /// The Stop as this job's runs see it (`None`: there is no Stop button, as in the
    /// benchmark; a robot's own stop and the link's loss still end a run).
    pub stop: Option<&'a RunStop>,
    pub watch: &'a mut dyn Watch,
    pub recorder: &'a mut dyn RunRecorder,
    pub ids: &'a Identifiers,
    /// Where the run happens, for its trace ("robot 10.0.0.5", "virtual cell ...").
    pub source: &'a str,
}

/// The commissioning's planned motions checked against its guard (envelope, speeds, the
/// housing) before anything moves, from `from` (where the flange is) or, not knowing that,
/// from the first target on.
fn check_planned(
    plan: &CommissioningPlan,
    guard: &MotionGuard,
    from: Option<&Isometry3<f64>>,
) -> Result<(), String> {
    // Stations that give no sensor frame place no housing; each motion is still checked
    // against the envelope as it is sent.
    let Some(steps) = plan.planned_steps() else {
        return Ok(());
    };
    let mut at = from.copied();
    for step in &steps {
        let Motion::Linear { to, .. } = &step.motion else {
            continue;
        };
        if let Some(from) = &at
            && let Err(refusal) = guard.check(from, &step.motion)
        {
            return Err(format!(
                "the automatic sweep was refused before it moved, at \"{}\": {refusal}",
                step.purpose
            ));
        }
        at = Some(*to);
    }
    Ok(())
}

/// What a commissioning's sweeps are checked against: the motion guard with the housing
/// placed by the stations.
fn commissioning_guard(plan: &CommissioningPlan, housing: &SensorBody) -> MotionGuard {
    let mut guard = plan.guard();
    guard.housing = HousingGuard::from_stations(housing, &plan.stations, &plan.pin);
    guard
}

/// The checks of a commissioning that need no robot: its planned sweeps against the motion
/// guard and the housing, from the first target on (what the command line refuses before it
/// connects; the job checks again from where the flange is).
pub fn check_commissioning(request: &Commissioning) -> Result<(), String> {
    request.housing.check()?;
    let plan = commissioning_plan(request.stations, request.pin, request.wiring);
    check_planned(&plan, &commissioning_guard(&plan, &request.housing), None)
}

/// Where the flange is now, from the robot's next sample.
fn flange_now(link: &mut dyn RobotLink) -> Result<Isometry3<f64>, String> {
    link.next_sample(FRESH_SAMPLE_LIMIT)
        .map_err(|e| format!("reading where the robot is: {e}"))?
        .map(|sample| sample.base_from_flange)
        .ok_or_else(|| {
            format!(
                "the robot sent no sample within {} ms: the link is silent; check the robot and the network, and connect again",
                FRESH_SAMPLE_LIMIT.as_millis()
            )
        })
}

impl Job<'_> {
    /// Commissions the sensor with the pin. Before anything moves: on a robot the first move
    /// from where the flange is now (stations, reach, distance; no longer or faster than the
    /// one shown), then every planned sweep against the motion guard and the housing. Each
    /// motion is checked against both again as it is sent.
    pub fn commission(&mut self, request: &Commissioning) -> JobRun<CommissioningResult> {
        let mut plan = commissioning_plan(request.stations, request.pin, request.wiring);
        let from = match &request.first_move {
            None => None,
            Some(check) => match self.first_move(&mut plan, check) {
                Ok(flange) => Some(flange),
                Err(why) => return refused(why),
            },
        };
        let guard = commissioning_guard(&plan, &request.housing);
        if let Err(why) = request
            .housing
            .check()
            .and_then(|()| check_planned(&plan, &guard, from.as_ref()))
        {
            return refused(why);
        }
        let procedure = ProcedureTrace::commissioning(&plan);
        let wiring = plan.wiring;
        let (result, recording) = self.drive(plan, guard, wiring);
        self.finish(procedure, result, recording, RunKind::Commissioning, |r| {
            (None, RunOutcome::Commissioned(Box::new(r.clone())))
        })
    }

    /// The first move from where the flange is now, checked, with the plan's approach speed
    /// set for it; where the flange is.
    fn first_move(
        &mut self,
        plan: &mut CommissioningPlan,
        check: &FirstMoveCheck,
    ) -> Result<Isometry3<f64>, String> {
        let flange = flange_now(self.link)?;
        let now = stations_check::plan_first_move(plan, &flange, check.model.as_deref())?;
        if let Some(shown) = &check.shown {
            // The flange may have been jogged since the screen showed the first move: it runs
            // as shown or not at all.
            if now.speed_mm_s > shown.speed_mm_s
                || now.distance_mm > shown.distance_mm + FIRST_MOVE_SLACK_MM
            {
                return Err(
                    "the robot moved since Start was pressed: check where it is and press Start again"
                        .into(),
                );
            }
            plan.settings.approach_speed_mm_s = shown.speed_mm_s;
        }
        self.watch.note(&now.describe());
        Ok(flange)
    }

    /// A reference calibration, recalibration or check, at the plan's sensor frame.
    pub fn calibrate(&mut self, plan: CalibrationPlan) -> JobRun<CalibrationResult> {
        let tolerance = tolerance_of(&plan);
        let kind = RunKind::Calibration(plan.kind);
        let procedure = ProcedureTrace::calibration(&plan);
        let (result, recording) = self.drive_calibration(plan);
        self.finish(procedure, result, recording, kind, |r| {
            (
                serde_json::to_value(CalibrationReport::new(r)).ok(),
                RunOutcome::Calibrated {
                    result: Box::new(r.clone()),
                    tolerance,
                },
            )
        })
    }

    /// The repeat study: `runs` calibrations of one tool state (at most [`MAX_RUNS`]), each
    /// as [`Job::calibrate`] runs it, `progress` told how many are done after each; a Stop
    /// ends it. One record for the study, with its first run's trace and recording.
    pub fn repeat_study(
        &mut self,
        plan: &CalibrationPlan,
        runs: usize,
        mut progress: impl FnMut(usize),
    ) -> StudyRun {
        let runs = runs.min(MAX_RUNS);
        let mut results = Vec::with_capacity(runs);
        let mut first: Option<(Recording, TraceFile)> = None;
        for done in 1..=runs {
            let (result, recording) = self.drive_calibration(plan.clone());
            if first.is_none() {
                let mut trace = TraceFile::new(
                    self.source.to_owned(),
                    ProcedureTrace::calibration(plan),
                    &recording,
                );
                match &result {
                    Ok(r) => trace.result = serde_json::to_value(CalibrationReport::new(r)).ok(),
                    Err(e) => trace.error = Some(e.to_string()),
                }
                first = Some((recording, trace));
            }
            let stopped = matches!(result, Err(ProcedureError::StoppedByOperator));
            results.push(result);
            progress(done);
            if stopped {
                break;
            }
        }
        let study = RepeatStudy::from_results(results);
        let (recording, trace) = first.unzip();
        let stopped = study
            .results
            .iter()
            .any(|r| matches!(r, Err(ProcedureError::StoppedByOperator)));
        let recorded = if stopped {
            Ok(())
        } else {
            let record = RunRecord {
                ids: self.ids.clone(),
                outcome: RunOutcome::Repeated {
                    study: Box::new(study.clone()),
                    tolerance: tolerance_of(plan),
                },
            };
            self.recorder.record(&record, trace.as_ref())
        };
        StudyRun {
            study,
            recording: recording.unwrap_or_default(),
            trace,
            recorded,
        }
    }

    fn drive_calibration(
        &mut self,
        plan: CalibrationPlan,
    ) -> (Result<CalibrationResult, ProcedureError>, Recording) {
        let guard = guard_at(&plan.frame);
        let wiring = plan.wiring;
        self.drive(plan, guard, wiring)
    }

    /// Runs a plan to its end on the link, the watcher seeing every batch of samples.
    fn drive<P: Plan>(
        &mut self,
        plan: P,
        guard: MotionGuard,
        wiring: SensorWiring,
    ) -> (Result<P::Output, ProcedureError>, Recording) {
        let mut runner = Runner::new(plan, guard, wiring);
        let watch = &mut *self.watch;
        let result = drive(&mut runner, self.link, self.stop, |runner, samples| {
            watch.samples(runner, samples);
        });
        watch.finished(&runner);
        (result, runner.into_recording())
    }

    /// The run's trace and its record: every run that ran is kept, a failed one with why,
    /// except one the operator stopped (it says nothing about the tool).
    fn finish<T>(
        &mut self,
        procedure: ProcedureTrace,
        result: Result<T, ProcedureError>,
        recording: Recording,
        kind: RunKind,
        report: impl FnOnce(&T) -> (Option<serde_json::Value>, RunOutcome),
    ) -> JobRun<T> {
        let mut trace = TraceFile::new(self.source.to_owned(), procedure, &recording);
        let outcome = match &result {
            Ok(value) => {
                let (json, outcome) = report(value);
                trace.result = json;
                Some(outcome)
            }
            Err(error) => {
                trace.error = Some(error.to_string());
                (*error != ProcedureError::StoppedByOperator).then(|| RunOutcome::Failed {
                    kind,
                    error: error.to_string(),
                })
            }
        };
        let recorded = match outcome {
            Some(outcome) => {
                let record = RunRecord {
                    ids: self.ids.clone(),
                    outcome,
                };
                self.recorder.record(&record, Some(&trace))
            }
            None => Ok(()),
        };
        JobRun {
            result: result.map_err(JobError::Procedure),
            recording,
            trace: Some(trace),
            recorded,
        }
    }
}

fn tolerance_of(plan: &CalibrationPlan) -> Tolerance {
    Tolerance {
        mm: plan.settings.tolerance_mm,
        deg: plan.settings.tolerance_deg,
    }
}

/// A run refused before anything moved: no trace, nothing recorded.
fn refused<T>(why: String) -> JobRun<T> {
    JobRun {
        result: Err(JobError::Refused(why)),
        recording: Recording::default(),
        trace: None,
        recorded: Ok(()),
    }
}

/// Runs `f` with a job on `link` that nobody stops, watches or records, under no names (the
/// benchmark, the tests).
pub fn unrecorded<R>(
    link: &mut dyn RobotLink,
    source: &str,
    f: impl FnOnce(&mut Job<'_>) -> R,
) -> R {
    let ids = Identifiers::default();
    f(&mut Job {
        link,
        stop: None,
        watch: &mut Unwatched,
        recorder: &mut super::record::NoRecord,
        ids: &ids,
        source,
    })
}

/// Runs the same calibration `runs` times without touching the tool (the job's study, with
/// nobody watching or recording).
pub fn repeat_study(link: &mut dyn RobotLink, plan: &CalibrationPlan, runs: usize) -> RepeatStudy {
    unrecorded(link, "", |job| job.repeat_study(plan, runs, |_| {})).study
}
