//! Screens 2 and 3, the sensor's commissioning and its perpendicularity check: the sensor
//! frame in use (and whether its RE-MOUNT verdict was overridden), the manual jog (step,
//! flange, the beam edges found) and the manual capture's passes.

use super::messages::Messages;
use super::{Commissioned, JogEdge, ManualCapture};
use crate::geometry::PerpendicularityVerdict;

/// Screens 2 and 3's state.
#[derive(Debug, Clone)]
pub struct CommissioningScreen {
    /// The sensor frame in use, with its perpendicularity check.
    pub sensor: Option<Commissioned>,
    /// The technician overrode the commissioned frame's RE-MOUNT verdict: runs may use it.
    pub remount_overridden: bool,
    /// Manual mode: the jog step, where the flange is, the beam edges found while jogging.
    pub jog_step_mm: f64,
    pub jog_flange_mm: Option<[f64; 3]>,
    /// The calibration pin is on the flange (manual capture or commissioning), so the jog
    /// views draw it.
    pub pin_on_flange: bool,
    pub jog_edges: Vec<JogEdge>,
    /// Manual commissioning: the captured passes of A, B, C, D.
    pub manual: ManualCapture,
}

impl Default for CommissioningScreen {
    fn default() -> Self {
        CommissioningScreen {
            sensor: None,
            remount_overridden: false,
            jog_step_mm: 1.0,
            jog_flange_mm: None,
            pin_on_flange: false,
            jog_edges: Vec::new(),
            manual: ManualCapture::default(),
        }
    }
}

impl CommissioningScreen {
    /// The RE-MOUNT verdict's advice while it stands (not overridden): the runs that measure
    /// in the sensor frame wait for a new commissioning.
    pub fn remount_blocks(&self) -> Option<String> {
        let c = self.sensor.as_ref()?;
        (c.perpendicularity.verdict == PerpendicularityVerdict::Remount && !self.remount_overridden)
            .then(|| c.perpendicularity.advice.clone())
    }

    /// Whether the sensor frame in use failed the perpendicularity check and the technician
    /// overrode it.
    pub fn on_overridden_frame(&self) -> bool {
        self.remount_overridden
            && self
                .sensor
                .as_ref()
                .is_some_and(|c| c.perpendicularity.verdict == PerpendicularityVerdict::Remount)
    }

    /// A jog step ended with the flange at `flange_mm`, having found `edges` (each logged).
    pub(super) fn jogged(
        &mut self,
        flange_mm: [f64; 3],
        edges: Vec<JogEdge>,
        messages: &mut Messages,
    ) {
        self.jog_flange_mm = Some(flange_mm);
        for edge in &edges {
            messages.log.push(format!(
                "{} beam {} at flange ({:.3}, {:.3}, {:.3}) mm",
                edge.beam,
                if edge.became_blocked {
                    "blocked"
                } else {
                    "clear again"
                },
                edge.flange.x,
                edge.flange.y,
                edge.flange.z
            ));
        }
        self.jog_edges.extend(edges);
    }
}
