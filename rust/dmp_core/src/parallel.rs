//! Running a per-trajectory kernel over a batch, in parallel only where it pays.

use rayon::prelude::*;

/// Below this many output values a call runs on the calling thread: on a small batch the
/// cost of waking a second thread exceeds the work.
const PARALLEL_MIN_VALUES: usize = 1 << 15;

/// Calls `kernel(b, first_b, second_b)` for every trajectory `b`, where `first_b` and
/// `second_b` are the `b`-th chunks of `first` and `second` (chunk sizes `first_len`,
/// `second_len`; both buffers hold the same number of chunks).
pub(crate) fn for_each_trajectory<T, U, F>(
    first: &mut [T],
    first_len: usize,
    second: &mut [U],
    second_len: usize,
    kernel: F,
) where
    T: Send,
    U: Send,
    F: Fn(usize, &mut [T], &mut [U]) + Send + Sync,
{
    if first_len == 0 || second_len == 0 || first.is_empty() {
        return;
    }
    if first.len() + second.len() >= PARALLEL_MIN_VALUES {
        first
            .par_chunks_mut(first_len)
            .zip(second.par_chunks_mut(second_len))
            .enumerate()
            .with_min_len(16)
            .for_each(|(b, (x, y))| kernel(b, x, y));
    } else {
        first
            .chunks_mut(first_len)
            .zip(second.chunks_mut(second_len))
            .enumerate()
            .for_each(|(b, (x, y))| kernel(b, x, y));
    }
}

/// Calls `kernel(b, chunk_b)` for every chunk `b` of `values` (chunks of `chunk_len`), in
/// parallel where it pays, as [`for_each_trajectory`] does for two buffers.
pub(crate) fn for_each_chunk<T, F>(values: &mut [T], chunk_len: usize, kernel: F)
where
    T: Send,
    F: Fn(usize, &mut [T]) + Send + Sync,
{
    if chunk_len == 0 || values.is_empty() {
        return;
    }
    if values.len() >= PARALLEL_MIN_VALUES {
        values
            .par_chunks_mut(chunk_len)
            .enumerate()
            .with_min_len(16)
            .for_each(|(b, chunk)| kernel(b, chunk));
    } else {
        values
            .chunks_mut(chunk_len)
            .enumerate()
            .for_each(|(b, chunk)| kernel(b, chunk));
    }
}
