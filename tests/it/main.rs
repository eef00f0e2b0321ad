//! Integration tests of tcfcal, one module per area (one crate, so heavy dependencies link once).
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failure is the message

mod app;
mod architecture;
mod bad_input;
mod calibration;
mod cli;
mod geometry;
mod history;
mod inputs;
mod packaging;
#[cfg(unix)]
mod plant;
mod report;
mod sim;
mod stop;
mod stop_latch;
mod ui;
mod ur;

/// The fixed clock the model's tests hand in with every intent and event (2026-12-22 12:00:00
/// UTC): the model reads no clock of its own.
pub const NOW: i64 = 1_797_940_800;

/// Points a run of the binary at a data folder of its own, so no test writes into the real
/// history or autosave of whoever runs the tests.
pub fn isolated_data_folder(command: &mut std::process::Command) -> &mut std::process::Command {
    let data = std::env::temp_dir().join(format!("tcfcal-it-data-{}", std::process::id()));
    command
        .env("XDG_DATA_HOME", &data)
        .env("APPDATA", &data)
        .env("HOME", &data)
}

/// The wall-clock limit a test waits for a run before taking it for hung: `nominal` stretched
/// 4×, because a debug build on a busy CI machine runs several times slower than on an idle
/// one. It guards against hangs only; speed is measured by the benchmarks, never here.
pub fn hang_guard(nominal: std::time::Duration) -> std::time::Duration {
    nominal * 4
}
