//! The model's answer to what the user asks for: [`Model::on_intent`] hands each [`Intent`] to
//! the method of its family (screens, the cell, runs, manual jogging, the virtual cell's
//! faults, results, files), which changes the model and returns the [`Effect`]s the shell must
//! carry out.

use crate::geometry::JogPoint;

use super::{
    CellChoice, Command, Commissioned, Effect, FrameChoice, Intent, KeepOrDrop, ManualCapture,
    ManualPass, MeasuredElsewhere, Model, PinAttitude, RobotCommissioning, RunKind, RunState,
    Screen,
};
use crate::procedure::CalibrationKind;
use crate::sim::ToolFault;

impl Model {
    /// Handles what the user asked for at `at_unix_s` (the shell's clock).
    #[must_use = "the effects are what the shell must carry out"]
    pub fn on_intent(&mut self, intent: Intent, at_unix_s: i64) -> Vec<Effect> {
        self.messages.set_time(at_unix_s);
        match intent {
            // Screens and the history.
            Intent::Navigate(screen) => self.navigate(screen),
            Intent::RefreshHistory => vec![Effect::LoadHistory],
            Intent::PickHistoryTool(tool) => {
                self.history.tool = Some(tool);
                Vec::new()
            }
            Intent::OpenHistoryTrace(index) => self.open_history_trace(index),
            // The cell and the names of the job.
            Intent::ChooseCell(choice) => self.choose_cell(choice),
            Intent::SetIdentifiers(identifiers) => self.set_identifiers(identifiers),
            Intent::Connect => self.connect(),
            Intent::TeachStation(index) => self.teach_station(index),
            Intent::LoadStations => self.load_stations(),
            // Runs.
            Intent::StartCommissioning => self.start_commissioning(),
            Intent::StartReference => self.start_calibration(CalibrationKind::Reference),
            Intent::StartCalibration => self.start_calibration(self.calibrate.kind),
            Intent::Stop => self.stop(),
            Intent::ConfirmToolChange => self.confirm_tool_change(),
            Intent::CancelToolChange => {
                self.tool_change = None;
                Vec::new()
            }
            Intent::AnswerMeasuredElsewhere(answer) => self.answer_measured_elsewhere(answer),
            Intent::AnswerFrameChange(choice) => self.answer_frame_change(choice),
            Intent::OverrideRemount => self.override_remount(),
            // Manual jogging and capture.
            Intent::Jog { axis, positive } => self.jog(axis, positive),
            Intent::SetJogStep(step) => {
                self.commissioning.jog_step_mm = step.clamp(0.01, 10.0);
                Vec::new()
            }
            Intent::ClearJogEdges => {
                self.commissioning.jog_edges.clear();
                self.commissioning.manual.from_edge = 0;
                Vec::new()
            }
            Intent::StartManualCapture => self.start_manual_capture(),
            Intent::SelectManualPass { point, pass } => self.select_manual_pass(point, pass),
            Intent::CaptureManualPass => {
                if self.is_running() {
                    return self.refuse("wait for the jog to end, then capture");
                }
                self.capture_manual_pass()
            }
            Intent::RedoManualPoint(point) => self.redo_manual_point(point),
            Intent::TurnPin(attitude) => self.turn_pin(attitude),
            // The virtual cell's faults.
            Intent::SetToolFault(fault) => self.set_tool_fault(fault),
            Intent::SetDirtyLens(dirty) => {
                self.cell.faults.dirty_lens = dirty;
                vec![Effect::Worker(Command::SetFaults(self.cell.faults))]
            }
            Intent::PullCable => {
                if self.cell.connected.is_none() || self.on_robot() {
                    return self.refuse(
                        "the cable is pulled on the virtual cell only (a robot's by hand): connect to the virtual cell first",
                    );
                }
                self.log_line("training: the cable is pulled");
                vec![Effect::PullCable]
            }
            Intent::SetBeamTurn(deg) => {
                self.cell.faults.y_beam_turned_deg = deg;
                vec![Effect::Worker(Command::SetFaults(self.cell.faults))]
            }
            Intent::SetSafety(status) => {
                self.cell.faults.safety = status;
                vec![Effect::Worker(Command::SetFaults(self.cell.faults))]
            }
            // Settings.
            Intent::SetCalibrationKind(kind) => {
                self.calibrate.kind = kind;
                Vec::new()
            }
            Intent::SetTraining(on) => {
                self.training = on;
                Vec::new()
            }
            Intent::SetObliqueCorrection(on) => {
                self.calibrate.settings.oblique_correction = on;
                self.unsaved = true;
                Vec::new()
            }
            Intent::DismissError => {
                self.messages.error = None;
                Vec::new()
            }
            // Results.
            Intent::AcceptResult => self.accept_result(),
            Intent::ApplyToRobot => self.apply_to_robot(),
            Intent::AnalyseLastRun => self.analyse_last_run(),
            // Files.
            Intent::SaveSession => vec![Effect::SaveSessionDialog],
            Intent::OpenSession => match self.run_in_the_way("opening a session") {
                Some(why) => self.refuse(&why),
                None => vec![Effect::OpenSessionDialog],
            },
            Intent::OpenTrace => vec![Effect::OpenTraceDialog],
            Intent::CloseOpenedTrace => {
                self.troubleshoot.close_opened();
                Vec::new()
            }
            Intent::SaveLastTrace => {
                if self.troubleshoot.last_trace.is_none() {
                    return self.refuse("there is no run to save yet");
                }
                vec![Effect::SaveTraceDialog]
            }
            // An incomplete session still gives a report: it says what is missing.
            Intent::MakeReport => vec![Effect::ReportDialog],
            Intent::ExportResult => {
                if self.calibrate.last.is_none() {
                    return self.refuse("there is no result to export");
                }
                vec![Effect::ExportResultDialog]
            }
        }
    }

    fn navigate(&mut self, screen: Screen) -> Vec<Effect> {
        self.screen = screen;
        if screen == Screen::History {
            vec![Effect::LoadHistory]
        } else {
            Vec::new()
        }
    }

    fn choose_cell(&mut self, choice: CellChoice) -> Vec<Effect> {
        if self.is_running() {
            return self.refuse("stop the run before changing the cell");
        }
        self.cell.choice = choice;
        Vec::new()
    }

    fn set_identifiers(&mut self, identifiers: super::Identifiers) -> Vec<Effect> {
        if identifiers != self.cell.identifiers
            && let Some(why) = self.run_in_the_way("renaming the cell, sensor or tool")
        {
            return self.refuse(&why);
        }
        if identifiers != self.cell.identifiers {
            self.cell.identifiers = identifiers;
            self.unsaved = true;
        }
        Vec::new()
    }

    fn connect(&mut self) -> Vec<Effect> {
        if self.is_running() {
            return self.refuse("stop the run before connecting again");
        }
        let command = match &self.cell.choice {
            CellChoice::Ur(setup) => match setup.validate() {
                Ok(connection) => Command::ConnectUr(Box::new(connection)),
                Err(why) => return self.refuse(&why),
            },
            CellChoice::Virtual { .. } => Command::Connect {
                choice: self.cell.choice.clone(),
                faults: self.cell.faults,
            },
        };
        self.run = RunState::Connecting;
        self.messages.error = None;
        self.cell.connected = None;
        self.cell.status = None;
        self.tool_change = None;
        self.log_line("connecting");
        vec![Effect::Worker(command)]
    }

    fn teach_station(&mut self, index: usize) -> Vec<Effect> {
        if let Some(why) = self.run_in_the_way("teaching a jog station") {
            return self.refuse(&why);
        }
        let Some(name) = crate::workflow::ur_setup::STATION_NAMES.get(index) else {
            return self.refuse("there are only the jog stations A, B, C and D");
        };
        let CellChoice::Ur(setup) = &mut self.cell.choice else {
            return self
                .refuse("jog stations are taught on a UR robot (choose UR robot on screen 1)");
        };
        let Some(status) = self.cell.status.filter(|_| self.cell.connected.is_some()) else {
            return self
                .refuse("connect to the robot first: the station is where its flange is now");
        };
        setup.stations[index] = Some(crate::ur::pendant::values_of_pose(&status.base_from_flange));
        self.unsaved = true;
        let line = format!(
            "jog station {name} taught at {}",
            crate::ur::pendant::format_pose(&status.base_from_flange)
        );
        self.log_line(line);
        Vec::new()
    }

    fn load_stations(&mut self) -> Vec<Effect> {
        if let Some(why) = self.run_in_the_way("loading the jog stations") {
            return self.refuse(&why);
        }
        if !matches!(self.cell.choice, CellChoice::Ur(_)) {
            return self.refuse("jog stations are for a UR robot (choose UR robot on screen 1)");
        }
        vec![Effect::OpenStationsDialog]
    }

    fn start_commissioning(&mut self) -> Vec<Effect> {
        if self.is_running() {
            return self.refuse("a run is in progress");
        }
        if let Some(why) = self.question_pending() {
            return self.refuse(why);
        }
        let Some((pin, housing)) = self.cell.connected.as_ref().map(|c| (c.pin, c.sensor_body))
        else {
            return self.refuse("connect to a cell first (screen 1)");
        };
        if let Some(why) = self.pin_left_turned() {
            return self.refuse(&why);
        }
        if !self.on_robot() {
            return self.start_run(
                RunKind::Commissioning,
                Command::Commission {
                    robot: None,
                    housing,
                    ids: self.cell.identifiers.clone(),
                },
            );
        }
        let stations = match &self.cell.choice {
            CellChoice::Ur(setup) => setup.jog_stations(),
            CellChoice::Virtual { .. } => {
                Err("the cell choice changed to the virtual cell; connect again".into())
            }
        };
        let stations = match stations {
            Ok(stations) => stations,
            Err(why) => return self.refuse(&why),
        };
        let first_move = match self.commissioning_first_move() {
            Some(Ok(first)) => first,
            Some(Err(why)) => return self.refuse(&why),
            None => {
                return self.refuse("the robot's position is not known yet; wait for its samples");
            }
        };
        self.start_or_ask(
            RunKind::Commissioning,
            format!(
                "Mount the calibration pin (Ø {} mm, {} mm long) on the flange and check that the robot can reach the jog stations freely, then press Continue",
                pin.diameter_mm, pin.length_mm
            ),
            Command::Commission {
                robot: Some(Box::new(RobotCommissioning {
                    stations,
                    pin,
                    first_move,
                })),
                housing,
                ids: self.cell.identifiers.clone(),
            },
        )
    }

    fn start_calibration(&mut self, kind: CalibrationKind) -> Vec<Effect> {
        if self.is_running() {
            return self.refuse("a run is in progress");
        }
        if let Some(why) = self.question_pending() {
            return self.refuse(why);
        }
        if let Some(question) = self.measured_elsewhere(kind) {
            self.log_line(format!("asking before the run: {question}"));
            self.measured_elsewhere = Some(MeasuredElsewhere {
                question,
                then: Some(kind),
            });
            return Vec::new();
        }
        let plan = match self.plan(kind) {
            Ok(plan) => plan,
            Err(why) => return self.refuse(&why.to_string()),
        };
        // The reference is measured on the good tool; the injected fault is what the tool
        // suffers afterwards.
        let fault = match kind {
            CalibrationKind::Reference => None,
            _ => self.cell.faults.tool,
        };
        let ask = match kind {
            CalibrationKind::Reference => {
                "Mount the tool in its known-good state (the one the program was taught with), then press Continue"
            }
            _ => {
                "Mount the tool as it is now, to be calibrated (bent, worn or new), then press Continue"
            }
        };
        self.start_or_ask(
            RunKind::Calibration(kind),
            ask.to_string(),
            Command::Calibrate {
                plan: Box::new(plan),
                tool_fault: fault,
                ids: self.cell.identifiers.clone(),
            },
        )
    }

    fn stop(&mut self) -> Vec<Effect> {
        if let RunState::Running { stop_requested, .. } = &mut self.run {
            *stop_requested = true;
        }
        if self.tool_change.take().is_some() {
            self.log_line("the waiting run was cancelled");
        }
        self.log_line("Stop pressed");
        vec![Effect::RaiseStop]
    }

    /// A question the technician must answer before anything starts.
    fn question_pending(&self) -> Option<&'static str> {
        self.frame_change.is_some().then_some(
            "first answer whether to keep the sensor frame in use or replace it by the new one",
        )
    }

    fn answer_measured_elsewhere(&mut self, answer: KeepOrDrop) -> Vec<Effect> {
        let Some(asked) = self.measured_elsewhere.take() else {
            return self.refuse("nothing is waiting for keep or drop");
        };
        let now = self.measured_now();
        match answer {
            KeepOrDrop::Cancel => {
                self.log_line("keep or drop: decided later");
                Vec::new()
            }
            KeepOrDrop::Keep => {
                if let Some(c) = &mut self.commissioning.sensor {
                    c.measured_for = now.clone();
                }
                if let Some(r) = &mut self.calibrate.reference {
                    r.measured_for = now.clone();
                }
                self.unsaved = true;
                self.log_line(format!(
                    "kept the sensor frame and the reference for {}",
                    now.describe_tool()
                ));
                match asked.then {
                    Some(kind) => self.start_calibration(kind),
                    None => Vec::new(),
                }
            }
            KeepOrDrop::Drop => {
                let sensor_elsewhere = self
                    .commissioning
                    .sensor
                    .as_ref()
                    .is_some_and(|c| !c.measured_for.sensor_changes(&now).is_empty());
                if sensor_elsewhere {
                    // The reference and results were measured in the dropped frame.
                    self.commissioning.sensor = None;
                    self.calibrate.reference = None;
                    self.log_line("dropped the sensor frame and the reference: commission the sensor here (screen 2)");
                } else {
                    self.calibrate.reference = None;
                    self.log_line(format!(
                        "dropped the reference: calibrate the reference of {} (screen 4)",
                        now.describe_tool()
                    ));
                }
                self.calibrate.last = None;
                self.calibrate.opened_result = None;
                self.unsaved = true;
                Vec::new()
            }
        }
    }

    fn confirm_tool_change(&mut self) -> Vec<Effect> {
        let Some(change) = self.tool_change.take() else {
            return self.refuse("nothing is waiting for a tool change");
        };
        if self.is_running() {
            return self.refuse("a run is in progress");
        }
        if self.cell.connected.is_none() {
            return self.refuse("the robot is not connected any more; connect again (screen 1)");
        }
        self.log_line(format!("technician: done ({})", change.ask));
        self.start_run(change.kind, change.command)
    }

    fn jog(&mut self, axis: usize, positive: bool) -> Vec<Effect> {
        if self.is_running() {
            return self.refuse("wait for the motion to end, or press Stop");
        }
        if self.cell.connected.is_none() {
            return self.refuse("connect to a cell first (screen 1)");
        }
        let mut delta_mm = [0.0; 3];
        delta_mm[axis.min(2)] = if positive {
            self.commissioning.jog_step_mm
        } else {
            -self.commissioning.jog_step_mm
        };
        self.run = RunState::Running {
            kind: RunKind::Jog,
            stop_requested: false,
        };
        vec![Effect::Worker(Command::Jog { delta_mm })]
    }

    fn start_manual_capture(&mut self) -> Vec<Effect> {
        if self.is_running() {
            return self.refuse("a run is in progress");
        }
        if self.cell.connected.is_none() {
            return self.refuse("connect to a cell first (screen 1)");
        }
        self.commissioning.manual = ManualCapture {
            from_edge: self.commissioning.jog_edges.len(),
            ..ManualCapture::default()
        };
        self.commissioning.pin_on_flange = true;
        if self.on_robot() {
            self.log_line("manual capture: mount the calibration pin by hand before jogging");
            Vec::new()
        } else {
            self.log_line("manual capture: the pin is mounted");
            vec![Effect::Worker(Command::MountPin)]
        }
    }

    fn select_manual_pass(&mut self, point: JogPoint, pass: ManualPass) -> Vec<Effect> {
        self.commissioning
            .manual
            .select(point, pass, self.commissioning.jog_edges.len());
        Vec::new()
    }

    fn redo_manual_point(&mut self, point: JogPoint) -> Vec<Effect> {
        self.commissioning
            .manual
            .redo(point, self.commissioning.jog_edges.len());
        Vec::new()
    }

    fn turn_pin(&mut self, attitude: PinAttitude) -> Vec<Effect> {
        if self.is_running() {
            return self.refuse("wait for the motion to end, or press Stop");
        }
        let Some(pin) = self.cell.connected.as_ref().map(|c| c.pin) else {
            return self.refuse("connect to a cell first (screen 1)");
        };
        let Some(flange) = self.cell.status.as_ref().map(|s| s.base_from_flange) else {
            return self.refuse("the robot's position is not known yet; wait for its samples");
        };
        // The pin swings about the flange: checked against the housing all the way round.
        let Some(estimate) = self.sensor_estimate() else {
            return self.refuse(
                "tcfcal does not know where the sensor is, so it cannot check that the turning pin clears its housing: load the jog stations on screen 1, or commission the sensor first",
            );
        };
        if let Err(refusal) = crate::procedure::jog::check_turn(
            &estimate.body,
            &pin,
            &flange,
            attitude.direction().into(),
            estimate.uncertainty_mm,
        ) {
            return self.refuse(&format!(
                "{refusal} (sensor position {})",
                estimate.source.describe()
            ));
        }
        self.run = RunState::Running {
            kind: RunKind::Jog,
            stop_requested: false,
        };
        vec![Effect::Worker(Command::TurnPin {
            pin_direction: attitude.direction(),
        })]
    }

    fn set_tool_fault(&mut self, fault: Option<ToolFault>) -> Vec<Effect> {
        self.cell.faults.tool = fault;
        self.unsaved = true;
        Vec::new()
    }

    fn accept_result(&mut self) -> Vec<Effect> {
        let Some(last) = &mut self.calibrate.last else {
            return self.refuse("there is no result to accept");
        };
        last.accepted = true;
        let tcf = last.result.flange_from_tool;
        let line = format!("accepted new TCF {}", last.report.tcf.urscript);
        self.calibrate.accepted_tcf = Some(tcf);
        self.unsaved = true;
        self.log_line(line);
        if let Some(robot) = self.robot_tcf().filter(|r| !super::same_tcf(&r.pose, &tcf)) {
            self.log_line(format!(
                "the robot's program still uses {}: press Apply to robot to publish the accepted TCF, or set it on the pendant",
                robot.describe()
            ));
        }
        Vec::new()
    }

    fn apply_to_robot(&mut self) -> Vec<Effect> {
        if self.is_running() {
            return self.refuse("wait for the run to finish before applying a TCF");
        }
        let Some(last) = &self.calibrate.last else {
            return self.refuse("there is no result to apply");
        };
        if self.cell.connected.is_none() {
            return self
                .refuse("connect to the robot first (screen 1): the TCF goes to its program");
        }
        let tcf = last.result.flange_from_tool;
        let effects = self.accept_result();
        self.log_line(if self.on_robot() {
            "publishing the accepted TCF to the robot's TCF registers"
        } else {
            "applying the accepted TCF to the virtual cell"
        });
        effects
            .into_iter()
            .chain([Effect::Worker(Command::PublishTcf(tcf))])
            .collect()
    }

    fn analyse_last_run(&mut self) -> Vec<Effect> {
        match self.troubleshoot.analyse_last_run() {
            Ok(()) => Vec::new(),
            Err(why) => self.refuse(&why),
        }
    }

    /// Takes the jog edges of the current manual pass as its sweep (`procedure::jog`
    /// checks it); with all four points, offers the frame they give.
    fn capture_manual_pass(&mut self) -> Vec<Effect> {
        let Some(pin) = self.cell.connected.as_ref().map(|c| c.pin) else {
            return self.refuse("connect to a cell first (screen 1)");
        };
        let (point, pass) = (
            self.commissioning.manual.point,
            self.commissioning.manual.pass,
        );
        let capture = match self
            .commissioning
            .manual
            .capture(&self.commissioning.jog_edges, &pin)
        {
            Ok(capture) => capture,
            Err(why) => return self.refuse(&why.to_string()),
        };
        self.log_line(format!(
            "{point} {} captured: blocked at ({:.3}, {:.3}, {:.3}), clear at ({:.3}, {:.3}, {:.3}) mm",
            pass.describe(),
            capture.blocked.x,
            capture.blocked.y,
            capture.blocked.z,
            capture.clear.x,
            capture.clear.y,
            capture.clear.z
        ));
        let Some(captures) = self.commissioning.manual.all_captures() else {
            return Vec::new();
        };
        let points = match captures.map(|c| c.beam_point()) {
            [Ok(a), Ok(b), Ok(c), Ok(d)] => [a, b, c, d],
            _ => {
                return self
                    .refuse("a captured point has no position; redo the points that look wrong");
            }
        };
        // The pin's detection height is not measured by hand: the reference calibration
        // learns the tool's own from the taught TCF.
        let commissioned = match Commissioned::from_points(points, [0.0; 2], self.measured_now()) {
            Ok(commissioned) => commissioned,
            Err(why) => return self.refuse(&format!("{why}; redo the points that look wrong")),
        };
        let result = crate::procedure::CommissioningResult {
            captures,
            points: crate::geometry::BeamPoints::from_array(points),
            frame: commissioned.frame,
            perpendicularity: commissioned.perpendicularity.clone(),
            pin_detection_height_mm: commissioned.pin_detection_height_mm,
        };
        let record = self.commissioning_record(&result, "captured by hand", None);
        self.offer_commissioned(commissioned, "captured by hand", record)
    }

    /// The technician takes the RE-MOUNT verdict upon themselves: the runs may measure in
    /// the frame; recorded in the history with the figures overridden.
    fn override_remount(&mut self) -> Vec<Effect> {
        if let Some(why) = self.run_in_the_way("overriding the perpendicularity verdict") {
            return self.refuse(&why);
        }
        let Some(advice) = self.remount_blocks() else {
            return self.refuse("there is no RE-MOUNT verdict to override");
        };
        self.commissioning.remount_overridden = true;
        self.unsaved = true;
        let line = format!(
            "the technician overrode the RE-MOUNT verdict ({advice}): runs measure in this sensor frame anyway"
        );
        self.log_line(line);
        vec![Effect::Record(Box::new(self.override_record(&advice)))]
    }

    /// Keep the frame in use or replace it by the new commissioning; the new one is recorded
    /// with what was decided.
    fn answer_frame_change(&mut self, choice: FrameChoice) -> Vec<Effect> {
        let Some(change) = self.frame_change.take() else {
            return self.refuse("nothing is waiting for keep or replace");
        };
        let mut record = change.record;
        let describe = |c: &Commissioned| {
            let o = c.frame.origin();
            format!(
                "ε {:.3}°, M ({:.3}, {:.3}, {:.3}) mm",
                c.perpendicularity.epsilon_deg, o.x, o.y, o.z
            )
        };
        match choice {
            FrameChoice::KeepInUse => {
                let kept = self
                    .commissioning
                    .sensor
                    .as_ref()
                    .map(describe)
                    .unwrap_or_default();
                let line = format!(
                    "kept the sensor frame in use ({kept}); the new one ({}, {}) is not used",
                    change.how,
                    describe(&change.new)
                );
                record.entry.note = format!(
                    "{}; not used: the frame in use ({kept}) was kept",
                    record.entry.note
                );
                self.log_line(line);
            }
            FrameChoice::Replace => {
                let old = self
                    .commissioning
                    .sensor
                    .as_ref()
                    .map(describe)
                    .unwrap_or_default();
                record.entry.note =
                    format!("{}; replaced the frame in use ({old})", record.entry.note);
                self.log_line(format!("replaced the sensor frame in use ({old})"));
                self.set_commissioned(change.new, change.how);
            }
        }
        vec![Effect::Record(record)]
    }
}
