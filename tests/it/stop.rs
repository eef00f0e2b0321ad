//! STOP above everything: clicked in the window mid-run and mid-jog, with and without a dialog
//! open, the robot is at rest within 0.2 s of robot time and nothing is sent after it.

use std::collections::VecDeque;
use std::time::{Duration, Instant};

use egui::{ViewportCommand, ViewportEvent, ViewportId};
use egui_kittest::Harness;
use egui_kittest::kittest::Queryable;
use tcfcal::app::{CellChoice, Intent};
use tcfcal::ui::{Dialogs, StartOptions, TcfcalApp};

/// How far the window's view of robot time may trail the worker's: the worker hands samples
/// over every 15 ms of wall time, and the cell runs at real time here.
const VIEW_LAG_S: f64 = 0.05;

/// The virtual cell in real time, so a run lasts long enough to be stopped in the middle;
/// `dialogs` answer the file dialogs in turn.
fn harness(dialogs: VecDeque<std::path::PathBuf>) -> Harness<'static, TcfcalApp> {
    let options = StartOptions {
        cell: CellChoice::Virtual {
            scenario: "ideal".into(),
            seed: 5,
            speed_factor: Some(1.0),
        },
        autosave: None,
        dialogs: Dialogs::Scripted(dialogs),
        history: None,
    };
    crate::ui::harness_with(options)
}

fn step_until(
    harness: &mut Harness<'_, TcfcalApp>,
    limit: Duration,
    done: impl Fn(&TcfcalApp) -> bool,
) {
    let limit = crate::hang_guard(limit);
    let start = Instant::now();
    while !done(harness.state()) {
        assert!(
            start.elapsed() < limit,
            "timed out; log: {:?}",
            harness.state().model.messages.log
        );
        harness.step();
        std::thread::sleep(Duration::from_millis(5));
    }
}

fn connected() -> Harness<'static, TcfcalApp> {
    connected_with(VecDeque::new())
}

fn connected_with(dialogs: VecDeque<std::path::PathBuf>) -> Harness<'static, TcfcalApp> {
    let mut harness = harness(dialogs);
    harness.run();
    let ctx = harness.ctx.clone();
    harness.state_mut().apply(&ctx, Intent::Connect);
    step_until(&mut harness, Duration::from_secs(30), |app| {
        app.model.cell.connected.is_some() && !app.model.is_running()
    });
    harness
}

/// Whether the last live samples show the robot moving.
fn moving(app: &TcfcalApp) -> bool {
    let samples = &app.model.live.samples;
    samples.len() > 2 && {
        let [a, b] = [samples[samples.len() - 2], samples[samples.len() - 1]];
        (0..3).any(|i| (a.point_mm[i] - b.point_mm[i]).abs() > 1e-6)
    }
}

/// Clicks STOP (whatever dialog is open) and checks that the robot came to rest within 0.2 s
/// of robot time and that no motion was sent after the click.
fn stop_and_check(harness: &mut Harness<'_, TcfcalApp>) {
    harness.step();
    assert!(
        harness.state().model.is_running(),
        "the run ended before Stop"
    );
    let clicked_at = harness
        .state()
        .model
        .live
        .samples
        .last()
        .map(|s| s.time_s)
        .expect("live samples");
    harness.get_by_label("STOP").click();
    harness.step();
    step_until(harness, Duration::from_secs(30), |app| {
        !app.model.is_running()
    });
    // The worker's last samples of the run.
    harness.step();
    let model = &harness.state().model;
    let samples = &model.live.samples;
    let last = *samples.last().expect("samples");
    let same = |s: &tcfcal::app::LiveSample| {
        (0..3).all(|i| (s.point_mm[i] - last.point_mm[i]).abs() < 1e-6)
    };
    let at_rest_from = samples
        .iter()
        .rev()
        .take_while(|s| same(s))
        .last()
        .map(|s| s.time_s)
        .expect("a last sample");
    assert!(
        samples.len() >= 2 && same(&samples[samples.len() - 2]),
        "the robot still moves in the last live sample"
    );
    assert!(
        at_rest_from - clicked_at <= 0.2 + VIEW_LAG_S,
        "at rest {:.3} s after Stop (robot time); log {:?}",
        at_rest_from - clicked_at,
        model.messages.log
    );
    for step in &model.live.steps {
        assert!(
            step.sent_s <= clicked_at + VIEW_LAG_S,
            "{} was sent at {:.3} s, after Stop at {clicked_at:.3} s",
            step.purpose,
            step.sent_s
        );
    }
    assert!(
        model
            .messages
            .log
            .iter()
            .any(|l| l.contains("Stop pressed"))
    );
    // STOP is still there to press again.
    assert!(harness.query_by_label("STOP").is_some());
}

#[test]
fn stop_behind_the_close_dialog_stops_the_sweep() {
    let mut harness = connected();
    let ctx = harness.ctx.clone();
    harness.state_mut().apply(&ctx, Intent::StartCommissioning);
    step_until(&mut harness, Duration::from_secs(30), moving);
    // The window's close button: the app asks first.
    harness
        .input_mut()
        .viewports
        .entry(ViewportId::ROOT)
        .or_default()
        .events
        .push(ViewportEvent::Close);
    harness.run_steps(4);
    assert!(
        harness
            .query_all_by_label_contains("Close without saving")
            .next()
            .is_some()
            || harness
                .query_all_by_label_contains("Stop the robot and close")
                .next()
                .is_some(),
        "a question before closing"
    );
    let closed = harness
        .output()
        .viewport_output
        .get(&ViewportId::ROOT)
        .is_some_and(|v| v.commands.contains(&ViewportCommand::Close));
    assert!(!closed, "the window closed while the robot moved");
    stop_and_check(&mut harness);
}

#[test]
fn opening_a_session_mid_jog_is_refused_and_stop_still_stops_the_jog() {
    let mut harness = connected();
    let ctx = harness.ctx.clone();
    // A long jog straight up, clear of the sensor: 10 mm at the jog speed takes 2 s.
    harness.state_mut().apply(&ctx, Intent::SetJogStep(10.0));
    harness.state_mut().apply(
        &ctx,
        Intent::Jog {
            axis: 2,
            positive: true,
        },
    );
    step_until(&mut harness, Duration::from_secs(30), moving);
    // With unsaved changes, opening a session asked "discard?" in a modal dialog; while the
    // robot moves no session may replace the one it runs with (issue 21): the button is
    // greyed out and the intent (Ctrl+O, the menu) is refused with why, no dialog.
    assert!(harness.state().model.unsaved);
    harness.get_by_label("Open session...").click();
    harness.state_mut().apply(&ctx, Intent::OpenSession);
    harness.run_steps(4);
    assert!(
        harness
            .query_all_by_label_contains("Discard and open")
            .next()
            .is_none(),
        "a question about opening while the robot moves"
    );
    let refused = harness
        .state()
        .model
        .messages
        .error
        .clone()
        .unwrap_or_default();
    assert!(refused.contains("not now"), "{refused}");
    stop_and_check(&mut harness);
}

/// Whether the app asked the window to close in the last frame.
fn asked_to_close(harness: &Harness<'_, TcfcalApp>) -> bool {
    harness
        .output()
        .viewport_output
        .get(&ViewportId::ROOT)
        .is_some_and(|v| v.commands.contains(&ViewportCommand::Close))
}

fn request_close(harness: &mut Harness<'_, TcfcalApp>) -> bool {
    harness
        .input_mut()
        .viewports
        .entry(ViewportId::ROOT)
        .or_default()
        .events
        .push(ViewportEvent::Close);
    let mut closed = false;
    for _ in 0..4 {
        harness.step();
        closed |= asked_to_close(harness);
    }
    closed
}

#[test]
fn closing_during_a_run_asks_about_the_robot_even_with_the_session_saved() {
    let dir = std::env::temp_dir().join(format!("tcfcal-stop-close-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let session = dir.join("saved.tcfcal.json");
    let mut harness = connected_with(VecDeque::from([session.clone()]));
    let ctx = harness.ctx.clone();
    harness.state_mut().apply(&ctx, Intent::SaveSession);
    harness.run_steps(2);
    assert!(!harness.state().model.unsaved, "saved");
    harness.state_mut().apply(&ctx, Intent::StartCommissioning);
    step_until(&mut harness, Duration::from_secs(30), moving);

    // The window's close button mid-run: a question about the robot, not a close.
    assert!(!request_close(&mut harness), "closed while the robot moved");
    assert!(
        harness
            .query_all_by_label_contains("the robot is moving")
            .next()
            .is_some()
    );
    harness.get_by_label("Keep running").click();
    harness.run_steps(3);
    assert!(harness.state().model.is_running(), "the run goes on");
    assert!(moving(harness.state()));

    // Asked again: stop the robot and close; the window closes once the run has ended.
    assert!(!request_close(&mut harness));
    harness.get_by_label("Stop the robot and close").click();
    let start = Instant::now();
    let mut closed = false;
    while !closed {
        assert!(start.elapsed() < Duration::from_secs(30), "never closed");
        harness.step();
        closed = asked_to_close(&harness);
        std::thread::sleep(Duration::from_millis(5));
    }
    assert!(!harness.state().model.is_running());
    assert!(
        harness
            .state()
            .model
            .messages
            .log
            .iter()
            .any(|l| l.contains("Stop pressed"))
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn save_in_the_close_dialog_saves_and_closes() {
    let dir = std::env::temp_dir().join(format!("tcfcal-save-close-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let session = dir.join("on-close.tcfcal.json");
    let mut harness = connected_with(VecDeque::from([session.clone()]));
    assert!(harness.state().model.unsaved);
    assert!(!request_close(&mut harness));
    // The dialog's button, not the top bar's (the dialog is drawn last).
    harness
        .get_all_by_label("Save session...")
        .last()
        .expect("the dialog's Save")
        .click();
    let mut closed = false;
    for _ in 0..6 {
        harness.step();
        closed |= asked_to_close(&harness);
    }
    assert!(
        session.exists(),
        "{:?}",
        harness.state().model.messages.error
    );
    assert!(closed, "saved but the window stays open");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn an_error_banner_does_not_move_the_screen_under_the_pointer() {
    let mut harness = connected();
    let ctx = harness.ctx.clone();
    harness
        .state_mut()
        .apply(&ctx, Intent::Navigate(tcfcal::app::Screen::Commissioning));
    harness.run_steps(3);
    let before = harness.get_by_label("Start automatic sweep A to D").rect();
    // A refusal puts an error on screen (no pass has been jogged to capture).
    harness.state_mut().apply(&ctx, Intent::CaptureManualPass);
    harness.run_steps(3);
    assert!(harness.state().model.messages.error.is_some());
    let after = harness.get_by_label("Start automatic sweep A to D").rect();
    assert_eq!(
        before, after,
        "the start button moved when the error appeared"
    );
}
