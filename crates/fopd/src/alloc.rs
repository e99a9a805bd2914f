//! A global allocator that recycles small blocks per thread, so that the fopd client's steady
//! state never reaches `malloc`.
//!
//! iceoryx2 0.10 boxes a small reference-counted state for every request it loans
//! (`RequestMutUninit::new` → `Rc::new`, about 50 bytes) and frees it when the response
//! has been taken: one allocation and one free per request, in any client. This allocator
//! keeps up to 64 freed blocks of each small size class in a per-thread free list and
//! serves the next allocation of that class from it: a pop from a thread-local list, with no
//! lock, no system call and no `malloc`. Registering a grasp loans (and frees) a request and
//! [`prime`]s the registering thread's lists, so they hold the blocks every later request
//! needs before the control loop starts.
//!
//! A Rust controller installs it in its binary:
//! ```
//! #[global_allocator]
//! static GLOBAL: fopd::alloc::Recycling<std::alloc::System> =
//!     fopd::alloc::Recycling(std::alloc::System);
//! # fn main() {}
//! ```
//! after which [`Client`](crate::Client)'s `solve`, `send` and `poll` allocate nothing that
//! reaches the system allocator (`tests/client_realtime.rs` counts it). The C library
//! installs it itself (`fop-c`, feature `global-allocator`). Blocks of the small classes are
//! always taken from and returned to the inner allocator with the class's size and
//! alignment, so a block may be freed on another thread than the one that allocated it, and
//! a thread's cached blocks are returned when it exits.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

/// Block sizes served from the per-thread lists (alignment up to [`ALIGN`]).
const CLASSES: [usize; 4] = [16, 32, 64, 128];
/// Alignment of every small block.
const ALIGN: usize = 16;
/// Most blocks kept per class and thread.
const CAP: usize = 64;

/// Recycles small blocks per thread on top of the inner allocator `A` (which must hand out
/// blocks that `System` can free: a wrapper of `System`, as a counting allocator is).
pub struct Recycling<A>(pub A);

struct Cache {
    heads: [Cell<*mut u8>; 4],
    counts: [Cell<usize>; 4],
}

impl Drop for Cache {
    fn drop(&mut self) {
        for (k, head) in self.heads.iter().enumerate() {
            let mut p = head.replace(std::ptr::null_mut());
            while !p.is_null() {
                // SAFETY: every block on the list came from the inner allocator with this
                // class layout and stores the next block's address in its first word.
                unsafe {
                    let next = p.cast::<*mut u8>().read();
                    System.dealloc(p, class_layout(k));
                    p = next;
                }
            }
            self.counts[k].set(0);
        }
    }
}

thread_local! {
    /// Set while this thread works on its list: an allocation made meanwhile (the standard
    /// library registering the list's destructor on first use) bypasses the list.
    static BUSY: Cell<bool> = const { Cell::new(false) };
    static CACHE: Cache = const {
        Cache {
            heads: [
                Cell::new(std::ptr::null_mut()),
                Cell::new(std::ptr::null_mut()),
                Cell::new(std::ptr::null_mut()),
                Cell::new(std::ptr::null_mut()),
            ],
            counts: [Cell::new(0), Cell::new(0), Cell::new(0), Cell::new(0)],
        }
    };
}

fn class(layout: &Layout) -> Option<usize> {
    if layout.align() > ALIGN {
        return None;
    }
    CLASSES.iter().position(|&c| layout.size() <= c)
}

fn class_layout(k: usize) -> Layout {
    // SAFETY: the class sizes are non-zero multiples of the power-of-two ALIGN.
    unsafe { Layout::from_size_align_unchecked(CLASSES[k], ALIGN) }
}

/// Runs `f` on this thread's list unless the thread is already inside one (or exiting).
fn with_cache<R>(fallback: R, f: impl FnOnce(&Cache) -> R) -> R {
    match BUSY.try_with(|b| b.replace(true)) {
        Ok(false) => {
            let r = CACHE.try_with(f).unwrap_or(fallback);
            let _ = BUSY.try_with(|b| b.set(false));
            r
        }
        _ => fallback,
    }
}

impl<A: GlobalAlloc> Recycling<A> {
    fn pop(k: usize) -> *mut u8 {
        with_cache(std::ptr::null_mut(), |c| {
            let p = c.heads[k].get();
            if !p.is_null() {
                // SAFETY: a listed block stores the next block's address first.
                c.heads[k].set(unsafe { p.cast::<*mut u8>().read() });
                c.counts[k].set(c.counts[k].get() - 1);
            }
            p
        })
    }

    /// Keeps `p` for reuse; false if the list is full or the thread is exiting.
    fn push(k: usize, p: *mut u8) -> bool {
        with_cache(false, |c| {
            if c.counts[k].get() >= CAP {
                return false;
            }
            // SAFETY: `p` is a block of at least 16 bytes, aligned to 16, no longer used.
            unsafe { p.cast::<*mut u8>().write(c.heads[k].get()) };
            c.heads[k].set(p);
            c.counts[k].set(c.counts[k].get() + 1);
            true
        })
    }
}

// SAFETY: small blocks always come from the inner allocator with their class layout (and go
// back to it with the same layout, here or in `Cache::drop`); others are passed through.
unsafe impl<A: GlobalAlloc> GlobalAlloc for Recycling<A> {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        match class(&layout) {
            Some(k) => {
                let p = Self::pop(k);
                if p.is_null() {
                    // SAFETY: a valid non-zero layout.
                    unsafe { self.0.alloc(class_layout(k)) }
                } else {
                    p
                }
            }
            // SAFETY: forwarded.
            None => unsafe { self.0.alloc(layout) },
        }
    }

    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        match class(&layout) {
            Some(k) => {
                let p = Self::pop(k);
                if p.is_null() {
                    // SAFETY: a valid non-zero layout.
                    unsafe { self.0.alloc_zeroed(class_layout(k)) }
                } else {
                    // SAFETY: the block has CLASSES[k] ≥ layout.size() bytes.
                    unsafe { p.write_bytes(0, layout.size()) };
                    p
                }
            }
            // SAFETY: forwarded.
            None => unsafe { self.0.alloc_zeroed(layout) },
        }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        match class(&layout) {
            Some(k) => {
                if !Self::push(k, ptr) {
                    // SAFETY: small blocks are allocated with their class layout.
                    unsafe { self.0.dealloc(ptr, class_layout(k)) }
                }
            }
            // SAFETY: forwarded.
            None => unsafe { self.0.dealloc(ptr, layout) },
        }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        // SAFETY: the caller guarantees a valid layout for `new_size` with this alignment.
        let new = unsafe { Layout::from_size_align_unchecked(new_size, layout.align()) };
        match (class(&layout), class(&new)) {
            // SAFETY: forwarded; neither block belongs to a class.
            (None, None) => unsafe { self.0.realloc(ptr, layout, new_size) },
            (Some(a), Some(b)) if a == b => ptr,
            _ => {
                // SAFETY: allocate, copy the common prefix, free: the GlobalAlloc contract.
                unsafe {
                    let p = self.alloc(new);
                    if !p.is_null() {
                        std::ptr::copy_nonoverlapping(ptr, p, layout.size().min(new_size));
                        self.dealloc(ptr, layout);
                    }
                    p
                }
            }
        }
    }
}

/// Blocks of each small class put on the calling thread's lists by [`prime`].
const PRIME: usize = 4;

/// Fills the calling thread's lists with 4 blocks of every small class (allocated
/// and freed through the global allocator), so the first requests after registration find
/// their blocks there too. A no-op in effect when the global allocator is not [`Recycling`].
/// [`Client`](crate::Client)'s register calls it; call it on a realtime thread that did not
/// register the grasp itself.
pub fn prime() {
    let mut blocks = [[std::ptr::null_mut::<u8>(); PRIME]; CLASSES.len()];
    for (k, row) in blocks.iter_mut().enumerate() {
        for b in row.iter_mut() {
            // SAFETY: a valid non-zero layout.
            *b = unsafe { std::alloc::alloc(class_layout(k)) };
        }
    }
    for (k, row) in blocks.iter().enumerate() {
        for &b in row {
            if !b.is_null() {
                // SAFETY: allocated above with this layout.
                unsafe { std::alloc::dealloc(b, class_layout(k)) };
            }
        }
    }
}
