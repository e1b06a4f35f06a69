//! The brick walk: a 3D DDA over the brick grid (with a border), without branches.

use super::IndexRay;
use glam::{Vec3, Vec3A, Vec3Swizzles};
use lumivol_core::grid::{BrickGrid, Occupancy, BRICK};

/// A [`WalkGrid`] brick τ leaves empty.
pub(crate) const EMPTY: u8 = 0;
/// A [`WalkGrid`] brick that may hold visible samples.
pub(crate) const OCCUPIED: u8 = 1;
/// A [`WalkGrid`] brick outside the grid: the ray has left the volume.
pub(crate) const BORDER: u8 = 2;

/// The brick grid as [`BrickWalk`] indexes it, with one brick of border on every side: a walk
/// that rounding carries one face past the grid (the last ulp before t1) lands on a border
/// brick, where the marches stop, so the walk needs no test of its own for leaving the grid.
/// Built per frame from the grid and the mode's occupancy (40 000 entries for a 256³ volume).
pub(crate) struct WalkGrid {
    /// Bricks of the grid along x, y, z (without the border).
    dims: [i32; 3],
    /// Linear-index strides of the padded grid.
    stride: [i32; 3],
    /// Per padded brick: [`EMPTY`], [`OCCUPIED`] (may hold visible samples under the mode's
    /// occupancy: DVR, iso) or [`BORDER`].
    pub occupied: Vec<u8>,
    /// Per padded brick: the largest `sign·raw` a sample there can reach (MIP; −∞ on the
    /// border).
    pub best: Vec<f32>,
}

impl WalkGrid {
    /// The walk grid of `grid` under `occupancy`, with MIP's per-brick bests when `mip_sign`
    /// is given (the sign of the rescale slope).
    pub fn new(grid: &BrickGrid, occupancy: &Occupancy, mip_sign: Option<f32>) -> WalkGrid {
        let d = grid.dims;
        let p = d.map(|n| n + 2);
        let mut occupied = vec![BORDER; p[0] * p[1] * p[2]];
        let mut best = vec![f32::NEG_INFINITY; if mip_sign.is_some() { occupied.len() } else { 0 }];
        for z in 0..d[2] {
            for y in 0..d[1] {
                for x in 0..d[0] {
                    let (i, j) = (x + d[0] * (y + d[1] * z), x + 1 + p[0] * (y + 1 + p[1] * (z + 1)));
                    occupied[j] =
                        if occupancy.coarse.get(i).copied().unwrap_or(true) { OCCUPIED } else { EMPTY };
                    if let Some(sign) = mip_sign {
                        let r = grid.ranges[i];
                        best[j] = if sign > 0.0 { r[1] } else { -r[0] };
                    }
                }
            }
        }
        WalkGrid { dims: d.map(|n| n as i32), stride: [1, p[0] as i32, (p[0] * p[1]) as i32], occupied, best }
    }

    /// The grid brick holding index-space position `p`, clamped into the grid.
    #[inline(always)]
    fn brick_of(&self, p: Vec3) -> [i32; 3] {
        [0, 1, 2].map(|a| ((p[a].max(0.0) as i32) / BRICK as i32).min(self.dims[a] - 1))
    }
}

/// The bricks a ray crosses between `t0` and `t1`, front to back, by a 3D DDA (Amanatides &
/// Woo 1987; pbrt-v4's majorant-grid walk): yields `(brick, t_enter, t_exit)`, `brick` the
/// linear index in the [`WalkGrid`] (padded).
///
/// Each step advances every axis whose brick face comes first (several at once where the ray
/// crosses an edge or a corner, which skips only bricks it would cross over zero length), by
/// masks rather than branches: which axis comes next is as good as random from brick to brick,
/// and branching on it cost a branch mispredicted per two bricks (measured by callgrind).
pub(crate) struct BrickWalk {
    /// The brick's linear index in the [`WalkGrid`], and its change for each mask of axes
    /// advanced at once.
    idx: i32,
    idx_step: [i32; 8],
    t_max: Vec3A,
    t_delta: Vec3A,
    t_enter: f32,
    t1: f32,
    done: bool,
}

impl BrickWalk {
    /// Starts the walk at `t0`.
    #[inline(always)]
    pub fn new(grid: &WalkGrid, ray: &IndexRay, t0: f32, t1: f32) -> BrickWalk {
        let b = BRICK as f32;
        let p = ray.o + ray.d * t0;
        let cell = grid.brick_of(p);
        let stride = grid.stride;
        let mut step = [0i32; 3];
        let mut t_max = [f32::INFINITY; 3];
        // An axis the ray runs along never reaches a face: t_max stays infinite (and t_delta
        // 0, so that the masked advance never forms ∞·0).
        let mut t_delta = [0f32; 3];
        // (An axis whose 1/d overflows, d subnormal, counts as one the ray runs along: its
        // t_max would be 0·∞ = NaN at a face, and no comparison would ever pick an axis.)
        for a in 0..3 {
            if !ray.inv_d[a].is_finite() {
                continue;
            }
            if ray.d[a] > 0.0 {
                step[a] = 1;
                t_max[a] = ((cell[a] + 1) as f32 * b - ray.o[a]) * ray.inv_d[a];
                t_delta[a] = b * ray.inv_d[a];
            } else if ray.d[a] < 0.0 {
                step[a] = -1;
                t_max[a] = (cell[a] as f32 * b - ray.o[a]) * ray.inv_d[a];
                t_delta[a] = -b * ray.inv_d[a];
            }
        }
        // Padded coordinates: brick c of the grid is c + 1 in the walk grid.
        let idx = (0..3).map(|a| (cell[a] + 1) * stride[a]).sum();
        // Bit a of the mask is axis a.
        let [sx, sy, sz] = [0, 1, 2].map(|a| step[a] * stride[a]);
        let idx_step = [0, sx, sy, sx + sy, sz, sx + sz, sy + sz, sx + sy + sz];
        BrickWalk {
            idx,
            idx_step,
            t_max: Vec3A::from_array(t_max),
            t_delta: Vec3A::from_array(t_delta),
            t_enter: t0,
            t1,
            done: false,
        }
    }
}

impl Iterator for BrickWalk {
    type Item = (usize, f32, f32);

    #[inline(always)]
    fn next(&mut self) -> Option<(usize, f32, f32)> {
        loop {
            if self.done {
                return None;
            }
            // The first brick face and the axes that reach it, in SIMD lanes: a comparison
            // lands in a mask and the advance is masked, where scalar code would branch. An
            // axis reaches it when its face comes no later than the other two: comparing with
            // the lanes rotated keeps the minimum off the path from one t_max to the next
            // (measured: the walk is bound by that path's latency).
            let t = self.t_max;
            let reach = t.cmple(t.yzx()) & t.cmple(t.zxy());
            let t_face = t.min_element();
            let t_in = self.t_enter;
            // (Not `f32::min`: neither is NaN, and its NaN handling costs instructions here.)
            let t_out = if t_face < self.t1 { t_face } else { self.t1 };
            let idx = self.idx as usize;
            // Advance to the next brick (or end the walk) before yielding this one.
            let bits = reach.bitmask() as usize & 7;
            // SAFETY: a 3-lane mask has 3 bits; the table has all 8 of their values.
            self.idx += unsafe { *self.idx_step.get_unchecked(bits) };
            self.t_max += Vec3A::select(reach, self.t_delta, Vec3A::ZERO);
            // The ray's [t0, t1] lies in the grid, so the walk ends by t1; where rounding puts
            // a face just before t1 it steps once more, onto the walk grid's border (where the
            // marches stop). A mask of no axis (only a NaN t_max gives one) ends it too.
            self.done = (t_out >= self.t1) | (bits == 0);
            self.t_enter = t_out;
            if t_out > t_in {
                return Some((idx, t_in, t_out));
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::raycast::test_util::{grid, lcg, ray};

    /// The walk's segments tile [t0, t1] without gaps or overlaps, and each one's midpoint lies
    /// in the brick it names: for random rays, rays along axes and faces, and rays through
    /// brick edges and corners (where several axes advance at once).
    #[test]
    fn brick_walk_tiles_the_ray_with_the_bricks_it_crosses() {
        let n = 37; // 36 cells: 4.5 bricks per axis, a partial last brick
        let g = grid(n);
        let all = Occupancy { coarse: vec![true; g.ranges.len()], fine_bits: vec![] };
        let w = WalkGrid::new(&g, &all, None);
        let max = Vec3::splat((n - 1) as f32);
        let mut rays = vec![
            ray(Vec3::new(-5.0, 3.0, 4.0), Vec3::X),
            ray(Vec3::new(40.0, 0.0, 36.0), -Vec3::X),
            ray(Vec3::new(-1.0, -1.0, -1.0), Vec3::ONE),
            ray(Vec3::new(0.0, 8.0, 16.0), Vec3::new(1.0, 1.0, 0.0)),
            ray(Vec3::new(36.0, 36.0, 0.5), Vec3::new(-1.0, -1.0, 0.0)),
            // A subnormal direction component (1/d overflows) from a brick face: 0·∞ there.
            ray(Vec3::new(16.0, -3.0, 4.0), Vec3::new(-1e-40, 1.0, 0.3)),
        ];
        let mut st = 7u64;
        for _ in 0..500 {
            let o = Vec3::new(lcg(&mut st), lcg(&mut st), lcg(&mut st)) * 60.0 - 12.0;
            let d = Vec3::new(lcg(&mut st), lcg(&mut st), lcg(&mut st)) * 2.0 - 1.0;
            if d.length() > 0.1 {
                rays.push(ray(o, d));
            }
        }
        let mut walked = 0;
        for r in &rays {
            let Some((t0, t1)) = r.clip(max) else { continue };
            let mut t = t0;
            // (`take`: a walk that stopped advancing fails here instead of hanging.)
            for (idx, a, b) in BrickWalk::new(&w, r, t0, t1).take(10_000) {
                assert!((a - t).abs() <= 1e-4 * t1.abs().max(1.0), "gap or overlap at {t}: {a} ({r:?})");
                assert!(b > a && b <= t1, "{a}..{b} outside ..{t1}");
                let m = r.o + r.d * (0.5 * (a + b));
                let c = g.brick_of(m.to_array());
                let pd = g.dims.map(|n| n + 2);
                let want = c[0] + 1 + pd[0] * (c[1] + 1 + pd[1] * (c[2] + 1));
                if w.occupied[idx] == BORDER {
                    // Only the rounding error before t1, at the very end.
                    assert!(
                        b == t1 && b - a <= 1e-5 * t1.abs().max(1.0),
                        "border at {a}..{b} of ..{t1} ({r:?})"
                    );
                } else {
                    assert_eq!(idx, want, "segment {a}..{b} midpoint {m} ({r:?})");
                }
                t = b;
                walked += 1;
            }
            assert!((t - t1).abs() <= 1e-4 * t1.abs().max(1.0), "walk ended at {t}, not {t1}");
        }
        assert!(walked > 500, "{walked} segments");
    }
}
