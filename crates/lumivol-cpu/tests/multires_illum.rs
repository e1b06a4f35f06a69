//! Illumination on the multiresolution volume (Hernell 2007, 2008 on Ljung's blocks;
//! TECHNIQUES.md §3–5): LAO and GLP's direct light per atlas sample, against the
//! full-resolution definitions at an unlimited budget, known answers in homogeneous media at
//! full and coarse levels, the error and the time at 8:1, incremental updates after a budget
//! change, and a frame rendered with the block LAO.
//!
//! Every test states its tolerance next to the assertion and prints what it measured
//! (`cargo test -p lumivol-cpu --test multires_illum -- --nocapture`).

use lumivol_core::camera::{Camera, Orbit};
use lumivol_core::illum::glp::{GlpLight, GlpParams};
use lumivol_core::illum::lao::{directions, LaoParams};
use lumivol_core::illum::Resolution;
use lumivol_core::multires::{select, Atlas, BlockSize, Interblock, LodBudget, MultiresVolume, Selection};
use lumivol_core::progress::{Counter, NoProgress};
use lumivol_core::render::{Image, Mode, RenderParams, Shading};
use lumivol_core::tf::{TfLut, TfSpace, TransferFunction};
use lumivol_core::{phantom, presets, CoreError, Volume, VoxelData};
use lumivol_cpu::illum::{glp, lao};
use lumivol_cpu::multires::{
    self, glp_blocks_with, lao_blocks, lao_blocks_gather, lao_blocks_with, BlockLao, March, MultiresIllum,
    MultiresSampler, MultiresScene, Reach,
};
use std::sync::atomic::Ordering;
use std::sync::Arc;
use std::time::Instant;

// ---------------------------------------------------------------------------------------------
// Helpers
// ---------------------------------------------------------------------------------------------

fn field(dims: [usize; 3], f: impl Fn(f32, f32, f32) -> f32) -> Arc<Volume> {
    Arc::new(lumivol_core::phantom::from_fn(dims, f).unwrap())
}

/// Two soft spheres and a ripple, with partial blocks at the far faces (B = 16).
fn blobs() -> Arc<Volume> {
    field([40, 36, 34], |x, y, z| {
        let r = ((x - 16.0).powi(2) + (y - 18.0).powi(2) + (z - 15.0).powi(2)).sqrt();
        let s = ((x - 31.0).powi(2) + (y - 10.0).powi(2) + (z - 22.0).powi(2)).sqrt();
        (100.0 * (1.0 - r / 11.0)).max(0.0) + (70.0 * (1.0 - s / 7.0)).max(0.0) + 3.0 * (x * 0.5).sin() + 4.0
    })
}

fn tf(opacity: &[[f64; 2]], emission: &[[f64; 2]]) -> TransferFunction {
    TransferFunction {
        name: "t".into(),
        space: TfSpace::Value,
        color: vec![[0.0, 0.9, 0.6, 0.3], [100.0, 1.0, 1.0, 0.9]],
        opacity: opacity.to_vec(),
        emission: emission.to_vec(),
    }
}

fn lut(vol: &Volume, t: &TransferFunction) -> TfLut {
    TfLut::for_volume(t, vol).unwrap()
}

/// A selection with every block at `level(b)` (block coordinates); none empty.
fn forced(mr: &MultiresVolume, level: impl Fn([usize; 3]) -> u8) -> Selection {
    Selection::forced(mr, Interblock::Blend, level)
}

/// For every block at level 0 (a Blend slot of B³ voxels), its slot samples' voxels:
/// `(atlas sample, voxel index)`, the voxels inside the volume only.
fn level0_voxels(mr: &MultiresVolume, atlas: &Atlas) -> Vec<(usize, [usize; 3])> {
    let lay = mr.layout();
    let (bs, d) = (lay.block, lay.dims);
    let mut out = vec![];
    for (b, &[off, e]) in atlas.index().iter().enumerate() {
        if e & 0xff != 0 {
            continue;
        }
        let c = lay.coords(b);
        for z in 0..bs {
            for y in 0..bs {
                for x in 0..bs {
                    let v = [c[0] * bs + x, c[1] * bs + y, c[2] * bs + z];
                    if (0..3).all(|a| v[a] < d[a]) {
                        out.push((off as usize + x + bs * (y + bs * z), v));
                    }
                }
            }
        }
    }
    out
}

/// `I = I_bias + (1/K)·Σ w_k I_k` per voxel from the per-voxel reference of every direction.
fn reference_lao(vol: &Arc<Volume>, lut: &TfLut, p: &LaoParams) -> Vec<f32> {
    let dirs = directions(p.directions);
    let mut sum = vec![0f32; vol.voxel_count()];
    for (d, w) in &dirs {
        let ik = lao::reference_direction(vol, lut, p, *d).unwrap();
        for (s, v) in sum.iter_mut().zip(ik) {
            *s += *w as f32 * v;
        }
    }
    sum.iter().map(|s| p.bias as f32 + s / dirs.len() as f32).collect()
}

fn voxel(vol: &Volume, v: [usize; 3]) -> usize {
    vol.index(v[0], v[1], v[2])
}

/// Mean and largest |a − b| over pairs.
fn stats(pairs: impl Iterator<Item = (f32, f32)>) -> (f64, f64, usize) {
    let (mut sum, mut max, mut n) = (0f64, 0f64, 0usize);
    for (a, b) in pairs {
        let d = (a - b).abs() as f64;
        sum += d;
        max = max.max(d);
        n += 1;
    }
    (sum / n.max(1) as f64, max, n)
}

fn small_lao() -> LaoParams {
    LaoParams {
        directions: 8,
        radius: 6.0,
        samples: 8,
        offset: 0.5,
        bias: 0.05,
        resolution: Resolution::Full,
        ..LaoParams::default()
    }
}

// ---------------------------------------------------------------------------------------------
// (a) Full resolution: the block LAO is the full-resolution LAO at the voxels
// ---------------------------------------------------------------------------------------------

/// Every block at level 0 (Blend): interblock interpolation is the trilinear one, so both
/// march modes give the per-voxel reference (`reference_direction`, all K directions) at every
/// voxel, with emission on. Measured max |Δ| 1.4e-5 (f32 positions landing in the next τ
/// entry at a few voxels; asserted ≤ 1e-4), mean 3.8e-9 (asserted ≤ 1e-6). Against the sweep pass (`lao::compute` at full resolution), whose lattice
/// interpolation is its own approximation, measured mean 2.1e-4, max 9.6e-3 (asserted mean < 0.01).
#[test]
fn full_resolution_blocks_give_the_full_resolution_lao() {
    let vol = blobs();
    let t = tf(&[[10.0, 0.0], [40.0, 0.1], [100.0, 0.6]], &[[60.0, 0.0], [100.0, 0.8]]);
    let l = lut(&vol, &t);
    let p = small_lao();
    let mr = multires::build(vol.clone(), BlockSize::B16, &NoProgress).unwrap();
    let atlas = Atlas::new(&mr, &forced(&mr, |_| 0), Interblock::Blend).unwrap();
    let want = reference_lao(&vol, &l, &p);
    let pairs = level0_voxels(&mr, &atlas);
    assert_eq!(pairs.len(), vol.voxel_count());
    for march in [March::Uniform, March::Adaptive] {
        let got = lao_blocks_with(&mr, &atlas, &l, &p, march, &NoProgress).unwrap();
        assert_eq!(got.len(), atlas.data().len());
        let (mean, max, n) = stats(pairs.iter().map(|&(i, v)| (got[i], want[voxel(&vol, v)])));
        eprintln!("{march:?} vs the reference: mean |Δ| {mean:.2e}, max {max:.2e} over {n} voxels");
        assert!(max <= 1e-4 && mean <= 1e-6, "{march:?}: mean |Δ| {mean}, max {max}");
    }
    let pass =
        lao::compute(vol.clone(), &l, &LaoParams { resolution: Resolution::Full, ..p }, &NoProgress).unwrap();
    let got = lao_blocks(&mr, &atlas, &l, &p, &NoProgress).unwrap();
    let (mean, max, _) = stats(pairs.iter().map(|&(i, v)| (got[i], pass.data[voxel(&vol, v)])));
    eprintln!("blocks vs the sweep pass: mean |Δ| {mean:.2e}, max {max:.2e}");
    assert!(mean < 0.01, "mean |Δ| {mean}");
}

/// The fast path ([`lao_blocks_with`]: each block from a grid of its neighbourhood at its own
/// level) against the readable gather ([`lao_blocks_gather`], every ray sample reconstructed
/// by `MultiresSampler::sample`), both march modes, emission on. Every block at level 0: the
/// grid holds the voxels, so the two agree to rounding (measured max |Δ| ≈ 1e-5; asserted
/// ≤ 1e-4). At 3:1 (8 blocks at level 0, 1 at level 1, 18 at 1³), coarse blocks see their
/// neighbourhood resampled at their own spacing and march it at their own step: measured mean
/// |Δ| 1.6e-5, max 7.5e-3 (asserted mean < 1e-3, max < 0.03).
#[test]
fn fast_path_follows_the_gather() {
    let vol = blobs();
    let t = tf(&[[10.0, 0.0], [40.0, 0.1], [100.0, 0.6]], &[[60.0, 0.0], [100.0, 0.8]]);
    let l = lut(&vol, &t);
    let p = small_lao();
    let mr = multires::build(vol.clone(), BlockSize::B16, &NoProgress).unwrap();
    let full = Atlas::new(&mr, &forced(&mr, |_| 0), Interblock::Blend).unwrap();
    let sel = select(&mr, &l, LodBudget::Ratio(3.0), Interblock::Blend).unwrap();
    let mixed = Atlas::new(&mr, &sel, Interblock::Blend).unwrap();
    for (name, atlas, tol_mean, tol_max) in [("level 0", &full, 1e-6, 1e-4), ("3:1", &mixed, 1e-3, 0.03)] {
        for march in [March::Uniform, March::Adaptive] {
            let fast = lao_blocks_with(&mr, atlas, &l, &p, march, &NoProgress).unwrap();
            let spec = lao_blocks_gather(&mr, atlas, &l, &p, march, &NoProgress).unwrap();
            let (mean, max, n) = stats(fast.iter().copied().zip(spec.iter().copied()));
            eprintln!(
                "{name} {march:?} ({:?}): fast vs gather mean |Δ| {mean:.2e}, max {max:.2e} over {n}",
                sel.per_level
            );
            assert!(mean <= tol_mean && max <= tol_max, "{name} {march:?}: mean {mean}, max {max}");
        }
    }
}

// ---------------------------------------------------------------------------------------------
// (b) Known answer: a homogeneous medium, at full and coarse levels
// ---------------------------------------------------------------------------------------------

/// A medium whose opacity is the same for every value (the data vary, α does not):
/// `I_k = (1/M)·(1 − q^M)/(1 − q)`, `q = (1 − α_ref)^Δ` in every direction, so
/// `I = I_bias + I_k` everywhere: at level 0, at a mix of levels 0–3 and at the coarsest level
/// 1³, with both march modes (the adaptive groups sum the same geometric series) and both slot
/// layouts. Measured max |Δ| ≈ 1e-7; asserted ≤ 2e-6.
#[test]
fn homogeneous_medium_has_the_closed_form_at_every_level() {
    let vol = field([40, 36, 34], |x, y, z| 50.0 + 20.0 * (0.3 * x).sin() * (0.2 * y + 0.1 * z).cos());
    let alpha = 0.15f64;
    let t = tf(&[[0.0, alpha], [100.0, alpha]], &[]);
    let l = lut(&vol, &t);
    let p = LaoParams {
        directions: 6,
        radius: 10.0,
        samples: 12,
        offset: 1.0,
        bias: 0.1,
        ..LaoParams::default()
    };
    let q = (1.0 - alpha).powf(p.spacing());
    let m = p.samples as f64;
    let want = (p.bias + (1.0 - q.powf(m)) / (m * (1.0 - q))) as f32;
    let mr = multires::build(vol.clone(), BlockSize::B16, &NoProgress).unwrap();
    type Plan = Box<dyn Fn([usize; 3]) -> u8>;
    let plans: [(&str, Plan); 3] = [
        ("level 0", Box::new(|_| 0)),
        ("levels 0-3", Box::new(|b| ((b[0] + 2 * b[1] + b[2]) % 4) as u8)),
        ("level 4 (1³)", Box::new(|_| 4)),
    ];
    for (name, plan) in &plans {
        for layout in [Interblock::Blend, Interblock::Padded] {
            let atlas = Atlas::new(&mr, &forced(&mr, plan), layout).unwrap();
            for march in [March::Uniform, March::Adaptive] {
                let got = lao_blocks_with(&mr, &atlas, &l, &p, march, &NoProgress).unwrap();
                let max = got.iter().map(|v| (v - want).abs()).fold(0f32, f32::max);
                eprintln!("{name} {layout} {march:?}: I = {want:.6}, max |Δ| {max:.2e}");
                assert!(max <= 2e-6, "{name} {layout} {march:?}: max |Δ| {max}");
            }
        }
    }
}

// ---------------------------------------------------------------------------------------------
// (c) 8:1: error against full resolution, and time
// ---------------------------------------------------------------------------------------------

/// The ao-scene at 128³, blocks of 16, 8:1 (Ljung's reductions are 8.9:1 to 35.2:1): the
/// block LAO, reconstructed at every voxel with [`MultiresSampler::with_data`], against the
/// full-resolution LAO pass (`lao::compute`, Resolution::Full, default K = M = R_Ω = 16),
/// over all voxels and over the voxels τ makes visible (α > 0). Prints the times of both.
/// Measured (2 threads, the gather before the neighbourhood grids): adaptive 19.0 s, uniform
/// 38.7 s, the full-resolution sweep pass 0.94 s; mean |Δ| 0.013 where α > 0 (0.009 over all
/// voxels), max 0.37 (adaptive) and 0.40 (uniform). With the neighbourhood grids (release, a
/// loaded machine): adaptive 2.26 s, uniform 2.45 s against the sweep pass's 4.18 s in the same
/// run; mean |Δ| 0.0133 where α > 0 (0.0125 over all voxels), max 0.44 (adaptive), 0.42 (uniform).
/// Asserted: mean |Δ| < 0.05 where α > 0, max < 0.6.
#[test]
fn eight_to_one_error_is_bounded_and_timed() {
    let vol = Arc::new(phantom::ao_scene(128).unwrap());
    let t = presets::preset("ao-scene", &vol.histogram(256)).unwrap();
    let l = lut(&vol, &t);
    let p = LaoParams { resolution: Resolution::Full, ..LaoParams::default() };
    let t0 = Instant::now();
    let full = lao::compute(vol.clone(), &l, &p, &NoProgress).unwrap();
    let t_full = t0.elapsed();
    let mr = multires::build(vol.clone(), BlockSize::B16, &NoProgress).unwrap();
    let sel = select(&mr, &l, LodBudget::Ratio(8.0), Interblock::Blend).unwrap();
    let atlas = Atlas::new(&mr, &sel, Interblock::Blend).unwrap();
    eprintln!(
        "8:1 selection: {} atlas samples ({:.1}:1), per level {:?}, {} empty blocks",
        atlas.live_samples(),
        vol.voxel_count() as f64 / atlas.live_samples() as f64,
        sel.per_level,
        sel.empty_blocks
    );
    let VoxelData::U8(data) = vol.data() else { panic!("ao_scene is u8") };
    let visible: Vec<bool> = data.iter().map(|&v| l.rgba[l.index(v as f32)][3] > 0.0).collect();
    let d = vol.dims();
    for march in [March::Adaptive, March::Uniform] {
        let t0 = Instant::now();
        let blocks = lao_blocks_with(&mr, &atlas, &l, &p, march, &NoProgress).unwrap();
        let t_blocks = t0.elapsed();
        let s = MultiresSampler::with_data(mr.layout(), &atlas, &blocks);
        let at =
            |i: usize| s.sample([(i % d[0]) as f32, ((i / d[0]) % d[1]) as f32, (i / (d[0] * d[1])) as f32]);
        let (mean, max, _) = stats((0..vol.voxel_count()).map(|i| (at(i), full.data[i])));
        let (vmean, vmax, vn) =
            stats((0..vol.voxel_count()).filter(|&i| visible[i]).map(|i| (at(i), full.data[i])));
        eprintln!(
            "128³ 8:1 {march:?}: lao_blocks {:.2} s, full-resolution LAO pass {:.2} s ({} threads); \
             all voxels mean |Δ| {mean:.4}, max {max:.3}; visible ({vn}) mean {vmean:.4}, max {vmax:.3}",
            t_blocks.as_secs_f64(),
            t_full.as_secs_f64(),
            rayon::current_num_threads()
        );
        assert!(vmean < 0.05 && max < 0.6, "{march:?}: mean {vmean}, max {max}");
    }
}

// ---------------------------------------------------------------------------------------------
// (d) Incremental: a budget change recomputes the blocks whose level changed
// ---------------------------------------------------------------------------------------------

/// From 2:1 to 6:1 on the blobs (B = 8): [`BlockLao::update`] after [`Atlas::update`]
/// recomputes exactly the blocks whose level changed (counted against the two selections and
/// by the progress units), and those blocks equal a from-scratch computation bit for bit;
/// the blocks kept differ by what their neighbours' new levels change in their rays (measured
/// 35 of 125 blocks recomputed, the kept ones up to 5.5e-3 off).
/// With [`Reach::Dependent`] the whole result equals the from-scratch one bit for bit. A τ
/// change recomputes every block. Cancelling leaves the values as they were.
#[test]
fn budget_change_recomputes_only_the_changed_blocks() {
    let vol = blobs();
    let t = tf(&[[10.0, 0.0], [40.0, 0.1], [100.0, 0.6]], &[]);
    let l = lut(&vol, &t);
    let p = small_lao();
    let mr = multires::build(vol.clone(), BlockSize::B8, &NoProgress).unwrap();
    let sel_a = select(&mr, &l, LodBudget::Ratio(2.0), Interblock::Blend).unwrap();
    let sel_b = select(&mr, &l, LodBudget::Ratio(6.0), Interblock::Blend).unwrap();
    let changed = sel_a.levels.iter().zip(&sel_b.levels).filter(|(a, b)| a != b).count();
    assert!(changed > 0 && changed < sel_a.levels.len(), "{changed} blocks changed");
    for reach in [Reach::Changed, Reach::Dependent] {
        let mut atlas = Atlas::new(&mr, &sel_a, Interblock::Blend).unwrap();
        let mut inc = BlockLao::compute(&mr, &atlas, &l, &p, March::Adaptive, &NoProgress).unwrap();
        assert_eq!(inc.recomputed(), sel_a.levels.len());
        atlas.update(&mr, &sel_b).unwrap();
        let counter = Counter::default();
        let n = inc.update(&mr, &atlas, &l, reach, &counter).unwrap();
        assert_eq!(counter.done.load(Ordering::Relaxed), n as u64);
        let scratch = lao_blocks(&mr, &atlas, &l, &p, &NoProgress).unwrap();
        assert_eq!(inc.values().len(), scratch.len());
        let lay = mr.layout();
        let (mut same, mut worst) = (true, 0f32);
        for (b, &[off, e]) in atlas.index().iter().enumerate() {
            let len = lay.samples3((e & 0xff) as usize);
            let (a, s) = (&inc.values()[off as usize..][..len], &scratch[off as usize..][..len]);
            let d = a.iter().zip(s).map(|(x, y)| (x - y).abs()).fold(0f32, f32::max);
            if sel_a.levels[b] != sel_b.levels[b] {
                same &= d == 0.0;
            }
            worst = worst.max(d);
        }
        eprintln!("{reach:?}: {n} of {} blocks recomputed ({changed} changed level); kept blocks differ from scratch by up to {worst:.2e}", lay.block_count());
        assert!(same, "{reach:?}: a recomputed block differs from scratch");
        match reach {
            Reach::Changed => assert_eq!(n, changed),
            Reach::Dependent => {
                assert!(n >= changed);
                assert_eq!(worst, 0.0, "the dependent update equals scratch");
            }
        }
    }
    // τ changes the occlusion everywhere: every block.
    let mut atlas = Atlas::new(&mr, &sel_a, Interblock::Blend).unwrap();
    let mut inc = BlockLao::compute(&mr, &atlas, &l, &p, March::Adaptive, &NoProgress).unwrap();
    let l2 = lut(&vol, &tf(&[[10.0, 0.0], [40.0, 0.3], [100.0, 0.9]], &[]));
    atlas.update(&mr, &sel_a).unwrap();
    assert_eq!(inc.update(&mr, &atlas, &l2, Reach::Changed, &NoProgress).unwrap(), sel_a.levels.len());
    assert_eq!(inc.values(), lao_blocks(&mr, &atlas, &l2, &p, &NoProgress).unwrap().as_slice());
    // Cancelled: an error, the values unchanged.
    let before = inc.values().to_vec();
    let c = Counter::default();
    c.cancel.store(true, Ordering::Relaxed);
    let e = inc.update(&mr, &atlas, &l, Reach::Changed, &c).unwrap_err();
    assert!(matches!(e, CoreError::Cancelled), "{e}");
    assert_eq!(inc.values(), before.as_slice());
}

// ---------------------------------------------------------------------------------------------
// (e) GLP's direct light on blocks
// ---------------------------------------------------------------------------------------------

/// At full resolution (every block at level 0, Blend) the block direct light is the
/// full-resolution shadow ray of `glp::reference` when marched at its step (Δ = 1/4: L = 4,
/// M = 16): measured max |Δ| 2.5e-5 (asserted ≤ 1e-4) uniform, and adaptive (transparent
/// blocks crossed at once, so the samples shift) measured mean 8.9e-7, max 3.9e-4 (asserted
/// mean < 2e-3). The
/// segment pass (`glp::compute`, full-resolution light grid, L = 16, M = 16) differs by its
/// chaining through the light grid: measured mean 3.1e-4, max 0.015; asserted mean < 0.02.
#[test]
fn glp_direct_on_blocks_matches_the_full_resolution_light() {
    let vol = blobs();
    let t = tf(&[[10.0, 0.0], [40.0, 0.1], [100.0, 0.6]], &[]);
    let l = lut(&vol, &t);
    let light = GlpLight::directional([0.3, -0.5, 0.8]);
    let p = GlpParams {
        lights: vec![light],
        segment_length: 4.0,
        samples: 16,
        resolution: Resolution::Full,
        ..GlpParams::default()
    };
    let want = glp::reference(&vol, &l, &p).unwrap();
    let mr = multires::build(vol.clone(), BlockSize::B16, &NoProgress).unwrap();
    let atlas = Atlas::new(&mr, &forced(&mr, |_| 0), Interblock::Blend).unwrap();
    let pairs = level0_voxels(&mr, &atlas);
    for (march, tol_max, tol_mean) in [(March::Uniform, 1e-4, 1e-4), (March::Adaptive, 1.0, 2e-3)] {
        let got = glp_blocks_with(&mr, &atlas, &l, &p, march, &NoProgress).unwrap();
        let (mean, max, _) = stats(pairs.iter().map(|&(i, v)| (got[i], want.data[3 * voxel(&vol, v)])));
        eprintln!("GLP blocks {march:?} vs the shadow-ray reference: mean |Δ| {mean:.2e}, max {max:.2e}");
        assert!(max <= tol_max && mean < tol_mean, "{march:?}: mean {mean}, max {max}");
    }
    let pass = glp::compute(&vol, &l, &GlpParams { segment_length: 16.0, ..p.clone() }, &NoProgress).unwrap();
    let got = glp_blocks_with(&mr, &atlas, &l, &p, March::Adaptive, &NoProgress).unwrap();
    let (mean, max, _) = stats(pairs.iter().map(|&(i, v)| (got[i], pass.data[3 * voxel(&vol, v)])));
    eprintln!("GLP blocks vs the segment pass: mean |Δ| {mean:.2e}, max {max:.2e}");
    assert!(mean < 0.02, "mean {mean}");
    // Scattering is not done on blocks: an error, not a silent direct light.
    let scat = GlpParams { scattering: Some(Default::default()), ..p };
    assert!(glp_blocks_with(&mr, &atlas, &l, &scat, March::Adaptive, &NoProgress).is_err());
}

/// A slab of constant α from z = 8 to the top of the volume, empty below: at a point in the
/// slab the light from above (and obliquely) crosses `D` voxels of it to the box's exit, so
/// `T = (1 − α)^D` (`D` the exit distance; (1 − α)^n for the vertical light, n voxels to the
/// top). At full resolution and with the slab's blocks coarse (level 2, 3 — 4³ and 2³ samples
/// of 8³ blocks), both march modes. Measured max relative |Δ| 6e-7; asserted ≤ 1e-4.
#[test]
fn glp_direct_through_a_constant_slab_is_geometric() {
    let n = [24, 24, 40];
    let vol = field(n, |_, _, z| if z >= 8.0 { 100.0 } else { 0.0 });
    let alpha = 0.08f64;
    let l = lut(&vol, &tf(&[[0.0, 0.0], [50.0, 0.0], [100.0, alpha]], &[]));
    let mr = multires::build(vol.clone(), BlockSize::B8, &NoProgress).unwrap();
    for toward in [[0.0, 0.0, 1.0], [0.4, -0.3, 1.0]] {
        let p = GlpParams { lights: vec![GlpLight::directional(toward)], ..GlpParams::default() };
        let len = toward[0] * toward[0] + toward[1] * toward[1] + toward[2] * toward[2];
        let v = toward.map(|c| c / len.sqrt());
        for (name, level) in [("level 0", 0u8), ("level 2", 2), ("level 3", 3)] {
            let atlas =
                Atlas::new(&mr, &forced(&mr, |b| if b[2] >= 1 { level } else { 0 }), Interblock::Blend)
                    .unwrap();
            for march in [March::Uniform, March::Adaptive] {
                let got = glp_blocks_with(&mr, &atlas, &l, &p, march, &NoProgress).unwrap();
                let s = MultiresSampler::with_data(mr.layout(), &atlas, &got);
                let mut worst = 0f64;
                for &x in &[[5.0f32, 7.0, 12.0], [12.0, 12.0, 20.0], [20.0, 3.0, 31.5], [2.0, 22.0, 16.0]] {
                    // At a slot sample of the block holding x, so no interpolation between
                    // samples: the block's first sample at or below x per axis.
                    let lvl = if x[2] >= 8.0 { level as i32 } else { 0 };
                    let h = (1 << lvl) as f32;
                    let q = x.map(|c| ((c + 0.5) / h - 0.5).floor() * h + 0.5 * h - 0.5);
                    let q = [q[0].max(0.5 * h - 0.5), q[1].max(0.5 * h - 0.5), q[2]];
                    let d = (0..3)
                        .filter(|&a| v[a] != 0.0)
                        .map(|a| {
                            let top = (n[a] - 1) as f64;
                            if v[a] > 0.0 {
                                (top - q[a] as f64) / v[a]
                            } else {
                                -(q[a] as f64) / v[a]
                            }
                        })
                        .fold(f64::INFINITY, f64::min);
                    let want = (1.0 - alpha).powf(d);
                    let rel = ((s.sample(q) as f64 - want) / want).abs();
                    worst = worst.max(rel);
                }
                eprintln!("slab toward {toward:?} {name} {march:?}: max relative |Δ| {worst:.2e}");
                assert!(worst <= 1e-4, "{toward:?} {name} {march:?}: {worst}");
            }
        }
    }
}

// ---------------------------------------------------------------------------------------------
// (f) It renders
// ---------------------------------------------------------------------------------------------

fn camera(vol: &Volume) -> Camera {
    let (c, r) = (vol.world_center(), (vol.world_bounds().1 - vol.world_bounds().0).length() * 0.5);
    Camera::orbit(&Orbit { azimuth: 35.0, elevation: 25.0, ..Orbit::default() }, c, r, 1.0)
}

fn mean_abs(a: &Image, b: &Image) -> f64 {
    let s: f64 = a
        .pixels
        .iter()
        .zip(&b.pixels)
        .map(|(x, y)| (0..3).map(|c| (x[c] - y[c]).abs() as f64).sum::<f64>())
        .sum();
    s / (3 * a.pixels.len()) as f64
}

/// The ao-scene at 48³, 8:1: a frame with `MultiresIllum::Blocks(&lao)` and `Shading::Lao`
/// renders, is darker than the unshaded frame (occlusion ≤ 1 here) and close to the same
/// frame shaded by the full-resolution LAO volume (`MultiresIllum::Grid`): measured mean |Δ|
/// per channel 0.0088 (asserted < 0.03), the occlusion's own effect 0.27 (asserted > 0.01).
#[test]
fn block_lao_renders() {
    let vol = Arc::new(phantom::ao_scene(48).unwrap());
    let t = presets::preset("ao-scene", &vol.histogram(256)).unwrap();
    let l = lut(&vol, &t);
    let p = LaoParams { directions: 16, resolution: Resolution::Full, ..LaoParams::default() };
    let mr = multires::build(vol.clone(), BlockSize::B16, &NoProgress).unwrap();
    let sel = select(&mr, &l, LodBudget::Ratio(8.0), Interblock::Blend).unwrap();
    let atlas = Atlas::new(&mr, &sel, Interblock::Blend).unwrap();
    let blocks = lao_blocks(&mr, &atlas, &l, &p, &NoProgress).unwrap();
    let full = lao::compute(vol.clone(), &l, &p, &NoProgress).unwrap();
    let rp =
        |shading| RenderParams { width: 64, height: 64, shading, mode: Mode::Dvr, ..RenderParams::default() };
    let scene = MultiresScene {
        volume: &mr,
        atlas: &atlas,
        lut: &l,
        illum: Some(MultiresIllum::Blocks(&blocks)),
        adaptive: true,
        overlay: false,
    };
    let cam = camera(&vol);
    let (lit, _) = multires::render(&scene, &cam, &rp(Shading::Lao), &NoProgress).unwrap();
    let (grid, _) = multires::render(
        &MultiresScene { illum: Some(MultiresIllum::Grid(&full)), ..scene },
        &cam,
        &rp(Shading::Lao),
        &NoProgress,
    )
    .unwrap();
    let (plain, _) = multires::render(&scene, &cam, &rp(Shading::None), &NoProgress).unwrap();
    let (d_grid, d_plain) = (mean_abs(&lit, &grid), mean_abs(&lit, &plain));
    eprintln!("block LAO frame vs full-resolution LAO frame: mean |Δ| {d_grid:.4}; vs unshaded {d_plain:.4}");
    assert!(d_grid < 0.03 && d_plain > 0.01, "vs grid {d_grid}, vs plain {d_plain}");
}
