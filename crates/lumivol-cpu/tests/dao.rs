//! Tests of dynamic ambient occlusion (Ropinski et al. 2008; TECHNIQUES.md §2) on the CPU:
//! local histograms against the loop over the sphere, the quantisation, the modulation's known
//! answers (transparent and opaque τ), colour bleeding, the cache file, bad input.
//!
//! Every test states its tolerance next to the assertion and prints what it measured
//! (`cargo test -p lumivol-cpu --test dao -- --nocapture`).

use glam::DVec3;
use lumivol_core::illum::dao::{CacheKey, DaoParams, Falloff};
use lumivol_core::progress::{Counter, NoProgress};
use lumivol_core::tf::{TfLut, TfSpace, TransferFunction};
use lumivol_core::{phantom, CoreError, Geometry, Volume, VoxelData};
use lumivol_cpu::illum::dao::modulate::env_terms;
use lumivol_cpu::illum::dao::{
    cache_key, histograms, precompute, reference_histogram, DaoCacheError, DaoPrecomp, Kernel,
    PackedHistograms, Packing,
};
use std::sync::atomic::Ordering;

// ---------------------------------------------------------------------------------------------
// Helpers
// ---------------------------------------------------------------------------------------------

fn volume_u8(dims: [usize; 3], geometry: Geometry, f: impl Fn(usize, usize, usize) -> u8) -> Volume {
    let mut v = Vec::with_capacity(dims[0] * dims[1] * dims[2]);
    for z in 0..dims[2] {
        for y in 0..dims[1] {
            for x in 0..dims[0] {
                v.push(f(x, y, z));
            }
        }
    }
    Volume::new(dims, VoxelData::U8(v.into()), geometry).unwrap()
}

/// A deterministic hash of a voxel position in [0, 256).
fn noise(x: usize, y: usize, z: usize, seed: u64) -> u8 {
    let mut h =
        (x as u64) ^ ((y as u64) << 20) ^ ((z as u64) << 40) ^ seed.wrapping_mul(0x9E37_79B9_7F4A_7C15);
    h = (h ^ (h >> 33)).wrapping_mul(0xFF51_AFD7_ED55_8CCD);
    h = (h ^ (h >> 33)).wrapping_mul(0xC4CE_B9FE_1A85_EC53);
    (h >> 56) as u8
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

fn lut(vol: &Volume, t: &TransferFunction) -> TfLut {
    TfLut::for_volume(t, vol).unwrap()
}

fn small(radius: f64) -> DaoParams {
    DaoParams { radius, bits: 5, packed_bins: 8, code_words: 64, train_samples: 4096, ..Default::default() }
}

fn all_voxels(dims: [usize; 3]) -> impl Iterator<Item = [usize; 3]> {
    (0..dims[2]).flat_map(move |z| (0..dims[1]).flat_map(move |y| (0..dims[0]).map(move |x| [x, y, z])))
}

fn linear(dims: [usize; 3], p: [usize; 3]) -> usize {
    p[0] + dims[0] * (p[1] + dims[1] * p[2])
}

/// The fast and the packed brute-force histograms of every voxel: the largest difference over
/// `W`.
fn worst_histogram_error(vol: &Volume, params: &DaoParams) -> f64 {
    let packing = Packing::new(vol, params).unwrap();
    let hist = histograms(vol, params, &packing, &NoProgress).unwrap();
    let mut worst = 0.0f64;
    for p in all_voxels(vol.dims()) {
        let reference = packing.pack(&reference_histogram(vol, p, params).unwrap());
        let fast = hist.weights(linear(vol.dims(), p));
        for (a, b) in reference.iter().zip(&fast) {
            worst = worst.max((a - b).abs() / hist.weight_sum);
        }
    }
    worst
}

// ---------------------------------------------------------------------------------------------
// Histograms
// ---------------------------------------------------------------------------------------------

#[test]
fn a_voxel_inside_a_constant_region_has_all_its_weight_in_one_bin() {
    // A block of value 200 from 4 to 19 on every axis in a volume of 10, r = 3: the sphere of
    // voxel (12, 12, 12) lies in the block.
    let vol = volume_u8([24, 24, 24], Geometry::default(), |x, y, z| {
        if [x, y, z].iter().all(|&c| (4..20).contains(&c)) {
            200
        } else {
            10
        }
    });
    let params = small(3.0);
    let w = Kernel::new(&vol, &params).unwrap().weight_sum;
    assert_eq!(w, 122.0, "the voxels of a radius-3 ball, centre excluded");
    let fine = reference_histogram(&vol, [12, 12, 12], &params).unwrap();
    let full: Vec<usize> = (0..fine.len()).filter(|&k| fine[k] != 0.0).collect();
    assert_eq!(full.len(), 1);
    assert_eq!(fine[full[0]], w);
    // The fast path: one packed bin holds W (to the u16 fixed point, 1/65535), the others 0.
    let packing = Packing::new(&vol, &params).unwrap();
    let hist = histograms(&vol, &params, &packing, &NoProgress).unwrap();
    let fr = hist.fractions(linear(vol.dims(), [12, 12, 12]));
    let bin = packing.map[full[0]] as usize;
    println!("fractions at the centre: {fr:?}");
    for (j, &f) in fr.iter().enumerate() {
        let want = if j == bin { 1.0 } else { 0.0 };
        assert!((f - want).abs() < 2e-5, "bin {j}: {f}, want {want}");
    }
}

#[test]
fn fast_histograms_equal_the_loop_over_the_sphere_on_random_data() {
    // Odd sizes, anisotropic spacing and a rotated frame, every falloff: the FFT convolution
    // against the brute-force loop, for every voxel. Tolerance 3e-5 of W: the u16 fixed point
    // (7.6e-6) plus f32 FFT rounding.
    let g = Geometry {
        spacing: DVec3::new(1.0, 1.3, 2.0),
        origin: DVec3::new(5.0, -3.0, 1.0),
        direction: glam::DMat3::from_rotation_z(0.3),
    };
    let vol = volume_u8([19, 16, 11], g, |x, y, z| noise(x, y, z, 1));
    for falloff in [Falloff::Constant, Falloff::Linear, Falloff::InverseSquare] {
        let params = DaoParams { radius: 4.5, bits: 4, packed_bins: 6, falloff, ..small(4.5) };
        let worst = worst_histogram_error(&vol, &params);
        println!("{falloff:?}: largest |fast − loop|/W = {worst:.2e}");
        assert!(worst < 3e-5, "{falloff:?}: {worst}");
    }
    // Isotropic, r = 2, more bins than the data fill (empty packed bins are skipped).
    let vol = volume_u8([9, 10, 12], Geometry::default(), |x, y, z| noise(x, y, z, 2) / 64);
    let worst = worst_histogram_error(&vol, &DaoParams { bits: 3, packed_bins: 5, ..small(2.0) });
    println!("isotropic r = 2: {worst:.2e}");
    assert!(worst < 3e-5);
}

// ---------------------------------------------------------------------------------------------
// Quantisation
// ---------------------------------------------------------------------------------------------

fn phantom_setup(n: usize, params: &DaoParams) -> (Volume, Packing, PackedHistograms, CacheKey) {
    let vol = phantom::shepp_logan(n).unwrap();
    let packing = Packing::new(&vol, params).unwrap();
    let hist = histograms(&vol, params, &packing, &NoProgress).unwrap();
    let key = cache_key(&vol, params).unwrap();
    (vol, packing, hist, key)
}

#[test]
fn the_quantisation_error_falls_as_the_code_book_grows() {
    let base = DaoParams { radius: 4.0, bits: 6, packed_bins: 12, train_samples: 8192, ..Default::default() };
    let (vol, packing, hist, key) = phantom_setup(32, &base);
    let mut last = f64::INFINITY;
    for m in [1, 4, 16, 64, 256, 1024] {
        let p = DaoParams { code_words: m, ..base };
        let pre = DaoPrecomp::from_histograms(&vol, &p, key, packing.clone(), &hist, &NoProgress).unwrap();
        let e = pre.quantisation_error(&hist);
        println!("m = {m:5}: {} clusters, mean squared error {e:.3e}", pre.clusters());
        assert!(pre.clusters() <= m);
        // Strictly falling (each doubling of m at least 10 % less error while there is error).
        assert!(e < 0.9 * last || e < 1e-9, "m = {m}: {e} after {last}");
        last = e;
    }
}

#[test]
fn clustered_env_terms_against_their_exact_unclustered_values() {
    // The phantom at 40³, r = 5, m = 512: O_env and E_env of each voxel's cluster against the
    // same terms of its own packed histogram. Bounds: mean |ΔO| < 0.01, 99th percentile
    // < 0.05 (O_env ∈ [0, 2]); mean |ΔE| < 0.01 per channel.
    let params = DaoParams {
        radius: 5.0,
        bits: 8,
        packed_bins: 16,
        code_words: 512,
        train_samples: 32768,
        ..Default::default()
    };
    let (vol, packing, hist, key) = phantom_setup(40, &params);
    let pre = DaoPrecomp::from_histograms(&vol, &params, key, packing, &hist, &NoProgress).unwrap();
    let t = tf(&[[0.0, 0.9, 0.2, 0.1], [1.0, 0.2, 0.4, 1.0]], &[[0.0, 0.0], [0.1, 0.05], [1.0, 0.8]]);
    let l = lut(&vol, &t);
    let terms = pre.bin_terms(&l).unwrap();
    let table = pre.cluster_table(&l).unwrap();
    let mut d_o = Vec::new();
    let mut d_e = [0.0f64; 3];
    for (i, &id) in pre.ids().iter().enumerate() {
        let exact = env_terms(&terms, &hist.fractions(i));
        let c = table[id as usize];
        d_o.push((exact[3] - c[3]).abs() as f64);
        for k in 0..3 {
            d_e[k] += (exact[k] - c[k]).abs() as f64;
        }
    }
    let v = d_o.len() as f64;
    let mean_o = d_o.iter().sum::<f64>() / v;
    d_o.sort_by(f64::total_cmp);
    let p99 = d_o[(0.99 * v) as usize];
    let mean_e = d_e.map(|s| s / v);
    println!(
        "|ΔO_env|: mean {mean_o:.2e}, p99 {p99:.2e}, max {:.2e}; |ΔE_env| mean {mean_e:?}",
        d_o[d_o.len() - 1]
    );
    assert!(mean_o < 0.01 && p99 < 0.05);
    assert!(mean_e.iter().all(|&e| e < 0.01));
}

// ---------------------------------------------------------------------------------------------
// Modulation
// ---------------------------------------------------------------------------------------------

#[test]
fn a_fully_transparent_tf_gives_no_occlusion_and_unit_light() {
    let vol = volume_u8([14, 12, 10], Geometry::default(), |x, y, z| noise(x, y, z, 3));
    let pre = precompute(&vol, &small(3.0), &NoProgress).unwrap();
    let l = lut(&vol, &tf(&[[0.0, 1.0, 0.0, 0.0]], &[[0.0, 0.0]]));
    assert!(pre.cluster_table(&l).unwrap().iter().all(|e| *e == [0.0; 4]));
    let a = pre.ambient_volume(&l).unwrap();
    assert_eq!((a.dims, a.channels, a.data.len()), (vol.dims(), 3, vol.voxel_count() * 3));
    assert_eq!(a.geometry, vol.geometry);
    assert!(a.data.iter().all(|&v| v == 1.0), "I = 1 exactly");
}

#[test]
fn a_fully_opaque_tf_gives_the_normalised_weight_sum() {
    // τ_α = 1: O_env(x) = Σ_j LH_j(x)/N, N = W/2: the in-box weight of the sphere over half the
    // sphere's weight, 2 inside, less near the border. Exact (unclustered) against the loop
    // within 1.5e-4 (8 bins of u16 fixed point, each ≤ 7.6e-6 of W, times W/N = 2); the
    // O_env of a cluster is the mean of its voxels' (linearity of eq. 3, the code word being
    // their mean), within 2e-4.
    let vol = volume_u8([16, 14, 12], Geometry::with_spacing(DVec3::new(1.0, 1.0, 1.5)), |x, y, z| {
        (128.0 + 60.0 * (x as f64 / 3.0).sin() * (y as f64 / 4.0).cos() + 50.0 * (z as f64 / 2.5).sin()) as u8
    });
    // A smooth field; the volume is small, so most spheres reach the border.
    let params = DaoParams { falloff: Falloff::Linear, ..small(4.0) };
    let packing = Packing::new(&vol, &params).unwrap();
    let hist = histograms(&vol, &params, &packing, &NoProgress).unwrap();
    let pre = DaoPrecomp::from_histograms(
        &vol,
        &params,
        cache_key(&vol, &params).unwrap(),
        packing,
        &hist,
        &NoProgress,
    )
    .unwrap();
    let l = lut(&vol, &tf(&[[0.0, 1.0, 1.0, 1.0]], &[[0.0, 1.0]]));
    let terms = pre.bin_terms(&l).unwrap();
    let table = pre.cluster_table(&l).unwrap();
    let (mut worst, mut mean_c, mut interior) = (0.0f64, 0.0f64, 0.0f64);
    let mut members = vec![(0.0f64, 0usize); pre.clusters()];
    for p in all_voxels(vol.dims()) {
        let i = linear(vol.dims(), p);
        let want =
            reference_histogram(&vol, p, &params).unwrap().iter().sum::<f64>() / (hist.weight_sum / 2.0);
        let exact = env_terms(&terms, &hist.fractions(i))[3] as f64;
        worst = worst.max((exact - want).abs());
        let id = pre.ids()[i] as usize;
        mean_c += (table[id][3] as f64 - want).abs() / vol.voxel_count() as f64;
        members[id].0 += want;
        members[id].1 += 1;
        if p == [8, 7, 6] {
            interior = want;
        }
    }
    let worst_cluster = members
        .iter()
        .zip(&table)
        .filter(|(m, _)| m.1 > 0)
        .map(|(m, t)| (m.0 / m.1 as f64 - t[3] as f64).abs())
        .fold(0.0, f64::max);
    println!(
        "opaque τ: |exact − weight sum| ≤ {worst:.2e}; |cluster − mean of its voxels| ≤ {worst_cluster:.2e}; \
         per voxel mean |Δ| {mean_c:.2e} (m = 64 for 2688 voxels); centre {interior}"
    );
    assert!((interior - 2.0).abs() < 1e-12, "the sphere of the centre voxel lies inside: O = 2");
    assert!(worst < 1.5e-4);
    assert!(worst_cluster < 2e-4);
    // 1 − O_env ≤ 0 is clamped: opaque everywhere, the light is 0 wherever O ≥ 1, with E = O·c.
    let a = pre.ambient_volume(&l).unwrap();
    let c = linear(vol.dims(), [8, 7, 6]);
    let light = &a.data[3 * c..3 * c + 3];
    let o = table[pre.ids()[c] as usize][3];
    println!("centre voxel: O_env {o}, I {light:?}");
    assert!(light.iter().all(|&v| (v - o).abs() < 1e-6), "β = 1, white: I = 0 + 1·E = O");
}

#[test]
fn colour_bleeds_from_coloured_neighbours() {
    // A red opaque slab (value 200) below a transparent half-space (value 0): a voxel just
    // above the slab gets I_r > I_g = I_b, and β = 0 removes the difference.
    let vol = volume_u8([16, 16, 16], Geometry::default(), |_, _, z| if z < 8 { 200 } else { 0 });
    let mut pre = precompute(&vol, &small(4.0), &NoProgress).unwrap();
    let l = lut(
        &vol,
        &tf(&[[0.0, 0.0, 1.0, 0.0], [150.0, 1.0, 0.0, 0.0]], &[[0.0, 0.0], [100.0, 0.0], [101.0, 1.0]]),
    );
    let a = pre.ambient_volume(&l).unwrap();
    let i = 3 * linear(vol.dims(), [8, 8, 9]);
    let px = &a.data[i..i + 3];
    println!("above the red slab: I = {px:?}");
    assert!(px[0] > px[1] + 0.1 && (px[1] - px[2]).abs() < 1e-6 && px[1] < 1.0);
    pre.set_bleeding(0.0).unwrap();
    let b = pre.ambient_volume(&l).unwrap();
    assert!((b.data[i] - b.data[i + 1]).abs() < 1e-6);
    assert!(pre.set_bleeding(-1.0).is_err());
    // A reused output gives the same values.
    let mut reuse = a.clone();
    pre.set_bleeding(1.0).unwrap();
    pre.ambient_volume_into(&l, &mut reuse).unwrap();
    assert_eq!(reuse, a);
}

// ---------------------------------------------------------------------------------------------
// Determinism, progress, cancellation
// ---------------------------------------------------------------------------------------------

#[test]
fn precompute_is_the_same_for_any_thread_count_and_cancels() {
    let vol = phantom::shepp_logan(20).unwrap();
    let params = small(3.0);
    let many = precompute(&vol, &params, &NoProgress).unwrap();
    let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
    let one = pool.install(|| precompute(&vol, &params, &NoProgress)).unwrap();
    assert_eq!(one, many);
    let c = Counter::default();
    c.cancel.store(true, Ordering::Relaxed);
    assert!(matches!(precompute(&vol, &params, &c), Err(CoreError::Cancelled)));
}

// ---------------------------------------------------------------------------------------------
// The cache
// ---------------------------------------------------------------------------------------------

fn no_warning(e: &DaoCacheError) {
    panic!("unexpected cache warning: {e}");
}

#[test]
fn the_cache_round_trips_misses_on_changes_and_rejects_damage() {
    let dir = std::env::temp_dir().join(format!("lumivol-dao-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("ct.dao");
    let vol = volume_u8([12, 10, 9], Geometry::with_spacing(DVec3::new(0.5, 0.5, 1.0)), |x, y, z| {
        noise(x, y, z, 5)
    });
    let params = small(3.0);
    let key = cache_key(&vol, &params).unwrap();
    assert!(DaoPrecomp::load(&path, &key).unwrap().is_none(), "no file: a miss");
    let (pre, hit) =
        DaoPrecomp::load_or_compute(&path, &vol, &params, &key, &NoProgress, &no_warning).unwrap();
    assert!(!hit);
    let back = DaoPrecomp::load(&path, &key).unwrap().expect("the same key: a hit");
    assert_eq!(back, pre);
    let (again, hit) =
        DaoPrecomp::load_or_compute(&path, &vol, &params, &key, &NoProgress, &no_warning).unwrap();
    assert!(hit && again == pre);
    // β is not in the key.
    assert_eq!(cache_key(&vol, &DaoParams { bleeding: 0.3, ..params }).unwrap(), key);
    // Changed parameters or data: a miss.
    for p in [
        DaoParams { radius: 2.5, ..params },
        DaoParams { code_words: 32, ..params },
        DaoParams { falloff: Falloff::InverseSquare, ..params },
        DaoParams { packed_bins: 7, ..params },
    ] {
        assert!(DaoPrecomp::load(&path, &cache_key(&vol, &p).unwrap()).unwrap().is_none(), "{p:?}");
    }
    let mut other = vol.clone();
    other.geometry.spacing.z = 1.1;
    let changed =
        volume_u8(
            [12, 10, 9],
            vol.geometry,
            |x, y, z| if (x, y, z) == (3, 4, 5) { 0 } else { noise(x, y, z, 5) },
        );
    for v in [&other, &changed] {
        assert_ne!(cache_key(v, &params).unwrap(), key);
        assert!(DaoPrecomp::load(&path, &cache_key(v, &params).unwrap()).unwrap().is_none());
    }
    // Truncated, damaged, foreign: errors that say so.
    let bytes = std::fs::read(&path).unwrap();
    for (name, b) in [
        ("truncated", bytes[..bytes.len() - 100].to_vec()),
        ("header only", bytes[..10].to_vec()),
        ("flipped byte", {
            let mut b = bytes.clone();
            b[200] ^= 1;
            b
        }),
        ("foreign", b"not a cache at all, just text".to_vec()),
        ("empty", vec![]),
    ] {
        std::fs::write(&path, &b).unwrap();
        match DaoPrecomp::load(&path, &key) {
            Err(e @ DaoCacheError::Corrupt { .. }) => println!("{name}: {e}"),
            other => panic!("{name}: {other:?}"),
        }
        // load_or_compute warns, computes again and replaces the damaged file.
        let warned = std::cell::Cell::new(0);
        let (p, hit) = DaoPrecomp::load_or_compute(&path, &vol, &params, &key, &NoProgress, &|e| {
            assert!(matches!(e, DaoCacheError::Corrupt { .. }), "{name}: {e}");
            warned.set(warned.get() + 1);
        })
        .unwrap();
        assert!(!hit && p == pre && warned.get() == 1, "{name}");
        assert_eq!(DaoPrecomp::load(&path, &key).unwrap().as_ref(), Some(&pre), "{name}: replaced");
    }
    // A cache that cannot be written: a warning, and the result all the same.
    let unwritable = dir.join("no-such-folder").join("ct.dao");
    let warned = std::cell::Cell::new(0);
    let (p, hit) = DaoPrecomp::load_or_compute(&unwritable, &vol, &params, &key, &NoProgress, &|_| {
        warned.set(warned.get() + 1)
    })
    .unwrap();
    assert!(!hit && p == pre && warned.get() == 1);
    std::fs::remove_dir_all(&dir).unwrap();
}

// ---------------------------------------------------------------------------------------------
// Bad input
// ---------------------------------------------------------------------------------------------

#[test]
fn bad_parameters_and_volumes_are_errors() {
    let vol = volume_u8([8, 8, 8], Geometry::default(), |x, y, z| noise(x, y, z, 6));
    for p in [
        DaoParams { radius: 0.0, ..small(3.0) },
        DaoParams { bits: 2, packed_bins: 8, ..small(3.0) },
        DaoParams { code_words: 0, ..small(3.0) },
        DaoParams { train_samples: 10, ..small(3.0) },
        DaoParams { bleeding: f64::NAN, ..small(3.0) },
    ] {
        let e = precompute(&vol, &p, &NoProgress).unwrap_err();
        assert!(matches!(e, CoreError::InvalidParameter(_)), "{p:?}: {e}");
        println!("{e}");
    }
    let flat = volume_u8([8, 8, 1], Geometry::default(), |x, y, _| (x + y) as u8);
    assert!(precompute(&flat, &small(3.0), &NoProgress).is_err(), "one slice: no illumination grid");
    assert!(reference_histogram(&vol, [8, 0, 0], &small(3.0)).is_err());
    assert!(Packing::from_counts(vec![1, 2, 3], 4).is_err());
    // A packing whose public fields disagree is refused, not indexed out of bounds.
    let good = Packing::new(&vol, &small(3.0)).unwrap();
    good.check().unwrap();
    for bad in [
        Packing { counts: vec![], ..good.clone() },
        Packing { packed_bins: 9, ..good.clone() },
        Packing { map: good.map.iter().rev().copied().collect(), ..good.clone() },
    ] {
        assert!(histograms(&vol, &small(3.0), &bad, &NoProgress).is_err());
    }
    // A radius below the spacing holds no neighbour.
    let coarse =
        volume_u8([8, 8, 8], Geometry::with_spacing(DVec3::new(1.0, 3.0, 3.0)), |x, y, z| noise(x, y, z, 7));
    let p = DaoParams { radius: 1.0, ..small(1.0) };
    assert!(Kernel::new(&coarse, &p).is_ok(), "x neighbours at 1 reference length count");
    let constant = volume_u8([6, 6, 6], Geometry::default(), |_, _, _| 7);
    let pre = precompute(&constant, &small(2.0), &NoProgress).unwrap();
    assert!(pre.clusters() >= 1);
}

#[test]
fn packing_splits_where_the_mass_is() {
    // 8 fine bins, all voxels in bins 0 and 1: the first split separates them from the rest,
    // the packing is monotone and covers every fine bin.
    let p = Packing::from_counts(vec![500, 500, 0, 0, 0, 0, 0, 0], 4).unwrap();
    println!("map {:?}", p.map);
    assert_eq!(p.packed_bins, 4);
    assert!(p.map.windows(2).all(|w| w[1] >= w[0]));
    assert_ne!(p.map[0], p.map[1], "the two full bins are apart");
    assert_eq!(p.map[7], 3);
    assert_eq!(p.fine_range(p.map[0] as usize), 0..1);
    let packed = p.pack(&[1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0]);
    assert_eq!(packed.iter().sum::<f64>(), 36.0);
}

// ---------------------------------------------------------------------------------------------
// Real data
// ---------------------------------------------------------------------------------------------

#[test]
fn on_a_real_ct_histograms_clusters_and_packing_stay_within_their_bounds() {
    // The VTK headsq CT at quarter resolution (64×64×93, spacing 3.2×3.2×1.5: the sphere is an
    // ellipsoid of 15×15×33 voxels), r = 16, b = 8, j = 16, m = 2048, τ = the auto preset.
    let Some(path) = lumivol_io::testdata::shared_file("ct/headsq_quarter.nhdr", "dao real CT") else {
        return;
    };
    let vol = lumivol_io::load(&path, &Default::default()).unwrap();
    let params = DaoParams::default();
    let packing = Packing::new(&vol, &params).unwrap();
    let hist = histograms(&vol, &params, &packing, &NoProgress).unwrap();
    let pre = DaoPrecomp::from_histograms(
        &vol,
        &params,
        cache_key(&vol, &params).unwrap(),
        packing.clone(),
        &hist,
        &NoProgress,
    )
    .unwrap();
    let l = lut(&vol, &lumivol_core::presets::auto(&vol.histogram(256)));
    let terms = pre.bin_terms(&l).unwrap();
    let table = pre.cluster_table(&l).unwrap();
    // τ per fine bin: the same definition over the identity packing.
    let identity = Packing::from_counts(packing.counts.clone(), packing.counts.len()).unwrap();
    let fine_terms = lumivol_cpu::illum::dao::modulate::bin_terms(&identity, vol.raw_range(), &l).unwrap();
    let d = vol.dims();
    let (mut worst_hist, mut pack_err, mut pack_max, mut count) = (0.0f64, 0.0f64, 0.0f64, 0);
    for k in 0..60 {
        let p = [(k * 17 + 5) % d[0], (k * 29 + 11) % d[1], (k * 13 + 7) % d[2]];
        let i = linear(d, p);
        let fine = reference_histogram(&vol, p, &params).unwrap();
        for (a, b) in packing.pack(&fine).iter().zip(hist.weights(i)) {
            worst_hist = worst_hist.max((a - b).abs() / hist.weight_sum);
        }
        let fr: Vec<f32> = fine.iter().map(|&h| (h / hist.weight_sum) as f32).collect();
        let unpacked = env_terms(&fine_terms, &fr)[3] as f64;
        let packed = env_terms(&terms, &hist.fractions(i))[3] as f64;
        pack_err += (unpacked - packed).abs();
        pack_max = pack_max.max((unpacked - packed).abs());
        count += 1;
    }
    let mut d_o: Vec<f64> = pre
        .ids()
        .iter()
        .enumerate()
        .map(|(i, &id)| (env_terms(&terms, &hist.fractions(i))[3] - table[id as usize][3]).abs() as f64)
        .collect();
    let mean_o = d_o.iter().sum::<f64>() / d_o.len() as f64;
    d_o.sort_by(f64::total_cmp);
    let p99 = d_o[d_o.len() * 99 / 100];
    println!(
        "headsq: {} clusters; |fast − loop|/W ≤ {worst_hist:.2e} (60 voxels); packing |ΔO_env| mean {:.2e} max \
         {pack_max:.2e}; clustering |ΔO_env| mean {mean_o:.2e} p99 {p99:.2e}",
        pre.clusters(),
        pack_err / count as f64
    );
    // Bounds: the clustering's mean error in
    // O_env ∈ [0, 2] below 0.012 and its 99th percentile below 0.06 (measured 8.7e-3 and
    // 4.9e-2: 186 voxels a cluster, fewer equal histograms than in a CT with much air; 8
    // refinement steps with 16 neighbours gain only 4 %); the packing (16 bins for 256)
    // below 0.002 on average and 0.01 at most (measured 9.75e-4 and 4.79e-3, 2026-12-20); the
    // fast histograms within 1.5e-5 of W (measured 7.61e-6). Deterministic (seeded training).
    assert!(worst_hist < 1.5e-5, "{worst_hist}");
    assert!(mean_o < 0.012 && p99 < 0.06, "{mean_o} {p99}");
    assert!(pack_err / (count as f64) < 0.002, "{}", pack_err / count as f64);
    assert!(pack_max < 0.01, "{pack_max}");
}
