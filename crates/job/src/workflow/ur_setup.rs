//! What the technician enters to reach a UR robot, checked: address, ports, beam wiring, the
//! taught TCF, tool and pin sizes, jog stations, watchdog. The app's cell screen and
//! `tcfcal calibrate --robot` both fill a [`UrSetup`], so both check it the same way; every
//! field that is wrong says what to fix.

use nalgebra::Isometry3;

use crate::procedure::plausible;
use crate::procedure::sensor_body::SensorBody;
use crate::procedure::{JogStation, PinGeometry};
use crate::signal::SensorWiring;
use crate::ur::UrOptions;
use crate::ur::pendant;

/// The UR robot form as typed (kept in the session, so it is text where the user types text).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default)]
pub struct UrSetup {
    /// Host name or IP address of the controller.
    pub address: String,
    pub rtde_port: u16,
    pub dashboard_port: u16,
    pub secondary_port: u16,
    /// UR's primary interface, where the controller's robot messages (a refused script, a
    /// runtime error) are read; sessions saved before it existed load with UR's 30001 (the
    /// struct's `serde(default)`).
    pub primary_port: u16,
    /// Digital input bits of the X and Y receivers (DI0..DI7 = 0..7, CI0..CI7 = 8..15).
    pub x_beam_input: u8,
    pub y_beam_input: u8,
    /// Blocked beam = input low (light-on receivers, fail-safe).
    pub active_low: bool,
    /// The TCF the program was taught with for the good tool, as the pendant shows it:
    /// `x,y,z,rx,ry,rz` in mm and rad.
    pub taught_tcf: String,
    /// The tool's diameter where the beams cut it, mm.
    pub tool_diameter_mm: f64,
    pub pin_diameter_mm: f64,
    /// From the flange to the pin's flat end, mm.
    pub pin_length_mm: f64,
    /// The flange poses of the jog stations A, B, C, D as the pendant shows them (mm, rad).
    pub stations: [Option<[f64; 6]>; 4],
    /// The robot stops when tcfcal is silent this long (the control script's RTDE watchdog), ms.
    pub watchdog_ms: f64,
    /// The sensor's housing, from its drawing: what the pin must clear, turned by hand or in
    /// the automatic sweep.
    pub sensor_body: SensorBody,
}

impl Default for UrSetup {
    fn default() -> Self {
        UrSetup {
            address: "192.168.0.10".into(),
            rtde_port: crate::ur::rtde::RTDE_PORT,
            dashboard_port: crate::ur::dashboard::DASHBOARD_PORT,
            secondary_port: crate::ur::SECONDARY_PORT,
            primary_port: crate::ur::PRIMARY_PORT,
            x_beam_input: 0,
            y_beam_input: 1,
            active_low: true,
            taught_tcf: "0,0,150,0,0,0".into(),
            tool_diameter_mm: 3.0,
            pin_diameter_mm: 6.0,
            pin_length_mm: 120.0,
            stations: [None; 4],
            watchdog_ms: 100.0,
            sensor_body: SensorBody::default(),
        }
    }
}

/// A taught TCP farther from the flange than this is metres or a typing error, mm.
pub const MAX_TCF_MM: f64 = plausible::TCP_FROM_FLANGE_MM.max;
/// A taught TCP nearer the flange than this is metres typed as mm (0.18 for 180 mm): a tool
/// whose tip the beams cut sticks out further, mm.
pub const MIN_TCF_MM: f64 = plausible::TCP_FROM_FLANGE_MM.min;

/// The highest input bit a beam may be wired to (configurable inputs CI7).
pub const MAX_INPUT_BIT: u8 = crate::signal::MAX_INPUT_BIT;

/// The validated form: what the worker connects with and the procedures need.
#[derive(Debug, Clone, PartialEq)]
pub struct UrConnection {
    pub host: String,
    pub options: UrOptions,
    pub wiring: SensorWiring,
    pub taught_tcf: Isometry3<f64>,
    /// The tool's half-width plus half a beam, mm (what the calibration plans with).
    pub half_width_mm: f64,
    pub pin: PinGeometry,
    pub sensor_body: SensorBody,
}

/// Names of the points, in the order of [`UrSetup::stations`].
pub const STATION_NAMES: [&str; 4] = ["A", "B", "C", "D"];

impl UrSetup {
    /// The fields that differ from `connected` and take effect only at the next Connect
    /// (everything but the jog stations, which each commissioning reads as they are).
    pub fn connection_differs(&self, connected: &UrSetup) -> Vec<&'static str> {
        [
            (self.address.trim() != connected.address.trim(), "address"),
            (
                (
                    self.rtde_port,
                    self.dashboard_port,
                    self.secondary_port,
                    self.primary_port,
                ) != (
                    connected.rtde_port,
                    connected.dashboard_port,
                    connected.secondary_port,
                    connected.primary_port,
                ),
                "ports",
            ),
            (
                (self.x_beam_input, self.y_beam_input, self.active_low)
                    != (
                        connected.x_beam_input,
                        connected.y_beam_input,
                        connected.active_low,
                    ),
                "beam inputs",
            ),
            (self.taught_tcf != connected.taught_tcf, "taught TCF"),
            (
                self.tool_diameter_mm != connected.tool_diameter_mm,
                "tool diameter",
            ),
            (
                (self.pin_diameter_mm, self.pin_length_mm)
                    != (connected.pin_diameter_mm, connected.pin_length_mm),
                "pin size",
            ),
            (self.watchdog_ms != connected.watchdog_ms, "watchdog"),
            (self.sensor_body != connected.sensor_body, "sensor housing"),
        ]
        .into_iter()
        .filter_map(|(differs, name)| differs.then_some(name))
        .collect()
    }

    /// Checks every field; the error names the field and says what to type.
    pub fn validate(&self) -> Result<UrConnection, String> {
        let host = self.address.trim();
        if host.is_empty() {
            return Err("Robot address: type the robot's IP address (PolyScope: Settings > System > Network), e.g. 192.168.0.10".into());
        }
        if host.contains(char::is_whitespace) || host.contains(':') || host.contains('/') {
            return Err(format!(
                "Robot address: `{host}` is not a host name or IPv4 address; type the address alone (the ports have their own fields)"
            ));
        }
        let ports = [
            ("RTDE port", self.rtde_port),
            ("Dashboard port", self.dashboard_port),
            ("Secondary port", self.secondary_port),
            ("Primary port", self.primary_port),
        ];
        for (name, port) in ports {
            if port == 0 {
                return Err(format!(
                    "{name}: 0 is no port; UR's are 30004 (RTDE), 29999 (dashboard), 30002 (secondary), 30001 (primary)"
                ));
            }
        }
        for (i, (_, a)) in ports.iter().enumerate() {
            if ports[i + 1..].iter().any(|(_, b)| a == b) {
                return Err("Ports: RTDE, dashboard, secondary and primary need four different ports (UR's are 30004, 29999, 30002, 30001)".into());
            }
        }
        SensorWiring {
            x_beam_input: self.x_beam_input,
            y_beam_input: self.y_beam_input,
            active_low: self.active_low,
        }
        .check()?;
        let taught_tcf = pendant::parse_pose(&self.taught_tcf)
            .map_err(|why| format!("Taught TCF: {why}; copy the TCP from the installation"))?;
        let reach = taught_tcf.translation.vector.norm();
        if reach > MAX_TCF_MM {
            return Err("Taught TCF: the TCP is more than 2 m from the flange; the position is in mm, not m".into());
        }
        if reach < MIN_TCF_MM {
            return Err(format!(
                "Taught TCF: the TCP is {reach:.3} mm from the flange, closer than any tool the beams can cut; \
                 the position is in mm, not m (the pendant shows mm: e.g. 0,0,150,0,0,0)"
            ));
        }
        for (name, value, range) in [
            (
                "Tool diameter",
                self.tool_diameter_mm,
                plausible::TOOL_DIAMETER_MM,
            ),
            (
                "Pin diameter",
                self.pin_diameter_mm,
                plausible::PIN_DIAMETER_MM,
            ),
            ("Pin length", self.pin_length_mm, plausible::PIN_LENGTH_MM),
        ] {
            range.check(value).map_err(|why| {
                let advice = if why.looks_like_metres() {
                    ""
                } else {
                    "; measure it with a caliper"
                };
                format!("{name}: {why}{advice}")
            })?;
        }
        plausible::WATCHDOG_MS
            .check(self.watchdog_ms)
            .map_err(|why| format!("Watchdog: {why}; 100 ms is right for a direct cable"))?;
        self.sensor_body.check()?;
        let mut options = UrOptions::with_ports(
            self.rtde_port,
            self.dashboard_port,
            self.secondary_port,
            self.primary_port,
        );
        options.script.watchdog_min_hz = 1000.0 / self.watchdog_ms;
        // A robot whose controller is busy at connect (a program loading) takes a while to
        // start the control script.
        options.script_start_timeout = std::time::Duration::from_secs(10);
        Ok(UrConnection {
            host: host.to_owned(),
            options,
            wiring: SensorWiring {
                x_beam_input: self.x_beam_input,
                y_beam_input: self.y_beam_input,
                active_low: self.active_low,
            },
            taught_tcf,
            half_width_mm: self.tool_diameter_mm / 2.0 + 0.5,
            pin: PinGeometry {
                diameter_mm: self.pin_diameter_mm,
                length_mm: self.pin_length_mm,
            },
            sensor_body: self.sensor_body,
        })
    }

    /// The four jog stations, or which ones are missing.
    pub fn jog_stations(&self) -> Result<[JogStation; 4], String> {
        let missing: Vec<&str> = STATION_NAMES
            .iter()
            .zip(&self.stations)
            .filter(|(_, s)| s.is_none())
            .map(|(n, _)| *n)
            .collect();
        if !missing.is_empty() {
            return Err(format!(
                "jog station{} {} missing: load a stations file or jog the pin there and press \"Teach {} here\" (screen 1)",
                if missing.len() > 1 { "s" } else { "" },
                missing.join(", "),
                missing[0]
            ));
        }
        let mut out = [JogStation {
            base_from_flange: Isometry3::identity(),
        }; 4];
        for (slot, values) in out.iter_mut().zip(self.stations.iter().flatten()) {
            slot.base_from_flange = pendant::pose_from_values(values);
        }
        Ok(out)
    }
}
