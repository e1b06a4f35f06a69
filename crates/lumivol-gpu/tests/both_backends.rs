//! Known answers written once and run against every backend through the one `Renderer`
//! interface (ripgrep's pattern of integration tests shared by back ends).

mod common;

use glam::DVec3;
use lumivol_core::camera::{Camera, Projection};
use lumivol_core::progress::NoProgress;
use lumivol_core::render::{Mode, RenderParams, Renderer, Shading};
use lumivol_core::tf::{TfSpace, TransferFunction};
use lumivol_core::{Geometry, Volume, VoxelData};
use lumivol_cpu::CpuRenderer;
use std::sync::Arc;

/// Runs `$body` with `$r: &mut dyn Renderer` bound to the CPU renderer, then to the GPU one
/// (skipped loudly without an adapter, failing under CI).
macro_rules! on_every_backend {
    ($name:ident, $vol:expr, |$r:ident| $body:block) => {
        #[test]
        fn $name() {
            let vol: Arc<Volume> = Arc::new($vol);
            let mut cpu = CpuRenderer::new(vol.clone()).unwrap();
            {
                let $r: &mut dyn Renderer = &mut cpu;
                $body
            }
            if let Some(mut gpu) = common::gpu_renderer(&vol, stringify!($name)) {
                let $r: &mut dyn Renderer = &mut gpu;
                $body
            }
        }
    };
}

fn constant_tf(alpha: f64, c: f64) -> TransferFunction {
    TransferFunction {
        name: "constant".into(),
        space: TfSpace::Value,
        color: vec![[0.0, c, c, c], [255.0, c, c, c]],
        opacity: vec![[0.0, alpha], [255.0, alpha]],
        emission: vec![],
    }
}

/// Orthographic, looking down −z at a 16×16×(L+1) slab from above.
fn top_camera() -> Camera {
    Camera {
        eye: DVec3::new(7.5, 7.5, 100.0),
        center: DVec3::new(7.5, 7.5, 0.0),
        up: DVec3::Y,
        fov_y_deg: 30.0,
        projection: Projection::Orthographic { height: 8.0 },
    }
}

fn slab(l: usize) -> Volume {
    Volume::new([16, 16, l + 1], VoxelData::U8(vec![100; 16 * 16 * (l + 1)].into()), Geometry::default())
        .unwrap()
}

on_every_backend!(homogeneous_slab_matches_beer_lambert, slab(10), |r| {
    // α = 1 − (1 − α_ref)^L through L = 10 voxels, colour c·α, for steps that do and do not
    // divide L; tolerance 1e-4 (the CPU measures 4e-7, the GPU's f32 sampling 1e-6).
    r.set_transfer_function(&constant_tf(0.1, 0.6)).unwrap();
    for step in [0.25, 0.5, 0.7, 1.0, 2.0] {
        let p = RenderParams {
            width: 8,
            height: 8,
            step,
            shading: Shading::None,
            ert_threshold: 1.0,
            background: [0.0; 4],
            ..Default::default()
        };
        let img = r.render(&top_camera(), &p, &NoProgress).unwrap();
        let want = 1.0 - 0.9f64.powi(10);
        for px in &img.pixels {
            assert!((px[3] as f64 - want).abs() < 1e-4, "{}: step {step}: α {} vs {want}", r.name(), px[3]);
            assert!((px[0] as f64 - 0.6 * want).abs() < 1e-4, "{}: step {step}: colour {}", r.name(), px[0]);
        }
    }
});

on_every_backend!(
    an_empty_volume_is_the_background_in_every_mode,
    Volume::new([8, 8, 8], VoxelData::U8(vec![0; 512].into()), Geometry::default()).unwrap(),
    |r| {
        let mut tf = constant_tf(0.0, 1.0);
        tf.opacity = vec![[0.0, 0.0], [255.0, 0.0]];
        r.set_transfer_function(&tf).unwrap();
        for mode in [Mode::Dvr, Mode::Iso, Mode::Mip] {
            let p = RenderParams {
                width: 6,
                height: 6,
                mode,
                iso: 50.0,
                background: [0.2, 0.3, 0.4, 1.0],
                ..Default::default()
            };
            let img = r.render(&top_camera(), &p, &NoProgress).unwrap();
            assert!(img.pixels.iter().all(|px| *px == [0.2, 0.3, 0.4, 1.0]), "{}: {mode:?}", r.name());
        }
    }
);

/// f = R − |x − c| in voxels on a 48³ grid: the isosurface f = 0 is a sphere of radius R.
fn sphere() -> Volume {
    let n = 48;
    let c = DVec3::splat(23.5);
    let data: Vec<f32> = (0..n * n * n)
        .map(|i| {
            let p = DVec3::new((i % n) as f64, ((i / n) % n) as f64, (i / (n * n)) as f64);
            (15.0 - (p - c).length()) as f32
        })
        .collect();
    Volume::new([n; 3], VoxelData::F32(data.into()), Geometry::default()).unwrap()
}

on_every_backend!(isosurface_hits_lie_on_the_analytic_sphere, sphere(), |r| {
    r.set_transfer_function(&TransferFunction::from_json_str(r#"{"opacity":[[-40,1],[40,1]]}"#).unwrap())
        .unwrap();
    let cam = Camera {
        eye: DVec3::new(23.5, -80.0, 40.0),
        center: DVec3::splat(23.5),
        up: DVec3::Z,
        fov_y_deg: 30.0,
        projection: Projection::Perspective,
    };
    let p =
        RenderParams { width: 32, height: 32, mode: Mode::Iso, iso: 0.0, step: 0.5, ..Default::default() };
    let img = r.render(&cam, &p, &NoProgress).unwrap();
    let rays = cam.rays(32, 32);
    let mut hits = 0;
    for (i, d) in img.depth.iter().enumerate() {
        if d.is_finite() {
            let ray = rays.ray((i % 32) as f64, (i / 32) as f64);
            let hit = ray.origin + ray.dir * *d as f64;
            // Within 0.1 voxel of the sphere.
            let err = ((hit - DVec3::splat(23.5)).length() - 15.0).abs();
            assert!(err < 0.1, "{}: pixel {i} hit {err} voxels off the sphere", r.name());
            hits += 1;
        }
    }
    assert!(hits > 100, "{}: only {hits} hits", r.name());
});
