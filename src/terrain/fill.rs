//! The level water fills each node of a DEM to before it drains off the DEM (its edges and
//! its nodata are the outlets): the node's own height outside closed depressions, the level
//! a depression spills at inside one. `new-scene` finds craters with it.
//!
//! Reads: a [`Heightfield`] (metres). Writes: nothing; returns one f32 level per node (NaN
//! on nodata), each one of the DEM's heights: 4 bytes a node.
//!
//! The priority flood of Barnes, Lehman and Mulla (2014), 8 neighbours: from the outlets
//! inwards, always from the lowest level reached so far. The levels leave the queue in
//! rising order and a node is queued at no lower level than the one it was reached from, so
//! the queue is a monotone radix queue (a radix heap) rather than a binary heap: on a
//! 10,000 x 10,000 DEM the heap's pops were 42 % of `new-scene`'s time. The levels do not
//! depend on the order of ties: each is the lowest, over the paths from the node to an
//! outlet, of the highest height on the path.

use crate::terrain::Heightfield;
use crate::terrain::heightfield::neighbours_8 as neighbours;

/// Each node's fill level (the module docs).
pub fn fill_levels(dem: &Heightfield) -> Vec<f32> {
    // Nodes queued as u32 where they fit (8 bytes an entry instead of 16).
    if dem.values().len() <= u32::MAX as usize {
        flood::<u32>(dem)
    } else {
        flood::<usize>(dem)
    }
}

/// A node index as the queue holds it.
trait Node: Copy {
    fn from_index(k: usize) -> Self;
    fn index(self) -> usize;
}

impl Node for u32 {
    #[inline]
    fn from_index(k: usize) -> Self {
        k as u32
    }
    #[inline]
    fn index(self) -> usize {
        self as usize
    }
}

impl Node for usize {
    #[inline]
    fn from_index(k: usize) -> Self {
        k
    }
    #[inline]
    fn index(self) -> usize {
        self
    }
}

/// [`fill_levels`] with nodes queued as `N`.
fn flood<N: Node>(dem: &Heightfield) -> Vec<f32> {
    let (cols, rows) = (dem.cols(), dem.rows());
    let z = dem.values();
    let mut filled = vec![f32::NAN; cols * rows];
    let mut queue = RadixQueue::<N>::new();
    let any_nodata = dem.nodata_count() > 0;
    for r in 0..rows {
        for c in 0..cols {
            let k = r * cols + c;
            let h = z[k];
            if h.is_nan() {
                continue;
            }
            let on_edge = c == 0 || r == 0 || c + 1 == cols || r + 1 == rows;
            if on_edge || (any_nodata && neighbours(cols, rows, k).any(|n| z[n].is_nan())) {
                filled[k] = h;
                queue.push(key(h), N::from_index(k));
            }
        }
    }
    while let Some(k) = queue.pop() {
        let k = k.index();
        let level = filled[k];
        for n in neighbours(cols, rows, k) {
            let h = z[n];
            if !h.is_nan() && filled[n].is_nan() {
                filled[n] = h.max(level);
                queue.push(key(filled[n]), N::from_index(n));
            }
        }
    }
    filled
}

/// A height as a u32 in the same order as `f32::total_cmp` (for heights that are not NaN).
#[inline]
fn key(h: f32) -> u32 {
    let b = h.to_bits();
    if b >> 31 == 1 { !b } else { b | 0x8000_0000 }
}

/// A monotone priority queue of nodes by u32 keys (a radix heap, Ahuja, Mehlhorn, Orlin and
/// Tarjan 1990): no key pushed may be below the last key popped. Bucket 0 holds the keys
/// equal to the last popped, bucket i those whose highest bit differing from it is bit i - 1;
/// a pop from an empty bucket 0 takes the lowest key of the first bucket holding any and
/// spreads that bucket over the lower ones. Each entry moves down at most 32 times.
struct RadixQueue<N> {
    last: u32,
    buckets: [Vec<(u32, N)>; 33],
}

impl<N: Copy> RadixQueue<N> {
    fn new() -> Self {
        RadixQueue {
            last: 0,
            buckets: std::array::from_fn(|_| Vec::new()),
        }
    }

    #[inline]
    fn bucket(&self, key: u32) -> usize {
        (32 - (key ^ self.last).leading_zeros()) as usize
    }

    #[inline]
    fn push(&mut self, key: u32, node: N) {
        debug_assert!(key >= self.last, "a key below the last popped");
        let b = self.bucket(key);
        self.buckets[b].push((key, node));
    }

    /// A node of the lowest key queued; None when the queue is empty.
    fn pop(&mut self) -> Option<N> {
        if self.buckets[0].is_empty() {
            let i = (1..33).find(|&i| !self.buckets[i].is_empty())?;
            let mut spread = std::mem::take(&mut self.buckets[i]);
            self.last = spread.iter().map(|&(k, _)| k).min()?;
            // Each goes to a lower bucket: it shares the bits above bit i - 1 with the new
            // last key.
            for &(k, n) in &spread {
                let b = self.bucket(k);
                self.buckets[b].push((k, n));
            }
            // Bucket i is empty again: it keeps its allocation for the next time it fills.
            spread.clear();
            self.buckets[i] = spread;
        }
        self.buckets[0].pop().map(|(_, n)| n)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The flood with a binary heap, ties by node index: the reference.
    fn fill_levels_with_a_heap(dem: &Heightfield) -> Vec<f32> {
        use std::cmp::Reverse;
        use std::collections::BinaryHeap;
        let (cols, rows) = (dem.cols(), dem.rows());
        let z = dem.values();
        let mut filled = vec![f32::NAN; cols * rows];
        let mut heap = BinaryHeap::new();
        for k in 0..z.len() {
            let (c, r) = (k % cols, k / cols);
            let edge = c == 0 || r == 0 || c + 1 == cols || r + 1 == rows;
            if !z[k].is_nan() && (edge || neighbours(cols, rows, k).any(|n| z[n].is_nan())) {
                filled[k] = z[k];
                heap.push(Reverse((key(z[k]), k)));
            }
        }
        while let Some(Reverse((_, k))) = heap.pop() {
            for n in neighbours(cols, rows, k) {
                if !z[n].is_nan() && filled[n].is_nan() {
                    filled[n] = z[n].max(filled[k]);
                    heap.push(Reverse((key(filled[n]), n)));
                }
            }
        }
        filled
    }

    /// On rough random grids with nodata holes and many equal heights (depressions, flats and
    /// ties everywhere), the radix queue's levels are the heap's, bit for bit.
    #[test]
    fn the_radix_queue_floods_as_a_heap_does() {
        let mut seed = 0x2545_f491_4f6c_dd1d_u64;
        let mut next = move || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            seed
        };
        for (cols, rows, levels, holes) in [(60, 40, 1000, 0), (37, 53, 7, 30), (80, 80, 50, 200)] {
            let mut z: Vec<f32> = (0..cols * rows)
                .map(|_| (next() % levels) as f32 * 0.5 - 3.0)
                .collect();
            for _ in 0..holes {
                z[(next() % (cols * rows) as u64) as usize] = f32::NAN;
            }
            let t = crate::terrain::georef::GeoTransform::new(0.0, rows as f64, 1.0, 1.0).unwrap();
            let dem =
                Heightfield::new(rows, cols, z, t, crate::terrain::Crs::default(), None).unwrap();
            let (ours, heap) = (fill_levels(&dem), fill_levels_with_a_heap(&dem));
            let raised = ours
                .iter()
                .zip(dem.values())
                .filter(|(l, h)| **l > **h)
                .count();
            assert!(
                raised > cols * rows / 20,
                "{raised}: a grid with depressions"
            );
            for (k, (a, b)) in ours.iter().zip(&heap).enumerate() {
                assert_eq!(a.to_bits(), b.to_bits(), "node {k}: {a} against {b}");
            }
        }
    }

    /// The queue hands back every node, lowest key first, when each key pushed is at least
    /// the last popped.
    #[test]
    fn the_radix_queue_pops_in_rising_order() {
        let mut q = RadixQueue::<usize>::new();
        let heights = [-2.5f32, 0.0, -0.0, 7.25, 3.0, 1e6, -1e6, 3.0];
        for (n, &h) in heights.iter().enumerate() {
            q.push(key(h), n);
        }
        let mut popped = Vec::new();
        while let Some(n) = q.pop() {
            popped.push(if n == 100 { 5.0 } else { heights[n] });
            if n == 4 {
                q.push(key(5.0), 100);
            }
            if n == 100 {
                break;
            }
        }
        assert_eq!(popped, vec![-1e6, -2.5, -0.0, 0.0, 3.0, 3.0, 5.0]);
        assert_eq!(q.pop(), Some(3));
        assert_eq!(q.pop(), Some(5));
        assert_eq!(q.pop(), None);
    }
}
