//! Tests of the UR bridge: RTDE codec and recipes, RTDE client, dashboard client and replies,
//! the register map and control script, the virtual controller, `UrLink` end to end, and the
//! check that every port answers for one controller.

mod arm;
mod client;
mod codec;
mod dashboard;
mod limits;
mod link;
mod procedures;
mod registers;
mod robot_cli;
mod safety;
mod same_controller;
mod sim_controller_cli;
mod virtual_controller;
