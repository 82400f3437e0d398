//! The scenarios of docs/metrics.md and the paper's Fig. 3, from the
//! generator's per-frame tags.

use fusenav_kitti::sidecar::{FrameRecord, Light, Traffic, Weather};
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
