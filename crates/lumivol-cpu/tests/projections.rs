//! Known answers of the projections MinIP and average (and MIP beside them): an orthographic
//! view along z through a field linear in z, where each ray's samples are known in closed form,
//! so the minimum, mean and maximum along every ray are too; a negative rescale slope; the
//! refusal of illumination in these modes happens in the engine (tested there).

use glam::DVec3;
use lumivol_core::camera::{Camera, Projection};
use lumivol_core::progress::NoProgress;
use lumivol_core::render::{Image, Light, Mode, RenderParams, Renderer, Shading};
use lumivol_core::tf::{TfSpace, TransferFunction, TF_LUT_SIZE};
use lumivol_core::{Geometry, Rescale, Volume, VoxelData};
use lumivol_cpu::CpuRenderer;
use std::sync::Arc;

const DIMS: [usize; 3] = [9, 7, 17];

/// v(x, y, z) = z + x/2 (stored as `sign`·v with rescale slope `sign`, so the data value is
/// v either way): along a ray parallel to z through column x the samples at step 0.5 are
/// x/2 + 0, 0.5, …, 16 exactly (trilinear interpolation of a linear field is exact).
fn field(sign: f32) -> Arc<Volume> {
    let mut v = Vec::new();
    for z in 0..DIMS[2] {
        for _y in 0..DIMS[1] {
            for x in 0..DIMS[0] {
                v.push(sign * (z as f32 + 0.5 * x as f32));
            }
        }
    }
    let vol = Volume::new(DIMS, VoxelData::F32(v.into()), Geometry::default()).unwrap();
    Arc::new(vol.with_rescale(Rescale { slope: sign as f64, intercept: 0.0 }).unwrap())
}

/// Red = value / 24, opaque: the pixel's red channel reads the projected value.
fn ramp() -> TransferFunction {
    TransferFunction {
        name: "ramp".into(),
        space: TfSpace::Value,
        color: vec![[0.0, 0.0, 0.0, 0.0], [24.0, 1.0, 0.0, 0.0]],
        opacity: vec![[0.0, 1.0], [24.0, 1.0]],
        emission: vec![],
    }
}

fn project(vol: &Arc<Volume>, mode: Mode) -> Image {
    let mut r = CpuRenderer::new(vol.clone()).unwrap();
    r.set_transfer_function(&ramp()).unwrap();
    // Pixel centres on the columns x = 8…0 (left to right), y = 6…0, looking along +z.
    let eye = DVec3::new(4.0, 3.0, -10.0);
    let cam = Camera {
        eye,
        center: eye + DVec3::Z,
        up: DVec3::Y,
        fov_y_deg: 30.0,
        projection: Projection::Orthographic { height: DIMS[1] as f64 },
    };
    let p = RenderParams {
        width: DIMS[0],
        height: DIMS[1],
        mode,
        step: 0.5,
        shading: Shading::None,
        light: Light::Headlight,
        background: [0.0; 4],
        ..RenderParams::default()
    };
    r.render(&cam, &p, &NoProgress).unwrap()
}

/// Each pixel's red channel against `want(x)` / 24. Tolerance: one LUT bin of the value range
/// (the LUT spans the data's range in 4096 entries), in red units, plus 1e-5.
fn check(img: &Image, vol: &Volume, what: &str, want: impl Fn(f32) -> f32) {
    let r = vol.value_range();
    let tol = ((r.max - r.min) / (TF_LUT_SIZE - 1) as f64 / 24.0 + 1e-5) as f32;
    let mut worst = 0f32;
    for py in 0..DIMS[1] {
        for px in 0..DIMS[0] {
            let got = img.pixels[px + py * DIMS[0]];
            // Looking along +z with up +y, the picture's right is forward × up = −x: pixel
            // column px sees the volume's column x = 8 − px.
            let e = want((DIMS[0] - 1 - px) as f32) / 24.0;
            worst = worst.max((got[0] - e).abs());
            assert!(
                (got[0] - e).abs() <= tol && (got[3] - 1.0).abs() <= 1e-6,
                "{what}: pixel ({px}, {py}) {got:?}, red {e}"
            );
        }
    }
    eprintln!("{what}: largest red error {worst:.2e} (tol {tol:.2e})");
}

#[test]
fn minip_average_and_mip_of_a_linear_field_are_known_in_closed_form() {
    let vol = field(1.0);
    check(&project(&vol, Mode::MinIp), &vol, "MinIP", |x| x / 2.0);
    check(&project(&vol, Mode::Average), &vol, "average", |x| x / 2.0 + 8.0);
    // MIP's (and MinIP's) brick runs are half-open, k·Δt < t_out: the sample at the exit face
    // itself (k = 32 here) is not taken, so the largest is at z = 15.5.
    check(&project(&vol, Mode::Mip), &vol, "MIP", |x| x / 2.0 + 15.5);
}

#[test]
fn a_negative_rescale_slope_projects_the_data_values() {
    // Stored −v with slope −1: the data value is v, so the projections are those of v (a sign
    // error would swap MinIP and MIP).
    let vol = field(-1.0);
    check(&project(&vol, Mode::MinIp), &vol, "MinIP, slope −1", |x| x / 2.0);
    check(&project(&vol, Mode::Average), &vol, "average, slope −1", |x| x / 2.0 + 8.0);
    check(&project(&vol, Mode::Mip), &vol, "MIP, slope −1", |x| x / 2.0 + 15.5);
}

#[test]
fn minip_sees_empty_space_that_empty_space_skipping_would_drop() {
    // A field that is 0 (τ-transparent under an opacity ramp starting above 0) except a core:
    // the minimum along rays through the core is 0, so no brick may be skipped for it.
    let n = 40usize;
    let mut v = vec![0f32; n * n * n];
    for z in 10..30 {
        for y in 10..30 {
            for x in 10..30 {
                v[x + n * (y + n * z)] = 100.0;
            }
        }
    }
    let vol = Arc::new(Volume::new([n; 3], VoxelData::F32(v.into()), Geometry::default()).unwrap());
    let mut r = CpuRenderer::new(vol.clone()).unwrap();
    let t = TransferFunction {
        name: "core".into(),
        space: TfSpace::Value,
        color: vec![[0.0, 0.2, 0.4, 0.6], [100.0, 1.0, 1.0, 1.0]],
        opacity: vec![[0.0, 0.0], [50.0, 0.0], [100.0, 1.0]],
        emission: vec![],
    };
    r.set_transfer_function(&t).unwrap();
    let eye = DVec3::new(19.5, 19.5, -30.0);
    let cam = Camera {
        eye,
        center: eye + DVec3::Z,
        up: DVec3::Y,
        fov_y_deg: 30.0,
        projection: Projection::Orthographic { height: 8.0 },
    };
    let p = RenderParams {
        width: 8,
        height: 8,
        mode: Mode::MinIp,
        step: 0.5,
        shading: Shading::None,
        background: [0.0; 4],
        ..RenderParams::default()
    };
    let skip = r.render(&cam, &p, &NoProgress).unwrap();
    let all = r.render(&cam, &RenderParams { empty_space_skipping: false, ..p }, &NoProgress).unwrap();
    assert_eq!(skip.pixels, all.pixels, "empty-space skipping changed the MinIP");
    // The minimum is 0 on every ray: τ(0) = transparent.
    assert!(skip.pixels.iter().all(|p| p[3] == 0.0), "MinIP through the core is not τ(0)");
}
