//! Tests of global light propagation (Hernell et al. 2008; TECHNIQUES.md §5) on the CPU: known
//! answers (an empty volume, a homogeneous medium and a slab against `exp(−σ d)`, a point light
//! inside a homogeneous medium), lights adding, the pass against the full-resolution shadow-ray
//! reference on a phantom and a real CT with the error as a function of the segment length,
//! scattering against a brute-force gather, global + ambient, bad input and cancellation.
//!
//! Every test states its tolerance next to the assertion and prints what it measured
//! (`cargo test -p lumivol-cpu --test glp -- --nocapture`).

use glam::{DMat3, DVec3};
use lumivol_core::illum::glp::{GlpLight, GlpParams, GlpScattering};
use lumivol_core::illum::lao::directions;
use lumivol_core::illum::{IllumVolume, Resolution};
use lumivol_core::progress::{Counter, NoProgress};
use lumivol_core::tf::{correct_opacity, TfLut, TfSpace, TransferFunction};
use lumivol_core::{phantom, presets, CoreError, Geometry, Volume, VoxelData};
use lumivol_cpu::illum::glp::{self, global_ambient, reference, scattering_reference};
use std::sync::atomic::Ordering;

// ---------------------------------------------------------------------------------------------
// Helpers
// ---------------------------------------------------------------------------------------------

fn volume_f32(dims: [usize; 3], geometry: Geometry, f: impl Fn(usize, usize, usize) -> f32) -> Volume {
    let mut v = Vec::with_capacity(dims[0] * dims[1] * dims[2]);
    for z in 0..dims[2] {
        for y in 0..dims[1] {
            for x in 0..dims[0] {
                v.push(f(x, y, z));
            }
        }
    }
    Volume::new(dims, VoxelData::F32(v.into()), geometry).unwrap()
}

fn tf(opacity: &[[f64; 2]]) -> TransferFunction {
    TransferFunction {
        name: "test".into(),
        space: TfSpace::Value,
        color: vec![[0.0, 1.0, 1.0, 1.0]],
        opacity: opacity.to_vec(),
        emission: vec![],
    }
}

/// τ for the Shepp–Logan phantom (intensities 0..1): the skull (1.0) dense, the brain's
/// ellipsoids (0.1–0.4) translucent.
fn sl_tf() -> TransferFunction {
    tf(&[[0.0, 0.0], [0.05, 0.0], [0.2, 0.05], [0.4, 0.15], [1.0, 0.6]])
}

fn lut(vol: &Volume, t: &TransferFunction) -> TfLut {
    TfLut::for_volume(t, vol).unwrap()
}

fn params(lights: Vec<GlpLight>, segment: f64, samples: usize, resolution: Resolution) -> GlpParams {
    GlpParams { lights, segment_length: segment, samples, resolution, light_dims: None, scattering: None }
}

fn compute(vol: &Volume, l: &TfLut, p: &GlpParams) -> IllumVolume {
    glp::compute(vol, l, p, &NoProgress).unwrap()
}

/// The data-index position of light voxel `i` of `v` (x fastest), for data of `n`.
fn data_pos(v: &IllumVolume, n: [usize; 3], i: usize) -> DVec3 {
    let g = v.dims;
    let j = DVec3::new((i % g[0]) as f64, ((i / g[0]) % g[1]) as f64, (i / (g[0] * g[1])) as f64);
    let r = DVec3::new(
        (n[0] - 1) as f64 / (g[0] - 1) as f64,
        (n[1] - 1) as f64 / (g[1] - 1) as f64,
        (n[2] - 1) as f64 / (g[2] - 1) as f64,
    );
    j * r
}

/// Mean, 99th percentile and largest absolute difference over all values.
fn error_stats(a: &[f32], b: &[f32]) -> (f64, f32, f32) {
    let mut e: Vec<f32> = a.iter().zip(b).map(|(x, y)| (x - y).abs()).collect();
    let mean = e.iter().map(|&x| x as f64).sum::<f64>() / e.len() as f64;
    e.sort_by(f32::total_cmp);
    (mean, e[((e.len() - 1) as f64 * 0.99) as usize], e[e.len() - 1])
}

/// World distance from data position `x` along world direction `w` (unit) to the box
/// `[0, n − 1]³` of an axis-aligned volume of spacing `s`, in units of the smallest spacing:
/// written out per axis for the tests, independently of the pass.
fn exit_distance_world(x: DVec3, w: DVec3, n: [usize; 3], s: DVec3) -> f64 {
    let mut t = f64::INFINITY;
    for a in 0..3 {
        let pos = x[a] * s[a];
        let top = (n[a] - 1) as f64 * s[a];
        if w[a] > 1e-15 {
            t = t.min((top - pos) / w[a]);
        } else if w[a] < -1e-15 {
            t = t.min(-pos / w[a]);
        }
    }
    t / s.min_element()
}

// ---------------------------------------------------------------------------------------------
// Known answers
// ---------------------------------------------------------------------------------------------

/// τ transparent everywhere: every light arrives unattenuated, so every voxel holds
/// `Σ I_0·c` (a directional and a point light, coloured, on a rotated anisotropic grid at half
/// resolution), and with scattering `2·Σ I_0·c + I_bias` (the gather of a uniform light over an
/// empty neighbourhood is the light itself). Tolerance 1e-6 (f32 rounding).
#[test]
fn empty_volume_leaves_the_light_at_i0() {
    let geo = Geometry {
        spacing: DVec3::new(0.7, 1.0, 2.5),
        origin: DVec3::new(3.0, -2.0, 1.0),
        direction: DMat3::from_cols(DVec3::Y, -DVec3::X, DVec3::Z),
    };
    let vol = volume_f32([21, 17, 9], geo, |x, y, z| ((x * 7 + y * 3 + z) % 11) as f32);
    let l = lut(&vol, &tf(&[[0.0, 0.0], [10.0, 0.0]]));
    let lights = vec![
        GlpLight::directional([1.0, -2.0, 0.5]).with([1.0, 0.5, 0.25], 2.0),
        GlpLight::point([5.0, 0.0, 7.0]).with([0.0, 1.0, 1.0], 0.5),
    ];
    let expect = [2.0, 1.5, 1.0];
    let mut p = params(lights, 4.0, 8, Resolution::Half);
    let v = compute(&vol, &l, &p);
    assert_eq!((v.channels, v.dims), (3, Resolution::Half.dims([21, 17, 9]).unwrap()));
    let worst =
        v.data.chunks(3).flat_map(|c| (0..3).map(move |k| (c[k] - expect[k]).abs())).fold(0f32, f32::max);
    println!("empty volume: largest |L − Σ I_0 c| = {worst:e}");
    assert!(worst < 1e-6);
    p.scattering = Some(GlpScattering { radius: 6.0, bias: 0.2, directions: 8, samples: 6, offset: 1.0 });
    let s = compute(&vol, &l, &p);
    let worst = s
        .data
        .chunks(3)
        .flat_map(|c| (0..3).map(move |k| (c[k] - (2.0 * expect[k] + 0.2)).abs()))
        .fold(0f32, f32::max);
    println!("empty volume with scattering: largest |L − (2 Σ I_0 c + I_bias)| = {worst:e}");
    assert!(worst < 1e-5);
}

/// A homogeneous medium of opacity α_ref fills the box: the light arriving at x is
/// `I_0·exp(−σ d(x))`, `σ = −ln(1 − α_ref)`, `d` the distance to the box's exit toward the
/// light (nothing outside the box attenuates). Full-resolution light grid, L = 4, M = 8.
/// Axis-aligned light: the segments end on light voxels, so the chaining is exact: tolerance
/// 1e-5 relative (f32 products; measured 1.6e-6). Oblique light on an anisotropic grid: the
/// chained values are interpolated; exact where a segment and its 8 interpolation neighbours
/// all lie a whole segment inside the box, since `T_lp = exp(−σL)` there. In the last segment
/// before the exit `exp(−σ·min(L, d))` is interpolated across the kinks of `min` and of `d`
/// at the box's edges, which misplaces the end of the path by up to about one cell diagonal:
/// the error is stated as a path length, `|ln L − ln L_exact|/σ` ≤ 1.25 cell diagonals
/// (measured 1.33 and 2.12 reference lengths against diagonals of 2.06 and 2.07), and the mean
/// relative error ≤ 1.5e-2 (measured 7.1e-3 and 5.1e-3).
#[test]
fn homogeneous_medium_gives_exp_minus_sigma_d() {
    let alpha = 0.05f64;
    let sigma = -(1.0 - alpha).ln();
    for (toward, spacing, oblique) in [
        (DVec3::Z, DVec3::ONE, false),
        (DVec3::new(1.0, 0.5, 2.0).normalize(), DVec3::new(1.0, 1.0, 1.5), true),
        (DVec3::new(-0.3, -1.0, -0.2).normalize(), DVec3::new(0.8, 1.0, 1.0), true),
    ] {
        let n = [24, 20, 28];
        let vol = volume_f32(n, Geometry::with_spacing(spacing), |x, y, z| ((x + 2 * y + z) % 5) as f32);
        let l = lut(&vol, &tf(&[[0.0, alpha], [4.0, alpha]]));
        let p = params(vec![GlpLight::directional(toward.to_array())], 4.0, 8, Resolution::Full);
        let v = compute(&vol, &l, &p);
        let r = reference(&vol, &l, &p).unwrap();
        let (mut rel, mut path, mut mean, mut rel_ref) = (0f64, 0f64, 0f64, 0f64);
        let count: usize = v.dims.iter().product();
        for i in 0..count {
            let d = exit_distance_world(data_pos(&v, n, i), toward, n, spacing);
            let expect = (-sigma * d).exp();
            let e = (v.data[3 * i] as f64 - expect).abs() / expect;
            rel = rel.max(e);
            mean += e / count as f64;
            path = path.max(((v.data[3 * i] as f64).ln() + sigma * d).abs() / sigma);
            rel_ref = rel_ref.max((r.data[3 * i] as f64 - expect).abs() / expect);
        }
        println!(
            "homogeneous medium, toward {toward:.3}: relative error mean {mean:.2e}, largest {rel:.2e}; path error {path:.3} voxels; reference {rel_ref:.1e}"
        );
        assert!(rel_ref < 1e-5, "the reference marches exactly");
        if oblique {
            // One cell diagonal, in reference lengths.
            let diag = spacing.length() / spacing.min_element();
            assert!(path < 1.25 * diag && mean < 1.5e-2, "diagonal {diag}");
        } else {
            assert!(rel < 1e-5);
        }
    }
}

/// A slab of material (value 1 in slices z0..=z1, 0 elsewhere; τ a step at 0.5, so the
/// interpolated data are inside from z0 − ½ to z1 + ½): light from +z is `(1 − α)^{z1−z0+1}` behind
/// the slab and 1 above it. Tolerance 1e-5 (the samples at ¼ and ¾ of a voxel lie on either
/// side of the step; f32 products). Against the reference too.
#[test]
fn slab_casts_its_closed_form_shadow() {
    let (z0, z1, alpha) = (10usize, 13usize, 0.3f64);
    let n = [12, 12, 24];
    let vol = volume_f32(n, Geometry::default(), |_, _, z| if (z0..=z1).contains(&z) { 1.0 } else { 0.0 });
    let l = lut(&vol, &tf(&[[0.0, 0.0], [0.499, 0.0], [0.501, alpha], [1.0, alpha]]));
    let p = params(vec![GlpLight::directional([0.0, 0.0, 1.0])], 4.0, 8, Resolution::Full);
    let v = compute(&vol, &l, &p);
    let r = reference(&vol, &l, &p).unwrap();
    let behind = (1.0 - alpha).powi((z1 - z0 + 1) as i32) as f32;
    let mut worst = 0f32;
    for i in 0..v.dims.iter().product() {
        let z = i / (n[0] * n[1]);
        let expect = if z + 1 < z0 {
            behind
        } else if z > z1 + 1 {
            1.0
        } else {
            continue;
        };
        worst = worst.max((v.data[3 * i] - expect).abs()).max((r.data[3 * i] - expect).abs());
    }
    println!("slab: behind {behind}, largest error (pass and reference) {worst:e}");
    assert!(worst < 1e-5);
}

/// A point light inside a homogeneous medium: the light at x is `exp(−σ |x − P|)` (the ray
/// from x to P stays in the convex box). The last chained segment, within L of the light, is
/// interpolated between neighbours whose segments point elsewhere and end elsewhere: the error
/// as a path length `|ln L − ln L_exact|/σ` ≤ 2 voxels (one cell diagonal is 1.7; measured in
/// the output: 0.25), the mean relative error ≤ 5e-3 (measured 3.6e-3); the reference within
/// 1e-5. A point light
/// far away along ω agrees with a directional light toward ω within 1e-3 (the rays' directions
/// differ by less than 1e-3 rad over the box).
#[test]
fn point_light_in_a_homogeneous_medium() {
    let alpha = 0.04f64;
    let sigma = -(1.0 - alpha).ln();
    let n = [25, 21, 23];
    let vol = volume_f32(n, Geometry::default(), |x, y, z| ((x + y + z) % 3) as f32);
    let l = lut(&vol, &tf(&[[0.0, alpha], [2.0, alpha]]));
    let pos = DVec3::new(12.0, 7.0, 15.0);
    let p = params(vec![GlpLight::point(pos.to_array())], 4.0, 8, Resolution::Full);
    let v = compute(&vol, &l, &p);
    let r = reference(&vol, &l, &p).unwrap();
    let (mut path, mut mean, mut worst_ref) = (0f64, 0f64, 0f64);
    let count: usize = v.dims.iter().product();
    for i in 0..count {
        let d = (data_pos(&v, n, i) - pos).length();
        let expect = (-sigma * d).exp();
        worst_ref = worst_ref.max((r.data[3 * i] as f64 - expect).abs() / expect);
        mean += (v.data[3 * i] as f64 - expect).abs() / expect / count as f64;
        path = path.max(((v.data[3 * i] as f64).ln() + sigma * d).abs() / sigma);
    }
    println!("point light: pass mean relative error {mean:.2e}, path error {path:.3} voxels; reference {worst_ref:.1e}");
    assert!(path < 2.0 && mean < 5e-3);
    assert!(worst_ref < 1e-5);

    // Far away: 1e5 voxels along ω.
    let omega = DVec3::new(0.3, -0.5, 0.8).normalize();
    let far = DVec3::new(12.0, 10.0, 11.0) + omega * 1e5;
    let vp = compute(&vol, &l, &params(vec![GlpLight::point(far.to_array())], 4.0, 8, Resolution::Full));
    let vd =
        compute(&vol, &l, &params(vec![GlpLight::directional(omega.to_array())], 4.0, 8, Resolution::Full));
    let (mean, _, max) = error_stats(&vp.data, &vd.data);
    println!("far point light vs directional: mean {mean:e}, largest {max:e}");
    assert!(max < 1e-3);
}

/// The light of two lights is the sum of each one's (computed alone), on the Shepp–Logan
/// phantom with real shadows. Tolerance 1e-6 (f32 addition).
#[test]
fn two_lights_add() {
    let vol = phantom::shepp_logan(40).unwrap();
    let l = lut(&vol, &sl_tf());
    let a = GlpLight::directional([1.0, 0.2, 0.4]).with([1.0, 0.8, 0.6], 1.5);
    let b = GlpLight::point([0.0, -200.0, 30.0]).with([0.2, 0.4, 1.0], 0.7);
    let va = compute(&vol, &l, &params(vec![a], 8.0, 8, Resolution::Half));
    let vb = compute(&vol, &l, &params(vec![b], 8.0, 8, Resolution::Half));
    let vab = compute(&vol, &l, &params(vec![a, b], 8.0, 8, Resolution::Half));
    let sum: Vec<f32> = va.data.iter().zip(&vb.data).map(|(x, y)| x + y).collect();
    let (_, _, max) = error_stats(&vab.data, &sum);
    let shadowed = va.data.iter().step_by(3).filter(|&&x| x < 0.5 * 1.5).count();
    println!("two lights: largest |L_ab − (L_a + L_b)| = {max:e}; {shadowed} voxels in a's shadow");
    assert!(max < 1e-6);
    assert!(shadowed > 100, "the phantom must cast shadows for the test to mean anything");
}

// ---------------------------------------------------------------------------------------------
// Against the reference: the error as a function of the segment length
// ---------------------------------------------------------------------------------------------

/// Mean, 99th-percentile and largest absolute error of the pass against [`reference`] (all
/// channels of a white light of I_0 = 1), for segment lengths 4, 8, 16, 32 at M = 2L (Δ = ½).
fn error_by_segment(vol: &Volume, l: &TfLut, base: &GlpParams, label: &str) -> Vec<(f64, f32, f32)> {
    let r = reference(vol, l, base).unwrap();
    let lit = r.data.iter().map(|&x| x as f64).sum::<f64>() / r.data.len() as f64;
    println!("{label}: light grid {:?}, mean reference light {lit:.3}", r.dims);
    println!("| segment length | mean error | 99th percentile | largest |");
    println!("|---|---|---|---|");
    [4.0, 8.0, 16.0, 32.0]
        .iter()
        .map(|&len| {
            let p = GlpParams { segment_length: len, samples: 2 * len as usize, ..base.clone() };
            let e = error_stats(&compute(vol, l, &p).data, &r.data);
            println!("| {len} | {:.4} | {:.4} | {:.4} |", e.0, e.1, e.2);
            e
        })
        .collect()
}

/// The Shepp–Logan phantom (48³) under an oblique light, at full and half resolution: the
/// error against the full-resolution shadow rays, printed per segment length (M = 2L).
/// Measured (light of I_0 = 1; mean / 99th percentile): full resolution 0.0046/0.070 at L = 4
/// falling to 0.0008/0.008 at L = 32, half resolution 0.012/0.19 falling to 0.0009/0.011:
/// every interpolation in the light grid blurs the shadow a little, and shorter segments chain
/// more of them. Bounds (about 1.5–2× those): full mean ≤ 0.01 and 99th percentile ≤ 0.15, half
/// ≤ 0.025 and ≤ 0.35, for every segment length; and the mean error at L = 32 below the one at
/// L = 4.
#[test]
fn error_against_reference_on_a_phantom() {
    let vol = phantom::shepp_logan(48).unwrap();
    let l = lut(&vol, &sl_tf());
    for (res, mean_tol, p99_tol) in [(Resolution::Full, 0.01, 0.15), (Resolution::Half, 0.025, 0.35)] {
        let base = params(vec![GlpLight::directional([0.5, -0.3, 0.8])], 4.0, 8, res);
        let e = error_by_segment(&vol, &l, &base, &format!("phantom, {res:?}"));
        for (len, (mean, p99, _)) in [4, 8, 16, 32].iter().zip(&e) {
            assert!(*mean < mean_tol && *p99 < p99_tol, "segment {len}: mean {mean}, 99th percentile {p99}");
        }
        assert!(e[3].0 < e[0].0, "longer segments chain fewer interpolations");
    }
}

/// A real head CT (CT_pitch, 175×248×58, anisotropic 0.81×0.81×2.4 mm, the `auto` τ) under an
/// oblique light, light grid 44×62×30 (about 4×4×2 data voxels per light voxel): the error
/// against the reference per segment length. Measured (mean / 99th percentile): 0.014/0.27 at
/// L = 4 falling to 0.0037/0.087 at L = 32; the largest errors (0.4–0.7) sit on shadow edges
/// finer than the light grid. Bounds: mean ≤ 0.03 and 99th percentile ≤ 0.45 for every segment
/// length, the mean at L = 32 below the one at L = 4.
#[test]
fn error_against_reference_on_a_real_ct() {
    let Some(path) =
        lumivol_io::testdata::shared_file("ct/CT_pitch.nii.gz", "error_against_reference_on_a_real_ct")
    else {
        return;
    };
    let vol = lumivol_io::load(&path, &Default::default()).unwrap();
    let l = lut(&vol, &presets::auto(&vol.histogram(256)));
    let base = GlpParams {
        light_dims: Some([44, 62, 30]),
        ..params(vec![GlpLight::directional([0.4, 0.6, 0.7])], 4.0, 8, Resolution::Full)
    };
    let e = error_by_segment(&vol, &l, &base, "CT_pitch");
    for (len, (mean, p99, _)) in [4, 8, 16, 32].iter().zip(&e) {
        assert!(*mean < 0.03 && *p99 < 0.45, "segment {len}: mean {mean}, 99th percentile {p99}");
    }
    assert!(e[3].0 < e[0].0, "longer segments chain fewer interpolations");
}

// ---------------------------------------------------------------------------------------------
// Scattering
// ---------------------------------------------------------------------------------------------

/// Trilinear interpolation of channel `c` of `C`-channel values on a grid of `g` at grid
/// position `p` (clamped), written out for the test.
fn interp(values: &[f32], g: [usize; 3], channels: usize, c: usize, p: DVec3) -> f64 {
    let mut out = 0.0;
    let q: Vec<(usize, f64)> = (0..3)
        .map(|a| {
            let x = p[a].clamp(0.0, (g[a] - 1) as f64);
            let i = (x.floor() as usize).min(g[a] - 2);
            (i, x - i as f64)
        })
        .collect();
    for corner in 0..8 {
        let d = [corner & 1, (corner >> 1) & 1, (corner >> 2) & 1];
        let mut w = 1.0;
        let mut idx = [0usize; 3];
        for a in 0..3 {
            idx[a] = q[a].0 + d[a];
            w *= if d[a] == 1 { q[a].1 } else { 1.0 - q[a].1 };
        }
        out += w * values[channels * (idx[0] + g[0] * (idx[1] + g[1] * idx[2])) + c] as f64;
    }
    out
}

/// Scattering off gives the direct light alone; [`scattering_reference`] adds exactly the
/// LAO-style gather of that direct light, `I_bias + (1/K)Σ_k Σ_m (1/M_s)·I_d(s_m)·Π_{i<m}(1 − α_i)`,
/// evaluated here by brute force (its own trilinear interpolation of the data and of the direct
/// light, no empty-space skipping). Tolerance 1e-5 (f32 sums of ≤ 40 terms). The pass's rows
/// ([`glp::compute`]) are checked against `scattering_reference` below.
#[test]
fn scattering_adds_the_gathered_direct_light() {
    let vol = phantom::shepp_logan(24).unwrap();
    let l = lut(&vol, &sl_tf());
    let mut p = params(
        vec![GlpLight::directional([0.2, 0.4, 1.0]).with([1.0, 0.7, 0.4], 1.0)],
        4.0,
        8,
        Resolution::Half,
    );
    let direct = compute(&vol, &l, &p);
    // Scattering off: the direct light, which is the reference's shadows within the chaining
    // error (checked above), and no bias anywhere.
    let reference_direct = reference(&vol, &l, &p).unwrap();
    let (mean, _, _) = error_stats(&direct.data, &reference_direct.data);
    assert!(mean < 0.02, "mean {mean}");
    let s = GlpScattering { radius: 6.0, bias: 0.1, directions: 6, samples: 5, offset: 1.0 };
    p.scattering = Some(s);
    let with = scattering_reference(&vol, &l, &p, &direct).unwrap();
    let n = vol.dims();
    let g = direct.dims;
    let h = vol.geometry.spacing.min_element();
    let step = s.spacing();
    let dirs = directions(s.directions);
    let raw: Vec<f32> = (0..vol.voxel_count()).map(|k| vol.data().get_f64(k) as f32).collect();
    let r = DVec3::new(
        (n[0] - 1) as f64 / (g[0] - 1) as f64,
        (n[1] - 1) as f64 / (g[1] - 1) as f64,
        (n[2] - 1) as f64 / (g[2] - 1) as f64,
    );
    let mut worst = 0f64;
    for i in 0..g.iter().product() {
        let x = data_pos(&direct, n, i);
        let xw = vol.geometry.index_to_world(x);
        let mut sum = [0f64; 3];
        for (d, _) in &dirs {
            let v = vol.geometry.world_to_index(xw + DVec3::from_array(*d) * h) - x;
            let mut t = 1.0;
            for m in 0..s.samples {
                let pos = x + v * s.sample_distance(m);
                for (c, o) in sum.iter_mut().enumerate() {
                    *o += t * interp(&direct.data, g, 3, c, pos / r);
                }
                let inside = (0..3).all(|a| pos[a] >= 0.0 && pos[a] <= (n[a] - 1) as f64);
                if inside {
                    let value = interp(&raw, n, 1, 0, pos);
                    let a = l.rgba[l.index(value as f32)][3];
                    t *= 1.0 - correct_opacity(a, step as f32) as f64;
                }
            }
        }
        for (c, gathered) in sum.iter().enumerate() {
            let expect =
                direct.data[3 * i + c] as f64 + s.bias + gathered / (s.directions * s.samples) as f64;
            worst = worst.max((with.data[3 * i + c] as f64 - expect).abs());
        }
    }
    println!("scattering against the brute-force gather: largest error {worst:e}");
    assert!(worst < 1e-5);
    // Translucency: light reaches into the shadows.
    let darkest = |v: &IllumVolume| v.data.iter().step_by(3).fold(f32::INFINITY, |a, &b| a.min(b));
    println!("darkest light voxel: {} direct, {} with scattering", darkest(&direct), darkest(&with));
    assert!(darkest(&with) >= darkest(&direct) + s.bias as f32);
    let rows = compute(&vol, &l, &p);
    assert!(darkest(&rows) >= darkest(&direct) + s.bias as f32);
}

/// Mean, 99th-percentile and largest error of the light of [`glp::compute`] (the scattering by
/// rows) against [`scattering_reference`] (the per-voxel gather) over the same direct light,
/// and the mean reference `I_s`.
fn rows_error(vol: &Volume, l: &TfLut, p: &GlpParams) -> ((f64, f32, f32), f64) {
    let direct = compute(vol, l, &GlpParams { scattering: None, ..p.clone() });
    let gathered = scattering_reference(vol, l, p, &direct).unwrap();
    let rows = compute(vol, l, p);
    let scattered: Vec<f32> = gathered.data.iter().zip(&direct.data).map(|(g, d)| g - d).collect();
    let mean_is = scattered.iter().map(|&x| x as f64).sum::<f64>() / scattered.len() as f64;
    (error_stats(&rows.data, &gathered.data), mean_is)
}

/// Where every sample lands on a light voxel (one axis-aligned direction, `K = 1` is +x, a
/// full-resolution isotropic grid, `a + (m + ½)·Δ_s` whole voxels: Δ_s = 1 or 2), the rows
/// interpolate nothing, neither the light nor the transmittance: they equal the per-voxel
/// gather up to f32 rounding, the boundary included (clamped light, no attenuation beyond the
/// box). Measured: 0 (the same sums in the same order). Tolerance 1e-5.
#[test]
fn scattering_rows_are_exact_where_samples_land_on_voxels() {
    let vol = phantom::shepp_logan(24).unwrap();
    let l = lut(&vol, &sl_tf());
    let light = GlpLight::directional([0.5, -0.3, 0.8]).with([1.0, 0.6, 0.3], 1.0);
    assert_eq!(directions(1)[0].0, [1.0, 0.0, 0.0]);
    for (offset, samples, radius) in [(0.5, 4, 4.5), (0.0, 3, 6.0), (1.5, 6, 7.5)] {
        let s = GlpScattering { radius, bias: 0.1, directions: 1, samples, offset };
        let mut p = params(vec![light], 4.0, 8, Resolution::Full);
        p.scattering = Some(s);
        let ((mean, _, max), mean_is) = rows_error(&vol, &l, &p);
        println!("on voxels, a = {offset}, M_s = {samples}: mean I_s {mean_is:.3}, error mean {mean:e}, largest {max:e}");
        assert!(mean_is > 0.05, "the case must scatter light to mean anything");
        assert!(max < 1e-5, "a = {offset}, M_s = {samples}: largest error {max}");
    }
}

/// In a homogeneous medium the transmittance grid is the same everywhere inside, so
/// interpolating it is exact there, and what is left to differ is the box's edge: samples
/// beyond a face must not attenuate (the gather's test), also those within the last cell
/// outside it, where an interpolated transmittance would mix in the edge voxels'. Fractional
/// sample positions (Δ_s = 1.06 voxels from a = 0.25), the axis directions (K = 6) and an
/// oblique set (K = 16), a dense medium (α = 0.6 per voxel) so that an edge error shows.
/// Measured: largest error 2.4e-7. Tolerance 1e-5.
#[test]
fn scattering_rows_leave_samples_beyond_the_box_unattenuated() {
    let vol = volume_f32([14, 12, 10], Geometry::default(), |_, _, _| 1.0);
    let l = lut(&vol, &tf(&[[0.0, 0.6], [2.0, 0.6]]));
    let light = GlpLight::directional([0.2, 0.3, 1.0]);
    for directions in [6, 16] {
        let s = GlpScattering { radius: 4.5, bias: 0.0, directions, samples: 4, offset: 0.25 };
        let mut p = params(vec![light], 4.0, 8, Resolution::Full);
        p.scattering = Some(s);
        let ((mean, _, max), mean_is) = rows_error(&vol, &l, &p);
        println!("dense box, K = {directions}: mean I_s {mean_is:.3}, error mean {mean:e}, largest {max:e}");
        assert!(mean_is > 0.01, "the case must scatter light to mean anything");
        assert!(max < 1e-5, "K = {directions}: largest error {max}");
    }
}

/// The rows against the per-voxel gather on the Shepp–Logan phantom (40³, half-resolution
/// light grid), for a short and a long radius, several direction counts (all LAO direction
/// sets' axis cases) and a coloured light. The only approximation is the transmittance between
/// light voxels, interpolated instead of reconstructed from the data (module docs of the rows);
/// an empty neighbourhood is exact. Measured (mean / 99th percentile / largest, mean `I_s` ≈
/// 0.45): 0.0022/0.026/0.086 at R_Ω = 8, 0.0050/0.042/0.10 at R_Ω = 20, 0.0013/0.021/0.067 at
/// R_Ω = 3. Tolerance: mean ≤ 0.01, 99th percentile ≤ 0.06.
#[test]
fn scattering_rows_match_the_gather_on_a_phantom() {
    let vol = phantom::shepp_logan(40).unwrap();
    let l = lut(&vol, &sl_tf());
    let light = GlpLight::directional([0.5, -0.3, 0.8]).with([1.0, 0.6, 0.3], 1.0);
    for s in [
        GlpScattering { radius: 8.0, bias: 0.05, directions: 16, samples: 16, offset: 1.0 },
        GlpScattering { radius: 20.0, bias: 0.0, directions: 7, samples: 5, offset: 0.5 },
        GlpScattering { radius: 3.0, bias: 0.0, directions: 3, samples: 4, offset: 0.0 },
    ] {
        let mut p = params(vec![light], 4.0, 8, Resolution::Half);
        p.scattering = Some(s);
        let ((mean, p99, max), mean_is) = rows_error(&vol, &l, &p);
        println!("phantom, {s:?}: mean I_s {mean_is:.3}, error mean {mean:.5} p99 {p99:.5} max {max:.5}");
        assert!(mean < 0.01 && p99 < 0.06, "{s:?}: mean {mean}, 99th percentile {p99}");
    }
}

/// The rows against the per-voxel gather on a real head CT (CT_pitch, anisotropic, the `auto`
/// τ) at a coarse 44×62×30 light grid (about 4×4×2 data voxels per light voxel: the
/// transmittance grid sees a sixteenth of the data), R_Ω = 8, K = 16, M_s = 16. Measured: mean
/// 0.0034, 99th percentile 0.058, largest 0.089 (mean `I_s` 0.37), on edges sharper than the
/// light grid. Tolerance: mean ≤ 0.01, 99th percentile ≤ 0.08.
#[test]
fn scattering_rows_match_the_gather_on_a_real_ct() {
    let Some(path) = lumivol_io::testdata::shared_file(
        "ct/CT_pitch.nii.gz",
        "scattering_rows_match_the_gather_on_a_real_ct",
    ) else {
        return;
    };
    let vol = lumivol_io::load(&path, &Default::default()).unwrap();
    let l = lut(&vol, &presets::auto(&vol.histogram(256)));
    let p = GlpParams {
        light_dims: Some([44, 62, 30]),
        scattering: Some(GlpScattering { radius: 8.0, ..Default::default() }),
        ..params(vec![GlpLight::directional([0.4, 0.6, 0.7])], 8.0, 8, Resolution::Full)
    };
    let ((mean, p99, max), mean_is) = rows_error(&vol, &l, &p);
    println!("CT_pitch: mean I_s {mean_is:.3}, error mean {mean:.5} p99 {p99:.5} max {max:.5}");
    assert!(mean < 0.01 && p99 < 0.08, "mean {mean}, 99th percentile {p99}");
}

/// The gather refuses parameters without scattering and a direct light of another grid.
#[test]
fn scattering_reference_refuses_bad_input() {
    let vol = phantom::shepp_logan(16).unwrap();
    let l = lut(&vol, &sl_tf());
    let mut p = params(vec![GlpLight::directional([0.5, -0.3, 0.8])], 4.0, 8, Resolution::Full);
    p.scattering = Some(GlpScattering { radius: 4.0, ..Default::default() });
    let direct = compute(&vol, &l, &GlpParams { scattering: None, ..p.clone() });
    let none = GlpParams { scattering: None, ..p.clone() };
    assert!(matches!(scattering_reference(&vol, &l, &none, &direct), Err(CoreError::InvalidParameter(_))));
    let other = GlpParams { light_dims: Some([8, 8, 8]), ..p.clone() };
    assert!(matches!(scattering_reference(&vol, &l, &other, &direct), Err(CoreError::InvalidParameter(_))));
}

// ---------------------------------------------------------------------------------------------
// Global + ambient
// ---------------------------------------------------------------------------------------------

/// Without an LAO volume, channel 0 is 1 and channels 1–3 the light, exactly. With an LAO
/// volume on another grid of the same box holding an affine function of world position, the
/// trilinear resampling reproduces that function at every light voxel (trilinear interpolation
/// is exact for affine functions): tolerance 1e-4 (f32 values up to ~100).
#[test]
fn global_ambient_stacks_ambient_and_light() {
    let geo = Geometry {
        spacing: DVec3::new(1.0, 1.5, 2.0),
        origin: DVec3::new(-5.0, 3.0, 1.0),
        ..Default::default()
    };
    let vol = volume_f32([17, 13, 11], geo, |x, y, z| ((x * y + z) % 7) as f32);
    let l = lut(&vol, &tf(&[[0.0, 0.0], [2.0, 0.1], [6.0, 0.4]]));
    let light =
        compute(&vol, &l, &params(vec![GlpLight::directional([1.0, 1.0, 1.0])], 4.0, 4, Resolution::Half));
    let plain = global_ambient(None, &light).unwrap();
    assert_eq!((plain.channels, plain.dims, plain.geometry), (4, light.dims, light.geometry));
    for (o, li) in plain.data.chunks(4).zip(light.data.chunks(3)) {
        assert_eq!((o[0], &o[1..]), (1.0, li));
    }
    let affine = |w: DVec3| (0.5 * w.x - 0.25 * w.y + 0.75 * w.z + 2.0) as f32;
    let full_dims = vol.dims();
    let full_geo = Resolution::Full.geometry(full_dims, &vol.geometry).unwrap();
    let ambient_data: Vec<f32> = (0..full_dims.iter().product())
        .map(|i| {
            let p = DVec3::new((i % 17) as f64, ((i / 17) % 13) as f64, (i / (17 * 13)) as f64);
            affine(full_geo.index_to_world(p))
        })
        .collect();
    let ambient = IllumVolume { dims: full_dims, channels: 1, data: ambient_data, geometry: full_geo };
    let both = global_ambient(Some(&ambient), &light).unwrap();
    let mut worst = 0f32;
    for i in 0..light.dims.iter().product() {
        let g = light.dims;
        let p = DVec3::new((i % g[0]) as f64, ((i / g[0]) % g[1]) as f64, (i / (g[0] * g[1])) as f64);
        worst = worst.max((both.data[4 * i] - affine(light.geometry.index_to_world(p))).abs());
        assert_eq!(&both.data[4 * i + 1..4 * i + 4], &light.data[3 * i..3 * i + 3]);
    }
    println!("global + ambient: largest resampling error of an affine field {worst:e}");
    assert!(worst < 1e-4);

    // Wrong channels, wrong sizes, another box: errors, not panics.
    let moved = IllumVolume {
        geometry: Geometry { origin: DVec3::new(0.0, 0.0, 0.0), ..full_geo },
        ..ambient.clone()
    };
    let short = IllumVolume { data: vec![0.0; 5], ..ambient.clone() };
    for (a, lv) in [(Some(&light), &light), (None, &plain), (Some(&moved), &light), (Some(&short), &light)] {
        assert!(matches!(global_ambient(a, lv), Err(CoreError::InvalidVolume(_))));
    }
}

// ---------------------------------------------------------------------------------------------
// Bad input, progress, determinism
// ---------------------------------------------------------------------------------------------

/// Invalid parameters, a volume one voxel thick, a brick grid of another volume and an empty
/// lookup table are errors from both `compute` and `reference`, never panics.
#[test]
fn bad_input_is_an_error() {
    let vol = volume_f32([8, 8, 8], Geometry::default(), |x, _, _| x as f32);
    let l = lut(&vol, &tf(&[[0.0, 0.0], [7.0, 0.5]]));
    let good = params(vec![GlpLight::directional([0.0, 0.0, 1.0])], 4.0, 4, Resolution::Full);
    for bad in [
        GlpParams { lights: vec![], ..good.clone() },
        GlpParams { segment_length: -1.0, ..good.clone() },
        GlpParams { samples: 0, ..good.clone() },
        GlpParams { light_dims: Some([0, 4, 4]), ..good.clone() },
        GlpParams { lights: vec![GlpLight::directional([0.0, 0.0, f64::NAN])], ..good.clone() },
        GlpParams { scattering: Some(GlpScattering { radius: -1.0, ..Default::default() }), ..good.clone() },
    ] {
        assert!(matches!(glp::compute(&vol, &l, &bad, &NoProgress), Err(CoreError::InvalidParameter(_))));
        assert!(matches!(reference(&vol, &l, &bad), Err(CoreError::InvalidParameter(_))));
    }
    let flat = volume_f32([8, 1, 8], Geometry::default(), |x, _, _| x as f32);
    let lf = lut(&flat, &tf(&[[0.0, 0.0], [7.0, 0.5]]));
    assert!(matches!(glp::compute(&flat, &lf, &good, &NoProgress), Err(CoreError::InvalidVolume(_))));
    let other =
        lumivol_core::grid::BrickGrid::new(&volume_f32([8, 8, 20], Geometry::default(), |x, _, _| x as f32));
    assert!(matches!(
        glp::compute_with_grid(&vol, &other, &l, &good, &NoProgress),
        Err(CoreError::InvalidParameter(_))
    ));
    let own = lumivol_core::grid::BrickGrid::new(&vol);
    assert_eq!(
        glp::compute_with_grid(&vol, &own, &l, &good, &NoProgress).unwrap(),
        glp::compute(&vol, &l, &good, &NoProgress).unwrap()
    );
    let mut empty = l.clone();
    empty.rgba.clear();
    empty.emission.clear();
    assert!(matches!(
        glp::compute(&vol, &empty, &good, &NoProgress),
        Err(CoreError::InvalidTransferFunction(_))
    ));
    assert!(matches!(reference(&vol, &empty, &good), Err(CoreError::InvalidTransferFunction(_))));
}

/// Progress counts one unit per light-grid slice and step (2 per light, 1 for scattering); a
/// cancelled run returns `Cancelled`. The result is the same for 1 thread and for many.
#[test]
fn progress_cancellation_and_determinism() {
    let vol = phantom::shepp_logan(20).unwrap();
    let l = lut(&vol, &sl_tf());
    let mut p = params(
        vec![GlpLight::directional([0.3, 0.1, 1.0]), GlpLight::point([0.0, 150.0, 0.0])],
        4.0,
        4,
        Resolution::Half,
    );
    p.scattering = Some(GlpScattering { radius: 4.0, directions: 4, samples: 4, ..Default::default() });
    let counter = Counter::default();
    let v = glp::compute(&vol, &l, &p, &counter).unwrap();
    let slices = v.dims[2] as u64;
    assert_eq!(counter.total.load(Ordering::Relaxed), slices * 5);
    assert_eq!(counter.done.load(Ordering::Relaxed), slices * 5);
    let cancel = Counter::default();
    cancel.cancel.store(true, Ordering::Relaxed);
    assert!(matches!(glp::compute(&vol, &l, &p, &cancel), Err(CoreError::Cancelled)));
    let one = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
    let single = one.install(|| compute(&vol, &l, &p));
    assert_eq!(single.data, v.data);
}
