//! Issue 21 through the window: a RE-MOUNT verdict is not shown as done and offers no way on
//! but re-commissioning or an explicit override; Open is not offered while a run goes.

use std::collections::VecDeque;
use std::time::Duration;

use egui_kittest::kittest::{NodeT, Queryable};
use tcfcal::app::{CellChoice, Intent, Screen};

use super::{go_to, harness, wait_until};

#[test]
fn a_remount_verdict_is_not_done_and_the_override_is_explicit() {
    let mut harness = harness(VecDeque::new());
    let ctx = harness.ctx.clone();
    harness.state_mut().apply(
        &ctx,
        Intent::ChooseCell(CellChoice::Virtual {
            scenario: "ur10e-nominal".into(),
            seed: 5,
            speed_factor: None,
        }),
    );
    harness.state_mut().apply(&ctx, Intent::Connect);
    wait_until(&mut harness, Duration::from_secs(10), |app| {
        app.model.cell.connected.is_some()
    });
    harness.state_mut().apply(&ctx, Intent::SetBeamTurn(6.0));
    harness.state_mut().apply(&ctx, Intent::StartCommissioning);
    wait_until(&mut harness, Duration::from_secs(120), |app| {
        app.model.commissioning.sensor.is_some() && !app.model.is_running()
    });
    go_to(&mut harness, "3 Perpendicularity");
    assert!(
        harness
            .query_all_by_label_contains("Re-mount the sensor: |ε − 90°|")
            .next()
            .is_some()
    );
    assert!(
        harness
            .query_by_label("3 Perpendicularity  (done)")
            .is_none(),
        "a failed check marked done"
    );
    assert!(harness.query_by_label("Next: the reference tool").is_none());
    assert!(
        harness
            .query_by_label("Back to commissioning (screen 2)")
            .is_some()
    );

    // The override asks once more, then lets the runs go and says so.
    harness.get_by_label("Override the verdict...").click();
    harness.run();
    assert!(
        !harness.state().model.commissioning.remount_overridden,
        "overridden unasked"
    );
    harness.get_by_label("Override and allow the runs").click();
    harness.run();
    assert!(harness.state().model.commissioning.remount_overridden);
    assert!(
        harness
            .query_all_by_label_contains("Overridden: the runs measure in this frame")
            .next()
            .is_some()
    );
    assert!(harness.state().model.screen_done(Screen::Perpendicularity));
}

#[test]
fn open_session_is_not_offered_while_a_run_goes() {
    let mut harness = harness(VecDeque::new());
    let ctx = harness.ctx.clone();
    harness.state_mut().apply(&ctx, Intent::Connect);
    wait_until(&mut harness, Duration::from_secs(10), |app| {
        app.model.cell.connected.is_some()
    });
    harness.run();
    let open = harness.get_by_label("Open session...");
    assert!(
        !open.accesskit_node().is_disabled(),
        "idle: Open is offered"
    );
    harness.state_mut().apply(&ctx, Intent::StartCommissioning);
    harness.run_steps(2);
    assert!(harness.state().model.is_running());
    let open = harness.get_by_label("Open session...");
    assert!(open.accesskit_node().is_disabled(), "Open offered mid-run");
    // The names the run is recorded under cannot be edited either.
    let tool = harness.get_by_label("Tool name");
    assert!(tool.accesskit_node().is_disabled());
    harness.state_mut().apply(&ctx, Intent::Stop);
    let start = std::time::Instant::now();
    while harness.state().model.is_running() {
        assert!(start.elapsed() < crate::hang_guard(Duration::from_secs(30)));
        harness.step();
        std::thread::sleep(Duration::from_millis(5));
    }
}

#[test]
fn the_trainers_pulled_cable_is_in_the_fault_panel() {
    // Issue 21 point 14: the worker could cut the virtual cell's link, but no control led
    // there.
    let mut harness = harness(VecDeque::new());
    let ctx = harness.ctx.clone();
    harness.state_mut().apply(&ctx, Intent::Connect);
    wait_until(&mut harness, Duration::from_secs(10), |app| {
        app.model.cell.connected.is_some()
    });
    harness.state_mut().apply(&ctx, Intent::StartCommissioning);
    harness.run_steps(2);
    assert!(harness.state().model.is_running());
    harness.get_by_label("Pull the cable").click();
    let start = std::time::Instant::now();
    while harness.state().model.is_running() {
        assert!(start.elapsed() < crate::hang_guard(Duration::from_secs(30)));
        harness.step();
        std::thread::sleep(Duration::from_millis(5));
    }
    let model = &harness.state().model;
    let error = model.messages.error.clone().unwrap_or_default();
    assert!(error.contains("the cable was pulled"), "{error}");
    assert!(
        model.cell.connected.is_none(),
        "the lost cell is still shown connected"
    );
}
