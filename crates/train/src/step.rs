//! One optimiser step: the loss and gradients of a batch, on one device or
//! split over replicas in threads (data parallelism), then Adam.

use burn::optim::{GradientsAccumulator, GradientsParams, ModuleOptimizer};
use burn::prelude::*;
use fusenav_model::Network;

use crate::batch::{split, Prepared, TargetTensors};
use crate::config::{LossWeights, TrainedParameters};
use crate::error::TrainError;
use crate::loss::{losses, reliability_divergence, scalar, Losses, LOSS_PARTS, RELIABILITY_PART};

/// One optimiser step on `network`.
pub fn optimise(
    network: Network,
    optim: &mut ModuleOptimizer,
    lr: f64,
    grads: GradientsParams,
) -> Network {
    match network {
        Network::Fusion {
            model,
            config,
            variant,
        } => Network::Fusion {
            model: optim.step(lr, model, grads),
            config,
            variant,
        },
        Network::Transfuser { model, config } => Network::Transfuser {
            model: optim.step(lr, model, grads),
            config,
        },
    }
}

/// The loss (weighted total, then its parts) of one batch and its gradients
/// on `device`. With replicas, the batch is split into one share a device,
/// each share's loss is weighted by its share of the samples, and the
/// replicas run in threads.
pub fn batch_gradients(
    network: &Network,
    batch: Vec<Prepared>,
    device: &Device,
    replicas: &[Device],
    weights: &LossWeights,
    trained: TrainedParameters,
) -> Result<(f32, [f32; LOSS_PARTS], GradientsParams), TrainError> {
    let size = batch.len();
    let one = |network: &Network, batch: Vec<Prepared>, device: &Device| {
        let share = batch.len() as f64 / size as f64;
        let (nav, targets) = split(batch, device)?;
        let targets = TargetTensors::new(&targets, device);
        let loss = match trained {
            TrainedParameters::All => losses(&network.forward(&nav), &targets, weights),
            TrainedParameters::Reliability => calibration_loss(network, &nav, &targets, weights)?,
        };
        let value = scalar(loss.total.clone()) * share as f32;
        let parts = loss.parts.map(|p| scalar(p) * share as f32);
        let grads = gradients(network, loss.total * share);
        Ok::<_, TrainError>((value, parts, grads))
    };
    if replicas.is_empty() {
        return one(network, batch, device);
    }
    let devices: Vec<&Device> = std::iter::once(device).chain(replicas).collect();
    let per_device = size.div_ceil(devices.len());
    let mut batch = batch;
    let mut shares = Vec::new();
    while !batch.is_empty() {
        let rest = batch.split_off(per_device.min(batch.len()));
        shares.push(std::mem::replace(&mut batch, rest));
    }
    let results: Vec<Result<_, TrainError>> = std::thread::scope(|scope| {
        let handles: Vec<_> = shares
            .into_iter()
            .zip(&devices)
            .map(|(share, &d)| {
                let replica = network.fork(d);
                scope.spawn(move || one(&replica, share, d))
            })
            .collect();
        handles
            .into_iter()
            .map(|h| h.join().unwrap_or(Err(TrainError::ReplicaPanicked)))
            .collect()
    });
    let mut value = 0.0;
    let mut parts = [0.0f32; LOSS_PARTS];
    let mut grads = Vec::with_capacity(results.len());
    for result in results {
        let (v, p, g) = result?;
        value += v;
        parts.iter_mut().zip(p).for_each(|(sum, x)| *sum += x);
        grads.push(g);
    }
    Ok((value, parts, sum_gradients(network, grads, device)))
}

/// A calibration's loss: the divergence of the current frames' scores from
/// the health, the branches frozen; the other parts are 0.
fn calibration_loss(
    network: &Network,
    nav: &fusenav_model::NavBatch,
    targets: &TargetTensors,
    weights: &LossWeights,
) -> Result<Losses, TrainError> {
    let (logits, presence) = network
        .current_reliability_logits(nav)
        .ok_or_else(|| TrainError::Sample("the network has no reliability scorers".into()))?;
    let divergence = reliability_divergence(logits, targets.health.clone(), presence);
    let mut parts = std::array::from_fn(|_| divergence.zeros_like());
    parts[RELIABILITY_PART] = divergence.clone();
    Ok(Losses {
        total: divergence * weights.reliability,
        parts,
    })
}

/// The gradients of `loss` (a function of the network's outputs) by
/// parameter: those it depends on (a calibration's, the scorers' alone).
fn gradients(network: &Network, loss: Tensor<1>) -> GradientsParams {
    let grads = loss.backward();
    match network {
        Network::Fusion { model, .. } => GradientsParams::from_grads(grads, model),
        Network::Transfuser { model, .. } => GradientsParams::from_grads(grads, model),
    }
}

/// The sum of the replicas' gradients, on `device` (the network's).
fn sum_gradients(
    network: &Network,
    parts: Vec<GradientsParams>,
    device: &Device,
) -> GradientsParams {
    fn sum<M: Module>(model: &M, parts: Vec<GradientsParams>, device: &Device) -> GradientsParams {
        let mut total = GradientsAccumulator::<M>::new();
        for part in parts {
            total.accumulate(model, part.to_device(device, model));
        }
        total.grads()
    }
    match network {
        Network::Fusion { model, .. } => sum(model, parts, device),
        Network::Transfuser { model, .. } => sum(model, parts, device),
    }
}
