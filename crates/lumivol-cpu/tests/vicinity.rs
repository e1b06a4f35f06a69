//! Tests of vicinity shading (Stewart 2003; TECHNIQUES.md §1): the digital lines cover the grid
//! once per direction, the stack sweeps find the same occluders as a brute-force march, the
//! pair pass agrees with the single-direction sweeps, known answers for simple shapes (a
//! plateau, a concave corner and a convex edge, an isolated voxel), and isosurface rendering
//! with one vicinity volume for every iso-value.
//!
//! Every test states its tolerance next to the assertion and prints what it measured
//! (`cargo test -p lumivol-cpu --test vicinity -- --nocapture`).

use glam::{DMat3, DVec3};
use lumivol_core::camera::{Camera, Orbit};
use lumivol_core::illum::vicinity::{irradiance, DigitalLines, VicinityParams, DEPENDS};
use lumivol_core::illum::Depends;
use lumivol_core::phantom;
use lumivol_core::presets;
use lumivol_core::progress::{Counter, NoProgress};
use lumivol_core::render::{Image, Mode, RenderParams, Renderer, Shading};
use lumivol_core::{CoreError, Geometry, Rescale, Volume, VoxelData};
use lumivol_cpu::illum::vicinity::{self, sweep_line, sweep_pair, Entry, PairEntry};
use lumivol_cpu::illum::IllumCache;
use lumivol_cpu::CpuRenderer;
use std::sync::atomic::Ordering;
use std::sync::Arc;

// ---------------------------------------------------------------------------------------------
// Helpers
// ---------------------------------------------------------------------------------------------

/// A deterministic pseudo-random generator (64-bit LCG, high bits).
struct Lcg(u64);

impl Lcg {
    fn next(&mut self) -> u32 {
        self.0 = self.0.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (self.0 >> 33) as u32
    }
}

fn build<T: Copy>(dims: [usize; 3], f: impl Fn(usize, usize, usize) -> T) -> Vec<T> {
    let mut v = Vec::with_capacity(dims.iter().product());
    for z in 0..dims[2] {
        for y in 0..dims[1] {
            for x in 0..dims[0] {
                v.push(f(x, y, z));
            }
        }
    }
    v
}

fn u8_volume(dims: [usize; 3], f: impl Fn(usize, usize, usize) -> u8) -> Volume {
    Volume::new(dims, VoxelData::U8(build(dims, f).into()), Geometry::default()).unwrap()
}

fn random_u8(dims: [usize; 3], levels: u32, seed: u64) -> Volume {
    let mut r = Lcg(seed);
    let v: Vec<u8> = (0..dims.iter().product::<usize>()).map(|_| (r.next() % levels) as u8).collect();
    Volume::new(dims, VoxelData::U8(v.into()), Geometry::default()).unwrap()
}

fn idx(dims: [usize; 3], v: [usize; 3]) -> usize {
    v[0] + dims[0] * (v[1] + dims[1] * v[2])
}

/// Directions that exercise every kind of line: the axes both ways, diagonals, shallow and
/// steep slopes, and the first pairs of the 312 set.
fn test_directions() -> Vec<[f64; 3]> {
    let mut d = vec![
        [1.0, 0.0, 0.0],
        [-1.0, 0.0, 0.0],
        [0.0, 1.0, 0.0],
        [0.0, 0.0, -1.0],
        [1.0, 1.0, 1.0],
        [-1.0, 2.0, 0.5],
        [0.05, -0.02, 1.0],
        [0.3, -0.9, -0.31],
        [-0.7, -0.7, 0.1],
    ];
    d.extend(vicinity::directions(312).into_iter().take(6));
    d.extend(vicinity::directions(312).into_iter().skip(150).take(4));
    d
}

/// The brute-force occluder of every voxel: march `x`'s own digital line toward the direction,
/// voxel by voxel, to the first value exceeding `f(x)` (`invert`: the first smaller value);
/// steps to it, or 0.
fn brute_force_steps(vol: &Volume, lines: &DigitalLines, invert: bool) -> Vec<u32> {
    let dims = vol.dims();
    let r_axis = lines.axes()[2];
    let value = |v: [usize; 3]| vol.data().get_f64(idx(dims, v));
    let mut out = vec![0u32; vol.voxel_count()];
    for z in 0..dims[2] {
        for y in 0..dims[1] {
            for x in 0..dims[0] {
                let v = [x, y, z];
                let (line, r) = lines.locate(v).expect("every voxel is on a line");
                let voxels: Vec<[usize; 3]> = lines.voxels(line).collect();
                let k = voxels.iter().position(|u| *u == v).expect("the voxel is on its line");
                assert_eq!(voxels[k][r_axis], r);
                let ahead: Vec<[usize; 3]> = if lines.ascending() {
                    voxels[k + 1..].to_vec()
                } else {
                    voxels[..k].iter().rev().copied().collect()
                };
                let f = value(v);
                let hit = ahead.iter().position(|u| if invert { value(*u) < f } else { value(*u) > f });
                out[idx(dims, v)] = hit.map_or(0, |h| h as u32 + 1);
            }
        }
    }
    out
}

fn render(r: &mut CpuRenderer, cam: &Camera, p: &RenderParams) -> Image {
    r.render(cam, p, &NoProgress).unwrap()
}

fn huge_radius() -> VicinityParams {
    VicinityParams { radius: 1e9, ..VicinityParams::default() }
}

// ---------------------------------------------------------------------------------------------
// 1. The digital lines: a bijection, 26-connected, within half a voxel of the ideal line
// ---------------------------------------------------------------------------------------------

/// On a 13×17×11 grid (isotropic, anisotropic and with flipped axes), for every test direction:
/// every voxel is visited exactly once over all lines; `locate` inverts the enumeration; a line
/// advances one slice per step and at most one voxel sideways (26-connected); and its lateral
/// offsets stay within ½ voxel of the ideal line (the Bresenham property). Tolerance: exact
/// (½ + 1e-9 for the offsets).
#[test]
fn lines_visit_every_voxel_exactly_once() {
    let dims = [13, 17, 11];
    let geometries = [
        Geometry::default(),
        Geometry::with_spacing(DVec3::new(0.7, 1.0, 2.5)),
        Geometry {
            spacing: DVec3::new(1.0, 1.3, 0.8),
            origin: DVec3::ZERO,
            direction: DMat3::from_cols(-DVec3::X, DVec3::Z, DVec3::Y),
        },
    ];
    let mut lines_total = 0;
    for g in &geometries {
        for dir in test_directions() {
            let l = DigitalLines::new(dims, g, dir).unwrap();
            let [pa, qa, ra] = l.axes();
            let slope = l.slope();
            let mut visits = vec![0u32; dims.iter().product()];
            for line in 0..l.len() {
                let vox: Vec<[usize; 3]> = l.voxels(line).collect();
                lines_total += usize::from(!vox.is_empty());
                let (i, j) = l.line_ij(line);
                for (k, v) in vox.iter().enumerate() {
                    visits[idx(dims, *v)] += 1;
                    assert_eq!(l.locate(*v), Some((line, v[ra])), "{dir:?}: locate {v:?}");
                    // Bresenham: the voxel sits within ½ voxel of the ideal line through (i, j, 0).
                    let r = v[ra] as f64 * slope[ra];
                    for (axis, origin) in [(pa, i), (qa, j)] {
                        let ideal = origin as f64 + r * slope[axis];
                        assert!((v[axis] as f64 - ideal).abs() <= 0.5 + 1e-9, "{dir:?}: {v:?} off its line");
                    }
                    if k > 0 {
                        let u = vox[k - 1];
                        assert_eq!(v[ra], u[ra] + 1, "{dir:?}: slices in order");
                        assert!(
                            (0..3).all(|a| v[a].abs_diff(u[a]) <= 1),
                            "{dir:?}: {u:?} → {v:?} not connected"
                        );
                    }
                }
            }
            let bad = visits.iter().filter(|&&c| c != 1).count();
            assert_eq!(bad, 0, "direction {dir:?}, {g:?}: {bad} voxels not visited exactly once");
            // The step length: the world length of one slice step along ω, in smallest spacings.
            let w = g.index_to_world_linear() * DVec3::from_array(slope);
            assert!((l.step_length() - w.length() / g.spacing.min_element()).abs() < 1e-12);
        }
    }
    println!("{lines_total} non-empty lines checked");
}

// ---------------------------------------------------------------------------------------------
// 2. The stack sweeps against brute force
// ---------------------------------------------------------------------------------------------

/// `occluder_steps` against a brute-force march along the same digital line, on a 12³ random
/// u8 volume with few levels (many ties: a voxel of equal value is no occluder) and with all
/// 256, on a non-cubic anisotropic one, on i16 data with a negative rescale slope (occluders
/// are then the smaller raw values) and on f32 data, for every test direction. Tolerance:
/// identical step counts.
#[test]
fn sweep_matches_brute_force_march() {
    let mut cases: Vec<(String, Volume)> = vec![
        ("u8 12³, 4 levels".into(), random_u8([12, 12, 12], 4, 1)),
        ("u8 12³, 256 levels".into(), random_u8([12, 12, 12], 256, 2)),
    ];
    let aniso = random_u8([9, 14, 7], 6, 3);
    let aniso =
        Volume::new(aniso.dims(), aniso.data().clone(), Geometry::with_spacing(DVec3::new(1.0, 0.6, 2.2)))
            .unwrap();
    cases.push(("u8 9×14×7 anisotropic".into(), aniso));
    let mut r = Lcg(4);
    let i16s: Vec<i16> = (0..10 * 8 * 11).map(|_| (r.next() % 9) as i16 - 4).collect();
    let inv = Volume::new([10, 8, 11], VoxelData::I16(i16s.into()), Geometry::default())
        .unwrap()
        .with_rescale(Rescale { slope: -2.0, intercept: 5.0 })
        .unwrap();
    cases.push(("i16 10×8×11, slope −2".into(), inv));
    let f32s: Vec<f32> = (0..11 * 11 * 6).map(|_| (r.next() % 1000) as f32 / 7.0 - 50.0).collect();
    cases.push((
        "f32 11×11×6".into(),
        Volume::new([11, 11, 6], VoxelData::F32(f32s.into()), Geometry::default()).unwrap(),
    ));
    let mut checked = 0usize;
    for (name, vol) in &cases {
        let invert = vol.rescale.slope < 0.0;
        for dir in test_directions() {
            let lines = DigitalLines::new(vol.dims(), &vol.geometry, dir).unwrap();
            let want = brute_force_steps(vol, &lines, invert);
            let got = vicinity::occluder_steps(vol, dir).unwrap();
            let bad = (0..want.len()).filter(|&i| want[i] != got[i]).count();
            assert_eq!(bad, 0, "{name}, direction {dir:?}: {bad} voxels with a different occluder");
            checked += want.len();
        }
    }
    println!("{checked} voxel-directions identical to the brute-force march");
}

/// The two stack kernels on their own, against a brute-force search on random keys with many
/// ties (and keys equal to the sentinel, the type's largest value), on strided lines of every
/// length from 1 to 39 and a few longer: `sweep_line` in both senses, and `sweep_pair` (both
/// senses in one pass, strict pops) with a table that tells the distances apart. Tolerance:
/// exact.
#[test]
fn stack_kernels_match_brute_force() {
    let brute = |keys: &[i16], t: usize, later: bool| -> u32 {
        let cand: Vec<usize> = if later { (t + 1..keys.len()).collect() } else { (0..t).rev().collect() };
        cand.iter().find(|&&u| keys[u] > keys[t]).map_or(0, |&u| u.abs_diff(t) as u32)
    };
    let mut rng = Lcg(99);
    for n in (1..40).chain([63, 64, 65, 128, 300]) {
        for (levels, base) in [(1, -100), (2, -100), (5, -100), (300, -100), (3, i16::MAX - 2)] {
            // The last case holds the sentinel's own value, i16::MAX: no occluder for it.
            let keys: Vec<i16> = (0..n).map(|_| (rng.next() % levels) as i16 + base).collect();
            let stride = 3;
            let mut strided = vec![i16::MIN; n * stride + 2];
            for (t, &k) in keys.iter().enumerate() {
                strided[2 + t * stride] = k;
            }
            let line = (2, n, stride);
            let mut stack = vec![Entry::new(0i16); n + 1];
            for later in [false, true] {
                let mut got = vec![u32::MAX; strided.len()];
                let steps = |a: &mut u32, s: u32| *a = if s < n as u32 { s } else { 0 };
                if later {
                    sweep_line::<_, _, true>(&strided, line, i16::MAX, &mut stack, &mut got, steps);
                } else {
                    sweep_line::<_, _, false>(&strided, line, i16::MAX, &mut stack, &mut got, steps);
                }
                for t in 0..n {
                    assert_eq!(got[2 + t * stride], brute(&keys, t, later), "n {n} later {later} t {t}");
                }
            }
            // Tables for lines of up to m = n + 5 voxels: rho[s] = s, and 1000 for the open sky.
            let m = n + 5;
            let rho: Vec<f32> = (0..2 * m).map(|s| if s < m { s as f32 } else { 1000.0 }).collect();
            let rho_m1: Vec<f32> = rho.iter().map(|r| r - 1000.0).collect();
            let mut mem = vec![PairEntry::new(0i16); n + 2];
            let mut acc = vec![-1f32; strided.len()];
            sweep_pair(&strided, line, i16::MAX, &mut mem, &mut acc, (&rho, &rho_m1));
            for t in 0..n {
                let r = |s: u32| if s == 0 { 1000.0 } else { s as f32 };
                let want = r(brute(&keys, t, false)) + r(brute(&keys, t, true));
                // Tolerance: exact (small integers in f32).
                assert_eq!(acc[2 + t * stride], want, "pair n {n} levels {levels} t {t}: {keys:?}");
            }
        }
    }
}

/// `compute` (the pair pass, one stack pass per line for both directions of a pair) against
/// the single-direction sweeps: `V = (1/D)·Σ_k ρ(steps_k·ℓ_k)` from `occluder_steps`, for
/// D = 2, 8 and 24 on random volumes (u8 non-cubic with many ties, u8 with exchanged and flipped
/// index axes, anisotropic i16 with a negative slope); the x-dominant pairs among them run on
/// the pass's x–y exchanged copy. Tolerance: 1e-5 (f32 sums of D terms; measured 8e-8).
#[test]
fn pair_pass_matches_single_direction_sweeps() {
    let mut r = Lcg(7);
    let i16s: Vec<i16> = (0..9 * 13 * 10).map(|_| (r.next() % 7) as i16).collect();
    let oblique = random_u8([10, 12, 8], 4, 12);
    let oblique = Volume::new(
        oblique.dims(),
        oblique.data().clone(),
        Geometry {
            spacing: DVec3::new(1.0, 1.3, 0.8),
            origin: DVec3::ZERO,
            direction: DMat3::from_cols(-DVec3::X, DVec3::Z, DVec3::Y),
        },
    )
    .unwrap();
    let vols = [
        random_u8([14, 11, 9], 5, 11),
        oblique,
        Volume::new(
            [9, 13, 10],
            VoxelData::I16(i16s.into()),
            Geometry::with_spacing(DVec3::new(1.0, 1.0, 1.7)),
        )
        .unwrap()
        .with_rescale(Rescale { slope: -1.0, intercept: 0.0 })
        .unwrap(),
    ];
    let mut worst = 0f64;
    for vol in &vols {
        for (d, radius) in [(2, 4.0), (8, 3.0), (24, 1e9)] {
            let params = VicinityParams { directions: d, radius };
            let got = vicinity::compute(vol, &params, &NoProgress).unwrap();
            assert_eq!((got.dims, got.channels, got.geometry), (vol.dims(), 1, vol.geometry));
            let mut want = vec![0f64; vol.voxel_count()];
            for dir in vicinity::directions(d) {
                let ell = DigitalLines::new(vol.dims(), &vol.geometry, dir).unwrap().step_length();
                let steps = vicinity::occluder_steps(vol, dir).unwrap();
                for (w, &s) in want.iter_mut().zip(&steps) {
                    *w += irradiance((s > 0).then_some(s as f64 * ell), radius) / d as f64;
                }
            }
            for (i, (&g, &w)) in got.data.iter().zip(&want).enumerate() {
                let e = (g as f64 - w).abs();
                worst = worst.max(e);
                assert!(e < 1e-5, "D {d} R {radius}: voxel {i}: pass {g}, sweeps {w}");
            }
        }
    }
    println!("largest difference pass − single sweeps: {worst:.2e}");
}

// ---------------------------------------------------------------------------------------------
// 3. Known answers
// ---------------------------------------------------------------------------------------------

/// A voxel on the edge of a large flat plateau: 64×64×32, value 200 below z = 16, 100 in the
/// boundary layer z = 16, 0 above. The boundary voxel (32, 32, 16) is occluded exactly by the
/// directions whose line reaches the plateau (z < 16) inside the box: the lower hemisphere
/// (D/2 = 156 of the 312 directions) less the few so shallow that their line leaves the box
/// first. With R_v huge, V is the unoccluded fraction: tolerance V ∈ [0.5, 0.52] (1 − V ≥ 0.48:
/// at most 6 lower directions lost). With R_v = 16 the occluded directions let in
/// `min(d/R, 1)`; for a flat floor the continuous value is `½ + ½·(1 + ln R)/R` = 0.618:
/// tolerance ±0.05 (the digital distances are whole steps).
#[test]
fn plateau_edge_sees_half_the_sphere() {
    let vol = u8_volume([64, 64, 32], |_, _, z| match z {
        0..16 => 200,
        16 => 100,
        _ => 0,
    });
    let i = idx(vol.dims(), [32, 32, 16]);
    let v_inf = vicinity::compute(&vol, &huge_radius(), &NoProgress).unwrap().data[i] as f64;
    let v16 = vicinity::compute(&vol, &VicinityParams::default(), &NoProgress).unwrap().data[i] as f64;
    let flat = 0.5 + 0.5 * (1.0 + 16f64.ln()) / 16.0;
    println!("plateau edge: V(R = ∞) = {v_inf:.4} (occluded {:.4}), V(R = 16) = {v16:.4}, flat-floor model {flat:.4}", 1.0 - v_inf);
    assert!((0.5..=0.52).contains(&v_inf), "V(R = ∞) = {v_inf}");
    assert!((v16 - flat).abs() < 0.05, "V(R = 16) = {v16}, model {flat}");
    // The plateau's inside sees nothing larger (V = 1); the air just above the boundary layer
    // sees the layer (100 > 0) like the edge voxel sees the plateau: the same tolerance.
    let c = vicinity::compute(&vol, &huge_radius(), &NoProgress).unwrap();
    assert_eq!(c.data[idx(vol.dims(), [32, 32, 5])], 1.0);
    let above = c.data[idx(vol.dims(), [32, 32, 17])] as f64;
    println!("air above the boundary layer: V(R = ∞) = {above:.4}");
    assert!((0.5..=0.52).contains(&above), "V above = {above}");
}

/// A concave corner against a convex edge, both made of a solid (value 200) with a one-voxel
/// boundary layer (value 100, the voxels 26-adjacent to it), 48³. The concave corner voxel
/// (16, 24, 16), where a floor z < 16 meets a wall x < 16, is occluded over three quarters of
/// the sphere; the convex edge voxel (16, 24, 16) of the ridge {x < 16, z < 16} over one
/// quarter. With R_v huge: tolerance ±0.03 around 0.25 and 0.75 (a few grazing directions
/// leave the box); with R_v = 16 the corner must still be darker by at least 0.3.
#[test]
fn concave_corner_is_darker_than_convex_edge() {
    let n = 48;
    let layered = |solid: &dyn Fn(i64, i64, i64) -> bool| {
        u8_volume([n; 3], |x, y, z| {
            let (x, y, z) = (x as i64, y as i64, z as i64);
            if solid(x, y, z) {
                200
            } else if (-1..=1).any(|a| (-1..=1).any(|b| (-1..=1).any(|c| solid(x + a, y + b, z + c)))) {
                100
            } else {
                0
            }
        })
    };
    let concave = layered(&|x, _, z| x < 16 || z < 16);
    let convex = layered(&|x, _, z| x < 16 && z < 16);
    let i = idx([n; 3], [16, 24, 16]);
    let v = |vol: &Volume, p: &VicinityParams| vicinity::compute(vol, p, &NoProgress).unwrap().data[i] as f64;
    let (cc, cv) = (v(&concave, &huge_radius()), v(&convex, &huge_radius()));
    let (cc16, cv16) = (v(&concave, &VicinityParams::default()), v(&convex, &VicinityParams::default()));
    println!("R = ∞: concave corner {cc:.4}, convex edge {cv:.4}; R = 16: {cc16:.4}, {cv16:.4}");
    assert!((cc - 0.25).abs() < 0.03, "concave corner V = {cc}");
    assert!((cv - 0.75).abs() < 0.03, "convex edge V = {cv}");
    assert!(cv16 - cc16 > 0.3, "R = 16: concave {cc16}, convex {cv16}");
}

/// An isolated bright voxel in empty space is unoccluded: V = 1 exactly (nothing exceeds it),
/// as is every voxel of a constant volume. A neighbour is occluded only along the directions
/// whose digital line steps onto it first, about the solid angle of a voxel one voxel away:
/// tolerance V ∈ [0.9, 1) (measured 0.9345 with D = 312: 20 directions).
#[test]
fn isolated_voxel_is_unoccluded() {
    let vol = u8_volume([15, 15, 15], |x, y, z| if (x, y, z) == (7, 7, 7) { 255 } else { 0 });
    let c = vicinity::compute(&vol, &VicinityParams::default(), &NoProgress).unwrap();
    assert_eq!(c.data[idx(vol.dims(), [7, 7, 7])], 1.0);
    let next = c.data[idx(vol.dims(), [8, 7, 7])] as f64;
    println!("isolated voxel: V = 1, its neighbour V = {next:.4}");
    assert!((0.9..1.0).contains(&next), "neighbour V = {next}");
    let constant = u8_volume([9, 6, 7], |_, _, _| 42);
    let c = vicinity::compute(&constant, &VicinityParams::default(), &NoProgress).unwrap();
    assert!(c.data.iter().all(|&v| v == 1.0));
    // A 1×1×1 volume and lines of one voxel.
    let one = u8_volume([1, 1, 1], |_, _, _| 3);
    assert_eq!(vicinity::compute(&one, &VicinityParams::default(), &NoProgress).unwrap().data, vec![1.0]);
}

// ---------------------------------------------------------------------------------------------
// 4. Pass behaviour: range, determinism, progress, cancellation, errors
// ---------------------------------------------------------------------------------------------

/// V ∈ [0, 1]; the result is bitwise the same with 1 and 2 threads; progress counts one unit
/// per direction; a cancelled pass returns `Cancelled`; bad parameters are errors.
#[test]
fn pass_is_deterministic_reports_progress_and_cancels() {
    let vol = random_u8([20, 17, 13], 30, 5);
    let p = VicinityParams { directions: 40, radius: 6.0 };
    let run = |threads: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| vicinity::compute(&vol, &p, &NoProgress).unwrap())
    };
    let (a, b) = (run(1), run(2));
    assert!(a.data.iter().zip(&b.data).all(|(x, y)| x.to_bits() == y.to_bits()));
    assert!(a.data.iter().all(|v| (0.0..=1.0).contains(v)));
    let counter = Counter::default();
    vicinity::compute(&vol, &p, &counter).unwrap();
    assert_eq!(counter.done.load(Ordering::Relaxed), 40);
    assert_eq!(counter.total.load(Ordering::Relaxed), 40);
    let cancel = Counter::default();
    cancel.cancel.store(true, Ordering::Relaxed);
    assert!(matches!(vicinity::compute(&vol, &p, &cancel), Err(CoreError::Cancelled)));
    for bad in [VicinityParams { directions: 7, ..p }, VicinityParams { radius: 0.0, ..p }] {
        assert!(matches!(vicinity::compute(&vol, &bad, &NoProgress), Err(CoreError::InvalidParameter(_))));
    }
    assert!(vicinity::occluder_steps(&vol, [0.0, 0.0, 0.0]).is_err());
    assert!(vicinity::occluder_steps(&vol, [f64::NAN, 0.0, 1.0]).is_err());
}

// ---------------------------------------------------------------------------------------------
// 5. Rendering: isosurfaces shaded by one vicinity volume for every iso-value
// ---------------------------------------------------------------------------------------------

/// The built-in ao-scene at 48³, `Mode::Iso`: with `Shading::Vicinity` the picture differs from
/// `Shading::None` (colour c·V against c, so darker or equal everywhere, and darker on
/// average), and `VicinityDiffuse` renders too. The vicinity volume is computed once through
/// an `IllumCache` with `vicinity::DEPENDS`; moving the iso-value (through the walls, the
/// objects, the cube and torus only), τ, the camera or the light keeps it: the same `Arc`, one
/// computation. Tolerances: vicinity ≤ none + 1e-5 per channel; the mean ratio of hit pixels
/// in (0.3, 0.97) (measured: see the output); at least 1% of the pixels differ by > 0.02.
#[test]
fn iso_rendering_reuses_one_vicinity_volume() {
    let vol = Arc::new(phantom::ao_scene(48).unwrap());
    let tf = presets::preset("ao-scene", &vol.histogram(256)).unwrap();
    let mut cache = IllumCache::new(DEPENDS);
    let first =
        cache.get_or_compute(|| vicinity::compute(&vol, &VicinityParams::default(), &NoProgress)).unwrap();
    let mut r = CpuRenderer::new(vol.clone()).unwrap();
    r.set_transfer_function(&tf).unwrap();
    r.set_illumination(Some(first.clone())).unwrap();
    let (c, radius) = (vol.world_center(), {
        let (lo, hi) = vol.world_bounds();
        (hi - lo).length() / 2.0
    });
    let cam = Camera::orbit(&Orbit { azimuth: 25.0, elevation: 35.0, ..Orbit::default() }, c, radius, 1.0);
    for iso in [45.0, 85.0, 135.0] {
        // An iso-value change (and τ, camera, light) is no change of the data.
        assert!(!cache.changed(Depends { tf: true, camera: true, light: true, data: false, clip: false }));
        let v = cache
            .get_or_compute(|| vicinity::compute(&vol, &VicinityParams::default(), &NoProgress))
            .unwrap();
        assert!(Arc::ptr_eq(&v, &first), "iso {iso}: the vicinity volume was replaced");
        let p = RenderParams { mode: Mode::Iso, iso, width: 64, height: 64, ..RenderParams::default() };
        let none = render(&mut r, &cam, &RenderParams { shading: Shading::None, ..p });
        let vic = render(&mut r, &cam, &RenderParams { shading: Shading::Vicinity, ..p });
        let vd = render(&mut r, &cam, &RenderParams { shading: Shading::VicinityDiffuse, ..p });
        let (mut ratio, mut hits, mut differ) = (0.0, 0, 0);
        for k in 0..none.pixels.len() {
            let (a, b) = (none.pixels[k], vic.pixels[k]);
            for ch in 0..3 {
                assert!(b[ch] <= a[ch] + 1e-5, "iso {iso} pixel {k}: vicinity {b:?} brighter than {a:?}");
            }
            if (a[0] - b[0]).abs() > 0.02 {
                differ += 1;
            }
            if none.depth[k].is_finite() && a[0] > 0.05 {
                ratio += (b[0] / a[0]) as f64;
                hits += 1;
            }
            assert_eq!(none.depth[k].is_finite(), vic.depth[k].is_finite());
            assert!(vd.pixels[k].iter().all(|c| c.is_finite()));
        }
        let ratio = ratio / hits.max(1) as f64;
        println!("iso {iso}: {hits} hit pixels, mean vicinity/none ratio {ratio:.3}, {differ} pixels differ > 0.02");
        assert!(hits > 100, "iso {iso}: {hits} hits");
        assert!(ratio > 0.3 && ratio < 0.97, "iso {iso}: mean ratio {ratio}");
        assert!(differ * 100 >= none.pixels.len(), "iso {iso}: only {differ} pixels differ");
    }
    assert_eq!(cache.computations(), 1);
    // A data change invalidates it.
    assert!(cache.changed(Depends { data: true, ..Default::default() }));
}
