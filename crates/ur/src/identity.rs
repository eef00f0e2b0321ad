//! Which controller each port answers for, and the refusal when they are not one: tcfcal
//! moves the robot over RTDE and the secondary interface, reads why it stops on the primary
//! interface and checks and stops it over the dashboard. A port typed wrong (or a tunnel to
//! another cell) would have it move one robot and watch or stop another, so before anything
//! moves every port must say it is the same controller.
//!
//! What each port tells of its controller:
//! - RTDE: the software version (`get_urcontrol_version`: major, minor, bugfix, build).
//! - primary and secondary: the version message each sends first (major, minor, svn revision
//!   = bugfix; UR's Client Library `primary/robot_message/version_message.cpp`), and in the
//!   robot state's configuration data the robot type (`robot_state/configuration_data.cpp`).
//! - dashboard: `PolyscopeVersion` (`URSoftware 5.11.1.108318 (...)`), and where the software
//!   has them `get serial number` and `get robot model`: from 3.12 on CB3 and 5.6 on e-Series
//!   (UR's Client Library, `dashboard_client_implementation_g5.cpp`, its command table:
//!   `"get serial number", "(?:20).*", 3.12, 5.6.0` and `"get robot model", "(?:UR).*", 3.12,
//!   5.6.0`; UR's "Dashboard Server e-Series" manual lists both from 5.6).
//!
//! Compared: major, minor and bugfix of every version (the build is not: URSim 5.24's version
//! message carries build 0, URCL's `tests/test_primary_parser.cpp`), and the robot model
//! where the dashboard and the robot state both tell it (`UR10e` on the dashboard is the
//! robot state's `UR10`: the series is not in the robot type). The serial number only the
//! dashboard tells: it is shown with the identity, so the technician sees which robot it is.

use std::fmt;

/// A controller software version as the ports compare it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SoftwareVersion {
    pub major: u32,
    pub minor: u32,
    pub bugfix: u32,
}

impl fmt::Display for SoftwareVersion {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}.{}.{}", self.major, self.minor, self.bugfix)
    }
}

/// One of the controller's ports tcfcal uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Port {
    Rtde,
    Primary,
    Secondary,
    Dashboard,
}

impl Port {
    /// The port's name in a message, with its option on the command line.
    fn name(self) -> &'static str {
        match self {
            Port::Rtde => "RTDE (--rtde-port)",
            Port::Primary => "the primary interface (--primary-port)",
            Port::Secondary => "the secondary interface (--secondary-port)",
            Port::Dashboard => "the dashboard (--dashboard-port)",
        }
    }
}

/// What one port said of its controller.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PortIdentity {
    pub port: Port,
    /// The port's number.
    pub number: u16,
    /// `None`: the port was not asked (not connected, closed) or said nothing.
    pub version: Option<SoftwareVersion>,
    /// The robot model as the port names it (`UR10e`, `UR10`).
    pub model: Option<String>,
    /// The serial number (the dashboard, from 3.12 / 5.6).
    pub serial: Option<String>,
}

impl PortIdentity {
    /// A port that told only its version.
    pub fn version(port: Port, number: u16, version: Option<SoftwareVersion>) -> Self {
        PortIdentity {
            port,
            number,
            version,
            model: None,
            serial: None,
        }
    }

    fn label(&self) -> String {
        format!("{} at port {}", self.port.name(), self.number)
    }
}

/// The controller every port answers for.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ControllerIdentity {
    /// RTDE's version: the one the robot is driven by.
    pub version: SoftwareVersion,
    pub model: Option<String>,
    pub serial: Option<String>,
    /// The ports that told their version, in the order asked.
    pub agreeing: Vec<PortIdentity>,
}

impl fmt::Display for ControllerIdentity {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match &self.model {
            Some(m) => write!(f, "{m}")?,
            None => f.write_str("UR robot")?,
        }
        if let Some(serial) = &self.serial {
            write!(f, ", serial number {serial}")?;
        }
        write!(f, ", software {}", self.version)?;
        let ports: Vec<String> = self.agreeing.iter().map(|p| p.number.to_string()).collect();
        write!(f, " (ports {} agree)", ports.join(", "))
    }
}

/// `a`, `a and b`, `a, b and c`.
fn in_words(items: &[String]) -> String {
    match items {
        [] => String::new(),
        [one] => one.clone(),
        [rest @ .., last] => format!("{} and {last}", rest.join(", ")),
    }
}

/// The family of a robot model (`UR10e` and `UR10` are both `UR10`): the robot state's type
/// does not say the series.
fn family(model: &str) -> String {
    let m = model.trim();
    m.strip_suffix('e').unwrap_or(m).to_ascii_uppercase()
}

/// Checks that every port answers for one controller: RTDE's version first (it drives the
/// robot), then every other port that told one; then the robot model wherever two ports tell
/// it. The refusal names the ports that disagree and what each said.
pub fn same_controller(
    version: SoftwareVersion,
    rtde_port: u16,
    others: &[PortIdentity],
) -> Result<ControllerIdentity, String> {
    let rtde = PortIdentity::version(Port::Rtde, rtde_port, Some(version));
    let mut told: Vec<&PortIdentity> = vec![&rtde];
    told.extend(others.iter().filter(|p| p.version.is_some()));
    let differing: Vec<&&PortIdentity> =
        told.iter().filter(|p| p.version != rtde.version).collect();
    if !differing.is_empty() {
        let agree: Vec<String> = told
            .iter()
            .filter(|p| p.version == rtde.version)
            .map(|p| p.label())
            .collect();
        let disagree: Vec<String> = differing
            .iter()
            .map(|p| {
                format!(
                    "{} says {}",
                    p.label(),
                    p.version.map(|v| v.to_string()).unwrap_or_default()
                )
            })
            .collect();
        return Err(format!(
            "the ports belong to different controllers: {} say{} software {}, but {}; tcfcal \
             would move one robot and check or stop another: give the ports of one controller",
            in_words(&agree),
            if agree.len() == 1 { "s" } else { "" },
            version,
            in_words(&disagree)
        ));
    }
    let with_model: Vec<&PortIdentity> = others.iter().filter(|p| p.model.is_some()).collect();
    if let Some(first) = with_model.first() {
        let model = first.model.as_deref().unwrap_or_default();
        if let Some(other) = with_model
            .iter()
            .find(|p| family(p.model.as_deref().unwrap_or_default()) != family(model))
        {
            return Err(format!(
                "the ports belong to different robots: {} says {model}, but {} says {}; tcfcal \
                 would move one robot and check or stop another: give the ports of one controller",
                first.label(),
                other.label(),
                other.model.as_deref().unwrap_or_default()
            ));
        }
    }
    // The dashboard's name of the model is the full one (`UR10e`); the robot state's lacks the
    // series.
    let model = others
        .iter()
        .filter_map(|p| p.model.clone())
        .max_by_key(String::len);
    Ok(ControllerIdentity {
        version,
        model,
        serial: others.iter().find_map(|p| p.serial.clone()),
        agreeing: told.into_iter().cloned().collect(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    const V511: SoftwareVersion = SoftwareVersion {
        major: 5,
        minor: 11,
        bugfix: 1,
    };
    const V315: SoftwareVersion = SoftwareVersion {
        major: 3,
        minor: 15,
        bugfix: 7,
    };

    #[test]
    fn a_dashboard_of_another_version_is_named() {
        let others = [
            PortIdentity::version(Port::Primary, 30001, Some(V511)),
            PortIdentity::version(Port::Dashboard, 40000, Some(V315)),
        ];
        let why = same_controller(V511, 30004, &others).unwrap_err();
        assert!(
            why.contains("the dashboard (--dashboard-port) at port 40000 says 3.15.7"),
            "{why}"
        );
        assert!(
            why.contains("RTDE (--rtde-port) at port 30004 and the primary interface"),
            "{why}"
        );
    }

    #[test]
    fn a_model_that_differs_is_named_and_the_series_is_no_difference() {
        let mut dashboard = PortIdentity::version(Port::Dashboard, 29999, Some(V511));
        dashboard.model = Some("UR10e".into());
        let mut primary = PortIdentity::version(Port::Primary, 30001, Some(V511));
        primary.model = Some("UR10".into());
        let ok = same_controller(V511, 30004, &[primary.clone(), dashboard.clone()]).unwrap();
        assert_eq!(ok.model.as_deref(), Some("UR10e"));
        primary.model = Some("UR5".into());
        let why = same_controller(V511, 30004, &[primary, dashboard]).unwrap_err();
        assert!(why.contains("says UR5"), "{why}");
    }

    #[test]
    fn ports_that_told_nothing_are_no_disagreement() {
        let others = [PortIdentity::version(Port::Primary, 30001, None)];
        let ok = same_controller(V511, 30004, &others).unwrap();
        assert_eq!(ok.agreeing.len(), 1);
    }
}
