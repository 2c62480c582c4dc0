//! The test binary's allocator: the system allocator, noting per thread the largest single
//! request and the peak of the bytes the thread holds, so that a reader's allocations can be
//! bounded by what its input justifies (tests/damaged_mcap.rs, tests/fuzz.rs).
//!
//! On a thread that has a context (a fuzz input's, [`measured_as`]) a request above
//! [`REFUSED`] is refused after saying which input made it, so that a runaway length turns into
//! an abort that names the input, not a machine out of memory. Other threads are only counted.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::{Cell, RefCell};
use std::io::Write;

/// Requests above this size are refused on a thread with a context.
const REFUSED: usize = 1 << 30;

struct Counting;

#[global_allocator]
static ALLOCATOR: Counting = Counting;

thread_local! {
    static LARGEST: Cell<usize> = const { Cell::new(0) };
    static LIVE: Cell<isize> = const { Cell::new(0) };
    static PEAK: Cell<isize> = const { Cell::new(0) };
    static CONTEXT: RefCell<String> = const { RefCell::new(String::new()) };
}

/// What a closure allocated on its thread.
#[derive(Clone, Copy, Debug)]
pub struct Usage {
    /// The largest single request, in bytes.
    pub largest: usize,
    /// The most bytes held at once, counted from the start of the closure.
    pub peak: isize,
}

/// Runs `f` and returns its result with what it allocated on this thread.
pub fn measured<T>(f: impl FnOnce() -> T) -> (T, Usage) {
    LARGEST.with(|l| l.set(0));
    LIVE.with(|l| l.set(0));
    PEAK.with(|p| p.set(0));
    let r = f();
    let usage = Usage {
        largest: LARGEST.with(Cell::get),
        peak: PEAK.with(Cell::get),
    };
    (r, usage)
}

/// As [`measured`], with `context` naming the input in a refusal; the context stays set for
/// the rest of the thread (a fuzz input has a thread of its own).
pub fn measured_as<T>(context: String, f: impl FnOnce() -> T) -> (T, Usage) {
    CONTEXT.with(|c| *c.borrow_mut() = context);
    measured(f)
}

/// Counts a request; false when it is to be refused.
fn note(grow: isize, size: usize) -> bool {
    let _ = LARGEST.try_with(|l| l.set(l.get().max(size)));
    let _ = LIVE.try_with(|live| {
        let now = live.get() + grow;
        live.set(now);
        let _ = PEAK.try_with(|p| p.set(p.get().max(now)));
    });
    if size <= REFUSED {
        return true;
    }
    let refused = CONTEXT.try_with(|c| match c.try_borrow() {
        Ok(c) if !c.is_empty() => {
            let _ = writeln!(std::io::stderr(), "refused an allocation of {size} bytes: {c}");
            true
        }
        _ => false,
    });
    !refused.unwrap_or(false)
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if !note(layout.size() as isize, layout.size()) {
            return std::ptr::null_mut();
        }
        unsafe { System.alloc(layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        if !note(layout.size() as isize, layout.size()) {
            return std::ptr::null_mut();
        }
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        if !note(new_size as isize - layout.size() as isize, new_size) {
            return std::ptr::null_mut();
        }
        unsafe { System.realloc(ptr, layout, new_size) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        let _ = LIVE.try_with(|live| live.set(live.get() - layout.size() as isize));
        unsafe { System.dealloc(ptr, layout) }
    }
}
