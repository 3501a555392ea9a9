//! Loops over independent pieces (rows, columns, cells of a column), run in parallel on the
//! current rayon thread pool with the `rayon` feature and one after another without it.
//!
//! A loop is cut into *leaves* (contiguous blocks of rows, columns or cells, at most [`LEAVES`]
//! where a leaf needs scratch of its own), and each leaf is processed by the same serial code.
//! Every number a leaf writes depends on its inputs alone, never on where the leaves begin and
//! end (no reduction crosses a leaf, and the few reductions of the components stay serial), so
//! the results are bit-identical to the serial build for any number of threads and any cut.
//!
//! With the feature on, the leaves run in parallel when the current pool (the global one, sized
//! by `RAYON_NUM_THREADS`, or the pool whose [`install`](https://docs.rs/rayon) the call runs
//! in) has more than one thread; with one thread they run serially on the calling thread, with
//! no rayon call at all.

use std::ops::Range;

/// Upper bound of the number of leaves of one loop (scratch is made per leaf, so this bounds
/// the scratch). Without the `rayon` feature there is one leaf.
pub(crate) const LEAVES: usize = if cfg!(feature = "rayon") { 16 } else { 1 };

/// Length of a leaf when `n` items are cut into at most [`LEAVES`] leaves of at least `min`
/// items each (at least 1).
pub(crate) fn leaf_len(n: usize, min: usize) -> usize {
    n.div_ceil(LEAVES).max(min).max(1)
}

/// Number of leaves of length `len` covering `n` items (at least 1).
pub(crate) fn leaf_count(n: usize, len: usize) -> usize {
    n.div_ceil(len).max(1)
}

/// Whether loops run in parallel: the `rayon` feature is on and the current pool has more than
/// one thread.
pub(crate) fn enabled() -> bool {
    threads() > 1
}

/// Number of threads loops may use: the current pool's with the `rayon` feature, else 1.
pub(crate) fn threads() -> usize {
    #[cfg(feature = "rayon")]
    {
        rayon::current_num_threads()
    }
    #[cfg(not(feature = "rayon"))]
    {
        1
    }
}

/// Runs `f` on a thread of the current pool when loops run in parallel (so that the many small
/// parallel loops inside it fork from a pool thread instead of each handing work over from an
/// outside thread), else on the calling thread.
pub(crate) fn on_pool<R: Send>(f: impl FnOnce() -> R + Send) -> R {
    #[cfg(feature = "rayon")]
    if enabled() && rayon::current_thread_index().is_none() {
        return rayon::scope(|_| f());
    }
    f()
}

/// Calls `leaf(part, k)` for every leaf `k` in `leaves`, where `part` covers exactly those
/// leaves and is cut by `split(part, n)` into the first `n` leaves and the rest. Halves run in
/// parallel (`rayon::join`) when [`enabled`], else the leaves run in order. Stops at the first
/// error in leaf order when serial; in parallel, returns the error of the lowest leaf among
/// those that failed (every leaf may then have run).
pub(crate) fn for_each_leaf<P, E>(
    part: P,
    leaves: Range<usize>,
    split: &(impl Fn(P, usize) -> (P, P) + Sync),
    leaf: &(impl Fn(P, usize) -> Result<(), E> + Sync),
) -> Result<(), E>
where
    P: Send,
    E: Send,
{
    let parallel = enabled();
    recurse(part, leaves, split, leaf, parallel)
}

/// `combine` of `leaf(k)` over every `k` in `leaves` (not empty), in a binary tree fixed by the
/// range alone: each range is halved as in [`for_each_leaf`] and the lower half's value is the
/// left argument. So a floating-point reduction gives the same number for any number of
/// threads, as long as the leaves themselves do not depend on it. Halves run in parallel
/// (`rayon::join`) when [`enabled`].
///
/// # Panics
/// If `leaves` is empty.
pub(crate) fn reduce<T: Send>(
    leaves: Range<usize>,
    leaf: &(impl Fn(usize) -> T + Sync),
    combine: &(impl Fn(T, T) -> T + Sync),
) -> T {
    assert!(!leaves.is_empty(), "a reduction over no leaves");
    reduce_in(leaves, leaf, combine, enabled())
}

fn reduce_in<T: Send>(
    leaves: Range<usize>,
    leaf: &(impl Fn(usize) -> T + Sync),
    combine: &(impl Fn(T, T) -> T + Sync),
    parallel: bool,
) -> T {
    if leaves.len() == 1 {
        return leaf(leaves.start);
    }
    let mid = leaves.start + leaves.len() / 2;
    #[cfg(feature = "rayon")]
    if parallel {
        let (a, b) = rayon::join(
            || reduce_in(leaves.start..mid, leaf, combine, true),
            || reduce_in(mid..leaves.end, leaf, combine, true),
        );
        return combine(a, b);
    }
    let _ = parallel;
    let a = reduce_in(leaves.start..mid, leaf, combine, false);
    combine(a, reduce_in(mid..leaves.end, leaf, combine, false))
}

fn recurse<P, E>(
    part: P,
    leaves: Range<usize>,
    split: &(impl Fn(P, usize) -> (P, P) + Sync),
    leaf: &(impl Fn(P, usize) -> Result<(), E> + Sync),
    parallel: bool,
) -> Result<(), E>
where
    P: Send,
    E: Send,
{
    if leaves.len() <= 1 {
        return if leaves.is_empty() {
            Ok(())
        } else {
            leaf(part, leaves.start)
        };
    }
    let mid = leaves.start + leaves.len() / 2;
    let (first, rest) = split(part, mid - leaves.start);
    #[cfg(feature = "rayon")]
    if parallel {
        let (a, b) = rayon::join(
            || recurse(first, leaves.start..mid, split, leaf, true),
            || recurse(rest, mid..leaves.end, split, leaf, true),
        );
        return a.and(b);
    }
    let _ = parallel;
    recurse(first, leaves.start..mid, split, leaf, false)?;
    recurse(rest, mid..leaves.end, split, leaf, false)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every leaf is visited once with exactly its own block of a slice, whatever the count.
    #[test]
    fn leaves_cover_the_slice_once() {
        for n in [1usize, 2, 7, 16, 17, 100, 1000] {
            let len = leaf_len(n, 3);
            let count = leaf_count(n, len);
            assert!(count <= LEAVES.max(n.div_ceil(3)));
            assert!(count * len >= n && (count - 1) * len < n);
            let mut data = vec![usize::MAX; n];
            for_each_leaf(
                (&mut data[..], 0usize),
                0..count,
                &|(s, start): (&mut [usize], usize), k| {
                    let (a, b) = s.split_at_mut((k * len).min(s.len()));
                    ((a, start), (b, start + k * len))
                },
                &|(s, start): (&mut [usize], usize), k| {
                    assert_eq!(start, k * len);
                    for (o, v) in s.iter_mut().zip(start..) {
                        assert_eq!(*o, usize::MAX);
                        *o = v;
                    }
                    Ok::<(), ()>(())
                },
            )
            .unwrap();
            assert!(data.iter().enumerate().all(|(i, &v)| v == i), "n = {n}");
        }
    }

    /// A reduction follows the tree of halves whatever the threads: a combination that shows
    /// its brackets gives the same string (run under both builds, and in the test pool with
    /// `rayon`).
    #[test]
    fn a_reduction_has_a_fixed_tree() {
        let leaf = |k: usize| k.to_string();
        let combine = |a: String, b: String| format!("({a}{b})");
        assert_eq!(reduce(3..4, &leaf, &combine), "3");
        assert_eq!(reduce(0..5, &leaf, &combine), "((01)(2(34)))");
        assert_eq!(
            reduce(0..5, &leaf, &combine),
            reduce_in(0..5, &leaf, &combine, false)
        );
    }

    /// Errors come back (the lowest failing leaf's).
    #[test]
    fn errors_are_returned() {
        let r = for_each_leaf(
            0..8usize,
            0..8,
            &|r: Range<usize>, n| (r.start..r.start + n, r.start + n..r.end),
            &|_, k| if k % 3 == 2 { Err(k) } else { Ok(()) },
        );
        assert_eq!(r, Err(2));
    }
}
