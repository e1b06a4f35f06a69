//! Clipping planes and a crop box: the part of the world a frame and every illumination pass
//! keep (issue #20).
//!
//! A [`Clip`] is an intersection of half-spaces in world coordinates (millimetres): each plane
//! `[nx, ny, nz, d]` keeps the points `x` with `n·x ≤ d`, and the optional crop box
//! `[x0, y0, z0, x1, y1, z1]` keeps `x0 ≤ x ≤ x1`, `y0 ≤ y ≤ y1`, `z0 ≤ z ≤ z1` (the six planes
//! of [`Clip::halfspaces`]). The kept region is convex, so a ray or a line of samples keeps one
//! interval of its parameter ([`IndexClip::segment`]).
//!
//! How the backends apply it: the opacity of a sample outside the kept region is zero, for the
//! ray caster (which clips its ray segment to the region, so its first sample lies on the cut)
//! and for the passes that classify samples by τ (LAO, GLP's shadows and scattering): a cut
//! surface is lit and shadowed as if the removed part were gone. A pass that depends on the
//! clip says so in [`crate::illum::Depends::clip`], and its key holds [`Clip::key`].
//!
//! At most [`MAX_HALFSPACES`] half-spaces in all (planes plus the crop box's six): the GPU
//! ray caster holds them in its frame uniforms.

use crate::error::{CoreError, Result};
use crate::volume::{Geometry, Volume, Voxel, VoxelData};
use glam::{DVec3, Vec3};
use serde::{Deserialize, Serialize};

/// The most half-spaces a [`Clip`] holds, the crop box's six included (the GPU frame uniforms'
/// `clip_planes` array; shared with WGSL as `MAX_CLIP_PLANES`).
pub const MAX_HALFSPACES: usize = 16;

/// Clipping planes and a crop box in world coordinates (see the module documentation).
/// `Copy`, so that [`crate::render::RenderParams`] stays `Copy`; made by [`Clip::new`], which
/// checks it, or parsed from a scene file's `"clip": {"planes": [[nx, ny, nz, d], …], "crop":
/// [x0, y0, z0, x1, y1, z1]}`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(try_from = "ClipSpec", into = "ClipSpec")]
pub struct Clip {
    planes: [[f64; 4]; MAX_HALFSPACES],
    count: usize,
    crop: Option<[f64; 6]>,
}

/// A [`Clip`] as scene files write it.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ClipSpec {
    /// Planes `[nx, ny, nz, d]`, each keeping `n·x ≤ d`.
    #[serde(default)]
    pub planes: Vec<[f64; 4]>,
    /// The crop box `[x0, y0, z0, x1, y1, z1]`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub crop: Option<[f64; 6]>,
}

impl TryFrom<ClipSpec> for Clip {
    type Error = CoreError;
    fn try_from(s: ClipSpec) -> Result<Clip> {
        Clip::new(&s.planes, s.crop)
    }
}

impl From<Clip> for ClipSpec {
    fn from(c: Clip) -> ClipSpec {
        ClipSpec { planes: c.planes().to_vec(), crop: c.crop }
    }
}

impl Clip {
    /// No clipping: everything is kept.
    pub const NONE: Clip = Clip { planes: [[0.0; 4]; MAX_HALFSPACES], count: 0, crop: None };

    /// Planes `[nx, ny, nz, d]` (keeping `n·x ≤ d`) and an optional crop box
    /// `[x0, y0, z0, x1, y1, z1]`, world coordinates. Refuses a zero or non-finite normal, a
    /// non-finite offset, a crop box with a non-finite corner or `x0 > x1` (likewise y, z), and
    /// more than [`MAX_HALFSPACES`] half-spaces in all.
    pub fn new(planes: &[[f64; 4]], crop: Option<[f64; 6]>) -> Result<Clip> {
        let bad = |m: String| Err(CoreError::InvalidParameter(m));
        let total = planes.len() + if crop.is_some() { 6 } else { 0 };
        if total > MAX_HALFSPACES {
            return bad(format!(
                "clip: {} planes{} are {total} half-spaces, more than the {MAX_HALFSPACES} a frame holds",
                planes.len(),
                if crop.is_some() { " and a crop box (6)" } else { "" }
            ));
        }
        let mut clip = Clip::NONE;
        for (i, p) in planes.iter().enumerate() {
            let n = DVec3::new(p[0], p[1], p[2]);
            if !(n.is_finite() && p[3].is_finite()) {
                return bad(format!("clip plane {} {p:?}: every value must be finite", i + 1));
            }
            let len = n.length();
            if len < 1e-12 {
                return bad(format!("clip plane {} {p:?}: the normal must not be zero", i + 1));
            }
            clip.planes[i] = *p;
        }
        clip.count = planes.len();
        if let Some(c) = crop {
            if c.iter().any(|v| !v.is_finite()) {
                return bad(format!("crop box {c:?}: every corner coordinate must be finite"));
            }
            if (0..3).any(|a| c[a] > c[a + 3]) {
                return bad(format!(
                    "crop box {c:?}: the first corner must not exceed the second (x0 ≤ x1, y0 ≤ y1, z0 ≤ z1)"
                ));
            }
            clip.crop = Some(c);
        }
        Ok(clip)
    }

    /// True if nothing is clipped.
    pub fn is_none(&self) -> bool {
        self.count == 0 && self.crop.is_none()
    }

    /// The planes as given, `[nx, ny, nz, d]`.
    pub fn planes(&self) -> &[[f64; 4]] {
        &self.planes[..self.count]
    }

    /// The crop box, if any.
    pub fn crop(&self) -> Option<[f64; 6]> {
        self.crop
    }

    /// Every half-space `[nx, ny, nz, d]` (keeping `n·x ≤ d`): the planes, then the crop box's
    /// six (`−x ≤ −x0`, `x ≤ x1`, and likewise y and z).
    pub fn halfspaces(&self) -> Vec<[f64; 4]> {
        let mut h = self.planes().to_vec();
        if let Some(c) = self.crop {
            for a in 0..3 {
                let mut e = [0.0; 4];
                e[a] = -1.0;
                e[3] = -c[a];
                h.push(e);
                let mut e = [0.0; 4];
                e[a] = 1.0;
                e[3] = c[a + 3];
                h.push(e);
            }
        }
        h
    }

    /// True if world position `x` is kept (on a plane counts as kept).
    pub fn keeps(&self, x: DVec3) -> bool {
        self.halfspaces().iter().all(|h| DVec3::new(h[0], h[1], h[2]).dot(x) <= h[3])
    }

    /// A hash of the clip for pass keys: equal clips have equal keys (0 for none).
    pub fn key(&self) -> u64 {
        if self.is_none() {
            return 0;
        }
        // FNV-1a over the bits, so that the key is the same in every process.
        let mut h: u64 = 0xcbf2_9ce4_8422_2325;
        let mut eat = |v: f64| {
            for b in v.to_bits().to_le_bytes() {
                h = (h ^ b as u64).wrapping_mul(0x0100_0000_01b3);
            }
        };
        for p in self.planes() {
            p.iter().for_each(|&v| eat(v));
        }
        eat(self.crop.is_some() as u8 as f64);
        if let Some(c) = self.crop {
            c.iter().for_each(|&v| eat(v));
        }
        h.max(1)
    }

    /// The same half-spaces in the voxel-index space of data with `geometry`:
    /// `x = o + M·p` (`M` = [`Geometry::index_to_world_linear`]) turns `n·x ≤ d` into
    /// `(Mᵀn)·p ≤ d − n·o`.
    pub fn in_index_space(&self, geometry: &Geometry) -> IndexClip {
        let m = geometry.index_to_world_linear();
        let mut out = IndexClip::NONE;
        for (i, h) in self.halfspaces().iter().enumerate().take(MAX_HALFSPACES) {
            let n = DVec3::new(h[0], h[1], h[2]);
            let ni = m.transpose() * n;
            out.planes[i] = [ni.x, ni.y, ni.z, h[3] - n.dot(geometry.origin)];
            out.count = i + 1;
        }
        out
    }

    /// Per voxel of data of `dims` with `geometry` (x fastest): true where the voxel centre is
    /// kept.
    pub fn voxel_mask(&self, dims: [usize; 3], geometry: &Geometry) -> Vec<bool> {
        let c = self.in_index_space(geometry);
        let mut mask = Vec::with_capacity(dims.iter().product());
        for z in 0..dims[2] {
            for y in 0..dims[1] {
                for x in 0..dims[0] {
                    mask.push(c.keeps([x as f64, y as f64, z as f64]));
                }
            }
        }
        mask
    }

    /// The volume with every voxel whose centre the clip removes set to the data's lowest value
    /// (the smallest raw value, the largest with a negative rescale slope): for the passes that
    /// precompute from the voxels alone (vicinity shading's occluders, DAO's local histograms),
    /// where a removed voxel then occludes nothing, and is transparent under any τ that leaves the
    /// lowest value transparent. The voxels are copied; an unclipped volume too.
    pub fn clipped_volume(&self, volume: &Volume) -> Result<Volume> {
        let mask = self.voxel_mask(volume.dims(), &volume.geometry);
        let r = volume.raw_range();
        let fill = if volume.rescale.slope >= 0.0 { r.min } else { r.max };
        let data = crate::with_voxels!(volume.data(), v => fill_removed(v.as_slice(), &mask, fill));
        Ok(Volume::new(volume.dims(), data, volume.geometry)?
            .with_rescale(volume.rescale)?
            .with_name(format!("{} (clipped)", volume.name)))
    }
}

/// `v` with the voxels `mask` does not keep set to `fill`.
fn fill_removed<T: Voxel>(v: &[T], mask: &[bool], fill: f64) -> VoxelData {
    let f = T::from_f64(fill);
    T::into_data(v.iter().zip(mask).map(|(&x, &k)| if k { x } else { f }).collect())
}

/// A [`Clip`]'s half-spaces in voxel-index space ([`Clip::in_index_space`]): `[n, d]` keeping
/// `n·p ≤ d`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IndexClip {
    /// The half-spaces; the first `count` are used.
    pub planes: [[f64; 4]; MAX_HALFSPACES],
    /// How many there are.
    pub count: usize,
}

impl IndexClip {
    /// Keeps everything.
    pub const NONE: IndexClip = IndexClip { planes: [[0.0; 4]; MAX_HALFSPACES], count: 0 };

    /// True if nothing is clipped.
    pub fn is_none(&self) -> bool {
        self.count == 0
    }

    /// The half-spaces in use.
    pub fn planes(&self) -> &[[f64; 4]] {
        &self.planes[..self.count]
    }

    /// True if index-space position `p` is kept.
    #[inline]
    pub fn keeps(&self, p: [f64; 3]) -> bool {
        self.planes().iter().all(|h| h[0] * p[0] + h[1] * p[1] + h[2] * p[2] <= h[3])
    }

    /// The part of `[t0, t1]` where `o + t·d` is kept (`None` where none is): each half-space
    /// `n·(o + t·d) ≤ d'` bounds t from above where `n·d > 0`, from below where `n·d < 0`, and
    /// keeps all or nothing where `n·d = 0`.
    pub fn segment(&self, o: [f64; 3], d: [f64; 3], t0: f64, t1: f64) -> Option<(f64, f64)> {
        let (mut lo, mut hi) = (t0, t1);
        for h in self.planes() {
            let nd = h[0] * d[0] + h[1] * d[1] + h[2] * d[2];
            let room = h[3] - (h[0] * o[0] + h[1] * o[1] + h[2] * o[2]);
            if nd == 0.0 {
                if room < 0.0 {
                    return None;
                }
            } else if nd > 0.0 {
                hi = hi.min(room / nd);
            } else {
                lo = lo.max(room / nd);
            }
        }
        (hi >= lo).then_some((lo, hi))
    }

    /// The indices `i` in `[0, n)` of the samples `p0 + i·step·e_axis` that are kept, as a
    /// half-open range (empty when none is): a line of samples along a data axis, as the LAO
    /// sweep takes them.
    pub fn kept_run(&self, p0: [f64; 3], axis: usize, step: f64, n: usize) -> std::ops::Range<usize> {
        let mut d = [0.0; 3];
        d[axis] = step;
        match self.segment(p0, d, 0.0, (n as f64 - 1.0).max(0.0)) {
            None => 0..0,
            Some((lo, hi)) => {
                let (a, b) = (lo.ceil().max(0.0) as usize, (hi.floor() as i64 + 1).max(0) as usize);
                // Rounding may leave a sample just past a plane on either side: test the ends.
                let keeps = |i: usize| {
                    self.keeps([p0[0] + d[0] * i as f64, p0[1] + d[1] * i as f64, p0[2] + d[2] * i as f64])
                };
                let mut a = a.min(n);
                let mut b = b.min(n).max(a);
                while a < b && !keeps(a) {
                    a += 1;
                }
                while b > a && !keeps(b - 1) {
                    b -= 1;
                }
                a..b
            }
        }
    }

    /// The half-spaces in f32 for the ray casters (the CPU's and the GPU's frame uniforms,
    /// `clip_planes` in frame.wgsl): `[n, d]`, the rest zero.
    pub fn to_f32(&self) -> ([[f32; 4]; MAX_HALFSPACES], usize) {
        (self.planes.map(|h| h.map(|v| v as f32)), self.count)
    }
}

/// The ray casters' clip of a ray segment in f32, the same expression as `clip_segment` in
/// `ray.wgsl`: the part of `[t0, t1]` where `o + t·d` keeps `n·p ≤ d'` for every half-space of
/// `planes` (`None` where none is).
#[inline]
pub fn clip_segment_f32(planes: &[[f32; 4]], o: Vec3, d: Vec3, t0: f32, t1: f32) -> Option<(f32, f32)> {
    let (mut lo, mut hi) = (t0, t1);
    for h in planes {
        let n = Vec3::new(h[0], h[1], h[2]);
        let nd = n.dot(d);
        let room = h[3] - n.dot(o);
        if nd == 0.0 {
            if room < 0.0 {
                return None;
            }
        } else if nd > 0.0 {
            hi = hi.min(room / nd);
        } else {
            lo = lo.max(room / nd);
        }
    }
    (hi > lo).then_some((lo, hi))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bad_clips_are_clear_errors() {
        let msg = |r: Result<Clip>| r.unwrap_err().to_string();
        assert!(msg(Clip::new(&[[0.0, 0.0, 0.0, 1.0]], None)).contains("normal must not be zero"));
        assert!(msg(Clip::new(&[[f64::NAN, 0.0, 1.0, 1.0]], None)).contains("finite"));
        assert!(msg(Clip::new(&[[1.0, 0.0, 0.0, f64::INFINITY]], None)).contains("finite"));
        assert!(msg(Clip::new(&[], Some([0.0, 0.0, 0.0, 1.0, f64::NAN, 1.0]))).contains("finite"));
        assert!(msg(Clip::new(&[], Some([2.0, 0.0, 0.0, 1.0, 1.0, 1.0]))).contains("x0 ≤ x1"));
        assert!(msg(Clip::new(&[[1.0, 0.0, 0.0, 0.0]; 11], Some([0.0; 6]))).contains("half-spaces"));
        let bad: std::result::Result<Clip, _> = serde_json::from_str(r#"{"planes": [[0, 0, 0, 1]]}"#);
        assert!(bad.unwrap_err().to_string().contains("normal must not be zero"));
    }

    #[test]
    fn crop_box_is_its_six_planes() {
        let c = [1.0, -2.0, 3.0, 4.0, 5.0, 6.5];
        let crop = Clip::new(&[], Some(c)).unwrap();
        let six = Clip::new(
            &[
                [-1.0, 0.0, 0.0, -1.0],
                [1.0, 0.0, 0.0, 4.0],
                [0.0, -1.0, 0.0, 2.0],
                [0.0, 1.0, 0.0, 5.0],
                [0.0, 0.0, -1.0, -3.0],
                [0.0, 0.0, 1.0, 6.5],
            ],
            None,
        )
        .unwrap();
        assert_eq!(crop.halfspaces(), six.halfspaces());
        let mut st = 1u64;
        for _ in 0..2000 {
            let mut r = || {
                st = st.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                (st >> 11) as f64 / (1u64 << 53) as f64 * 12.0 - 4.0
            };
            let x = DVec3::new(r(), r(), r());
            let inside = (0..3).all(|a| c[a] <= x[a] && x[a] <= c[a + 3]);
            assert_eq!(crop.keeps(x), inside);
            assert_eq!(six.keeps(x), inside);
        }
    }

    #[test]
    fn index_space_keeps_what_world_space_keeps() {
        let geo = Geometry {
            spacing: DVec3::new(0.5, 1.0, 2.0),
            origin: DVec3::new(-3.0, 1.0, 2.0),
            ..Geometry::default()
        };
        let clip = Clip::new(
            &[[1.0, 2.0, -1.0, 0.5], [0.0, -1.0, 0.3, 4.0]],
            Some([-2.0, 0.0, 0.0, 5.0, 9.0, 20.0]),
        )
        .unwrap();
        let ic = clip.in_index_space(&geo);
        let mask = clip.voxel_mask([9, 8, 7], &geo);
        let mut kept = 0;
        for z in 0..7 {
            for y in 0..8 {
                for x in 0..9 {
                    let p = DVec3::new(x as f64, y as f64, z as f64);
                    let want = clip.keeps(geo.index_to_world(p));
                    assert_eq!(ic.keeps(p.to_array()), want);
                    assert_eq!(mask[x + 9 * (y + 8 * z)], want);
                    kept += want as usize;
                }
            }
        }
        assert!(kept > 0 && kept < 9 * 8 * 7, "{kept} kept");
        // A run of samples keeps exactly the samples keeps() keeps.
        for axis in 0..3 {
            for s in 0..20 {
                let p0 = [-1.0 + 0.37 * s as f64, 0.5 + 0.11 * s as f64, 0.2 * s as f64];
                let r = ic.kept_run(p0, axis, 0.5, 40);
                for i in 0..40 {
                    let mut p = p0;
                    p[axis] += 0.5 * i as f64;
                    assert_eq!(r.contains(&i), ic.keeps(p), "axis {axis} run {r:?} sample {i}");
                }
            }
        }
    }

    #[test]
    fn segments_are_cut_at_the_planes_and_keys_follow_the_clip() {
        let ic = Clip::new(&[[1.0, 0.0, 0.0, 10.0]], None).unwrap().in_index_space(&Geometry::default());
        assert_eq!(ic.segment([0.0; 3], [1.0, 0.0, 0.0], 2.0, 30.0), Some((2.0, 10.0)));
        assert_eq!(ic.segment([20.0, 0.0, 0.0], [0.0, 1.0, 0.0], 0.0, 30.0), None);
        assert_eq!(ic.segment([20.0, 0.0, 0.0], [-1.0, 0.0, 0.0], 0.0, 30.0), Some((10.0, 30.0)));
        let (p, n) = ic.to_f32();
        let s = clip_segment_f32(&p[..n], Vec3::ZERO, Vec3::X, 2.0, 30.0);
        assert_eq!(s, Some((2.0, 10.0)));
        let a = Clip::new(&[[1.0, 0.0, 0.0, 10.0]], None).unwrap();
        let b = Clip::new(&[[1.0, 0.0, 0.0, 11.0]], None).unwrap();
        assert_eq!(Clip::NONE.key(), 0);
        assert_ne!(a.key(), b.key());
        assert_eq!(a.key(), Clip::new(&[[1.0, 0.0, 0.0, 10.0]], None).unwrap().key());
        let vol =
            Volume::new([4, 1, 1], VoxelData::U8(vec![9, 7, 5, 3].into()), Geometry::default()).unwrap();
        let cut = Clip::new(&[[1.0, 0.0, 0.0, 1.5]], None).unwrap().clipped_volume(&vol).unwrap();
        assert_eq!(cut.data(), &VoxelData::U8(vec![9, 7, 3, 3].into()));
        let json = serde_json::to_string(&a).unwrap();
        assert_eq!(serde_json::from_str::<Clip>(&json).unwrap(), a);
    }
}
