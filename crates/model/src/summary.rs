//! A model summary: parameters per module, and per module the measured
//! batch-1 forward time and the peak bytes allocated while it runs.
//!
//! Allocation is measured by a counting global allocator, which only a
//! binary (or test) can install: declare
//! `#[global_allocator] static ALLOC: CountingAllocator = CountingAllocator::new();`
//! and pass `Some(&ALLOC)`; without one the byte columns are empty.

use std::alloc::{GlobalAlloc, Layout, System};
use std::fmt::Write as _;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

use burn::prelude::*;

use crate::batch::NavBatch;
use crate::model::{FusionNet, StreamState};
use crate::temporal::TemporalState;

/// Live and peak bytes of an allocator.
pub trait AllocationProbe {
    /// Starts a new peak at the live bytes, and returns them.
    fn reset_peak(&self) -> usize;
    fn peak_bytes(&self) -> usize;
}

/// An allocator (the system's by default), counting live bytes and their peak.
pub struct CountingAllocator<A = System> {
    inner: A,
    live: AtomicUsize,
    peak: AtomicUsize,
}

impl<A> CountingAllocator<A> {
    pub const fn new(inner: A) -> Self {
        Self {
            inner,
            live: AtomicUsize::new(0),
            peak: AtomicUsize::new(0),
        }
    }
}

impl Default for CountingAllocator {
    fn default() -> Self {
        Self::new(System)
    }
}

// SAFETY: every call is forwarded unchanged to `inner`; the counters only observe sizes.
unsafe impl<A: GlobalAlloc> GlobalAlloc for CountingAllocator<A> {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let p = unsafe { self.inner.alloc(layout) };
        if !p.is_null() {
            let live = self.live.fetch_add(layout.size(), Ordering::Relaxed) + layout.size();
            self.peak.fetch_max(live, Ordering::Relaxed);
        }
        p
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { self.inner.dealloc(ptr, layout) };
        self.live.fetch_sub(layout.size(), Ordering::Relaxed);
    }
}

impl<A> AllocationProbe for CountingAllocator<A> {
    fn reset_peak(&self) -> usize {
        let live = self.live.load(Ordering::Relaxed);
        self.peak.store(live, Ordering::Relaxed);
        live
    }

    fn peak_bytes(&self) -> usize {
        self.peak.load(Ordering::Relaxed)
    }
}

#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct ModuleSummary {
    pub name: String,
    pub parameters: usize,
    /// Median over the repeats.
    pub forward_ms: f64,
    /// Peak bytes allocated above what was live when the module started.
    pub peak_bytes: Option<usize>,
}

#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct ModelSummary {
    pub modules: Vec<ModuleSummary>,
    /// The whole streaming step, measured end to end.
    pub total: ModuleSummary,
}

impl ModelSummary {
    pub fn to_markdown(&self) -> String {
        let mut out = String::from(
            "| module | parameters | forward (ms) | peak allocated (MB) |\n|---|---:|---:|---:|\n",
        );
        for m in self.modules.iter().chain([&self.total]) {
            let mb = m
                .peak_bytes
                .map_or("-".to_string(), |b| format!("{:.2}", b as f64 / 1e6));
            let _ = writeln!(
                out,
                "| {} | {} | {:.2} | {mb} |",
                m.name, m.parameters, m.forward_ms
            );
        }
        out
    }
}

/// Runs `f` `repeats` times (at least once): median milliseconds, largest
/// peak above the bytes live at each start, and the last result. With more
/// than one repeat the first run is a warm-up for the peak: it also counts
/// one-off allocations (lazy parameters, thread-local scratch buffers).
fn measure<T>(
    repeats: usize,
    probe: Option<&dyn AllocationProbe>,
    mut f: impl FnMut() -> T,
) -> (f64, Option<usize>, T) {
    let mut times = Vec::new();
    let mut peak: Option<usize> = None;
    let mut run = |count_peak: bool| {
        let base = probe.map(|p| p.reset_peak());
        let start = Instant::now();
        let out = f();
        times.push(start.elapsed().as_secs_f64() * 1e3);
        if let (Some(p), Some(base), true) = (probe, base, count_peak) {
            peak = Some(peak.unwrap_or(0).max(p.peak_bytes().saturating_sub(base)));
        }
        out
    };
    let mut out = run(repeats <= 1);
    for _ in 1..repeats {
        out = run(true);
    }
    times.sort_by(f64::total_cmp);
    (times[times.len() / 2], peak, out)
}

/// Per-module figures of one streaming step of `model` on the first frame of
/// `batch` (use batch 1 for the figures the README reports).
pub fn summarize(
    model: &FusionNet,
    batch: &NavBatch,
    probe: Option<&dyn AllocationProbe>,
    repeats: usize,
) -> ModelSummary {
    let frames = batch.step(batch.steps - 1);
    let params = |n: Option<usize>| n.unwrap_or(0);
    let (image_ms, image_bytes, image) = measure(repeats, probe, || model.encode_image(&frames));
    let (points_ms, points_bytes, points) =
        measure(repeats, probe, || model.encode_points(&frames));
    let (fusion_ms, fusion_bytes, fused) = measure(repeats, probe, || {
        model
            .fusion
            .forward(image.as_ref(), points.as_ref(), &frames)
    });
    // A stream in its steady state: the window holds the previous frames.
    let warm = model.temporal.as_ref().map(|t| {
        (1..t.steps).fold(TemporalState::default(), |state, _| {
            t.step(fused.global.clone(), t.tokens(fused.bev.clone()), state)
                .1
        })
    });
    let (temporal_ms, temporal_bytes, context) = measure(repeats, probe, || {
        model.temporal.as_ref().zip(warm.clone()).map(|(t, state)| {
            t.step(fused.global.clone(), t.tokens(fused.bev.clone()), state)
                .0
        })
    });
    let (head_ms, head_bytes, _) = measure(repeats, probe, || {
        model.head.forward(
            fused.global.clone(),
            context.clone(),
            batch.goal.clone(),
            &batch.prior,
            fused.bev.clone(),
        )
    });
    let (total_ms, total_bytes, _) = measure(repeats, probe, || {
        model.step(
            &frames,
            batch.goal.clone(),
            &batch.prior,
            StreamState::default(),
        )
    });
    let row =
        |name: &str, parameters: usize, forward_ms: f64, peak_bytes: Option<usize>| ModuleSummary {
            name: name.to_string(),
            parameters,
            forward_ms,
            peak_bytes,
        };
    ModelSummary {
        modules: vec![
            row(
                "image branch",
                params(model.image.as_ref().map(|m| m.num_params())),
                image_ms,
                image_bytes,
            ),
            row(
                "point branch",
                params(model.points.as_ref().map(|m| m.num_params())),
                points_ms,
                points_bytes,
            ),
            row(
                "fusion (with reliability)",
                model.fusion.num_params(),
                fusion_ms,
                fusion_bytes,
            ),
            row(
                "temporal",
                params(model.temporal.as_ref().map(|m| m.num_params())),
                temporal_ms,
                temporal_bytes,
            ),
            row(
                "decision head",
                model.head.num_params(),
                head_ms,
                head_bytes,
            ),
        ],
        total: row(
            "total (streaming step)",
            model.num_params(),
            total_ms,
            total_bytes,
        ),
    }
}
