//! The runner: executes a plan's steps one at a time, through the guard, and watches what
//! the robot does (stops, faults, lost link, gaps, stop conditions, timeouts). It sees
//! [`Observation`]s and returns [`Action`]s; the caller talks to the link.

use std::collections::VecDeque;

use crate::geometry::Beam;
use crate::robot::{LinkError, Motion, MotionId, MotionOutcome, RobotMode, Sample};
use crate::signal::SensorWiring;

use super::{MotionGuard, Plan, PlanNext, ProcedureError, RecordedStep, Recording, Step, StopWhen};

/// What happened since the last action.
#[derive(Debug)]
pub enum Observation<'a> {
    /// New samples, in time order (possibly none).
    Samples(&'a [Sample]),
    /// The answer to [`Action::Send`].
    Sent(Result<MotionId, LinkError>),
    /// The answer to [`Action::Stop`].
    Stopped(Result<(), LinkError>),
    /// The link is gone.
    LinkLost(String),
    /// The operator pressed Stop.
    OperatorStop,
}

/// What the caller should do next.
#[derive(Debug, Clone, PartialEq)]
pub enum Action<T> {
    /// Send this motion and report [`Observation::Sent`].
    Send(Motion),
    /// Stop the robot and report [`Observation::Stopped`].
    Stop,
    /// Read samples and report [`Observation::Samples`].
    Poll,
    /// The procedure is over.
    Finished(Result<T, ProcedureError>),
}

#[derive(Debug)]
enum State {
    /// Between steps.
    Ready,
    /// A motion was handed out; waiting for its id.
    Sending,
    /// The motion `steps.last()` executes: it must start within [`START_LIMIT_S`] of being
    /// sent and then finish within `run_limit_s` of starting.
    Executing {
        run_limit_s: f64,
    },
    /// A stop was requested; when the robot is at rest: continue or fail.
    Stopping {
        failure: Option<ProcedureError>,
        asked: bool,
        /// Robot time of the request, s.
        since_s: f64,
    },
    Finished,
}

/// Longest silence between two samples that is still a working link, s.
pub const MAX_SAMPLE_GAP_S: f64 = 0.05;

/// Runs one plan.
pub struct Runner<P: Plan> {
    plan: P,
    guard: MotionGuard,
    wiring: SensorWiring,
    recording: Recording,
    queue: VecDeque<Step>,
    state: State,
    beams: BeamStates,
    /// Samples received but not yet processed.
    pending: VecDeque<Sample>,
}

/// How long a receiver must hold a state before a stop condition believes it, s: longer than
/// a chattering receiver's bounces, shorter than any real cut.
pub const STEADY_S: f64 = 0.008;

/// The receivers' states as the stop conditions see them.
#[derive(Debug, Default)]
struct BeamStates {
    /// Raw state of each beam and the time of the first sample in it.
    raw: [Option<(bool, f64)>; 2],
    /// Whether the beam was steadily blocked since the current step was sent.
    steady_blocked_seen: [bool; 2],
    /// The last steady state of each beam, and since when it was steadily blocked (the raw
    /// change's time).
    steady_state: [Option<bool>; 2],
    blocked_from: [Option<f64>; 2],
    /// When each finished cut since the current step was sent began (steady blocked, then
    /// steady clear), s.
    cut_starts: [Vec<f64>; 2],
}

impl BeamStates {
    fn push(&mut self, wiring: &SensorWiring, sample: &Sample) {
        for beam in Beam::BOTH {
            let i = beam.index();
            let now = wiring.is_blocked(sample.inputs, beam);
            match self.raw[i] {
                Some((state, _)) if state == now => {}
                _ => self.raw[i] = Some((now, sample.time_s)),
            }
            let steady = self.steady(beam, sample.time_s);
            if steady == Some(true) {
                self.steady_blocked_seen[i] = true;
                if self.steady_state[i] != Some(true) {
                    self.blocked_from[i] = self.raw[i].map(|(_, since)| since);
                }
            }
            if steady == Some(false)
                && self.steady_state[i] == Some(true)
                && let Some(from) = self.blocked_from[i].take()
            {
                self.cut_starts[i].push(from);
            }
            if steady.is_some() {
                self.steady_state[i] = steady;
            }
        }
    }

    /// Whether each beam has `cuts` finished cuts that began at or after `from_s`.
    fn cuts_each(&self, cuts: u16, from_s: f64) -> bool {
        self.cut_starts
            .iter()
            .all(|starts| starts.iter().filter(|&&t| t >= from_s).count() >= cuts as usize)
    }

    fn steady(&self, beam: Beam, t_s: f64) -> Option<bool> {
        let (state, since) = self.raw[beam.index()]?;
        (t_s - since >= STEADY_S - 1e-9).then_some(state)
    }

    fn new_step(&mut self) {
        self.steady_blocked_seen = [false; 2];
        self.cut_starts = Default::default();
        self.blocked_from = [None; 2];
    }
}

impl<P: Plan> Runner<P> {
    pub fn new(plan: P, guard: MotionGuard, wiring: SensorWiring) -> Self {
        Runner {
            plan,
            guard,
            wiring,
            recording: Recording::default(),
            queue: VecDeque::new(),
            state: State::Ready,
            beams: BeamStates::default(),
            pending: VecDeque::new(),
        }
    }

    /// What has been recorded so far (samples, steps).
    pub fn recording(&self) -> &Recording {
        &self.recording
    }

    /// Takes the recording out (at the end of a run).
    pub fn into_recording(self) -> Recording {
        self.recording
    }

    /// The plan being run.
    pub fn plan(&self) -> &P {
        &self.plan
    }

    /// The first action: read samples to know where the robot is.
    pub fn start(&mut self) -> Action<P::Output> {
        Action::Poll
    }

    fn finish(&mut self, result: Result<P::Output, ProcedureError>) -> Action<P::Output> {
        self.state = State::Finished;
        Action::Finished(result)
    }

    /// Asks for a stop, then ends with `failure` (or continues when `None`).
    fn stop_then(&mut self, failure: Option<ProcedureError>) -> Action<P::Output> {
        self.state = State::Stopping {
            failure,
            asked: true,
            since_s: self.recording.last().map_or(0.0, |s| s.time_s),
        };
        Action::Stop
    }

    /// Feeds one observation and returns the next action.
    pub fn observe(&mut self, observation: Observation<'_>) -> Action<P::Output> {
        if matches!(self.state, State::Finished) {
            return Action::Poll;
        }
        match observation {
            Observation::LinkLost(reason) => self.finish(Err(ProcedureError::LinkLost(reason))),
            Observation::OperatorStop => {
                if matches!(self.state, State::Stopping { .. }) {
                    return Action::Poll;
                }
                self.stop_then(Some(ProcedureError::StoppedByOperator))
            }
            Observation::Sent(Ok(id)) => {
                let from = self.recording.last().map(|s| s.base_from_flange);
                if let Some(step) = self.recording.steps.last_mut() {
                    step.id = Some(id);
                    self.state = State::Executing {
                        run_limit_s: run_limit_s(&step.step.motion, from.as_ref()),
                    };
                }
                Action::Poll
            }
            Observation::Sent(Err(error)) => {
                let purpose = self
                    .recording
                    .steps
                    .last()
                    .map(|s| s.step.purpose.clone())
                    .unwrap_or_default();
                self.finish(Err(ProcedureError::Refused {
                    purpose,
                    reason: error.to_string(),
                }))
            }
            Observation::Stopped(result) => {
                if let Err(error) = result {
                    return self.finish(Err(ProcedureError::LinkLost(error.to_string())));
                }
                if let State::Stopping { asked, .. } = &mut self.state {
                    *asked = false;
                }
                Action::Poll
            }
            Observation::Samples(samples) => self.on_samples(samples),
        }
    }

    fn on_samples(&mut self, samples: &[Sample]) -> Action<P::Output> {
        // A batch may hold more than one decision (a motion ends, the next is due): what is
        // not processed when an action is returned waits here for the next observation.
        self.pending.extend(samples.iter().copied());
        while let Some(sample) = self.pending.pop_front() {
            let sample = &sample;
            if let Some(last) = self.recording.samples.last() {
                if sample.time_s <= last.time_s {
                    continue; // a repeated sample after a reconnect carries nothing new
                }
                let gap = sample.time_s - last.time_s;
                if gap > MAX_SAMPLE_GAP_S {
                    let failure = ProcedureError::SampleGap {
                        gap_ms: gap * 1e3,
                        at_s: last.time_s,
                    };
                    self.recording.samples.push(*sample);
                    return self.stop_then(Some(failure));
                }
            }
            self.recording.samples.push(*sample);
            if let Some(failure) = robot_fault(sample)
                && !matches!(self.state, State::Stopping { .. })
            {
                return self.stop_then(Some(failure));
            }
            self.beams.push(&self.wiring, sample);
            if let Some(action) = self.track_motion(sample) {
                return action;
            }
        }
        match &self.state {
            State::Ready => self.next_step(),
            State::Executing { run_limit_s } => {
                let now = self.recording.last().map_or(0.0, |s| s.time_s);
                let Some(step) = self.recording.steps.last() else {
                    return Action::Poll;
                };
                let purpose = || step.step.purpose.clone();
                // Two limits, so that a slow link does not eat into the motion's own time.
                let failure = match step.started_s {
                    None if now - step.sent_s > START_LIMIT_S => {
                        Some(ProcedureError::MotionNotStarted {
                            purpose: purpose(),
                            limit_s: START_LIMIT_S,
                        })
                    }
                    Some(started_s) if now - started_s > *run_limit_s => {
                        Some(ProcedureError::MotionTimeout {
                            purpose: purpose(),
                            limit_s: *run_limit_s,
                        })
                    }
                    _ => None,
                };
                match failure {
                    Some(failure) => self.stop_then(Some(failure)),
                    None => Action::Poll,
                }
            }
            State::Stopping { .. } | State::Sending | State::Finished => Action::Poll,
        }
    }

    /// Follows the executing motion through one sample; returns an action when one is due.
    fn track_motion(&mut self, sample: &Sample) -> Option<Action<P::Output>> {
        // Where the executing motion is: started, over, and whether it was aborted.
        let mut ended_aborted = None;
        if let Some(step) = self.recording.steps.last_mut()
            && let (Some(id), None) = (step.id, step.over_s)
        {
            if step.started_s.is_none() && sample.motion.executing == Some(id) {
                step.started_s = Some(sample.time_s);
            }
            if sample.motion.is_over(id) {
                step.started_s.get_or_insert(sample.time_s);
                step.over_s = Some(sample.time_s);
                ended_aborted = Some(sample.motion.outcome(id) == MotionOutcome::Aborted);
            }
        }
        // A requested stop settles once it was answered and the robot rests: then the run
        // ends (a failure) or goes on (a search that found its edge).
        if let State::Stopping {
            failure,
            asked,
            since_s,
        } = &mut self.state
        {
            // A motion that never started is over once the stop was answered: the stop
            // dropped the queue.
            let motion_over = self.recording.steps.last().is_none_or(|s| {
                s.id.is_none() || s.over_s.is_some() || (!*asked && s.started_s.is_none())
            });
            if sample.time_s - *since_s > STOP_LIMIT_S {
                return Some(self.finish(Err(ProcedureError::NotAtRest {
                    limit_s: STOP_LIMIT_S,
                })));
            }
            // A run that ends waits for a second sample at rest, so that its last samples
            // show the robot still (the first one at rest may differ from the moving one
            // before it by the last tick's travel); a search goes on at the first.
            let previous_at_rest = self
                .recording
                .samples
                .iter()
                .rev()
                .nth(1)
                .is_some_and(|p| !p.motion.moving);
            let at_rest = !sample.motion.moving && (failure.is_none() || previous_at_rest);
            if !*asked && at_rest && motion_over {
                return Some(match failure.take() {
                    Some(f) => self.finish(Err(f)),
                    None => {
                        self.state = State::Ready;
                        self.next_step()
                    }
                });
            }
            return None;
        }
        match ended_aborted {
            Some(true) => {
                let purpose = self.recording.steps.last().map(|s| s.step.purpose.clone());
                return Some(self.finish(Err(ProcedureError::MotionAborted {
                    purpose: purpose.unwrap_or_default(),
                })));
            }
            Some(false) => {
                self.state = State::Ready;
                return None;
            }
            None => {}
        }
        let step = self.recording.steps.last()?;
        if step.id.is_none() || step.over_s.is_some() || step.started_s.is_none() {
            return None;
        }
        // Stop conditions act on steady states only: a chattering receiver's bounces and
        // glitches must not end a search.
        let steady = |beam: Beam| self.beams.steady(beam, sample.time_s);
        let met = match step.step.stop_when {
            None => false,
            Some(StopWhen::BothClear) => {
                steady(Beam::X) == Some(false) && steady(Beam::Y) == Some(false)
            }
            Some(StopWhen::BothBlocked) => {
                steady(Beam::X) == Some(true) && steady(Beam::Y) == Some(true)
            }
            Some(StopWhen::PassedThrough(beam)) => {
                self.beams.steady_blocked_seen[beam.index()] && steady(beam) == Some(false)
            }
            Some(StopWhen::CutsEach { cuts, after_ms }) => {
                let from_s = step.started_s.unwrap_or(f64::INFINITY) + f64::from(after_ms) / 1e3;
                self.beams.cuts_each(cuts, from_s)
            }
        };
        if met {
            if let Some(step) = self.recording.steps.last_mut() {
                step.stopped_on_condition = true;
            }
            return Some(self.stop_then(None));
        }
        None
    }

    fn next_step(&mut self) -> Action<P::Output> {
        let Some(last) = self.recording.last().copied() else {
            return Action::Poll; // no sample yet: nothing is known about the robot
        };
        if self.queue.is_empty() {
            match self.plan.next(&self.recording) {
                Ok(PlanNext::Done(output)) => return self.finish(Ok(output)),
                Ok(PlanNext::Steps(steps)) if steps.is_empty() => {
                    return self.finish(Err(ProcedureError::Setup(
                        "the plan gave no step and no result".into(),
                    )));
                }
                Ok(PlanNext::Steps(steps)) => self.queue.extend(steps),
                Err(error) => return self.finish(Err(error)),
            }
        }
        let Some(step) = self.queue.pop_front() else {
            return Action::Poll;
        };
        if step.require_beams_clear {
            for beam in Beam::BOTH {
                // Steadily blocked: a chattering receiver's glitch is no dirty lens.
                if self.beams.steady(beam, last.time_s) == Some(true) {
                    return self.finish(Err(ProcedureError::BeamBlockedAtRest { beam }));
                }
            }
        }
        // The run's first move comes from wherever the technician left the tool: a turn
        // beyond the limit there is a tool left turned, and is said so.
        if self.recording.steps.is_empty()
            && let Motion::Linear { to, .. } = &step.motion
        {
            let turn_deg = last
                .base_from_flange
                .rotation
                .angle_to(&to.rotation)
                .to_degrees();
            if turn_deg > self.guard.max_reorientation_deg {
                return self.finish(Err(ProcedureError::TurnedAtStart {
                    turn_deg,
                    limit_deg: self.guard.max_reorientation_deg,
                }));
            }
        }
        if let Err(refusal) = self.guard.check(&last.base_from_flange, &step.motion) {
            return self.finish(Err(ProcedureError::Guard(refusal)));
        }
        let motion = step.motion;
        self.beams.new_step();
        self.recording.steps.push(RecordedStep {
            step,
            id: None,
            sent_s: last.time_s,
            started_s: None,
            over_s: None,
            stopped_on_condition: false,
        });
        self.state = State::Sending;
        Action::Send(motion)
    }
}

/// The robot state that ends a run at once.
fn robot_fault(sample: &Sample) -> Option<ProcedureError> {
    if !sample.safety.allows_motion() {
        return Some(ProcedureError::SafetyStop(sample.safety.to_string()));
    }
    match sample.robot_mode {
        RobotMode::Running => None,
        other => Some(ProcedureError::NotRunning(other.to_string())),
    }
}

/// How long the robot may take to come to rest after a stop, s: a stop decelerates at the
/// motion's own acceleration (a second or less for this job's speeds).
pub const STOP_LIMIT_S: f64 = 3.0;

/// How long a sent motion may take to start, s of robot time after the sample the send was
/// decided on. A controller starts it on its next tick (2 or 8 ms); the rest is for a laptop
/// that falls behind the stream for a moment. Nothing moves while this runs out, so a
/// generous limit costs only the wait for the message.
pub const START_LIMIT_S: f64 = 5.0;

/// How long a motion may run once started before the robot is taken not to move as
/// commanded, s: half again its planned duration from `from`, plus a second.
pub(crate) fn run_limit_s(motion: &Motion, from: Option<&nalgebra::Isometry3<f64>>) -> f64 {
    let planned = match motion {
        Motion::Linear {
            to,
            pivot_in_flange,
            speed_mm_s,
            accel_mm_s2,
        } => {
            // The pivot's path length; without a start pose assume the guard's scale.
            let distance = from.map_or(300.0, |from| {
                let pivot = nalgebra::Point3::from(*pivot_in_flange);
                (to * pivot - from * pivot).norm()
            });
            let turn = from.map_or(0.0, |from| from.rotation.angle_to(&to.rotation));
            distance / speed_mm_s + speed_mm_s / accel_mm_s2 + turn / 0.5
        }
        Motion::Circle(circle) => {
            circle.turns * std::f64::consts::TAU * circle.radius_mm / circle.speed_mm_s
                + 2.0 * circle.speed_mm_s / circle.accel_mm_s2
        }
    };
    planned * 1.5 + 1.0
}
