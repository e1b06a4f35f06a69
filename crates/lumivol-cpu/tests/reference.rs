//! The Monte Carlo reference against closed forms: its error falls like 1/√spp.

use glam::{DMat3, DVec3};
use lumivol_core::camera::{Camera, Projection};
use lumivol_core::progress::NoProgress;
use lumivol_core::render::{Image, RenderParams};
use lumivol_core::tf::{TfLut, TfSpace, TransferFunction};
use lumivol_core::{Geometry, Volume, VoxelData};
use lumivol_cpu::reference::{render, ReferenceParams};

const ALPHA: f64 = 0.1;
const COLOR: f32 = 0.8;

/// A 24³ volume of one value, τ constant: a homogeneous medium filling the box.
fn medium() -> (Volume, TfLut) {
    let n = 24;
    let v = Volume::new([n; 3], VoxelData::U8(vec![100; n * n * n].into()), Geometry::default()).unwrap();
    let tf = TransferFunction {
        name: "medium".into(),
        space: TfSpace::Value,
        color: vec![
            [0.0, COLOR as f64, COLOR as f64, COLOR as f64],
            [255.0, COLOR as f64, COLOR as f64, COLOR as f64],
        ],
        opacity: vec![[0.0, ALPHA], [255.0, ALPHA]],
        emission: vec![],
    };
    let r = v.value_range();
    let r = lumivol_core::Range { min: r.min - 1.0, max: r.max + 1.0 };
    let lut = TfLut::new(&tf, r, v.rescale, r).unwrap();
    (v, lut)
}

/// Orthographic, looking along +x through the box's middle.
fn side_camera() -> Camera {
    Camera {
        eye: DVec3::new(-10.0, 11.5, 11.5),
        center: DVec3::new(11.5, 11.5, 11.5),
        up: DVec3::Z,
        fov_y_deg: 30.0,
        projection: Projection::Orthographic { height: 16.0 },
    }
}

fn params() -> RenderParams {
    RenderParams {
        width: 12,
        height: 12,
        step: 1.0,
        ert_threshold: 1.0,
        background: [0.0; 4],
        ..Default::default()
    }
}

/// Every view sample in an infinite homogeneous medium receives the same ambient light,
/// (1 − e^{−σL})/(σL) with L = R − a, so every pixel is c·I·A with A the view ray's opacity.
fn ambient_closed_form(radius: f64, offset: f64) -> f64 {
    let sigma = -(1.0 - ALPHA).ln();
    let l = radius - offset;
    let i = (1.0 - (-sigma * l).exp()) / (sigma * l);
    let a = 1.0 - (1.0 - ALPHA).powf(23.0); // the box is 23 reference lengths across
    COLOR as f64 * i * a
}

#[test]
fn ambient_error_falls_like_one_over_sqrt_spp() {
    let (v, lut) = medium();
    let want = ambient_closed_form(8.0, 1.0);
    let mut errors = vec![];
    for spp in [4u32, 16, 64, 256] {
        let rp = ReferenceParams { spp, radius: 8.0, offset: 1.0, emission: false, ..Default::default() };
        let img = render(&v, &lut, &side_camera(), &params(), &rp, &NoProgress).unwrap();
        let se: f64 = img.pixels.iter().map(|p| (p[0] as f64 - want).powi(2)).sum();
        errors.push((se / img.pixels.len() as f64).sqrt());
    }
    // Measured RMSE 1.42e-2, 7.13e-3, 3.69e-3, 1.71e-3 (ratios 1.99, 1.93, 2.16): each 4× in
    // samples halves the error, as 1/√spp says.
    // Each 4× in spp must halve it within ±35 % (statistical fluctuation at 144 pixels), and
    // the mean over pixels must converge to the closed form (no bias beyond 2e-4).
    for w in errors.windows(2) {
        let ratio = w[0] / w[1];
        assert!((1.3..=2.7).contains(&ratio), "error ratio {ratio:.2} for 4× spp: {errors:?}");
    }
    let rp = ReferenceParams { spp: 256, radius: 8.0, offset: 1.0, emission: false, ..Default::default() };
    let img = render(&v, &lut, &side_camera(), &params(), &rp, &NoProgress).unwrap();
    let mean: f64 = img.pixels.iter().map(|p| p[0] as f64).sum::<f64>() / img.pixels.len() as f64;
    assert!((mean - want).abs() < 2e-4, "mean {mean} vs closed form {want}");
}

#[test]
fn slab_under_a_directional_light_has_the_exact_shadow() {
    // Light from +z only, no ambient: a sample at height z is lit by e^{−σ(z_max − z)}; along a
    // horizontal orthographic ray that is constant, so each image row is c·A·e^{−σd}.
    let (v, lut) = medium();
    let rp = ReferenceParams {
        spp: 1,
        radius: 0.0,
        offset: 0.0,
        bias: 0.0,
        lights: [Some((DVec3::Z, 1.0)), None],
        quad_step: 0.25,
        ..Default::default()
    };
    let img = render(&v, &lut, &side_camera(), &params(), &rp, &NoProgress).unwrap();
    let sigma = -(1.0 - ALPHA).ln();
    let a = 1.0 - (1.0 - ALPHA).powf(23.0);
    let mut checked = 0;
    for y in 0..12 {
        let ray = side_camera().rays(12, 12).ray(0.0, y as f64);
        let depth_below_top = 23.0 - ray.origin.z;
        if !(0.0..23.0).contains(&depth_below_top) {
            continue;
        }
        let want = COLOR as f64 * a * (-sigma * depth_below_top).exp();
        let got = img.pixels[y * 12][0] as f64;
        // The quadrature of a constant σ is exact; f32 pixels: 1e-5.
        assert!((got - want).abs() < 1e-5, "row {y}: {got} vs {want}");
        checked += 1;
    }
    assert!(checked >= 10);
}

#[test]
fn an_empty_volume_is_the_background_and_seeds_make_it_deterministic() {
    let n = 8;
    let v = Volume::new([n; 3], VoxelData::U8(vec![0; n * n * n].into()), Geometry::default()).unwrap();
    let (_, lut) = medium();
    let tf = TransferFunction {
        opacity: vec![[0.0, 0.0], [255.0, 0.0]],
        ..TransferFunction::from_json_str(r#"{"opacity":[[0,0]]}"#).unwrap()
    };
    let empty_lut =
        TfLut::new(&tf, lumivol_core::Range { min: 0.0, max: 1.0 }, v.rescale, v.value_range()).unwrap();
    let p = RenderParams { background: [0.2, 0.3, 0.4, 1.0], ..params() };
    let img = render(&v, &empty_lut, &side_camera(), &p, &ReferenceParams::default(), &NoProgress).unwrap();
    assert!(img.pixels.iter().all(|px| *px == [0.2, 0.3, 0.4, 1.0]));
    // Same seed, same picture; another seed, another (noisy) picture of the medium.
    let (m, _) = medium();
    let rp = ReferenceParams { spp: 2, emission: false, ..Default::default() };
    let a = render(&m, &lut, &side_camera(), &params(), &rp, &NoProgress).unwrap();
    let b = render(&m, &lut, &side_camera(), &params(), &rp, &NoProgress).unwrap();
    let c =
        render(&m, &lut, &side_camera(), &params(), &ReferenceParams { seed: 7, ..rp }, &NoProgress).unwrap();
    assert_eq!(a, b);
    assert_ne!(a, c);
    let _ = DMat3::IDENTITY;
    assert!(
        render(&m, &lut, &side_camera(), &params(), &ReferenceParams { spp: 0, ..rp }, &NoProgress).is_err()
    );
}

/// The ambient weight `w` scales the ambient term alone: with ambient light and a shadowed
/// directional light, `render(w) − render(0)` is `w·(render(1) − render(0))` (the picture is
/// linear in the incident light, and the same seed draws the same samples). Tolerance 1e-6
/// (f32 pixels). A negative or NaN weight is an error.
#[test]
fn ambient_weight_scales_the_ambient_term_alone() {
    let (v, lut) = medium();
    let at = |w: f64| {
        let rp = ReferenceParams {
            spp: 4,
            radius: 6.0,
            offset: 1.0,
            emission: false,
            lights: [Some((DVec3::Z, 0.7)), None],
            ambient_weight: w,
            ..Default::default()
        };
        render(&v, &lut, &side_camera(), &params(), &rp, &NoProgress).unwrap()
    };
    let (none, one, fifth) = (at(0.0), at(1.0), at(0.2));
    let mut lit = 0;
    for ((n, o), f) in none.pixels.iter().zip(&one.pixels).zip(&fifth.pixels) {
        let want = n[0] + 0.2 * (o[0] - n[0]);
        assert!((f[0] - want).abs() < 1e-6, "{} vs {want}", f[0]);
        lit += usize::from(o[0] - n[0] > 1e-3);
    }
    assert!(lit > 20, "the ambient term shows in {lit} pixels only");
    for bad in [-0.1, f64::NAN] {
        let rp = ReferenceParams { ambient_weight: bad, ..Default::default() };
        assert!(render(&v, &lut, &side_camera(), &params(), &rp, &NoProgress).is_err());
    }
}

/// Progressive refinement: after k passes of s samples the running mean is the average of the
/// k single-seed pictures (tolerance 1e-6, f32 means of f64 sums), its error against the closed
/// form falls as the passes add up (16 passes of 4 against 1: about 4× smaller, at least 2.5×),
/// `on_pass` sees every pass and can stop early, and 0 passes is an error.
#[test]
fn progressive_passes_average_to_more_samples() {
    let (v, lut) = medium();
    let want = ambient_closed_form(8.0, 1.0);
    let rp =
        ReferenceParams { spp: 4, radius: 8.0, offset: 1.0, emission: false, seed: 11, ..Default::default() };
    let rmse = |img: &Image| {
        let se: f64 = img.pixels.iter().map(|p| (p[0] as f64 - want).powi(2)).sum();
        (se / img.pixels.len() as f64).sqrt()
    };
    let single = |seed| {
        render(&v, &lut, &side_camera(), &params(), &ReferenceParams { seed, ..rp }, &NoProgress).unwrap()
    };
    // `passes` passes of `rp` on the side view, `on_pass` after each.
    let progressive = |passes: u32, on_pass: &mut dyn FnMut(u32, &Image) -> bool| {
        lumivol_cpu::reference::render_progressive(
            &v,
            &lut,
            &side_camera(),
            &params(),
            &rp,
            passes,
            &NoProgress,
            on_pass,
        )
    };
    let mut seen = vec![];
    let mean = progressive(3, &mut |k, m| {
        seen.push((k, rmse(m)));
        true
    })
    .unwrap();
    assert_eq!(seen.iter().map(|s| s.0).collect::<Vec<_>>(), vec![1, 2, 3]);
    let (a, b, c) = (single(11), single(12), single(13));
    for (i, m) in mean.pixels.iter().enumerate() {
        let avg = (a.pixels[i][0] + b.pixels[i][0] + c.pixels[i][0]) / 3.0;
        assert!((m[0] - avg).abs() < 1e-6, "pixel {i}: {} vs {avg}", m[0]);
    }
    let sixteen = progressive(16, &mut |_, _| true).unwrap();
    let (e1, e16) = (rmse(&a), rmse(&sixteen));
    assert!(e1 / e16 > 2.5, "16 passes: error {e16:.2e} against one pass's {e1:.2e}");
    let mut n = 0;
    progressive(5, &mut |k, _| {
        n = k;
        k < 2
    })
    .unwrap();
    assert_eq!(n, 2, "on_pass returning false stops the refinement");
    assert!(progressive(0, &mut |_, _| true).is_err());
}
