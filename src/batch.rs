//! One input's work in a batch, kept from taking the batch down with it.

use std::any::Any;
use std::panic::{catch_unwind, AssertUnwindSafe};

/// Runs `work`, turning a panic into its message, so a batch can report it as that input's
/// failure and go on. Whatever `work` owned is dropped while unwinding, so an unfinished
/// output file is removed as on any error. The panic hook has already printed the panic.
pub fn isolated<T>(work: impl FnOnce() -> T) -> Result<T, String> {
    catch_unwind(AssertUnwindSafe(work)).map_err(|payload| panic_text(payload.as_ref()))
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
    fn a_panic_becomes_its_message_and_a_value_passes_through() {
        assert_eq!(isolated(|| 7), Ok(7));
        let e = isolated(|| -> u8 { panic!("bad input {}", 3) }).unwrap_err();
        assert_eq!(e, "bad input 3");
        let e = isolated(|| -> u8 { std::panic::panic_any(5u32) }).unwrap_err();
        assert_eq!(e, "a panic without a message");
    }
}
