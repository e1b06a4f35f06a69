//! Clipping (issue #20) on the CPU: a plane through a homogeneous cube, with LAO and GLP at the
//! cut face against a cube whose far half is absent (built independently, as voxels of air),
//! and against the unclipped cube; the sweep against the per-voxel reference with a clip; the
//! ray caster's first sample on the cut; a crop box equal to its six planes.
//!
//! The cube: voxels 4..=35 of a 40³ volume hold 200, the rest 0; τ is transparent below 100 and
//! has α = 0.5 above (a ramp 99.9..100.1). The plane `x ≤ 19.5` cuts it between voxels 19 and
//! 20; in the half cube (voxels x ≥ 20 set to 0) the interpolated value crosses 100 at
//! x = 19.5 too, so both hold the same opaque region, and the passes must see the same medium.
//!
//! Every test prints what it measured (`cargo test -p lumivol-cpu --test clip -- --nocapture`).

use glam::DVec3;
use lumivol_core::camera::{Camera, Projection};
use lumivol_core::clip::Clip;
use lumivol_core::illum::glp::{GlpLight, GlpParams};
use lumivol_core::illum::lao::LaoParams;
use lumivol_core::illum::{IllumVolume, Resolution};
use lumivol_core::progress::NoProgress;
use lumivol_core::render::{Mode, RenderParams, Renderer, Shading};
use lumivol_core::tf::{TfLut, TfSpace, TransferFunction};
use lumivol_core::{Geometry, Volume, VoxelData};
use lumivol_cpu::illum::{glp, lao};
use lumivol_cpu::CpuRenderer;
use std::sync::Arc;

const N: usize = 40;
/// The last kept voxel along x (the cut face) and the plane between it and the next.
const FACE: usize = 19;
const PLANE: f64 = 19.5;

fn cube(keep: impl Fn(usize) -> bool) -> Arc<Volume> {
    let inside = |i: usize| (4..=35).contains(&i);
    let mut v = Vec::with_capacity(N * N * N);
    for z in 0..N {
        for y in 0..N {
            for x in 0..N {
                v.push(if inside(x) && inside(y) && inside(z) && keep(x) { 200.0f32 } else { 0.0 });
            }
        }
    }
    Arc::new(Volume::new([N; 3], VoxelData::F32(v.into()), Geometry::default()).unwrap())
}

fn tau() -> TransferFunction {
    TransferFunction {
        name: "step".into(),
        space: TfSpace::Value,
        color: vec![[0.0, 1.0, 1.0, 1.0]],
        opacity: vec![[0.0, 0.0], [99.9, 0.0], [100.1, 0.5], [255.0, 0.5]],
        emission: vec![],
    }
}

fn lut(v: &Volume) -> TfLut {
    TfLut::for_volume(&tau(), v).unwrap()
}

fn plane() -> Clip {
    Clip::new(&[[1.0, 0.0, 0.0, PLANE]], None).unwrap()
}

/// The values of `v` (1 channel, or channel `c` of several) at voxels `x` of the interior
/// rows (y, z in 8..32), full resolution.
fn at_x(v: &IllumVolume, x: usize, c: usize) -> Vec<f32> {
    let mut out = vec![];
    for z in 8..32 {
        for y in 8..32 {
            out.push(v.data[v.channels * (x + N * (y + N * z)) + c]);
        }
    }
    out
}

/// Largest and mean absolute difference.
fn diff(a: &[f32], b: &[f32]) -> (f32, f64) {
    let d: Vec<f32> = a.iter().zip(b).map(|(x, y)| (x - y).abs()).collect();
    (d.iter().copied().fold(0.0, f32::max), d.iter().map(|&x| x as f64).sum::<f64>() / d.len() as f64)
}

fn mean(a: &[f32]) -> f64 {
    a.iter().map(|&x| x as f64).sum::<f64>() / a.len() as f64
}

fn lao_params() -> LaoParams {
    LaoParams {
        resolution: Resolution::Full,
        directions: 16,
        radius: 12.0,
        samples: 12,
        ..Default::default()
    }
}

/// LAO at the cut face equals that of the half cube and differs from the unclipped cube's.
/// Tolerance: 2e-3 largest difference over every voxel x ≤ 19 of the interior rows (measured
/// ≈ 0: both see the same medium at the same sample positions); the cut face is at least 0.1
/// brighter than unclipped.
#[test]
fn lao_at_a_cut_face_equals_the_half_cube() {
    let (full, half) = (cube(|_| true), cube(|x| x <= FACE));
    let p = lao_params();
    let clipped = lao::compute_clipped(full.clone(), &lut(&full), &p, &plane(), &NoProgress).unwrap();
    let reference = lao::compute(half.clone(), &lut(&half), &p, &NoProgress).unwrap();
    let unclipped = lao::compute(full.clone(), &lut(&full), &p, &NoProgress).unwrap();
    let mut worst = 0f32;
    for x in 4..=FACE {
        worst = worst.max(diff(&at_x(&clipped, x, 0), &at_x(&reference, x, 0)).0);
    }
    let (face_c, face_u) = (mean(&at_x(&clipped, FACE, 0)), mean(&at_x(&unclipped, FACE, 0)));
    println!("LAO: clipped vs half cube, largest difference {worst:.2e}; cut face {face_c:.4} clipped, {face_u:.4} unclipped");
    assert!(worst <= 2e-3, "clipped LAO differs from the half cube's by {worst}");
    assert!(face_c - face_u >= 0.1, "the cut face is not lit by the removal: {face_c} vs {face_u}");
}

/// The sweep with a clip against the per-voxel reference with the same clip (the formula the
/// GPU shader evaluates): the same bound as the unclipped sweep's tests, mean ≤ 0.01.
#[test]
fn clipped_lao_sweep_follows_the_clipped_reference() {
    let full = cube(|_| true);
    let p = LaoParams { directions: 1, ..lao_params() };
    let clip = Clip::new(&[[1.0, 0.5, 0.0, 25.0]], None).unwrap();
    let dirs = lumivol_core::illum::lao::directions(1);
    let l = lut(&full);
    let sweep =
        lao::LaoPass::with_directions(full.clone(), &l, p, dirs.clone()).unwrap().clipped(&clip).clone();
    let mut sweep = sweep;
    sweep.add_directions(1, &NoProgress).unwrap();
    let got = sweep.volume();
    let want = lao::reference_direction_clipped(&full, &l, &p, &clip, dirs[0].0).unwrap();
    let w = dirs[0].1 as f32;
    let want: Vec<f32> = want.iter().map(|v| v * w).collect();
    let (max, mean) = diff(&got.data, &want);
    println!("clipped sweep vs clipped reference: mean {mean:.2e}, largest {max:.2e}");
    assert!(mean <= 0.01, "mean {mean}");
}

/// GLP's light from +x (through the removed half) at the cut face equals the half cube's and
/// differs from the unclipped cube's, where the far half shadows it. Tolerance 2e-3 (measured
/// ≈ 0); the clipped face is lit at least 0.5 more.
#[test]
fn glp_at_a_cut_face_equals_the_half_cube() {
    let (full, half) = (cube(|_| true), cube(|x| x <= FACE));
    let p = GlpParams {
        lights: vec![GlpLight::directional([1.0, 0.0, 0.0])],
        segment_length: 8.0,
        samples: 16,
        resolution: Resolution::Full,
        light_dims: None,
        scattering: None,
    };
    let grid = lumivol_core::grid::BrickGrid::new(&full);
    let clipped = glp::compute_clipped(&full, &grid, &lut(&full), &p, &plane(), &NoProgress).unwrap();
    let reference = glp::compute(&half, &lut(&half), &p, &NoProgress).unwrap();
    let unclipped = glp::compute(&full, &lut(&full), &p, &NoProgress).unwrap();
    let mut worst = 0f32;
    for x in 4..=FACE {
        for c in 0..3 {
            worst = worst.max(diff(&at_x(&clipped, x, c), &at_x(&reference, x, c)).0);
        }
    }
    let (face_c, face_u) = (mean(&at_x(&clipped, FACE, 0)), mean(&at_x(&unclipped, FACE, 0)));
    println!("GLP: clipped vs half cube, largest difference {worst:.2e}; cut face {face_c:.4} clipped, {face_u:.4} unclipped");
    assert!(worst <= 2e-3, "clipped GLP differs from the half cube's by {worst}");
    assert!(face_c - face_u >= 0.5, "the cut face is not lit through the removed half: {face_c} vs {face_u}");
    // The full-resolution shadow-ray reference agrees with the pass on the clipped cube.
    let r = glp::reference_clipped(&full, &lut(&full), &p, &plane()).unwrap();
    let (max, mean) = diff(&at_x(&r, FACE, 0), &at_x(&clipped, FACE, 0));
    println!("GLP cut face: pass vs shadow-ray reference, mean {mean:.2e}, largest {max:.2e}");
    assert!(max <= 0.02, "{max}");
}

fn camera_from_plus_x() -> Camera {
    let c = DVec3::splat(19.5);
    Camera {
        eye: c + DVec3::new(100.0, 0.0, 0.0),
        center: c,
        up: DVec3::Z,
        fov_y_deg: 30.0,
        projection: Projection::Orthographic { height: 20.0 },
    }
}

fn frame(clip: Clip) -> lumivol_core::render::Image {
    let vol = cube(|_| true);
    let mut r = CpuRenderer::new(vol).unwrap();
    r.set_transfer_function(&tau()).unwrap();
    let p = RenderParams {
        width: 16,
        height: 16,
        mode: Mode::Dvr,
        shading: Shading::None,
        clip,
        ..Default::default()
    };
    r.render(&camera_from_plus_x(), &p, &NoProgress).unwrap()
}

/// The ray caster samples from the cut: looking along −x from x = 119.5, the first contributing
/// sample lies on the plane (depth 119.5 − 19.5 = 100, within one step of 0.5 voxel), where
/// unclipped it lies on the cube's face near x = 35.5 (depth ≈ 84); a crop box gives the frame
/// its six planes give, bit for bit.
#[test]
fn the_ray_caster_starts_at_the_cut_and_a_crop_box_is_its_six_planes() {
    let eye_x = 119.5;
    let clipped = frame(plane());
    let unclipped = frame(Clip::NONE);
    let centre = 8 * 16 + 8;
    let (dc, du) = (clipped.depth[centre], unclipped.depth[centre]);
    println!("depth at the centre: clipped {dc} (plane at {}), unclipped {du}", eye_x - PLANE);
    assert!((dc as f64 - (eye_x - PLANE)).abs() <= 0.5, "{dc}");
    assert!((du as f64 - (eye_x - 35.5)).abs() <= 0.6, "{du}");
    assert!(clipped.pixels[centre][1] > 0.5, "the cut face is bright: {:?}", clipped.pixels[centre]);
    let c = [0.0, 15.0, 12.0, PLANE, 30.0, 24.0];
    let crop = frame(Clip::new(&[], Some(c)).unwrap());
    let six = frame(
        Clip::new(
            &[
                [-1.0, 0.0, 0.0, -c[0]],
                [1.0, 0.0, 0.0, c[3]],
                [0.0, -1.0, 0.0, -c[1]],
                [0.0, 1.0, 0.0, c[4]],
                [0.0, 0.0, -1.0, -c[2]],
                [0.0, 0.0, 1.0, c[5]],
            ],
            None,
        )
        .unwrap(),
    );
    assert_eq!(crop.pixels, six.pixels);
    // The crop box removes the rows outside y ∈ [15, 30] and z ∈ [12, 24].
    let hit = crop.depth.iter().filter(|d| d.is_finite()).count();
    let hit_plane = clipped.depth.iter().filter(|d| d.is_finite()).count();
    println!("pixels hit: plane {hit_plane}, crop box {hit}");
    assert!(hit < hit_plane, "{hit} vs {hit_plane}");
}
