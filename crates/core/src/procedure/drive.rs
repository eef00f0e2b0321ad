//! Drives a runner against a robot link until the procedure ends: the one loop that turns
//! actions into link calls, used by the command line, the tests, the benchmark and the app's
//! worker thread. Losing the link ends the run; Stop is forwarded at once.

use crate::robot::{LinkState, RobotLink, Sample};

use super::{Action, Observation, Plan, ProcedureError, RunStop, Runner};

/// Runs `runner` on `link` to the end. `stop` (if given) is the operator's Stop as this run
/// sees it (latched: once raised the run stops and nothing sends it on); `on_samples` sees
/// every batch of samples (live plots, progress).
pub fn drive<P: Plan>(
    runner: &mut Runner<P>,
    link: &mut dyn RobotLink,
    stop: Option<&RunStop>,
    mut on_samples: impl FnMut(&Runner<P>, &[Sample]),
) -> Result<P::Output, ProcedureError> {
    let mut samples = Vec::new();
    let mut stop_forwarded = false;
    let mut action = runner.start();
    loop {
        // Stop is forwarded between polls: a motion about to be sent is sent first (the runner
        // tracks it, then stops it), and a run that has just finished keeps its result.
        if !stop_forwarded && matches!(action, Action::Poll) && stop.is_some_and(RunStop::is_raised)
        {
            stop_forwarded = true;
            action = runner.observe(Observation::OperatorStop);
        }
        action = match action {
            Action::Finished(result) => return result,
            Action::Send(motion) => {
                let sent = link.send(motion);
                runner.observe(Observation::Sent(sent))
            }
            Action::Stop => {
                let stopped = link.stop();
                runner.observe(Observation::Stopped(stopped))
            }
            Action::Poll => {
                if let LinkState::Lost { reason } = link.link_state() {
                    runner.observe(Observation::LinkLost(reason))
                } else {
                    samples.clear();
                    match link.poll(&mut samples) {
                        Ok(()) => {
                            on_samples(runner, &samples);
                            if samples.is_empty() {
                                // A real-time link has nothing new yet: do not spin.
                                link.wait_after_empty_poll();
                            }
                            runner.observe(Observation::Samples(&samples))
                        }
                        Err(error) => runner.observe(Observation::LinkLost(error.to_string())),
                    }
                }
            }
        };
    }
}

/// A run as it goes, for whoever shows it: what is recorded so far and which commissioning
/// point a step measures at.
pub trait RunView {
    fn recording(&self) -> &super::Recording;
    fn point_of(&self, tag: super::StepTag) -> Option<crate::geometry::JogPoint>;
}

impl<P: Plan> RunView for Runner<P> {
    fn recording(&self) -> &super::Recording {
        Runner::recording(self)
    }
    fn point_of(&self, tag: super::StepTag) -> Option<crate::geometry::JogPoint> {
        self.plan().point_of(tag)
    }
}

/// Runs a plan to the end on a link and returns its result with the recording (the trace).
pub fn run_plan<P: Plan>(
    plan: P,
    guard: super::MotionGuard,
    wiring: crate::signal::SensorWiring,
    link: &mut dyn RobotLink,
    stop: Option<&RunStop>,
) -> (Result<P::Output, ProcedureError>, super::Recording) {
    let mut runner = Runner::new(plan, guard, wiring);
    let result = drive(&mut runner, link, stop, |_, _| {});
    (result, runner.into_recording())
}
