//! The temporal module: a feature-change extractor between consecutive
//! frames, an LSTM over the history, and a spatiotemporal attention from the
//! current state over the spatial tokens (pooled BEV cells) of every time
//! step. Every prediction reads a fresh window of the last `T` frames, in
//! training, evaluation and streaming alike: the streaming form caches each
//! frame's features and runs the window again, which gives what the batched
//! form gives on the same frames (the module costs about 0.1 ms a step).

use burn::module::Param;
use burn::nn::attention::{MhaInput, MultiHeadAttention, MultiHeadAttentionConfig};
use burn::nn::{Linear, LinearConfig, Lstm, LstmConfig};
use burn::prelude::*;
use burn::tensor::activation::relu;
use burn::tensor::module::avg_pool2d;
use burn::tensor::ops::AvgPoolOptions;

use crate::blocks::linear_rows;
use crate::fusion::BEV_FEATURE_CELLS;

/// The BEV feature map is pooled 2 x 2 into this many tokens a side.
const TOKENS_SIDE: usize = BEV_FEATURE_CELLS / 2;

#[derive(Config, Debug)]
pub struct TemporalConfig {
    #[config(default = 64)]
    pub hidden: usize,
    #[config(default = 2)]
    pub heads: usize,
    /// The window `T` (docs/targets.md: 4 frames).
    #[config(default = 4)]
    pub steps: usize,
}

#[derive(Module, Debug)]
pub struct TemporalModule {
    change: Linear,
    lstm: Lstm,
    /// `[steps, D]`, indexed by age (0 = the current frame).
    age_embedding: Param<Tensor<2>>,
    /// `[tokens, D]`.
    position_embedding: Param<Tensor<2>>,
    query: Linear,
    attention: MultiHeadAttention,
    output: Linear,
    /// The longest window the age embedding covers.
    pub(crate) steps: usize,
}

/// What streaming carries from one frame to the next: the features of up
/// to `steps - 1` previous frames, oldest first.
#[derive(Clone, Debug, Default)]
pub struct TemporalState {
    /// Global features `[B, D]` and spatial tokens `[B, N, D]` of each frame.
    history: Vec<(Tensor<2>, Tensor<3>)>,
}

impl TemporalConfig {
    pub fn init(&self, dim: usize, device: &Device) -> TemporalModule {
        let small = |shape: [usize; 2]| {
            Param::from_tensor(Tensor::random(
                shape,
                burn::tensor::Distribution::Normal(0.0, 0.02),
                device,
            ))
        };
        TemporalModule {
            change: LinearConfig::new(2 * dim, dim).init(device),
            lstm: LstmConfig::new(2 * dim, self.hidden, true).init(device),
            age_embedding: small([self.steps, dim]),
            position_embedding: small([TOKENS_SIDE * TOKENS_SIDE, dim]),
            query: LinearConfig::new(self.hidden, dim).init(device),
            attention: MultiHeadAttentionConfig::new(dim, self.heads)
                .with_dropout(0.0)
                .init(device),
            output: LinearConfig::new(self.hidden + dim, dim).init(device),
            steps: self.steps,
        }
    }
}

impl TemporalModule {
    /// Spatial tokens of BEV feature maps, with their position embedding.
    ///
    /// # Shapes
    /// `[F, D, 16, 16] -> [F, 64, D]`
    pub fn tokens(&self, bev: Tensor<4>) -> Tensor<3> {
        let pooled = avg_pool2d(bev, AvgPoolOptions::new([2, 2]).with_stride([2, 2]));
        let [f, d, h, w] = pooled.dims();
        pooled.reshape([f, d, h * w]).swap_dims(1, 2) + self.position_embedding.val().unsqueeze()
    }

    /// The context of the last frame of a window.
    ///
    /// # Shapes
    /// `globals [B, T, D]`, `tokens [B, T, N, D]` -> `[B, D]`
    pub fn forward(&self, globals: Tensor<3>, tokens: Tensor<4>) -> Tensor<2> {
        let [b, t, d] = globals.dims();
        let first = globals.clone().slice([0..b, 0..1, 0..d]);
        let previous = Tensor::cat(
            vec![first, globals.clone().slice([0..b, 0..t - 1, 0..d])],
            1,
        );
        let (hidden, _) = self.lstm.forward(self.lstm_input(globals, previous), None);
        let last = hidden
            .clone()
            .slice([0..b, t - 1..t, 0..hidden.dims()[2]])
            .squeeze_dim(1);
        let history = (0..t)
            .map(|i| tokens.clone().slice([0..b, i..i + 1]).squeeze_dim(1))
            .collect();
        self.attend(last, history)
    }

    /// One frame of the streaming form: [`TemporalModule::forward`] over
    /// this frame and those the state holds; a default state starts a new
    /// stream.
    ///
    /// # Shapes
    /// `global [B, D]`, `tokens [B, N, D]` -> `[B, D]`
    pub fn step(
        &self,
        global: Tensor<2>,
        tokens: Tensor<3>,
        state: TemporalState,
    ) -> (Tensor<2>, TemporalState) {
        let mut history = state.history;
        history.push((global, tokens));
        let (globals, tokens): (Vec<_>, Vec<_>) = history
            .iter()
            .map(|(g, t)| (g.clone().unsqueeze_dim(1), t.clone().unsqueeze_dim(1)))
            .unzip();
        let context = self.forward(Tensor::cat(globals, 1), Tensor::cat(tokens, 1));
        if history.len() >= self.steps {
            history.remove(0);
        }
        (context, TemporalState { history })
    }

    /// `[g_t, change(g_t - g_{t-1}, g_t)]` for each step.
    ///
    /// # Shapes
    /// `[B, T, D]`, `[B, T, D]` -> `[B, T, 2D]`
    fn lstm_input(&self, globals: Tensor<3>, previous: Tensor<3>) -> Tensor<3> {
        let change = relu(linear_rows(
            &self.change,
            Tensor::cat(vec![globals.clone() - previous, globals.clone()], 2),
        ));
        Tensor::cat(vec![globals, change], 2)
    }

    /// Attention from the current state over the tokens of every step (oldest
    /// first), each tagged with its age.
    ///
    /// # Shapes
    /// `hidden [B, H]`, history of `[B, N, D]` -> `[B, D]`
    fn attend(&self, hidden: Tensor<2>, history: Vec<Tensor<3>>) -> Tensor<2> {
        let count = history.len();
        let [_, d] = self.age_embedding.dims();
        let tagged = history
            .into_iter()
            .enumerate()
            .map(|(i, tokens)| {
                let age = count - 1 - i;
                tokens
                    + self
                        .age_embedding
                        .val()
                        .slice([age..age + 1, 0..d])
                        .unsqueeze()
            })
            .collect();
        let keys = Tensor::cat(tagged, 1); // [B, T * N, D]
        let query = self.query.forward(hidden.clone()).unsqueeze_dim(1); // [B, 1, D]
        let attended = self
            .attention
            .forward(MhaInput::new(query, keys.clone(), keys))
            .context
            .squeeze_dim(1);
        relu(self.output.forward(Tensor::cat(vec![hidden, attended], 1)))
    }
}
