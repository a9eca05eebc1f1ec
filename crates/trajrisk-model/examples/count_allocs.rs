//! Counts heap allocations during steady-state training steps and inference calls.
#![allow(clippy::unwrap_used, clippy::expect_used, unsafe_code)]
use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};
use trajrisk_model::{
    config::*, engine::Engine, inputs::*, model::LossKind, optim::Adam, synthetic::OwnedSamples,
};

struct Counting;
static ALLOCS: AtomicUsize = AtomicUsize::new(0);
// SAFETY: forwards to the system allocator, only counting calls.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::Relaxed);
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        // SAFETY: same contract as the caller's.
        unsafe { System.dealloc(p, l) }
    }
}
#[global_allocator]
static A: Counting = Counting;

fn main() {
    let config = ModelConfig::default();
    let s = OwnedSamples::highway(256, 16, 25, 1);
    let idx: Vec<usize> = (0..256).collect();
    let norm = Normalization::fit(&s.arrays(), &idx, &config);
    let mut engine = Engine::new(&config, 256, 128);
    let mut params = engine.model.init_params(0);
    let mut adam = Adam::new(Default::default(), params.len());
    for _ in 0..2 {
        engine.train_step(
            &mut params,
            &mut adam,
            &norm,
            &s.arrays(),
            &idx,
            LossKind::Nll,
            10.0,
        );
    }
    let before = ALLOCS.load(Ordering::Relaxed);
    for _ in 0..5 {
        engine.train_step(
            &mut params,
            &mut adam,
            &norm,
            &s.arrays(),
            &idx,
            LossKind::Nll,
            10.0,
        );
    }
    println!(
        "allocations per training step: {}",
        (ALLOCS.load(Ordering::Relaxed) - before) / 5
    );
    let mut inf = Engine::new(&config, 12, 6);
    let idx12: Vec<usize> = (0..12).collect();
    inf.forward_visit(&params, &norm, &s.arrays(), &idx12, 0.0, |_, _, _| {});
    let before = ALLOCS.load(Ordering::Relaxed);
    for _ in 0..5 {
        inf.forward_visit(&params, &norm, &s.arrays(), &idx12, 0.0, |_, _, _| {});
    }
    println!(
        "allocations per scene-12 inference: {}",
        (ALLOCS.load(Ordering::Relaxed) - before) / 5
    );
}
