//! Tests of the UR bridge: RTDE codec and recipes, RTDE client, dashboard client and replies,
//! the register map and control script, the virtual controller, and `UrLink` end to end.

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
mod sim_controller_cli;
mod virtual_controller;
