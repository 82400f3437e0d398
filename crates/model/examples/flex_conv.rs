//! A minimal reproduction for an upstream report on burn-flex's 3x3
//! convolution (issue 18): the forward and the backward pass of one of the
//! image branch's layers, and a matmul of the im2col product's shape, on a
//! rayon pool of the given threads (run it with 1 and 2 to see how each
//! scales). Only burn and std.
//!
//! `cargo build --workspace --locked --examples && target/debug/examples/flex_conv [THREADS] [REPEATS]`

use std::time::Instant;

use burn::prelude::*;
use burn::tensor::module::conv2d;
use burn::tensor::ops::ConvOptions;
use burn::tensor::Distribution;

/// The median of `repeats` timings of `f`, in ms.
fn median_ms(repeats: usize, mut f: impl FnMut()) -> f64 {
    f();
    let mut times: Vec<f64> = (0..repeats)
        .map(|_| {
            let started = Instant::now();
            f();
            1e3 * started.elapsed().as_secs_f64()
        })
        .collect();
    times.sort_by(f64::total_cmp);
    times[times.len() / 2]
}

fn main() {
    let mut args = std::env::args().skip(1);
    let threads: usize = args.next().map_or(2, |s| s.parse().expect("THREADS"));
    let repeats: usize = args.next().map_or(9, |s| s.parse().expect("REPEATS"));
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build_global()
        .expect("a rayon pool");
    // The image branch's stride-4 level: 16 frames of 24 channels at 32 x 104.
    let [b, c, h, w, k] = [16, 24, 32, 104, 3];
    let device = Device::flex();
    let x = Tensor::<4>::random([b, c, h, w], Distribution::Normal(0.0, 1.0), &device);
    let weight = Tensor::<4>::random([c, c, k, k], Distribution::Normal(0.0, 0.1), &device);
    let options = || ConvOptions::new([1, 1], [1, 1], [1, 1], 1);
    let forward = median_ms(repeats, || {
        let y = conv2d(x.clone(), weight.clone(), None, options());
        std::hint::black_box(y.into_data());
    });

    // The product the im2col tiles compute: [B*H*W, C*k*k] x [C*k*k, C].
    let columns = Tensor::<2>::random([b * h * w, c * k * k], Distribution::Default, &device);
    let kernel = Tensor::<2>::random([c * k * k, c], Distribution::Default, &device);
    let product = median_ms(repeats, || {
        std::hint::black_box(columns.clone().matmul(kernel.clone()).into_data());
    });

    let autodiff = Device::flex().autodiff();
    let xa =
        Tensor::<4>::random([b, c, h, w], Distribution::Normal(0.0, 1.0), &autodiff).require_grad();
    let wa =
        Tensor::<4>::random([c, c, k, k], Distribution::Normal(0.0, 0.1), &autodiff).require_grad();
    let both = median_ms(repeats, || {
        let y = conv2d(xa.clone(), wa.clone(), None, options());
        std::hint::black_box(y.sum().backward());
    });

    let gflop = 2.0 * (b * h * w * c * c * k * k) as f64 / 1e9;
    println!(
        "conv2d 3x3, input [{b}, {c}, {h}, {w}], {c} -> {c} channels, {threads} threads, median of {repeats}:"
    );
    println!(
        "  forward {forward:.2} ms ({:.1} GFLOP/s); of the same work the im2col matmul alone {product:.2} ms ({:.1} GFLOP/s)",
        gflop / forward * 1e3,
        gflop / product * 1e3
    );
    println!(
        "  backward (autodiff forward + backward less the plain forward) {:.2} ms ({:.1}x the forward)",
        both - forward,
        (both - forward) / forward
    );
    println!(
        "{{\"threads\":{threads},\"forward_ms\":{forward:.3},\"backward_ms\":{:.3},\"matmul_ms\":{product:.3}}}",
        both - forward
    );
}
