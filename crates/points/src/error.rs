#[derive(Debug, thiserror::Error, PartialEq)]
pub enum PointsError {
    #[error("range crop {min}..{max} m is empty or negative")]
    RangeCrop { min: f32, max: f32 },
    #[error("the point budget is 0")]
    EmptyBudget,
    #[error(
        "set-abstraction level {level}: {centres} centres of a set of {previous}, {neighbours} neighbours, \
         radius {radius_m} m (need 1..=previous centres, at least one neighbour, a positive radius)"
    )]
    Level {
        level: usize,
        centres: usize,
        previous: usize,
        neighbours: usize,
        radius_m: f32,
    },
}
