//! Building blocks shared by the branches and the peer: convolution + batch
//! norm, the residual block, and a pointwise MLP.

use burn::nn::conv::{Conv2d, Conv2dConfig};
use burn::nn::{BatchNorm, BatchNormConfig, Linear, LinearConfig, PaddingConfig2d};
use burn::prelude::*;
use burn::tensor::activation::relu;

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
}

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
        }
    }
}

impl ConvNorm {
    /// # Shapes
    /// `[N, C_in, H, W] -> [N, C_out, H / stride, W / stride]` (rounded up)
    pub fn forward(&self, x: Tensor<4>) -> Tensor<4> {
        self.norm.forward(self.conv.forward(x))
    }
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
