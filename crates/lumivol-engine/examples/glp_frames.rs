//! The three frames `bench/compare_glp.py` sets beside VTK's volumetric shadows, each
//! measured in one session as a front end meets them (no figure derived from another):
//!
//! * first frame: from an empty session over the loaded volume to the first picture, everything
//!   included (brick grid, normals, τ tables, LAO, the light volume, the frame), as VTK's first
//!   `Render()` includes its setup;
//! * camera frame: the camera turned by ±0.01° (what `vtk_render.py` does between frames);
//! * light change: the light turned about z by a further 0.5° each time (`vtk_render.py --vary
//!   light` turns it by 0.5° and back): the light volume again and a frame, LAO kept (the
//!   counters say so).
//!
//! `cargo run --release -p lumivol-engine --example glp_frames -- VOLUME --tf FILE
//! [--size 512x512] [--light 1,-1,1] [--scatter 8] [--frames 3] [--backend cpu] [--out PNG]`
//!
//! The view is `lumivol render VOLUME --tf FILE --shading glp --glp-light dir:X,Y,Z
//! --glp-scatter-radius R`'s (the same defaults; the picture is byte-identical to that
//! command's). Prints one JSON line, times in ms.

use lumivol_core::camera::{Camera, Orbit};
use lumivol_core::illum::glp::{GlpLight, GlpScattering};
use lumivol_core::progress::NoProgress;
use lumivol_core::render::{RenderParams, Shading};
use lumivol_core::TransferFunction;
use lumivol_engine::{BackendRequest, IllumParams, Session, SessionOptions, View};
use std::path::PathBuf;
use std::sync::Arc;
use std::time::Instant;

type Res<T> = Result<T, Box<dyn std::error::Error>>;

fn triple(s: &str) -> Res<[f64; 3]> {
    let v: Vec<f64> = s.split(',').map(str::parse).collect::<Result<_, _>>()?;
    v.try_into().map_err(|_| format!("{s:?}: three numbers").into())
}

fn ms(t: Instant) -> f64 {
    t.elapsed().as_secs_f64() * 1e3
}

fn main() -> Res<()> {
    let (mut input, mut tf, mut size, mut light) = (None, None, (512, 512), [1.0, -1.0, 1.0]);
    let (mut scatter, mut frames, mut backend, mut out) = (8.0, 3, BackendRequest::Cpu, None);
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        let mut val = || args.next().ok_or(format!("{a} needs a value"));
        match a.as_str() {
            "--tf" => tf = Some(PathBuf::from(val()?)),
            "--size" => {
                let v = val()?;
                let (w, h) = v.split_once('x').ok_or("--size WxH")?;
                size = (w.parse()?, h.parse()?);
            }
            "--light" => light = triple(&val()?)?,
            "--scatter" => scatter = val()?.parse()?,
            "--frames" => frames = val()?.parse()?,
            "--backend" => backend = val()?.parse()?,
            "--out" => out = Some(PathBuf::from(val()?)),
            _ => input = Some(PathBuf::from(a)),
        }
    }
    let input = input.ok_or("give a volume file")?;
    let tf = TransferFunction::from_json_str(&std::fs::read_to_string(tf.ok_or("give --tf FILE")?)?)?;

    let t = Instant::now();
    let vol = Arc::new(lumivol_io::load(&input, &Default::default())?);
    let load_ms = ms(t);

    // lumivol render's flags: --glp-light dir:X,Y,Z --glp-scatter-radius R, one scattering
    // sample per light voxel (flags::glp).
    let mut illum = IllumParams::default();
    illum.glp.lights = vec![GlpLight::directional(light)];
    if scatter > 0.0 {
        illum.glp.scattering = Some(GlpScattering { radius: scatter, ..GlpScattering::default() });
        let h = illum.glp.light_voxel_length(vol.dims(), vol.geometry.spacing.to_array())?;
        if let Some(s) = illum.glp.scattering.as_mut() {
            s.samples = s.samples_per_light_voxel(h);
        }
    }
    let (lo, hi) = vol.world_bounds();
    let orbit = |azimuth: f64| {
        let o = Orbit { azimuth, ..Orbit::default() };
        Camera::orbit(&o, vol.world_center(), (hi - lo).length() * 0.5, size.0 as f64 / size.1 as f64)
    };
    let mut view = View {
        tf,
        camera: orbit(30.0),
        params: RenderParams {
            width: size.0,
            height: size.1,
            shading: Shading::Glp,
            ..RenderParams::default()
        },
        illum,
        lod: None,
    };

    let options = SessionOptions { backend, ..SessionOptions::default() };
    let t = Instant::now();
    let mut session = Session::with_volume(options, vol.clone())?;
    let image = session.render(&view, &NoProgress)?;
    let first_ms = ms(t);
    if let Some(p) = &out {
        lumivol_io::png::write_image(p, &image)?;
    }
    let after_first = session.counters();

    let mut camera_ms = vec![];
    for i in 0..frames {
        view.camera = orbit(if i % 2 == 0 { 30.01 } else { 30.0 });
        let t = Instant::now();
        session.render(&view, &NoProgress)?;
        camera_ms.push(ms(t));
    }
    view.camera = orbit(30.0);
    let mut light_ms = vec![];
    for i in 0..frames {
        // A new direction each time (0.5°, 1°, …): a direction seen before would be cached.
        let deg = 0.5 * (i + 1) as f64;
        let (c, s) = (deg.to_radians().cos(), deg.to_radians().sin());
        let [x, y, z] = light;
        view.illum.glp.lights = vec![GlpLight::directional([c * x - s * y, s * x + c * y, z])];
        let t = Instant::now();
        session.render(&view, &NoProgress)?;
        light_ms.push(ms(t));
    }
    let end = session.counters();
    let min = |v: &[f64]| v.iter().copied().fold(f64::INFINITY, f64::min);
    println!(
        "{}",
        serde_json::json!({
            "tool": "lumivol-engine glp_frames",
            "input": vol.name,
            "size": [size.0, size.1],
            "light": light,
            "scatter_radius": scatter,
            "renderer": session.renderer_name(),
            "load_ms": load_ms,
            "first_ms": first_ms,
            "camera_ms": camera_ms,
            "camera_min_ms": min(&camera_ms),
            "light_ms": light_ms,
            "light_min_ms": min(&light_ms),
            // Passes run after the first frame: light volumes (one per light change, a
            // direction seen before is cached), LAO volumes (none: LAO is kept).
            "light_volumes_after_first": end.glp_light - after_first.glp_light,
            "lao_volumes_after_first": end.lao - after_first.lao,
            "out": out.map(|p| p.display().to_string()),
        })
    );
    Ok(())
}
