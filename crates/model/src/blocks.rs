//! Building blocks shared by the branches and the peer: convolution + batch
//! norm, the residual block, and a pointwise MLP.

use burn::nn::conv::{Conv2d, Conv2dConfig};
use burn::nn::{BatchNorm, BatchNormConfig, Linear, LinearConfig, PaddingConfig2d};
use burn::prelude::*;
use burn::tensor::activation::relu;
use burn::tensor::module::conv2d;
use burn::tensor::ops::{ConvOptions, PadMode};
use burn::tensor::s;

#[derive(Config, Debug)]
pub struct ConvNormConfig {
    pub channels_in: usize,
    pub channels_out: usize,
    #[config(default = 3)]
    pub kernel: usize,
    #[config(default = 1)]
    pub stride: usize,
}

/// A convolution with "same" padding (for odd kernels) followed by batch norm.
#[derive(Module, Debug)]
pub struct ConvNorm {
    conv: Conv2d,
    norm: BatchNorm,
    kernel: usize,
    stride: usize,
}

/// Up to this many input channels a convolution is computed as strided
/// slices and one matrix product: the flex backend's small-channel path is
/// three times slower on the image stem (bench/README.md, Design
/// measurements).
const SLICED_CONV_MAX_CHANNELS: usize = 4;

impl ConvNormConfig {
    pub fn init(&self, device: &Device) -> ConvNorm {
        let pad = self.kernel / 2;
        ConvNorm {
            conv: Conv2dConfig::new([self.channels_in, self.channels_out], [self.kernel; 2])
                .with_stride([self.stride; 2])
                .with_padding(PaddingConfig2d::Explicit(pad, pad, pad, pad))
                .with_bias(false)
                .init(device),
            norm: BatchNormConfig::new(self.channels_out).init(device),
            kernel: self.kernel,
            stride: self.stride,
        }
    }
}

impl ConvNorm {
    /// # Shapes
    /// `[N, C_in, H, W] -> [N, C_out, H / stride, W / stride]` (rounded up)
    pub fn forward(&self, x: Tensor<4>) -> Tensor<4> {
        if x.device().is_autodiff() {
            return self.norm.forward(self.convolve(x, self.conv.weight.val()));
        }
        // Inference: the batch norm folded into the convolution's weights
        // and a bias, one pass over the output where the norm made four.
        let (weight, bias) = self.folded();
        let [channels_out, ..] = weight.dims();
        let y = if self.kernel > 1 && runs_on_host(&x.device()) {
            im2col_conv(x, weight, self.stride)
        } else {
            self.convolve(x, weight)
        };
        y + bias.reshape([1, channels_out, 1, 1])
    }

    /// The batch norm folded into the convolution: its weights scaled per
    /// output channel, and a bias. Tensor operations only, on any device.
    ///
    /// # Shapes
    /// `-> ([C_out, C_in, k, k], [C_out])`
    fn folded(&self) -> (Tensor<4>, Tensor<1>) {
        let norm = &self.norm;
        let scale = norm.gamma.val() / (norm.running_var.value() + norm.epsilon).sqrt();
        let bias = norm.beta.val() - norm.running_mean.value() * scale.clone();
        let [channels_out, ..] = self.conv.weight.dims();
        let weight = self.conv.weight.val() * scale.reshape([channels_out, 1, 1, 1]);
        (weight, bias)
    }

    fn convolve(&self, x: Tensor<4>, weight: Tensor<4>) -> Tensor<4> {
        let [_, channels, _, _] = x.dims();
        let s = self.stride;
        if self.kernel == 1 && s > 1 {
            // The backend's fast 1x1 path is for stride 1 only: pick the
            // pixels first.
            let picked = x.slice(s![.., .., 0..;s, 0..;s]);
            conv2d(
                picked,
                weight,
                None,
                ConvOptions::new([1, 1], [0, 0], [1, 1], 1),
            )
        } else if channels <= SLICED_CONV_MAX_CHANNELS {
            sliced_conv(x, weight, s)
        } else {
            let pad = self.kernel / 2;
            conv2d(
                x,
                weight,
                None,
                ConvOptions::new([s, s], [pad, pad], [1, 1], 1),
            )
        }
    }
}

/// Whether `device` is the flex CPU backend: plain-Rust paths read tensors
/// with `into_data`, which on a GPU copies them to the host and back.
fn runs_on_host(device: &Device) -> bool {
    *device == Device::flex()
}

/// Output length of a "same"-padded convolution of `k` taps at `stride`
/// over `size` inputs.
fn same_output_size(size: usize, k: usize, stride: usize) -> usize {
    (size + 2 * (k / 2) - k) / stride + 1
}

/// A "same"-padded convolution without bias, outside autodiff, as im2col
/// in plain Rust (each row of the column matrix a shifted, possibly strided
/// copy of one input row) and one matrix product. The backend's path
/// converts every input to NHWC, builds its columns tile by tile and writes
/// each tile's product back scattered, which at batch 1 on one thread (the
/// runtime's network worker) costs a third of the image branch's time
/// (bench/README.md, Design measurements). For tensors in host memory only
/// ([`runs_on_host`]).
///
/// # Shapes
/// `x [N, C, H, W]`, `weight [C_out, C, k, k]` -> `[N, C_out, H / stride, W / stride]` (rounded up)
fn im2col_conv(x: Tensor<4>, weight: Tensor<4>, stride: usize) -> Tensor<4> {
    let [n, c, h, w] = x.dims();
    let [c_out, _, k, _] = weight.dims();
    let pad = k / 2;
    let [h_out, w_out] = [h, w].map(|size| same_output_size(size, k, stride));
    let device = x.device();
    let data = x.into_data().convert::<f32>();
    let input = data.as_slice::<f32>().expect("f32 after the conversion");
    let (rows, plane) = (c * k * k, h_out * w_out);
    let mut columns = vec![0.0f32; n * rows * plane];
    // The output columns whose tap `d` lands inside the input: ox * stride
    // + d - pad in 0..size.
    let inside = |d: usize, size: usize, size_out: usize| {
        let first = pad.saturating_sub(d).div_ceil(stride);
        let end = ((size + pad).saturating_sub(d))
            .div_ceil(stride)
            .min(size_out);
        first..end.max(first)
    };
    for (image, out) in columns.chunks_exact_mut(rows * plane).enumerate() {
        for (row, out) in out.chunks_exact_mut(plane).enumerate() {
            let (channel, dy, dx) = (row / (k * k), row / k % k, row % k);
            let source = &input[(image * c + channel) * h * w..][..h * w];
            let columns_inside = inside(dx, w, w_out);
            for oy in inside(dy, h, h_out) {
                let iy = oy * stride + dy - pad;
                let source_row = &source[iy * w..][..w];
                let target = &mut out[oy * w_out..][columns_inside.clone()];
                let first_x = columns_inside.start * stride + dx - pad;
                if stride == 1 {
                    target.copy_from_slice(&source_row[first_x..][..target.len()]);
                } else {
                    for (t, v) in target
                        .iter_mut()
                        .zip(source_row[first_x..].iter().step_by(stride))
                    {
                        *t = *v;
                    }
                }
            }
        }
    }
    let columns = Tensor::<3>::from_data(TensorData::new(columns, [n, rows, plane]), &device);
    weight
        .reshape([1, c_out, rows])
        .matmul(columns)
        .reshape([n, c_out, h_out, w_out])
}

/// A "same"-padded convolution without bias as im2col by strided slices
/// (one per kernel tap) and one matrix product.
///
/// # Shapes
/// `x [N, C, H, W]`, `weight [C_out, C, k, k]` -> `[N, C_out, H / stride, W / stride]` (rounded up)
fn sliced_conv(x: Tensor<4>, weight: Tensor<4>, stride: usize) -> Tensor<4> {
    let [n, c, h, w] = x.dims();
    let [c_out, _, k, _] = weight.dims();
    let pad = k / 2;
    let [h_out, w_out] = [h, w].map(|size| same_output_size(size, k, stride));
    let padded = x.pad((pad, pad, pad, pad), PadMode::Constant(0.0));
    // One slice a channel and tap, in the weight's (channel, row, column)
    // order: single-channel strided copies are about twice as fast here as
    // all channels at once.
    let taps: Vec<Tensor<4>> = (0..c * k * k)
        .map(|tap| {
            let (channel, dy, dx) = (tap / (k * k), tap / k % k, tap % k);
            padded.clone().slice(s![
                ..,
                channel..channel + 1,
                dy..dy + stride * (h_out - 1) + 1;stride,
                dx..dx + stride * (w_out - 1) + 1;stride
            ])
        })
        .collect();
    let columns = Tensor::cat(taps, 1).reshape([n, c * k * k, h_out * w_out]);
    let weight = weight.reshape([1, c_out, c * k * k]);
    weight.matmul(columns).reshape([n, c_out, h_out, w_out])
}

#[derive(Config, Debug)]
pub struct ResidualBlockConfig {
    pub channels_in: usize,
    pub channels_out: usize,
    #[config(default = 1)]
    pub stride: usize,
}

/// Two 3x3 convolutions with an identity (or 1x1 projection) shortcut: the
/// residual connection of every block of the image CNN.
#[derive(Module, Debug)]
pub struct ResidualBlock {
    first: ConvNorm,
    second: ConvNorm,
    shortcut: Option<ConvNorm>,
}

impl ResidualBlockConfig {
    pub fn init(&self, device: &Device) -> ResidualBlock {
        let reshapes = self.stride != 1 || self.channels_in != self.channels_out;
        ResidualBlock {
            first: ConvNormConfig::new(self.channels_in, self.channels_out)
                .with_stride(self.stride)
                .init(device),
            second: ConvNormConfig::new(self.channels_out, self.channels_out).init(device),
            shortcut: reshapes.then(|| {
                ConvNormConfig::new(self.channels_in, self.channels_out)
                    .with_kernel(1)
                    .with_stride(self.stride)
                    .init(device)
            }),
        }
    }
}

impl ResidualBlock {
    /// # Shapes
    /// `[N, C_in, H, W] -> [N, C_out, H / stride, W / stride]`
    pub fn forward(&self, x: Tensor<4>) -> Tensor<4> {
        let skip = match &self.shortcut {
            Some(projection) => projection.forward(x.clone()),
            None => x.clone(),
        };
        let y = self.second.forward(relu(self.first.forward(x)));
        relu(y + skip)
    }
}

#[derive(Config, Debug)]
pub struct MlpConfig {
    /// Input width, then the width of each layer.
    pub widths: Vec<usize>,
    /// Whether the last layer is followed by a ReLU too.
    #[config(default = true)]
    pub relu_last: bool,
}

/// Linear layers on the last dimension, ReLU between them.
#[derive(Module, Debug)]
pub struct Mlp {
    layers: Vec<Linear>,
    relu_last: bool,
}

impl MlpConfig {
    pub fn init(&self, device: &Device) -> Mlp {
        Mlp {
            layers: self
                .widths
                .windows(2)
                .map(|w| LinearConfig::new(w[0], w[1]).init(device))
                .collect(),
            relu_last: self.relu_last,
        }
    }
}

impl Mlp {
    /// # Shapes
    /// `[..., widths[0]] -> [..., widths.last()]`
    pub fn forward<const D: usize>(&self, x: Tensor<D>) -> Tensor<D> {
        let dims = x.dims();
        let mut rows = flatten_rows(x);
        let last = self.layers.len().saturating_sub(1);
        for (i, layer) in self.layers.iter().enumerate() {
            rows = layer.forward(rows);
            if i < last || self.relu_last {
                rows = relu(rows);
            }
        }
        unflatten_rows(rows, dims)
    }
}

/// A linear layer applied to the last dimension of any tensor.
///
/// burn's `Linear` on a rank > 2 input broadcasts its weight into a batched
/// matmul of many small products; one matmul over the flattened rows is
/// several times faster on the CPU.
///
/// # Shapes
/// `[..., C_in] -> [..., C_out]`
pub fn linear_rows<const D: usize>(layer: &Linear, x: Tensor<D>) -> Tensor<D> {
    let dims = x.dims();
    unflatten_rows(layer.forward(flatten_rows(x)), dims)
}

/// `[..., C] -> [rows, C]`
fn flatten_rows<const D: usize>(x: Tensor<D>) -> Tensor<2> {
    let dims = x.dims();
    let channels = dims[D - 1];
    x.reshape([dims[..D - 1].iter().product::<usize>(), channels])
}

/// `[rows, C'] -> [..., C']` with the leading dimensions of `dims`.
fn unflatten_rows<const D: usize>(rows: Tensor<2>, mut dims: [usize; D]) -> Tensor<D> {
    dims[D - 1] = rows.dims()[1];
    rows.reshape(dims)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn max_difference(a: Tensor<4>, b: Tensor<4>) -> f32 {
        (a - b).abs().max().into_scalar::<f32>()
    }

    /// Trained-looking statistics, so that folding them has work to do.
    fn with_statistics(mut block: ConvNorm, device: &Device) -> ConvNorm {
        let channels = block.norm.gamma.dims()[0];
        let uniform = |lo: f64, hi: f64| {
            Tensor::<1>::random(
                [channels],
                burn::tensor::Distribution::Uniform(lo, hi),
                device,
            )
        };
        block.norm.gamma = burn::module::Param::from_tensor(uniform(0.5, 2.0));
        block.norm.beta = burn::module::Param::from_tensor(uniform(-1.0, 1.0));
        block.norm.running_mean = burn::module::RunningState::new(uniform(-0.5, 0.5));
        block.norm.running_var = burn::module::RunningState::new(uniform(0.2, 3.0));
        block
    }

    /// The fast paths and the batch norm folded into the convolution, at
    /// inference, against the backend's convolution and batch norm; and the
    /// route taken off the host (the folded batch norm, no plain-Rust
    /// im2col), computed here on the CPU.
    #[test]
    fn the_fast_paths_compute_the_backend_convolution() {
        let device = Device::flex();
        for (channels_in, kernel, stride, size) in [
            (3, 3, 2, [9, 14]),
            (3, 3, 1, [8, 8]),
            (6, 1, 2, [9, 12]),
            (8, 3, 2, [9, 10]),
            (8, 3, 1, [7, 6]),
            (16, 3, 2, [16, 21]),
            (5, 3, 1, [1, 2]),
            (5, 3, 2, [2, 1]),
        ] {
            let block = ConvNormConfig::new(channels_in, 5)
                .with_kernel(kernel)
                .with_stride(stride)
                .init(&device);
            let block = with_statistics(block, &device);
            let x = Tensor::<4>::random(
                [2, channels_in, size[0], size[1]],
                burn::tensor::Distribution::Default,
                &device,
            );
            assert!(runs_on_host(&x.device()));
            let fast = block.forward(x.clone());
            let (weight, bias) = block.folded();
            let off_host = block.convolve(x.clone(), weight) + bias.reshape([1, 5, 1, 1]);
            let reference = block.norm.forward(block.conv.forward(x));
            assert_eq!(fast.dims(), reference.dims());
            assert_eq!(off_host.dims(), reference.dims());
            assert!(max_difference(fast, reference.clone()) < 1e-5);
            assert!(max_difference(off_host, reference) < 1e-5);
        }
    }
}
