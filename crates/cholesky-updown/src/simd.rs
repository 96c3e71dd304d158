//! Run-time choice of the vector width for the memory- and compute-bound loops.
//!
//! The crate is built for the baseline x86-64 (SSE2), so that one binary runs anywhere.
//! [`multiversion!`] compiles a loop three times, for AVX-512F, AVX2 and the baseline,
//! and calls the widest the CPU has. The loops it is used on have a fixed order of
//! operations and no fused multiply–adds (Rust never contracts `a * b + c`), so the three
//! versions give bitwise the same results: only the vector width changes.

/// `multiversion!(vis fn name[generics](args) -> ret = body[generic args]);` defines
/// `name`, which calls `body` (an `#[inline(always)]` function with the same signature)
/// compiled for the widest of AVX-512F, AVX2 and the baseline that the CPU supports.
#[macro_export]
macro_rules! multiversion {
    ($vis:vis fn $name:ident[$($g:tt)*]($($arg:ident: $ty:ty),* $(,)?) $(-> $ret:ty)?
        = $body:ident[$($ga:tt)*]) => {
        #[inline(always)]
        $vis fn $name<$($g)*>($($arg: $ty),*) $(-> $ret)? {
            #[cfg(target_arch = "x86_64")]
            {
                #[target_feature(enable = "avx512f")]
                fn avx512<$($g)*>($($arg: $ty),*) $(-> $ret)? {
                    $body::<$($ga)*>($($arg),*)
                }
                #[target_feature(enable = "avx2")]
                fn avx2<$($g)*>($($arg: $ty),*) $(-> $ret)? {
                    $body::<$($ga)*>($($arg),*)
                }
                if std::arch::is_x86_feature_detected!("avx512f") {
                    // SAFETY: the CPU has AVX-512F.
                    return unsafe { avx512::<$($ga)*>($($arg),*) };
                }
                if std::arch::is_x86_feature_detected!("avx2") {
                    // SAFETY: the CPU has AVX2.
                    return unsafe { avx2::<$($ga)*>($($arg),*) };
                }
            }
            $body::<$($ga)*>($($arg),*)
        }
    };
}

pub use crate::multiversion;

/// Asks the CPU to bring into cache the elements `lo..hi` of `data` (clipped to it), one
/// hint per 64-byte line. Used some way ahead of the elements being read, on the streams
/// (matrix rows or columns one after another, segments of many vectors in turn) that
/// the hardware prefetcher picks up too late; measured in the `kernels` bench. A hint
/// changes no result.
#[inline(always)]
pub fn prefetch<T>(data: &[T], lo: usize, hi: usize) {
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::x86_64::{_MM_HINT_T0, _mm_prefetch};
        // Steps of one line: every line in lo..hi gets a hint, and the ranges of
        // consecutive calls leave no line out between them.
        let step = (64 / size_of::<T>()).max(1);
        for p in (lo..hi.min(data.len())).step_by(step) {
            // SAFETY: p < data.len(); a prefetch has no effect on the program state.
            unsafe { _mm_prefetch::<_MM_HINT_T0>(data.as_ptr().add(p).cast()) };
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = (data, lo, hi);
}

/// [`prefetch`] of the entries `lo..hi` of a sparse matrix's `values` and `index`.
#[inline(always)]
pub fn prefetch_entries(values: &[f64], index: &[u32], lo: usize, hi: usize) {
    prefetch(values, lo, hi);
    prefetch(index, lo, hi);
}
