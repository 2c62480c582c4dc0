//! The one worker pool of the tool, and one input's work in a batch kept from taking the
//! batch down with it.

use std::any::Any;
use std::cell::{Cell, RefCell};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Mutex;

/// Runs `work(state, k)` for every k in 0..`n` on up to `jobs` threads and returns the results
/// in order. Each worker first makes its own state with `init` (an ONNX Runtime session, say);
/// a worker whose `init` gives `None` takes no items and leaves them to the others, so items no
/// worker reached come back `None`. An item whose work panics gets `panicked(k, message)` as its
/// result and its worker goes on with the next.
pub fn pool<S, T: Send>(
    n: usize,
    jobs: usize,
    init: impl Fn() -> Option<S> + Sync,
    work: impl Fn(&mut S, usize) -> T + Sync,
    panicked: impl Fn(usize, String) -> T + Sync,
) -> Vec<Option<T>> {
    pool_until(n, jobs, init, work, panicked, |_| false)
}

/// [`pool`] that hands out no new item once a result `halts` the batch: a failure that every
/// later item would meet the same way (a full disk), so the batch ends with one such failure
/// per worker instead of one per input. Items already started finish; those not started come
/// back `None`.
pub fn pool_until<S, T: Send>(
    n: usize,
    jobs: usize,
    init: impl Fn() -> Option<S> + Sync,
    work: impl Fn(&mut S, usize) -> T + Sync,
    panicked: impl Fn(usize, String) -> T + Sync,
    halts: impl Fn(&T) -> bool + Sync,
) -> Vec<Option<T>> {
    let next = AtomicUsize::new(0);
    let halted = AtomicBool::new(false);
    let results: Mutex<Vec<Option<T>>> = Mutex::new((0..n).map(|_| None).collect());
    std::thread::scope(|scope| {
        for _ in 0..jobs.clamp(1, n.max(1)) {
            scope.spawn(|| {
                let Some(mut state) = init() else { return };
                while !halted.load(Ordering::Relaxed) {
                    let k = next.fetch_add(1, Ordering::Relaxed);
                    if k >= n {
                        break;
                    }
                    let r = isolated(|| work(&mut state, k)).unwrap_or_else(|p| panicked(k, p));
                    if halts(&r) {
                        halted.store(true, Ordering::Relaxed);
                    }
                    // Every critical section is one store: a poisoned lock is still consistent.
                    results.lock().unwrap_or_else(|p| p.into_inner())[k] = Some(r);
                }
            });
        }
    });
    results.into_inner().unwrap_or_else(|p| p.into_inner())
}

/// [`pool`] without per-worker state: every item is worked on.
pub fn for_each<T: Send>(
    n: usize,
    jobs: usize,
    work: impl Fn(usize) -> T + Sync,
    panicked: impl Fn(usize, String) -> T + Sync,
) -> Vec<T> {
    pool(n, jobs, || Some(()), |_, k| work(k), panicked)
        .into_iter()
        .map(|r| r.expect("a worker without state reaches every item"))
        .collect()
}

thread_local! {
    /// Whether this thread runs [`isolated`] work, and where its last panic was raised.
    static ISOLATING: Cell<bool> = const { Cell::new(false) };
    static PANICKED_AT: RefCell<Option<String>> = const { RefCell::new(None) };
}

/// Runs `work`, turning a panic into its message, so a batch can report it as that input's
/// failure and go on. Whatever `work` owned is dropped while unwinding, so an unfinished
/// output file is removed as on any error. With [`install_panic_hook`], the message names the
/// source line and nothing else is printed.
pub fn isolated<T>(work: impl FnOnce() -> T) -> Result<T, String> {
    let outer = ISOLATING.with(|i| i.replace(true));
    let r = catch_unwind(AssertUnwindSafe(work)).map_err(|payload| {
        PANICKED_AT
            .with(|p| p.borrow_mut().take())
            .unwrap_or_else(|| panic_text(payload.as_ref()))
    });
    ISOLATING.with(|i| i.set(outer));
    r
}

/// A panic as one line: "MESSAGE (at FILE:LINE)".
fn panic_line(info: &std::panic::PanicHookInfo<'_>) -> String {
    let text = panic_text(info.payload());
    match info.location() {
        Some(l) => format!("{text} (at {}:{})", l.file(), l.line()),
        None => text,
    }
}

/// Replaces the default panic message (several lines, a backtrace hint) by one line. A panic in
/// [`isolated`] work prints nothing: the batch reports it as that input's failure, with the
/// source line. Anywhere else it prints `seastate: internal error: ...`.
pub fn install_panic_hook() {
    std::panic::set_hook(Box::new(|info| {
        let line = panic_line(info);
        if ISOLATING.with(Cell::get) {
            PANICKED_AT.with(|p| *p.borrow_mut() = Some(line));
        } else {
            eprintln!(
                "seastate: internal error: {line}; this is a bug, please report it with the command line"
            );
        }
    }));
}

/// The message a panic was raised with.
pub fn panic_text(payload: &(dyn Any + Send)) -> String {
    if let Some(s) = payload.downcast_ref::<&str>() {
        (*s).to_string()
    } else if let Some(s) = payload.downcast_ref::<String>() {
        s.clone()
    } else {
        "a panic without a message".to_string()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_item_is_done_once_in_order_and_a_panic_stays_with_its_item() {
        let out = for_each(
            50,
            4,
            |k| {
                assert!(k != 17, "item {k} is bad");
                Ok(k * 2)
            },
            |k, p| Err(format!("{k}: {p}")),
        );
        assert_eq!(out.len(), 50);
        for (k, r) in out.iter().enumerate() {
            match r {
                Ok(v) => assert_eq!(*v, 2 * k),
                Err(e) => assert_eq!((k, e.as_str()), (17, "17: item 17 is bad")),
            }
        }
    }

    #[test]
    fn workers_without_state_leave_their_items_to_the_others() {
        let made = AtomicUsize::new(0);
        // Only the first worker gets a state; it does every item.
        let out = pool(
            10,
            3,
            || (made.fetch_add(1, Ordering::Relaxed) == 0).then_some(()),
            |_, k| k,
            |_, _| usize::MAX,
        );
        assert_eq!(out, (0..10).map(Some).collect::<Vec<_>>());
        // No worker at all: nothing is done, and that is visible.
        let out = pool(3, 2, || None::<()>, |_, k| k, |_, _| 0);
        assert_eq!(out, vec![None, None, None]);
    }

    #[test]
    fn a_panic_becomes_its_message_and_a_value_passes_through() {
        assert_eq!(isolated(|| 7), Ok(7));
        let e = isolated(|| -> u8 { panic!("bad input {}", 3) }).unwrap_err();
        assert_eq!(e, "bad input 3");
        let e = isolated(|| -> u8 { std::panic::panic_any(5u32) }).unwrap_err();
        assert_eq!(e, "a panic without a message");
    }

    #[test]
    fn a_halting_result_stops_the_batch_and_leaves_the_rest_unstarted() {
        // One worker: items run in order, so exactly those after the halting one are left.
        let out = pool_until(10, 1, || Some(()), |_, k| k, |_, _| usize::MAX, |&r| r == 3);
        assert_eq!(out[..4], [Some(0), Some(1), Some(2), Some(3)]);
        assert!(out[4..].iter().all(Option::is_none), "{out:?}");
        // Several workers: every item handed out before the halting one is done, and the
        // others stop after the item each holds. Items take 2 ms, so without the halt 200 of
        // them on 4 workers run for 100 ms; only a worker held off the CPU for tens of
        // milliseconds between item 20's start and its result could reach item 100.
        let slow = |_: &mut (), k: usize| {
            if k != 20 {
                std::thread::sleep(std::time::Duration::from_millis(2));
            }
            k
        };
        let out = pool_until(200, 4, || Some(()), slow, |_, _| usize::MAX, |&r| r == 20);
        assert_eq!(out[20], Some(20));
        assert!(out.iter().flatten().count() < 100, "{out:?}");
        assert!(
            out[..20].iter().all(Option::is_some),
            "items before the halt were all taken"
        );
    }
}
