//! The losses of the recipe: L1 on waypoints, cross-entropy on the command,
//! weighted L1 on the relative pose's translation and rotation, and
//! class-weighted cross-entropy on the BEV cells, the divergence of the
//! reliability scores from each sensor's known health, and class-weighted
//! cross-entropy on the next light's state where the network reads it.

use burn::nn::loss::CrossEntropyLossConfig;
use burn::prelude::*;
use burn::tensor::activation::log_softmax;
use fusenav_core::nav::WAYPOINT_STRIDE;
use fusenav_model::NavOutput;

use crate::batch::TargetTensors;
use crate::config::LossWeights;

pub const LOSS_PARTS: usize = 7;
/// The reliability part's position in [`LOSS_NAMES`].
pub const RELIABILITY_PART: usize = 5;

pub const LOSS_NAMES: [&str; LOSS_PARTS] = [
    "waypoints",
    "command",
    "pose_translation",
    "pose_rotation",
    "bev",
    "reliability",
    "light",
];

/// The weighted sum, and each unweighted part.
pub struct Losses {
    pub total: Tensor<1>,
    pub parts: [Tensor<1>; LOSS_PARTS],
}

pub fn losses(output: &NavOutput, targets: &TargetTensors, weights: &LossWeights) -> Losses {
    let device = output.waypoints.device();
    let (waypoints, weighted_waypoints) = waypoint_l1(
        output.waypoints.clone(),
        targets,
        weights.waypoints_lateral,
        weights.waypoints_speed_change,
    );
    let command = CrossEntropyLossConfig::new()
        .init(&device)
        .forward(output.command_logits.clone(), targets.command.clone());
    let [b, _] = output.relative_pose.dims();
    let pose_error = (output.relative_pose.clone() - targets.relative_pose.clone()).abs();
    let translation = pose_error.clone().slice([0..b, 0..3]).mean();
    let rotation = pose_error.slice([0..b, 3..6]).mean();
    let [_, classes, rows, cols] = output.bev_logits.dims();
    // [B, C, H, W] -> [B * H * W, C], cells in row-major order like the targets.
    let bev_logits = output
        .bev_logits
        .clone()
        .permute([0, 2, 3, 1])
        .reshape([b * rows * cols, classes]);
    let bev = CrossEntropyLossConfig::new()
        .with_weights(Some(weights.bev_class_weights.to_vec()))
        .init(&device)
        .forward(bev_logits, targets.bev.clone());
    let reliability = match &output.reliability_logits {
        Some(logits) => reliability_divergence(
            logits.clone(),
            targets.health.clone(),
            output.reliability.clone().greater_elem(0.0).float(),
        ),
        None => (output.reliability.clone() - targets.health.clone())
            .abs()
            .mean(),
    };
    let light = match &output.light_logits {
        Some(logits) => light_cross_entropy(
            logits.clone(),
            targets.light.clone(),
            targets.light_mask.clone(),
            &weights.light_class_weights,
        ),
        None => Tensor::zeros([1], &device),
    };
    let total = weighted_waypoints * weights.waypoints
        + command.clone() * weights.command
        + translation.clone() * weights.pose_translation
        + rotation.clone() * weights.pose_rotation
        + bev.clone() * weights.bev
        + reliability.clone() * weights.reliability
        + light.clone() * weights.light;
    Losses {
        total,
        parts: [
            waypoints,
            command,
            translation,
            rotation,
            bev,
            reliability,
            light,
        ],
    }
}

/// Cross-entropy of the light head's logits, each class weighted, averaged
/// over the samples of `mask` by their weights (0 where none is labelled).
///
/// # Shapes
/// `logits [B, C]`, `classes [B]`, `mask [B]`, `class_weights` of C -> `[1]`
fn light_cross_entropy(
    logits: Tensor<2>,
    classes: Tensor<1, Int>,
    mask: Tensor<1>,
    class_weights: &[f32],
) -> Tensor<1> {
    let device = logits.device();
    let [b, _] = logits.dims();
    let picked = classes.reshape([b, 1]);
    let log_p = log_softmax(logits, 1)
        .gather(1, picked.clone())
        .reshape([b]);
    let weights =
        Tensor::<1>::from_floats(class_weights, &device).select(0, picked.reshape([b])) * mask;
    -(log_p * weights.clone()).sum() / weights.sum().clamp_min(1e-6)
}

/// The speed change above which a sample weighs no more.
const MAX_SPEED_CHANGE_M_S: f32 = 3.0;
/// The frame period, and the time to the fourth waypoint (over which
/// the controller reads the planned speed).
const FRAME_S: f32 = 0.1;
const PLAN_SPEED_S: f32 = (4 * WAYPOINT_STRIDE) as f32 * FRAME_S;

/// The plain L1 on the waypoints (the reported part, comparable across
/// recipes) and the one the total takes. That one weighs the lateral
/// coordinate by `lateral` (a closed-loop driver's lateral errors become
/// collisions), and each sample by 1 + `speed_change` x the change of
/// speed its plan asks for (m/s, up to [`MAX_SPEED_CHANGE_M_S`]) against
/// the frame's own motion: the frames where the expert starts or stops are
/// few, and a model that copies its present speed misses only them (the
/// inertia of imitation, after keyframe-focused imitation, Wen et al. 2021).
///
/// # Shapes
/// `predicted [B, 10, 2]` -> `([1], [1])`
fn waypoint_l1(
    predicted: Tensor<3>,
    targets: &TargetTensors,
    lateral: f32,
    speed_change: f32,
) -> (Tensor<1>, Tensor<1>) {
    let device = predicted.device();
    let [b, _, _] = predicted.dims();
    let error = (predicted - targets.waypoints.clone()).abs();
    let axis_weights = Tensor::<1>::from_floats([1.0, lateral], &device).reshape([1, 1, 2]);
    let per_sample = (error.clone() * axis_weights)
        .mean_dim(2)
        .mean_dim(1)
        .reshape([b]);
    let speed_now = targets
        .relative_pose
        .clone()
        .slice([0..b, 0..3])
        .powf_scalar(2.0)
        .sum_dim(1)
        .sqrt()
        .reshape([b])
        / FRAME_S;
    let speed_planned = targets
        .waypoints
        .clone()
        .slice([0..b, 3..4, 0..2])
        .powf_scalar(2.0)
        .sum_dim(2)
        .sqrt()
        .reshape([b])
        / PLAN_SPEED_S;
    let sample_weights = (speed_planned - speed_now)
        .abs()
        .clamp_max(MAX_SPEED_CHANGE_M_S)
        * speed_change
        + 1.0;
    let weighted = (per_sample * sample_weights.clone()).sum() / sample_weights.sum();
    (error.mean(), weighted)
}

/// The Bernoulli KL divergence of the scores from the known health, on the
/// logits: an L1 on the scores stops teaching once the sigmoid saturates (the
/// scores stayed at 0.9998 under darkness), this gradient (score - health)
/// does not. Averaged over the sensors present.
///
/// # Shapes
/// `logits [B, 2]`, `health [B, 2]`, `present [B, 2]` -> `[1]`
pub(crate) fn reliability_divergence(
    logits: Tensor<2>,
    health: Tensor<2>,
    present: Tensor<2>,
) -> Tensor<1> {
    // Cross-entropy with logits, in the form that does not overflow.
    let cross_entropy = logits.clone().clamp_min(0.0) - logits.clone() * health.clone()
        + (-logits.abs()).exp().log1p();
    let h = health.clamp(1e-6, 1.0 - 1e-6);
    let entropy = -(h.clone() * h.clone().log() + (-h.clone() + 1.0) * (-h + 1.0).log());
    let divergence = (cross_entropy - entropy) * present.clone();
    divergence.sum() / present.sum().clamp_min(1.0)
}

/// The value of a one-element tensor; NaN if it cannot be read.
pub fn scalar(t: Tensor<1>) -> f32 {
    t.into_data()
        .convert::<f32>()
        .try_into_vec::<f32>()
        .ok()
        .and_then(|v| v.first().copied())
        .unwrap_or(f32::NAN)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::batch::TargetData;

    fn values(t: Tensor<2>) -> Vec<f32> {
        t.into_data().convert::<f32>().try_to_vec::<f32>().unwrap()
    }

    /// A target at a steady `speed` (m/s) whose plan drives `plan_speed`.
    fn target(speed: f32, plan_speed: f32) -> TargetData {
        let step = plan_speed * PLAN_SPEED_S / 4.0;
        TargetData {
            waypoints: std::array::from_fn(|k| [step * (k + 1) as f32, 0.0]),
            command: 0,
            relative_pose: [speed * FRAME_S, 0.0, 0.0, 0.0, 0.0, 0.0],
            bev: vec![0],
            health: [1.0, 1.0],
            light: None,
        }
    }

    #[test]
    fn the_waypoint_loss_weighs_lateral_errors_and_speed_changes() {
        let device = Device::default();
        // Sample 0 cruises at 5 m/s; sample 1 stands where its plan asks
        // for 2 m/s (a start at green). Each prediction is off by 1 m forward
        // at every waypoint, sample 0's also by 2 m to the left.
        let targets = TargetTensors::new(&[target(5.0, 5.0), target(0.0, 2.0)], &device);
        let mut offsets = vec![0.0f32; 40];
        for k in 0..10 {
            offsets[2 * k] = 1.0;
            offsets[2 * k + 1] = 2.0;
            offsets[20 + 2 * k] = 1.0;
        }
        let predicted = targets.waypoints.clone()
            + Tensor::<3>::from_data(TensorData::new(offsets, [2, 10, 2]), &device);
        let loss = |lateral, speed_change| {
            let (plain, weighted) = waypoint_l1(predicted.clone(), &targets, lateral, speed_change);
            (scalar(plain), scalar(weighted))
        };
        // Per element: (1 + 2 + 1 + 0) / 4.
        let (plain, weighted) = loss(1.0, 0.0);
        assert!((plain - 1.0).abs() < 1e-5 && (weighted - plain).abs() < 1e-5);
        // Lateral x3: sample 0 (1 + 6) / 2, sample 1 1 / 2; the plain part unchanged.
        let (plain, weighted) = loss(3.0, 0.0);
        assert!((plain - 1.0).abs() < 1e-5);
        assert!((weighted - (3.5 + 0.5) / 2.0).abs() < 1e-5, "{weighted}");
        // Speed change 0.5 per m/s: sample 1 (2 m/s asked from rest) weighs 2.
        let (_, weighted) = loss(1.0, 0.5);
        assert!(
            (weighted - (1.5 + 2.0 * 0.5) / 3.0).abs() < 1e-5,
            "{weighted}"
        );
    }

    #[test]
    fn the_light_loss_weighs_classes_and_skips_unlabelled_frames() {
        let device = Device::default();
        // Two frames read uniformly over the 4 classes, one sure of red.
        let logits = Tensor::<2>::from_data(
            TensorData::new(
                vec![
                    0.0f32, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, -9.0, -9.0, -9.0, 9.0,
                ],
                [3, 4],
            ),
            &device,
        );
        let classes = Tensor::<1, Int>::from_data(TensorData::new(vec![2i64, 1, 3], [3]), &device);
        let weights = [1.0, 1.0, 2.0, 1.0];
        let loss = |mask: [f32; 3]| {
            let mask = Tensor::<1>::from_data(TensorData::new(mask.to_vec(), [3]), &device);
            scalar(light_cross_entropy(
                logits.clone(),
                classes.clone(),
                mask,
                &weights,
            ))
        };
        let uniform = 4.0f32.ln();
        // Amber weighs 2, green and red 1: (2 ln 4 + ln 4 + ~0) / 4.
        let want = (2.0 * uniform + uniform) / 4.0;
        assert!(
            (loss([1.0, 1.0, 1.0]) - want).abs() < 1e-4,
            "{}",
            loss([1.0; 3])
        );
        assert!((loss([0.0, 1.0, 0.0]) - uniform).abs() < 1e-4);
        assert_eq!(loss([0.0, 0.0, 0.0]), 0.0);
    }

    #[test]
    fn the_reliability_divergence_teaches_a_saturated_score() {
        let device = Device::default();
        let tensor =
            |v: [f32; 4]| Tensor::<2>::from_data(TensorData::new(v.to_vec(), [2, 2]), &device);
        // Sample 0: the camera's logit saturated at 9 (score 0.9999) where its
        // health is 0.46; the LiDAR healthy. Sample 1: the camera missing.
        let health = tensor([0.46, 1.0, 0.0, 1.0]);
        let present = tensor([1.0, 1.0, 0.0, 1.0]);
        let logits = tensor([9.0, 9.0, -3.0, 9.0]).autodiff().require_grad();
        let loss = reliability_divergence(logits.clone(), health.clone(), present.clone());
        let grad = values(logits.grad(&loss.backward()).unwrap());
        let sigmoid_9 = 1.0 / (1.0 + (-9.0f32).exp());
        // d/dx = (score - health) / sensors present, 0 where absent.
        for (g, want) in grad.iter().zip([
            (sigmoid_9 - 0.46) / 3.0,
            (sigmoid_9 - 1.0) / 3.0,
            0.0,
            (sigmoid_9 - 1.0) / 3.0,
        ]) {
            assert!((g - want).abs() < 1e-5, "{grad:?}");
        }
        // A score equal to the health costs nothing, where it is not saturated too.
        let logit_of = |h: f32| (h / (1.0 - h)).ln();
        let exact = tensor([logit_of(0.46), logit_of(0.82), -3.0, logit_of(0.999)]);
        let health = tensor([0.46, 0.82, 0.0, 0.999]);
        assert!(scalar(reliability_divergence(exact, health, present)).abs() < 1e-5);
    }
}
