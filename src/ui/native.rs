//! Opening the window (eframe, glow) and `--screenshot`: the window at its default size, the
//! named view filled by running the job on the virtual cell at fast-forward, saved as PNG.

use std::collections::VecDeque;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

use egui::Ui;

use super::{APP_ID, Dialogs, StartOptions, TcfcalApp};
use crate::app::{CellChoice, Intent, Screen};
use crate::procedure::CalibrationKind;
use crate::sim::ToolFault;

/// The window's default size (points).
pub const DEFAULT_SIZE: [f32; 2] = [1360.0, 860.0];

/// The window icon: the package icon's 128 px render (`packaging/icons/render.sh`).
fn icon() -> Option<egui::IconData> {
    eframe::icon_data::from_png_bytes(include_bytes!("../../assets/icon.png")).ok()
}

fn native_options() -> eframe::NativeOptions {
    let mut viewport = egui::ViewportBuilder::default()
        .with_title("tcfcal: cross-laser sensor commissioning and TCF calibration")
        .with_inner_size(DEFAULT_SIZE)
        .with_min_inner_size([1000.0, 700.0])
        .with_app_id(APP_ID);
    if let Some(icon) = icon() {
        viewport = viewport.with_icon(Arc::new(icon));
    }
    eframe::NativeOptions {
        viewport,
        renderer: eframe::Renderer::Glow,
        ..Default::default()
    }
}

fn cell(scenario: Option<String>, speed_factor: Option<f64>) -> CellChoice {
    let default = CellChoice::default();
    match default {
        CellChoice::Virtual {
            scenario: s, seed, ..
        } => CellChoice::Virtual {
            scenario: scenario.unwrap_or(s),
            seed,
            speed_factor,
        },
        other => other,
    }
}

/// Opens the window on the virtual cell and runs until it is closed; runs are recorded in
/// `history` (default: the platform's data folder).
pub fn run(scenario: Option<String>, history: Option<PathBuf>) -> Result<(), String> {
    let defaults = StartOptions::default();
    let options = StartOptions {
        cell: cell(scenario, Some(4.0)),
        history: history.or(defaults.history.clone()),
        ..defaults
    };
    eframe::run_native(
        "tcfcal",
        native_options(),
        Box::new(move |cc| Ok(Box::new(TcfcalApp::new(&cc.egui_ctx, options)))),
    )
    .map_err(|e| format!("cannot open the window: {e}; on a machine without a display use the subcommands (tcfcal --help)"))
}

/// The intents that give `screen` its data on the virtual cell, in order; each waits for the
/// run before it to end.
pub fn script_for(screen: Screen) -> VecDeque<Intent> {
    let mut script = VecDeque::from([Intent::Connect]);
    let needs_commissioning = !matches!(screen, Screen::Cell);
    let needs_reference = matches!(
        screen,
        Screen::Reference | Screen::Calibrate | Screen::Troubleshoot | Screen::History
    );
    if needs_commissioning {
        script.push_back(Intent::StartCommissioning);
    }
    if needs_reference {
        script.push_back(Intent::StartReference);
    }
    if screen == Screen::History {
        // A tool that drifts: checks of a nozzle bending a little more each time, the last
        // beyond the tolerance and recalibrated.
        script.push_front(Intent::SetIdentifiers(crate::app::Identifiers {
            cell: "line 3, station 120".into(),
            sensor: "cross-laser XL-0042".into(),
            tool: "glue nozzle G2".into(),
        }));
        script.push_back(Intent::SetCalibrationKind(CalibrationKind::Check));
        for step in 1..=4 {
            let bend = f64::from(step);
            script.push_back(Intent::SetToolFault(Some(ToolFault {
                lateral_offset_mm: [0.03 * bend, -0.01 * bend],
                tilt_deg: 0.07 * bend,
                tilt_azimuth_deg: 30.0,
                length_change_mm: -0.01 * bend,
            })));
            script.push_back(Intent::StartCalibration);
        }
    }
    if matches!(screen, Screen::Calibrate | Screen::Troubleshoot) {
        script.push_back(Intent::SetToolFault(Some(ToolFault {
            lateral_offset_mm: [1.5, -1.0],
            tilt_deg: 2.0,
            tilt_azimuth_deg: 30.0,
            length_change_mm: -1.0,
        })));
        script.push_back(Intent::SetCalibrationKind(CalibrationKind::Full));
        script.push_back(Intent::StartCalibration);
    }
    script.push_back(Intent::Navigate(screen));
    script
}

/// Drives a script of intents through the app, one whenever the app is idle.
pub struct Scripted {
    pub app: TcfcalApp,
    pub script: VecDeque<Intent>,
}

impl Scripted {
    /// Runs the next intent if the app is idle; `true` once the script is done.
    pub fn advance(&mut self, ctx: &egui::Context) -> Result<bool, String> {
        self.app.pump();
        if let Some(error) = &self.app.model.messages.error {
            return Err(error.clone());
        }
        if self.app.model.is_running() {
            return Ok(false);
        }
        match self.script.pop_front() {
            Some(intent) => {
                self.app.apply(ctx, intent);
                Ok(false)
            }
            None => Ok(true),
        }
    }
}

struct ScreenshotApp {
    scripted: Scripted,
    path: PathBuf,
    /// Frames drawn since the script finished (plots settle their bounds in a frame or two).
    settled: u32,
    requested: bool,
    shot: Arc<Mutex<Option<Arc<egui::ColorImage>>>>,
    outcome: Arc<Mutex<Option<Result<(), String>>>>,
}

impl eframe::App for ScreenshotApp {
    fn ui(&mut self, ui: &mut Ui, _frame: &mut eframe::Frame) {
        let ctx = ui.ctx().clone();
        match self.scripted.advance(&ctx) {
            Ok(true) => self.settled += 1,
            Ok(false) => {}
            Err(error) => {
                self.finish(&ctx, Err(format!("the view did not get its data: {error}")));
            }
        }
        self.scripted.app.frame(ui);
        if self.settled > 3 && !self.requested {
            self.requested = true;
            let slot = self.shot.clone();
            let repaint = ctx.clone();
            ctx.request_screenshot(move |image| {
                if let Ok(mut slot) = slot.lock() {
                    *slot = Some(image);
                }
                repaint.request_repaint();
            });
        }
        let shot = self.shot.lock().ok().and_then(|mut s| s.take());
        if let Some(image) = shot {
            let result = save_png(&image, &self.path);
            self.finish(&ctx, result);
        }
        ctx.request_repaint();
    }
}

impl ScreenshotApp {
    fn finish(&mut self, ctx: &egui::Context, result: Result<(), String>) {
        if let Ok(mut outcome) = self.outcome.lock() {
            outcome.get_or_insert(result);
        }
        self.scripted.app.allow_close();
        ctx.send_viewport_cmd(egui::ViewportCommand::Close);
    }
}

/// Saves an egui image as PNG (atomically).
pub fn save_png(image: &egui::ColorImage, path: &Path) -> Result<(), String> {
    let [w, h] = image.size;
    let bytes: Vec<u8> = image.pixels.iter().flat_map(|c| c.to_array()).collect();
    let buffer = image::RgbaImage::from_raw(w as u32, h as u32, bytes)
        .ok_or("the screenshot has the wrong size")?;
    let mut png = Vec::new();
    buffer
        .write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)
        .map_err(|e| format!("cannot encode the PNG: {e}"))?;
    crate::files::write_atomically(path, &png).map_err(|e| e.to_string())
}

/// `tcfcal --screenshot PATH --view NAME`: renders the view with data and saves it.
pub fn screenshot(path: &Path, screen: Screen, scenario: Option<String>) -> Result<(), String> {
    let outcome = Arc::new(Mutex::new(None));
    let app_outcome = outcome.clone();
    let path = path.to_path_buf();
    let mut options = native_options();
    options.viewport = options.viewport.with_resizable(false);
    // The History view records its runs into a history of its own, never the real one.
    let history = (screen == Screen::History).then(|| {
        std::env::temp_dir()
            .join(format!("tcfcal-screenshot-{}", std::process::id()))
            .join(crate::history::FILE_NAME)
    });
    let history_folder = history
        .as_ref()
        .and_then(|p| p.parent().map(Path::to_path_buf));
    if let Some(folder) = &history_folder {
        let _ = std::fs::remove_dir_all(folder);
    }
    let start_history = history.clone();
    let ran = eframe::run_native(
        "tcfcal-screenshot",
        options,
        Box::new(move |cc| {
            let start = StartOptions {
                cell: cell(scenario, None),
                autosave: None,
                dialogs: Dialogs::Scripted(VecDeque::new()),
                history: start_history,
            };
            let mut app = TcfcalApp::new(&cc.egui_ctx, start);
            app.model.training = false;
            Ok(Box::new(ScreenshotApp {
                scripted: Scripted {
                    app,
                    script: script_for(screen),
                },
                path,
                settled: 0,
                requested: false,
                shot: Arc::new(Mutex::new(None)),
                outcome: app_outcome,
            }))
        }),
    );
    if let Some(folder) = &history_folder {
        let _ = std::fs::remove_dir_all(folder);
    }
    ran.map_err(|e| {
        format!("cannot open the window: {e} (under Xvfb: xvfb-run tcfcal --screenshot ...)")
    })?;
    let result = outcome
        .lock()
        .map_err(|_| "the screenshot window failed".to_string())?
        .take();
    result.unwrap_or_else(|| Err("the window closed before the screenshot was taken".into()))
}
