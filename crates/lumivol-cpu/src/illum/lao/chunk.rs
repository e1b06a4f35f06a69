//! The scratch planes one chunk of slices keeps from one direction to the next
//! ([`ChunkState`]).

use super::sweep::Sweep;

/// The planes one chunk keeps.
#[derive(Debug, Clone, Default)]
pub(super) struct ChunkState {
    /// Transmittance planes `B`, `ring` of them, `wa × ha` each; slot `t mod ring`.
    pub(super) trans: Vec<f32>,
    /// Per row of every slot: true if the row is empty (`B = G = 1` throughout).
    pub(super) empty_rows: Vec<bool>,
    /// Glow planes `G` beside them, when τ emits.
    pub(super) glow: Option<Vec<f32>>,
    pub(super) trans_tags: Vec<i64>,
    /// Sum planes `I_k`, `wi × hi` each, and the plane each slot holds.
    pub(super) sums: Vec<f32>,
    pub(super) sum_tags: Vec<i64>,
    /// Where a window's rows start in the transmittance ring.
    pub(super) offsets: Vec<usize>,
    /// One line of data, interpolated across a row.
    pub(super) line: Vec<f32>,
    /// One row of a slice's result.
    pub(super) row: Vec<f32>,
    /// A group's slices, when their rows are strided in memory.
    pub(super) group_buf: Vec<f32>,
}

impl ChunkState {
    /// Sizes the buffers for `s` (growing them, never shrinking, so that a pass reuses them
    /// from one direction to the next) and forgets every plane.
    pub(super) fn prepare(&mut self, s: &Sweep, glow: bool) {
        let plane = s.wa * s.ha;
        let slots = s.sum_slots();
        let grow = |v: &mut Vec<f32>, n: usize| {
            if v.len() < n {
                v.resize(n, 0.0);
            }
        };
        grow(&mut self.trans, s.ring * plane);
        if self.empty_rows.len() < s.ring * s.ha {
            self.empty_rows.resize(s.ring * s.ha, false);
        }
        match (&mut self.glow, glow) {
            (Some(g), true) => grow(g, s.ring * plane),
            (g, true) => *g = Some(vec![0.0; s.ring * plane]),
            (g, false) => *g = None,
        }
        self.trans_tags.clear();
        self.trans_tags.resize(s.ring, i64::MIN);
        grow(&mut self.sums, slots * s.wi * s.hi);
        self.sum_tags.clear();
        self.sum_tags.resize(slots, i64::MIN);
        self.offsets.resize(s.m, 0);
        grow(&mut self.line, s.grids.n.iter().copied().max().unwrap_or(2));
        grow(&mut self.row, s.gp[0]);
        if s.axes[0] != 0 {
            grow(&mut self.group_buf, s.group * s.gp[0] * s.gp[1]);
        }
    }

    pub(super) fn byte_size(&self) -> usize {
        4 * (self.trans.len()
            + self.glow.as_ref().map_or(0, |g| g.len())
            + self.sums.len()
            + self.line.len()
            + self.row.len()
            + self.group_buf.len())
            + 8 * (self.trans_tags.len() + self.sum_tags.len() + self.offsets.len())
            + self.empty_rows.len()
    }
}
