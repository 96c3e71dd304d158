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

pub(crate) use multiversion;
