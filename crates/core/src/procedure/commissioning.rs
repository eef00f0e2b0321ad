//! Sensor-frame commissioning (docs/method.md section 1) with the calibration pin: for each of
//! the points A, B (X beam) and C, D (Y beam), an automatic lateral sweep with the pin
//! vertical and a vertical sweep with the pin horizontal across the beam, each both ways so
//! that the input latency cancels; then the sensor frame, the perpendicularity check, and a
//! height search of the pin at the origin, which measures at which height each beam detects
//! a tip.
//!
//! The technician only jogs the pin near each point (the beam's receiver shows blocked) and
//! starts the procedure; [`EdgeCapture`] serves the manual alternative (captures on the edge
//! while the technician jogs across the beam).

use nalgebra::{Isometry3, Point3, Translation3, Unit, UnitQuaternion, Vector3};

use crate::geometry::{
    Beam, BeamPointCaptures, BeamPoints, JogPoint, PerpendicularityCheck,
    PerpendicularityTolerance, SensorFrame, SweepCapture, check_perpendicularity,
};
use crate::robot::{Motion, Sample};
use crate::signal::{EdgeKind, SensorWiring};

use super::calibration::analysis::{DEBOUNCE_S, detection_heights, detection_poses, edge_time_s};
use super::{
    JogStation, PinGeometry, Plan, PlanNext, ProcedureError, Recording, Step, StepKind, StepTag,
    StopWhen,
};

/// The numbers of the commissioning sweeps.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct CommissioningSettings {
    /// Speed of the measuring sweeps, mm/s (slow: the edges are timed by the samples).
    pub sweep_speed_mm_s: f64,
    pub sweep_accel_mm_s2: f64,
    /// Half-length of the lateral sweep beyond the pin's and beam's widths, mm.
    pub lateral_margin_mm: f64,
    /// How far above the pin tip the beam may be at a jog station, mm.
    pub max_beam_above_tip_mm: f64,
    /// Speed and acceleration of the moves between sweeps, mm/s and mm/s².
    pub transfer_speed_mm_s: f64,
    pub transfer_accel_mm_s2: f64,
    /// Speed of the first move, from wherever the flange is to above station A, mm/s: the
    /// transfer speed, or less when that move is long ([`super::stations_check`]).
    #[serde(default = "default_transfer_speed")]
    pub approach_speed_mm_s: f64,
    /// Clearance above the beams for re-orienting the pin, mm.
    pub clearance_mm: f64,
    pub tolerance: PerpendicularityTolerance,
    /// Forward-and-back pairs of lateral sweeps at each point, averaged: the beams' positions
    /// in the plane (and so the sensor origin every later TCP is measured from) are a bias of
    /// the cell, so commissioning takes its time over them. (Traces from before: one.)
    #[serde(default = "one_pair")]
    pub lateral_passes: u16,
}

fn one_pair() -> u16 {
    1
}

fn default_transfer_speed() -> f64 {
    CommissioningSettings::default().transfer_speed_mm_s
}

impl Default for CommissioningSettings {
    fn default() -> Self {
        CommissioningSettings {
            sweep_speed_mm_s: 5.0,
            sweep_accel_mm_s2: 500.0,
            lateral_margin_mm: 4.0,
            max_beam_above_tip_mm: 12.0,
            transfer_speed_mm_s: 150.0,
            transfer_accel_mm_s2: 1500.0,
            approach_speed_mm_s: 150.0,
            clearance_mm: 40.0,
            tolerance: PerpendicularityTolerance::default(),
            lateral_passes: 8,
        }
    }
}

impl CommissioningSettings {
    /// Checks every number against its plausible range (`procedure::plausible`), as the
    /// calibration's settings are checked. The error names the field.
    pub fn check(&self) -> Result<(), String> {
        use crate::procedure::plausible as p;
        let t = &self.tolerance;
        for (name, value, range) in [
            (
                "sweep_speed_mm_s",
                self.sweep_speed_mm_s,
                p::MEASURING_SPEED_MM_S,
            ),
            ("sweep_accel_mm_s2", self.sweep_accel_mm_s2, p::ACCEL_MM_S2),
            (
                "lateral_margin_mm",
                self.lateral_margin_mm,
                p::SWEEP_MARGIN_MM,
            ),
            (
                "max_beam_above_tip_mm",
                self.max_beam_above_tip_mm,
                p::HEIGHT_ON_TOOL_MM,
            ),
            (
                "transfer_speed_mm_s",
                self.transfer_speed_mm_s,
                p::TRANSFER_SPEED_MM_S,
            ),
            (
                "transfer_accel_mm_s2",
                self.transfer_accel_mm_s2,
                p::ACCEL_MM_S2,
            ),
            (
                "approach_speed_mm_s",
                self.approach_speed_mm_s,
                p::TRANSFER_SPEED_MM_S,
            ),
            ("clearance_mm", self.clearance_mm, p::CLEARANCE_MM),
            ("tolerance.delta_e_mm", t.delta_e_mm, p::DELTA_E_MM),
            (
                "tolerance.offset_range_mm",
                t.offset_range_mm,
                p::OFFSET_RANGE_MM,
            ),
            (
                "tolerance.max_correctable_deg",
                t.max_correctable_deg,
                p::CORRECTABLE_DEG,
            ),
            ("tolerance.max_skew_mm", t.max_skew_mm, p::SKEW_MM),
        ] {
            range.check_named(&format!("settings.{name}"), value)?;
        }
        p::SWEEP_PASSES.check_count("settings.lateral_passes", u64::from(self.lateral_passes))?;
        Ok(())
    }
}

/// The result of commissioning.
#[derive(Debug, Clone, PartialEq)]
pub struct CommissioningResult {
    /// The sweep captures of A, B, C, D (averaged over both sweep directions).
    pub captures: [BeamPointCaptures; 4],
    pub points: BeamPoints,
    pub frame: SensorFrame,
    pub perpendicularity: PerpendicularityCheck,
    /// Height above the beam plane at which each beam detects the pin's flat end, mm.
    pub pin_detection_height_mm: [f64; 2],
}

/// The commissioning plan.
#[derive(Debug, Clone, PartialEq)]
pub struct CommissioningPlan {
    pub stations: [JogStation; 4],
    pub pin: PinGeometry,
    pub wiring: SensorWiring,
    pub settings: CommissioningSettings,
}

/// Step indices: point index × 10 + part.
const LATERAL_FORWARD: u16 = 0;
const LATERAL_BACK: u16 = 1;
const VERTICAL_DOWN: u16 = 2;
const VERTICAL_UP: u16 = 3;

impl CommissioningPlan {
    /// The motion guard for commissioning: around the jog stations, re-orientations of the
    /// pin from vertical to horizontal allowed (done above the beams).
    pub fn guard(&self) -> super::MotionGuard {
        let n = self.stations.len() as f64;
        let centre = self.stations.iter().fold(Vector3::zeros(), |sum, s| {
            sum + s.base_from_flange.translation.vector
        }) / n
            - Vector3::z() * self.pin.length_mm;
        super::MotionGuard {
            centre: Point3::from(centre),
            up: Vector3::z_axis(),
            radius_mm: 250.0,
            min_height_mm: -40.0,
            max_height_mm: self.pin.length_mm + 300.0,
            max_speed_mm_s: 250.0,
            max_accel_mm_s2: super::GUARD_MAX_ACCEL_MM_S2,
            max_reorientation_deg: 95.0,
            max_circle_radius_mm: 0.0,
            max_circle_turns: 0.0,
            housing: None,
        }
    }

    /// Where the first motion goes: above station A, pin vertical.
    pub fn first_target(&self) -> Isometry3<f64> {
        let station = self.stations[JogPoint::A.index()].base_from_flange;
        Isometry3::from_parts(
            Translation3::from(
                station.translation.vector + Vector3::z() * self.settings.clearance_mm,
            ),
            self.vertical(JogPoint::A),
        )
    }

    /// The step index of the first part of a point's sweeps.
    fn step_base(point: JogPoint) -> u16 {
        match point {
            JogPoint::A => 0,
            JogPoint::B => 10,
            JogPoint::C => 20,
            JogPoint::D => 30,
        }
    }

    /// The flange orientation with the pin exactly vertical (tip down), nearest the jog's.
    fn vertical(&self, point: JogPoint) -> UnitQuaternion<f64> {
        pin_pointing(
            &self.stations[point.index()].base_from_flange.rotation,
            &-Vector3::z(),
        )
    }

    /// Horizontal unit vector along the beam, from the jog stations of its two points.
    fn beam_direction(&self, beam: Beam) -> Unit<Vector3<f64>> {
        let (a, b) = match beam {
            Beam::X => (0, 1),
            Beam::Y => (2, 3),
        };
        let d = self.stations[b].base_from_flange.translation.vector
            - self.stations[a].base_from_flange.translation.vector;
        Unit::try_new(Vector3::new(d.x, d.y, 0.0), 1e-6).unwrap_or(Vector3::x_axis())
    }

    /// Horizontal unit vector across the beam.
    /// [`ProcedureError::BeamNeverChanged`] when `beam`'s input did not change once during
    /// `step` (raw samples, no debouncing): a sweep that crosses the beam and sees nothing
    /// points to the wiring or the polarity before the pin's position.
    /// Why a sweep that should have cut `beam` did not, when the signal says more than "no
    /// cut": the input read the wrong way round (polarity), or never changed (wiring).
    fn never_changed(
        &self,
        recording: &Recording,
        beam: Beam,
        step: &super::RecordedStep,
    ) -> Option<ProcedureError> {
        let (from, to) = step.window()?;
        let input = match beam {
            Beam::X => self.wiring.x_beam_input,
            Beam::Y => self.wiring.y_beam_input,
        };
        if self.reads_inverted(recording, beam, step) {
            return Some(ProcedureError::PolarityInverted {
                beam,
                input,
                active_low: self.wiring.active_low,
                purpose: step.step.purpose.clone(),
            });
        }
        if !recording.edges(self.wiring, beam, from, to).is_empty() {
            return None;
        }
        Some(ProcedureError::BeamNeverChanged {
            beam,
            input,
            active_low: self.wiring.active_low,
            reads_blocked: recording.blocked_at(self.wiring, beam, from)?,
            purpose: step.step.purpose.clone(),
        })
    }

    /// Whether the point's first lateral sweep read the beam the wrong way round: it starts
    /// with the pin beside the beam (its radius and a margin away), where the beam reads
    /// clear; reading blocked there and clearing as the pin moved across is the inverted
    /// reading of a beam the pin cuts (the sweep stops there, and the sweeps after it start
    /// inside the beam, so only the first one shows it).
    fn reads_inverted(
        &self,
        recording: &Recording,
        beam: Beam,
        step: &super::RecordedStep,
    ) -> bool {
        let index = step.step.tag.index;
        let point_base = JogPoint::ALL
            .iter()
            .map(|p| Self::step_base(*p))
            .filter(|b| *b <= index)
            .max()
            .unwrap_or(0);
        let Some((from, to)) = recording
            .steps_of(StepKind::LateralSweep)
            .find(|r| r.step.tag.index == point_base + LATERAL_FORWARD)
            .and_then(|r| r.window())
        else {
            return false;
        };
        let first = recording
            .edges(self.wiring, beam, from, to)
            .first()
            .map(|e| e.kind);
        recording.blocked_at(self.wiring, beam, from) == Some(true)
            && first == Some(EdgeKind::Clear)
    }

    fn across(&self, beam: Beam) -> Vector3<f64> {
        Vector3::z().cross(&self.beam_direction(beam))
    }

    fn step(
        &self,
        motion: Motion,
        stop_when: Option<StopWhen>,
        purpose: String,
        kind: StepKind,
        index: u16,
    ) -> Step {
        Step {
            motion,
            stop_when,
            require_beams_clear: false,
            purpose,
            tag: StepTag { kind, index },
        }
    }

    fn linear(&self, to: Isometry3<f64>, slow: bool) -> Motion {
        let s = &self.settings;
        Motion::Linear {
            to,
            pivot_in_flange: Vector3::zeros(),
            speed_mm_s: if slow {
                s.sweep_speed_mm_s
            } else {
                s.transfer_speed_mm_s
            },
            accel_mm_s2: if slow {
                s.sweep_accel_mm_s2
            } else {
                s.transfer_accel_mm_s2
            },
        }
    }

    /// Where one point's sweeps go: from the station, the pin vertical or across the beam.
    fn point_poses(&self, point: JogPoint) -> PointPoses {
        let s = &self.settings;
        let station = self.stations[point.index()].base_from_flange;
        let across = self.across(point.beam());
        let half = self.pin.diameter_mm / 2.0 + s.lateral_margin_mm + 1.0;
        let vertical = self.vertical(point);
        let at = |offset: Vector3<f64>| {
            Isometry3::from_parts(
                Translation3::from(station.translation.vector + offset),
                vertical,
            )
        };
        let tip_z = station.translation.vector.z - self.pin.length_mm;
        PointPoses {
            lift: at(Vector3::z() * s.clearance_mm),
            over_start: at(-across * half + Vector3::z() * s.clearance_mm),
            lateral_start: at(-across * half),
            lateral_end: at(across * half),
            vertical,
            horizontal: pin_pointing(&vertical, &across),
            across,
            top: tip_z + s.max_beam_above_tip_mm + self.pin.diameter_mm,
            bottom: tip_z - self.pin.diameter_mm - 2.0,
        }
    }

    /// The first steps at a point: over to it, down, and the first lateral sweep.
    fn lateral_steps(&self, point: JogPoint) -> Vec<Step> {
        let s = &self.settings;
        let beam = point.beam();
        let base = Self::step_base(point);
        let at = self.point_poses(point);
        let mut first = self.linear(at.lift, false);
        if point == JogPoint::A
            && let Motion::Linear { speed_mm_s, .. } = &mut first
        {
            // The first move of the run comes from wherever the flange is.
            *speed_mm_s = speed_mm_s.min(s.approach_speed_mm_s);
        }
        vec![
            self.step(
                first,
                None,
                format!("lift the pin above point {point}"),
                StepKind::Approach,
                base,
            ),
            self.step(
                self.linear(at.over_start, false),
                None,
                format!("over the start of point {point}'s lateral sweep"),
                StepKind::Approach,
                base,
            ),
            self.step(
                self.linear(at.lateral_start, false),
                None,
                format!("down to point {point}'s lateral sweep"),
                StepKind::Approach,
                base,
            ),
            self.step(
                self.linear(at.lateral_end, true),
                Some(StopWhen::PassedThrough(beam)),
                format!("point {point}: pin vertical, across the {beam} beam"),
                StepKind::LateralSweep,
                base + LATERAL_FORWARD,
            ),
        ]
    }

    /// A lateral sweep back across the beam.
    fn lateral_back_step(&self, point: JogPoint) -> Step {
        let beam = point.beam();
        self.step(
            self.linear(self.point_poses(point).lateral_start, true),
            Some(StopWhen::PassedThrough(beam)),
            format!("point {point}: pin vertical, back across the {beam} beam"),
            StepKind::LateralSweep,
            Self::step_base(point) + LATERAL_BACK,
        )
    }

    /// Back to the start and across again, the `pass`-th forward sweep (from 2).
    fn lateral_again_steps(&self, point: JogPoint, pass: usize) -> Vec<Step> {
        let beam = point.beam();
        let base = Self::step_base(point);
        let at = self.point_poses(point);
        vec![
            self.step(
                self.linear(at.lateral_start, false),
                None,
                format!("back to the start of point {point}'s lateral sweep"),
                StepKind::Approach,
                base,
            ),
            self.step(
                self.linear(at.lateral_end, true),
                Some(StopWhen::PassedThrough(beam)),
                format!(
                    "point {point}: pin vertical, across the {beam} beam again ({pass} of {})",
                    self.settings.lateral_passes
                ),
                StepKind::LateralSweep,
                base + LATERAL_FORWARD,
            ),
        ]
    }

    /// The flange pose of a vertical sweep at height `z`: the pin horizontal across the beam,
    /// its middle over `mid` (the lateral sweep's midpoint).
    fn vertical_pose(&self, at: &PointPoses, mid: &Point3<f64>, z: f64) -> Isometry3<f64> {
        let flange_xy = mid.coords - at.across * (self.pin.length_mm / 2.0);
        Isometry3::from_parts(
            Translation3::new(flange_xy.x, flange_xy.y, z),
            at.horizontal,
        )
    }

    /// Up, beside the point, the pin turned horizontal, and the sweep down through the beam.
    fn vertical_steps(&self, point: JogPoint, mid: &Point3<f64>) -> Vec<Step> {
        let s = &self.settings;
        let beam = point.beam();
        let base = Self::step_base(point);
        let at = self.point_poses(point);
        let pose_at = |z: f64| self.vertical_pose(&at, mid, z);
        let beside = pose_at(at.top + s.clearance_mm);
        let clear_above = Isometry3::from_parts(beside.translation, at.vertical);
        vec![
            self.step(
                self.linear(at.lift, false),
                None,
                format!("lift the pin clear of point {point}"),
                StepKind::Approach,
                base + 5,
            ),
            self.step(
                self.linear(clear_above, false),
                None,
                format!("beside point {point}"),
                StepKind::Approach,
                base + 5,
            ),
            self.step(
                self.linear(beside, false),
                None,
                format!("turn the pin horizontal beside point {point}"),
                StepKind::Reorient,
                base + 5,
            ),
            self.step(
                self.linear(pose_at(at.top), false),
                None,
                format!("down to point {point}'s vertical sweep"),
                StepKind::Approach,
                base + 5,
            ),
            self.step(
                self.linear(pose_at(at.bottom), true),
                Some(StopWhen::PassedThrough(beam)),
                format!("point {point}: pin horizontal, down through the {beam} beam"),
                StepKind::VerticalSweep,
                base + VERTICAL_DOWN,
            ),
        ]
    }

    /// The vertical sweep back up through the beam.
    fn vertical_up_step(&self, point: JogPoint, mid: &Point3<f64>) -> Step {
        let beam = point.beam();
        let at = self.point_poses(point);
        self.step(
            self.linear(self.vertical_pose(&at, mid, at.top), true),
            Some(StopWhen::PassedThrough(beam)),
            format!("point {point}: pin horizontal, up through the {beam} beam"),
            StepKind::VerticalSweep,
            Self::step_base(point) + VERTICAL_UP,
        )
    }

    /// The steps of one point's sweeps, given what is recorded.
    fn point_steps(
        &self,
        point: JogPoint,
        recording: &Recording,
    ) -> Result<Option<Vec<Step>>, ProcedureError> {
        let s = &self.settings;
        let beam = point.beam();
        let name = point;
        let base = Self::step_base(point);
        let done = |kind: StepKind, part: u16| {
            recording
                .steps_of(kind)
                .filter(|r| r.step.tag.index == base + part)
                .last()
                .cloned()
        };
        let passed = |r: &super::RecordedStep, what: &str| {
            if r.stopped_on_condition {
                Ok(())
            } else if let Some(e) = self.never_changed(recording, beam, r) {
                Err(e)
            } else {
                Err(ProcedureError::NoCut {
                    beam,
                    purpose: format!(
                        "the {what} of point {name}: jog the pin nearer the beam (its receiver must read blocked at the station)"
                    ),
                })
            }
        };
        match done(StepKind::LateralSweep, LATERAL_FORWARD) {
            None => return Ok(Some(self.lateral_steps(point))),
            Some(r) => passed(&r, "lateral sweep")?,
        }
        // Forward and back again until the pairs are complete.
        let sweeps = |part: u16| -> Vec<&super::RecordedStep> {
            recording
                .steps_of(StepKind::LateralSweep)
                .filter(|r| r.step.tag.index == base + part)
                .collect()
        };
        let (forwards, backs) = (sweeps(LATERAL_FORWARD), sweeps(LATERAL_BACK));
        for r in &forwards {
            passed(r, "lateral sweep")?;
        }
        for r in &backs {
            passed(r, "lateral sweep back")?;
        }
        if backs.len() < forwards.len() {
            return Ok(Some(vec![self.lateral_back_step(point)]));
        }
        if forwards.len() < usize::from(s.lateral_passes.max(1)) {
            return Ok(Some(self.lateral_again_steps(point, forwards.len() + 1)));
        }
        // The pin horizontal, across the beam, its middle over the lateral midpoint.
        let lateral = self.sweep_capture(
            recording,
            beam,
            base + LATERAL_FORWARD,
            base + LATERAL_BACK,
            StepKind::LateralSweep,
        )?;
        let mid = nalgebra::center(&lateral.blocked, &lateral.clear);
        match done(StepKind::VerticalSweep, VERTICAL_DOWN) {
            None => return Ok(Some(self.vertical_steps(point, &mid))),
            Some(r) => passed(&r, "vertical sweep")?,
        }
        match done(StepKind::VerticalSweep, VERTICAL_UP) {
            None => return Ok(Some(vec![self.vertical_up_step(point, &mid)])),
            Some(r) => passed(&r, "vertical sweep up")?,
        }
        Ok(None)
    }

    /// Every step the commissioning makes when each sweep runs to its end, in order, as the
    /// stations place them: the lateral midpoints at the stations and the pin's height search
    /// at the sensor frame the stations give (`None` when they give none). What the motion
    /// guard and the housing are checked against before the first motion; each motion is
    /// checked again as it is sent, where the measured midpoints place it.
    pub fn planned_steps(&self) -> Option<Vec<Step>> {
        let mut steps = Vec::new();
        for point in JogPoint::ALL {
            steps.extend(self.lateral_steps(point));
            steps.push(self.lateral_back_step(point));
            for pass in 2..=usize::from(self.settings.lateral_passes.max(1)) {
                steps.extend(self.lateral_again_steps(point, pass));
                steps.push(self.lateral_back_step(point));
            }
            let mid = Point3::from(
                self.stations[point.index()]
                    .base_from_flange
                    .translation
                    .vector,
            );
            steps.extend(self.vertical_steps(point, &mid));
            steps.push(self.vertical_up_step(point, &mid));
        }
        let (frame, _) = super::sensor_body::estimate_from_stations(&self.stations, &self.pin)?;
        let last = steps.last().and_then(|s| match &s.motion {
            Motion::Linear { to, .. } => Some(*to),
            Motion::Circle(_) => None,
        });
        let search = self.pin_search(&frame);
        steps.extend(search.first_steps(self, last.as_ref()));
        steps.push(search.down_step(self));
        steps.push(search.up_step(self));
        Some(steps)
    }

    /// A sweep's capture from a forward and a backward pass: blocked and clear positions
    /// averaged over the two passes (where the beam became blocked going one way is where it
    /// became clear coming back), so the latency cancels.
    fn sweep_capture(
        &self,
        recording: &Recording,
        beam: Beam,
        forward: u16,
        back: u16,
        kind: StepKind,
    ) -> Result<SweepCapture, ProcedureError> {
        let position = |index: u16,
                        nth: usize,
                        edge_kind: EdgeKind|
         -> Result<Point3<f64>, ProcedureError> {
            let step = recording
                .steps_of(kind)
                .filter(|r| r.step.tag.index == index)
                .nth(nth)
                .ok_or_else(|| ProcedureError::Setup("a sweep is missing".into()))?;
            let (from, to) = step
                .window()
                .ok_or_else(|| ProcedureError::Setup("a sweep did not run".into()))?;
            let edges =
                crate::signal::debounce(&recording.edges(self.wiring, beam, from, to), DEBOUNCE_S)
                    .edges;
            let edge = edges.iter().find(|e| e.kind == edge_kind).ok_or_else(|| {
                self.never_changed(recording, beam, step)
                    .unwrap_or_else(|| ProcedureError::NoCut {
                        beam,
                        purpose: step.step.purpose.clone(),
                    })
            })?;
            let t = edge_time_s(edge);
            let pose = recording.pose_track(t - 0.05, t + 0.05).at(t, 0.05).ok_or(
                ProcedureError::SampleGap {
                    gap_ms: 50.0,
                    at_s: t,
                },
            )?;
            Ok(Point3::from(pose.translation.vector))
        };
        let pass = |index: u16, nth: usize| -> Result<SweepCapture, ProcedureError> {
            Ok(SweepCapture {
                blocked: position(index, nth, EdgeKind::Blocked)?,
                clear: position(index, nth, EdgeKind::Clear)?,
            })
        };
        // Every forward-and-back pair, averaged.
        let pairs = recording
            .steps_of(kind)
            .filter(|r| r.step.tag.index == back)
            .count()
            .max(1);
        let (mut blocked, mut clear) = (Vector3::zeros(), Vector3::zeros());
        for nth in 0..pairs {
            let capture = SweepCapture::both_ways(&pass(forward, nth)?, &pass(back, nth)?);
            blocked += capture.blocked.coords;
            clear += capture.clear.coords;
        }
        let n = pairs as f64;
        Ok(SweepCapture {
            blocked: Point3::from(blocked / n),
            clear: Point3::from(clear / n),
        })
    }

    fn captures(&self, recording: &Recording) -> Result<[BeamPointCaptures; 4], ProcedureError> {
        let mut out = Vec::with_capacity(4);
        for point in JogPoint::ALL {
            let beam = point.beam();
            let base = Self::step_base(point);
            out.push(BeamPointCaptures {
                lateral: self.sweep_capture(
                    recording,
                    beam,
                    base + LATERAL_FORWARD,
                    base + LATERAL_BACK,
                    StepKind::LateralSweep,
                )?,
                vertical: self.sweep_capture(
                    recording,
                    beam,
                    base + VERTICAL_DOWN,
                    base + VERTICAL_UP,
                    StepKind::VerticalSweep,
                )?,
            });
        }
        Ok([out[0], out[1], out[2], out[3]])
    }

    fn frame(
        &self,
        captures: &[BeamPointCaptures; 4],
    ) -> Result<(BeamPoints, SensorFrame), ProcedureError> {
        let point = |point: JogPoint| {
            captures[point.index()]
                .beam_point()
                .map_err(ProcedureError::geometry(format!("point {point}")))
        };
        let points = BeamPoints {
            a: point(JogPoint::A)?,
            b: point(JogPoint::B)?,
            c: point(JogPoint::C)?,
            d: point(JogPoint::D)?,
        };
        let frame = SensorFrame::from_points(&points)
            .map_err(ProcedureError::geometry("the sensor frame"))?;
        Ok((points, frame))
    }

    /// Where the pin's height search goes at `frame`'s origin.
    fn pin_search(&self, frame: &SensorFrame) -> PinSearch {
        // The pin along the frame's z axis, tip down, reached by the least turn from the
        // attitude of the last point's sweeps: only the pin's axis matters to the search, so
        // the flange keeps the yaw the technician jogged it with instead of taking the frame's
        // (which added the yaw difference to the 90° turn from horizontal, past the guard's
        // 95° limit on some jogs).
        let rotation = pin_pointing(&self.vertical(JogPoint::D), &-frame.z_axis().into_inner());
        let tip = Vector3::new(0.0, 0.0, self.pin.length_mm);
        let at_height = |h: f64| {
            let flange = frame.base_from_sensor * Point3::new(0.0, 0.0, h) - rotation * tip;
            Isometry3::from_parts(Translation3::from(flange.coords), rotation)
        };
        let top = at_height(6.0);
        PinSearch {
            start: at_height(-4.0),
            over: Translation3::from(
                top.translation.vector + frame.z_axis().into_inner() * self.settings.clearance_mm,
            ),
            top,
            rotation,
        }
    }

    /// The pin's height search at the origin: pin vertical, its axis through M.
    fn pin_search_steps(
        &self,
        frame: &SensorFrame,
        recording: &Recording,
    ) -> Result<Option<Vec<Step>>, ProcedureError> {
        let search = self.pin_search(frame);
        let last = |kind| {
            recording
                .steps_of(kind)
                .filter(|r| r.step.tag.index == 100)
                .last()
        };
        let check = |kind, what: &str| -> Result<Option<()>, ProcedureError> {
            match last(kind) {
                None => Ok(None),
                Some(r) if r.stopped_on_condition => Ok(Some(())),
                Some(_) => Err(ProcedureError::Untrustworthy(format!(
                    "the pin's height search: {what}"
                ))),
            }
        };
        if last(StepKind::Reorient).is_none() {
            let from = recording.last().map(|l| l.base_from_flange);
            return Ok(Some(search.first_steps(self, from.as_ref())));
        }
        check(
            StepKind::HeightSearchFast,
            "the pin did not leave the beams",
        )?;
        if check(
            StepKind::HeightSearchDown,
            "lowering the pin did not cut both beams",
        )?
        .is_none()
        {
            return Ok(Some(vec![search.down_step(self)]));
        }
        if check(
            StepKind::HeightSearchUp,
            "raising the pin did not clear both beams",
        )?
        .is_none()
        {
            return Ok(Some(vec![search.up_step(self)]));
        }
        Ok(None)
    }
}

/// The poses of one point's sweeps.
struct PointPoses {
    /// Above the station by the clearance, pin vertical.
    lift: Isometry3<f64>,
    /// Above the lateral sweep's start.
    over_start: Isometry3<f64>,
    lateral_start: Isometry3<f64>,
    lateral_end: Isometry3<f64>,
    /// The flange orientations with the pin vertical and horizontal across the beam.
    vertical: UnitQuaternion<f64>,
    horizontal: UnitQuaternion<f64>,
    /// Horizontal, across the beam.
    across: Vector3<f64>,
    /// The flange heights the vertical sweep runs between, mm.
    top: f64,
    bottom: f64,
}

/// The poses of the pin's height search: pin vertical, its axis through the sensor origin.
struct PinSearch {
    /// The pin's end 4 mm under the beams, and 6 mm above.
    start: Isometry3<f64>,
    top: Isometry3<f64>,
    /// Above the top by the clearance, along the sensor z.
    over: Translation3<f64>,
    rotation: UnitQuaternion<f64>,
}

impl PinSearch {
    /// Up from `from` (where the flange is), over the origin, the pin turned vertical, down
    /// into the crossing and quickly out of it.
    fn first_steps(&self, plan: &CommissioningPlan, from: Option<&Isometry3<f64>>) -> Vec<Step> {
        let lift = from.map(|l| {
            Isometry3::from_parts(
                Translation3::from(
                    l.translation.vector + Vector3::z() * plan.settings.clearance_mm,
                ),
                l.rotation,
            )
        });
        let mut steps = Vec::new();
        if let Some(lift) = lift {
            steps.push(plan.step(
                plan.linear(lift, false),
                None,
                "lift the pin clear of the beams".into(),
                StepKind::Approach,
                100,
            ));
            steps.push(plan.step(
                plan.linear(Isometry3::from_parts(self.over, lift.rotation), false),
                None,
                "over the sensor origin".into(),
                StepKind::Approach,
                100,
            ));
        }
        steps.push(plan.step(
            plan.linear(Isometry3::from_parts(self.over, self.rotation), false),
            None,
            "turn the pin vertical over the origin".into(),
            StepKind::Reorient,
            100,
        ));
        steps.push(plan.step(
            plan.linear(self.start, false),
            None,
            "pin down into the beam crossing".into(),
            StepKind::Approach,
            100,
        ));
        steps.push(Step {
            stop_when: Some(StopWhen::BothClear),
            ..plan.step(
                plan.linear(self.top, false),
                None,
                "raise the pin out of the beams".into(),
                StepKind::HeightSearchFast,
                100,
            )
        });
        steps
    }

    fn down_step(&self, plan: &CommissioningPlan) -> Step {
        plan.step(
            plan.linear(self.start, true),
            Some(StopWhen::BothBlocked),
            "lower the pin slowly into both beams".into(),
            StepKind::HeightSearchDown,
            100,
        )
    }

    fn up_step(&self, plan: &CommissioningPlan) -> Step {
        plan.step(
            plan.linear(self.top, true),
            Some(StopWhen::BothClear),
            "raise the pin slowly out of both beams".into(),
            StepKind::HeightSearchUp,
            100,
        )
    }
}

impl Plan for CommissioningPlan {
    type Output = CommissioningResult;

    fn point_of(&self, tag: super::StepTag) -> Option<JogPoint> {
        JogPoint::ALL.into_iter().find(|&point| {
            (Self::step_base(point)..Self::step_base(point) + 10).contains(&tag.index)
        })
    }

    fn next(&self, recording: &Recording) -> Result<PlanNext<CommissioningResult>, ProcedureError> {
        for point in JogPoint::ALL {
            if let Some(steps) = self.point_steps(point, recording)? {
                return Ok(PlanNext::Steps(steps));
            }
        }
        let captures = self.captures(recording)?;
        let (points, frame) = self.frame(&captures)?;
        if let Some(steps) = self.pin_search_steps(&frame, recording)? {
            return Ok(PlanNext::Steps(steps));
        }
        let poses = detection_poses(recording, self.wiring)?;
        let pin_tip = Point3::new(0.0, 0.0, self.pin.length_mm);
        let perpendicularity = check_perpendicularity(&frame, &self.settings.tolerance)
            .map_err(ProcedureError::geometry("the perpendicularity check"))?;
        Ok(PlanNext::Done(CommissioningResult {
            captures,
            points,
            frame,
            perpendicularity,
            pin_detection_height_mm: detection_heights(&frame, &poses, &pin_tip),
        }))
    }
}

/// The flange orientation nearest `rotation` (the least turn from it) with the pin, on the
/// flange z axis, pointing along `direction` (base frame): `-z` is the pin vertical, tip
/// down; a horizontal direction across a beam is the pin for a vertical sweep.
pub fn pin_pointing(
    rotation: &UnitQuaternion<f64>,
    direction: &Vector3<f64>,
) -> UnitQuaternion<f64> {
    let pin = rotation * Vector3::z_axis();
    crate::geometry::least_turn(&pin, &Unit::new_normalize(*direction)) * rotation
}

/// Captures a sweep while the technician jogs across a beam: the flange position at the
/// first blocked edge and at the following clear edge of one beam.
#[derive(Debug, Clone)]
pub struct EdgeCapture {
    beam: Beam,
    wiring: SensorWiring,
    previous: Option<Sample>,
    blocked: Option<Point3<f64>>,
    clear: Option<Point3<f64>>,
}

impl EdgeCapture {
    pub fn new(beam: Beam, wiring: SensorWiring) -> Self {
        EdgeCapture {
            beam,
            wiring,
            previous: None,
            blocked: None,
            clear: None,
        }
    }

    /// Feeds samples; the position is taken halfway between the samples around each edge.
    pub fn push(&mut self, sample: &Sample) {
        if let Some(previous) = self.previous {
            let was = self.wiring.is_blocked(previous.inputs, self.beam);
            let is = self.wiring.is_blocked(sample.inputs, self.beam);
            let at = || {
                Point3::from(
                    previous
                        .base_from_flange
                        .translation
                        .vector
                        .lerp(&sample.base_from_flange.translation.vector, 0.5),
                )
            };
            if !was && is && self.blocked.is_none() {
                self.blocked = Some(at());
            } else if was && !is && self.blocked.is_some() && self.clear.is_none() {
                self.clear = Some(at());
            }
        }
        self.previous = Some(*sample);
    }

    /// The capture once both edges were seen.
    pub fn capture(&self) -> Option<SweepCapture> {
        Some(SweepCapture {
            blocked: self.blocked?,
            clear: self.clear?,
        })
    }
}
