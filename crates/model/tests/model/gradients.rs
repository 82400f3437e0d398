//! Every parameter of the full model (and of the peer) receives a gradient
//! from a loss on all outputs.

use burn::module::{Module, ModuleVisitor, Param};
use burn::prelude::*;
use burn::tensor::Gradients;
use fusenav_model::prior::MOTIONS;
use fusenav_model::{FusionNetConfig, NavBatch, NavOutput, TransFuserConfig};

use crate::common;

/// Parameters without a gradient, or with an all-zero one.
struct MissingGradients<'a> {
    grads: &'a Gradients,
    path: Vec<String>,
    missing: Vec<String>,
    checked: usize,
}

impl ModuleVisitor for MissingGradients<'_> {
    fn enter_module(&mut self, name: &str, _container: &str) {
        self.path.push(name.to_string());
    }

    fn exit_module(&mut self, _name: &str, _container: &str) {
        self.path.pop();
    }

    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        // Batch norm's running statistics are state, not trained parameters.
        if self.path.last().is_some_and(|p| p.starts_with("running_")) {
            return;
        }
        self.checked += 1;
        let alive = param
            .val()
            .grad(self.grads)
            .map(|g| common::values(g).iter().any(|v| *v != 0.0))
            .unwrap_or(false);
        if !alive {
            self.missing.push(self.path.join("."));
        }
    }
}

fn loss(output: &NavOutput) -> Tensor<1> {
    output.waypoints.clone().powi_scalar(2).mean()
        + output.command_logits.clone().powi_scalar(2).mean()
        + output.relative_pose.clone().powi_scalar(2).mean()
        + output.bev_logits.clone().powi_scalar(2).mean()
        + output.fusion_weights.clone().powi_scalar(2).mean()
        + output.reliability.clone().powi_scalar(2).mean()
}

/// The paths of the parameters without a gradient.
fn untrained<M: Module>(model: &M, grads: &Gradients) -> Vec<String> {
    let mut visitor = MissingGradients {
        grads,
        path: Vec::new(),
        missing: Vec::new(),
        checked: 0,
    };
    model.visit(&mut visitor);
    assert!(visitor.checked > 10);
    visitor.missing
}

fn assert_all_trained<M: Module>(model: &M, grads: &Gradients) {
    let missing = untrained(model, grads);
    assert!(missing.is_empty(), "no gradient: {missing:?}");
}

/// Two samples, the second without its motion prior (as the training's
/// prior dropout leaves some): the head's pose is learned only where the
/// registration gives none.
fn batch_with_a_prior_missing(config: &FusionNetConfig, steps: usize, device: &Device) -> NavBatch {
    let with_prior = common::sample(config, steps);
    let mut without = common::sample(config, steps);
    without.motions = [None; MOTIONS];
    NavBatch::from_samples(&[with_prior, without], device).unwrap()
}

#[test]
fn every_parameter_of_the_full_model_gets_a_gradient() {
    let device = Device::flex().autodiff();
    let config = common::small_config();
    let batch = batch_with_a_prior_missing(&config, 2, &device);
    let model = config.init(&device).unwrap();
    let grads = loss(&model.forward(&batch)).backward();
    assert_all_trained(&model, &grads);
}

#[test]
fn every_parameter_of_the_peer_gets_a_gradient() {
    let device = Device::flex().autodiff();
    let batch = batch_with_a_prior_missing(&common::small_config(), 1, &device);
    let model = TransFuserConfig::new().init(&device);
    let grads = loss(&model.forward(&batch)).backward();
    assert_all_trained(&model, &grads);
}
