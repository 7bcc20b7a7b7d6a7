//! Zero allocations on the decision path, counted: a global allocator that
//! counts every allocation made on the thread under test while counting is
//! on. The only test of its binary.

mod common;

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicUsize, Ordering};

use common::{Coin, Random};
use sapsom_infer::Policy;

struct Counting;

static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

thread_local! {
    // `const` and no destructor: reading it never allocates.
    static COUNTING: Cell<bool> = const { Cell::new(false) };
}

fn count() {
    if COUNTING.with(Cell::get) {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
    }
}

// SAFETY: every call is forwarded to the system allocator unchanged.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count();
        unsafe { System.alloc(layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        count();
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count();
        unsafe { System.realloc(ptr, layout, new_size) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// Allocations made by `f` on this thread.
fn allocations(f: impl FnOnce()) -> usize {
    let before = ALLOCATIONS.load(Ordering::Relaxed);
    COUNTING.with(|c| c.set(true));
    f();
    COUNTING.with(|c| c.set(false));
    ALLOCATIONS.load(Ordering::Relaxed) - before
}

#[test]
fn ten_thousand_decisions_allocate_nothing() {
    // The counter counts: one boxed value is one allocation.
    assert_eq!(
        allocations(|| drop(std::hint::black_box(Box::new(1u64)))),
        1
    );

    let mut coin = Coin(99);
    for weighted in [false, true] {
        let p = Random::new(&mut coin, 16, 16, 4, weighted);
        let buffer = p.encode("value");
        let states: Vec<[f32; 4]> = (0..10_000)
            .map(|k| {
                let scale = if k % 1000 == 999 { 1e30 } else { 1.0 };
                [0; 4].map(|_| coin.uniform() * scale)
            })
            .collect();
        let mut actions = vec![0usize; states.len()];
        let n = allocations(|| {
            let policy = Policy::from_bytes(buffer.bytes()).expect("valid");
            for (a, u) in actions.iter_mut().zip(&states) {
                *a = policy.decide(u).expect("ok");
            }
        });
        assert_eq!(
            n, 0,
            "allocations over 10,000 decisions (weighted: {weighted})"
        );
        // The decisions were made (not optimised away): they vary.
        assert!(actions.iter().any(|&a| a != actions[0]) || p.n_actions == 1);
    }
}
