//! Numbering items by the first use of their values, in parallel and with the serial result:
//! the scheme the de-indexing of large primitives ([`crate::collada`]'s geometry) and the
//! welding of a large part ([`crate::consolidate`]) share. Each keeps its own map of values.
//!
//! The values are split into one shard per thread by their hash ([`owner`]: bits 32..56, which
//! the maps' own bucket and tag bits do not use). Each shard's thread scans every item in order
//! and records, for the values it owns, the position of their first occurrence; a last serial
//! pass turns positions into numbers in place. The result does not depend on the thread count.

use std::sync::atomic::{AtomicU32, Ordering};

use rayon::prelude::*;

/// The shard of a value with hash `hash` among `shards`.
#[inline]
pub(crate) fn owner(hash: u64, shards: usize) -> usize {
    ((((hash >> 32) & 0xff_ffff) * shards as u64) >> 24) as usize
}

/// Numbers `items` by first use: `scan(shard, shards, items, first)` runs once per shard, on
/// a thread of its own, and stores into `first[i]` the position of the first item with the
/// same value as item `i`, for every item whose value the shard owns ([`owner`]). Then each
/// item becomes the number of its value among the distinct values in order of first
/// occurrence; the returned list holds, per number, the item that first had it.
pub(crate) fn first_uses(
    items: &mut [u32],
    scan: impl Fn(usize, usize, &[u32], &[AtomicU32]) + Sync,
) -> Vec<u32> {
    let n = items.len();
    let shards = rayon::current_num_threads().clamp(1, 64);
    let first: Vec<AtomicU32> = (0..n).map(|_| AtomicU32::new(0)).collect();
    {
        let (items, first) = (&*items, &first[..]);
        (0..shards)
            .into_par_iter()
            .for_each(|shard| scan(shard, shards, items, first));
    }
    // Positions to numbers: `first[i] <= i`, and `first[f]` already holds f's number.
    let mut firsts = Vec::new();
    for i in 0..n {
        let f = first[i].load(Ordering::Relaxed) as usize;
        let number = if f == i {
            firsts.push(items[i]);
            (firsts.len() - 1) as u32
        } else {
            first[f].load(Ordering::Relaxed)
        };
        first[i].store(number, Ordering::Relaxed);
        items[i] = number;
    }
    firsts
}
