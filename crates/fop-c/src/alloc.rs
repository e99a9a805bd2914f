//! The recycling global allocator of the fopd client (`fopd::alloc`), installed as this
//! library's global allocator with the feature `global-allocator` (the installed libraries
//! are built with it: scripts/install-c.sh), and the C call that prepares a realtime thread.

pub use fopd::alloc::{Recycling, prime};

#[cfg(feature = "global-allocator")]
#[global_allocator]
static GLOBAL: Recycling<std::alloc::System> = Recycling(std::alloc::System);

/// Prepares the calling thread for the realtime calls: fills its block lists (see
/// `fop_client_register`, which does this for the thread that registers). Call it once on a
/// realtime thread that did not register the grasp itself. Allocates.
#[unsafe(no_mangle)]
pub extern "C" fn fop_prepare_thread() {
    let _ = std::panic::catch_unwind(prime);
}
