//! Vector quantisation of the packed histograms (Ropinski et al. 2008, §4.2) by a
//! tree-structured code book (Gersho & Gray, "Vector Quantization and Signal Compression",
//! 1992, §17.4: greedy tree growing; the splitting is Linde, Buzo & Gray 1980's 2-means).
//!
//! Exhaustive k-means assigns every voxel to the nearest of `m` words, `V·m·j` operations per
//! iteration (9.4 M voxels × 2048 words × 16 bins ≈ 3·10¹¹ for CT_AVM): minutes per iteration on
//! two cores, the reason the paper's training took an hour. Here:
//!
//! 1. **Sample.** `S` voxels (default 2^18) are drawn at jittered regular positions of the
//!    linear index (deterministic).
//! 2. **Grow the tree.** Start with one leaf holding every sample. Repeatedly take the leaf of
//!    largest squared error `Σ|h − c|²` and split it by 2-means: the two halves of its samples
//!    on either side of its mean along the bin of largest variance start it, then 6 Lloyd
//!    steps; the split is the hyperplane `w·h > t` between the two centroids (`w = c₁ − c₀`,
//!    `t = (|c₁|² − |c₀|²)/2`), and the leaf's samples are divided by that hyperplane. Stop at
//!    `m` leaves, or when no leaf has error left (every leaf a single histogram).
//! 3. **Assign.** Every voxel descends the tree, one dot product of `j` per level
//!    (`≈ log₂ m` levels): `V·j·log₂ m` instead of `V·j·m`.
//! 4. **Code words.** Each leaf's word is the mean of *all* voxels assigned to it (summed
//!    in integers, so independent of the thread count), the word minimising that cluster's
//!    squared error; since `O_env` and `E_env` are linear in the histogram, the cluster's
//!    value is then the mean of its voxels' exact values.
//! 5. **Refine.** A tree's cells are not the nearest-word cells. Three Lloyd steps fix most of
//!    that cheaply: each voxel moves to the nearest of its word and that word's 8 nearest
//!    words (`9·j` per voxel instead of `m·j`), then the words are the means again. Neither
//!    half of a step can raise the squared error. On the headsq CT at m = 2048 the mean
//!    `O_env` error falls from 9.7e-3 (tree alone) to 8.7e-3; 8 steps with 16 neighbours
//!    reach 8.4e-3, so the tree's cells were close to a local optimum already.

use super::histogram::PackedHistograms;
use lumivol_core::progress::Progress;
use lumivol_core::{CoreError, Result};
use rayon::prelude::*;
use std::collections::BinaryHeap;

/// Lloyd iterations per split.
const LLOYD_STEPS: usize = 6;
/// Voxels per assignment task.
const CHUNK: usize = 1 << 14;
/// Lloyd refinement steps after the tree assignment.
const REFINE_STEPS: usize = 3;
/// Neighbouring words a voxel may move to in a refinement step.
const NEIGHBOURS: usize = 8;

/// A node of the tree: a leaf with its cluster number, or a hyperplane and two children.
#[derive(Debug, Clone)]
enum Node {
    Leaf(u16),
    Split { w: Vec<f32>, t: f32, left: usize, right: usize },
}

/// A leaf still growing: its node, samples, and squared error.
struct Growing {
    node: usize,
    samples: Vec<u32>,
    sse: f64,
}
impl PartialEq for Growing {
    fn eq(&self, o: &Self) -> bool {
        self.sse.total_cmp(&o.sse).is_eq() && self.node == o.node
    }
}
impl Eq for Growing {}
impl PartialOrd for Growing {
    fn partial_cmp(&self, o: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(o))
    }
}
impl Ord for Growing {
    /// Largest error first; ties to the older node, so the order is deterministic.
    fn cmp(&self, o: &Self) -> std::cmp::Ordering {
        self.sse.total_cmp(&o.sse).then(o.node.cmp(&self.node))
    }
}

/// The trained tree: its nodes and the number of leaves (clusters).
#[derive(Debug, Clone)]
pub(crate) struct Tree {
    nodes: Vec<Node>,
    pub clusters: usize,
}

/// The sampled training vectors (fractions `LH_j/W`, `j` per sample).
fn sample(hist: &PackedHistograms, count: usize) -> Vec<f32> {
    let v = hist.voxels();
    let s = count.min(v);
    let unit = PackedHistograms::unit();
    let mut out = Vec::with_capacity(s * hist.bins);
    for i in 0..s {
        // splitmix64 of i gives the jitter u ∈ [0, 1) inside stratum i.
        let mut z = (i as u64).wrapping_add(0x9E37_79B9_7F4A_7C15);
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        let u = ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64;
        let idx = (((i as f64 + u) * v as f64 / s as f64) as usize).min(v - 1);
        out.extend(hist.row(idx).iter().map(|&q| q as f32 * unit));
    }
    out
}

/// Mean of the samples `idx` (rows of `d` in `data`) and their squared error about it.
fn mean_sse(data: &[f32], d: usize, idx: &[u32]) -> (Vec<f64>, f64) {
    let (sum, sq) = idx
        .par_chunks(4096)
        .map(|ch| {
            let mut s = vec![0.0f64; d];
            let mut q = 0.0f64;
            for &i in ch {
                for (k, &x) in data[i as usize * d..][..d].iter().enumerate() {
                    s[k] += x as f64;
                    q += (x as f64) * (x as f64);
                }
            }
            (s, q)
        })
        // Partial sums in chunk order, added in that order: the same result for any thread count.
        .collect::<Vec<_>>()
        .into_iter()
        .fold((vec![0.0; d], 0.0), |a, b| (a.0.iter().zip(&b.0).map(|(x, y)| x + y).collect(), a.1 + b.1));
    let n = idx.len().max(1) as f64;
    let mean: Vec<f64> = sum.iter().map(|s| s / n).collect();
    let sse = (sq - n * mean.iter().map(|m| m * m).sum::<f64>()).max(0.0);
    (mean, sse)
}

/// `w·h` with eight partial sums (so that it vectorises), added in a fixed order.
#[inline(always)]
fn dot(w: &[f32], h: &[f32]) -> f32 {
    let mut acc = [0.0f32; 8];
    let (wc, hc) = (w.chunks_exact(8), h.chunks_exact(8));
    let tail: f32 = wc.remainder().iter().zip(hc.remainder()).map(|(a, b)| a * b).sum();
    for (a, b) in wc.zip(hc) {
        for k in 0..8 {
            acc[k] += a[k] * b[k];
        }
    }
    acc.iter().sum::<f32>() + tail
}

/// `w·h > t`: the side of hyperplane `(w, t)` that sample `h` lies on.
#[inline(always)]
fn right_of(w: &[f32], t: f32, h: &[f32]) -> bool {
    dot(w, h) > t
}

/// The hyperplane between centroids `c0` and `c1`.
fn hyperplane(c0: &[f64], c1: &[f64]) -> (Vec<f32>, f32) {
    let w: Vec<f32> = c0.iter().zip(c1).map(|(a, b)| (b - a) as f32).collect();
    let t = c0.iter().zip(c1).map(|(a, b)| (b * b - a * a) / 2.0).sum::<f64>() as f32;
    (w, t)
}

/// Divides the samples by a hyperplane: (left, right).
fn divide(data: &[f32], d: usize, idx: &[u32], w: &[f32], t: f32) -> (Vec<u32>, Vec<u32>) {
    idx.iter().partition(|&&i| !right_of(w, t, &data[i as usize * d..][..d]))
}

/// Splits the samples `idx` by 2-means; `None` if they cannot be split (all equal).
/// A split: hyperplane `(w, t)` and the samples left and right of it.
struct Split {
    w: Vec<f32>,
    t: f32,
    left: Vec<u32>,
    right: Vec<u32>,
}

fn split(data: &[f32], d: usize, idx: &[u32], mean: &[f64]) -> Option<Split> {
    // Step 1: the bin of largest variance; the halves either side of the mean along it.
    let var =
        |k: usize| idx.iter().map(|&i| (data[i as usize * d + k] as f64 - mean[k]).powi(2)).sum::<f64>();
    let k = (0..d).max_by(|&a, &b| var(a).total_cmp(&var(b)))?;
    let mut w = vec![0.0f32; d];
    w[k] = 1.0;
    let (mut left, mut right) = divide(data, d, idx, &w, mean[k] as f32);
    let mut t = mean[k] as f32;
    // Step 2: Lloyd steps between the two centroids.
    for _ in 0..LLOYD_STEPS {
        if left.is_empty() || right.is_empty() {
            break;
        }
        let (c0, _) = mean_sse(data, d, &left);
        let (c1, _) = mean_sse(data, d, &right);
        (w, t) = hyperplane(&c0, &c1);
        (left, right) = divide(data, d, idx, &w, t);
    }
    (!left.is_empty() && !right.is_empty()).then_some(Split { w, t, left, right })
}

/// Grows the tree on `S = params.train_samples` samples of `hist` up to `m` leaves.
pub(crate) fn train(
    hist: &PackedHistograms,
    train_samples: usize,
    m: usize,
    progress: &dyn Progress,
) -> Result<Tree> {
    let d = hist.bins;
    let data = sample(hist, train_samples);
    let all: Vec<u32> = (0..(data.len() / d.max(1)) as u32).collect();
    let (_, sse) = mean_sse(&data, d, &all);
    let mut nodes = vec![Node::Leaf(0)];
    let mut heap = BinaryHeap::from([Growing { node: 0, samples: all, sse }]);
    let mut leaves = 1;
    progress.start("DAO code book", m as u64);
    progress.advance(1);
    while leaves < m {
        if progress.cancelled() {
            progress.finish();
            return Err(CoreError::Cancelled);
        }
        let Some(g) = heap.pop() else { break };
        if g.sse.is_nan() || g.sse <= 0.0 {
            break;
        }
        let (mean, _) = mean_sse(&data, d, &g.samples);
        let Some(Split { w, t, left, right }) = split(&data, d, &g.samples, &mean) else {
            continue;
        };
        let (l, r) = (nodes.len(), nodes.len() + 1);
        nodes.push(Node::Leaf(0));
        nodes.push(Node::Leaf(0));
        nodes[g.node] = Node::Split { w, t, left: l, right: r };
        for (node, samples) in [(l, left), (r, right)] {
            let (_, sse) = mean_sse(&data, d, &samples);
            heap.push(Growing { node, samples, sse });
        }
        leaves += 1;
        progress.advance(1);
    }
    progress.finish();
    // Number the leaves in node order.
    let mut clusters = 0usize;
    for n in nodes.iter_mut() {
        if let Node::Leaf(c) = n {
            *c = clusters as u16;
            clusters += 1;
        }
    }
    Ok(Tree { nodes, clusters })
}

impl Tree {
    /// The cluster of histogram `h` (fractions).
    #[inline]
    fn find(&self, h: &[f32]) -> u16 {
        let mut i = 0;
        loop {
            match self.nodes.get(i) {
                Some(Node::Split { w, t, left, right }) => {
                    i = if right_of(w, *t, h) { *right } else { *left }
                }
                Some(Node::Leaf(c)) => return *c,
                None => return 0,
            }
        }
    }
}

/// One pass over every voxel: `choose(h, old id)` gives its new cluster; returns the integer
/// sums of the stored values and the counts per cluster. Runs of equal histograms (air,
/// homogeneous tissue) with equal old ids are chosen for once.
fn assign_pass(
    hist: &PackedHistograms,
    ids: &mut [u16],
    clusters: usize,
    choose: &(dyn Fn(&[f32], u16) -> u16 + Sync),
    progress: &dyn Progress,
) -> Result<(Vec<u64>, Vec<u64>)> {
    let (d, c) = (hist.bins, clusters);
    let unit = PackedHistograms::unit();
    let sums = ids
        .par_chunks_mut(CHUNK)
        .enumerate()
        .try_fold(
            || (vec![0u64; c * d], vec![0u64; c], Vec::new()),
            |(mut sum, mut count, mut rows), (k, ids)| {
                if progress.cancelled() {
                    return Err(CoreError::Cancelled);
                }
                hist.block(k * CHUNK, ids.len(), &mut rows);
                let mut h = vec![0.0f32; d];
                let mut last: Option<(&[u16], u16, u16)> = None;
                for (id, row) in ids.iter_mut().zip(rows.chunks_exact(d)) {
                    let old = *id;
                    *id = match last {
                        Some((r, o, new)) if o == old && r == row => new,
                        _ => {
                            for (x, &q) in h.iter_mut().zip(row) {
                                *x = q as f32 * unit;
                            }
                            choose(&h, old)
                        }
                    };
                    last = Some((row, old, *id));
                    let k = (*id as usize).min(c - 1);
                    count[k] += 1;
                    for (s, &q) in sum[k * d..][..d].iter_mut().zip(row) {
                        *s += q as u64;
                    }
                }
                progress.advance(1);
                Ok((sum, count, rows))
            },
        )
        .map(|r| r.map(|(s, c, _)| (s, c)))
        .try_reduce(
            || (vec![0u64; c * d], vec![0u64; c]),
            |mut a, b| {
                a.0.iter_mut().zip(&b.0).for_each(|(x, y)| *x += y);
                a.1.iter_mut().zip(&b.1).for_each(|(x, y)| *x += y);
                Ok(a)
            },
        );
    sums
}

/// The mean of each cluster's voxels (as fractions); an empty cluster keeps `old`'s word.
fn means(sum: &[u64], count: &[u64], d: usize, old: Option<&[f32]>) -> Vec<f32> {
    let unit = PackedHistograms::unit();
    (0..sum.len())
        .map(|i| match (count[i / d], old) {
            (0, Some(o)) => o.get(i).copied().unwrap_or(0.0),
            (n, _) => (sum[i] as f64 / n.max(1) as f64) as f32 * unit,
        })
        .collect()
}

/// `|a − b|²` with eight partial sums, added in a fixed order.
#[inline(always)]
fn dist2(a: &[f32], b: &[f32]) -> f32 {
    let mut acc = [0.0f32; 8];
    let (ac, bc) = (a.chunks_exact(8), b.chunks_exact(8));
    let tail: f32 = ac.remainder().iter().zip(bc.remainder()).map(|(x, y)| (x - y) * (x - y)).sum();
    for (x, y) in ac.zip(bc) {
        for k in 0..8 {
            acc[k] += (x[k] - y[k]) * (x[k] - y[k]);
        }
    }
    acc.iter().sum::<f32>() + tail
}

/// For every word, itself and its [`NEIGHBOURS`] nearest other words (ties to the lower index).
fn neighbours(words: &[f32], d: usize) -> Vec<Vec<u16>> {
    let c = words.len() / d.max(1);
    (0..c)
        .into_par_iter()
        .map(|a| {
            let wa = &words[a * d..][..d];
            let mut near: Vec<(f32, u16)> =
                (0..c).filter(|&b| b != a).map(|b| (dist2(wa, &words[b * d..][..d]), b as u16)).collect();
            let k = NEIGHBOURS.min(near.len());
            if k < near.len() {
                near.select_nth_unstable_by(k, |x, y| x.0.total_cmp(&y.0).then(x.1.cmp(&y.1)));
            }
            std::iter::once(a as u16).chain(near[..k].iter().map(|n| n.1)).collect()
        })
        .collect()
}

/// Steps 3–5: every voxel down the tree, each word the mean of its voxels, then
/// [`REFINE_STEPS`] Lloyd steps in which a voxel moves to the nearest of its word's
/// neighbours. Returns (ids, code book: `clusters × j` fractions).
pub(crate) fn assign(
    hist: &PackedHistograms,
    tree: &Tree,
    progress: &dyn Progress,
) -> Result<(Vec<u16>, Vec<f32>)> {
    let (d, c) = (hist.bins, tree.clusters);
    let mut ids = vec![0u16; hist.voxels()];
    let chunks = ids.len().div_ceil(CHUNK) as u64;
    progress.start("DAO assignment", chunks * (1 + REFINE_STEPS as u64));
    let result = (|| -> Result<Vec<f32>> {
        let (sum, count) = assign_pass(hist, &mut ids, c, &|h, _| tree.find(h), progress)?;
        let mut words = means(&sum, &count, d, None);
        for _ in 0..REFINE_STEPS {
            let near = neighbours(&words, d);
            let choose = |h: &[f32], old: u16| {
                let cand = near.get(old as usize).map(|v| v.as_slice()).unwrap_or(&[]);
                let mut best = (f32::INFINITY, old);
                for &w in cand {
                    let e = dist2(h, &words[w as usize * d..][..d]);
                    if e < best.0 {
                        best = (e, w);
                    }
                }
                best.1
            };
            let (sum, count) = assign_pass(hist, &mut ids, c, &choose, progress)?;
            words = means(&sum, &count, d, Some(&words));
        }
        Ok(words)
    })();
    progress.finish();
    Ok((ids, result?))
}

/// The mean squared quantisation error `(1/V)·Σ_x |LH(x)/W − word(id(x))|²`.
pub fn quantisation_error(hist: &PackedHistograms, ids: &[u16], words: &[f32]) -> f64 {
    let d = hist.bins;
    let unit = PackedHistograms::unit();
    let total: f64 = ids
        .par_chunks(CHUNK)
        .enumerate()
        .map(|(k, ids)| {
            let mut rows = Vec::new();
            hist.block(k * CHUNK, ids.len(), &mut rows);
            let mut e = 0.0f64;
            for (&id, row) in ids.iter().zip(rows.chunks_exact(d)) {
                let w = words.get(id as usize * d..(id as usize + 1) * d).unwrap_or(&[]);
                e += row.iter().zip(w).map(|(&q, &c)| ((q as f32 * unit - c) as f64).powi(2)).sum::<f64>();
            }
            e
        })
        .sum();
    total / ids.len().max(1) as f64
}
