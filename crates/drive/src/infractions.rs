//! Infractions, detected from the world's state at each step, and the
//! CARLA leaderboard's penalty for each.

use fusenav_kitti::sidecar::ObjectClass;
use serde::Serialize;

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Infraction {
    CollisionPedestrian,
    CollisionVehicle,
    CollisionStatic,
    RedLight,
    /// The ego left the route by more than the deviation limit: the route ends.
    RouteDeviation,
    /// No progress for the blocking time: the route ends.
    Blocked,
    /// The route's time ran out.
    Timeout,
}

impl Infraction {
    pub const ALL: [Infraction; 7] = [
        Infraction::CollisionPedestrian,
        Infraction::CollisionVehicle,
        Infraction::CollisionStatic,
        Infraction::RedLight,
        Infraction::RouteDeviation,
        Infraction::Blocked,
        Infraction::Timeout,
    ];

    /// The leaderboard's multiplicative penalty per event (route deviation,
    /// blocking and timeouts end the route: their cost is the completion lost).
    pub fn penalty(self) -> f64 {
        match self {
            Infraction::CollisionPedestrian => 0.50,
            Infraction::CollisionVehicle => 0.60,
            Infraction::CollisionStatic => 0.65,
            Infraction::RedLight => 0.70,
            Infraction::RouteDeviation | Infraction::Blocked | Infraction::Timeout => 1.0,
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Infraction::CollisionPedestrian => "collision_pedestrian",
            Infraction::CollisionVehicle => "collision_vehicle",
            Infraction::CollisionStatic => "collision_static",
            Infraction::RedLight => "red_light",
            Infraction::RouteDeviation => "route_deviation",
            Infraction::Blocked => "blocked",
            Infraction::Timeout => "timeout",
        }
    }

    pub fn is_collision(self) -> bool {
        matches!(
            self,
            Infraction::CollisionPedestrian
                | Infraction::CollisionVehicle
                | Infraction::CollisionStatic
        )
    }

    /// A collision with an agent of `class` (a cyclist's bicycle is a
    /// vehicle, as in CARLA).
    pub fn collision_with(class: ObjectClass) -> Self {
        match class {
            ObjectClass::Pedestrian => Infraction::CollisionPedestrian,
            ObjectClass::Car | ObjectClass::Cyclist => Infraction::CollisionVehicle,
        }
    }
}

/// One infraction: when, where along the route, and with what.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Event {
    pub kind: Infraction,
    pub step: usize,
    pub time_s: f32,
    pub route_m: f32,
    /// The object hit, for collisions.
    pub object: Option<u32>,
    /// What was hit and where, for collisions.
    pub contact: Option<Contact>,
    /// The ego's speed.
    pub speed_m_s: f32,
    /// How long the light had been red, for a red light run: near 0 for
    /// one entered at the end of amber, seconds for one not stopped for.
    pub red_for_s: Option<f32>,
}

/// A collision's other party at the first contact.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Contact {
    /// `car`, `cyclist`, `pedestrian`, or `static` (parked cars).
    pub class: &'static str,
    /// Its centre in the ego's frame (x forward, y left), metres: ahead,
    /// beside or behind, and on which side.
    pub at: [f32; 2],
}

/// The product of the events' penalties.
pub fn penalty(events: &[Event]) -> f64 {
    events.iter().map(|e| e.kind.penalty()).product()
}
