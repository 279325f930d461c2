//! The tests that set the process-wide FMA policy ([`cayley_runtime::fma::set_policy`]): the
//! fused/unfused dispatch of the generated kernels, the C kernels against the Rust ones, the
//! split kernels against the unsplit ones and the lane kernels against the scalar ones, all bit
//! for bit. In a binary of their own, and each test holds [`lock_policy`] for its whole run, so no other test sees a policy it did not set.

use std::sync::{Mutex, MutexGuard, PoisonError};

use cayley_runtime::fma::{self, FmaPolicy};

mod c_kernels;
mod fma_dispatch;
mod lane_kernels;
mod split_kernels;

/// The policy is held for one test: taken by [`lock_policy`], back at [`FmaPolicy::Auto`] when
/// dropped (also when the test panics).
pub(crate) struct PolicyLock {
    _guard: MutexGuard<'static, ()>,
}

/// Serializes the tests of this binary that set the policy, starting each at `Auto`.
pub(crate) fn lock_policy() -> PolicyLock {
    static LOCK: Mutex<()> = Mutex::new(());
    let guard = LOCK.lock().unwrap_or_else(PoisonError::into_inner);
    fma::set_policy(FmaPolicy::Auto);
    PolicyLock { _guard: guard }
}

impl Drop for PolicyLock {
    fn drop(&mut self) {
        fma::set_policy(FmaPolicy::Auto);
    }
}
