//! What a UR controller streams on its secondary interface (port 30002): the version message
//! on connect, then a robot-state package (message type 16) ten times a second, laid out as
//! the software version the virtual controller claims lays it out.
//!
//! Sources (all layouts are big-endian, every package and sub-package starts with
//! `int32 size` (the whole (sub-)package, this field included) and `u8 type`):
//! - UR's "Primary and Secondary Interfaces" guide (software 5.9, from UR's
//!   ClientInterfaces document):
//!   <https://docs.universal-robots.com/tutorials/communication-protocol-tutorials/primary-secondary-guide.html>:
//!   the fields of robot mode data, joint data, tool data, masterboard data and cartesian
//!   info; "Secondary client: port 30002 (Only robot state and the Version messages)"; 10 Hz.
//! - UR's Client Library: `src/primary/robot_state/*.cpp`, `robot_message/version_message.cpp`
//!   (the field order as parsed), and `tests/test_primary_parser.cpp`, whose `ROBOT_STATE` is
//!   the first robot-state package of a URSim 5.8: sub-package sizes 47 (robot mode), 251
//!   (joint), 101 (cartesian), 75 (masterboard), 37 (tool), and its `VERSION_MESSAGE` (5.24).
//! - The CB3 sizes by version, from ROS-Industrial's `ur_modern_driver`
//!   (`include/ur_modern_driver/ur/robot_mode.h`, `master_board.h`, `ur/factory.h`): robot
//!   mode data 38 bytes on 3.0–3.1, 46 from 3.2 (`targetSpeedFractionLimit`), 47 from 3.5 (a
//!   byte for UR's internal use); masterboard data 72 on 3.0–3.1, 74 from 3.2
//!   (`operationalModeSelectorInput`, `threePositionEnablingDeviceInput`), 75 from 3.10; and
//!   from python-urx `urx/ursecmon.py`: cartesian info is 6 doubles before 3.2 and 12 (with
//!   the TCP offset) from 3.2, tool data 37 bytes.
//!
//! Sent: robot mode data (0), joint data (1), cartesian info (4), masterboard data (3) and
//! tool data (2), in the order a real controller sends them (URSim 5.8 above). Not sent: the
//! sub-packages for kinematics, calibration, configuration, force mode, additional info,
//! safety and the tool's communication (clients skip what they do not know by its size).

use crate::ur::rtde::codec::ControllerVersion;
use crate::ur::secondary::ROBOT_MESSAGE;

/// Package type of a robot-state package.
pub const ROBOT_STATE: u8 = 16;

/// Robot message type of the version message.
pub const VERSION_MESSAGE: u8 = 3;

/// The interval between two robot-state packages: the interfaces run at 10 Hz.
pub const STATE_PERIOD: std::time::Duration = std::time::Duration::from_millis(100);

/// Sub-package types of a robot-state package (UR's `ROBOT_STATE_PACKAGE_TYPE_*`; UR's Client
/// Library `RobotStateType`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
pub enum SubPackage {
    RobotModeData = 0,
    JointData = 1,
    ToolData = 2,
    MasterboardData = 3,
    CartesianInfo = 4,
    KinematicsInfo = 5,
    ConfigurationData = 6,
    ForceModeData = 7,
    AdditionalInfo = 8,
}

/// Where the layouts of one software version differ from the others.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Layout {
    /// Robot mode data ends with `double targetSpeedFractionLimit` (3.2 and later).
    pub speed_fraction_limit: bool,
    /// Robot mode data ends with one reserved byte (3.5 and later, all of 5.x).
    pub robot_mode_reserved: bool,
    /// Cartesian info carries the TCP offset after the TCP pose (3.2 and later).
    pub tcp_offset: bool,
    /// Masterboard data ends with `operationalModeSelectorInput` and
    /// `threePositionEnablingDeviceInput` (3.2 and later).
    pub mode_inputs: bool,
    /// Masterboard data ends with one reserved byte after those (3.10 and later, all of 5.x).
    pub masterboard_reserved: bool,
}

impl Layout {
    /// The layout of controller software `v` (a 5.x or later one lays out as 5.x).
    pub fn of(v: &ControllerVersion) -> Self {
        let at_least = |minor: u32| v.major > 3 || (v.major == 3 && v.minor >= minor);
        Layout {
            speed_fraction_limit: at_least(2),
            robot_mode_reserved: at_least(5),
            tcp_offset: at_least(2),
            mode_inputs: at_least(2),
            masterboard_reserved: at_least(10),
        }
    }
}

/// What one robot-state package says: the controller's state at one moment.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RobotState {
    /// Controller time, microseconds (robot mode data's `timestamp`).
    pub timestamp_us: u64,
    pub powered: bool,
    pub emergency_stopped: bool,
    pub protective_stopped: bool,
    pub program_running: bool,
    pub program_paused: bool,
    /// UR's robot mode number (`ROBOT_MODE_*`, [`super::safety::RobotMode::number`]).
    pub robot_mode: i32,
    /// UR's safety mode number ([`super::safety::SafetyMode::number`]).
    pub safety_mode: i32,
    /// The reduced safety limits apply.
    pub reduced: bool,
    /// The arm, whose kinematics and limits the kinematics info and configuration data give.
    pub model: super::kinematics::RobotModel,
    /// The joints: actual, target and speed.
    pub joints: super::cell::ArmJoints,
    /// The TCP pose in the base frame: metres and a rotation vector (rad), as the pendant.
    pub tcp_pose: [f64; 6],
    /// The TCP offset from the flange, metres and a rotation vector.
    pub tcp_offset: [f64; 6],
    /// The control box's digital inputs as wired (bit n = input n).
    pub digital_inputs: u32,
    pub digital_outputs: u32,
}

/// Writes big-endian fields, and sub-packages with their size filled in.
#[derive(Default)]
struct Writer {
    bytes: Vec<u8>,
}

impl Writer {
    fn u8(&mut self, v: u8) {
        self.bytes.push(v);
    }
    fn bool(&mut self, v: bool) {
        self.bytes.push(u8::from(v));
    }
    fn i32(&mut self, v: i32) {
        self.bytes.extend_from_slice(&v.to_be_bytes());
    }
    fn u32(&mut self, v: u32) {
        self.bytes.extend_from_slice(&v.to_be_bytes());
    }
    fn u64(&mut self, v: u64) {
        self.bytes.extend_from_slice(&v.to_be_bytes());
    }
    fn f32(&mut self, v: f32) {
        self.bytes.extend_from_slice(&v.to_be_bytes());
    }
    fn f64(&mut self, v: f64) {
        self.bytes.extend_from_slice(&v.to_be_bytes());
    }
    fn text(&mut self, v: &str) {
        self.bytes.extend_from_slice(v.as_bytes());
    }

    /// A (sub-)package: `int32 size` (of all of it), `u8 type`, then what `body` writes.
    fn framed(&mut self, kind: u8, body: impl FnOnce(&mut Writer)) {
        let start = self.bytes.len();
        self.i32(0);
        self.u8(kind);
        body(self);
        let size = i32::try_from(self.bytes.len() - start).unwrap_or(i32::MAX);
        self.bytes[start..start + 4].copy_from_slice(&size.to_be_bytes());
    }
}

/// The version message a controller sends first on connect (a robot message, type 20, of
/// robot message type 3): `int8 projectNameSize`, the name, `u8 major`, `u8 minor`,
/// `int32 svnRevision` (the bugfix number), `int32 build`, then the build date to the end.
pub fn version_message(v: &ControllerVersion, build_date: &str) -> Vec<u8> {
    const PROJECT: &str = "URControl";
    let mut w = Writer::default();
    w.framed(ROBOT_MESSAGE, |w| {
        w.u64(0); // timestamp
        w.u8(0xfe); // source: the controller (-2)
        w.u8(VERSION_MESSAGE);
        w.u8(PROJECT.len() as u8);
        w.text(PROJECT);
        w.u8(u8::try_from(v.major).unwrap_or(u8::MAX));
        w.u8(u8::try_from(v.minor).unwrap_or(u8::MAX));
        w.i32(i32::try_from(v.bugfix).unwrap_or(i32::MAX));
        w.i32(i32::try_from(v.build).unwrap_or(i32::MAX));
        w.text(build_date);
    });
    w.bytes
}

/// One robot-state package (type 16) of `state` in `layout`.
pub fn robot_state(state: &RobotState, layout: Layout) -> Vec<u8> {
    let mut w = Writer::default();
    w.framed(ROBOT_STATE, |w| {
        robot_mode_data(w, state, layout);
        joint_data(w, state);
        cartesian_info(w, state, layout);
        masterboard_data(w, state, layout);
        tool_data(w);
        kinematics_info(w, state.model);
        configuration_data(w, state.model);
        force_mode_data(w);
        additional_info(w);
    });
    w.bytes
}

/// The DH table of `model` as the controller lists it, metres and rad: (theta, a, d, alpha).
fn dh_table(model: super::kinematics::RobotModel) -> ([f64; 6], [f64; 6], [f64; 6], [f64; 6]) {
    let arm = super::kinematics::Arm::new(model);
    let (a, d, alpha) = arm.dh_m();
    ([0.0; 6], a, d, alpha)
}

/// Kinematics info (5): `uint32 checksum[6]`, `double dh_theta[6]`, `dh_a[6]`, `dh_d[6]`,
/// `dh_alpha[6]`, `uint32 calibration_status` (URCL: "the docs say uint8, but then 3 bytes
/// are left"): 225 bytes.
fn kinematics_info(w: &mut Writer, model: super::kinematics::RobotModel) {
    let (theta, a, d, alpha) = dh_table(model);
    w.framed(SubPackage::KinematicsInfo as u8, |w| {
        for i in 0..6u32 {
            w.u32(0x1000_0000 + i); // checksums of the joints' calibration
        }
        for table in [theta, a, d, alpha] {
            for v in table {
                w.f64(v);
            }
        }
        w.u32(0); // calibration status: as shipped (no calibration deltas)
    });
}

/// Configuration data (6): the joint position limits (min, max) and motion limits (max
/// speed, max acceleration) per joint, the default joint and tool speeds and
/// accelerations, the equivalent radius, the DH table (a, d, alpha, theta), the masterboard
/// version, controller box type, robot type and sub type, two reserved int16 (URCL reads
/// them when present): 449 bytes.
fn configuration_data(w: &mut Writer, model: super::kinematics::RobotModel) {
    use super::kinematics::{JOINT_LIMIT_RAD, RobotModel as M};
    let (theta, a, d, alpha) = dh_table(model);
    let speeds = model.max_joint_speed_rad_s();
    w.framed(SubPackage::ConfigurationData as u8, |w| {
        for _ in 0..6 {
            w.f64(-JOINT_LIMIT_RAD);
            w.f64(JOINT_LIMIT_RAD);
        }
        for v in speeds {
            w.f64(v);
            w.f64(40.0); // max joint acceleration, rad/s² (not documented per model)
        }
        w.f64(1.05); // v_joint_default, rad/s (PolyScope's default joint speed, 60°/s)
        w.f64(1.4); // a_joint_default, rad/s² (80°/s²)
        w.f64(0.25); // v_tool_default, m/s (movel's default v)
        w.f64(1.2); // a_tool_default, m/s² (movel's default a)
        w.f64(model.reach_mm() / 1000.0); // eq_radius, m
        for table in [a, d, alpha, theta] {
            for v in table {
                w.f64(v);
            }
        }
        // URCL's RobotType (include/ur_client_library/ur/datatypes.h): UR5 1, UR10 2,
        // UR3 3, UR16 4; the same numbers tcfcal's client reads (ur::identity).
        let robot_type = match model {
            M::Ur5 | M::Ur5e => 1,
            M::Ur10 | M::Ur10e => 2,
            M::Ur3 | M::Ur3e => 3,
            M::Ur16e => 4,
        };
        w.i32(if model.is_e_series() { 4 } else { 3 }); // masterboard version
        w.i32(if model.is_e_series() { 6 } else { 4 }); // controller box type
        w.i32(robot_type);
        w.i32(if model.is_e_series() { 3 } else { 1 }); // robot sub type
        w.bytes.extend_from_slice(&0i16.to_be_bytes());
        w.bytes.extend_from_slice(&0i16.to_be_bytes());
    });
}

/// Force mode data (7): the wrench at the TCP (`double[6]`, N and N·m: none is measured)
/// and the robot's dexterity (`double`).
fn force_mode_data(w: &mut Writer) {
    w.framed(SubPackage::ForceModeData as u8, |w| {
        for _ in 0..6 {
            w.f64(0.0);
        }
        w.f64(1.0);
    });
}

/// Additional info (8): the teach pendant's button state, freedrive button enabled, IO
/// enabled freedrive, then reserved bytes (URCL reads the remainder).
fn additional_info(w: &mut Writer) {
    w.framed(SubPackage::AdditionalInfo as u8, |w| {
        w.u8(0);
        w.bool(false);
        w.bool(false);
        w.u8(0);
    });
}

fn robot_mode_data(w: &mut Writer, s: &RobotState, layout: Layout) {
    w.framed(SubPackage::RobotModeData as u8, |w| {
        w.u64(s.timestamp_us);
        // URSim sends true here too: the first robot state of URSim 5.8 in UR's Client
        // Library (`tests/test_primary_parser.cpp`, ROBOT_STATE) has isRealRobotConnected,
        // isRealRobotEnabled and isRobotPowerOn all 1 with robot mode 7 (RUNNING). So
        // these flags do not tell a simulator from a robot, and tcfcal does not read them.
        w.bool(true); // isRealRobotConnected
        w.bool(true); // isRealRobotEnabled
        w.bool(s.powered); // isRobotPowerOn
        w.bool(s.emergency_stopped);
        w.bool(s.protective_stopped); // isProtectiveStopped (isSecurityStopped on CB3)
        w.bool(s.program_running);
        w.bool(s.program_paused);
        w.u8(u8::try_from(s.robot_mode).unwrap_or(0));
        w.u8(0); // controlMode: position
        w.f64(1.0); // targetSpeedFraction
        w.f64(1.0); // speedScaling
        if layout.speed_fraction_limit {
            w.f64(1.0); // targetSpeedFractionLimit
        }
        if layout.robot_mode_reserved {
            w.u8(0);
        }
    });
}

fn joint_data(w: &mut Writer, s: &RobotState) {
    /// `JOINT_RUNNING_MODE`
    const JOINT_RUNNING: u8 = 253;
    w.framed(SubPackage::JointData as u8, |w| {
        let j = &s.joints;
        for i in 0..6 {
            w.f64(j.actual[i]); // q_actual
            w.f64(j.target[i]); // q_target
            w.f64(j.speed[i]); // qd_actual
            w.f32(0.5); // I_actual, A
            w.f32(48.0); // V_actual, V
            w.f32(30.0); // T_motor, °C
            w.f32(0.0); // T_micro (deprecated)
            w.u8(JOINT_RUNNING);
        }
    });
}

fn cartesian_info(w: &mut Writer, s: &RobotState, layout: Layout) {
    w.framed(SubPackage::CartesianInfo as u8, |w| {
        for v in s.tcp_pose {
            w.f64(v); // X, Y, Z, Rx, Ry, Rz
        }
        if layout.tcp_offset {
            for v in s.tcp_offset {
                w.f64(v);
            }
        }
    });
}

fn masterboard_data(w: &mut Writer, s: &RobotState, layout: Layout) {
    w.framed(SubPackage::MasterboardData as u8, |w| {
        w.u32(s.digital_inputs);
        w.u32(s.digital_outputs);
        w.u8(0); // analogInputRange0: current
        w.u8(0); // analogInputRange1
        w.f64(0.0); // analogInput0
        w.f64(0.0); // analogInput1
        w.u8(0); // analogOutputDomain0
        w.u8(0); // analogOutputDomain1
        w.f64(0.0); // analogOutput0
        w.f64(0.0); // analogOutput1
        w.f32(30.0); // masterBoardTemperature, °C
        w.f32(48.0); // robotVoltage48V
        w.f32(1.0); // robotCurrent, A
        w.f32(0.1); // masterIOCurrent, A
        w.u8(u8::try_from(s.safety_mode).unwrap_or(0));
        w.bool(s.reduced); // InReducedMode
        w.bool(false); // euromap67InterfaceInstalled (so no euromap fields follow)
        w.u32(0); // used by UR's software only
        if layout.mode_inputs {
            w.u8(0); // operationalModeSelectorInput
            w.u8(0); // threePositionEnablingDeviceInput
        }
        if layout.masterboard_reserved {
            w.u8(0);
        }
    });
}

fn tool_data(w: &mut Writer) {
    /// `TOOL_RUNNING_MODE`
    const TOOL_RUNNING: u8 = 253;
    w.framed(SubPackage::ToolData as u8, |w| {
        w.u8(0); // analogInputRange2
        w.u8(0); // analogInputRange3
        w.f64(0.0); // analogInput2
        w.f64(0.0); // analogInput3
        w.f32(24.0); // toolVoltage48V
        w.u8(24); // toolOutputVoltage
        w.f32(0.1); // toolCurrent
        w.f32(30.0); // toolTemperature
        w.u8(TOOL_RUNNING);
    });
}

#[cfg(test)]
mod tests {
    //! Read back with a decoder written here from the documented field lists (not from the
    //! encoder's code): field by field with their sizes.
    use super::*;

    fn version(major: u32, minor: u32) -> ControllerVersion {
        ControllerVersion {
            major,
            minor,
            bugfix: 7,
            build: 106331,
        }
    }

    fn state(inputs: u32) -> RobotState {
        RobotState {
            timestamp_us: 1_234_567,
            powered: true,
            emergency_stopped: false,
            protective_stopped: false,
            program_running: true,
            program_paused: false,
            robot_mode: 7,
            safety_mode: 1,
            reduced: false,
            model: crate::kinematics::RobotModel::Ur10e,
            joints: crate::cell::ArmJoints {
                actual: [0.0, -1.571, 1.571, -1.571, -1.571, 0.0],
                target: [0.0, -1.571, 1.571, -1.571, -1.571, 0.0],
                speed: [0.0; 6],
                target_speed: [0.0; 6],
            },
            tcp_pose: [0.5, -0.2, 0.3, 0.0, 3.0, 0.0],
            tcp_offset: [0.0, 0.0, 0.18, 0.0, 0.0, 0.0],
            digital_inputs: inputs,
            digital_outputs: 0,
        }
    }

    /// A cursor over big-endian fields.
    struct Fields<'a>(&'a [u8]);

    impl Fields<'_> {
        fn take(&mut self, n: usize) -> &[u8] {
            let (head, rest) = self.0.split_at(n);
            self.0 = rest;
            head
        }
        fn i32(&mut self) -> i32 {
            i32::from_be_bytes(self.take(4).try_into().unwrap())
        }
        fn u32(&mut self) -> u32 {
            u32::from_be_bytes(self.take(4).try_into().unwrap())
        }
        fn u8(&mut self) -> u8 {
            self.take(1)[0]
        }
        fn f64(&mut self) -> f64 {
            f64::from_be_bytes(self.take(8).try_into().unwrap())
        }
        fn u64(&mut self) -> u64 {
            u64::from_be_bytes(self.take(8).try_into().unwrap())
        }
    }

    /// The sub-packages of one robot-state package: (type, whole sub-package bytes).
    fn sub_packages(package: &[u8]) -> Vec<(u8, Vec<u8>)> {
        let mut f = Fields(package);
        let size = f.i32() as usize;
        assert_eq!(size, package.len(), "the package's size field");
        assert_eq!(f.u8(), 16, "message type ROBOT_STATE");
        let mut out = Vec::new();
        while !f.0.is_empty() {
            let size = i32::from_be_bytes(f.0[..4].try_into().unwrap()) as usize;
            assert!(size >= 5 && size <= f.0.len(), "sub-package size {size}");
            let sub = f.take(size).to_vec();
            out.push((sub[4], sub));
        }
        out
    }

    fn sizes(package: &[u8]) -> Vec<(u8, usize)> {
        sub_packages(package)
            .iter()
            .map(|(t, b)| (*t, b.len()))
            .collect()
    }

    #[test]
    fn sub_package_sizes_follow_the_claimed_version() {
        // The first five differ by version; the kinematics info (5), configuration data (6),
        // force mode data (7) and additional info (8) follow in every one: URCL's parsers
        // read 24 + 4 × 48 + 4, 96 + 96 + 40 + 192 + 16 + 4, 48 + 8, and 3 + 1 bytes.
        let tail = [(5, 225), (6, 449), (7, 61), (8, 9)];
        let with_tail = |head: [(u8, usize); 5]| {
            let mut v = head.to_vec();
            v.extend(tail);
            v
        };
        // 5.x as the URSim 5.8 dump in UR's Client Library: 47, 251, 101, 75, 37.
        let e = robot_state(&state(0), Layout::of(&version(5, 11)));
        assert_eq!(
            sizes(&e),
            with_tail([(0, 47), (1, 251), (4, 101), (3, 75), (2, 37)])
        );
        // CB3 3.15 (3.10 and later): 47 and 75 too.
        let cb3 = robot_state(&state(0), Layout::of(&version(3, 15)));
        assert_eq!(
            sizes(&cb3),
            with_tail([(0, 47), (1, 251), (4, 101), (3, 75), (2, 37)])
        );
        // 3.5 to 3.9: the masterboard data has no reserved byte yet.
        let v38 = robot_state(&state(0), Layout::of(&version(3, 8)));
        assert_eq!(
            sizes(&v38),
            with_tail([(0, 47), (1, 251), (4, 101), (3, 74), (2, 37)])
        );
        // 3.2 to 3.4: 46 bytes of robot mode data (python-urx tells 3.2 by it).
        let v34 = robot_state(&state(0), Layout::of(&version(3, 4)));
        assert_eq!(
            sizes(&v34),
            with_tail([(0, 46), (1, 251), (4, 101), (3, 74), (2, 37)])
        );
        // 3.0 and 3.1: 38 bytes, no TCP offset, no mode inputs.
        let v31 = robot_state(&state(0), Layout::of(&version(3, 1)));
        assert_eq!(
            sizes(&v31),
            with_tail([(0, 38), (1, 251), (4, 53), (3, 72), (2, 37)])
        );
    }

    #[test]
    fn fields_read_back_as_documented() {
        let package = robot_state(&state(0b10), Layout::of(&version(3, 15)));
        let subs = sub_packages(&package);
        // Robot mode data: timestamp, 7 bools, robotMode, controlMode, 3 doubles, reserved.
        let mut f = Fields(&subs[0].1[5..]);
        assert_eq!(f.u64(), 1_234_567);
        let flags: Vec<u8> = (0..7).map(|_| f.u8()).collect();
        assert_eq!(flags, vec![1, 1, 1, 0, 0, 1, 0]);
        assert_eq!(f.u8(), 7, "ROBOT_MODE_RUNNING");
        assert_eq!(f.u8(), 0, "CONTROL_MODE_POSITION");
        // Cartesian info: X, Y, Z, Rx, Ry, Rz, then the TCP offset.
        let mut f = Fields(&subs[2].1[5..]);
        let pose: Vec<f64> = (0..6).map(|_| f.f64()).collect();
        assert_eq!(pose, vec![0.5, -0.2, 0.3, 0.0, 3.0, 0.0]);
        let offset: Vec<f64> = (0..6).map(|_| f.f64()).collect();
        assert_eq!(offset[2], 0.18);
        // Masterboard data: digitalInputBits first, then the outputs; the safety mode after
        // 2 ranges, 2 doubles, 2 domains, 2 doubles and 4 floats.
        let mut f = Fields(&subs[3].1[5..]);
        assert_eq!(f.u32(), 0b10);
        assert_eq!(f.u32(), 0);
        f.take(2 + 16 + 2 + 16 + 16);
        assert_eq!(f.u8(), 1, "SAFETY_MODE_NORMAL");
        // Joint data: six times q_actual, q_target, qd_actual, 4 floats, jointMode.
        let mut f = Fields(&subs[1].1[5..]);
        for _ in 0..6 {
            let q = f.f64();
            assert_eq!(f.f64(), q);
            f.take(8 + 16);
            assert_eq!(f.u8(), 253, "JOINT_RUNNING_MODE");
        }
    }

    #[test]
    fn the_x_beam_input_bit_flips_when_the_beam_is_cut() {
        let layout = Layout::of(&version(3, 15));
        let input_bits = |inputs: u32| {
            let subs = sub_packages(&robot_state(&state(inputs), layout));
            let (_, mb) = subs.iter().find(|(t, _)| *t == 3).unwrap().clone();
            Fields(&mb[5..]).u32()
        };
        // The X beam on input 0: clear, then cut (active-high wiring, as the inputs read).
        assert_eq!(input_bits(0) & 1, 0);
        assert_eq!(input_bits(1) & 1, 1);
        assert_eq!(input_bits(0b11), 0b11);
    }

    #[test]
    fn the_version_message_reads_back() {
        let bytes = version_message(&version(3, 15), "Mar 22 2022, 10:00:00");
        let mut f = Fields(&bytes);
        assert_eq!(f.i32() as usize, bytes.len());
        assert_eq!(f.u8(), 20, "ROBOT_MESSAGE");
        f.u64();
        assert_eq!(f.u8(), 0xfe);
        assert_eq!(f.u8(), 3, "ROBOT_MESSAGE_VERSION");
        let n = f.u8() as usize;
        assert_eq!(f.take(n), b"URControl");
        assert_eq!((f.u8(), f.u8()), (3, 15));
        assert_eq!(f.i32(), 7);
        assert_eq!(f.i32(), 106331);
        assert_eq!(f.0, b"Mar 22 2022, 10:00:00");
    }
}
