use super::*;
use crate::sample::Sampler;
use crate::CpuRenderer;
use lumivol_core::camera::Orbit;
use lumivol_core::multires::{select, Interblock, LodBudget, Selection};
use lumivol_core::progress::{Counter, NoProgress};
use lumivol_core::render::{Gradient, Mode, Renderer, Shading};
use lumivol_core::tf::{TfSpace, TransferFunction};
use lumivol_core::volume::VoxelData;
use std::sync::atomic::Ordering;

fn field(dims: [usize; 3], f: impl Fn(f32, f32, f32) -> f32) -> Arc<Volume> {
    Arc::new(lumivol_core::phantom::from_fn(dims, f).unwrap())
}

/// Two soft spheres and a ripple, with partial blocks at the far faces.
fn blobs() -> Arc<Volume> {
    field([56, 48, 40], |x, y, z| {
        let r = ((x - 20.0).powi(2) + (y - 24.0).powi(2) + (z - 20.0).powi(2)).sqrt();
        let s = ((x - 42.0).powi(2) + (y - 14.0).powi(2) + (z - 22.0).powi(2)).sqrt();
        (100.0 * (1.0 - r / 14.0)).max(0.0) + (70.0 * (1.0 - s / 8.0)).max(0.0) + 3.0 * (x * 0.5).sin()
    })
}

fn tf() -> TransferFunction {
    TransferFunction {
        name: "t".into(),
        space: TfSpace::Value,
        color: vec![[10.0, 0.9, 0.3, 0.1], [60.0, 0.2, 0.7, 0.9], [100.0, 1.0, 1.0, 0.8]],
        opacity: vec![[10.0, 0.0], [40.0, 0.08], [100.0, 0.5]],
        emission: vec![],
    }
}

/// A selection with every block at `level(b)`, none empty.
fn forced(mr: &MultiresVolume, level: impl Fn([usize; 3]) -> u8) -> Selection {
    Selection::forced(mr, Interblock::Blend, level)
}

/// A scene of `atlas` without illumination or overlay.
fn scene<'a>(mr: &'a MultiresVolume, atlas: &'a Atlas, lut: &'a TfLut, adaptive: bool) -> MultiresScene<'a> {
    MultiresScene { volume: mr, atlas, lut, illum: None, adaptive, overlay: false }
}

fn rng(seed: u64) -> impl FnMut() -> f32 {
    let mut s = seed;
    move || crate::raycast::test_util::lcg(&mut s)
}

/// At full resolution both layouts reconstruct exactly the trilinear interpolation of the voxels
/// (interblock weights reduce to the trilinear ones when every block is at level 0).
#[test]
fn full_resolution_blocks_sample_like_the_volume() {
    let vol = blobs();
    let VoxelData::F32(data) = vol.data() else { unreachable!() };
    let full = Sampler::new(data, vol.dims()).unwrap();
    let mr = build(vol.clone(), BlockSize::B16, &NoProgress).unwrap();
    let mut r = rng(3);
    for layout in [Interblock::Blend, Interblock::Padded, Interblock::Baked] {
        let atlas = Atlas::new(&mr, &forced(&mr, |_| 0), layout).unwrap();
        let s = MultiresSampler::new(&mr, &atlas);
        let mut worst = 0f32;
        for i in 0..20000 {
            let mut p = [r() * 55.0, r() * 47.0, r() * 39.0];
            // Every tenth point on a block face or corner region.
            if i % 10 == 0 {
                p[0] = 15.5 + (r() - 0.5) * 1.2;
                p[1] = 31.5 + (r() - 0.5) * 1.2;
            }
            let (a, b) = (s.sample(p), full.trilinear(p));
            worst = worst.max((a - b).abs() / b.abs().max(1.0));
        }
        assert!(worst <= 1e-5, "{layout}: relative difference {worst}");
    }
}

/// Across a face between a 16³ block and a 2³ block on a smooth field, interblock
/// interpolation has no jump (consecutive samples 0.01 voxel apart differ by at most what the
/// field's and the blend's slopes allow), while the padded fallback shows the seam: a jump of
/// the size of the two levels' difference at the face.
#[test]
fn interblock_interpolation_is_continuous_and_padding_shows_the_seam() {
    let f = |x: f32, y: f32, z: f32| 50.0 * (x / 4.0).sin() + 20.0 * (y / 9.0).cos() + 0.5 * z + 80.0;
    let vol = field([32, 32, 32], f);
    let mr = build(vol, BlockSize::B16, &NoProgress).unwrap();
    // Block x = 0 at 16³, x = 1 at 2³ (level 3).
    let sel = forced(&mr, |b| if b[0] == 0 { 0 } else { 3 });
    let jumps = |layout: Interblock| {
        let atlas = Atlas::new(&mr, &sel, layout).unwrap();
        let s = MultiresSampler::new(&mr, &atlas);
        let mut worst = 0f32;
        for (y, z) in [(7.3, 9.1), (15.6, 15.4), (3.0, 27.7)] {
            let mut prev = s.sample([10.0, y, z]);
            for i in 1..=1000 {
                let v = s.sample([10.0 + i as f32 * 0.01, y, z]);
                worst = worst.max((v - prev).abs());
                prev = v;
            }
        }
        worst
    };
    let (blend, padded) = (jumps(Interblock::Blend), jumps(Interblock::Padded));
    // The field's own slope is at most 12.5 per voxel (0.125 per step); the blend across
    // 4.5 voxels adds the levels' difference (< 60) over 450 steps.
    assert!(blend < 0.125 + 60.0 / 450.0 + 0.05, "interblock interpolation jumps by {blend}");
    assert!(padded > 5.0, "the padded fallback should show a seam, jumps only {padded}");
    // Baked: the two sides agree at their own anchors on the face and differ between them by
    // the bilinear interpolation error of the blend along the face: at most
    // max|∂²f/∂y²|·h²/8 = (20/81)·8²/8 ≈ 1.98 on the 2³ block's 8-voxel grid (z is linear).
    // Measured: 1.20 (blend 0.125, padded 18.2).
    let baked = jumps(Interblock::Baked);
    assert!(baked < 0.125 + 60.0 / 450.0 + 1.98, "the baked blend jumps by {baked}");
    eprintln!("largest step: blend {blend:.3}, baked {baked:.3}, padded {padded:.3}");
}

/// Where the field varies across the face only, the baked border reproduces the blend
/// exactly: the slot's ramp from the block's last sample to the border is the blend's ramp
/// from the block's last sample to its neighbour's first (the anchor rule).
#[test]
fn the_baked_border_is_the_blend_across_a_face() {
    let vol = field([48, 16, 16], |x, _, _| 40.0 * (x / 5.0).sin() + 0.02 * x * x + 60.0);
    let mr = build(vol, BlockSize::B16, &NoProgress).unwrap();
    // 16³ | 2³ | 4³ along x.
    let sel = forced(&mr, |b| [0, 3, 2][b[0]]);
    let (ab, ak) = (
        Atlas::new(&mr, &sel, Interblock::Blend).unwrap(),
        Atlas::new(&mr, &sel, Interblock::Baked).unwrap(),
    );
    let (sb, sk) = (MultiresSampler::new(&mr, &ab), MultiresSampler::new(&mr, &ak));
    let mut worst = 0f32;
    for i in 0..=4700 {
        let p = [i as f32 * 0.01, 6.3, 9.7];
        worst = worst.max((sb.sample(p) - sk.sample(p)).abs());
    }
    eprintln!("baked against blend across the faces: {worst:.2e}");
    // Rounding only: measured 1.5e-5 on values up to ≈ 100; bound 2e-4 (13× margin).
    assert!(worst < 2e-4, "baked and blend differ by {worst} across the faces");
}

/// An update that changes some blocks' levels leaves a baked atlas equal to one packed anew:
/// the unchanged neighbours' borders are baked again.
#[test]
fn a_baked_update_rebakes_the_neighbours() {
    let f = |x: f32, y: f32, z: f32| 50.0 * (x / 4.0).sin() + 20.0 * (y / 9.0).cos() + 0.5 * z + 80.0;
    let mr = build(field([48, 32, 32], f), BlockSize::B16, &NoProgress).unwrap();
    let (a, b) = (forced(&mr, |_| 1), forced(&mr, |c| if c == [1, 1, 0] { 3 } else { 1 }));
    let mut atlas = Atlas::new(&mr, &a, Interblock::Baked).unwrap();
    let up = atlas.update(&mr, &b).unwrap();
    // One block changed, its 11 neighbours in the 3×2×2 grid baked again.
    assert_eq!(up.repacked, 12);
    let fresh = Atlas::new(&mr, &b, Interblock::Baked).unwrap();
    let (s1, s2) = (MultiresSampler::new(&mr, &atlas), MultiresSampler::new(&mr, &fresh));
    let mut r = rng(9);
    for _ in 0..5000 {
        let p = [r() * 47.0, r() * 31.0, r() * 31.0];
        assert_eq!(s1.sample(p), s2.sample(p), "at {p:?}");
    }
}

fn camera(vol: &Volume) -> Camera {
    let (c, r) = (vol.world_center(), (vol.world_bounds().1 - vol.world_bounds().0).length() * 0.5);
    Camera::orbit(&Orbit { azimuth: 35.0, elevation: 25.0, ..Orbit::default() }, c, r, 1.0)
}

fn params(shading: Shading, mode: Mode) -> RenderParams {
    RenderParams {
        width: 96,
        height: 96,
        shading,
        mode,
        iso: 50.0,
        gradient: Gradient::Central,
        ..RenderParams::default()
    }
}

fn rgb(img: &Image) -> lumivol_core::metrics::Rgb {
    lumivol_core::metrics::Rgb {
        width: img.width,
        height: img.height,
        pixels: img.pixels.iter().map(|p| [p[0], p[1], p[2]]).collect(),
    }
}

/// An unlimited budget gives the full-resolution picture: the same sample positions, values
/// equal to rounding, so at most a lookup-table entry apart where a value sits on an entry's
/// edge.
#[test]
fn an_unlimited_budget_renders_the_full_resolution_picture() {
    let vol = blobs();
    let mr = build(vol.clone(), BlockSize::B8, &NoProgress).unwrap();
    let lut = TfLut::for_volume(&tf(), &vol).unwrap();
    let sel = select(&mr, &lut, LodBudget::Unlimited, Interblock::Blend).unwrap();
    let skin = (0..sel.levels.len()).filter(|&b| sel.transparent[b] && !sel.empty[b]).count();
    assert!(
        sel.empty_blocks > 0 && skin > 0,
        "the scene should have empty blocks and transparent ones beside visible ones"
    );
    let atlas = Atlas::new(&mr, &sel, Interblock::Blend).unwrap();
    let mut cpu = CpuRenderer::new(vol.clone()).unwrap();
    cpu.set_transfer_function(&tf()).unwrap();
    let cam = camera(&vol);
    for (shading, mode, skip) in [
        (Shading::None, Mode::Dvr, true),
        (Shading::Phong, Mode::Dvr, true),
        (Shading::Phong, Mode::Dvr, false),
        (Shading::Phong, Mode::Iso, true),
        (Shading::None, Mode::Mip, true),
    ] {
        let p = RenderParams { empty_space_skipping: skip, ..params(shading, mode) };
        let want = cpu.render(&cam, &p, &NoProgress).unwrap();
        let (got, _) = render(&scene(&mr, &atlas, &lut, true), &cam, &p, &NoProgress).unwrap();
        let c = lumivol_core::metrics::compare(&rgb(&got), &rgb(&want)).unwrap();
        eprintln!("{shading:?} {mode:?} skip {skip}: {:.1} dB, max {:.2e}", c.psnr, c.max_abs);
        assert!(c.psnr >= 100.0 && c.max_abs < 1e-3, "{shading:?} {mode:?} skip {skip}: {c:?}");
    }
}

/// Empty-space skipping inside blocks (cells::occupancy): the same picture bit for bit as
/// marching every sample of the blocks, for every layout at a mixed selection, at a fixed and
/// an adaptive step, with fewer samples; no visible value lies in a cell marked unoccupied.
#[test]
fn skipping_unoccupied_cells_changes_no_pixel() {
    let vol = blobs();
    let mr = build(vol.clone(), BlockSize::B16, &NoProgress).unwrap();
    let lut = TfLut::for_volume(&tf(), &vol).unwrap();
    let cam = camera(&vol);
    for layout in [Interblock::Blend, Interblock::Padded, Interblock::Baked] {
        let sel = select(&mr, &lut, LodBudget::Ratio(3.0), layout).unwrap();
        assert!(sel.per_level[0] > 0 && sel.per_level[1..].iter().sum::<usize>() > 0, "{:?}", sel.per_level);
        let atlas = Atlas::new(&mr, &sel, layout).unwrap();
        for adaptive in [false, true] {
            let scene = scene(&mr, &atlas, &lut, adaptive);
            let run = |cells| {
                render_with(&scene, &cam, &params(Shading::Phong, Mode::Dvr), &NoProgress, cells).unwrap()
            };
            let ((on, s_on), (off, s_off)) = (run(true), run(false));
            let differ: Vec<usize> =
                (0..on.pixels.len()).filter(|&i| on.pixels[i] != off.pixels[i]).collect();
            if let Some(&i) = differ.first() {
                panic!(
                    "{layout}: skipping changed {} pixels, e.g. {i}: {:?} vs {:?}",
                    differ.len(),
                    on.pixels[i],
                    off.pixels[i]
                );
            }
            assert!(
                s_on.samples * 10 < s_off.samples * 9,
                "{layout}: {} vs {} samples",
                s_on.samples,
                s_off.samples
            );
        }
        // The mask is conservative and not vacuous: a brute-force scan of each cell's samples.
        let sampler = MultiresSampler::new(&mr, &atlas);
        let masks = cells::occupancy(&sampler, &lut);
        let (mut empty_cells, w) = (0, 16.0 / cells::CELLS as f32);
        let mut r = rng(5);
        for (b, &m) in masks.iter().enumerate() {
            let c = mr.layout().coords(b);
            if sampler.march_entry(c, true).1 {
                continue;
            }
            for bit in 0..64 {
                if m >> bit & 1 == 1 {
                    continue;
                }
                empty_cells += 1;
                let i = [bit % 4, (bit / 4) % 4, bit / 16];
                for _ in 0..40 {
                    let p = [0, 1, 2].map(|a| {
                        (c[a] as f32 * 16.0 - 0.5 + (i[a] as f32 + r()) * w)
                            .clamp(0.0, (vol.dims()[a] - 1) as f32)
                    });
                    let v = sampler.sample(p);
                    assert_eq!(
                        lut.rgba[lut.index(v)][3],
                        0.0,
                        "{layout}: a visible value {v} in an unoccupied cell"
                    );
                }
            }
        }
        assert!(empty_cells > 0, "{layout}: no unoccupied cell in a block with occupied ones");
    }
}

/// Coarser levels take longer steps (adaptive sampling): fewer samples, and a picture close to
/// the one with every block at the frame's step.
#[test]
fn adaptive_sampling_takes_fewer_samples_at_a_reduction() {
    let vol = blobs();
    let mr = build(vol.clone(), BlockSize::B8, &NoProgress).unwrap();
    let lut = TfLut::for_volume(&tf(), &vol).unwrap();
    let sel = select(&mr, &lut, LodBudget::Ratio(8.0), Interblock::Blend).unwrap();
    assert!(sel.per_level[1..].iter().sum::<usize>() > 0);
    let atlas = Atlas::new(&mr, &sel, Interblock::Blend).unwrap();
    let cam = camera(&vol);
    let p = params(Shading::Phong, Mode::Dvr);
    let run = |adaptive| {
        let scene = scene(&mr, &atlas, &lut, adaptive);
        render(&scene, &cam, &p, &NoProgress).unwrap()
    };
    let ((fixed, sf), (adapt, sa)) = (run(false), run(true));
    assert!(sa.samples * 10 < sf.samples * 9, "adaptive {} vs fixed {}", sa.samples, sf.samples);
    let c = lumivol_core::metrics::compare(&rgb(&adapt), &rgb(&fixed)).unwrap();
    eprintln!("8:1 adaptive against fixed steps: {:.1} dB", c.psnr);
    // Measured 58.5 dB (2026-12-20): held to 52 dB.
    assert!(c.psnr > 52.0, "{c:?}");
    // And the picture at 8:1 against full resolution.
    let mut cpu = CpuRenderer::new(vol.clone()).unwrap();
    cpu.set_transfer_function(&tf()).unwrap();
    let full = cpu.render(&cam, &p, &NoProgress).unwrap();
    let c = lumivol_core::metrics::compare(&rgb(&adapt), &rgb(&full)).unwrap();
    eprintln!("8:1 against full resolution: {:.1} dB, SSIM {:.4}", c.psnr, c.ssim);
    // Measured 58.0 dB, SSIM 0.9996 (2026-12-20): held to 52 dB.
    assert!(c.psnr > 52.0, "{c:?}");
}

#[test]
fn the_build_reports_progress_and_can_be_cancelled() {
    let vol = blobs();
    let c = Counter::default();
    build(vol.clone(), BlockSize::B8, &c).unwrap();
    assert_eq!(c.done.load(Ordering::Relaxed), 7 * 6 * 5);
    c.cancel.store(true, Ordering::Relaxed);
    assert!(matches!(build(vol, BlockSize::B8, &c), Err(CoreError::Cancelled)));
}

#[test]
fn a_block_illumination_volume_must_match_the_atlas() {
    let vol = blobs();
    let mr = build(vol.clone(), BlockSize::B16, &NoProgress).unwrap();
    let lut = TfLut::for_volume(&tf(), &vol).unwrap();
    let atlas = Atlas::new(&mr, &forced(&mr, |_| 2), Interblock::Blend).unwrap();
    let short = vec![0.5; 3];
    let scene =
        MultiresScene { illum: Some(MultiresIllum::Blocks(&short)), ..scene(&mr, &atlas, &lut, true) };
    let e = render(&scene, &camera(&vol), &params(Shading::Lao, Mode::Dvr), &NoProgress).unwrap_err();
    assert!(e.to_string().contains("one channel per atlas sample"), "{e}");
    // The right length renders, scaled by the illumination.
    let half = vec![0.5; atlas.data().len()];
    let scene = MultiresScene { illum: Some(MultiresIllum::Blocks(&half)), ..scene };
    let (lit, _) = render(&scene, &camera(&vol), &params(Shading::Lao, Mode::Dvr), &NoProgress).unwrap();
    let scene = MultiresScene { illum: None, ..scene };
    let (plain, _) = render(&scene, &camera(&vol), &params(Shading::None, Mode::Dvr), &NoProgress).unwrap();
    for (a, b) in lit.pixels.iter().zip(&plain.pixels) {
        assert!((a[0] - 0.5 * b[0]).abs() < 1e-5);
    }
}

/// The hue of an RGB colour in degrees (−180..180; red 0, green 120, blue −120).
fn hue(c: [f32; 3]) -> f32 {
    (3f32.sqrt() * (c[1] - c[2])).atan2(2.0 * c[0] - c[1] - c[2]).to_degrees()
}

fn hue_gap(a: f32, b: f32) -> f32 {
    let d = (a - b).rem_euclid(360.0);
    d.min(360.0 - d)
}

/// The overlay colours each block by its level: blocks forced to level 0 on the left (x < 32)
/// and level 2 on the right, seen orthographically along +y (so each ray stays in one column
/// of blocks), give lit pixels of exactly `LEVEL_COLORS[0]`'s hue on the left and
/// `LEVEL_COLORS[2]`'s on the right, in DVR, iso and MIP; the opacity is the one without the
/// overlay, and without it the picture has τ's colours.
#[test]
fn the_overlay_colours_each_block_by_its_level() {
    use lumivol_core::multires::LEVEL_COLORS;
    let vol = blobs();
    let mr = build(vol.clone(), BlockSize::B16, &NoProgress).unwrap();
    let lut = TfLut::for_volume(&tf(), &vol).unwrap();
    let atlas = Atlas::new(&mr, &forced(&mr, |b| if b[0] < 2 { 0 } else { 2 }), Interblock::Blend).unwrap();
    let (c, r) = (vol.world_center(), (vol.world_bounds().1 - vol.world_bounds().0).length() * 0.5);
    let orbit = Orbit { azimuth: 0.0, elevation: 0.0, orthographic: true, ..Orbit::default() };
    let cam = Camera::orbit(&orbit, c, r, 1.0);
    assert!((cam.basis().2 - glam::DVec3::Y).length() < 1e-9, "the view looks along +y");
    let (want_left, want_right) = (hue(LEVEL_COLORS[0]), hue(LEVEL_COLORS[2]));
    for mode in [Mode::Dvr, Mode::Iso, Mode::Mip] {
        // An iso-value that meets both spheres.
        let shading = if mode == Mode::Mip { Shading::None } else { Shading::Phong };
        let p = RenderParams { iso: 20.0, ..params(shading, mode) };
        let scene = MultiresScene { overlay: true, ..scene(&mr, &atlas, &lut, true) };
        let (on, _) = render(&scene, &cam, &p, &NoProgress).unwrap();
        let (off, _) = render(&MultiresScene { overlay: false, ..scene }, &cam, &p, &NoProgress).unwrap();
        let (mut left, mut right, mut off_far) = (0, 0, 0);
        for y in 0..p.height {
            for x in 0..p.width {
                let i = x + p.width * y;
                let (a, b) = (on.pixels[i], off.pixels[i]);
                assert!(
                    (a[3] - b[3]).abs() < 1e-6,
                    "{mode:?}: the overlay changed the opacity at ({x}, {y})"
                );
                if a[0].max(a[1]).max(a[2]) < 0.02 {
                    continue;
                }
                let ray = cam.ray(x as f64 + 0.5, y as f64 + 0.5, p.width, p.height);
                let vx = vol.geometry.world_to_index(ray.origin).x;
                let h = hue([a[0], a[1], a[2]]);
                let want = if vx < 30.0 {
                    want_left
                } else if vx > 33.0 {
                    want_right
                } else {
                    continue;
                };
                assert!(
                    hue_gap(h, want) < 1.0,
                    "{mode:?}: pixel ({x}, {y}) at x {vx:.1} has hue {h:.1}, not {want:.1}"
                );
                if vx < 30.0 {
                    left += 1;
                } else {
                    right += 1;
                }
                if hue_gap(hue([b[0], b[1], b[2]]), want) > 5.0 {
                    off_far += 1;
                }
            }
        }
        eprintln!("{mode:?}: {left} pixels of level 0's hue, {right} of level 2's; {off_far} of them differ without the overlay");
        assert!(left > 30 && right > 30, "{mode:?}: {left} left, {right} right");
        assert!(off_far * 2 > left + right, "{mode:?}: τ's colours should differ from the palette's");
    }
}
