//! The ground truth: a Monte Carlo estimate of the light transport that the fast illumination
//! techniques approximate, written plainly and independently of them, so that their error can
//! be measured (issue "Ground truth and the benchmark suite").
//!
//! Along each view ray the volume is composited front to back exactly as in DVR
//! (TECHNIQUES.md §0: `C += (1−A)·α·L, A += (1−A)·α`, opacity corrected for the step), but the
//! colour of a sample is its τ colour times the light that reaches it:
//!
//! ```text
//! L(x) = c(x) · ( w · I_amb(x) + Σ_lights I_0 · T(x → light) )
//! I_amb(x) = I_bias + (1/4π) ∫_{S²} ∫_a^{R_Ω} (1 + c_E(s)) / (R_Ω − a) · T(x + a·ω → x + s·ω) ds dω
//! T(p → q) = exp(−∫_p^q σ(u) du),   σ = −ln(1 − α_ref) per reference length
//! ```
//!
//! `I_amb` is the continuous integral local ambient occlusion discretises (Hernell 2007,
//! TECHNIQUES.md §3) over *all* directions instead of K; `T(x → light)` is the exact shadow of
//! global light propagation (Hernell 2008, §5) instead of chained segments. Both are estimated
//! per view sample from `spp` random pairs (ω uniform on the sphere, s uniform on [a, R_Ω]);
//! transmittances are integrated with a fine midpoint rule (step [`ReferenceParams::quad_step`]).
//! Ambient rays read the data clamped into the volume's box (material cut by the box continues
//! beyond it, the LAO pass's convention); shadow rays end at the box (the light is outside).
//! Random numbers are seeded per pixel (SplitMix64 of the seed and the pixel index), so the
//! picture is the same for any thread count, and the error falls like 1/√spp.

use crate::sample::Sampler;
use glam::{DMat3, DVec3};
use lumivol_core::camera::Camera;
use lumivol_core::progress::Progress;
use lumivol_core::render::{Image, RenderParams};
use lumivol_core::tf::TfLut;
use lumivol_core::{correct_opacity, with_voxels, CoreError, Result, Volume, Voxel};
use rayon::prelude::*;

/// What the reference integrates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReferenceParams {
    /// Monte Carlo samples per view-ray sample.
    pub spp: u32,
    /// Seed of the per-pixel random streams.
    pub seed: u64,
    /// `R_Ω` in reference lengths (voxels of the smallest spacing); 0 turns ambient light off.
    pub radius: f64,
    /// `a`, the start offset, in reference lengths.
    pub offset: f64,
    /// `I_bias`.
    pub bias: f64,
    /// Use τ's emission `c_E` in the ambient integral.
    pub emission: bool,
    /// Directional lights: (unit direction toward the light, intensity I_0).
    pub lights: [Option<(DVec3, f64)>; 2],
    /// Step of the transmittance quadrature, in reference lengths.
    pub quad_step: f64,
    /// `w`, the weight of the ambient term (1): "global + ambient" shading weighs its ambient
    /// light by the material's `k_a`, which this matches.
    pub ambient_weight: f64,
}

impl Default for ReferenceParams {
    fn default() -> Self {
        ReferenceParams {
            spp: 16,
            seed: 1,
            radius: 16.0,
            offset: 1.0,
            bias: 0.0,
            emission: true,
            lights: [None, None],
            quad_step: 0.25,
            ambient_weight: 1.0,
        }
    }
}

/// SplitMix64's output function: a bijective 64-bit mix.
fn mix(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// SplitMix64 (Steele, Lea, Flood 2014): a tiny, well-mixed generator, one stream per pixel.
struct Rng(u64);

impl Rng {
    /// Stream `stream` of `seed`: the start state is a hash of both, so that the streams of
    /// neighbouring pixels do not overlap (starting at `seed ^ stream·γ` would make pixel
    /// p + 2's stream pixel p's shifted by two draws).
    fn new(seed: u64, stream: u64) -> Rng {
        Rng(mix(mix(seed) ^ stream.wrapping_mul(0xD6E8_FEB8_6659_FD93)))
    }
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        mix(self.0)
    }
    /// Uniform in [0, 1).
    fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }
    /// Uniform on the unit sphere.
    fn sphere(&mut self) -> DVec3 {
        let z = 1.0 - 2.0 * self.uniform();
        let phi = std::f64::consts::TAU * self.uniform();
        let r = (1.0 - z * z).max(0.0).sqrt();
        DVec3::new(r * phi.cos(), r * phi.sin(), z)
    }
}

/// The medium as the reference sees it: extinction and emission at a world point.
struct Medium<'a, T> {
    s: Sampler<'a, T>,
    lut: &'a TfLut,
    w2i: DMat3,
    origin: DVec3,
    max: DVec3,
    /// World length of one reference length.
    unit: f64,
}

impl<T: Voxel> Medium<'_, T> {
    /// τ's table entry at world point `w`, or `None` outside the volume's box.
    fn entry(&self, w: DVec3) -> Option<usize> {
        let p = self.w2i * (w - self.origin);
        if p.min_element() < 0.0 || (p - self.max).max_element() > 0.0 {
            return None;
        }
        Some(self.lut.index(self.s.trilinear(p.as_vec3().to_array())))
    }
    /// τ's table entry at world point `w` clamped into the volume's box (the data continue
    /// beyond it, as the LAO pass and a GPU texture's clamp-to-edge read them).
    fn entry_clamped(&self, w: DVec3) -> usize {
        let p = (self.w2i * (w - self.origin)).clamp(DVec3::ZERO, self.max);
        self.lut.index(self.s.trilinear(p.as_vec3().to_array()))
    }
    /// Extinction σ per reference length of table entry `i`.
    fn sigma_of(&self, i: usize) -> f64 {
        let a = self.lut.rgba[i][3] as f64;
        if a >= 1.0 {
            1e3
        } else {
            -(1.0 - a).ln()
        }
    }
    /// Transmittance along `from + t·dir`, t ∈ [t0, t1] in reference lengths (midpoint rule);
    /// `clamped`: the data continue beyond the box, else it is empty outside.
    fn transmittance(&self, from: DVec3, dir: DVec3, t0: f64, t1: f64, h: f64, clamped: bool) -> f64 {
        if t1 <= t0 {
            return 1.0;
        }
        let n = ((t1 - t0) / h).ceil().max(1.0) as usize;
        let dt = (t1 - t0) / n as f64;
        let tau: f64 = (0..n)
            .map(|i| {
                let w = from + dir * ((t0 + (i as f64 + 0.5) * dt) * self.unit);
                let e = if clamped { Some(self.entry_clamped(w)) } else { self.entry(w) };
                e.map_or(0.0, |e| self.sigma_of(e))
            })
            .sum();
        (-tau * dt).exp()
    }
    /// Distance (reference lengths) from `w` along `dir` to the volume's box.
    fn exit_distance(&self, w: DVec3, dir: DVec3) -> f64 {
        let p = self.w2i * (w - self.origin);
        let d = self.w2i * dir;
        let mut t = f64::INFINITY;
        for a in 0..3 {
            if d[a] > 0.0 {
                t = t.min((self.max[a] - p[a]) / d[a]);
            } else if d[a] < 0.0 {
                t = t.min(-p[a] / d[a]);
            }
        }
        (t.max(0.0) / self.unit).min(1e6)
    }
}

/// Renders the reference picture: DVR compositing with [`ReferenceParams`]' light transport.
/// `params` gives the image size, step, background and early-termination threshold (mode
/// and shading are ignored: this is DVR lit by the integral above).
pub fn render(
    vol: &Volume,
    lut: &TfLut,
    camera: &Camera,
    params: &RenderParams,
    rp: &ReferenceParams,
    progress: &dyn Progress,
) -> Result<Image> {
    params.validate()?;
    let finite = rp.quad_step.is_finite() && rp.radius.is_finite() && rp.offset.is_finite();
    if !(rp.ambient_weight.is_finite() && rp.ambient_weight >= 0.0) {
        return Err(CoreError::InvalidParameter(format!(
            "reference: ambient weight {} must be finite and ≥ 0",
            rp.ambient_weight
        )));
    }
    if rp.spp == 0
        || !finite
        || rp.quad_step <= 0.0
        || rp.radius < 0.0
        || rp.offset < 0.0
        || rp.offset > rp.radius
    {
        return Err(CoreError::InvalidParameter(format!(
            "reference: spp {} must be ≥ 1, quadrature step {} > 0, 0 ≤ offset {} ≤ radius {}",
            rp.spp, rp.quad_step, rp.offset, rp.radius
        )));
    }
    with_voxels!(vol.data(), v => render_typed(v, vol, lut, camera, params, rp, progress))
}

/// Progressive refinement of [`render`]: `passes` independent estimates of `rp.spp` samples
/// each (seeds `rp.seed`, `rp.seed + 1`, …), averaged as they come. The picture is linear in
/// the incident light and a pass's opacity does not depend on its samples, so after `k` passes
/// the running mean is an estimate at `k·spp` samples per view sample, its error falling like
/// `1/√(k·spp)`. `on_pass(k, &mean)` sees the mean after every pass (to show or save it) and
/// returns whether to go on; cancellation is checked within passes. Returns the last mean.
/// Errors: those of [`render`], and `passes = 0`.
#[allow(clippy::too_many_arguments)]
pub fn render_progressive(
    vol: &Volume,
    lut: &TfLut,
    camera: &Camera,
    params: &RenderParams,
    rp: &ReferenceParams,
    passes: u32,
    progress: &dyn Progress,
    mut on_pass: impl FnMut(u32, &Image) -> bool,
) -> Result<Image> {
    if passes == 0 {
        return Err(CoreError::InvalidParameter("reference: passes must be ≥ 1".into()));
    }
    let mut sum: Option<(Image, Vec<[f64; 4]>)> = None;
    for k in 1..=passes {
        let pass = ReferenceParams { seed: rp.seed.wrapping_add(u64::from(k - 1)), ..*rp };
        let img = render(vol, lut, camera, params, &pass, progress)?;
        let (mean, acc) = sum.get_or_insert_with(|| (img.clone(), vec![[0.0; 4]; img.pixels.len()]));
        for ((a, p), m) in acc.iter_mut().zip(&img.pixels).zip(mean.pixels.iter_mut()) {
            for c in 0..4 {
                a[c] += p[c] as f64;
                m[c] = (a[c] / k as f64) as f32;
            }
        }
        if !on_pass(k, mean) {
            break;
        }
    }
    sum.map(|(mean, _)| mean).ok_or_else(|| CoreError::InvalidParameter("reference: no pass ran".into()))
}

fn render_typed<T: Voxel>(
    data: &[T],
    vol: &Volume,
    lut: &TfLut,
    camera: &Camera,
    p: &RenderParams,
    rp: &ReferenceParams,
    progress: &dyn Progress,
) -> Result<Image> {
    let s = Sampler::new(data, vol.dims())
        .ok_or_else(|| CoreError::InvalidVolume("volume too small to sample".into()))?;
    let geo = &vol.geometry;
    let d = vol.dims();
    let m = Medium {
        s,
        lut,
        w2i: geo.index_to_world_linear().inverse(),
        origin: geo.origin,
        max: DVec3::new((d[0] - 1) as f64, (d[1] - 1) as f64, (d[2] - 1) as f64),
        unit: geo.spacing.min_element(),
    };
    let (w, h) = (p.width, p.height);
    let rays = camera.rays(w, h);
    let dt = p.step; // reference lengths
    let bg = p.background;
    progress.start("reference", h as u64);
    let rows: Vec<Vec<([f32; 4], f32)>> = (0..h)
        .into_par_iter()
        .map(|y| {
            if progress.cancelled() {
                return Err(CoreError::Cancelled);
            }
            let row = (0..w)
                .map(|x| {
                    let mut rng = Rng::new(rp.seed, (x + y * w) as u64);
                    let ray = rays.ray(x as f64, y as f64);
                    let (c, depth) = trace(&m, ray.origin, ray.dir, dt, p.ert_threshold as f64, rp, &mut rng);
                    let a = 1.0 - c[3];
                    let px = [
                        (c[0] + a * (bg[0] * bg[3]) as f64) as f32,
                        (c[1] + a * (bg[1] * bg[3]) as f64) as f32,
                        (c[2] + a * (bg[2] * bg[3]) as f64) as f32,
                        (c[3] + a * bg[3] as f64) as f32,
                    ];
                    (px, depth)
                })
                .collect();
            progress.advance(1);
            Ok(row)
        })
        .collect::<Result<_>>()?;
    progress.finish();
    let (pixels, depth) = rows.into_iter().flatten().unzip();
    Ok(Image { width: w, height: h, pixels, depth })
}

/// One view ray: composite front to back, lighting every visible sample by Monte Carlo.
fn trace<T: Voxel>(
    m: &Medium<T>,
    origin: DVec3,
    dir: DVec3,
    dt: f64,
    ert: f64,
    rp: &ReferenceParams,
    rng: &mut Rng,
) -> ([f64; 4], f32) {
    let mut acc = [0f64; 4];
    let mut depth = f32::INFINITY;
    // Step 1: where the view ray crosses the volume's box.
    let (mut t0, mut t1) = (0f64, f64::INFINITY);
    let o = m.w2i * (origin - m.origin);
    let di = m.w2i * dir;
    for a in 0..3 {
        if di[a] == 0.0 {
            if o[a] < 0.0 || o[a] > m.max[a] {
                return (acc, depth);
            }
            continue;
        }
        let (u, v) = ((0.0 - o[a]) / di[a], (m.max[a] - o[a]) / di[a]);
        t0 = t0.max(u.min(v));
        t1 = t1.min(u.max(v));
    }
    if t1 <= t0 {
        return (acc, depth);
    }
    let step = dt * m.unit;
    let n_full = ((t1 - t0) / step).floor() as usize;
    for k in 0..=n_full {
        let t = t0 + k as f64 * step;
        let seg = if k < n_full { step } else { t1 - t };
        if seg <= step * 1e-6 {
            break;
        }
        let x = origin + dir * t;
        let Some(i) = m.entry(x) else { continue };
        let e = m.lut.rgba[i];
        // Step 2: the sample's opacity over its segment.
        let alpha = correct_opacity(e[3], (seg / m.unit) as f32) as f64;
        if alpha <= 0.0 {
            continue;
        }
        if depth.is_infinite() {
            depth = t as f32;
        }
        // Step 3: the light that reaches it.
        let light = incident(m, x, rp, rng);
        // Step 4: composite.
        let wgt = (1.0 - acc[3]) * alpha;
        for c in 0..3 {
            acc[c] += wgt * e[c] as f64 * light;
        }
        acc[3] += wgt;
        if acc[3] >= ert {
            break;
        }
    }
    (acc, depth)
}

/// The Monte Carlo estimate of `w·I_amb(x) + Σ I_0·T(x → light)`.
fn incident<T: Voxel>(m: &Medium<T>, x: DVec3, rp: &ReferenceParams, rng: &mut Rng) -> f64 {
    let h = rp.quad_step;
    let mut total = 0.0;
    // Direct light: exact shadow rays (deterministic, no sampling needed).
    for (l, i0) in rp.lights.iter().flatten() {
        total += i0 * m.transmittance(x, *l, 0.0, m.exit_distance(x, *l), h, false);
    }
    // Ambient light: ω uniform on the sphere, s uniform on [a, R].
    let len = rp.radius - rp.offset;
    if len > 0.0 {
        let mut sum = 0.0;
        for _ in 0..rp.spp {
            let omega = rng.sphere();
            let s = rp.offset + len * rng.uniform();
            let emit = if rp.emission {
                m.lut.emission[m.entry_clamped(x + omega * (s * m.unit))] as f64
            } else {
                0.0
            };
            sum += (1.0 + emit) * m.transmittance(x, omega, rp.offset, s, h, true);
        }
        total += rp.ambient_weight * (rp.bias + sum / rp.spp as f64);
    } else {
        total += rp.ambient_weight * rp.bias;
    }
    total
}
