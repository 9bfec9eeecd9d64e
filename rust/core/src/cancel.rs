//! Cooperative interruption of long computations (Ctrl-C from Python, a cancelled batch).
//!
//! A caller installs an interruption check for the current thread with [`with_check`]; long loops
//! in the core (integrator steps, Newton iterations, continuation points, Stokeslet assembly)
//! call [`check`], which returns [`CoreError::Interrupted`] once the installed check says so.
//! Without an installed check, [`check`] is a cheap no-op, so library users that never cancel pay
//! nothing. The check is per thread: a batch installs its cancel flag on each of its pool's
//! threads.

use crate::error::{CoreError, Result};
use std::cell::RefCell;
use std::rc::Rc;
use std::sync::atomic::{AtomicBool, Ordering};

type Check = Rc<dyn Fn() -> bool>;

thread_local! {
    static CURRENT: RefCell<Option<Check>> = const { RefCell::new(None) };
}

/// Restores the previous check when dropped (also when the work panics).
struct Restore(Option<Check>);

impl Drop for Restore {
    fn drop(&mut self) {
        let previous = self.0.take();
        CURRENT.with(|c| *c.borrow_mut() = previous);
    }
}

/// Run `work` with `interrupted` as this thread's interruption check. `interrupted` may be called
/// often (every integrator step): make it cheap or rate-limit it.
pub fn with_check<T>(interrupted: impl Fn() -> bool + 'static, work: impl FnOnce() -> T) -> T {
    let previous = CURRENT.with(|c| c.borrow_mut().replace(Rc::new(interrupted)));
    let _restore = Restore(previous);
    work()
}

/// Run `work` with the flag `cancel` as this thread's interruption check.
pub fn with_flag<T>(cancel: &std::sync::Arc<AtomicBool>, work: impl FnOnce() -> T) -> T {
    let flag = cancel.clone();
    with_check(move || flag.load(Ordering::Relaxed), work)
}

/// Whether the installed check reports an interruption (false when none is installed).
pub fn interrupted() -> bool {
    CURRENT.with(|c| c.borrow().as_ref().map(|check| check())).unwrap_or(false)
}

/// `Err(CoreError::Interrupted)` when the computation on this thread has been interrupted.
pub fn check() -> Result<()> {
    if interrupted() {
        Err(CoreError::Interrupted)
    } else {
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::Arc;

    #[test]
    fn a_flag_interrupts_and_is_removed_afterwards() {
        assert!(check().is_ok());
        let flag = Arc::new(AtomicBool::new(false));
        with_flag(&flag, || {
            assert!(check().is_ok());
            flag.store(true, Ordering::Relaxed);
            assert_eq!(check(), Err(CoreError::Interrupted));
            // nested checks restore the outer one
            with_check(|| false, || assert!(check().is_ok()));
            assert_eq!(check(), Err(CoreError::Interrupted));
        });
        assert!(check().is_ok());
    }
}
