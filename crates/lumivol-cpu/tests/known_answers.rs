//! Known-answer tests of the CPU reference renderer: pictures whose value is known in closed
//! form (a homogeneous slab, an analytic sphere, a MIP of a known field), invariances that must
//! hold exactly (empty-space skipping, thread count, determinism) or nearly (step size,
//! orientation of the index axes), and errors instead of panics on bad input.
//!
//! Every test states its tolerance next to the assertion, and prints what it measured
//! (`cargo test -- --nocapture` shows it).

use glam::{DMat3, DVec3};
use lumivol_core::camera::{Camera, Orbit, Projection};
use lumivol_core::grid::BRICK;
use lumivol_core::phantom;
use lumivol_core::presets;
use lumivol_core::progress::{Counter, NoProgress};
use lumivol_core::render::{Gradient, Image, Light, Material, Mode, RenderParams, Renderer, Shading};
use lumivol_core::tf::{TfSpace, TransferFunction};
use lumivol_core::{CoreError, Geometry, Rescale, Volume, VoxelData};
use lumivol_cpu::sample::Sampler;
use lumivol_cpu::CpuRenderer;
use std::sync::atomic::Ordering;
use std::sync::Arc;

// ---------------------------------------------------------------------------------------------
// Helpers
// ---------------------------------------------------------------------------------------------

/// An f32 volume of `dims` with voxel (x, y, z) = `f(x, y, z)`.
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

fn geometry(spacing: [f64; 3], origin: [f64; 3], direction: DMat3) -> Geometry {
    Geometry { spacing: DVec3::from_array(spacing), origin: DVec3::from_array(origin), direction }
}

fn tf(color: &[[f64; 4]], opacity: &[[f64; 2]]) -> TransferFunction {
    TransferFunction {
        name: "test".into(),
        space: TfSpace::Value,
        color: color.to_vec(),
        opacity: opacity.to_vec(),
        emission: vec![],
    }
}

/// Parameters with nothing that hides an error: no shading, a transparent black background
/// (so a pixel is exactly the ray's premultiplied colour), no early ray termination.
fn params(width: usize, height: usize, mode: Mode) -> RenderParams {
    RenderParams {
        width,
        height,
        mode,
        step: 0.5,
        iso: 0.0,
        shading: Shading::None,
        light: Light::Headlight,
        material: Material::default(),
        background: [0.0; 4],
        ert_threshold: 1.0,
        empty_space_skipping: true,
        ..RenderParams::default()
    }
}

fn renderer(vol: &Arc<Volume>, t: &TransferFunction) -> CpuRenderer {
    let mut r = CpuRenderer::new(vol.clone()).unwrap();
    r.set_transfer_function(t).unwrap();
    r
}

fn render(r: &mut CpuRenderer, cam: &Camera, p: &RenderParams) -> Image {
    r.render(cam, p, &NoProgress).unwrap()
}

fn ortho(eye: DVec3, center: DVec3, up: DVec3, height: f64) -> Camera {
    Camera { eye, center, up, fov_y_deg: 30.0, projection: Projection::Orthographic { height } }
}

fn orbit(az: f64, el: f64, distance: Option<f64>, orthographic: bool, vol: &Volume, aspect: f64) -> Camera {
    let (lo, hi) = vol.world_bounds();
    let o = Orbit { azimuth: az, elevation: el, distance, fov_y_deg: 30.0, orthographic };
    Camera::orbit(&o, vol.world_center(), (hi - lo).length() * 0.5, aspect)
}

/// Largest per-channel difference of two images.
fn max_abs_diff(a: &Image, b: &Image) -> f32 {
    a.pixels
        .iter()
        .zip(&b.pixels)
        .flat_map(|(p, q)| (0..4).map(move |i| (p[i] - q[i]).abs()))
        .fold(0.0, f32::max)
}

/// Mean per-channel difference of two images.
fn mean_abs_diff(a: &Image, b: &Image) -> f64 {
    let s: f64 = a
        .pixels
        .iter()
        .zip(&b.pixels)
        .flat_map(|(p, q)| (0..4).map(move |i| (p[i] - q[i]).abs() as f64))
        .sum();
    s / (4 * a.pixels.len()) as f64
}

/// Number of pixels whose colour or depth differs in any bit.
fn bitwise_differences(a: &Image, b: &Image) -> usize {
    assert_eq!((a.width, a.height), (b.width, b.height));
    (0..a.pixels.len())
        .filter(|&i| {
            a.pixels[i].map(f32::to_bits) != b.pixels[i].map(f32::to_bits)
                || a.depth[i].to_bits() != b.depth[i].to_bits()
        })
        .count()
}

const MODES: [Mode; 3] = [Mode::Dvr, Mode::Iso, Mode::Mip];

// ---------------------------------------------------------------------------------------------
// 1. Homogeneous slab: Beer–Lambert with the opacity correction
// ---------------------------------------------------------------------------------------------

/// A constant volume seen along ±z by an orthographic camera: every ray crosses the same
/// length `L` of a medium of opacity `α_ref` per reference length (one voxel of the smallest
/// spacing), so `A = 1 − (1 − α_ref)^(L / min_spacing)` and `C = c·A` whatever the step, and
/// the depth is the distance from the eye plane to the entry face.
/// Tolerance: 1e-4 on every channel and on the depth (f32 compositing of ≤ 200 samples).
#[test]
fn homogeneous_slab_matches_beer_lambert() {
    let l = 20usize; // cells along z
    let alpha_ref = 0.05;
    let c = [0.9, 0.6, 0.3];
    let t = tf(&[[0.0, c[0], c[1], c[2]]], &[[0.0, alpha_ref]]);
    let mut worst = 0f64;
    for sp in [[1.0, 1.0, 1.0], [1.0, 1.0, 2.5], [0.8, 1.2, 1.5], [2.0, 2.0, 0.5]] {
        let vol = Arc::new(volume_f32(
            [16, 16, l + 1],
            Geometry::with_spacing(DVec3::from_array(sp)),
            |_, _, _| 1.0,
        ));
        let mut r = renderer(&vol, &t);
        let min_sp = sp.iter().copied().fold(f64::INFINITY, f64::min);
        let zlen = sp[2] * l as f64;
        let mid = DVec3::new(7.5 * sp[0], 7.5 * sp[1], 0.0);
        // (eye z, view direction along z, length crossed, expected depth)
        let cases = [
            (-10.0, 1.0, zlen, 10.0),
            (zlen + 10.0, -1.0, zlen, 10.0),
            // The eye inside the slab: the ray starts at t = 0.
            (0.3 * zlen, 1.0, 0.7 * zlen, 0.0),
        ];
        for (ez, dz, len, depth) in cases {
            let eye = mid + DVec3::new(0.0, 0.0, ez);
            let cam = ortho(eye, eye + DVec3::new(0.0, 0.0, dz), DVec3::Y, 2.0 * min_sp);
            let a = 1.0 - (1.0 - alpha_ref).powf(len / min_sp);
            for step in [0.25, 0.5, 0.7, 1.0, 2.0] {
                let p = RenderParams { step, ..params(4, 4, Mode::Dvr) };
                let img = render(&mut r, &cam, &p);
                for (px, d) in img.pixels.iter().zip(&img.depth) {
                    let expect = [c[0] * a, c[1] * a, c[2] * a, a];
                    for i in 0..4 {
                        let e = (px[i] as f64 - expect[i]).abs();
                        worst = worst.max(e);
                        assert!(
                            e <= 1e-4,
                            "spacing {sp:?} eye z {ez} step {step}: channel {i} = {} expected {} (A for {} ref lengths)",
                            px[i],
                            expect[i],
                            len / min_sp
                        );
                    }
                    assert!(
                        (*d as f64 - depth).abs() <= 1e-4,
                        "spacing {sp:?} eye z {ez} step {step}: depth {d} expected {depth}"
                    );
                }
            }
        }
    }
    eprintln!("homogeneous slab: worst channel error {worst:.2e} (tolerance 1e-4)");
}

// ---------------------------------------------------------------------------------------------
// 2. Empty volume
// ---------------------------------------------------------------------------------------------

/// An all-zero volume under a τ with opacity 0 at 0 leaves exactly the background (bit for
/// bit: `0 + 1·bg`), and no depth (DVR, iso), in every mode and shading, inside and outside
/// the box.
/// Tolerance: exact.
#[test]
fn empty_volume_gives_exactly_the_background() {
    let g = geometry([0.7, 1.0, 1.3], [-5.0, 2.0, 11.0], DMat3::IDENTITY);
    let vol = Arc::new(volume_f32([20, 18, 16], g, |_, _, _| 0.0));
    let t = tf(&[[0.0, 1.0, 0.0, 0.0], [1.0, 0.0, 1.0, 0.0]], &[[0.0, 0.0], [1.0, 0.5]]);
    let mut r = renderer(&vol, &t);
    let bg = [0.2, 0.3, 0.4, 1.0];
    let cams = [
        orbit(30.0, 20.0, None, false, &vol, 1.0),
        orbit(0.0, 0.0, None, true, &vol, 1.0),
        orbit(-120.0, 75.0, Some(12.0), false, &vol, 1.0),
    ];
    for cam in &cams {
        for mode in MODES {
            for shading in [Shading::None, Shading::Phong] {
                for skip in [true, false] {
                    let p = RenderParams {
                        background: bg,
                        iso: 0.5,
                        shading,
                        empty_space_skipping: skip,
                        ert_threshold: 0.99,
                        ..params(24, 20, mode)
                    };
                    let img = render(&mut r, cam, &p);
                    for (i, (px, d)) in img.pixels.iter().zip(&img.depth).enumerate() {
                        assert_eq!(*px, bg, "{mode:?} {shading:?} skip {skip}: pixel {i}");
                        // MIP's depth is that of the maximum, which exists (0) wherever the ray
                        // crosses the box, even though τ makes it invisible: not checked.
                        if mode != Mode::Mip {
                            assert!(d.is_infinite(), "{mode:?}: pixel {i} has depth {d}");
                        }
                    }
                }
            }
        }
    }
}

// ---------------------------------------------------------------------------------------------
// 3. Analytic sphere, iso mode
// ---------------------------------------------------------------------------------------------

const R: f64 = 20.0;
const SPHERE_SPACING: f64 = 0.8;

fn sphere_center() -> DVec3 {
    DVec3::new(31.3, 32.1, 30.8)
}

/// f = R − |x − c| in voxels on 64³, spacing 0.8, origin off zero; c off the grid's symmetry.
fn sphere_volume() -> Volume {
    let c = sphere_center();
    let g = geometry([SPHERE_SPACING; 3], [-10.0, 5.0, 3.0], DMat3::IDENTITY);
    volume_f32([64; 3], g, |x, y, z| (R - (DVec3::new(x as f64, y as f64, z as f64) - c).length()) as f32)
}

const SPHERE_VIEWS: [(f64, f64); 6] =
    [(0.0, 0.0), (30.0, 20.0), (125.0, -40.0), (210.0, 65.0), (0.0, 90.0), (270.0, -90.0)];

/// Every iso hit (eye + depth·dir, mapped to index space) lies on the sphere |x − c| = R:
/// tolerance 0.1 voxel (trilinear reconstruction of the cone |x − c| is off by ≲ 0.02 voxel at
/// r = 20, bisection resolves 0.5/4096 voxel). Hit/miss agrees with the analytic ray–sphere
/// test except within 0.5 voxel of the silhouette, and the hit fraction matches the projected
/// disc π·(tan θ / tan(fov/2))²/4 within 3 % (relative).
#[test]
fn iso_hits_of_an_analytic_sphere_lie_on_it() {
    let vol = Arc::new(sphere_volume());
    let c = sphere_center();
    let g = vol.geometry;
    let wc = g.index_to_world(c);
    let rw = R * SPHERE_SPACING;
    let t = tf(&[[0.0, 0.8, 0.6, 0.4]], &[[-1.0, 0.0], [0.0, 1.0]]);
    let mut r = renderer(&vol, &t);
    let (w, h) = (64, 64);
    let dist = 80.0;
    let mut worst = 0f64;
    for (az, el) in SPHERE_VIEWS {
        let o =
            Orbit { azimuth: az, elevation: el, distance: Some(dist), fov_y_deg: 30.0, orthographic: false };
        let cam = Camera::orbit(&o, wc, rw, 1.0);
        let p = RenderParams { iso: 0.0, background: [0.0, 0.0, 0.0, 1.0], ..params(w, h, Mode::Iso) };
        let img = render(&mut r, &cam, &p);
        let rays = cam.rays(w, h);
        let (mut hits, mut silhouette_mismatch) = (0usize, 0usize);
        for py in 0..h {
            for px in 0..w {
                let i = px + py * w;
                let ray = rays.ray(px as f64, py as f64);
                let oc = ray.origin - wc;
                let b = oc.dot(ray.dir);
                let dmin = (oc.length_squared() - b * b).max(0.0).sqrt() / SPHERE_SPACING; // voxels
                let analytic = dmin < R && b < 0.0;
                let d = img.depth[i];
                let hit = d.is_finite();
                if hit {
                    hits += 1;
                    let pw = ray.origin + ray.dir * d as f64;
                    let e = ((g.world_to_index(pw) - c).length() - R).abs();
                    worst = worst.max(e);
                    assert!(e < 0.1, "view ({az}, {el}) pixel ({px}, {py}): hit {e} voxels off the sphere");
                }
                if hit != analytic {
                    silhouette_mismatch += 1;
                    assert!(
                        (dmin - R).abs() < 0.5,
                        "view ({az}, {el}) pixel ({px}, {py}): rendered hit {hit}, analytic {analytic}, \
                         ray passes {dmin} voxels from the centre"
                    );
                }
            }
        }
        let theta = (rw / dist).asin();
        let rho = theta.tan() / (15f64.to_radians()).tan();
        let expected = std::f64::consts::PI * rho * rho / 4.0;
        let got = hits as f64 / (w * h) as f64;
        eprintln!(
            "sphere view ({az}, {el}): hit fraction {got:.4} vs disc {expected:.4}, {silhouette_mismatch} silhouette pixels differ"
        );
        assert!((got / expected - 1.0).abs() < 0.03, "hit fraction {got} vs projected disc {expected}");
    }
    eprintln!("sphere iso: worst |r − R| = {worst:.4} voxel (tolerance 0.1)");
}

/// Blinn-Phong at the iso hit against the closed form with the analytic normal n = (x − c)/|x − c|
/// (outward, facing the eye), headlight l = −forward, e = −ray dir, h = (l + e)/|l + e|:
/// rgb = c·(k_a + k_d·max(n·l, 0)) + k_s·max(n·h, 0)^p, α = 1.
/// Tolerance, central-difference gradients: 2e-3 at the pixel nearest the disc centre (the
/// normal is within ~0.3° there, which moves (n·h)^16 by < 1e-3), 2e-2 over the inner 70 % of
/// the disc. Precomputed normals (8-bit quantised): 1e-2 and 3e-2.
#[test]
fn iso_phong_matches_the_closed_form_with_the_analytic_normal() {
    let vol = Arc::new(sphere_volume());
    let c = sphere_center();
    let g = vol.geometry;
    let wc = g.index_to_world(c);
    let col = [0.8f32, 0.6, 0.4];
    let t = tf(&[[0.0, col[0] as f64, col[1] as f64, col[2] as f64]], &[[-1.0, 0.0], [0.0, 1.0]]);
    let mut r = renderer(&vol, &t);
    let m = Material::default();
    let (w, h) = (64, 64);
    // (gradient source, tolerance at the centre pixel, tolerance over the inner disc)
    for (gradient, tol_centre, tol_inner) in
        [(Gradient::Central, 2e-3, 2e-2), (Gradient::Precomputed, 1e-2, 3e-2)]
    {
        let (mut worst_centre, mut worst_inner) = (0f32, 0f32);
        for (az, el) in SPHERE_VIEWS {
            let o = Orbit {
                azimuth: az,
                elevation: el,
                distance: Some(80.0),
                fov_y_deg: 30.0,
                orthographic: false,
            };
            let cam = Camera::orbit(&o, wc, R * SPHERE_SPACING, 1.0);
            let p = RenderParams {
                iso: 0.0,
                shading: Shading::Phong,
                gradient,
                material: m,
                background: [0.0, 0.0, 0.0, 1.0],
                ..params(w, h, Mode::Iso)
            };
            let img = render(&mut r, &cam, &p);
            let (_, _, forward) = cam.basis();
            let l = (-forward).as_vec3();
            let rays = cam.rays(w, h);
            for py in 0..h {
                for px in 0..w {
                    let i = px + py * w;
                    let ray = rays.ray(px as f64, py as f64);
                    let d = img.depth[i];
                    if !d.is_finite() {
                        continue;
                    }
                    let oc = ray.origin - wc;
                    let b = oc.dot(ray.dir);
                    let dmin = (oc.length_squared() - b * b).max(0.0).sqrt() / SPHERE_SPACING;
                    let centre = px == w / 2 && py == h / 2;
                    if !centre && dmin > 0.7 * R {
                        continue;
                    }
                    let pw = ray.origin + ray.dir * d as f64;
                    // Isotropic spacing, identity direction: index directions are world directions.
                    let n = (g.world_to_index(pw) - c).normalize().as_vec3();
                    let e = (-ray.dir).as_vec3();
                    let hv = (l + e).normalize();
                    let ndl = n.dot(l).max(0.0);
                    let spec =
                        if ndl > 0.0 { m.specular * n.dot(hv).max(0.0).powf(m.shininess) } else { 0.0 };
                    let k = m.ambient + m.diffuse * ndl;
                    let expect = [col[0] * k + spec, col[1] * k + spec, col[2] * k + spec, 1.0];
                    let err = (0..4).map(|j| (img.pixels[i][j] - expect[j]).abs()).fold(0.0, f32::max);
                    let (worst, tol) =
                        if centre { (&mut worst_centre, tol_centre) } else { (&mut worst_inner, tol_inner) };
                    *worst = worst.max(err);
                    assert!(
                        err < tol,
                        "{gradient:?} view ({az}, {el}) pixel ({px}, {py}): {:?} expected {expect:?}",
                        img.pixels[i]
                    );
                }
            }
        }
        eprintln!(
            "sphere phong {gradient:?}: centre pixel max error {worst_centre:.2e} (tol {tol_centre:.0e}), \
             inner disc {worst_inner:.2e} (tol {tol_inner:.0e})"
        );
    }
}

// ---------------------------------------------------------------------------------------------
// 4. Gradients of analytic radial fields
// ---------------------------------------------------------------------------------------------

/// Points on a sphere by the Fibonacci lattice.
fn sphere_points(n: usize) -> Vec<DVec3> {
    let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
    (0..n)
        .map(|i| {
            let z = 1.0 - 2.0 * (i as f64 + 0.5) / n as f64;
            let rr = (1.0 - z * z).sqrt();
            let phi = golden * i as f64;
            DVec3::new(rr * phi.cos(), rr * phi.sin(), z)
        })
        .collect()
}

/// The sampler's gradient on |x − c| = R is parallel to the analytic one, −(x − c)/|x − c|
/// (inward for f = R − |x − c|, and for the Gaussian exp(−|x−c|²/2σ²)).
/// Tolerance: 1° (central differences of the trilinear reconstruction one voxel either side).
#[test]
fn sampler_gradients_of_radial_fields_are_radial() {
    let c = sphere_center();
    let cone = sphere_volume();
    let sigma = 12.0;
    let gauss = volume_f32([64; 3], Geometry::default(), |x, y, z| {
        let r2 = (DVec3::new(x as f64, y as f64, z as f64) - c).length_squared();
        (-r2 / (2.0 * sigma * sigma)).exp() as f32
    });
    for (name, vol) in [("cone", &cone), ("gaussian", &gauss)] {
        let VoxelData::F32(data) = vol.data() else { unreachable!() };
        let s = Sampler::new(data, vol.dims()).unwrap();
        let mut worst = 0f64;
        for u in sphere_points(500) {
            let p = c + u * R;
            let gr = s.gradient(p.as_vec3().to_array());
            let gv = DVec3::new(gr[0] as f64, gr[1] as f64, gr[2] as f64);
            let cos = gv.dot(-u) / gv.length();
            let angle = cos.clamp(-1.0, 1.0).acos().to_degrees();
            worst = worst.max(angle);
            assert!(angle < 1.0, "{name}: gradient {gv} at {p} is {angle}° off the inward radial direction");
        }
        eprintln!("{name} gradient: worst angle {worst:.3}° (tolerance 1°)");
    }
}

// ---------------------------------------------------------------------------------------------
// 5. Empty-space skipping changes nothing
// ---------------------------------------------------------------------------------------------

/// Renders with and without empty-space skipping are bitwise identical (colour and depth) for
/// the built-in ao-scene and Shepp–Logan with their presets and the analytic sphere, in every
/// mode, for oblique and axis-aligned cameras. Tolerance: exact.
#[test]
fn empty_space_skipping_changes_nothing() {
    let ao = Arc::new(phantom::ao_scene(48).unwrap());
    let sl = Arc::new(phantom::shepp_logan(48).unwrap());
    let sphere = Arc::new(sphere_volume());
    let ao_tf = presets::preset("ao-scene", &ao.histogram(256)).unwrap();
    let sl_tf = presets::preset("mri-head", &sl.histogram(256)).unwrap();
    let sphere_tf = tf(&[[0.0, 0.8, 0.6, 0.4]], &[[-2.0, 0.0], [0.0, 0.3], [20.0, 0.3]]);
    let scenes = [
        ("ao-scene", &ao, &ao_tf, 45.0),
        ("shepp-logan", &sl, &sl_tf, 0.25),
        ("sphere", &sphere, &sphere_tf, 0.0),
    ];
    let mut failures = vec![];
    for (name, vol, t, iso) in scenes {
        let mut r = renderer(vol, t);
        let cams = [
            orbit(30.0, 20.0, None, false, vol, 1.0),
            orbit(0.0, 0.0, None, false, vol, 1.0),
            orbit(90.0, 0.0, None, true, vol, 1.0),
            orbit(0.0, 90.0, None, false, vol, 1.0),
            orbit(200.0, -30.0, None, true, vol, 1.0),
            orbit(45.0, -60.0, None, false, vol, 1.0),
            orbit(-150.0, 35.0, Some(0.3 * vol.geometry.spacing.x * vol.dims()[0] as f64), false, vol, 1.0),
        ];
        for (ci, cam) in cams.iter().enumerate() {
            for mode in MODES {
                for step in [0.5, 0.8, 1.3] {
                    let p =
                        RenderParams { mode, step, iso, width: 40, height: 40, ..RenderParams::default() };
                    let a = render(&mut r, cam, &p);
                    let b = render(&mut r, cam, &RenderParams { empty_space_skipping: false, ..p });
                    let n = bitwise_differences(&a, &b);
                    if n > 0 {
                        let dd = (0..a.depth.len())
                            .filter(|&i| a.depth[i].is_finite() && b.depth[i].is_finite())
                            .map(|i| (a.depth[i] - b.depth[i]).abs())
                            .fold(0.0, f32::max);
                        failures.push(format!(
                            "{name} camera {ci} {mode:?} step {step}: {n} pixels differ, max colour diff {:.3e}, max depth diff {dd:.3e}",
                            max_abs_diff(&a, &b)
                        ));
                    }
                }
            }
        }
    }
    assert!(failures.is_empty(), "skipping changed the picture:\n{}", failures.join("\n"));
}

/// A step field along x: f = clamp(x − x0, 0, 1) (0 up to voxel x0, 1 from voxel x0 + 1), on
/// (4·B + 1)×12×12 with B = [`BRICK`] cells per brick (brick b holds voxels B·b ..= B·b + B), seen
/// by an orthographic camera along +x from x = −10: the iso-surface f = iso is the plane
/// x = x0 + iso, at depth 10 + x0 + iso. Returns the depth of one pixel.
fn iso_step_hit_depth(x0: usize, iso: f64, step: f64, skip: bool) -> f32 {
    let vol = Arc::new(volume_f32([4 * BRICK + 1, 12, 12], Geometry::default(), |x, _, _| {
        (x as f32 - x0 as f32).clamp(0.0, 1.0)
    }));
    let mut r = renderer(&vol, &tf(&[[0.0, 1.0, 1.0, 1.0]], &[[0.0, 0.0], [1.0, 1.0]]));
    let eye = DVec3::new(-10.0, 5.5, 5.5);
    let cam = ortho(eye, eye + DVec3::X, DVec3::Z, 4.0);
    let p = RenderParams { iso, step, empty_space_skipping: skip, ..params(4, 4, Mode::Iso) };
    render(&mut r, &cam, &p).depth[5]
}

/// x0 = B, iso 0.5: brick 0 (voxels 0..=B, all 0) is skipped, the crossing x = B + 0.5 is in
/// brick 1. For some of these steps the first sample in brick 1 is already inside (B = 8, step
/// 1.3: x = 9.1; B = 16, step 1.3: x = 16.9), so the hit must be refined by bisection back toward
/// the last sample before the brick. Expected depth 10 + B + 0.5 with and without skipping.
/// Tolerance 1e-3 world units (12 bisections of ≤ 3.1 voxels: 8e-4).
#[test]
fn iso_hit_just_after_a_skipped_brick_is_refined() {
    let expect = 10.0 + BRICK as f32 + 0.5;
    let mut bad = vec![];
    for step in [0.5, 0.7, 1.3, 2.2, 3.1] {
        for skip in [false, true] {
            let d = iso_step_hit_depth(BRICK, 0.5, step, skip);
            if (d - expect).abs() > 1e-3 {
                bad.push(format!("step {step} skipping {skip}: depth {d}, expected {expect}"));
            }
        }
    }
    assert!(bad.is_empty(), "iso hits after a skipped brick are off:\n{}", bad.join("\n"));
}

/// x0 = 2B − 1, iso 0.9: the crossing x = 2B − 0.1 is in the last cell of brick 1, and bricks 2
/// and 3 (voxels 2B ..= 4B, all 1) lie entirely inside the surface: their range does not hold the
/// iso-value, yet the first sample past the crossing is in brick 2 (step 0.5: x = 2B − 0.5
/// outside, then x = 2B inside). Expected depth 10 + 2B − 0.1 with and without skipping.
/// Tolerance 1e-3 world units.
#[test]
fn iso_surface_entered_in_a_fully_inside_brick_is_found() {
    let expect = 10.0 + 2.0 * BRICK as f32 - 0.1;
    let mut bad = vec![];
    for step in [0.5, 1.3] {
        for skip in [false, true] {
            let d = iso_step_hit_depth(2 * BRICK - 1, 0.9, step, skip);
            if (d - expect).abs() > 1e-3 {
                bad.push(format!("step {step} skipping {skip}: depth {d}, expected {expect}"));
            }
        }
    }
    assert!(bad.is_empty(), "iso surface entered in a skipped brick is missed:\n{}", bad.join("\n"));
}

// ---------------------------------------------------------------------------------------------
// 6. Determinism
// ---------------------------------------------------------------------------------------------

/// The same frame twice, and on 1-, 3- and default-thread rayon pools, is bitwise identical.
/// Tolerance: exact.
#[test]
fn rendering_is_deterministic_across_runs_and_thread_counts() {
    let vol = Arc::new(phantom::shepp_logan(48).unwrap());
    let t = presets::preset("mri-head", &vol.histogram(256)).unwrap();
    let cam = orbit(30.0, 20.0, None, false, &vol, 70.0 / 50.0);
    for mode in MODES {
        let p = RenderParams { mode, iso: 0.25, width: 70, height: 50, ..RenderParams::default() };
        let mut r = renderer(&vol, &t);
        let a = render(&mut r, &cam, &p);
        let b = render(&mut r, &cam, &p);
        assert_eq!(bitwise_differences(&a, &b), 0, "{mode:?}: two runs differ");
        for threads in [1, 3] {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
            let c = pool.install(|| render(&mut renderer(&vol, &t), &cam, &p));
            assert_eq!(
                bitwise_differences(&a, &c),
                0,
                "{mode:?}: {threads} threads differ from the default pool"
            );
        }
    }
}

// ---------------------------------------------------------------------------------------------
// 7. MIP known answer
// ---------------------------------------------------------------------------------------------

const LINE_X: usize = 5;
const LINE_Z: usize = 7;
const DOT: [usize; 3] = [10, 3, 12];
/// The bright values: the LUT spans raw 0..40.95, so its 4096 entries sit at multiples of 0.01
/// and τ is looked up exactly at every integer value.
const LINE_V: f32 = 40.95;
const DOT_V: f32 = 30.0;

/// f(x, y, z) = x, plus a bright line along y at (x = 5, z = 7) and a bright voxel at (10, 3, 12).
fn mip_volume() -> Volume {
    volume_f32([18, 14, 20], Geometry::default(), |x, y, z| {
        if x == LINE_X && z == LINE_Z {
            LINE_V
        } else if [x, y, z] == DOT {
            DOT_V
        } else {
            x as f32
        }
    })
}

fn mip_tf() -> TransferFunction {
    tf(&[[0.0, 0.0, 0.0, 1.0], [40.95, 1.0, 0.5, 0.0]], &[[0.0, 0.1], [40.95, 0.9]])
}

/// Orthographic MIP along +z and −z with pixel centres on the voxel columns x = 1..16,
/// y = 1..12 (the faces x = 0 and x = 17 are left out, see the next test): the pixel is
/// τ(max)·[r, g, b, 1]·α with max = 40.95 on the line's column, 30 on the voxel's, x elsewhere;
/// the depth is that of the maximum (the entry face where f is constant along the ray).
/// Tolerance: 1e-4 on each channel (the LUT entries fall on the values exactly), 1e-4 on depth.
#[test]
fn mip_of_a_known_field() {
    let vol = Arc::new(mip_volume());
    let t = mip_tf();
    let mut r = renderer(&vol, &t);
    let (w, h) = (16, 12);
    let mut worst = 0f64;
    for (ez, dz) in [(-10.0, 1.0), (29.0, -1.0)] {
        let eye = DVec3::new(8.5, 6.5, ez);
        // Pixel size 1: centres at x = 8.5 ± (k + 0.5), y = 6.5 ± (k + 0.5).
        let cam = ortho(eye, eye + DVec3::new(0.0, 0.0, dz), DVec3::Y, h as f64);
        for step in [0.5, 1.0, 0.25] {
            for skip in [true, false] {
                let p = RenderParams { step, empty_space_skipping: skip, ..params(w, h, Mode::Mip) };
                let img = render(&mut r, &cam, &p);
                let rays = cam.rays(w, h);
                for py in 0..h {
                    for px in 0..w {
                        let o = rays.ray(px as f64, py as f64).origin;
                        let (x, y) = (o.x.round() as usize, o.y.round() as usize);
                        assert!((o.x - x as f64).abs() < 1e-9 && (o.y - y as f64).abs() < 1e-9);
                        let (max, z_of_max) = if x == LINE_X {
                            (LINE_V as f64, LINE_Z as f64)
                        } else if [x, y] == [DOT[0], DOT[1]] {
                            (DOT_V as f64, DOT[2] as f64)
                        } else {
                            (x as f64, if dz > 0.0 { 0.0 } else { 19.0 })
                        };
                        let a = t.opacity_at(max);
                        let cc = t.color_at(max);
                        let expect = [cc[0] * a, cc[1] * a, cc[2] * a, a];
                        let i = px + py * w;
                        for j in 0..4 {
                            let e = (img.pixels[i][j] as f64 - expect[j]).abs();
                            worst = worst.max(e);
                            assert!(
                                e <= 1e-4,
                                "dir {dz} step {step} skip {skip} column ({x}, {y}): {:?} expected {expect:?} (max {max})",
                                img.pixels[i]
                            );
                        }
                        let depth = (z_of_max - ez).abs();
                        assert!(
                            (img.depth[i] as f64 - depth).abs() <= 1e-4,
                            "dir {dz} step {step} column ({x}, {y}): depth {} expected {depth}",
                            img.depth[i]
                        );
                    }
                }
            }
        }
    }
    eprintln!("MIP known answer: worst channel error {worst:.2e} (tolerance 1e-4)");
}

/// Rays that run exactly along a face of the box [0, n−1] (x = 0 and x = n−1 here) lie in
/// the volume and must see it like their neighbours: MIP = τ(x) on those columns too.
/// Tolerance: 1e-4.
#[test]
fn rays_along_a_box_face_see_the_volume() {
    let vol = Arc::new(mip_volume());
    let t = mip_tf();
    let mut r = renderer(&vol, &t);
    // Pixel centres at x = 0..17 (18 columns of width 1 centred on x = 8.5), y = 1..12.
    let (w, h) = (18, 12);
    let eye = DVec3::new(8.5, 6.5, -10.0);
    let cam = ortho(eye, eye + DVec3::Z, DVec3::Y, h as f64);
    let img = render(&mut r, &cam, &params(w, h, Mode::Mip));
    let rays = cam.rays(w, h);
    let mut bad = vec![];
    for px in 0..w {
        let py = 2;
        let o = rays.ray(px as f64, py as f64).origin;
        let x = o.x.round() as usize;
        let max = if x == LINE_X { LINE_V as f64 } else { x as f64 };
        let a = t.opacity_at(max);
        let got = img.pixels[px + py * w][3] as f64;
        if (got - a).abs() > 1e-4 {
            bad.push(format!("column x = {} (ray origin x {}): α {got} expected {a}", x, o.x));
        }
    }
    assert!(bad.is_empty(), "rays on the box faces miss the volume:\n{}", bad.join("\n"));
}

/// MIP projects the maximum *data* value. With a negative rescale slope (value = −raw) the
/// largest value is the smallest raw one, so a volume storing −f with slope −1 must give the
/// same MIP as f stored directly. Tolerance: 1e-4 per channel.
#[test]
fn mip_respects_a_negative_rescale_slope() {
    let plain = Arc::new(mip_volume());
    let neg = {
        let VoxelData::F32(v) = plain.data() else { unreachable!() };
        Arc::new(
            Volume::new(plain.dims(), VoxelData::F32(v.iter().map(|x| -x).collect()), plain.geometry)
                .unwrap()
                .with_rescale(Rescale { slope: -1.0, intercept: 0.0 })
                .unwrap(),
        )
    };
    let t = mip_tf();
    let eye = DVec3::new(8.5, 6.5, -10.0);
    let cam = ortho(eye, eye + DVec3::Z, DVec3::Y, 12.0);
    let p = params(16, 12, Mode::Mip);
    let a = render(&mut renderer(&plain, &t), &cam, &p);
    let b = render(&mut renderer(&neg, &t), &cam, &p);
    let d = max_abs_diff(&a, &b);
    eprintln!("MIP under slope −1: max channel difference {d:.3e} (tol 1e-4)");
    assert!(d <= 1e-4, "MIP of value = −raw differs from MIP of the same values stored directly by {d}");
}

// ---------------------------------------------------------------------------------------------
// 8. Step-size invariance
// ---------------------------------------------------------------------------------------------

/// The CLI's Shepp–Logan look (a copy of `lumivol-cli`'s private `shepp_logan_tf`).
fn shepp_logan_tf() -> TransferFunction {
    tf(
        &[[0.0, 0.0, 0.0, 0.0], [0.2, 0.35, 0.45, 0.8], [0.3, 1.0, 0.75, 0.35], [1.0, 0.95, 0.93, 0.88]],
        &[[0.0, 0.0], [0.15, 0.0], [0.2, 0.01], [0.25, 0.02], [0.3, 0.4], [0.5, 0.05], [1.0, 0.08]],
    )
}

/// DVR of Shepp–Logan 48³ at steps 0.25 and 0.5: with the opacity correction the pictures
/// agree; what differs is sampling error, which shrinks with the step.
/// Tolerance: mean absolute difference < 0.01 per channel for both looks; max < 0.1 for the
/// smooth `mri-head` τ (measured: mean 3.2e-4 / max 1.5e-2 unshaded, 1.5e-3 / 7.7e-2 Phong).
/// The CLI's Shepp–Logan look has an opacity spike (0.02 → 0.4 → 0.05 over 0.25..0.5 data units)
/// that is a band a fraction of a voxel thick at the phantom's hard edges, which a 0.5-voxel step
/// under-samples (no pre-integration): max < 0.3 (measured 0.20, unshaded), and the max
/// difference must shrink when both steps halve (0.125 vs 0.25 measured 0.06).
/// Without the correction the 0.25 render would be about twice as opaque: mean ≫ 0.01.
#[test]
fn dvr_is_nearly_step_size_invariant() {
    let vol = Arc::new(phantom::shepp_logan(48).unwrap());
    // (name, τ, tolerance on the max difference)
    let tfs = [
        ("shepp-logan", shepp_logan_tf(), 0.3),
        ("mri-head", presets::preset("mri-head", &vol.histogram(256)).unwrap(), 0.1),
    ];
    let mut failures = vec![];
    for (name, t, tol_max) in tfs {
        let mut r = renderer(&vol, &t);
        for shading in [Shading::None, Shading::Phong] {
            let cam = orbit(30.0, 20.0, None, false, &vol, 1.0);
            let p = RenderParams { shading, width: 64, height: 64, ..RenderParams::default() };
            let fine = render(&mut r, &cam, &RenderParams { step: 0.125, ..p });
            let a = render(&mut r, &cam, &RenderParams { step: 0.25, ..p });
            let b = render(&mut r, &cam, &RenderParams { step: 0.5, ..p });
            let (mean, max) = (mean_abs_diff(&a, &b), max_abs_diff(&a, &b));
            let (mean_f, max_f) = (mean_abs_diff(&fine, &a), max_abs_diff(&fine, &a));
            eprintln!(
                "step invariance {name} {shading:?}: 0.25 vs 0.5 mean {mean:.2e} (tol 1e-2), max {max:.2e} \
                 (tol {tol_max}); 0.125 vs 0.25 mean {mean_f:.2e}, max {max_f:.2e}"
            );
            if !(mean < 0.01 && max < tol_max && max_f < max) {
                failures.push(format!(
                    "{name} {shading:?}: 0.25 vs 0.5 mean {mean}, max {max}; 0.125 vs 0.25 max {max_f}"
                ));
            }
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

// ---------------------------------------------------------------------------------------------
// 9. Orientation of the index axes
// ---------------------------------------------------------------------------------------------

/// A smooth, asymmetric field: two Gaussians and a ramp.
fn blob(x: f64, y: f64, z: f64) -> f32 {
    let g = |cx: f64, cy: f64, cz: f64, s: f64| {
        (-((x - cx).powi(2) + (y - cy).powi(2) + (z - cz).powi(2)) / (2.0 * s * s)).exp()
    };
    (0.9 * g(12.0, 20.0, 14.0, 6.0) + 0.6 * g(28.0, 10.0, 20.0, 4.0) + 0.1 * x / 40.0) as f32
}

fn blob_tf() -> TransferFunction {
    tf(
        &[[0.0, 0.1, 0.2, 0.9], [0.5, 0.9, 0.4, 0.1], [1.0, 1.0, 1.0, 0.8]],
        &[[0.0, 0.0], [0.2, 0.0], [0.5, 0.15], [1.0, 0.6]],
    )
}

/// The same world-space volume stored three ways: plain; with its x axis flipped (data reversed
/// along x, direction column x negated, origin at the other end); and turned 90° about z (data
/// transposed, direction columns (+y, −x, +z)). Renders from the same cameras agree in every
/// mode, with central-difference and precomputed gradients. Tolerance: 1e-4 per channel and 1e-3 world units of depth (the rays are mapped to index
/// space by different matrices, so sample positions differ by f32 rounding, ~1e-5 voxel).
#[test]
fn flipped_and_rotated_index_axes_render_the_same() {
    let (nx, ny, nz) = (40usize, 36usize, 32usize);
    let sp = [0.9, 1.1, 1.3];
    let origin = [3.0, -7.0, 12.0];
    let plain = Arc::new(volume_f32([nx, ny, nz], geometry(sp, origin, DMat3::IDENTITY), |x, y, z| {
        blob(x as f64, y as f64, z as f64)
    }));
    // x flipped: index i ↦ world origin + sp.x·(nx−1) − sp.x·i, the plain volume's index nx−1−i.
    let flipped = Arc::new(volume_f32(
        [nx, ny, nz],
        geometry(
            sp,
            [origin[0] + sp[0] * (nx - 1) as f64, origin[1], origin[2]],
            DMat3::from_cols(-DVec3::X, DVec3::Y, DVec3::Z),
        ),
        |x, y, z| blob((nx - 1 - x) as f64, y as f64, z as f64),
    ));
    // Rotated: new index (i, j, k) runs along world (+y, −x, +z) with spacing (sp.y, sp.x, sp.z):
    // world = o' + (−sp.x·j, sp.y·i, sp.z·k), the plain volume's index (nx−1−j, i, k) when
    // o' = origin + (sp.x·(nx−1), 0, 0).
    let rotated = Arc::new(volume_f32(
        [ny, nx, nz],
        geometry(
            [sp[1], sp[0], sp[2]],
            [origin[0] + sp[0] * (nx - 1) as f64, origin[1], origin[2]],
            DMat3::from_cols(DVec3::Y, -DVec3::X, DVec3::Z),
        ),
        |i, j, k| blob((nx - 1 - j) as f64, i as f64, k as f64),
    ));
    for v in [&flipped, &rotated] {
        let (a, b) = (plain.world_bounds(), v.world_bounds());
        assert!((a.0 - b.0).length() < 1e-9 && (a.1 - b.1).length() < 1e-9, "{a:?} vs {b:?}");
    }
    let t = blob_tf();
    let mut rp = renderer(&plain, &t);
    let cams = [
        orbit(30.0, 20.0, None, false, &plain, 1.0),
        orbit(-70.0, 10.0, None, false, &plain, 1.0),
        orbit(160.0, -35.0, None, true, &plain, 1.0),
    ];
    for (name, other) in [("x flipped", &flipped), ("rotated 90°", &rotated)] {
        let mut ro = renderer(other, &t);
        let (mut worst_c, mut worst_d) = (0f32, 0f32);
        for (cam, gradient) in cams.iter().flat_map(|c| [(c, Gradient::Central), (c, Gradient::Precomputed)])
        {
            for mode in MODES {
                let p = RenderParams {
                    mode,
                    gradient,
                    iso: 0.45,
                    width: 48,
                    height: 48,
                    ..RenderParams::default()
                };
                let a = render(&mut rp, cam, &p);
                let b = render(&mut ro, cam, &p);
                worst_c = worst_c.max(max_abs_diff(&a, &b));
                for i in 0..a.depth.len() {
                    let (da, db) = (a.depth[i], b.depth[i]);
                    assert_eq!(
                        da.is_finite(),
                        db.is_finite(),
                        "{name} {mode:?} pixel {i}: depth {da} vs {db}"
                    );
                    if da.is_finite() {
                        worst_d = worst_d.max((da - db).abs());
                    }
                }
            }
        }
        eprintln!("orientation {name}: max channel difference {worst_c:.2e} (tol 1e-4), max depth difference {worst_d:.2e} (tol 1e-3)");
        assert!(worst_c <= 1e-4, "{name}: colours differ by {worst_c}");
        assert!(worst_d <= 1e-3, "{name}: depths differ by {worst_d}");
    }
}

// ---------------------------------------------------------------------------------------------
// 10. Cancellation
// ---------------------------------------------------------------------------------------------

/// A `Counter` with its cancel flag set stops the frame with `CoreError::Cancelled`; without
/// it, the counter ends with every tile done.
#[test]
fn cancellation_returns_cancelled_and_progress_counts_tiles() {
    let vol = Arc::new(phantom::shepp_logan(32).unwrap());
    let mut r = renderer(&vol, &shepp_logan_tf());
    let cam = orbit(30.0, 20.0, None, false, &vol, 1.0);
    let p = RenderParams { width: 40, height: 40, ..RenderParams::default() };
    let counter = Counter::default();
    counter.cancel.store(true, Ordering::Relaxed);
    match r.render(&cam, &p, &counter) {
        Err(CoreError::Cancelled) => {}
        other => panic!("expected Err(Cancelled), got {:?}", other.map(|_| "an image")),
    }
    let counter = Counter::default();
    r.render(&cam, &p, &counter).unwrap();
    // 40×40 pixels in 16×16 tiles: 3×3 tiles.
    assert_eq!(counter.total.load(Ordering::Relaxed), 9);
    assert_eq!(counter.done.load(Ordering::Relaxed), 9);
}

// ---------------------------------------------------------------------------------------------
// 11. Bad parameters
// ---------------------------------------------------------------------------------------------

/// Parameters out of their domain give `Err`, never a panic.
#[test]
fn bad_parameters_are_errors() {
    let vol = Arc::new(phantom::shepp_logan(16).unwrap());
    let cam = orbit(30.0, 20.0, None, false, &vol, 1.0);
    let good = RenderParams { width: 8, height: 8, ..RenderParams::default() };

    // Before set_transfer_function.
    let mut r = CpuRenderer::new(vol.clone()).unwrap();
    assert!(matches!(r.render(&cam, &good, &NoProgress), Err(CoreError::InvalidParameter(_))));

    r.set_transfer_function(&shepp_logan_tf()).unwrap();
    r.render(&cam, &good, &NoProgress).unwrap();
    let bad = [
        ("step 0", RenderParams { step: 0.0, ..good }),
        ("step −1", RenderParams { step: -1.0, ..good }),
        ("step NaN", RenderParams { step: f64::NAN, ..good }),
        ("step ∞", RenderParams { step: f64::INFINITY, ..good }),
        ("size 0x0", RenderParams { width: 0, height: 0, ..good }),
        ("size 0x8", RenderParams { width: 0, ..good }),
        ("size 100000x8", RenderParams { width: 100_000, ..good }),
        ("iso NaN", RenderParams { iso: f64::NAN, mode: Mode::Iso, ..good }),
        ("iso ∞", RenderParams { iso: f64::INFINITY, mode: Mode::Iso, ..good }),
        ("ERT NaN", RenderParams { ert_threshold: f32::NAN, ..good }),
        ("ERT 2", RenderParams { ert_threshold: 2.0, ..good }),
        ("light 0", RenderParams { light: Light::Directional { direction: DVec3::ZERO }, ..good }),
        ("light NaN", RenderParams { light: Light::Directional { direction: DVec3::NAN }, ..good }),
    ];
    for (what, p) in bad {
        match r.render(&cam, &p, &NoProgress) {
            Err(CoreError::InvalidParameter(_)) => {}
            Err(e) => panic!("{what}: expected InvalidParameter, got {e}"),
            Ok(_) => panic!("{what}: rendered instead of failing"),
        }
    }

    // Bad transfer functions.
    assert!(r.set_transfer_function(&tf(&[], &[])).is_err(), "no opacity points");
    assert!(r.set_transfer_function(&tf(&[], &[[f64::NAN, 0.5]])).is_err(), "NaN x");
    assert!(r.set_transfer_function(&tf(&[[0.0, 2.0, 0.0, 0.0]], &[[0.0, 0.5]])).is_err(), "colour > 1");
    // The renderer still works with the τ it had.
    r.render(&cam, &good, &NoProgress).unwrap();

    // Volumes that cannot be ray-cast.
    for dims in [[1, 16, 16], [16, 1, 16], [16, 16, 1], [1, 1, 1]] {
        let n = dims.iter().product();
        let v = Volume::new(dims, VoxelData::F32(vec![1.0; n].into()), Geometry::default()).unwrap();
        assert!(
            matches!(CpuRenderer::new(Arc::new(v)), Err(CoreError::InvalidVolume(_))),
            "{dims:?} accepted"
        );
    }
    // The smallest one that can.
    let v = Arc::new(volume_f32([2, 2, 2], Geometry::default(), |x, y, z| (x + y + z) as f32));
    let mut r = renderer(&v, &tf(&[], &[[0.0, 0.0], [3.0, 0.5]]));
    for mode in MODES {
        let img = render(
            &mut r,
            &orbit(30.0, 20.0, None, false, &v, 1.0),
            &RenderParams { mode, iso: 1.5, ..good },
        );
        assert!(img.pixels.iter().all(|p| p.iter().all(|c| c.is_finite())));
    }
}

/// A degenerate camera (NaN eye, zero field of view, eye at the centre) must not panic; it may
/// fail or draw the background, and must not produce NaN pixels.
#[test]
fn degenerate_cameras_do_not_panic() {
    let vol = Arc::new(phantom::shepp_logan(16).unwrap());
    let mut r = renderer(&vol, &shepp_logan_tf());
    let c = vol.world_center();
    let good = orbit(30.0, 20.0, None, false, &vol, 1.0);
    let cams = [
        Camera { eye: DVec3::NAN, ..good },
        Camera { fov_y_deg: 0.0, ..good },
        Camera { fov_y_deg: f64::NAN, ..good },
        Camera { eye: c, center: c, ..good },
        Camera { up: good.center - good.eye, ..good },
        Camera { projection: Projection::Orthographic { height: 0.0 }, ..good },
    ];
    let p = RenderParams { width: 8, height: 8, ..RenderParams::default() };
    for (i, cam) in cams.iter().enumerate() {
        for mode in MODES {
            if let Ok(img) = r.render(cam, &RenderParams { mode, ..p }, &NoProgress) {
                assert!(
                    img.pixels.iter().all(|px| px.iter().all(|v| v.is_finite())),
                    "camera {i} {mode:?}: NaN pixels"
                );
            }
        }
    }
}
