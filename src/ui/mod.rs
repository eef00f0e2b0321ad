//! The commissioning app's window: the shell that feeds the model, carries out its effects
//! (worker commands and Stop here, file dialogs here with the files themselves written and read
//! by `app::executor`) and hands the outcome back to the model as [`ShellEvent`]s, and lays out
//! the top bar with the Stop button, the navigation and the current screen. Each screen has its
//! file (`cell`, `commissioning`, `perpendicularity`, `reference`, `calibrate`, `troubleshoot`,
//! [`history`]), the pieces they share are in `widgets`.

mod calibrate;
mod cell;
mod commissioning;
mod frame_change;
pub mod history;
mod native;
mod perpendicularity;
pub mod plots;
mod reference;
pub mod schematic;
mod troubleshoot;
mod widgets;

use std::collections::VecDeque;
use std::path::PathBuf;
use std::sync::mpsc::{self, Receiver, Sender};
use std::time::{Duration, Instant};

use egui::{Color32, RichText, Ui};

use crate::app::executor::{self, Executor};
use crate::app::{
    CellChoice, Effect, Intent, KeepOrDrop, Model, Screen, ShellEvent, Worker, WrittenFile,
};
use crate::session;

pub use native::{DEFAULT_SIZE, Scripted, run, save_png, screenshot, script_for};

/// The app's desktop id (reverse DNS): the window's Wayland app_id and X11 WM_CLASS, and the
/// name of the desktop file, the AppStream metainfo and the icon in `packaging/`, so the
/// desktop finds the launcher and icon of a running window.
pub const APP_ID: &str = "io.github.tcfcal.Tcfcal";

/// Where file dialogs get their answers: the desktop's dialogs, or a script (tests, docs).
#[derive(Debug, Clone)]
pub enum Dialogs {
    Native,
    /// Each dialog takes the next path; an empty queue is a cancelled dialog.
    Scripted(VecDeque<PathBuf>),
    /// A desktop without file dialogs (no xdg portal, no zenity): every dialog fails at
    /// once, and saves go to `fallback` instead (tests; the native dialogs fall back so too).
    Unavailable {
        fallback: PathBuf,
    },
}

/// A native dialog that returns nothing sooner than this never showed: no person closes
/// one so fast (rfd reports a missing portal as a cancel).
const DIALOG_FAILED_WITHIN: Duration = Duration::from_millis(250);

/// What to install when no file dialog can be shown.
const NO_DIALOG: &str = "no file dialog could be shown (install xdg-desktop-portal with xdg-desktop-portal-gtk, or zenity)";

/// Where saves go when no file dialog can be shown: ~/Documents/tcfcal.
fn fallback_folder() -> Option<PathBuf> {
    std::env::var_os("HOME")
        .filter(|h| !h.is_empty())
        .map(|h| PathBuf::from(h).join("Documents").join("tcfcal"))
}

/// How the app starts.
#[derive(Debug, Clone)]
pub struct StartOptions {
    /// The cell to offer first.
    pub cell: CellChoice,
    /// Restore and keep the autosave here (`None`: no autosave).
    pub autosave: Option<PathBuf>,
    pub dialogs: Dialogs,
    /// The history database runs are recorded in (`None`: nothing is recorded).
    pub history: Option<PathBuf>,
}

impl Default for StartOptions {
    fn default() -> Self {
        StartOptions {
            cell: CellChoice::default(),
            autosave: session::autosave_path(),
            dialogs: Dialogs::Native,
            history: crate::history::default_path(),
        }
    }
}

/// What a file dialog answered.
enum DialogAnswer {
    /// The technician closed the dialog without choosing.
    Cancelled,
    /// No dialog could be shown; saves go to a file in `fallback` (if known).
    Unavailable {
        kind: DialogKind,
        fallback: Option<PathBuf>,
    },
    SaveSession(PathBuf),
    OpenSession(PathBuf),
    OpenTrace(PathBuf),
    ExportResult(PathBuf),
    SaveTrace(PathBuf),
    OpenStations(PathBuf),
    Report(PathBuf),
}

/// The app: the model, the worker and the shell's own bits.
pub struct TcfcalApp {
    pub model: Model,
    worker: Worker,
    dialogs: Dialogs,
    /// The desktop dialogs' answers (from their threads).
    answers: (Sender<DialogAnswer>, Receiver<DialogAnswer>),
    /// The scripted dialogs' answers, taken in the next frame.
    scripted: Vec<DialogAnswer>,
    /// Reads and writes the files, the autosave and the history.
    files: Executor,
    /// A session open waiting for "discard unsaved changes?".
    confirm_open: bool,
    /// Closing the window, waiting for an answer or for the run or the save to end.
    closing: Option<Closing>,
    /// The technician agreed to close without saving.
    close_confirmed: bool,
    /// Dialogs asked for while taking in the worker's news, opened in the next frame.
    deferred: Vec<Effect>,
    /// An open for which no file dialog could be shown: the path the technician types.
    typed_open: Option<TypedOpen>,
}

impl TcfcalApp {
    pub fn new(ctx: &egui::Context, options: StartOptions) -> Self {
        let repaint_ctx = ctx.clone();
        Self::with_repaint(move || repaint_ctx.request_repaint(), options)
    }

    /// The app whose worker calls `repaint` when there is news (tests pass a no-op).
    pub fn with_repaint(repaint: impl Fn() + Send + 'static, options: StartOptions) -> Self {
        let worker = Worker::spawn(repaint);
        let mut model = Model::new();
        model.cell.choice = options.cell;
        let files = Executor::new(options.history, options.autosave);
        let restored = files.restore();
        let mut app = TcfcalApp {
            model,
            worker,
            dialogs: options.dialogs,
            answers: mpsc::channel(),
            scripted: Vec::new(),
            files,
            confirm_open: false,
            closing: None,
            close_confirmed: false,
            deferred: Vec::new(),
            typed_open: None,
        };
        if let Some(event) = restored {
            app.take_in(event);
        }
        app
    }

    /// Hands the model what the shell did and carries out what it asks next.
    fn take_in(&mut self, event: ShellEvent) {
        for effect in self
            .model
            .on_shell_event(event, crate::history::now_unix_s())
        {
            self.carry_out_windowless(effect);
        }
    }

    /// Handles an intent as if the user had asked for it (tests, `--screenshot`).
    pub fn apply(&mut self, ctx: &egui::Context, intent: Intent) {
        let effects = self.model.on_intent(intent, crate::history::now_unix_s());
        for effect in effects {
            self.carry_out(ctx, effect);
        }
    }

    /// Takes in the worker's news (also done at the start of every frame) and records the
    /// finished runs.
    pub fn pump(&mut self) {
        for event in self.worker.drain() {
            for effect in self.model.on_event(event, crate::history::now_unix_s()) {
                self.carry_out_windowless(effect);
            }
        }
    }

    /// The effects that need no window: worker commands, Stop, and the files the executor
    /// carries out. A dialog asked for here waits for the next frame.
    fn carry_out_windowless(&mut self, effect: Effect) {
        let effect = match self.files.carry_out(effect) {
            Ok(outcome) => {
                if let Some(event) = outcome {
                    self.take_in(event);
                }
                return;
            }
            Err(effect) => *effect,
        };
        match effect {
            Effect::Worker(command) => {
                if let Err(gone) = self.worker.send(command) {
                    let lost = crate::app::Event::LinkLost(gone.to_string());
                    for effect in self.model.on_event(lost, crate::history::now_unix_s()) {
                        self.carry_out_windowless(effect);
                    }
                }
            }
            Effect::RaiseStop => self.worker.raise_stop(),
            Effect::PullCable => self.worker.cut_link(),
            dialog => self.deferred.push(dialog),
        }
    }

    /// Lets the window close without asking about unsaved changes (`--screenshot`).
    pub fn allow_close(&mut self) {
        self.close_confirmed = true;
    }

    /// For training and tests: pull the virtual cell's cable.
    pub fn pull_cable(&self) {
        self.worker.cut_link();
    }

    fn carry_out(&mut self, ctx: &egui::Context, effect: Effect) {
        match effect {
            Effect::Worker(_)
            | Effect::RaiseStop
            | Effect::PullCable
            | Effect::Record(_)
            | Effect::LoadHistory
            | Effect::OpenTraceFile(_) => self.carry_out_windowless(effect),
            Effect::SaveSessionDialog => self.ask(ctx, DialogKind::SaveSession),
            Effect::OpenSessionDialog => {
                if self.model.unsaved {
                    self.confirm_open = true;
                } else {
                    self.ask(ctx, DialogKind::OpenSession);
                }
            }
            Effect::OpenTraceDialog => self.ask(ctx, DialogKind::OpenTrace),
            Effect::ExportResultDialog => self.ask(ctx, DialogKind::ExportResult),
            Effect::SaveTraceDialog => self.ask(ctx, DialogKind::SaveTrace),
            Effect::OpenStationsDialog => self.ask(ctx, DialogKind::OpenStations),
            Effect::ReportDialog => self.ask(ctx, DialogKind::Report),
        }
    }

    fn ask(&mut self, ctx: &egui::Context, kind: DialogKind) {
        let wrap = move |path: PathBuf| match kind {
            DialogKind::SaveSession => DialogAnswer::SaveSession(path),
            DialogKind::OpenSession => DialogAnswer::OpenSession(path),
            DialogKind::OpenTrace => DialogAnswer::OpenTrace(path),
            DialogKind::ExportResult => DialogAnswer::ExportResult(path),
            DialogKind::SaveTrace => DialogAnswer::SaveTrace(path),
            DialogKind::OpenStations => DialogAnswer::OpenStations(path),
            DialogKind::Report => DialogAnswer::Report(path),
        };
        match &mut self.dialogs {
            Dialogs::Scripted(queue) => {
                // Answered in the next frame, as a desktop dialog would be.
                self.scripted
                    .push(queue.pop_front().map_or(DialogAnswer::Cancelled, wrap));
            }
            Dialogs::Unavailable { fallback } => {
                self.scripted.push(DialogAnswer::Unavailable {
                    kind,
                    fallback: Some(fallback.clone()),
                });
            }
            Dialogs::Native => {
                // The desktop dialog blocks its thread, so it gets its own.
                let tx = self.answers.0.clone();
                let ctx = ctx.clone();
                let spawned = std::thread::Builder::new()
                    .name("tcfcal-dialog".into())
                    .spawn(move || {
                        let asked = Instant::now();
                        let dialog = rfd::FileDialog::new().add_filter("JSON", &["json"]);
                        let path = match kind {
                            DialogKind::SaveSession => {
                                dialog.set_file_name("session.tcfcal.json").save_file()
                            }
                            DialogKind::ExportResult => {
                                dialog.set_file_name("tcf-result.json").save_file()
                            }
                            DialogKind::SaveTrace => {
                                dialog.set_file_name("run.trace.json").save_file()
                            }
                            DialogKind::Report => rfd::FileDialog::new()
                                .add_filter("PDF", &["pdf"])
                                .set_file_name("commissioning-report.pdf")
                                .save_file(),
                            DialogKind::OpenSession
                            | DialogKind::OpenTrace
                            | DialogKind::OpenStations => dialog.pick_file(),
                        };
                        // A failed send: the window closed meanwhile, nobody is left to tell.
                        let answer = match path {
                            Some(path) => wrap(path),
                            None if asked.elapsed() < DIALOG_FAILED_WITHIN => {
                                DialogAnswer::Unavailable {
                                    kind,
                                    fallback: fallback_folder(),
                                }
                            }
                            None => DialogAnswer::Cancelled,
                        };
                        if tx.send(answer).is_ok() {
                            ctx.request_repaint();
                        }
                    });
                if let Err(e) = spawned {
                    self.take_in(ShellEvent::DialogFailed(format!(
                        "the file dialog could not be opened: {e}"
                    )));
                }
            }
        }
    }

    fn answer(&mut self, answer: DialogAnswer) {
        // A save asked for by closing the window: closes it once saved, else the window stays.
        if self.closing == Some(Closing::SaveThenClose) && matches!(answer, DialogAnswer::Cancelled)
        {
            self.closing = None;
        }
        match answer {
            DialogAnswer::Cancelled => {}
            DialogAnswer::Unavailable { kind, fallback } => self.without_dialog(kind, fallback),
            DialogAnswer::SaveSession(path) => {
                self.write(WrittenFile::Session, path);
                if self.closing == Some(Closing::SaveThenClose) && self.model.unsaved {
                    // Not saved: the error is on screen and the window stays.
                    self.closing = None;
                }
            }
            DialogAnswer::OpenSession(path) => self.take_in(executor::read_session(&path, false)),
            DialogAnswer::ExportResult(path) => self.write(WrittenFile::Result, path),
            DialogAnswer::SaveTrace(path) => self.write(WrittenFile::Trace, path),
            DialogAnswer::Report(path) => self.write(WrittenFile::Report, path),
            DialogAnswer::OpenStations(path) => self.take_in(executor::read_stations(&path)),
            DialogAnswer::OpenTrace(path) => self.take_in(executor::open_trace(&path)),
        }
    }

    /// Has the executor write `file` to `path` and tells the model how it went.
    fn write(&mut self, file: WrittenFile, path: PathBuf) {
        if let Some(event) = self.files.write(file, path, &self.model) {
            self.take_in(event);
        }
    }

    /// No dialog could be shown: a save goes to a named file in `fallback` and says where;
    /// an open says what to install.
    fn without_dialog(&mut self, kind: DialogKind, fallback: Option<PathBuf>) {
        let what = match kind {
            DialogKind::SaveSession => Some(("session", "tcfcal.json")),
            DialogKind::ExportResult => Some(("result", "json")),
            DialogKind::SaveTrace => Some(("trace", "trace.json")),
            DialogKind::Report => Some(("report", "pdf")),
            DialogKind::OpenSession | DialogKind::OpenTrace | DialogKind::OpenStations => None,
        };
        if what.is_none() {
            // An open: the technician types the path instead, starting from the folder the
            // saves without a dialog go to.
            self.typed_open = Some(TypedOpen {
                kind,
                path: fallback
                    .map(|f| format!("{}/", f.display()))
                    .unwrap_or_default(),
                focused: false,
            });
            return;
        }
        let (Some((what, extension)), Some(folder)) = (what, fallback) else {
            self.take_in(ShellEvent::DialogFailed(format!(
                "{NO_DIALOG}; nothing was saved"
            )));
            if self.closing == Some(Closing::SaveThenClose) {
                self.closing = None;
            }
            return;
        };
        if let Err(e) = std::fs::create_dir_all(&folder) {
            self.take_in(ShellEvent::DialogFailed(format!(
                "{NO_DIALOG}, and the folder {} for saving without one cannot be made: {e}",
                folder.display()
            )));
            if self.closing == Some(Closing::SaveThenClose) {
                self.closing = None;
            }
            return;
        }
        let path = executor::fallback_path(
            &folder,
            what,
            extension,
            &self.model.cell.identifiers,
            crate::history::now_unix_s(),
        );
        let answer = match kind {
            DialogKind::SaveSession => DialogAnswer::SaveSession(path.clone()),
            DialogKind::ExportResult => DialogAnswer::ExportResult(path.clone()),
            DialogKind::SaveTrace => DialogAnswer::SaveTrace(path.clone()),
            _ => DialogAnswer::Report(path.clone()),
        };
        self.answer(answer);
        // Saved (else the write's own error stands): say why it went there.
        if path.exists() {
            self.take_in(ShellEvent::DialogFailed(format!(
                "{NO_DIALOG}: the {what} was saved to {} instead",
                path.display()
            )));
        }
    }

    fn autosave_now(&mut self, force: bool) {
        if let Some(event) = self.files.autosave(&self.model, force) {
            self.take_in(event);
        }
    }

    /// One frame of the whole window.
    pub fn frame(&mut self, ui: &mut Ui) {
        let ctx = ui.ctx().clone();
        self.pump();
        for effect in std::mem::take(&mut self.deferred) {
            self.carry_out(&ctx, effect);
        }
        for answer in std::mem::take(&mut self.scripted) {
            self.answer(answer);
        }
        while let Ok(answer) = self.answers.1.try_recv() {
            self.answer(answer);
        }
        let mut intents = Vec::new();
        if ctx.input(|i| i.key_pressed(egui::Key::Escape)) {
            intents.push(Intent::Stop);
        }
        let stop_at = top_bar(ui, &self.model, &mut intents);
        navigation(ui, &self.model, &mut intents);
        // The error banner sits below the screen, so it never pushes the screen's buttons away
        // from under the pointer when it appears.
        if let Some(error) = &self.model.messages.error {
            egui::Panel::bottom("error_banner").show(ui, |ui| {
                egui::Frame::new()
                    .fill(Color32::from_rgb(255, 228, 225))
                    .inner_margin(6.0)
                    .show(ui, |ui| {
                        ui.horizontal_wrapped(|ui| {
                            ui.label(RichText::new(error).color(Color32::from_rgb(140, 20, 10)));
                            if ui.button("Dismiss").clicked() {
                                intents.push(Intent::DismissError);
                            }
                        });
                    });
            });
        }
        egui::CentralPanel::default_margins().show(ui, |ui| {
            screen(ui, &self.model, &mut intents);
        });
        if let Some(change) = &self.model.tool_change {
            egui::Modal::new(egui::Id::unique("tool_change")).show(&ctx, |ui| {
                ui.heading("Tool change by hand");
                ui.label(&change.ask);
                ui.label("Nothing moves until you press Continue.");
                ui.horizontal(|ui| {
                    if ui.button("Continue").clicked() {
                        intents.push(Intent::ConfirmToolChange);
                    }
                    if ui.button("Cancel").clicked() {
                        intents.push(Intent::CancelToolChange);
                    }
                });
            });
        }
        if let Some(asked) = &self.model.measured_elsewhere {
            egui::Modal::new(egui::Id::unique("measured_elsewhere")).show(&ctx, |ui| {
                ui.set_max_width(520.0);
                ui.heading("Measured for another cell, sensor or tool");
                ui.label(&asked.question);
                ui.label(
                    "Keep them only if it is the same sensor, not moved, and the same tool under a new name. Nothing moves until you choose.",
                );
                ui.horizontal(|ui| {
                    if ui.button("Keep them for the names of now").clicked() {
                        intents.push(Intent::AnswerMeasuredElsewhere(KeepOrDrop::Keep));
                    }
                    if ui.button("Drop them").clicked() {
                        intents.push(Intent::AnswerMeasuredElsewhere(KeepOrDrop::Drop));
                    }
                    if ui.button("Cancel").clicked() {
                        intents.push(Intent::AnswerMeasuredElsewhere(KeepOrDrop::Cancel));
                    }
                });
            });
        }
        frame_change::dialog(&ctx, &self.model, &mut intents);
        self.typed_open_dialog(&ctx);
        if self.confirm_open {
            let mut answer = None;
            egui::Modal::new(egui::Id::unique("confirm_open")).show(&ctx, |ui| {
                ui.label("The session has unsaved changes. Discard them and open another?");
                ui.horizontal(|ui| {
                    if ui.button("Discard and open").clicked() {
                        answer = Some(true);
                    }
                    if ui.button("Keep working").clicked() {
                        answer = Some(false);
                    }
                });
            });
            if let Some(discard) = answer {
                self.confirm_open = false;
                if discard {
                    self.ask(&ctx, DialogKind::OpenSession);
                }
            }
        }
        self.closing_dialogs(&ctx, &mut intents);
        stop_button(&ctx, stop_at, &mut intents);
        for intent in intents {
            self.apply(&ctx, intent);
        }
        self.autosave_now(false);
        if self.model.is_running() {
            ctx.request_repaint_after(Duration::from_millis(50));
        }
    }
}

impl TcfcalApp {
    /// Without a file dialog, an open asks for the file's path in a field of its own.
    fn typed_open_dialog(&mut self, ctx: &egui::Context) {
        let Some(typed) = &mut self.typed_open else {
            return;
        };
        let what = match typed.kind {
            DialogKind::OpenSession => "session",
            DialogKind::OpenTrace => "trace",
            DialogKind::OpenStations => "jog stations file",
            _ => "file",
        };
        let mut chosen = None;
        egui::Modal::new(egui::Id::unique("typed_open")).show(ctx, |ui| {
            ui.set_max_width(560.0);
            ui.heading(format!("Open a {what}"));
            ui.label(format!(
                "{}: type the path of the {what} to open.",
                capitalised(NO_DIALOG)
            ));
            let label = ui.label("Path of the file");
            let mut output = egui::TextEdit::singleline(&mut typed.path)
                .desired_width(520.0)
                .hint_text("/home/you/Documents/tcfcal/...")
                .show(ui);
            let field = output.response.response.clone().labelled_by(label.id);
            // Ready to type the file's name after the folder: focused, the cursor at the end.
            if !typed.focused {
                typed.focused = true;
                let end = egui::text::CCursor::new(typed.path.chars().count());
                output
                    .state
                    .cursor
                    .set_char_range(Some(egui::text::CCursorRange::one(end)));
                output.state.store(ui.ctx(), field.id);
                field.request_focus();
            }
            let entered = field.lost_focus() && ui.input(|i| i.key_pressed(egui::Key::Enter));
            ui.horizontal(|ui| {
                if ui.button("Open").clicked() || entered {
                    chosen = Some(true);
                }
                if ui.button("Cancel").clicked() {
                    chosen = Some(false);
                }
            });
        });
        match chosen {
            Some(true) => {
                if let Some(typed) = self.typed_open.take() {
                    let path = PathBuf::from(typed.path.trim());
                    self.answer(match typed.kind {
                        DialogKind::OpenSession => DialogAnswer::OpenSession(path),
                        DialogKind::OpenTrace => DialogAnswer::OpenTrace(path),
                        _ => DialogAnswer::OpenStations(path),
                    });
                }
            }
            Some(false) => self.typed_open = None,
            None => {}
        }
    }

    /// Closing the window: a run in progress asks about the robot first, unsaved changes
    /// whether to save them; "Save" and "Stop the robot" finish the close once done.
    fn closing_dialogs(&mut self, ctx: &egui::Context, intents: &mut Vec<Intent>) {
        if ctx.input(|i| i.viewport().close_requested()) && !self.close_confirmed {
            if self.model.is_running() {
                ctx.send_viewport_cmd(egui::ViewportCommand::CancelClose);
                self.closing = Some(Closing::Running);
            } else if self.model.unsaved {
                ctx.send_viewport_cmd(egui::ViewportCommand::CancelClose);
                self.closing = Some(Closing::Unsaved);
            }
        }
        if self.closing == Some(Closing::StopThenClose) && !self.model.is_running() {
            self.closing = None;
            if self.model.unsaved {
                self.closing = Some(Closing::Unsaved);
            } else {
                self.close(ctx);
            }
        }
        if self.closing == Some(Closing::SaveThenClose) && !self.model.unsaved {
            self.close(ctx);
        }
        let mut answer = None;
        match self.closing {
            Some(Closing::Running) => {
                let kind = match &self.model.run {
                    crate::app::RunState::Running { kind, .. } => kind.describe(),
                    _ => "connection",
                };
                egui::Modal::new(egui::Id::unique("confirm_close_running")).show(ctx, |ui| {
                    ui.label(format!(
                        "A {kind} is in progress: the robot is moving. Stop the robot and close the window, or keep the run going?"
                    ));
                    ui.horizontal(|ui| {
                        if ui.button("Stop the robot and close").clicked() {
                            answer = Some(CloseAnswer::StopAndClose);
                        }
                        if ui.button("Keep running").clicked() {
                            answer = Some(CloseAnswer::Stay);
                        }
                    });
                });
            }
            Some(Closing::Unsaved) => {
                egui::Modal::new(egui::Id::unique("confirm_close")).show(ctx, |ui| {
                    ui.label("The session has changes not saved to a file (the autosave keeps them). Save before closing?");
                    ui.horizontal(|ui| {
                        if ui.button("Save session...").clicked() {
                            answer = Some(CloseAnswer::Save);
                        }
                        if ui.button("Close without saving").clicked() {
                            answer = Some(CloseAnswer::Discard);
                        }
                        if ui.button("Keep working").clicked() {
                            answer = Some(CloseAnswer::Stay);
                        }
                    });
                });
            }
            Some(Closing::StopThenClose | Closing::SaveThenClose) | None => {}
        }
        match answer {
            Some(CloseAnswer::StopAndClose) => {
                intents.push(Intent::Stop);
                self.closing = Some(Closing::StopThenClose);
            }
            Some(CloseAnswer::Save) => {
                intents.push(Intent::SaveSession);
                self.closing = Some(Closing::SaveThenClose);
            }
            Some(CloseAnswer::Discard) => self.close(ctx),
            Some(CloseAnswer::Stay) => self.closing = None,
            None => {}
        }
    }

    fn close(&mut self, ctx: &egui::Context) {
        self.closing = None;
        self.close_confirmed = true;
        self.worker.raise_stop();
        ctx.send_viewport_cmd(egui::ViewportCommand::Close);
    }
}

/// Where closing the window stands.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Closing {
    /// Asking what to do about the run in progress.
    Running,
    /// Asking whether to save.
    Unsaved,
    /// Stop pressed: close once the run has ended (asking about unsaved changes first).
    StopThenClose,
    /// Close once the session is saved (a cancelled or failed save keeps the window).
    SaveThenClose,
}

enum CloseAnswer {
    StopAndClose,
    Save,
    Discard,
    Stay,
}

/// An open waiting for its typed path.
struct TypedOpen {
    kind: DialogKind,
    path: String,
    /// The field was given the focus once (then the technician may move it).
    focused: bool,
}

fn capitalised(text: &str) -> String {
    let mut chars = text.chars();
    chars
        .next()
        .map(|c| c.to_uppercase().chain(chars).collect())
        .unwrap_or_default()
}

#[derive(Debug, Clone, Copy)]
enum DialogKind {
    SaveSession,
    OpenSession,
    OpenTrace,
    ExportResult,
    SaveTrace,
    OpenStations,
    Report,
}

impl eframe::App for TcfcalApp {
    fn ui(&mut self, ui: &mut Ui, _frame: &mut eframe::Frame) {
        self.frame(ui);
    }

    fn on_exit(&mut self, _gl: Option<&eframe::glow::Context>) {
        self.worker.raise_stop();
        self.autosave_now(true);
    }
}

/// Draws the current screen; each reads the model, says what to do next and why, and pushes
/// intents (none changes the model itself).
fn screen(ui: &mut Ui, model: &Model, intents: &mut Vec<Intent>) {
    egui::ScrollArea::vertical()
        .auto_shrink([false, false])
        .show(ui, |ui| match model.screen {
            Screen::Cell => cell::view(ui, model, intents),
            Screen::Commissioning => commissioning::view(ui, model, intents),
            Screen::Perpendicularity => perpendicularity::view(ui, model, intents),
            Screen::Reference => reference::view(ui, model, intents),
            Screen::Calibrate => calibrate::view(ui, model, intents),
            Screen::Troubleshoot => troubleshoot::view(ui, model, intents),
            Screen::History => history::view(ui, model, intents),
        });
}

/// The Stop button's size: big enough for a gloved finger.
const STOP_SIZE: egui::Vec2 = egui::vec2(110.0, 34.0);

/// The Stop button, in a layer above every dialog (a modal dims and blocks what is under it,
/// and Stop must act from every state), at the place the top bar keeps free for it.
fn stop_button(ctx: &egui::Context, at: egui::Pos2, intents: &mut Vec<Intent>) {
    egui::Area::new(egui::Id::unique("stop_button"))
        .order(egui::Order::Tooltip)
        .fixed_pos(at)
        .show(ctx, |ui| {
            let stop = egui::Button::new(
                RichText::new("STOP")
                    .color(Color32::WHITE)
                    .strong()
                    .size(18.0),
            )
            .fill(Color32::from_rgb(200, 30, 30))
            .min_size(STOP_SIZE);
            if ui
                .add(stop)
                .on_hover_text("Stops the robot at once (Esc)")
                .clicked()
            {
                intents.push(Intent::Stop);
            }
        });
}

/// The top bar; returns where the Stop button goes.
fn top_bar(ui: &mut Ui, model: &Model, intents: &mut Vec<Intent>) -> egui::Pos2 {
    egui::Panel::top("top_bar")
        .show(ui, |ui| {
            ui.horizontal(|ui| {
                let (stop_rect, _) = ui.allocate_exact_size(STOP_SIZE, egui::Sense::hover());
                ui.separator();
                ui.label(RichText::new("tcfcal").strong().size(18.0));
                let status = match &model.run {
                    crate::app::RunState::Idle => match &model.cell.connected {
                        Some(_) => "connected, idle".to_string(),
                        None => "not connected".to_string(),
                    },
                    crate::app::RunState::Connecting => "connecting...".to_string(),
                    crate::app::RunState::Running {
                        kind,
                        stop_requested,
                    } => {
                        if *stop_requested {
                            format!("stopping the {}...", kind.describe())
                        } else {
                            format!("running: {}", kind.describe())
                        }
                    }
                };
                ui.label(status);
                ui.separator();
                let mut training = model.training;
                if ui
                    .checkbox(&mut training, "Training mode (show ground truth)")
                    .changed()
                {
                    intents.push(Intent::SetTraining(training));
                }
                ui.separator();
                if ui.button("Save session...").clicked() {
                    intents.push(Intent::SaveSession);
                }
                // Opening a session during a run would replace what the run belongs to.
                if ui
                    .add_enabled(!model.is_running(), egui::Button::new("Open session..."))
                    .on_disabled_hover_text(
                        "Wait for the run to end (or press STOP), then open a session",
                    )
                    .clicked()
                {
                    intents.push(Intent::OpenSession);
                }
                if ui.button("Commissioning report (PDF)...").clicked() {
                    intents.push(Intent::MakeReport);
                }
                if model.unsaved {
                    ui.label(RichText::new("unsaved changes").italics());
                }
                if let Some(notice) = &model.messages.notice {
                    ui.label(RichText::new(notice).color(Color32::from_rgb(40, 160, 70)));
                }
                stop_rect.min
            })
            .inner
        })
        .inner
}

fn navigation(ui: &mut Ui, model: &Model, intents: &mut Vec<Intent>) {
    egui::Panel::left("navigation")
        .default_size(270.0)
        .resizable(false)
        .show(ui, |ui| {
            ui.add_space(6.0);
            // One line per screen, whatever its mark says: a mark that wrapped would move the
            // screens below it from under the pointer.
            ui.style_mut().wrap_mode = Some(egui::TextWrapMode::Extend);
            for screen in Screen::ALL {
                let mark = if !model.screen_done(screen) {
                    ""
                } else if model.screen_measured_elsewhere(screen) {
                    "  (done, elsewhere)"
                } else {
                    "  (done)"
                };
                let selected = model.screen == screen;
                if ui
                    .selectable_label(selected, format!("{}{mark}", screen.title()))
                    .clicked()
                {
                    intents.push(Intent::Navigate(screen));
                }
            }
            ui.style_mut().wrap_mode = Some(egui::TextWrapMode::Wrap);
            ui.separator();
            ui.label(RichText::new("Next").strong());
            ui.label(model.next_step());
        });
}
