//! Tool calibration (docs/method.md 3.1 to 3.5): circles in the beam plane at two heights and in
//! both directions, then a height search for the tip; both estimators computed, one applied.
//!
//! Three kinds share one plan. `Reference` and `Full` start with a wide search circle that
//! finds the tool wherever a bent tool put it, re-centre, and measure with small circles.
//! `Check` measures with two small circles around where the current TCF says the tool is,
//! and adds the circles of the other direction when the tool is out of tolerance (a
//! recalibration from data already taken), or falls back to `Full` when it is not found.

pub(super) mod analysis;
mod circles;
mod height_search;
mod result;
mod settings;

pub use self::result::{CalibrationResult, CircleSummary, EstimateSummary, TcpUncertainty};
pub use self::settings::{CalibrationKind, CalibrationSettings, Estimator, ToolGuess};

use nalgebra::{Isometry3, Point3, Translation3, Unit, UnitQuaternion, Vector3};

use crate::geometry::{Direction, PlanePoint, PoseFitStart, SensorFrame, ToolAxis, Twist};
use crate::robot::Motion;
use crate::signal::SensorWiring;

use self::analysis::{
    CircleData, all_circles, detection_poses, paper_midpoint_axis, pose_axis, timing_axis,
};
use self::circles::{CircleSpec, PlannedCircle, linear, plan_circle};
use self::result::mean_half_width;
use super::{Plan, PlanNext, ProcedureError, Recording, Step, StepKind, StepTag, StopWhen};

/// Everything the calibration plan is decided from.
#[derive(Debug, Clone, PartialEq)]
pub struct CalibrationPlan {
    pub kind: CalibrationKind,
    pub frame: SensorFrame,
    pub wiring: SensorWiring,
    pub guess: ToolGuess,
    /// The reference tool frame: the deviation is measured against it and its twist is kept.
    pub reference: Option<Isometry3<f64>>,
    /// Height above the beam plane at which each beam switches for this tool's tip, mm
    /// (from the reference calibration, or the pin's at commissioning).
    pub tip_detection_height_mm: [f64; 2],
    pub settings: CalibrationSettings,
}

// Circle roles (the step tag index of a circle).
const SEARCH: u16 = 0; // + retry number
const FINE_LOW: u16 = 10;
const PREDICTED_HIGH: u16 = 20;
const FINE_HIGH: u16 = 30;
const CHECK_LOW: u16 = 40;
const CHECK_HIGH: u16 = 41;
const CHECK_LOW_BACK: u16 = 42;
const CHECK_HIGH_BACK: u16 = 43;
const REFINE_LOW: u16 = 50;
const REFINE_HIGH: u16 = 51;

impl CalibrationPlan {
    /// The sensor frame the measurements are read in: as commissioned, or taken as square
    /// when the oblique correction is off (`settings.oblique_correction`). The motions are
    /// always planned in the commissioned frame.
    pub fn analysis_frame(&self) -> SensorFrame {
        if self.settings.oblique_correction {
            self.frame
        } else {
            self.frame.taken_as_square()
        }
    }

    /// The flange orientation during the circles: the guessed tool axis down the sensor z
    /// axis, the flange x axis as near the sensor x axis as that allows.
    pub fn circle_orientation(&self) -> UnitQuaternion<f64> {
        let down = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI);
        let base = self.frame.base_from_sensor.rotation * down;
        let tool_z = base * (self.guess.flange_from_tool.rotation * Vector3::z_axis());
        let turn = crate::geometry::least_turn(&tool_z, &-self.frame.z_axis());
        turn * base
    }

    fn tip_guess(&self) -> Point3<f64> {
        Point3::from(self.guess.flange_from_tool.translation.vector)
    }

    #[allow(clippy::too_many_arguments)]
    fn spec(
        &self,
        height_mm: f64,
        crossing: PlanePoint,
        radius_mm: f64,
        direction: Direction,
        offset_mm: f64,
        speed_mm_s: f64,
        min_turns: f64,
    ) -> CircleSpec {
        CircleSpec {
            height_mm,
            crossing,
            radius_mm,
            direction,
            reach_mm: self.guess.half_width_mm + offset_mm,
            speed_mm_s,
            accel_mm_s2: self.settings.circle_accel_mm_s2,
            min_turns,
        }
    }

    fn high_height(&self) -> f64 {
        self.settings.first_height_mm + self.settings.height_step_mm
    }

    /// The circle for a role, given what the circles so far measured.
    fn circle_for(&self, role: u16, done: &[CircleData]) -> Option<CircleSpec> {
        let s = &self.settings;
        let origin = PlanePoint {
            x_mm: 0.0,
            y_mm: 0.0,
        };
        let low = s.first_height_mm;
        let high = self.high_height();
        // Re-centre on where an earlier circle found the tool crossing.
        // Re-centre on where an earlier circle found the tool: the planned crossing moved by
        // minus the measured one puts the tool's crossing on the origin.
        let recentred = |from_role: u16| -> Option<PlanePoint> {
            let matches = |c: &&CircleData| {
                c.role == from_role
                    || (from_role == SEARCH && c.role < FINE_LOW)
                    || (from_role == PREDICTED_HIGH
                        && (PREDICTED_HIGH..FINE_HIGH).contains(&c.role))
            };
            let circle = done
                .iter()
                .rev()
                .filter(matches)
                .find(|c| c.reading.is_ok())?;
            let reading = circle.reading.as_ref().ok()?;
            let measured = analysis::measured_crossing(&self.analysis_frame(), reading)?;
            let planned = self.planned_crossing_of(circle);
            Some(PlanePoint {
                x_mm: planned.x_mm - measured.x_mm,
                y_mm: planned.y_mm - measured.y_mm,
            })
        };
        let hw = self.guess.half_width_mm;
        let (fine, locate, check) = (s.fine_speed_mm_s, s.locate_speed_mm_s, s.check_speed_mm_s);
        let turns = s.fine_min_turns;
        Some(match role {
            r if r < FINE_LOW => {
                let radius = s.search_radius_mm * 1.8f64.powi(r as i32);
                self.spec(
                    low,
                    origin,
                    radius,
                    Direction::Ccw,
                    radius - hw - 1.0,
                    locate,
                    0.0,
                )
            }
            FINE_LOW => self.spec(
                low,
                recentred(SEARCH)?,
                s.fine_radius_mm,
                Direction::Cw,
                0.5,
                fine,
                turns,
            ),
            r if (PREDICTED_HIGH..FINE_HIGH).contains(&r) => {
                let radius = s.predicted_radius_mm * 1.6f64.powi((r - PREDICTED_HIGH) as i32);
                self.spec(
                    high,
                    recentred(FINE_LOW)?,
                    radius,
                    Direction::Ccw,
                    radius - hw - 1.0,
                    locate,
                    0.0,
                )
            }
            FINE_HIGH => self.spec(
                high,
                recentred(PREDICTED_HIGH)?,
                s.fine_radius_mm,
                Direction::Cw,
                0.5,
                fine,
                turns,
            ),
            CHECK_LOW => self.spec(
                low,
                origin,
                s.fine_radius_mm,
                Direction::Ccw,
                0.6,
                check,
                0.0,
            ),
            CHECK_HIGH => self.spec(
                high,
                origin,
                s.fine_radius_mm,
                Direction::Cw,
                0.6,
                check,
                0.0,
            ),
            CHECK_LOW_BACK => self.spec(
                low,
                recentred(CHECK_LOW)?,
                s.fine_radius_mm,
                Direction::Cw,
                0.5,
                fine,
                turns,
            ),
            CHECK_HIGH_BACK => self.spec(
                high,
                recentred(CHECK_HIGH)?,
                s.fine_radius_mm,
                Direction::Ccw,
                0.5,
                fine,
                turns,
            ),
            REFINE_LOW => self.spec(
                low,
                recentred(FINE_LOW)?,
                s.fine_radius_mm,
                Direction::Ccw,
                0.5,
                fine,
                turns,
            ),
            REFINE_HIGH => self.spec(
                high,
                recentred(FINE_HIGH)?,
                s.fine_radius_mm,
                Direction::Ccw,
                0.5,
                fine,
                turns,
            ),
            _ => return None,
        })
    }

    /// Where the guessed tool axis crossed the plane with the flange at a circle's centre,
    /// sensor coordinates: the crossing the circle was planned for.
    fn planned_crossing_of(&self, circle: &CircleData) -> PlanePoint {
        let tip_base = circle.base_from_flange_at_centre * self.tip_guess();
        let tip_sensor = self.frame.base_from_sensor.inverse() * tip_base;
        PlanePoint {
            x_mm: tip_sensor.x,
            y_mm: tip_sensor.y,
        }
    }

    /// Whether a circle that could not be read is followed by another try (wider, or the
    /// full recalibration after a check): then a failure is no reason to stop yet.
    fn has_retry(&self, role: u16) -> bool {
        let retries = self.settings.search_retries;
        (role < FINE_LOW && role < SEARCH + retries)
            || ((PREDICTED_HIGH..FINE_HIGH).contains(&role) && role < PREDICTED_HIGH + retries)
            || role == CHECK_LOW
            || role == CHECK_HIGH
    }

    /// Which circle roles this kind runs, in order, given the results so far; `Err` when the
    /// search has failed for good.
    fn roles(&self, done: &[CircleData], refine: bool) -> Result<Vec<u16>, ProcedureError> {
        let ok = |role: u16| done.iter().any(|c| c.role == role && c.reading.is_ok());
        let tried = |role: u16| done.iter().any(|c| c.role == role);
        let full_from_search = |roles: &mut Vec<u16>| -> Result<(), ProcedureError> {
            let mut found = false;
            for retry in 0..=self.settings.search_retries {
                roles.push(SEARCH + retry);
                if ok(SEARCH + retry) {
                    found = true;
                    break;
                }
                if !tried(SEARCH + retry) {
                    return Ok(());
                }
            }
            if !found {
                let last = done.iter().rev().find(|c| c.role < FINE_LOW);
                return Err(search_failure(last));
            }
            roles.push(FINE_LOW);
            let mut found_high = false;
            for retry in 0..=self.settings.search_retries {
                roles.push(PREDICTED_HIGH + retry);
                if ok(PREDICTED_HIGH + retry) {
                    found_high = true;
                    break;
                }
                if !tried(PREDICTED_HIGH + retry) {
                    return Ok(());
                }
            }
            if !found_high {
                let last = done
                    .iter()
                    .rev()
                    .find(|c| (PREDICTED_HIGH..FINE_HIGH).contains(&c.role));
                return Err(search_failure(last));
            }
            roles.push(FINE_HIGH);
            if refine {
                // High first: it is where the last base circle ran, and the low one ends
                // near the height search.
                roles.extend([REFINE_HIGH, REFINE_LOW]);
            }
            Ok(())
        };
        let mut roles = Vec::new();
        match self.kind {
            CalibrationKind::Reference | CalibrationKind::Full => full_from_search(&mut roles)?,
            CalibrationKind::Check => {
                roles.extend([CHECK_LOW, CHECK_HIGH]);
                let check_failed =
                    (tried(CHECK_LOW) && !ok(CHECK_LOW)) || (tried(CHECK_HIGH) && !ok(CHECK_HIGH));
                if check_failed {
                    full_from_search(&mut roles)?;
                }
            }
        }
        Ok(roles)
    }

    /// Steps that bring the flange to a circle's start and run it.
    fn circle_steps(
        &self,
        role: u16,
        planned: &PlannedCircle,
        from: Option<&Isometry3<f64>>,
    ) -> Vec<Step> {
        let s = &self.settings;
        let mut steps = Vec::new();
        let start = planned.base_from_flange_at_start;
        let far = from.is_none_or(|pose| {
            let sensor_from_base = self.frame.base_from_sensor.inverse();
            let a = sensor_from_base * Point3::from(pose.translation.vector);
            let b = sensor_from_base * Point3::from(start.translation.vector);
            (a.z - b.z).abs() > 30.0
                || (a.xy() - b.xy()).norm() > 20.0
                || pose.rotation.angle_to(&start.rotation) > 0.01
        });
        // The beams must read clear with the tool above the sensor (a dirty lens or something
        // in a beam otherwise); at a circle's start only when the circle is small enough that
        // its start is clear of both beams whatever the offset.
        let clear_at_start = circles::cut_half_angle(&planned.spec) < 40f64.to_radians();
        if far {
            // Come from above: first over the start point with the tip clear of the plane.
            let lift = self.frame.z_axis().into_inner() * (s.first_height_mm + 15.0);
            let above = Isometry3::from_parts(
                Translation3::from(start.translation.vector + lift),
                start.rotation,
            );
            steps.push(Step {
                motion: linear(above, s.transfer_speed_mm_s, s.transfer_accel_mm_s2),
                stop_when: None,
                require_beams_clear: false,
                purpose: "approach the sensor from above".into(),
                tag: StepTag {
                    kind: StepKind::Approach,
                    index: role,
                },
            });
        }
        steps.push(Step {
            motion: linear(start, s.transfer_speed_mm_s, s.transfer_accel_mm_s2),
            stop_when: None,
            require_beams_clear: far,
            purpose: format!("move to the start of circle {}", role_name(role)),
            tag: StepTag {
                kind: StepKind::Approach,
                index: role,
            },
        });
        // A locating circle is planned for the worst offset; it ends as soon as it has the
        // three cuts of each beam after its ramp that reading it needs.
        let locating = role < FINE_LOW || (PREDICTED_HIGH..FINE_HIGH).contains(&role);
        let stop_when = locating.then(|| StopWhen::CutsEach {
            cuts: 3,
            after_ms: circles::cuts_count_after_ms(&planned.motion),
        });
        steps.push(Step {
            motion: Motion::Circle(planned.motion),
            stop_when,
            require_beams_clear: clear_at_start,
            purpose: format!(
                "circle {} (R {:.1} mm, {}, {:.1} turns)",
                role_name(role),
                planned.motion.radius_mm,
                match planned.motion.direction {
                    Direction::Ccw => "counter-clockwise",
                    Direction::Cw => "clockwise",
                },
                planned.motion.turns
            ),
            tag: StepTag {
                kind: StepKind::Circle,
                index: role,
            },
        });
        steps
    }

    /// The measured axis of the applied estimator (falling back to the other), from circles.
    fn estimates(&self, recording: &Recording, circles: &[CircleData]) -> Estimates {
        let timing = timing_axis(&self.analysis_frame(), circles);
        let start = match &timing {
            Ok(axis) => PoseFitStart {
                axis: *axis,
                half_width_mm: mean_half_width(circles).unwrap_or(self.guess.half_width_mm),
                latency_s: 0.0,
            },
            Err(_) => PoseFitStart {
                axis: self.guess_axis(),
                half_width_mm: self.guess.half_width_mm,
                latency_s: 0.0,
            },
        };
        let pose = pose_axis(&self.analysis_frame(), recording, circles, &start);
        Estimates { timing, pose }
    }

    /// The timing estimator alone on a recording's circles (for benchmarks and comparisons).
    pub fn timing_estimate(&self, recording: &Recording) -> Result<ToolAxis, ProcedureError> {
        let circles = all_circles(
            recording,
            self.wiring,
            &self.analysis_frame(),
            &self.circle_orientation(),
        );
        timing_axis(&self.analysis_frame(), &circles)
    }

    /// The paper's own timing method on a recording's circles (cut midpoints, the circles
    /// of a height with equal weight), the tip from the same height search: the baseline the
    /// benchmark compares both estimators with.
    pub fn paper_midpoint_estimate(
        &self,
        recording: &Recording,
    ) -> Result<Isometry3<f64>, ProcedureError> {
        let circles = all_circles(
            recording,
            self.wiring,
            &self.analysis_frame(),
            &self.circle_orientation(),
        );
        let axis = paper_midpoint_axis(&self.analysis_frame(), &circles)?;
        let poses = detection_poses(recording, self.wiring)?;
        self.tool_frame_on(&axis, &poses, self.detection_heights_for(&poses))
    }

    /// The pose least squares alone on a recording's circles, from the guessed axis.
    pub fn pose_estimate(
        &self,
        recording: &Recording,
    ) -> Result<crate::geometry::PoseFit, ProcedureError> {
        let circles = all_circles(
            recording,
            self.wiring,
            &self.analysis_frame(),
            &self.circle_orientation(),
        );
        let start = PoseFitStart {
            axis: timing_axis(&self.analysis_frame(), &circles)
                .unwrap_or_else(|_| self.guess_axis()),
            half_width_mm: mean_half_width(&circles).unwrap_or(self.guess.half_width_mm),
            latency_s: 0.0,
        };
        pose_axis(&self.analysis_frame(), recording, &circles, &start)
    }

    fn guess_axis(&self) -> ToolAxis {
        ToolAxis {
            point_in_flange: self.tip_guess(),
            direction_in_flange: Unit::new_normalize(
                self.guess.flange_from_tool.rotation * Vector3::z(),
            ),
        }
    }

    fn applied_axis(&self, estimates: &Estimates) -> Result<ToolAxis, ProcedureError> {
        let pose = estimates.pose.as_ref().map(|fit| fit.axis);
        let timing = estimates.timing.as_ref().copied();
        match self.settings.estimator {
            Estimator::PoseLsq => pose.or_else(|e| timing.map_err(|_| e.clone())),
            Estimator::Timing => timing.or_else(|e| pose.map_err(|_| e.clone())),
        }
    }

    fn reference_frame(&self) -> Isometry3<f64> {
        self.reference.unwrap_or(self.guess.flange_from_tool)
    }

    fn twist(&self) -> Twist {
        Twist::KeepReference(self.reference_frame().rotation)
    }
}

struct Estimates {
    timing: Result<ToolAxis, ProcedureError>,
    pose: Result<crate::geometry::PoseFit, ProcedureError>,
}

/// A short name of a circle role, for progress lists and messages.
pub fn role_name(role: u16) -> String {
    match role {
        r if r < FINE_LOW => {
            if r == 0 {
                "search".into()
            } else {
                format!("search (wider, try {})", r + 1)
            }
        }
        FINE_LOW => "low, re-centred".into(),
        PREDICTED_HIGH => "high".into(),
        r if (PREDICTED_HIGH..FINE_HIGH).contains(&r) => {
            format!("high (wider, try {})", r - PREDICTED_HIGH + 1)
        }
        FINE_HIGH => "high, re-centred".into(),
        CHECK_LOW => "check low".into(),
        CHECK_HIGH => "check high".into(),
        CHECK_LOW_BACK => "check low, reverse".into(),
        CHECK_HIGH_BACK => "check high, reverse".into(),
        REFINE_LOW => "low, again".into(),
        REFINE_HIGH => "high, again".into(),
        other => format!("#{other}"),
    }
}

fn search_failure(last: Option<&CircleData>) -> ProcedureError {
    match last.map(|c| &c.reading) {
        Some(Err(crate::geometry::GeometryError::TooFewCuts { beam, cuts: 0, .. })) => {
            ProcedureError::NoCut {
                beam: *beam,
                purpose: "the search circles".into(),
            }
        }
        Some(Err(error)) => ProcedureError::Geometry {
            what: "the search circles could not locate the tool".into(),
            source: error.clone(),
        },
        _ => ProcedureError::Untrustworthy("the search circles did not run".into()),
    }
}

impl Plan for CalibrationPlan {
    type Output = CalibrationResult;

    fn next(&self, recording: &Recording) -> Result<PlanNext<CalibrationResult>, ProcedureError> {
        let rotation = self.circle_orientation();
        let circles = all_circles(recording, self.wiring, &self.analysis_frame(), &rotation);
        for circle in &circles {
            // A circle spoilt by chatter that debouncing could not tame: say so, rather
            // than blame the circle's size or place.
            if circle.reading.is_err() && !self.has_retry(circle.role) {
                let beam = if circle.chatter_bursts[0] >= circle.chatter_bursts[1] {
                    crate::geometry::Beam::X
                } else {
                    crate::geometry::Beam::Y
                };
                let bursts = circle.chatter_bursts[beam.index()];
                if bursts > 2 {
                    return Err(ProcedureError::Chatter {
                        beam,
                        bursts,
                        purpose: format!("circle {}", role_name(circle.role)),
                    });
                }
            }
        }
        // Noisier cells than expected get two more fine circles (once), decided from the
        // pose fit's uncertainty over the base circles.
        let refine = circles
            .iter()
            .any(|c| c.role == REFINE_LOW || c.role == REFINE_HIGH)
            || {
                let base_done = self.kind != CalibrationKind::Check
                    && circles.iter().any(|c| c.role == FINE_HIGH);
                base_done
                    && self.estimates(recording, &circles).pose.is_ok_and(|fit| {
                        fit.uncertainty.axis_position_mm > self.settings.refine_above_sigma_mm
                    })
            };
        let mut roles = self.roles(&circles, refine)?;
        let fell_back = self.kind == CalibrationKind::Check && roles.iter().any(|&r| r < FINE_LOW);
        // A check whose tool is out of tolerance measures the other direction too.
        let searched = recording
            .steps_of(StepKind::HeightSearchUp)
            .filter(|s| s.stopped_on_condition)
            .count();
        let mut recalibrated = false;
        if self.kind == CalibrationKind::Check && !fell_back && searched > 0 && circles.len() >= 2 {
            // The check's own verdict, once; out of tolerance or not trustworthy enough to
            // say, it measures the other direction too and recalibrates from all circles.
            let back_tried = circles
                .iter()
                .any(|c| c.role == CHECK_LOW_BACK || c.role == CHECK_HIGH_BACK);
            if !back_tried
                && let Ok(preliminary) = self.result(recording, &circles, false, false)
                && preliminary.within_tolerance
            {
                return Ok(PlanNext::Done(preliminary));
            }
            roles.extend([CHECK_LOW_BACK, CHECK_HIGH_BACK]);
            recalibrated = true;
        }
        let from = recording.last().map(|s| s.base_from_flange);
        for &role in &roles {
            if circles.iter().any(|c| c.role == role) {
                continue;
            }
            let Some(spec) = self.circle_for(role, &circles) else {
                return Err(ProcedureError::Untrustworthy(format!(
                    "circle {} cannot be placed: an earlier circle gave no centre",
                    role_name(role)
                )));
            };
            let planned = plan_circle(&self.frame, &rotation, &self.tip_guess(), &spec);
            // The first circle of a run always comes from above the sensor, where the beams
            // must read clear.
            let first = circles.is_empty();
            return Ok(PlanNext::Steps(self.circle_steps(
                role,
                &planned,
                if first { None } else { from.as_ref() },
            )));
        }
        // All circles done. A check's extra circles reuse its height search; otherwise search.
        if !recalibrated {
            let estimates = self.estimates(recording, &circles);
            let axis = self.applied_axis(&estimates)?;
            let Some(from) = from else {
                return Ok(PlanNext::Steps(Vec::new()));
            };
            if let Some(steps) = self.height_search_next(recording, &axis, &from)? {
                return Ok(PlanNext::Steps(steps));
            }
        }
        Ok(PlanNext::Done(self.result(
            recording,
            &circles,
            recalibrated,
            fell_back,
        )?))
    }
}

/// The first circles a plan will run, for a preview before anything moves (later circles
/// depend on what these measure): the very motions the run sends, told by the guessed tool
/// point, which is the point the live plot follows. (Told by the flange they were drawn up
/// to `tool length × tan(tilt)` away, 6 mm for a TCF tilted 2° on a 180 mm tool.)
pub fn preview_circles(plan: &CalibrationPlan) -> Vec<Motion> {
    let rotation = plan.circle_orientation();
    let roles: &[u16] = match plan.kind {
        CalibrationKind::Check => &[CHECK_LOW, CHECK_HIGH],
        _ => &[SEARCH],
    };
    let tip = plan.tip_guess();
    roles
        .iter()
        .filter_map(|&role| plan.circle_for(role, &[]))
        .map(|spec| {
            let planned = plan_circle(&plan.frame, &rotation, &tip, &spec);
            Motion::Circle(
                planned
                    .motion
                    .with_pivot(tip.coords, &planned.base_from_flange_at_centre.rotation),
            )
        })
        .collect()
}
