//! [`Strategy::Auto`]: on the first system of a sequence, choose
//! between the updatable sparse Cholesky ([`Strategy::DirectUpdate`]) and a recycling
//! Krylov solver (`AutoParams::krylov`, by default [`Strategy::SrksAdaptive`]) from the
//! symbolic analysis of `K` alone — no numeric work is done to decide.
//!
//! # The rule
//! The pattern is analysed as [`cholesky_updown`] would (`Params::ordering`, by default the
//! cheaper of AMD and METIS nested dissection; supernodal), which
//! gives, per supernode of width `w` with `h` rows below it, the exact factor size
//! `nnz(L) = Σ w(w+1)/2 + w·h` and column counts `c = w − i + h`, `i < w`.
//!
//! 1. **Memory.** The factor needs `8·len_val` bytes of values (the dense blocks of the
//!    supernodes cut into panels, `len_val ≥ nnz(L)`, see
//!    [`cholesky_updown::supernodes`]) plus its row indices; if that
//!    exceeds the budget (`AutoParams::memory_budget`, by default what this process may
//!    really allocate, [`default_memory_budget`]), Krylov is chosen.
//! 2. **Cost** (seconds per system, over `S = AutoParams::expected_systems` systems),
//!    from two machine constants of `AutoParams`: the dense rate of the numeric
//!    factorisation `F` (`factor_rate`, multiply-adds per second) and the memory
//!    bandwidth `B` (`bandwidth`, bytes per second) of the memory-bound kernels:
//!    - direct: `Σ c² / (F·S)` (the numeric factorisation, amortised) `+ 1.4 · 24·nnz(L)
//!      / B` — a forward and a backward solve read the factor's values and row indices
//!      (12 B per entry each), and absorbing the removed bond in the factor adds 0.4 of
//!      that (measured: 2.9 s per step on PB, 0.065 s on PA);
//!    - Krylov: `it × (12·nnz(K) + 24·nnz(L_IC) + 16·r·n + 80·n) / B` — SpMV, the
//!      IC(ξ) forward and backward solves, the projector with `r = 32` recycled vectors
//!      and ten vector sweeps — with `nnz(L_IC) = 0.45·(10⁻³/ξ)^0.45 · nnz(K)` (a fit of
//!      the measured IC sizes: 0.45 at ξ = 10⁻³ and 2.7 at 10⁻⁵ on P0, 3.8 at 10⁻⁵ on PB)
//!      and `it` the assumed deflated iteration count (`AutoParams::krylov_iterations`,
//!      default `4·n^{1/4}`: 37 at `n = 7 200`, between the averages of adaptive (22)
//!      and explicit (63) SRKS on the crack sequence of `tests/adaptive.rs` at
//!      `tol = 1e-8`; 99 on PB, where srks-adaptive measured 44 after a first solve of
//!      160), plus the undeflated first solve (`3·it` iterations) amortised over `S`.
//!
//!    Direct is kept unless Krylov is cheaper by the factor `AutoParams::direct_bias`.
//!
//! In 2D `nnz(L) ≈ 5–6·nnz(K)` and direct wins at any practical size. In 3D the factor
//! grows like `n^{4/3}` (with nested dissection; faster with AMD) and the memory rule
//! takes over on big lattices; PB (381 000 dofs) still fits a 12 GiB budget with nested
//! dissection (7.9 GiB) and direct is ~10× cheaper per system than srks-adaptive there.
//! The returned reason states nnz(L), the ordering, the memory against the budget and both
//! estimates, for logs.
//!
//! # Commentary
//! When direct is chosen, [`Decision::analysis`] carries the symbolic analysis on, so the
//! factorisation does not repeat it (hand it to
//! [`SequenceSolver::reuse_analysis`](crate::SequenceSolver::reuse_analysis); the
//! sequence solver's own `Auto` does so itself): on PB that is 5 s of nested dissection.

use faer::sparse::linalg::cholesky::SymbolicCholeskyRaw;

use crate::error::SolveError;
#[cfg(doc)]
use crate::params::AutoParams;
use crate::params::{Params, Strategy};
use cholesky_updown::ordering::{Analysis, AnalysisError, FillOrdering};
use cholesky_updown::{CsrMatrix, UpdownParams};

/// What the symbolic analysis says about the Cholesky factor of a pattern.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct FactorEstimate {
    /// Nonzeros of `L` (lower triangle of the supernodal blocks included).
    pub nnz_l: usize,
    /// Bytes of the factor: values (`8·len_val`), row indices and per-row maps
    /// ([`cholesky_updown::supernodes::factor_bytes`]).
    pub bytes: u64,
    /// Flops of the numeric factorisation, `Σ_j c_j²`.
    pub factor_flops: f64,
    /// The ordering analysed ([`FillOrdering::Amd`] or [`FillOrdering::NestedDissection`]).
    pub ordering: FillOrdering,
}

/// Symbolic supernodal analysis of the pattern of `k` with `ordering` (see
/// [`cholesky_updown::ordering`]).
///
/// # Errors
/// [`AnalysisError`] when METIS or faer's analysis fails (index overflow, out of memory).
pub fn estimate_factor(
    k: &CsrMatrix,
    ordering: FillOrdering,
) -> Result<FactorEstimate, AnalysisError> {
    estimate_with_analysis(k, ordering).map(|(e, _)| e)
}

/// [`estimate_factor`] and the analysis it was made from.
fn estimate_with_analysis(
    k: &CsrMatrix,
    ordering: FillOrdering,
) -> Result<(FactorEstimate, Analysis), AnalysisError> {
    let n = k.nrows;
    // A symmetric pattern: the CSR rows are the columns of the same matrix.
    let row_idx: Vec<usize> = k.col_idx.iter().map(|&c| c as usize).collect();
    let a = cholesky_updown::ordering::analyse(n, &k.row_ptr, &row_idx, ordering)?;
    let bytes = cholesky_updown::supernodes::factor_bytes(&a, UpdownParams::default().panel_cols)?;
    let SymbolicCholeskyRaw::Supernodal(s) = a.symbolic.raw() else {
        return Err(AnalysisError::Simplicial);
    };
    let mut nnz_l = 0usize;
    for j in 0..s.n_supernodes() {
        let w = s.supernode_end()[j] - s.supernode_begin()[j];
        let h = s.supernode(j).pattern().len();
        nnz_l += w * (w + 1) / 2 + w * h;
    }
    let estimate = FactorEstimate {
        nnz_l,
        bytes,
        factor_flops: a.factor_flops,
        ordering: a.used,
    };
    Ok((estimate, a))
}

/// The dense kernels' workspace per thread when the last-level cache's size cannot be
/// read (see [`dense_kernel_workspace`]).
pub const DENSE_KERNEL_RESERVE: u64 = 1 << 30;

/// Address space faer's dense kernels (its `private-gemm` matrix products) reserve per
/// thread on their first use: two packing buffers the size of the last-level cache
/// (`MemorySources::l3_cache`; 2 × 480 MiB on a machine with a 480 MiB L3), which count
/// against an address-space limit although most of it is never touched.
/// [`DENSE_KERNEL_RESERVE`] when the size is unknown.
pub fn dense_kernel_workspace(src: &MemorySources) -> u64 {
    let size = src.l3_cache.as_deref().and_then(|t| {
        let t = t.trim();
        let (num, unit) = t.split_at(t.find(|c: char| !c.is_ascii_digit()).unwrap_or(t.len()));
        let scale = match unit.trim() {
            "" => 1,
            "K" => 1 << 10,
            "M" => 1 << 20,
            "G" => 1 << 30,
            _ => return None,
        };
        num.parse::<u64>().ok().map(|v| v * scale)
    });
    size.map_or(DENSE_KERNEL_RESERVE, |b| 2 * b)
}

/// Room left under the address-space limit (`RLIMIT_AS` less `VmSize`), `None` without a
/// limit.
pub fn address_space_room(src: &MemorySources) -> Option<u64> {
    let limit = src.limits.as_deref().and_then(|t| {
        let row = t
            .lines()
            .find_map(|l| l.strip_prefix("Max address space"))?;
        row.split_whitespace().next()?.parse::<u64>().ok()
    })?;
    let used = kb_field(&src.status, "VmSize:").unwrap_or(0);
    Some(limit.saturating_sub(used))
}

/// `Err` when the address-space limit leaves less room than `threads` threads of dense
/// kernels reserve ([`dense_kernel_workspace`]), so that a solve ends with
/// [`SolveError::AddressSpace`] instead of an allocator abort.
pub fn check_address_space(src: &MemorySources, threads: usize) -> Result<(), SolveError> {
    let Some(room) = address_space_room(src) else {
        return Ok(());
    };
    let needed = dense_kernel_workspace(src).saturating_mul(threads as u64);
    if room < needed {
        return Err(SolveError::AddressSpace {
            room,
            needed,
            threads,
        });
    }
    Ok(())
}

/// Threads that run dense kernels in a solve with `threads` worker threads: the workers
/// and the calling thread (one without workers).
pub fn dense_threads(threads: usize) -> usize {
    match threads {
        0 | 1 => 1,
        t => t + 1,
    }
}

/// A `kB` field of a `/proc` text (`MemTotal:`, `VmSize:`), in bytes.
fn kb_field(text: &Option<String>, key: &str) -> Option<u64> {
    text.as_deref()?.lines().find_map(|l| {
        let v = l.strip_prefix(key)?.trim().trim_end_matches("kB").trim();
        v.parse::<u64>().ok().map(|kb| kb.saturating_mul(1024))
    })
}

/// The texts [`memory_budget`] reads: each `None` when the file does not exist.
#[derive(Debug, Clone, Default)]
pub struct MemorySources {
    /// `/proc/meminfo`.
    pub meminfo: Option<String>,
    /// The cgroup's limit: `memory.max` (v2, `max` when unlimited) or
    /// `memory.limit_in_bytes` (v1).
    pub cgroup_max: Option<String>,
    /// The cgroup's current use: `memory.current` (v2) or `memory.usage_in_bytes` (v1).
    pub cgroup_current: Option<String>,
    /// `/proc/self/limits` (the `Max address space` row is `RLIMIT_AS`).
    pub limits: Option<String>,
    /// `/proc/self/status` (`VmSize`: the address space already in use).
    pub status: Option<String>,
    /// Size of the last-level cache (`/sys/devices/system/cpu/cpu0/cache/index3/size`,
    /// e.g. `491520K`).
    pub l3_cache: Option<String>,
    /// Threads that may run dense kernels at once: the machine's CPUs and the calling
    /// thread.
    pub dense_threads: usize,
}

impl MemorySources {
    /// The files of this process and machine.
    pub fn read() -> Self {
        let read = |p: &str| std::fs::read_to_string(p).ok();
        Self {
            meminfo: read("/proc/meminfo"),
            cgroup_max: read("/sys/fs/cgroup/memory.max")
                .or_else(|| read("/sys/fs/cgroup/memory/memory.limit_in_bytes")),
            cgroup_current: read("/sys/fs/cgroup/memory.current")
                .or_else(|| read("/sys/fs/cgroup/memory/memory.usage_in_bytes")),
            limits: read("/proc/self/limits"),
            status: read("/proc/self/status"),
            l3_cache: read("/sys/devices/system/cpu/cpu0/cache/index3/size"),
            dense_threads: std::thread::available_parallelism().map_or(1, |p| p.get()) + 1,
        }
    }
}

/// The memory a factor may take in this process: [`memory_budget`] of
/// [`MemorySources::read`].
pub fn default_memory_budget() -> u64 {
    memory_budget(&MemorySources::read())
}

/// The smallest of: half of `MemTotal`; `MemAvailable`; the cgroup's `memory.max` less
/// its current use; and, under an address-space limit (`RLIMIT_AS`, as `prlimit --as`
/// or `ulimit -v` set), the limit less the address space in use (`VmSize`) and the dense
/// kernels' workspace of `dense_threads` threads ([`dense_kernel_workspace`]). 8 GiB when
/// none of them can be read.
///
/// ```
/// use krylov_recycle::auto::{memory_budget, MemorySources, DENSE_KERNEL_RESERVE};
/// let src = MemorySources {
///     meminfo: Some("MemTotal: 25165824 kB\nMemAvailable: 20971520 kB\n".into()),
///     limits: Some("Max address space  5368709120  5368709120  bytes\n".into()),
///     status: Some("VmSize:  1048576 kB\n".into()),
///     ..MemorySources::default()
/// };
/// // 5 GiB of address space, 1 GiB already in use, 1 GiB kept for dense kernels (the
/// // cache size is unknown, one thread).
/// let src = MemorySources { dense_threads: 1, ..src };
/// assert_eq!(memory_budget(&src), (5u64 << 30) - (1 << 30) - DENSE_KERNEL_RESERVE);
/// ```
pub fn memory_budget(src: &MemorySources) -> u64 {
    let bytes = |text: &Option<String>| text.as_deref()?.trim().parse::<u64>().ok();
    let mut limits = Vec::new();
    if let Some(total) = kb_field(&src.meminfo, "MemTotal:") {
        limits.push(total / 2);
    }
    limits.extend(kb_field(&src.meminfo, "MemAvailable:"));
    if let Some(max) = bytes(&src.cgroup_max) {
        limits.push(max.saturating_sub(bytes(&src.cgroup_current).unwrap_or(0)));
    }
    if let Some(room) = address_space_room(src) {
        let dense = dense_kernel_workspace(src).saturating_mul(src.dense_threads.max(1) as u64);
        limits.push(room.saturating_sub(dense));
    }
    limits.into_iter().min().unwrap_or(8 << 30)
}

/// The choice of [`Strategy::Auto`] for the first matrix `k`, with its reason.
pub fn choose(k: &CsrMatrix, params: &Params) -> (Strategy, String) {
    let d = decide(k, params);
    (d.strategy, d.reason)
}

/// What [`decide`] chose.
#[derive(Debug)]
pub struct Decision {
    /// The strategy to run.
    pub strategy: Strategy,
    /// The ordering the analysis used ([`FillOrdering::Amd`] or
    /// [`FillOrdering::NestedDissection`]; `params.ordering` when the analysis failed):
    /// give it to the factorisation so that it does not analyse both orderings again.
    pub ordering: FillOrdering,
    /// Why, for logs.
    pub reason: String,
    /// With [`Strategy::DirectUpdate`]: the symbolic analysis the choice was made from,
    /// for [`SequenceSolver::reuse_analysis`](crate::SequenceSolver::reuse_analysis).
    pub analysis: Option<Analysis>,
}

/// [`choose`], also returning the ordering the symbolic analysis settled on and (for
/// direct-update) the analysis itself.
pub fn decide(k: &CsrMatrix, params: &Params) -> Decision {
    let ap = &params.auto;
    let krylov = match ap.krylov {
        Strategy::Auto => Strategy::SrksAdaptive,
        s => s,
    };
    let budget = ap.memory_budget.unwrap_or_else(|| {
        memory_budget(&MemorySources {
            dense_threads: dense_threads(params.threads),
            ..MemorySources::read()
        })
    });
    let (est, analysis) = match estimate_with_analysis(k, params.ordering) {
        Ok(e) => e,
        Err(e) => {
            return Decision {
                strategy: krylov,
                ordering: params.ordering,
                reason: format!("{}: symbolic Cholesky analysis failed ({e})", krylov.name()),
                analysis: None,
            };
        }
    };
    if est.bytes > budget {
        return Decision {
            strategy: krylov,
            ordering: est.ordering,
            reason: format!(
                "{}: nnz(L) = {} ({} ordering) needs {}, over the memory budget of {}",
                krylov.name(),
                est.nnz_l,
                est.ordering,
                human(est.bytes),
                human(budget)
            ),
            analysis: None,
        };
    }
    let n = k.nrows as f64;
    let systems = ap.expected_systems.max(1) as f64;
    let direct = est.factor_flops / (ap.factor_rate * systems)
        + 1.4 * 24.0 * est.nnz_l as f64 / ap.bandwidth;
    let it = ap
        .krylov_iterations
        .unwrap_or_else(|| 4.0 * n.powf(0.25))
        .max(1.0);
    let nnz_k = k.nnz() as f64;
    let nnz_ic = ic_fill(params.xi) * nnz_k;
    let per_iter = (12.0 * nnz_k + 24.0 * nnz_ic + 16.0 * 32.0 * n + 80.0 * n) / ap.bandwidth;
    let iterative = it * per_iter * (1.0 + 3.0 / systems);
    let (strategy, verdict) = if iterative < ap.direct_bias * direct {
        (krylov, "Krylov is cheaper")
    } else {
        (Strategy::DirectUpdate, "direct is cheaper")
    };
    Decision {
        strategy,
        ordering: est.ordering,
        reason: format!(
            "{}: nnz(L) = {} ({} ordering) needs {}, within the memory budget of {}; \
             per system {verdict}: direct {:.3} s vs Krylov {:.3} s \
             ({:.0} iterations assumed, {} systems)",
            strategy.name(),
            est.nnz_l,
            est.ordering,
            human(est.bytes),
            human(budget),
            direct,
            iterative,
            it,
            ap.expected_systems
        ),
        analysis: (strategy == Strategy::DirectUpdate).then_some(analysis),
    }
}

/// Estimated `nnz(L_IC) / nnz(K)` of IC(ξ) on a lattice stiffness (see the module docs).
fn ic_fill(xi: f64) -> f64 {
    if !crate::kernels::positive(xi) {
        return 10.0;
    }
    (0.45 * (1e-3 / xi).powf(0.45)).clamp(0.05, 10.0)
}

/// `1536` → `"1.5 KiB"`.
fn human(bytes: u64) -> String {
    let units = ["B", "KiB", "MiB", "GiB", "TiB"];
    let mut v = bytes as f64;
    let mut u = 0;
    while v >= 1024.0 && u + 1 < units.len() {
        v /= 1024.0;
        u += 1;
    }
    if u == 0 {
        format!("{bytes} B")
    } else {
        format!("{v:.1} {}", units[u])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const GIB: u64 = 1 << 30;

    fn meminfo(total_gib: u64, available_gib: u64) -> Option<String> {
        Some(format!(
            "MemTotal:       {} kB\nMemFree:        1 kB\nMemAvailable:   {} kB\n",
            total_gib << 20,
            available_gib << 20
        ))
    }

    /// Each source limits the budget when it is the smallest, and unreadable or unlimited
    /// ones (`max`, `unlimited`) are ignored.
    #[test]
    fn the_budget_is_the_smallest_limit_the_process_has() {
        let free = MemorySources {
            meminfo: meminfo(24, 20),
            cgroup_max: Some("max\n".into()),
            cgroup_current: Some("123456\n".into()),
            limits: Some(
                "Limit            Soft Limit  Hard Limit  Units\n\
                 Max address space  unlimited  unlimited  bytes\n"
                    .into(),
            ),
            status: Some("VmSize:\t  4000 kB\n".into()),
            l3_cache: None,
            dense_threads: 1,
        };
        assert_eq!(memory_budget(&free), 12 * GIB, "half of MemTotal");
        let busy = MemorySources {
            meminfo: meminfo(24, 3),
            ..free.clone()
        };
        assert_eq!(memory_budget(&busy), 3 * GIB, "MemAvailable");
        let cgroup = MemorySources {
            cgroup_max: Some(format!("{}\n", 6 * GIB)),
            cgroup_current: Some(format!("{}\n", GIB)),
            ..free.clone()
        };
        assert_eq!(
            memory_budget(&cgroup),
            5 * GIB,
            "memory.max less memory.current"
        );
        let rlimit = MemorySources {
            limits: Some(format!("Max address space  {0}  {0}  bytes\n", 5 * GIB)),
            status: Some(format!("VmSize:  {} kB\n", (3 * GIB) >> 10)),
            ..free.clone()
        };
        assert_eq!(
            memory_budget(&rlimit),
            2 * GIB - DENSE_KERNEL_RESERVE,
            "RLIMIT_AS less VmSize and the dense kernels' reserve"
        );
        let tight = MemorySources {
            limits: Some(format!("Max address space  {0}  {0}  bytes\n", GIB / 2)),
            ..free.clone()
        };
        assert_eq!(memory_budget(&tight), 0, "no room left is a zero budget");
        assert_eq!(memory_budget(&MemorySources::default()), 8 * GIB);
        let threads = MemorySources {
            l3_cache: Some("491520K\n".into()),
            dense_threads: 3,
            ..rlimit.clone()
        };
        assert_eq!(
            memory_budget(&threads),
            (2 * GIB).saturating_sub(3 * 2 * (491520 << 10)),
            "three threads' workspaces of twice the L3 do not fit in 2 GiB"
        );
    }

    /// The dense kernels' workspace is twice the last-level cache, in any unit sysfs uses,
    /// and a limit with less room than the threads' workspaces is refused, naming both.
    #[test]
    fn the_dense_kernels_workspace_must_fit_under_the_address_space_limit() {
        let with = |l3: &str| MemorySources {
            l3_cache: Some(l3.into()),
            ..MemorySources::default()
        };
        assert_eq!(
            dense_kernel_workspace(&with("491520K\n")),
            2 * 491520 * 1024
        );
        assert_eq!(dense_kernel_workspace(&with("32M")), 64 << 20);
        assert_eq!(dense_kernel_workspace(&with("1G")), 2 * GIB);
        assert_eq!(dense_kernel_workspace(&with("12345")), 2 * 12345);
        assert_eq!(dense_kernel_workspace(&with("a lot")), DENSE_KERNEL_RESERVE);
        assert_eq!(
            dense_kernel_workspace(&MemorySources::default()),
            DENSE_KERNEL_RESERVE
        );
        let limited = MemorySources {
            l3_cache: Some("491520K".into()),
            limits: Some(format!("Max address space  {0}  {0}  bytes\n", 3 * GIB)),
            status: Some(format!("VmSize:  {} kB\n", GIB >> 10)),
            ..MemorySources::default()
        };
        assert_eq!(address_space_room(&limited), Some(2 * GIB));
        assert!(
            check_address_space(&limited, 2).is_ok(),
            "2 × 960 MiB fit in 2 GiB"
        );
        let err = check_address_space(&limited, 3).unwrap_err();
        assert!(
            matches!(err, SolveError::AddressSpace { room, needed, threads: 3 }
                if room == 2 * GIB && needed == 3 * 2 * (491520 << 10)),
            "{err:?}"
        );
        let text = err.to_string();
        assert!(
            text.contains("RLIMIT_AS") && text.contains("fewer threads"),
            "{text}"
        );
        assert!(
            check_address_space(&MemorySources::default(), 64).is_ok(),
            "no limit"
        );
    }
}
