//! The scenarios of docs/metrics.md and the paper's Fig. 3, from the
//! generator's per-frame tags.

use fusenav_core::driving::DriverStyle;
use fusenav_core::nav::{Waypoints, HORIZON, WAYPOINT_STRIDE};
use fusenav_kitti::sidecar::{DriveReason, ExpertRecord, FrameRecord, Light, Traffic, Weather};
use fusenav_kitti::times::ASSUMED_RATE_HZ;
use serde::Serialize;

/// Frames with at least this many moving objects within 40 m count as a
/// dynamic-obstacle scenario even in normal traffic.
pub const DYNAMIC_NEARBY_MIN: usize = 8;

/// One adverse condition of the robustness index, or the reference.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Scenario {
    /// Day, clear weather, normal traffic: the reference of the ratios.
    Normal,
    Night,
    Dusk,
    Fog,
    Rain,
    Snow,
    DenseTraffic,
}

impl Scenario {
    /// The adverse conditions, each a term of the robustness index.
    pub const ADVERSE: [Scenario; 6] = [
        Scenario::Night,
        Scenario::Dusk,
        Scenario::Fog,
        Scenario::Rain,
        Scenario::Snow,
        Scenario::DenseTraffic,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Scenario::Normal => "normal",
            Scenario::Night => "night",
            Scenario::Dusk => "dusk/dawn",
            Scenario::Fog => "fog",
            Scenario::Rain => "rain",
            Scenario::Snow => "snow",
            Scenario::DenseTraffic => "dense traffic",
        }
    }

    /// Whether a frame with these tags belongs to the scenario (a foggy
    /// night belongs to both fog and night).
    pub fn holds(self, tags: &FrameRecord) -> bool {
        match self {
            Scenario::Normal => {
                tags.light == Light::Day
                    && tags.weather == Weather::Clear
                    && tags.traffic == Traffic::Normal
            }
            Scenario::Night => tags.light == Light::Night,
            Scenario::Dusk => tags.light == Light::Dusk,
            Scenario::Fog => tags.weather == Weather::Fog,
            Scenario::Rain => tags.weather == Weather::Rain,
            Scenario::Snow => tags.weather == Weather::Snow,
            Scenario::DenseTraffic => tags.traffic == Traffic::Dense,
        }
    }
}

/// The four groups of the paper's scenario analysis (Fig. 3).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum PaperScenario {
    NormalRoads,
    DynamicObstacles,
    AdverseWeather,
    LightVariation,
}

impl PaperScenario {
    pub const ALL: [PaperScenario; 4] = [
        PaperScenario::NormalRoads,
        PaperScenario::DynamicObstacles,
        PaperScenario::AdverseWeather,
        PaperScenario::LightVariation,
    ];

    pub fn name(self) -> &'static str {
        match self {
            PaperScenario::NormalRoads => "normal roads",
            PaperScenario::DynamicObstacles => "dynamic obstacles",
            PaperScenario::AdverseWeather => "adverse weather",
            PaperScenario::LightVariation => "light variation",
        }
    }

    pub fn holds(self, tags: &FrameRecord) -> bool {
        let dynamic = tags.traffic == Traffic::Dense || tags.dynamic_nearby >= DYNAMIC_NEARBY_MIN;
        match self {
            PaperScenario::NormalRoads => Scenario::Normal.holds(tags) && !dynamic,
            PaperScenario::DynamicObstacles => dynamic,
            PaperScenario::AdverseWeather => tags.weather != Weather::Clear,
            PaperScenario::LightVariation => tags.light != Light::Day,
        }
    }
}

/// A causal frame's speed change over the waypoints' horizon (SPEC §7).
pub const CAUSAL_SPEED_CHANGE_MPS: f32 = 1.0;

/// Whether a frame is causal (SPEC §7): the expert's speed over the next
/// 2 s changes by more than 1 m/s, for a reason other than free driving.
/// Its speed at the horizon is the last waypoint step's. None without the
/// expert's label.
pub fn is_causal(tags: &FrameRecord, waypoints_true: &Waypoints) -> Option<bool> {
    let expert = tags.expert.as_ref()?;
    let [.., before, last] = waypoints_true;
    let step_s = WAYPOINT_STRIDE as f32 / ASSUMED_RATE_HZ as f32;
    let final_speed = (last[0] - before[0]).hypot(last[1] - before[1]) / step_s;
    Some(
        expert.reason != DriveReason::Free
            && (final_speed - expert.speed_mps).abs() > CAUSAL_SPEED_CHANGE_MPS,
    )
}

/// A decided-by-sign frame's gap between the posted limit and the expert's
/// speed.
pub const SIGN_SPEED_GAP_MPS: f32 = 1.0;

/// Whether a speed sign decides the frame: the next sign, reached within the
/// waypoints' horizon at the expert's speed (or braked for within it, at the
/// comfortable deceleration), posts a limit more than
/// [`SIGN_SPEED_GAP_MPS`] from that speed: what only the camera reads. None
/// without the expert's label.
pub fn is_sign_decided(tags: &FrameRecord) -> Option<bool> {
    let expert = tags.expert.as_ref()?;
    let horizon_s = HORIZON as f32 / ASSUMED_RATE_HZ as f32;
    let comfort_decel = DriverStyle::default().comfort_decel;
    let v = expert.speed_mps;
    Some(expert.speed_sign.is_some_and(|(limit, gap)| {
        let braking = (v * v - limit * limit).max(0.0) / (2.0 * comfort_decel);
        (limit - v).abs() > SIGN_SPEED_GAP_MPS && gap < v * horizon_s + braking
    }))
}

/// A light that changes ahead counts within this distance of the ego's
/// front.
pub const LIGHT_CHANGE_M: f32 = 60.0;

/// Whether the light ahead of the frame labelled `now` (within
/// [`LIGHT_CHANGE_M`]) shows another state in one of the `later` labels
/// (the next frames, in order; the caller stops them at the waypoints'
/// [`HORIZON`]) before the ego passes it: a decision only the camera sees.
pub fn light_changes<'a>(
    now: &ExpertRecord,
    later: impl IntoIterator<Item = &'a ExpertRecord>,
) -> bool {
    let Some((state, mut distance)) = now.light.filter(|l| l.1 < LIGHT_CHANGE_M) else {
        return false;
    };
    for record in later {
        match record.light {
            // The same light, nearer or as near.
            Some((later, d)) if d <= distance + 0.5 => {
                if later != state {
                    return true;
                }
                distance = d;
            }
            // Passed, or out of the labels.
            _ => return false,
        }
    }
    false
}

#[cfg(test)]
mod tests {
    use super::*;
    use fusenav_kitti::sidecar::ExpertRecord;

    fn tags(reason: DriveReason, speed_mps: f32) -> FrameRecord {
        FrameRecord {
            index: 0,
            light: Light::Day,
            weather: Weather::Clear,
            severity: 0,
            traffic: Traffic::Normal,
            dynamic_nearby: 0,
            objects: Vec::new(),
            expert: Some(ExpertRecord {
                reason,
                speed_mps,
                road_speed_mps: 10.0,
                road_speed_ahead_mps: Vec::new(),
                light: None,
                speed_sign: None,
                lead: None,
                stop_m: None,
                plan: None,
            }),
            swerving: false,
        }
    }

    /// Waypoints 0.2 s apart at `final_mps` over the last step.
    fn ending_at(final_mps: f32) -> Waypoints {
        std::array::from_fn(|k| {
            [
                if k == 9 {
                    8.0 + 0.2 * final_mps
                } else {
                    k as f32
                },
                0.0,
            ]
        })
    }

    #[test]
    fn a_frame_is_causal_when_its_speed_changes_for_a_cause() {
        let slowing = ending_at(6.0);
        assert_eq!(
            is_causal(&tags(DriveReason::RedLight, 8.0), &slowing),
            Some(true)
        );
        assert_eq!(
            is_causal(&tags(DriveReason::RedLight, 6.5), &slowing),
            Some(false)
        );
        // Speeding up to the limit has no cause in the scene.
        assert_eq!(
            is_causal(&tags(DriveReason::Free, 3.0), &slowing),
            Some(false)
        );
        let unlabelled = FrameRecord {
            expert: None,
            ..tags(DriveReason::Free, 0.0)
        };
        assert_eq!(is_causal(&unlabelled, &slowing), None);
    }

    #[test]
    fn a_light_changes_ahead_only_while_the_ego_nears_the_same_one() {
        use fusenav_kitti::sidecar::LightState::{Amber, Green, Red};
        let at = |state, distance_m| ExpertRecord {
            light: Some((state, distance_m)),
            ..tags(DriveReason::Free, 10.0).expert.unwrap()
        };
        let free = tags(DriveReason::Free, 10.0).expert.unwrap();
        let approach = [at(Green, 39.0), at(Green, 38.0), at(Amber, 37.0)];
        assert!(light_changes(&at(Green, 40.0), &approach));
        // Standing at the line, the light turns green.
        assert!(light_changes(
            &at(Red, 2.0),
            &[at(Red, 2.0), at(Green, 2.0)]
        ));
        // Too far to count, no change, or another light after the first
        // was passed.
        assert!(!light_changes(&at(Green, 70.0), &approach));
        assert!(!light_changes(&at(Green, 40.0), &approach[..2]));
        assert!(!light_changes(
            &at(Green, 1.0),
            &[free.clone(), at(Red, 55.0)]
        ));
        assert!(!light_changes(&at(Green, 1.0), &[at(Red, 55.0)]));
        assert!(!light_changes(&free, &approach));
    }
}
