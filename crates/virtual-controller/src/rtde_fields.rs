//! The RTDE field table the virtual controller serves: every output and input field of UR's
//! RTDE guide with its type, as UR's Client Library lists them for its own test double
//! (`tests/fake_rtde_server.cpp`, `g_variable_types`: "The RTDE data type of every field a
//! robot knows about"), so that clients' stock recipes (URCL's default output recipe with its
//! `tool_*` fields, UR's `record.py` configuration) set up here as on a controller.
//!
//! Which software version brought which field is not in that table; the virtual controller
//! serves every field in every version it claims, except where a version is known (the
//! registers 24–47 from 3.9 / 5.3, `safety_status` from 5.4: `super::has_output`).

use crate::ur::rtde::codec::DataType;

use DataType::{
    Bool, Double, Int32, Uint8, Uint32, Uint64, Vector3d as V3, Vector6Int32 as V6I, Vector6d as V6,
};

/// The output fields other than the registers, with their types.
const OUTPUTS: &[(&str, DataType)] = &[
    ("timestamp", Double),
    ("target_q", V6),
    ("target_qd", V6),
    ("target_qdd", V6),
    ("target_current", V6),
    ("target_moment", V6),
    ("actual_q", V6),
    ("actual_qd", V6),
    ("actual_current", V6),
    ("actual_current_window", V6),
    ("actual_current_as_torque", V6),
    ("joint_control_output", V6),
    ("actual_TCP_pose", V6),
    ("actual_TCP_speed", V6),
    ("actual_TCP_force", V6),
    ("target_TCP_pose", V6),
    ("target_TCP_speed", V6),
    ("tcp_offset", V6),
    ("actual_TCP_acceleration", V6),
    ("target_TCP_acceleration", V6),
    ("actual_digital_input_bits", Uint64),
    ("actual_configurable_digital_input_bits", Uint64),
    ("joint_temperatures", V6),
    ("actual_execution_time", Double),
    ("target_execution_time", Double),
    ("robot_mode", Int32),
    ("joint_mode", V6I),
    ("safety_mode", Int32),
    ("safety_status", Int32),
    ("actual_tool_accelerometer", V3),
    ("speed_scaling", Double),
    ("target_speed_fraction", Double),
    ("actual_momentum", Double),
    ("actual_main_voltage", Double),
    ("actual_robot_voltage", Double),
    ("actual_robot_current", Double),
    ("actual_joint_voltage", V6),
    ("actual_digital_output_bits", Uint64),
    ("actual_configurable_digital_output_bits", Uint64),
    ("runtime_state", Uint32),
    ("elbow_position", V3),
    ("elbow_velocity", V3),
    ("robot_status_bits", Uint32),
    ("safety_status_bits", Uint32),
    ("analog_io_types", Uint32),
    ("standard_analog_input0", Double),
    ("standard_analog_input1", Double),
    ("standard_analog_output0", Double),
    ("standard_analog_output1", Double),
    ("io_current", Double),
    ("euromap67_input_bits", Uint32),
    ("euromap67_output_bits", Uint32),
    ("euromap67_24V_voltage", Double),
    ("euromap67_24V_current", Double),
    ("tool_mode", Uint32),
    ("tool_analog_input_types", Uint32),
    ("tool_analog_input0", Double),
    ("tool_analog_input1", Double),
    ("tool_output_voltage", Int32),
    ("tool_output_current", Double),
    ("tool_temperature", Double),
    ("tool_output_mode", Uint8),
    ("tool_digital_output0_mode", Uint8),
    ("tool_digital_output1_mode", Uint8),
    ("tcp_force_scalar", Double),
    ("joint_position_deviation_ratio", Double),
    ("collision_detection_ratio", Double),
    ("ft_raw_wrench", V6),
    ("wrench_calc_from_currents", V6),
    ("payload", Double),
    ("payload_cog", V3),
    ("payload_inertia", V6),
    ("script_control_line", Uint32),
    ("time_scale_source", Int32),
    ("target_gravity", V3),
    ("target_base_acceleration", V6),
    ("control_step", Uint64),
    ("target_base_wrench", V6),
    ("actual_robot_energy_consumed", Double),
    ("actual_robot_braking_energy_dissipated", Double),
    ("encoder0_raw", Int32),
    ("encoder1_raw", Int32),
    ("output_bit_registers0_to_31", Uint32),
    ("output_bit_registers32_to_63", Uint32),
    ("input_bit_registers0_to_31", Uint32),
    ("input_bit_registers32_to_63", Uint32),
];

/// The input fields other than the registers (the RTDE guide's inputs; `external_force_torque`
/// from 3.3 / 5.0 too).
const INPUTS: &[(&str, DataType)] = &[
    ("speed_slider_mask", Uint32),
    ("speed_slider_fraction", Double),
    ("standard_digital_output_mask", Uint8),
    ("standard_digital_output", Uint8),
    ("configurable_digital_output_mask", Uint8),
    ("configurable_digital_output", Uint8),
    ("tool_digital_output_mask", Uint8),
    ("tool_digital_output", Uint8),
    ("standard_analog_output_mask", Uint8),
    ("standard_analog_output_type", Uint8),
    ("standard_analog_output_0", Double),
    ("standard_analog_output_1", Double),
    ("external_force_torque", V6),
    ("input_bit_registers0_to_31", Uint32),
    ("input_bit_registers32_to_63", Uint32),
];

/// A general-purpose register's type: `<input|output>_<int|double|bit>_register_<n>` with
/// ints and doubles 0–47 and single bits 64–127 (bits 0–63 go in the two 32-bit words).
fn register_type(name: &str) -> Option<DataType> {
    let rest = name
        .strip_prefix("input_")
        .or_else(|| name.strip_prefix("output_"))?;
    let (kind, number) = rest.split_once("_register_")?;
    if number.len() > 1 && number.starts_with('0') {
        return None;
    }
    let n: u8 = number.parse().ok()?;
    match kind {
        "int" if n <= 47 => Some(Int32),
        "double" if n <= 47 => Some(Double),
        "bit" if (64..=127).contains(&n) => Some(Bool),
        _ => None,
    }
}

/// The type of output field `name`, if a controller has it.
pub fn output_type(name: &str) -> Option<DataType> {
    OUTPUTS
        .iter()
        .find(|(n, _)| *n == name)
        .map(|(_, t)| *t)
        .or_else(|| register_type(name))
}

/// The type of input field `name` (what a client may write), if a controller has it.
pub fn input_type(name: &str) -> Option<DataType> {
    INPUTS
        .iter()
        .find(|(n, _)| *n == name)
        .map(|(_, t)| *t)
        .or_else(|| register_type(name).filter(|_| name.starts_with("input_")))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_stock_recipes_of_urs_clients_are_served() {
        // URCL's default output recipe's tool fields (issue 24: "the 8 `tool_*` fields"),
        // and record.py's joint_position_deviation_ratio.
        for name in [
            "tool_mode",
            "tool_analog_input_types",
            "tool_analog_input0",
            "tool_analog_input1",
            "tool_output_voltage",
            "tool_output_current",
            "tool_temperature",
            "tool_output_mode",
            "joint_position_deviation_ratio",
            "actual_current_as_torque",
            "output_bit_registers0_to_31",
        ] {
            assert!(output_type(name).is_some(), "{name}");
        }
        assert_eq!(output_type("tool_output_voltage"), Some(Int32));
        assert_eq!(output_type("control_step"), Some(Uint64));
        assert_eq!(output_type("output_int_register_47"), Some(Int32));
        assert_eq!(output_type("output_int_register_48"), None);
        assert_eq!(output_type("output_bit_register_63"), None);
        assert_eq!(input_type("external_force_torque"), Some(V6));
        assert_eq!(input_type("output_int_register_3"), None);
        assert_eq!(output_type("no_such_field"), None);
    }
}
