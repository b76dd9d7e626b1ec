//! `Table`: a zero-filled table of plain values that the CPU engine's lanes train in. A table
//! larger than a huge page (2 MiB) is mapped 2 MiB-aligned and advised `MADV_HUGEPAGE` on Linux,
//! so that a step's scattered reads of a large rule base (pursuit 1v3: 9 MiB per trial, 72 MiB
//! per 8-lane batch) miss the TLB far less; where that fails, or elsewhere, it is an ordinary
//! zeroed allocation. Either way its pages are touched only when written, as with `calloc`.

use std::ops::{Deref, DerefMut, Range};

use bytemuck::Zeroable;

/// The size of a huge page on x86-64 and of the usual one on aarch64 Linux.
#[cfg(target_os = "linux")]
const HUGE_PAGE: usize = 2 << 20;

/// A zero-filled `[T]` of a fixed length; see the module.
pub struct Table<T: Zeroable> {
    backing: Backing<T>,
}

enum Backing<T> {
    Heap(Vec<T>),
    #[cfg(target_os = "linux")]
    Mapped(huge::Mapping<T>),
}

impl<T: Zeroable> Table<T> {
    /// `len` zeros; on huge pages when larger than one and the system gives them.
    pub fn zeroed(len: usize) -> Self {
        #[cfg(target_os = "linux")]
        if size_of::<T>().saturating_mul(len) > HUGE_PAGE
            && let Some(mapping) = huge::Mapping::new(len)
        {
            return Self {
                backing: Backing::Mapped(mapping),
            };
        }
        Self {
            backing: Backing::Heap(bytemuck::zeroed_vec(len)),
        }
    }

    /// Gives the pages that lie wholly inside `range` back to the operating system, so that
    /// they hold no memory until written again; they read as zeros (which every `T` may be).
    pub fn discard(&mut self, range: Range<usize>) {
        let table = &mut self[range];
        #[cfg(unix)]
        {
            // SAFETY: sysconf has no preconditions.
            let page = unsafe { libc::sysconf(libc::_SC_PAGESIZE) }.max(1) as usize;
            let start = table.as_mut_ptr() as usize;
            let end = start + size_of_val(table);
            let (from, to) = (start.next_multiple_of(page), end / page * page);
            if to > from {
                // SAFETY: [from, to) lies inside `table`, private anonymous memory (a mapping
                // or the allocator's) that we hold mutably; MADV_DONTNEED only makes it read
                // as zeros, a valid `T` (`Zeroable`).
                unsafe { libc::madvise(from as *mut libc::c_void, to - from, libc::MADV_DONTNEED) };
            }
        }
        #[cfg(not(unix))]
        let _ = table;
    }
}

/// Advises huge pages for the unwritten capacity of `vec`, a buffer about to be filled: the
/// 2 MiB-aligned stretches inside it then fault in 2 MiB at a time (a 1v3 trial's result, two
/// 4.5 MiB tensors, takes 2,300 small-page faults otherwise). A hint on memory we hold, which
/// changes no value; nothing where the buffer is within one huge page or not on Linux.
pub fn advise_huge_pages<T>(vec: &mut Vec<T>) {
    #[cfg(target_os = "linux")]
    {
        let spare = vec.spare_capacity_mut();
        let start = spare.as_mut_ptr() as usize;
        let (from, to) = (
            start.next_multiple_of(HUGE_PAGE),
            (start + size_of_val(spare)) / HUGE_PAGE * HUGE_PAGE,
        );
        if to > from {
            // SAFETY: [from, to) lies inside `vec`'s allocation, which we hold mutably;
            // MADV_HUGEPAGE changes how its pages are backed, never what they hold.
            unsafe { libc::madvise(from as *mut libc::c_void, to - from, libc::MADV_HUGEPAGE) };
        }
    }
    #[cfg(not(target_os = "linux"))]
    let _ = vec;
}

impl<T: Zeroable> Deref for Table<T> {
    type Target = [T];

    fn deref(&self) -> &[T] {
        match &self.backing {
            Backing::Heap(v) => v,
            #[cfg(target_os = "linux")]
            Backing::Mapped(m) => m.as_slice(),
        }
    }
}

impl<T: Zeroable> DerefMut for Table<T> {
    fn deref_mut(&mut self) -> &mut [T] {
        match &mut self.backing {
            Backing::Heap(v) => v,
            #[cfg(target_os = "linux")]
            Backing::Mapped(m) => m.as_mut_slice(),
        }
    }
}

#[cfg(target_os = "linux")]
mod huge {
    use std::marker::PhantomData;
    use std::ptr::NonNull;

    use super::HUGE_PAGE;

    /// `len` values of `T` at the start of an anonymous mapping of whole huge pages, owned.
    pub struct Mapping<T> {
        base: NonNull<T>,
        len: usize,
        bytes: usize,
        _owns: PhantomData<T>,
    }

    impl<T: bytemuck::Zeroable> Mapping<T> {
        /// Maps `len` zeroed values 2 MiB-aligned and advises huge pages; `None` if the mapping
        /// fails. The advice may be refused (THP `never`, an old kernel): the mapping then stays
        /// on small pages, which is the fallback.
        pub fn new(len: usize) -> Option<Self> {
            let bytes = size_of::<T>()
                .checked_mul(len)?
                .checked_next_multiple_of(HUGE_PAGE)?;
            // mmap aligns to small pages only: map a huge page more, keep the aligned part.
            let over = bytes.checked_add(HUGE_PAGE)?;
            let flags = libc::MAP_PRIVATE | libc::MAP_ANONYMOUS;
            let prot = libc::PROT_READ | libc::PROT_WRITE;
            // SAFETY: a fresh anonymous mapping, aliasing nothing.
            let raw = unsafe { libc::mmap(std::ptr::null_mut(), over, prot, flags, -1, 0) };
            if raw == libc::MAP_FAILED {
                return None;
            }
            let start = raw as usize;
            let aligned = start.next_multiple_of(HUGE_PAGE);
            let (head, tail) = (aligned - start, over - (aligned - start) - bytes);
            // SAFETY: the head and tail lie inside the mapping just made, outside the part kept.
            unsafe {
                if head > 0 {
                    libc::munmap(raw, head);
                }
                if tail > 0 {
                    libc::munmap((aligned + bytes) as *mut libc::c_void, tail);
                }
                libc::madvise(aligned as *mut libc::c_void, bytes, libc::MADV_HUGEPAGE);
            }
            Some(Self {
                base: NonNull::new(aligned as *mut T)?,
                len,
                bytes,
                _owns: PhantomData,
            })
        }

        pub fn as_slice(&self) -> &[T] {
            // SAFETY: `len` values lie in the mapping, which reads as zeros until written, a
            // valid `T`; 2 MiB alignment is more than `T` needs.
            unsafe { std::slice::from_raw_parts(self.base.as_ptr(), self.len) }
        }

        pub fn as_mut_slice(&mut self) -> &mut [T] {
            // SAFETY: as `as_slice`, borrowed uniquely through `&mut self`.
            unsafe { std::slice::from_raw_parts_mut(self.base.as_ptr(), self.len) }
        }
    }

    impl<T> Drop for Mapping<T> {
        fn drop(&mut self) {
            // SAFETY: the mapping `new` kept, unmapped once.
            unsafe { libc::munmap(self.base.as_ptr().cast(), self.bytes) };
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_large_table_is_aligned_zeroed_and_writable() {
        let len = 3 << 20; // 24 MiB of u64
        let mut table = Table::<u64>::zeroed(len);
        assert_eq!(table.len(), len);
        #[cfg(target_os = "linux")]
        assert_eq!(table.as_ptr() as usize % HUGE_PAGE, 0);
        assert!(table.iter().step_by(4096).all(|&x| x == 0));
        for (i, x) in table.iter_mut().enumerate().step_by(512) {
            *x = i as u64 + 1;
        }
        assert_eq!(table[5120], 5121);
        assert_eq!(table[len - 512], (len - 512) as u64 + 1);
        table.discard(1000..len - 1000);
        assert_eq!(table[512], 513, "kept: before the range's first whole page");
        assert_eq!(table[5120], 0, "discarded pages read as zeros");
        assert_eq!(
            table[len - 512],
            (len - 512) as u64 + 1,
            "kept: past the range"
        );
    }

    #[test]
    fn a_small_table_is_zeroed_and_writable() {
        let mut table = Table::<f32>::zeroed(100);
        assert!(table.iter().all(|&x| x == 0.0));
        table[99] = 1.0;
        assert_eq!(table[99], 1.0);
    }
}
