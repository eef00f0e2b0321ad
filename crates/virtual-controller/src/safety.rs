//! The controller's machine states as a real UR controller has them: the arm's power and
//! brakes (which take their time), the safety system's mode, and the pendant's remote/local
//! control; with the numbers and names RTDE, the state stream and the dashboard use.
//!
//! Sources: UR's RTDE guide and UR's Client Library (`ur_client_library/ur/datatypes.h`:
//! `RobotMode` −1..8, `SafetyMode` 1..13, `SafetyStatus` 1..13 as numbered there), the
//! dashboard's names (`Robotmode: …`, `Safetystatus: …`; SDU's ur_rtde
//! `dashboard_enums.cpp`). How long powering on and releasing the brakes take is not
//! documented; [`POWER_ON_S`] and [`BRAKE_RELEASE_S`] are the order of what the arm takes
//! (the joints' brakes click open one after the other).

/// Seconds of controller time from `power on` to IDLE (robot mode POWER_ON meanwhile).
pub const POWER_ON_S: f64 = 2.0;
/// Seconds from `brake release` to RUNNING (the mode stays IDLE while the brakes open).
pub const BRAKE_RELEASE_S: f64 = 1.5;

/// UR's robot modes (RTDE `robot_mode`, dashboard `robotmode`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RobotMode {
    PowerOff,
    PowerOn,
    Idle,
    Running,
}

impl RobotMode {
    /// The number RTDE and the state stream carry.
    pub fn number(self) -> i32 {
        match self {
            RobotMode::PowerOff => 3,
            RobotMode::PowerOn => 4,
            RobotMode::Idle => 5,
            RobotMode::Running => 7,
        }
    }

    /// The dashboard's name.
    pub fn name(self) -> &'static str {
        match self {
            RobotMode::PowerOff => "POWER_OFF",
            RobotMode::PowerOn => "POWER_ON",
            RobotMode::Idle => "IDLE",
            RobotMode::Running => "RUNNING",
        }
    }
}

/// UR's safety modes (RTDE `safety_mode` and `safety_status`, dashboard `safetymode` /
/// `safetystatus`, the masterboard data's `safetyMode`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SafetyMode {
    Normal,
    /// The reduced safety limits apply (a reduced-mode input or plane): the arm still moves.
    Reduced,
    ProtectiveStop,
    /// The arm is outside its safety limits and may only be moved back (pendant).
    Recovery,
    /// A safeguard input (a door, a light curtain) stopped the arm.
    SafeguardStop,
    /// An emergency stop input of the cell (not the pendant's button).
    SystemEmergencyStop,
    /// The pendant's (or the robot's own) emergency stop button.
    RobotEmergencyStop,
    /// A safety limit or check was violated; the safety system must be restarted.
    Violation,
    /// The safety system found a fault; it must be restarted.
    Fault,
}

impl SafetyMode {
    /// The number RTDE and the state stream carry.
    pub fn number(self) -> i32 {
        match self {
            SafetyMode::Normal => 1,
            SafetyMode::Reduced => 2,
            SafetyMode::ProtectiveStop => 3,
            SafetyMode::Recovery => 4,
            SafetyMode::SafeguardStop => 5,
            SafetyMode::SystemEmergencyStop => 6,
            SafetyMode::RobotEmergencyStop => 7,
            SafetyMode::Violation => 8,
            SafetyMode::Fault => 9,
        }
    }

    /// The dashboard's name.
    pub fn name(self) -> &'static str {
        match self {
            SafetyMode::Normal => "NORMAL",
            SafetyMode::Reduced => "REDUCED",
            SafetyMode::ProtectiveStop => "PROTECTIVE_STOP",
            SafetyMode::Recovery => "RECOVERY",
            SafetyMode::SafeguardStop => "SAFEGUARD_STOP",
            SafetyMode::SystemEmergencyStop => "SYSTEM_EMERGENCY_STOP",
            SafetyMode::RobotEmergencyStop => "ROBOT_EMERGENCY_STOP",
            SafetyMode::Violation => "VIOLATION",
            SafetyMode::Fault => "FAULT",
        }
    }

    /// The mode for a dashboard name (the console's words), if any.
    pub fn from_name(name: &str) -> Option<SafetyMode> {
        SafetyMode::ALL
            .into_iter()
            .find(|m| m.name().eq_ignore_ascii_case(name.trim()))
    }

    pub const ALL: [SafetyMode; 9] = [
        SafetyMode::Normal,
        SafetyMode::Reduced,
        SafetyMode::ProtectiveStop,
        SafetyMode::Recovery,
        SafetyMode::SafeguardStop,
        SafetyMode::SystemEmergencyStop,
        SafetyMode::RobotEmergencyStop,
        SafetyMode::Violation,
        SafetyMode::Fault,
    ];

    /// Whether the arm may move: normal and reduced mode.
    pub fn allows_motion(self) -> bool {
        matches!(self, SafetyMode::Normal | SafetyMode::Reduced)
    }

    /// Whether this stop cuts the arm's power (emergency stops, a violation, a fault).
    pub fn powers_off(self) -> bool {
        matches!(
            self,
            SafetyMode::SystemEmergencyStop
                | SafetyMode::RobotEmergencyStop
                | SafetyMode::Violation
                | SafetyMode::Fault
        )
    }

    /// Whether only `restart safety` (or a reboot) clears it.
    pub fn needs_safety_restart(self) -> bool {
        matches!(self, SafetyMode::Violation | SafetyMode::Fault)
    }

    /// The bits of RTDE's `safety_status_bits` (RTDE guide: 0 normal, 1 reduced, 2
    /// protective stopped, 3 recovery, 4 safeguard stopped, 5 system emergency stopped, 6
    /// robot emergency stopped, 7 emergency stopped, 8 violation, 9 fault, 10 stopped due
    /// to safety).
    pub fn status_bits(self) -> u32 {
        let stopped = 1 << 10;
        match self {
            SafetyMode::Normal => 1,
            SafetyMode::Reduced => 1 << 1,
            SafetyMode::ProtectiveStop => 1 << 2 | stopped,
            SafetyMode::Recovery => 1 << 3,
            SafetyMode::SafeguardStop => 1 << 4 | stopped,
            SafetyMode::SystemEmergencyStop => 1 << 5 | 1 << 7 | stopped,
            SafetyMode::RobotEmergencyStop => 1 << 6 | 1 << 7 | stopped,
            SafetyMode::Violation => 1 << 8 | stopped,
            SafetyMode::Fault => 1 << 9 | stopped,
        }
    }
}

/// The arm's power and brakes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Power {
    Off,
    /// Powering on until controller time `until_s`.
    PoweringOn {
        until_s: f64,
    },
    /// Powered, brakes on.
    Idle,
    /// Releasing the brakes until `until_s`.
    Releasing {
        until_s: f64,
    },
    /// Powered, brakes released: the arm can move.
    Running,
}

impl Power {
    /// The state at controller time `now_s` (a power-on or brake release that has taken
    /// its time is done).
    pub fn at(self, now_s: f64) -> Power {
        match self {
            Power::PoweringOn { until_s } if now_s >= until_s => Power::Idle,
            Power::Releasing { until_s } if now_s >= until_s => Power::Running,
            other => other,
        }
    }

    /// The robot mode it reads as.
    pub fn robot_mode(self) -> RobotMode {
        match self {
            Power::Off => RobotMode::PowerOff,
            Power::PoweringOn { .. } => RobotMode::PowerOn,
            Power::Idle | Power::Releasing { .. } => RobotMode::Idle,
            Power::Running => RobotMode::Running,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn power_on_and_brake_release_take_their_time() {
        let p = Power::PoweringOn {
            until_s: 10.0 + POWER_ON_S,
        };
        assert_eq!(p.at(10.5).robot_mode(), RobotMode::PowerOn);
        assert_eq!(p.at(10.0 + POWER_ON_S).robot_mode(), RobotMode::Idle);
        let r = Power::Releasing {
            until_s: 20.0 + BRAKE_RELEASE_S,
        };
        assert_eq!(r.at(20.1).robot_mode(), RobotMode::Idle);
        assert_eq!(r.at(21.6).robot_mode(), RobotMode::Running);
    }

    #[test]
    fn numbers_and_names_are_urs() {
        // UR's Client Library, datatypes.h: NORMAL = 1 ... FAULT = 9.
        let numbers: Vec<i32> = SafetyMode::ALL.iter().map(|m| m.number()).collect();
        assert_eq!(numbers, (1..=9).collect::<Vec<_>>());
        assert_eq!(
            SafetyMode::from_name("safeguard_stop"),
            Some(SafetyMode::SafeguardStop)
        );
        assert!(SafetyMode::Reduced.allows_motion());
        assert!(!SafetyMode::SafeguardStop.allows_motion());
    }
}
