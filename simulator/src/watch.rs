//! Waiting on an emulator thread's shared state: the one loop that the pty
//! emulators' `wait_*` methods share.

use std::sync::{Condvar, Mutex, PoisonError};
use std::time::{Duration, Instant};

/// Longest sleep between two looks at the state, so that predicates on time
/// (a quiet period) are seen without a notification.
const POLL: Duration = Duration::from_millis(10);

/// Waits until `done(state, now)` holds, at most `timeout`; returns whether
/// it did. `changed` is notified by the thread whenever `state` changes. A
/// poisoned lock is used as is: the emulator threads update a few fields at a
/// time, so a panic cannot leave the state half-written.
pub(crate) fn wait_until<T>(
    state: &Mutex<T>,
    changed: &Condvar,
    timeout: Duration,
    mut done: impl FnMut(&T, Instant) -> bool,
) -> bool {
    let deadline = Instant::now() + timeout;
    let mut st = state.lock().unwrap_or_else(PoisonError::into_inner);
    loop {
        let now = Instant::now();
        if done(&st, now) {
            return true;
        }
        if now >= deadline {
            return false;
        }
        st = changed
            .wait_timeout(st, POLL.min(deadline - now))
            .unwrap_or_else(PoisonError::into_inner)
            .0;
    }
}
