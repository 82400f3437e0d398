"""PyTorch twin of fusenav's streaming step, for a CPU speed comparison.

What it is: the `FusionNet::step` path of the **full** variant at the
default config (`crates/model/src/`), batch 1, one new frame, rebuilt layer
by layer in PyTorch with the same sizes, the same order of operations and
the same kinds of op: the residual image CNN with eval-mode batch norms and
its pre-norm Transformer encoder layer, the two set-abstraction levels
(gathers of the ball-query neighbourhoods, shared MLP, attention pooling),
the projection of points into the image and the bilinear sampling of every
image level there (four corner gathers), the reliability MLPs, the
attention fusion over modalities for the points, the 16 x 16 BEV cells
(index_add scatter of the first level's features) and the global vector,
the temporal module (change extractor, LSTM cell, attention over the
pooled BEV tokens) and the decision head (motion-prior embedding, trunk MLP,
the 10-step autoregressive GRU waypoint decoder, command / pose heads, the
BEV decoder). The weights are random and the inputs random tensors of the
shapes `fusenav-points` produces (4096 points, levels of 512 and 128
centres with 16 neighbours, 11 geometry features, a KITTI-like projection
so that most points land in the 416 x 128 image): the timing does not
depend on the values.

Run: `python bench/torch_twin.py` (from the repository root; any working
directory does). It prints the parameter count, asserts that it equals the
Rust model's 429,743, times the step with 2 threads under
`torch.inference_mode()` (20 warm-up runs, then `--runs`, default 200) and
prints a JSON line last:
`{"torch_ms_median": ..., "torch_ms_p90": ..., "parameters": ..., "torch_version": ...}`.
`bench/compare.sh` runs it next to `fusenav model summary --variant full`.

On a machine loaded by other work, PyTorch's OpenMP threads busy-wait at
their barriers and lose whole time slices: with 2 threads on a 2-core box
busy with a training run, the median went from 17 ms to 80 ms and the p90
to 1.2 s. `OMP_WAIT_POLICY=PASSIVE python bench/torch_twin.py` (the
variable must be set before torch loads) avoids that; the JSON line says
which policy was in effect. On an idle machine leave it unset.

PyTorch is installed only for this benchmark, by hand (e.g. in a venv:
`pip install torch numpy`); it is never a dependency of the project or of
its CI.

`--train-step` times an optimiser step of the training recipe instead
(`fusenav model train-step` is fusenav's side; `crates/model/src/model.rs`
`FusionNet::forward`, `crates/train/src/`): a batch of `--batch` samples
(16) of 4 frames, the current frame encoded with gradients and the three
history frames without (layers in training mode), the LSTM over the
window and the attention over its tokens, the head, the losses (L1
waypoints, cross-entropy command, L1 pose translation and rotation,
class-weighted cross-entropy BEV, L1 reliability towards the health) with
the recipe's weights, backward, each parameter's gradient clipped to norm
10 (burn's `GradientClippingConfig::Norm` clips tensor by tensor) and Adam
with weight decay 1e-4. The batch repeats one random frame as fusenav's
repeats one real window. JSON last: `{"torch_train_ms_median": ...,
"torch_train_samples_per_s": ..., ...}`. `--consecutive 4` makes the batch runs of 4
consecutive samples whose windows share frames, as the campaign's configs train: each frame is
encoded once (the T - 1 before each run without gradients, the current ones with), as
`NavBatch::sharing_frames` does.

Not replicated exactly (none of it changes the sizes or the work done in a
way that matters for the timing):
- The parameter count: burn's `num_params` counts a batch norm's running
  mean and variance (they are `RunningState`s, 944 values here); PyTorch
  keeps them as buffers. The twin's count is its parameters plus those two
  buffers of every BatchNorm2d (`num_batches_tracked` left out); its
  trainable parameters alone are 427,199.
- The LSTM and GRU are `nn.LSTMCell` / `nn.GRUCell` (the same equations,
  PyTorch's "reset after" GRU like burn's default); burn runs one small
  matmul per gate and per input / hidden side, PyTorch fuses the gates into
  two matmuls.
- The Transformer encoder layer is `nn.TransformerEncoderLayer`
  (norm_first, GELU, dropout inactive) and the temporal attention is
  `nn.MultiheadAttention`: under inference mode PyTorch may take its fused
  fast paths (a fused encoder-layer kernel, scaled-dot-product attention)
  where burn does explicit matmul / softmax / matmul. Pass
  `--no-fastpath` to turn the MHA fast path off.
- The inputs: random values where `fusenav model summary` uses a real
  KITTI frame (the same shapes, so the same amount of work; the gathers
  read random rather than spatially coherent rows, and no motion prior as
  there).
- The ground points under the BEV cells are a constant built once (burn
  builds the 256 x 3 tensor from host data on every call).
- By default the step starts a new stream (no state), which is what
  `fusenav model summary` times (`StreamState::default()`): one frame of
  history, zero LSTM state. `--carry-state` times a step with a full window
  of history instead (4 frames of tokens in the temporal attention).
"""

import argparse
import json
import math
import os
import statistics
import time

import torch
import torch.nn.functional as F
from torch import nn
from torch.utils.flop_counter import FlopCounterMode

# --- sizes (crates/model/src/*.rs, crates/points/src/*.rs) -------------------
IMAGE_HEIGHT, IMAGE_WIDTH = 128, 416
LEVEL_STRIDES = [4, 8, 16]
STEM_CHANNELS = 16
LEVEL_CHANNELS = [24, 48, 64]
FEATURE_DIM = 64
TRANSFORMER_HEADS, TRANSFORMER_FF = 2, 128
POINT_BUDGET = 4096
CENTRES = [512, 128]
NEIGHBOURS = 16
SA_WIDTHS = [(32, 64), (64, 128)]
POINT_FEATURES = 4  # x / 40, y / 40, z / 4, reflectance
GEOMETRY_FEATURES = 11  # ego offset 3, local offset 3, distance, normal 3, curvature
IMAGE_QUALITY_FEATURES, LIDAR_QUALITY_FEATURES = 4, 7
RELIABILITY_HIDDEN = 32
FUSION_DIM = 64
BEV_FEATURE_CELLS = 16
BEV_GRID_CELLS, BEV_X_MIN_M, BEV_Y_MIN_M, BEV_CELL_M = 64, 0.0, -24.0, 0.75
GROUND_Z_M = -1.73
TEMPORAL_HIDDEN, TEMPORAL_HEADS, TEMPORAL_STEPS = 64, 2, 4
TOKENS_SIDE = BEV_FEATURE_CELLS // 2
HEAD_HIDDEN, BEV_CHANNELS = 128, 32
WAYPOINTS, COMMANDS, POSE_DOF, BEV_CLASSES = 10, 4, 6, 3
# The prior and the seven changes of motion before it (motion_history = 8).
PRIOR_FEATURES, PRIOR_EMBEDDING = 56, 32
GOAL_SCALE_M = 30.0
WAYPOINT_STEP_M, WAYPOINT_CORRECTION_M, POSE_CORRECTION = 2.0, 0.5, 0.1
PRIOR_TRANSLATION_M, PRIOR_ROTATION_RAD = 2.0, 0.05
MASKED_LOGIT = -1e4
SCORE_FLOOR = 1e-6
MIN_DEPTH_M = 0.1

RUST_PARAMETERS = 429_743  # `fusenav model summary --variant full`: total


# --- blocks.rs ---------------------------------------------------------------
class ConvNorm(nn.Module):
    """Convolution, "same" padding, no bias, then batch norm."""

    def __init__(self, cin, cout, kernel=3, stride=1):
        super().__init__()
        self.conv = nn.Conv2d(cin, cout, kernel, stride, padding=kernel // 2, bias=False)
        self.norm = nn.BatchNorm2d(cout)

    def forward(self, x):
        return self.norm(self.conv(x))


class ResidualBlock(nn.Module):
    def __init__(self, cin, cout, stride=1):
        super().__init__()
        self.first = ConvNorm(cin, cout, stride=stride)
        self.second = ConvNorm(cout, cout)
        reshapes = stride != 1 or cin != cout
        self.shortcut = ConvNorm(cin, cout, kernel=1, stride=stride) if reshapes else None

    def forward(self, x):
        skip = self.shortcut(x) if self.shortcut is not None else x
        y = self.second(F.relu(self.first(x)))
        return F.relu(y + skip)


class Mlp(nn.Module):
    """Linear layers on the last dimension, ReLU between (and after the last)."""

    def __init__(self, widths, relu_last=True):
        super().__init__()
        self.layers = nn.ModuleList(nn.Linear(a, b) for a, b in zip(widths, widths[1:]))
        self.relu_last = relu_last

    def forward(self, x):
        shape = x.shape
        rows = x.reshape(-1, shape[-1])  # one matmul over the flattened rows
        last = len(self.layers) - 1
        for i, layer in enumerate(self.layers):
            rows = layer(rows)
            if i < last or self.relu_last:
                rows = F.relu(rows)
        return rows.reshape(*shape[:-1], rows.shape[-1])


def linear_rows(layer, x):
    shape = x.shape
    return layer(x.reshape(-1, shape[-1])).reshape(*shape[:-1], layer.out_features)


# --- image_branch.rs -----------------------------------------------------------
class ImageTransformer(nn.Module):
    def __init__(self, channels):
        super().__init__()
        self.input = nn.Conv2d(channels, FEATURE_DIM, 1)
        tokens = (IMAGE_HEIGHT // 16) * (IMAGE_WIDTH // 16)
        self.position = nn.Parameter(torch.randn(1, tokens, FEATURE_DIM) * 0.02)
        layer = nn.TransformerEncoderLayer(
            FEATURE_DIM,
            TRANSFORMER_HEADS,
            TRANSFORMER_FF,
            dropout=0.1,
            activation="gelu",
            layer_norm_eps=1e-5,
            batch_first=True,
            norm_first=True,
        )
        self.encoder = nn.TransformerEncoder(layer, num_layers=1, enable_nested_tensor=False)

    def forward(self, deepest):
        x = self.input(deepest)
        n, d, h, w = x.shape
        tokens = x.reshape(n, d, h * w).transpose(1, 2) + self.position  # [N, h*w, D]
        out = self.encoder(tokens)
        return out.transpose(1, 2).reshape(n, d, h, w)


class ImageBranch(nn.Module):
    def __init__(self):
        super().__init__()
        self.stem = ConvNorm(3, STEM_CHANNELS, stride=2)
        stages, cin = [], STEM_CHANNELS
        for c in LEVEL_CHANNELS:
            stages.append(ResidualBlock(cin, c, stride=2))
            cin = c
        self.stages = nn.ModuleList(stages)
        self.laterals = nn.ModuleList(nn.Conv2d(c, FEATURE_DIM, 1) for c in LEVEL_CHANNELS)
        self.transformer = ImageTransformer(LEVEL_CHANNELS[2])
        self.level_logits = nn.Parameter(torch.zeros(len(LEVEL_STRIDES) + 1))

    def forward(self, images):
        x = F.relu(self.stem(images))  # [N, 16, 64, 208]
        levels = []
        for stage, lateral in zip(self.stages, self.laterals):
            x = stage(x)
            levels.append(lateral(x))
        levels.append(self.transformer(x))
        strides = LEVEL_STRIDES + [16]
        level_weights = torch.softmax(self.level_logits, 0)
        global_ = None
        for i, level in enumerate(levels):
            n, d, h, w = level.shape
            pooled = level.reshape(n, d, h * w).mean(2) * level_weights[i : i + 1].unsqueeze(0)
            global_ = pooled if global_ is None else global_ + pooled
        return {"levels": levels, "strides": strides, "weights": level_weights, "global": global_}


# --- point_branch.rs -----------------------------------------------------------
class SetAbstraction(nn.Module):
    def __init__(self, channels, hidden, out):
        super().__init__()
        self.mlp = Mlp([GEOMETRY_FEATURES + channels, hidden, out])
        self.spatial = nn.Linear(GEOMETRY_FEATURES, 1)
        self.query = nn.Linear(out, out)

    def forward(self, previous, level):
        f, p, c = previous.shape
        _, m, k = level["neighbour_mask"].shape
        offsets = torch.arange(f).reshape(f, 1) * p
        rows = (level["neighbour_index"] + offsets).reshape(f * m * k)
        grouped = previous.reshape(f * p, c).index_select(0, rows).reshape(f, m, k, c)
        geometry = level["geometry"][..., :GEOMETRY_FEATURES]
        h = self.mlp(torch.cat([geometry, grouped], 3))  # [F, M, K, C_out]
        valid = level["neighbour_mask"] > 0.5
        pooled = self.attend(h, geometry, valid)
        return pooled * level["centre_mask"].unsqueeze(2)

    def attend(self, h, geometry, valid):
        f, m, k, c = h.shape
        spatial = linear_rows(self.spatial, geometry).reshape(f, m, k)
        centre = linear_rows(self.query, h[:, :, 0:1, :])  # [F, M, 1, C]
        similarity = (h * centre).sum(3).reshape(f, m, k) / math.sqrt(c)
        logits = (spatial + similarity).masked_fill(~valid, MASKED_LOGIT)
        weights = torch.softmax(logits, 2).unsqueeze(3)  # [F, M, K, 1]
        return (h * weights).sum(2)


class PointBranch(nn.Module):
    def __init__(self):
        super().__init__()
        levels, channels = [], POINT_FEATURES
        for hidden, out in SA_WIDTHS:
            levels.append(SetAbstraction(channels, hidden, out))
            channels = out
        self.levels = nn.ModuleList(levels)

    def forward(self, frames):
        features, levels = frames["points"], []
        for level, tensors in zip(self.levels, frames["levels"]):
            features = level(features, tensors)
            levels.append(features)
        mask = frames["levels"][-1]["centre_mask"]
        count = mask.sum(1, keepdim=True).clamp_min(1.0)  # [F, 1]
        global_ = (features * mask.unsqueeze(2)).sum(1) / count
        return {"levels": levels, "global": global_}


# --- sampling.rs -------------------------------------------------------------------
def project_points(xyz, pixel_from_velo):
    f, p, _ = xyz.shape
    homogeneous = torch.cat([xyz, torch.ones(f, p, 1)], 2)
    pixels = homogeneous.matmul(pixel_from_velo.transpose(1, 2))  # [F, P, 3]
    depth = pixels[:, :, 2]
    in_front = depth >= MIN_DEPTH_M
    depth = depth.clamp_min(MIN_DEPTH_M)
    u = pixels[:, :, 0] / depth
    v = pixels[:, :, 1] / depth
    inside = (
        in_front
        & (u >= -0.5)
        & (u < IMAGE_WIDTH - 0.5)
        & (v >= -0.5)
        & (v < IMAGE_HEIGHT - 0.5)
    ).float()
    return u, v, inside


def bilinear_sample(feature_map, u, v, stride):
    """Four corner rows gathered with index_select, border cells repeated."""
    f, c, h, w = feature_map.shape
    p = u.shape[1]
    x = ((u + 0.5) / stride - 0.5).clamp(0.0, w - 1)
    y = ((v + 0.5) / stride - 0.5).clamp(0.0, h - 1)
    x0, y0 = x.floor(), y.floor()
    wx, wy = x - x0, y - y0
    x1, y1 = (x0 + 1.0).clamp_max(w - 1), (y0 + 1.0).clamp_max(h - 1)
    rows = feature_map.reshape(f, c, h * w).transpose(1, 2).reshape(f * h * w, c)
    frame_offset = torch.arange(f).reshape(f, 1) * (h * w)

    def corner(xi, yi):
        index = (yi * w + xi).long() + frame_offset
        return rows.index_select(0, index.reshape(f * p)).reshape(f, p, c)

    one_x, one_y = 1.0 - wx, 1.0 - wy
    return (
        corner(x0, y0) * (one_x * one_y).unsqueeze(2)
        + corner(x1, y0) * (wx * one_y).unsqueeze(2)
        + corner(x0, y1) * (one_x * wy).unsqueeze(2)
        + corner(x1, y1) * (wx * wy).unsqueeze(2)
    )


def sample_image_features(image, xyz, pixel_from_velo, image_present):
    u, v, inside = project_points(xyz, pixel_from_velo)
    mask = inside * image_present.unsqueeze(1)
    features = None
    for i, (level, stride) in enumerate(zip(image["levels"], image["strides"])):
        weight = image["weights"][i : i + 1].reshape(1, 1, 1)
        sampled = bilinear_sample(level, u, v, stride) * weight
        features = sampled if features is None else features + sampled
    return features * mask.unsqueeze(2), mask


# --- bev_cells.rs ------------------------------------------------------------------
def ground_cells(frames):
    """[F, 256, 3]: the road under the centre of each BEV feature cell."""
    n = BEV_FEATURE_CELLS
    cell_m = BEV_CELL_M * BEV_GRID_CELLS / n
    xyz = []
    for c in range(n * n):
        row, col = c // n, c % n
        x = BEV_X_MIN_M + ((n - 1 - row) + 0.5) * cell_m
        y = BEV_Y_MIN_M + ((n - 1 - col) + 0.5) * cell_m
        xyz.append([x, y, GROUND_Z_M])
    return torch.tensor(xyz, dtype=torch.float32).unsqueeze(0).repeat(frames, 1, 1)


def scatter_to_cells(features, xyz, mask):
    """Mean of point features per BEV feature cell (an index_add scatter)."""
    f, m, c = features.shape
    n = BEV_FEATURE_CELLS
    cell_m = BEV_CELL_M * BEV_GRID_CELLS / n
    cells = n * n
    slots = cells + 1  # one spare slot per frame for the points outside the grid
    x, y = xyz[:, :, 0], xyz[:, :, 1]
    from_near = ((x - BEV_X_MIN_M) / cell_m).floor()
    from_right = ((y - BEV_Y_MIN_M) / cell_m).floor()
    inside = (
        (mask > 0.5)
        & (from_near >= 0.0)
        & (from_near < n)
        & (from_right >= 0.0)
        & (from_right < n)
    )
    cell = ((n - 1.0 - from_near) * n + (n - 1.0 - from_right)).masked_fill(~inside, float(cells))
    offsets = torch.arange(f).reshape(f, 1) * slots
    index = (cell.long() + offsets).reshape(f * m)
    sums = torch.zeros(f * slots, c).index_add(0, index, features.reshape(f * m, c))
    counts = torch.zeros(f * slots, 1).index_add(0, index, inside.float().reshape(f * m, 1))
    sums = sums.reshape(f, slots, c)[:, :cells]
    counts = counts.reshape(f, slots, 1)[:, :cells]
    occupied = (counts > 0.5).float().reshape(f, cells)
    return sums / counts.clamp_min(1.0), occupied


# --- reliability.rs, fusion.rs ------------------------------------------------------
class ModalityReliability(nn.Module):
    def __init__(self, quality, learned):
        super().__init__()
        self.mlp = Mlp([quality + learned, RELIABILITY_HIDDEN, 1], relu_last=False)

    def forward(self, quality, learned, present):
        logit = self.mlp(torch.cat([quality, learned], 1)).reshape(quality.shape[0])
        return torch.sigmoid(logit) * present


class CrossModalFusion(nn.Module):
    def __init__(self):
        super().__init__()
        point_first, point_last = SA_WIDTHS[0][1], SA_WIDTHS[-1][1]
        self.image_to_shared = nn.Linear(FEATURE_DIM, FUSION_DIM)
        self.points_to_shared = nn.Linear(point_last, FUSION_DIM)
        self.bev_points_to_shared = nn.Linear(point_first, FUSION_DIM)
        self.camera_reliability = ModalityReliability(IMAGE_QUALITY_FEATURES, FEATURE_DIM)
        self.lidar_reliability = ModalityReliability(LIDAR_QUALITY_FEATURES, point_last)
        self.camera_attention = nn.Linear(FUSION_DIM, 1)
        self.lidar_attention = nn.Linear(FUSION_DIM, 1)
        self.register_buffer("ground", ground_cells(1), persistent=False)

    def forward(self, image, points, frames):
        f = frames["images"].shape[0]
        camera_present, lidar_present = frames["image_present"], frames["lidar_present"]
        presence = torch.stack([camera_present, lidar_present], 1)  # noqa: F841 (as burn builds it)
        reliability = torch.stack(
            [
                self.camera_reliability(frames["image_quality"], image["global"], camera_present),
                self.lidar_reliability(frames["lidar_quality"], points["global"], lidar_present),
            ],
            1,
        )
        frame_logits = (reliability + SCORE_FLOOR).log()  # [F, 2]
        fusion_weights = torch.softmax(frame_logits, 1)

        def shared(layer, x):
            return F.relu(linear_rows(layer, x))

        first, last = frames["levels"][0], frames["levels"][-1]
        sampled, mask = sample_image_features(
            image, last["centre_xyz"], frames["pixel_from_velo"], camera_present
        )
        camera_points = (shared(self.image_to_shared, sampled), mask)
        lidar_points = (shared(self.points_to_shared, points["levels"][-1]), last["centre_mask"])
        point_features = self.aggregate(camera_points, lidar_points, frame_logits)

        ground = self.ground if f == 1 else self.ground.repeat(f, 1, 1)
        sampled, mask = sample_image_features(
            image, ground, frames["pixel_from_velo"], camera_present
        )
        camera_cells = (shared(self.image_to_shared, sampled), mask)
        mean, mask = scatter_to_cells(
            points["levels"][0], first["centre_xyz"], first["centre_mask"]
        )
        lidar_cells = (shared(self.bev_points_to_shared, mean), mask)
        cells = self.aggregate(camera_cells, lidar_cells, frame_logits)
        d = cells.shape[2]
        bev = cells.reshape(f, BEV_FEATURE_CELLS, BEV_FEATURE_CELLS, d).permute(0, 3, 1, 2)

        camera_global = (
            shared(self.image_to_shared, image["global"].unsqueeze(1)),
            camera_present.unsqueeze(1),
        )
        lidar_global = (
            shared(self.points_to_shared, points["global"].unsqueeze(1)),
            lidar_present.unsqueeze(1),
        )
        global_ = self.aggregate(camera_global, lidar_global, frame_logits).squeeze(1)
        return {
            "point_features": point_features,
            "bev": bev,
            "global": global_,
            "reliability": reliability,
            "fusion_weights": fusion_weights,
        }

    def aggregate(self, camera, lidar, frame_logits):
        """Per element, softmax attention over the two modalities."""
        (camera_features, camera_mask), (lidar_features, lidar_mask) = camera, lidar
        f, n, _ = camera_features.shape

        def logit(features, mask, scorer, column):
            prior = frame_logits[:, column : column + 1]  # [F, 1]
            return (linear_rows(scorer, features).reshape(f, n) + prior).masked_fill(
                mask < 0.5, MASKED_LOGIT
            )

        logits = torch.stack(
            [
                logit(camera_features, camera_mask, self.camera_attention, 0),
                logit(lidar_features, lidar_mask, self.lidar_attention, 1),
            ],
            2,
        )
        weights = torch.softmax(logits, 2)  # [F, N, 2]
        return (
            camera_features * camera_mask.unsqueeze(2) * weights[:, :, 0:1]
            + lidar_features * lidar_mask.unsqueeze(2) * weights[:, :, 1:2]
        )


# --- temporal.rs -----------------------------------------------------------------
class TemporalModule(nn.Module):
    def __init__(self, dim):
        super().__init__()
        self.change = nn.Linear(2 * dim, dim)
        self.lstm = nn.LSTMCell(2 * dim, TEMPORAL_HIDDEN)
        self.age_embedding = nn.Parameter(torch.randn(TEMPORAL_STEPS, dim) * 0.02)
        self.position_embedding = nn.Parameter(torch.randn(TOKENS_SIDE * TOKENS_SIDE, dim) * 0.02)
        self.query = nn.Linear(TEMPORAL_HIDDEN, dim)
        self.attention = nn.MultiheadAttention(dim, TEMPORAL_HEADS, dropout=0.0, batch_first=True)
        self.output = nn.Linear(TEMPORAL_HIDDEN + dim, dim)

    def tokens(self, bev):
        """[F, D, 16, 16] -> [F, 64, D]"""
        pooled = F.avg_pool2d(bev, 2, 2)
        f, d, h, w = pooled.shape
        return pooled.reshape(f, d, h * w).transpose(1, 2) + self.position_embedding.unsqueeze(0)

    def step(self, global_, tokens, state):
        if state is None:
            lstm, previous, history = None, global_, []
        else:
            lstm, previous, history = state["lstm"], state["previous_global"], list(state["history"])
        # [g_t, change(g_t - g_{t-1}, g_t)]
        change = F.relu(self.change(torch.cat([global_ - previous, global_], 1)))
        hidden, cell = self.lstm(torch.cat([global_, change], 1), lstm)
        history.append(tokens)
        context = self.attend(hidden, history)
        if len(history) >= TEMPORAL_STEPS:
            history.pop(0)
        return context, {"lstm": (hidden, cell), "previous_global": global_, "history": history}

    def window(self, globals_, tokens):
        """The batched form over a window: globals [B, T, D], tokens [B, T, N, D]."""
        lstm, previous = None, globals_[:, 0]
        for t in range(globals_.shape[1]):
            global_ = globals_[:, t]
            change = F.relu(self.change(torch.cat([global_ - previous, global_], 1)))
            lstm = self.lstm(torch.cat([global_, change], 1), lstm)
            previous = global_
        history = [tokens[:, t] for t in range(tokens.shape[1])]
        return self.attend(lstm[0], history)

    def attend(self, hidden, history):
        count = len(history)
        tagged = [
            tokens + self.age_embedding[count - 1 - i : count - i].unsqueeze(0)
            for i, tokens in enumerate(history)
        ]
        keys = torch.cat(tagged, 1)  # [B, T * N, D]
        query = self.query(hidden).unsqueeze(1)  # [B, 1, D]
        attended, _ = self.attention(query, keys, keys, need_weights=False)
        return F.relu(self.output(torch.cat([hidden, attended.squeeze(1)], 1)))


# --- head.rs ---------------------------------------------------------------------
class WaypointDecoder(nn.Module):
    def __init__(self, hidden):
        super().__init__()
        self.gru = nn.GRUCell(4, hidden)
        self.step = nn.Linear(hidden, 2)

    def forward(self, features, goal):
        state = features
        position = torch.zeros(features.shape[0], 2)
        steps = []
        for _ in range(WAYPOINTS):
            state = self.gru(torch.cat([position, goal], 1), state)
            step = self.step(state)
            position = position + step
            steps.append(step)
        return torch.stack(steps, 1)  # [B, 10, 2]


class BevDecoder(nn.Module):
    def __init__(self, cin, channels):
        super().__init__()
        self.reduce = ConvNorm(cin, channels, kernel=1)
        self.refine = ConvNorm(channels, channels // 2)
        self.classify = nn.Conv2d(channels // 2, BEV_CLASSES, 3, padding=1)

    def forward(self, bev):
        half, full = BEV_GRID_CELLS // 2, BEV_GRID_CELLS
        x = F.interpolate(F.relu(self.reduce(bev)), size=(half, half), mode="nearest")
        x = F.interpolate(F.relu(self.refine(x)), size=(full, full), mode="nearest")
        return self.classify(x)  # [B, 3, 64, 64]


class DecisionHead(nn.Module):
    def __init__(self, dim, context_dim):
        super().__init__()
        self.prior = nn.Linear(PRIOR_FEATURES, PRIOR_EMBEDDING)
        self.trunk = Mlp([dim + context_dim + 2 + PRIOR_EMBEDDING, HEAD_HIDDEN, HEAD_HIDDEN])
        self.waypoints = WaypointDecoder(HEAD_HIDDEN)
        self.command = nn.Linear(HEAD_HIDDEN, COMMANDS)
        self.pose = nn.Linear(HEAD_HIDDEN, POSE_DOF)
        self.bev_context = nn.Linear(HEAD_HIDDEN, dim)
        self.bev_decoder = BevDecoder(dim, BEV_CHANNELS)

    def forward(self, fused, context, goal, prior, bev):
        b = fused.shape[0]
        goal = goal / GOAL_SCALE_M
        motion, present = prior["motion"], prior["present"]
        features = torch.cat(
            [
                motion[:, 0:3] / PRIOR_TRANSLATION_M,
                motion[:, 3:6] / PRIOR_ROTATION_RAD,
                present,
                prior["changes"],
            ],
            1,
        )
        inputs = [fused, context, goal, F.relu(self.prior(features))]
        trunk = self.trunk(torch.cat(inputs, 1))  # [B, hidden]
        steps = self.waypoints(trunk, goal)
        d = bev.shape[1]
        context_map = self.bev_context(trunk).reshape(b, d, 1, 1)
        scale = present.reshape(b, 1, 1) * (WAYPOINT_CORRECTION_M - WAYPOINT_STEP_M) + WAYPOINT_STEP_M
        pose_scale = present * (POSE_CORRECTION - 1.0) + 1.0
        return {
            "waypoints": prior["waypoints"] + (steps * scale).cumsum(1),
            "command_logits": self.command(trunk),
            "relative_pose": motion + self.pose(trunk) * pose_scale,
            "bev_logits": self.bev_decoder(bev + context_map),
        }


# --- model.rs -----------------------------------------------------------------------
class FusionNet(nn.Module):
    def __init__(self):
        super().__init__()
        self.image = ImageBranch()
        self.points = PointBranch()
        self.fusion = CrossModalFusion()
        self.temporal = TemporalModule(FUSION_DIM)
        self.head = DecisionHead(FUSION_DIM, FUSION_DIM)

    def step(self, frames, goal, prior, state=None):
        image = self.image(frames["images"])
        points = self.points(frames)
        fused = self.fusion(image, points, frames)
        tokens = self.temporal.tokens(fused["bev"])
        context, temporal = self.temporal.step(fused["global"], tokens, state)
        head = self.head(fused["global"], context, goal, prior, fused["bev"])
        return (head, fused["reliability"], fused["fusion_weights"]), temporal


    def encode(self, frames):
        image = self.image(frames["images"])
        points = self.points(frames)
        return self.fusion(image, points, frames)

    def forward(self, current, history, batch, goal, prior, consecutive=1):
        """`FusionNet::forward`: current frames [B] with gradients, the history frames without.

        In runs of `consecutive` samples one frame apart (`NavBatch::sharing_frames`), a
        sample's history frames are the current frames of the samples before it in its
        run (reused, detached) and the T - 1 frames before the run: `history` holds those,
        [B / consecutive * (T - 1)]; else [B * (T - 1)], each sample's own.
        """
        fused = self.encode(current)
        with torch.no_grad():
            past = self.encode(history)
        steps = TEMPORAL_STEPS
        d = fused["global"].shape[1]
        tokens = self.temporal.tokens(fused["bev"])
        n = tokens.shape[1]
        past_tokens = self.temporal.tokens(past["bev"])
        if consecutive > 1:
            # Rows of [current detached, history] for each sample's history steps.
            rows = []
            for sample in range(batch):
                run, j = divmod(sample, consecutive)
                for k in range(j - (steps - 1), j):
                    rows.append(run * consecutive + k if k >= 0 else batch + run * (steps - 1) + steps - 1 + k)
            rows = torch.tensor(rows)
            past_global = torch.cat([fused["global"].detach(), past["global"]], 0)[rows]
            past_tokens = torch.cat([tokens.detach(), past_tokens], 0)[rows]
        else:
            past_global = past["global"]
        globals_ = torch.cat([past_global.reshape(batch, steps - 1, d), fused["global"].reshape(batch, 1, d)], 1)
        all_tokens = torch.cat(
            [past_tokens.reshape(batch, steps - 1, n, d), tokens.reshape(batch, 1, n, d)], 1
        )
        context = self.temporal.window(globals_, all_tokens)
        head = self.head(fused["global"], context, goal, prior, fused["bev"])
        return head, fused["reliability"]


def burn_parameter_count(model):
    """Parameters as burn's `num_params` counts them: with batch-norm running stats."""
    params = sum(p.numel() for p in model.parameters())
    running = sum(
        m.running_mean.numel() + m.running_var.numel()
        for m in model.modules()
        if isinstance(m, nn.BatchNorm2d)
    )
    return params, running


# --- inputs (batch.rs: FrameTensors of one frame, PriorTensors) ---------------------
def pixel_from_velo():
    """A KITTI-like camera-2 projection scaled to the 416 x 128 image."""
    sx, sy = IMAGE_WIDTH / 1242.0, IMAGE_HEIGHT / 375.0
    fx, fy, cx, cy = 721.5 * sx, 721.5 * sy, 609.6 * sx, 172.9 * sy
    # camera x = -velo y, camera y = -velo z - 0.08, camera z = velo x - 0.27
    cam_from_velo = torch.tensor(
        [[0.0, -1.0, 0.0, 0.0], [0.0, 0.0, -1.0, -0.08], [1.0, 0.0, 0.0, -0.27]]
    )
    k = torch.tensor([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]])
    return (k @ cam_from_velo).unsqueeze(0)  # [1, 3, 4]


def random_xyz(g, count):
    """Points ahead, mostly inside the camera's field of view."""
    x = 3.0 + 42.0 * torch.rand(count, generator=g)
    y = (torch.rand(count, generator=g) * 2.0 - 1.0) * 0.8 * x
    z = -1.7 + 2.5 * torch.rand(count, generator=g)
    return torch.stack([x, y, z], 1)


def make_inputs(seed=0):
    g = torch.Generator().manual_seed(seed)
    f = 1
    xyz = random_xyz(g, POINT_BUDGET)
    reflectance = torch.rand(POINT_BUDGET, 1, generator=g)
    points = torch.cat([xyz[:, 0:1] / 40.0, xyz[:, 1:2] / 40.0, xyz[:, 2:3] / 4.0, reflectance], 1)
    levels, previous = [], POINT_BUDGET
    for m in CENTRES:
        index = torch.randint(0, previous, (f, m * NEIGHBOURS), generator=g)
        mask = (torch.rand(f, m, NEIGHBOURS, generator=g) > 0.05).float()
        mask[:, :, 0] = 1.0  # the centre is its own nearest neighbour
        levels.append(
            {
                "neighbour_index": index,
                "neighbour_mask": mask,
                "geometry": torch.randn(f, m, NEIGHBOURS, GEOMETRY_FEATURES, generator=g) * 0.5,
                "centre_xyz": random_xyz(g, m).unsqueeze(0),
                "centre_mask": (torch.rand(f, m, generator=g) > 0.02).float(),
            }
        )
        previous = m
    frames = {
        "images": torch.randn(f, 3, IMAGE_HEIGHT, IMAGE_WIDTH, generator=g),
        "image_present": torch.ones(f),
        "image_quality": torch.rand(f, IMAGE_QUALITY_FEATURES, generator=g),
        "pixel_from_velo": pixel_from_velo(),
        "points": points.unsqueeze(0),
        "point_mask": torch.ones(f, POINT_BUDGET),
        "levels": levels,
        "lidar_present": torch.ones(f),
        "lidar_quality": torch.rand(f, LIDAR_QUALITY_FEATURES, generator=g),
    }
    goal = torch.tensor([[30.0, 0.0]])
    # As `fusenav model summary`: one scan, no motion prior (zeros, absent).
    prior = {
        "motion": torch.zeros(f, POSE_DOF),
        "present": torch.zeros(f, 1),
        "waypoints": torch.zeros(f, WAYPOINTS, 2),
        "changes": torch.zeros(f, PRIOR_FEATURES - 7),
    }
    return frames, goal, prior


def repeat_frames(frames, n):
    """Every tensor of a frame batch repeated n times along the frames."""

    def rep(v):
        return v.repeat(n, *([1] * (v.dim() - 1)))

    out = {k: rep(v) for k, v in frames.items() if k != "levels"}
    out["levels"] = [{k: rep(v) for k, v in level.items()} for level in frames["levels"]]
    return out


# LossWeights::default() (crates/train/src/config.rs)
LOSS_WEIGHTS = {"waypoints": 1.0, "command": 0.5, "translation": 2.0, "rotation": 20.0, "bev": 0.5,
                "reliability": 0.5}
BEV_CLASS_WEIGHTS = [1.0, 3.0, 6.0]


def losses(head, reliability, targets):
    w = LOSS_WEIGHTS
    pose_error = (head["relative_pose"] - targets["relative_pose"]).abs()
    b, c, h, wd = head["bev_logits"].shape
    bev_logits = head["bev_logits"].permute(0, 2, 3, 1).reshape(b * h * wd, c)
    return (
        w["waypoints"] * (head["waypoints"] - targets["waypoints"]).abs().mean()
        + w["command"] * F.cross_entropy(head["command_logits"], targets["command"])
        + w["translation"] * pose_error[:, 0:3].mean()
        + w["rotation"] * pose_error[:, 3:6].mean()
        + w["bev"] * F.cross_entropy(bev_logits, targets["bev"], weight=torch.tensor(BEV_CLASS_WEIGHTS))
        + w["reliability"] * (reliability - targets["health"]).abs().mean()
    )


def time_train_step(model, args):
    """Optimiser steps of the recipe at --batch samples of TEMPORAL_STEPS frames."""
    b = args.batch
    frame, _, _ = make_inputs()
    runs = b // args.consecutive
    assert runs * args.consecutive == b, "--batch must be a multiple of --consecutive"
    current = repeat_frames(frame, b)
    history = repeat_frames(frame, runs * (TEMPORAL_STEPS - 1))
    goal = torch.tensor([[30.0, 2.0]]).repeat(b, 1)
    prior = {
        "motion": torch.tensor([[1.0, 0.0, 0.0, 0.0, 0.0, 0.01]]).repeat(b, 1),
        "present": torch.ones(b, 1),
        "waypoints": torch.zeros(b, WAYPOINTS, 2),
        "changes": torch.ones(b, PRIOR_FEATURES - 7),
    }
    targets = {
        "waypoints": torch.stack([torch.arange(1, WAYPOINTS + 1.0), 0.05 * torch.arange(WAYPOINTS)], 1)
        .unsqueeze(0)
        .repeat(b, 1, 1),
        "command": torch.zeros(b, dtype=torch.long),
        "relative_pose": prior["motion"].clone(),
        "bev": (torch.arange(BEV_GRID_CELLS * BEV_GRID_CELLS) % 7 == 0).long().repeat(b),
        "health": torch.ones(b, 2),
    }
    model.train()
    optimizer = torch.optim.Adam(model.parameters(), lr=1e-3, weight_decay=1e-4)
    params = [p for p in model.parameters()]

    def step():
        optimizer.zero_grad(set_to_none=True)
        head, reliability = model(current, history, b, goal, prior, args.consecutive)
        loss = losses(head, reliability, targets)
        loss.backward()
        for p in params:
            torch.nn.utils.clip_grad_norm_([p], 10.0)
        optimizer.step()
        return loss.item()

    for _ in range(2):
        step()
    times = []
    for _ in range(args.train_runs):
        start = time.perf_counter()
        step()
        times.append((time.perf_counter() - start) * 1e3)
    times.sort()
    median = statistics.median(times)
    print(
        f"optimiser step, batch {b} ({TEMPORAL_STEPS} frames a sample, runs of {args.consecutive}), "
        f"{args.threads} threads, "
        f"{args.train_runs} steps: median {median:.0f} ms, min {times[0]:.0f} ms; "
        f"{b * 1e3 / median:.2f} samples/s"
    )
    print(
        json.dumps(
            {
                "torch_train_ms_median": round(median, 1),
                "torch_train_samples_per_s": round(b * 1e3 / median, 3),
                "batch": b,
                "consecutive": args.consecutive,
                "torch_version": torch.__version__,
                "threads": args.threads,
                "omp_wait_policy": os.environ.get("OMP_WAIT_POLICY", "default"),
            }
        )
    )


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--runs", type=int, default=200, help="timed runs (at least 100)")
    parser.add_argument("--warmup", type=int, default=20)
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument(
        "--carry-state",
        action="store_true",
        help="time a step with a full window of history (fusenav's summary starts a new stream)",
    )
    parser.add_argument(
        "--no-fastpath", action="store_true", help="turn PyTorch's MHA fast path off"
    )
    parser.add_argument(
        "--train-step", action="store_true", help="time optimiser steps of the training recipe"
    )
    parser.add_argument("--batch", type=int, default=16, help="samples a training step")
    parser.add_argument("--train-runs", type=int, default=10, help="timed training steps")
    parser.add_argument(
        "--consecutive",
        type=int,
        default=1,
        help="training batches of runs of this many consecutive samples, sharing their frames",
    )
    args = parser.parse_args()
    if args.runs < 100:
        parser.error("--runs must be at least 100")

    torch.manual_seed(0)
    torch.set_num_threads(args.threads)
    if args.no_fastpath:
        torch.backends.mha.set_fastpath_enabled(False)

    model = FusionNet().eval()
    params, running = burn_parameter_count(model)
    total = params + running
    print(
        f"parameters: {total} (burn's count: {params} parameters + {running} batch-norm "
        f"running mean/var values); Rust model: {RUST_PARAMETERS}"
    )
    assert total == RUST_PARAMETERS, f"twin has {total} parameters, the Rust model {RUST_PARAMETERS}"
    if args.train_step:
        time_train_step(model, args)
        return

    frames, goal, prior = make_inputs()
    with torch.inference_mode():
        state = None
        if args.carry_state:
            for _ in range(TEMPORAL_STEPS - 1):
                _, state = model.step(frames, goal, prior, state)
        (head, reliability, _), _ = model.step(frames, goal, prior, state)
        shapes = {k: tuple(v.shape) for k, v in head.items()}
        assert shapes == {
            "waypoints": (1, WAYPOINTS, 2),
            "command_logits": (1, COMMANDS),
            "relative_pose": (1, POSE_DOF),
            "bev_logits": (1, BEV_CLASSES, BEV_GRID_CELLS, BEV_GRID_CELLS),
        }, shapes
        assert all(torch.isfinite(v).all() for v in head.values())
        inside = project_points(frames["levels"][-1]["centre_xyz"], frames["pixel_from_velo"])[2]
        print(f"outputs {shapes}; {inside.mean().item():.0%} of the last level's centres in the image")
        # FLOPs of one step as PyTorch counts them: matrix products and
        # convolutions (2 per multiply-add); element-wise ops, gathers and
        # softmaxes are not counted.
        with FlopCounterMode(display=False) as counter:
            model.step(frames, goal, prior, state)
        flops = counter.get_total_flops()
        print(f"FLOPs per step (matmuls and convolutions): {flops / 1e9:.3f} G")

        for _ in range(args.warmup):
            model.step(frames, goal, prior, state)
        times = []
        for _ in range(args.runs):
            start = time.perf_counter()
            model.step(frames, goal, prior, state)
            times.append((time.perf_counter() - start) * 1e3)
    times.sort()
    median = statistics.median(times)
    p90 = times[min(len(times) - 1, math.ceil(0.9 * len(times)) - 1)]
    print(
        f"streaming step, batch 1, {args.threads} threads, {args.runs} runs: "
        f"median {median:.2f} ms, p90 {p90:.2f} ms, min {times[0]:.2f} ms "
        f"({'carried state' if args.carry_state else 'new stream'})"
    )
    print(
        json.dumps(
            {
                "torch_ms_median": round(median, 3),
                "torch_ms_p90": round(p90, 3),
                "flops_per_step": flops,
                "parameters": total,
                "torch_version": torch.__version__,
                "threads": args.threads,
                "omp_wait_policy": os.environ.get("OMP_WAIT_POLICY", "default"),
            }
        )
    )


if __name__ == "__main__":
    main()
