//! Heap allocations counted, and kept out of flight (DESIGN §12, issue 14). Every stage
//! binary installs [`CountingAllocator`] as its global allocator; its count rides on every
//! heartbeat, and the supervisor reports how many a stage made over the flight's steady
//! state (`target.stages[].allocations_steady`).
//!
//! Why it also recycles: the stages' own code allocates nothing per frame (its buffers are
//! made before the flight), but iceoryx2 0.10 does: every loaned sample carries a small
//! reference-counted state (`ChunkMutSharedState`, 56 bytes here, measured with heaptrack),
//! allocated at the loan and freed at the send — one allocation per send, which no API of
//! that version avoids. So small blocks (up to 256 bytes) that a process frees are kept on
//! free lists by size class and handed out again: in the steady state every such block is
//! one the warm-up gave back, the system allocator (its locks, `brk`/`mmap`, fresh pages)
//! is never called, and what is counted — calls that reach the system allocator — stays
//! at zero. A pool taken from and given back to in O(1) is how flight software allocates
//! in flight when it must.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::UnsafeCell;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

static ALLOCATIONS: AtomicU64 = AtomicU64::new(0);
static RECYCLED: AtomicU64 = AtomicU64::new(0);

/// Size classes of the recycled blocks, all aligned to [`POOL_ALIGN`].
const CLASS_BYTES: [usize; 5] = [16, 32, 64, 128, 256];
const POOL_ALIGN: usize = 16;
/// Blocks kept per class at most (1 MiB for the largest class): a burst of frees beyond
/// that goes back to the system.
const KEPT_PER_CLASS: usize = 4096;

/// A free list of one size class: freed blocks linked through their first word, under a
/// spin lock (held for a few instructions; a stage is one thread in flight).
struct FreeList {
    locked: AtomicBool,
    head: UnsafeCell<*mut u8>,
    len: UnsafeCell<usize>,
}

// SAFETY: `head` and `len` are touched only under `locked`.
unsafe impl Sync for FreeList {}

impl FreeList {
    const fn new() -> Self {
        FreeList { locked: AtomicBool::new(false), head: UnsafeCell::new(std::ptr::null_mut()), len: UnsafeCell::new(0) }
    }

    fn with<R>(&self, f: impl FnOnce(&mut *mut u8, &mut usize) -> R) -> R {
        while self.locked.compare_exchange_weak(false, true, Ordering::Acquire, Ordering::Relaxed).is_err() {
            std::hint::spin_loop();
        }
        // SAFETY: the lock is ours until the store below.
        let r = unsafe { f(&mut *self.head.get(), &mut *self.len.get()) };
        self.locked.store(false, Ordering::Release);
        r
    }

    fn pop(&self) -> Option<*mut u8> {
        self.with(|head, len| {
            let block = *head;
            if block.is_null() {
                return None;
            }
            // SAFETY: a block on the list holds the next one's address in its first word.
            *head = unsafe { *(block as *mut *mut u8) };
            *len -= 1;
            Some(block)
        })
    }

    /// Keeps a freed block; false when the list is full (the caller frees it).
    fn push(&self, block: *mut u8) -> bool {
        self.with(|head, len| {
            if *len >= KEPT_PER_CLASS {
                return false;
            }
            // SAFETY: the block is free, at least 16 bytes and aligned to 16.
            unsafe { *(block as *mut *mut u8) = *head };
            *head = block;
            *len += 1;
            true
        })
    }
}

static FREE_LISTS: [FreeList; CLASS_BYTES.len()] = [const { FreeList::new() }; CLASS_BYTES.len()];

/// The size class a layout is served from, if any.
fn class_of(size: usize, align: usize) -> Option<usize> {
    if align > POOL_ALIGN {
        return None;
    }
    CLASS_BYTES.iter().position(|&bytes| size <= bytes)
}

fn class_layout(class: usize) -> Layout {
    // SAFETY: a power-of-two alignment and a size that is a multiple of it.
    unsafe { Layout::from_size_align_unchecked(CLASS_BYTES[class], POOL_ALIGN) }
}

/// The system allocator, counting every call that reaches it, with small blocks recycled
/// (see the module's note).
pub struct CountingAllocator;

impl CountingAllocator {
    fn take(class: usize) -> *mut u8 {
        if let Some(block) = FREE_LISTS[class].pop() {
            RECYCLED.fetch_add(1, Ordering::Relaxed);
            return block;
        }
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        // SAFETY: a valid, non-zero layout.
        unsafe { System.alloc(class_layout(class)) }
    }

    fn give_back(class: usize, block: *mut u8) {
        if !FREE_LISTS[class].push(block) {
            // SAFETY: the block came from the system with this class's layout.
            unsafe { System.dealloc(block, class_layout(class)) }
        }
    }
}

// SAFETY: every block is either the system's (with the layout it was asked with, or its
// class's layout for small blocks — chosen from the layout alone, so alloc and dealloc
// always agree) or one of those recycled whole.
unsafe impl GlobalAlloc for CountingAllocator {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        match class_of(layout.size(), layout.align()) {
            Some(class) => Self::take(class),
            None => {
                ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
                // SAFETY: the caller's contract, passed on.
                unsafe { System.alloc(layout) }
            }
        }
    }

    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        match class_of(layout.size(), layout.align()) {
            Some(class) => {
                let block = Self::take(class);
                if !block.is_null() {
                    // SAFETY: the block holds at least `layout.size()` bytes.
                    unsafe { block.write_bytes(0, layout.size()) };
                }
                block
            }
            None => {
                ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
                // SAFETY: the caller's contract, passed on (large zeroed blocks keep the
                // system's untouched zero pages).
                unsafe { System.alloc_zeroed(layout) }
            }
        }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        match class_of(layout.size(), layout.align()) {
            Some(class) => Self::give_back(class, ptr),
            // SAFETY: the caller's contract, passed on.
            None => unsafe { System.dealloc(ptr, layout) },
        }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        let (old, new) = (class_of(layout.size(), layout.align()), class_of(new_size, layout.align()));
        match (old, new) {
            // Still fits its block.
            (Some(a), Some(b)) if a == b => ptr,
            (None, None) => {
                ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
                // SAFETY: the caller's contract, passed on.
                unsafe { System.realloc(ptr, layout, new_size) }
            }
            _ => {
                // SAFETY: the caller's contract: `new_size` with this alignment is a valid layout.
                let new_layout = unsafe { Layout::from_size_align_unchecked(new_size, layout.align()) };
                // SAFETY: a fresh block of the new layout, the old one's bytes copied, then freed.
                unsafe {
                    let block = self.alloc(new_layout);
                    if !block.is_null() {
                        std::ptr::copy_nonoverlapping(ptr, block, layout.size().min(new_size));
                        self.dealloc(ptr, layout);
                    }
                    block
                }
            }
        }
    }
}

/// Fills every size class's free list with `per_class` blocks from the system, before the
/// flight: in flight a stage may hold more than one small block at once (a loaned sample
/// while a send waits on a full consumer and a heartbeat is loaned meanwhile), and the
/// first time it does, the block would otherwise come from the system — once, mid-flight
/// (seen: one allocation in the emulator's steady state, under back-pressure).
pub fn reserve_small_blocks(per_class: usize) {
    for (class, list) in FREE_LISTS.iter().enumerate() {
        for _ in 0..per_class.min(KEPT_PER_CLASS) {
            ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
            // SAFETY: a valid, non-zero layout.
            let block = unsafe { System.alloc(class_layout(class)) };
            if block.is_null() || !list.push(block) {
                if !block.is_null() {
                    // SAFETY: just allocated with this layout.
                    unsafe { System.dealloc(block, class_layout(class)) };
                }
                break;
            }
        }
    }
}

/// Blocks of each size class a stage reserves before its flight.
pub const RESERVED_PER_CLASS: usize = 64;

/// Calls that reached the system allocator so far in this process (0 forever where
/// [`CountingAllocator`] is not the global allocator — every stage binary installs it,
/// and `tests/tests/no_allocation.rs` would see a stage's count never move at start).
pub fn allocations() -> u64 {
    ALLOCATIONS.load(Ordering::Relaxed)
}

/// Small blocks handed out again from the free lists so far.
pub fn recycled() -> u64 {
    RECYCLED.load(Ordering::Relaxed)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The test binary's own global allocator is the system's: only the calls made here
    /// go through this one, so the counts move by exactly what they do.
    #[test]
    fn a_freed_small_block_is_handed_out_again_and_only_the_system_calls_count() {
        let a = CountingAllocator;
        let small = Layout::from_size_align(48, 8).unwrap();
        let (allocs, recycled_before) = (allocations(), recycled());
        // SAFETY: plain allocate / grow / free of our own blocks, each freed with its layout.
        unsafe {
            let p = a.alloc(small);
            assert_eq!(allocations() - allocs, 1, "an empty pool: from the system");
            a.dealloc(p, small);
            let q = a.alloc(Layout::from_size_align(40, 8).unwrap());
            assert_eq!(q, p, "the same class: the freed block again");
            q.write_bytes(7, 40);
            assert_eq!((allocations() - allocs, recycled() - recycled_before), (1, 1));
            let q = a.realloc(q, Layout::from_size_align(40, 8).unwrap(), 60);
            assert_eq!(q, p, "60 bytes still fit the 64-byte block");
            let big = a.realloc(q, Layout::from_size_align(60, 8).unwrap(), 1000);
            assert_eq!(allocations() - allocs, 2, "1000 bytes: from the system");
            assert!(std::slice::from_raw_parts(big, 40).iter().all(|&b| b == 7), "the bytes moved with it");
            let r = a.alloc_zeroed(Layout::from_size_align(64, 16).unwrap());
            assert_eq!(r, p, "the small block went back to its list when it grew out of it");
            assert!(std::slice::from_raw_parts(r, 64).iter().all(|&b| b == 0), "zeroed on reuse");
            let huge = a.alloc_zeroed(Layout::from_size_align(1 << 20, 8).unwrap());
            assert!(std::slice::from_raw_parts(huge, 1 << 20).iter().all(|&b| b == 0));
            assert_eq!(allocations() - allocs, 3);
            a.dealloc(huge, Layout::from_size_align(1 << 20, 8).unwrap());
            a.dealloc(r, Layout::from_size_align(64, 16).unwrap());
            a.dealloc(big, Layout::from_size_align(1000, 8).unwrap());
            let over_aligned = Layout::from_size_align(32, 64).unwrap();
            let o = a.alloc(over_aligned);
            assert_eq!(o as usize % 64, 0, "alignment beyond the pool's goes to the system");
            assert_eq!(allocations() - allocs, 4);
            a.dealloc(o, over_aligned);
        }
        // Reserved blocks come from the system once, then serve without it.
        let before = allocations();
        reserve_small_blocks(2);
        assert_eq!(allocations() - before, 2 * CLASS_BYTES.len() as u64);
        // SAFETY: as above.
        unsafe {
            let blocks: Vec<*mut u8> = (0..2).map(|_| a.alloc(Layout::from_size_align(200, 8).unwrap())).collect();
            assert_eq!(allocations() - before, 2 * CLASS_BYTES.len() as u64, "two 256-byte blocks held at once, none from the system");
            for b in blocks {
                a.dealloc(b, Layout::from_size_align(200, 8).unwrap());
            }
        }
    }
}
