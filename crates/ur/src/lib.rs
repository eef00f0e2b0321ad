//! The UR bridge: tcfcal's side of Universal Robots' own controller protocols.
//!
//! - [`rtde`]: the Real-Time Data Exchange (port 30004): a pure codec for every package in both
//!   directions, recipes, and a blocking client that streams the controller's state at its full
//!   rate and writes the input registers reserved for external clients.
//! - [`dashboard`]: the line-based Dashboard Server (port 29999): power, brakes, program
//!   control and status queries, with UR's reply texts parsed, and the same texts produced for
//!   a virtual controller.
//!
//! - [`registers`]: the register map of the control script, defined once.
//! - [`script`]: the control script (URScript) generated from its asset with that map.
//! - [`secondary`]: the robot messages of UR's primary interface (port 30001), decoded (the
//!   package format is the primary and secondary interfaces' one).
//! - `connect`: the one bounded TCP connect all clients use.
//! - [`identity`]: which controller each port answers for; the refusal when they are not one.
//! - [`pendant`]: poses as the teach pendant shows them (mm, rotation vector).
//! - [`link`]: [`UrLink`], the `robot::RobotLink` over RTDE, the script and the dashboard.
//!
//! The virtual controller that answers these protocols lives outside this crate
//! (`tcfcal_virtual_controller`): the client never depends on the simulator. The robot form
//! the technician fills in (address, ports, wiring, taught TCF, pin, housing, stations) is
//! the job's (`tcfcal_job::workflow::ur_setup`): the client knows no procedure.
#![forbid(unsafe_code)]

use tcfcal_core::robot;

mod connect;
pub mod dashboard;
pub mod identity;
pub mod link;
pub mod pendant;
pub mod registers;
pub mod rtde;
pub mod script;
pub mod secondary;

pub use link::{TcfPublication, UrError, UrLink, UrOptions};

/// The secondary client interface, where tcfcal sends its script (UR's "Remote Control Via
/// TCP/IP": 30002 on CB3 and e-Series); it streams "only robot state and the Version
/// messages" (UR's primary/secondary guide), never the robot messages.
pub const SECONDARY_PORT: u16 = 30002;

/// The primary client interface: the robot state and the robot messages (UR's
/// primary/secondary guide: "Primary client: port 30001 (Robot state and messages)"), where
/// tcfcal reads why a script was refused or stopped, as UR's Client Library's `PrimaryClient`
/// does (`src/primary/primary_client.cpp`: `stream_(robot_ip, UR_PRIMARY_PORT)`).
pub const PRIMARY_PORT: u16 = 30001;
