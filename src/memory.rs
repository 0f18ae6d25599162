//! Placement of the large tables that are read at random (an environment map's texels and alias
//! bins, a big mesh's BVH nodes and triangles): backed by 2 MiB pages where the OS allows, so a
//! lookup that misses the caches does not also miss the TLB and walk the page tables (with 4 KiB
//! pages, 32 MB of texels span 8192 pages; the L2 TLB holds about 2000). A hint only: no result
//! depends on it. Reads and writes only the table it is given.

/// Tables below this size are left where they are (their pages fit the TLB).
const MIN_BYTES: usize = 4 << 20;
#[cfg(target_os = "linux")]
const HUGE_PAGE: usize = 2 << 20;

/// `v`, moved (where it holds at least 4 MiB, on Linux) into memory the kernel is asked to back
/// with transparent huge pages: the advice (`madvise(MADV_HUGEPAGE)`) must come before the pages
/// are first touched, so the table is copied into a fresh, untouched allocation. Elsewhere, or
/// where the kernel declines, the table is the same, on ordinary pages.
pub fn on_huge_pages<T: Copy>(v: Vec<T>) -> Vec<T> {
    if std::mem::size_of_val(v.as_slice()) < MIN_BYTES {
        return v;
    }
    #[cfg(target_os = "linux")]
    {
        let mut out: Vec<T> = Vec::with_capacity(v.len());
        let start = out.as_ptr() as usize;
        let end = start + std::mem::size_of_val(v.as_slice());
        let (lo, hi) = (
            start.next_multiple_of(HUGE_PAGE),
            end / HUGE_PAGE * HUGE_PAGE,
        );
        if hi > lo {
            // SAFETY: [lo, hi) lies inside `out`'s allocation; the advice changes how the kernel
            // backs those pages, not their contents (a refusal leaves them as they are).
            unsafe {
                libc::madvise(lo as *mut libc::c_void, hi - lo, libc::MADV_HUGEPAGE);
            }
        }
        out.extend_from_slice(&v);
        out
    }
    #[cfg(not(target_os = "linux"))]
    v
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_table_is_unchanged() {
        let small: Vec<u32> = (0..1000).collect();
        assert_eq!(on_huge_pages(small.clone()), small);
        let big: Vec<u64> = (0..(3 << 20)).map(|i| i * 7 + 1).collect();
        assert_eq!(on_huge_pages(big.clone()), big);
    }
}
