//! The predictor runs beside a real-time loop: `step()` and `outputs()` must never touch the
//! heap. A counting global allocator proves it for the paper configuration with every ONERA
//! state active and a live (sampled) gust being fed.

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

use gustrig_model::{Flow, GustInput, GustSignal, Model, ModelParams, SampledGust};

struct Counting;

static ALLOCS: AtomicUsize = AtomicUsize::new(0);
thread_local! {
    // Count only the measured thread: the test harness allocates on its own threads.
    static COUNT_HERE: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
}

fn counting() -> bool {
    COUNT_HERE.with(|c| c.get())
}

// SAFETY: forwards to the system allocator; only counts.
#[allow(unsafe_code)]
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        if counting() {
            ALLOCS.fetch_add(1, Ordering::Relaxed);
        }
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        // SAFETY: same contract as the caller's.
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 {
        if counting() {
            ALLOCS.fetch_add(1, Ordering::Relaxed);
        }
        // SAFETY: same contract as the caller's.
        unsafe { System.realloc(p, l, n) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn step_outputs_and_gust_feeding_do_not_allocate() {
    let mut p = ModelParams::duke_hale();
    // Drive strips into stall so the stall states are exercised too.
    p.aero.polar.stall_angle_rad = 1.0f64.to_radians();
    let flow = Flow {
        airspeed_mps: 18.5,
        theta0_rad: 2f64.to_radians(),
    };
    let gust = GustInput::uniform(GustSignal::Sampled(SampledGust::with_capacity(4096)));
    let mut m = Model::new(p, flow, gust).expect("model");
    // Warm up outside the measured window.
    for _ in 0..16 {
        m.step().expect("step");
    }
    let before = ALLOCS.load(Ordering::SeqCst);
    COUNT_HERE.with(|c| c.set(true));
    let mut acc = 0.0;
    for i in 0..20_000u32 {
        if i % 8 == 0 {
            let t = f64::from(i) / 2048.0 + 0.01;
            if let GustSignal::Sampled(s) = &mut m.gust_mut().signal {
                s.push(t, 0.02 * (t * 70.0).sin()).expect("push");
            }
            acc += m.outputs().tip_flap_accel_mps2;
        }
        m.step().expect("step");
    }
    COUNT_HERE.with(|c| c.set(false));
    let after = ALLOCS.load(Ordering::SeqCst);
    assert!(acc.is_finite());
    assert_eq!(after - before, 0, "allocations during 20 000 steps");
}
