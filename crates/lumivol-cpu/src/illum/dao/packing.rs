//! Histogram packing (Ropinski et al. 2008, §4.1): the `n` fine bins are grouped into `j`
//! packed bins by iterative splitting of the value range, from the data's global histogram.
//!
//! Start with one interval holding every fine bin. Each step splits the interval of largest
//! mass `½·count/V + ½·width/n` (among those of at least two fine bins) at the fine-bin
//! boundary that halves its mass best (ties to the boundary nearest its middle), until there
//! are `j` intervals. The count term gives resolution where the data are (a CT's soft tissue),
//! the width term keeps wide, sparse value ranges (bone, contrast) from being lumped into one
//! bin, since τ may put its features anywhere.

use lumivol_core::illum::dao::{fine_bin, DaoParams};
use lumivol_core::{with_voxels, CoreError, Result, Volume, Voxel};

/// The map from fine bins to packed bins, with the global histogram it was made from.
#[derive(Debug, Clone, PartialEq)]
pub struct Packing {
    /// Voxels per fine bin (the global histogram over `n = 2^b` bins of the raw range).
    pub counts: Vec<u64>,
    /// The packed bin of every fine bin (monotone: packed bins are intervals of fine bins).
    pub map: Vec<u16>,
    /// `j`, the number of packed bins.
    pub packed_bins: usize,
}

impl Packing {
    /// The global histogram of `volume` over `params.fine_bins()` bins and its packing into
    /// `params.packed_bins` bins.
    pub fn new(volume: &Volume, params: &DaoParams) -> Result<Packing> {
        params.validate()?;
        let n = params.fine_bins();
        let range = volume.raw_range();
        let mut counts = vec![0u64; n];
        with_voxels!(volume.data(), v => {
            for &x in v.iter() {
                counts[fine_bin(x.to_f64(), range, n)] += 1;
            }
        });
        Packing::from_counts(counts, params.packed_bins)
    }

    /// The packing of a global histogram `counts` (fine bins) into `j` bins.
    pub fn from_counts(counts: Vec<u64>, j: usize) -> Result<Packing> {
        let n = counts.len();
        if !(2..=n).contains(&j) || j > u16::MAX as usize {
            return Err(CoreError::InvalidParameter(format!("cannot pack {n} fine bins into {j}")));
        }
        let total = counts.iter().sum::<u64>().max(1) as f64;
        let mut prefix = vec![0.0f64; n + 1];
        for (i, &c) in counts.iter().enumerate() {
            // Step 1: the cumulative mass, ½·count/V + ½·(one bin)/n per fine bin.
            prefix[i + 1] = prefix[i] + 0.5 * c as f64 / total + 0.5 / n as f64;
        }
        let mass = |a: usize, b: usize| prefix[b] - prefix[a];
        // Intervals [a, b) of fine bins, kept sorted by a.
        let mut intervals = vec![(0usize, n)];
        while intervals.len() < j {
            // Step 2: the splittable interval of largest mass (ties to the lowest).
            let Some((idx, &(a, b))) = intervals
                .iter()
                .enumerate()
                .filter(|(_, &(a, b))| b - a >= 2)
                .max_by(|x, y| mass(x.1 .0, x.1 .1).total_cmp(&mass(y.1 .0, y.1 .1)).then(y.0.cmp(&x.0)))
            else {
                break;
            };
            // Step 3: the boundary s ∈ (a, b) that halves its mass best.
            let half = 0.5 * (prefix[a] + prefix[b]);
            let mid2 = a + b;
            let s = (a + 1..b)
                .min_by(|&s, &t| {
                    (prefix[s] - half)
                        .abs()
                        .total_cmp(&(prefix[t] - half).abs())
                        .then((2 * s).abs_diff(mid2).cmp(&(2 * t).abs_diff(mid2)))
                })
                .unwrap_or(a + 1);
            intervals[idx] = (a, s);
            intervals.insert(idx + 1, (s, b));
        }
        let mut map = vec![0u16; n];
        for (p, &(a, b)) in intervals.iter().enumerate() {
            for m in &mut map[a..b] {
                *m = p as u16;
            }
        }
        Ok(Packing { counts, map, packed_bins: intervals.len() })
    }

    /// Checks that the fields agree (they are public): a global histogram and a map of the
    /// same length `n ≥ 2`, `2 ≤ j ≤ 256`, the map monotone, below `j` and using every packed bin.
    pub fn check(&self) -> Result<()> {
        let (n, j) = (self.map.len(), self.packed_bins);
        let ok = n >= 2
            && self.counts.len() == n
            && (2..=256).contains(&j)
            && self.map.first() == Some(&0)
            && self.map.last().map(|&m| m as usize + 1) == Some(j)
            && self.map.windows(2).all(|w| w[1] == w[0] || w[1] == w[0] + 1);
        if ok {
            Ok(())
        } else {
            Err(CoreError::InvalidParameter(format!(
                "inconsistent DAO packing: {n} fine bins, {j} packed bins"
            )))
        }
    }

    /// The fine bins of packed bin `p`, as a range.
    pub fn fine_range(&self, p: usize) -> std::ops::Range<usize> {
        let a = self.map.partition_point(|&m| (m as usize) < p);
        let b = self.map.partition_point(|&m| (m as usize) <= p);
        a..b
    }

    /// Sums a fine-bin histogram into packed bins.
    pub fn pack(&self, fine: &[f64]) -> Vec<f64> {
        let mut out = vec![0.0; self.packed_bins];
        for (k, &h) in fine.iter().enumerate() {
            if let Some(&p) = self.map.get(k) {
                out[p as usize] += h;
            }
        }
        out
    }
}
