use super::*;
use crate::tf::{TfLut, TfSpace, TransferFunction};

/// An f32 volume of `dims` with `f(x, y, z)` at voxel centres.
pub(crate) fn field(dims: [usize; 3], f: impl Fn(f32, f32, f32) -> f32) -> Arc<Volume> {
    Arc::new(crate::phantom::from_fn(dims, f).unwrap())
}

/// A τ over raw values: transparent below `from`, a colour ramp with opacity above.
pub(crate) fn ramp(from: f64, to: f64) -> TransferFunction {
    TransferFunction {
        name: "ramp".into(),
        space: TfSpace::Value,
        color: vec![[from, 0.1, 0.2, 0.9], [to, 1.0, 0.8, 0.1]],
        opacity: vec![[from, 0.0], [to, 0.6]],
        emission: vec![],
    }
}

/// Blobs on a zero background, with partial blocks at the far faces (48×40×36 in 16³).
fn blobs() -> Arc<Volume> {
    field([48, 40, 36], |x, y, z| {
        let r = ((x - 14.0).powi(2) + (y - 20.0).powi(2) + (z - 18.0).powi(2)).sqrt();
        let s = ((x - 36.0).powi(2) + (y - 12.0).powi(2) + (z - 20.0).powi(2)).sqrt();
        (100.0 * (1.0 - r / 12.0)).max(0.0) + (60.0 * (1.0 - s / 7.0)).max(0.0) + 0.3 * (x * 0.7).sin()
    })
}

#[test]
fn levels_are_means_placed_at_their_centres() {
    // A linear field: the mean over a cell equals the field at the cell's centre, so every
    // level's sample equals f at the position the module's docs give it.
    let f = |x: f32, y: f32, z: f32| 2.0 * x + 3.0 * y - z + 100.0;
    let vol = field([32, 32, 32], f);
    let mr = MultiresVolume::build_serial(vol, BlockSize::B16).unwrap();
    let lay = *mr.layout();
    assert_eq!((lay.grid, lay.levels), ([2, 2, 2], 5));
    for b in 0..lay.block_count() {
        let o = lay.coords(b).map(|c| (c * 16) as f32);
        for l in 1..lay.levels {
            let s = lay.samples(l);
            let h = (1usize << l) as f32;
            for (j, &v) in mr.level(b, l).iter().enumerate() {
                let i = [j % s, (j / s) % s, j / (s * s)];
                let p = [0, 1, 2].map(|a| o[a] - 0.5 + (i[a] as f32 + 0.5) * h);
                assert!((v - f(p[0], p[1], p[2])).abs() < 1e-3, "block {b} level {l} sample {i:?}");
            }
        }
        let st = &mr.stats()[b];
        assert_eq!(st.rms[0], 0.0);
        assert!(st.rms.windows(2).take(lay.levels - 1).all(|w| w[0] <= w[1]), "{:?}", st.rms);
        assert_eq!(st.hist.iter().map(|&h| h as usize).sum::<usize>(), 4096);
    }
}

#[test]
fn partial_blocks_count_only_their_voxels() {
    let mr = MultiresVolume::build_serial(blobs(), BlockSize::B16).unwrap();
    let lay = *mr.layout();
    assert_eq!(lay.grid, [3, 3, 3]);
    let total: usize = mr.stats().iter().map(|s| s.hist.iter().map(|&h| h as usize).sum::<usize>()).sum();
    assert_eq!(total, 48 * 40 * 36);
    // The level-0 sample of the last block repeats the last voxel.
    assert_eq!(mr.sample_at_level(0, [100, 39, 35]), mr.sample_at_level(0, [47, 39, 35]));
}

#[test]
fn an_unlimited_budget_selects_full_resolution_and_transparent_blocks_are_empty() {
    let vol = blobs();
    let mr = MultiresVolume::build_serial(vol.clone(), BlockSize::B8).unwrap();
    let lay = *mr.layout();
    let lut = TfLut::for_volume(&ramp(20.0, 100.0), &vol).unwrap();
    let sel = select(&mr, &lut, LodBudget::Unlimited, Interblock::Blend).unwrap();
    for b in 0..sel.levels.len() {
        let st = &mr.stats()[b];
        // Transparent exactly when the bordered range lies below τ's first opaque value (away
        // from it by more than the lookup table's resolution).
        if (st.range[1] - 20.0).abs() > 0.1 {
            assert_eq!(sel.transparent[b], st.range[1] < 20.0, "block {b}: {:?}", st.range);
        }
        // Empty exactly when it and its neighbours are transparent.
        let c = lay.coords(b).map(|v| v as i64);
        let around = (0..27).all(|k| {
            let n = [c[0] + k % 3 - 1, c[1] + (k / 3) % 3 - 1, c[2] + k / 9 - 1];
            (0..3).any(|a| n[a] < 0 || n[a] >= lay.grid[a] as i64)
                || sel.transparent[lay.linear(n.map(|v| v as usize))]
        });
        assert_eq!(sel.empty[b], sel.transparent[b] && around, "block {b}");
        assert_eq!(sel.flags(b) & EMPTY_FLAG != 0, sel.empty[b]);
        // Every stored block whole, the transparent ones beside visible blocks too.
        if !sel.empty[b] {
            assert_eq!(sel.levels[b], 0, "block {b}");
        }
    }
    let skin = (0..sel.levels.len()).filter(|&b| sel.transparent[b] && !sel.empty[b]).count();
    assert!(
        sel.empty_blocks > 0 && skin > 0,
        "empty {}, transparent beside visible {skin}",
        sel.empty_blocks
    );
    assert_eq!(sel.error, 0.0);
}

#[test]
fn the_budget_holds_and_the_error_falls_as_it_grows() {
    let vol = blobs();
    let mr = MultiresVolume::build_serial(vol.clone(), BlockSize::B8).unwrap();
    let lut = TfLut::for_volume(&ramp(5.0, 90.0), &vol).unwrap();
    for layout in [Interblock::Blend, Interblock::Padded] {
        let mut last = f64::INFINITY;
        let mut lowest_budget_error = None;
        for k in 0..40 {
            let budget = 5000 + k * 3500;
            let sel = select(&mr, &lut, LodBudget::Bytes(budget * 4), layout).unwrap();
            assert!(sel.samples <= budget, "{} > {budget}", sel.samples);
            // The samples the selection counts are the slots' samples.
            let counted: u64 = sel.levels.iter().map(|&l| layout.slot_samples(8 >> l) as u64).sum();
            assert_eq!(counted, sel.samples);
            assert!(sel.error <= last + 1e-6 * last.max(1.0), "budget {budget}: {} after {last}", sel.error);
            last = sel.error;
            lowest_budget_error.get_or_insert(sel.error);
        }
        assert!(last < 0.2 * lowest_budget_error.unwrap(), "{layout}: the error hardly fell");
    }
    // Below one sample per block: refused with the reason.
    let e = select(&mr, &lut, LodBudget::Bytes(40), Interblock::Blend).unwrap_err();
    assert!(e.to_string().contains("coarsest level"), "{e}");
}

#[test]
fn a_ratio_budget_is_a_data_reduction() {
    let vol = blobs();
    let mr = MultiresVolume::build_serial(vol.clone(), BlockSize::B8).unwrap();
    let lut = TfLut::for_volume(&ramp(5.0, 90.0), &vol).unwrap();
    let sel = select(&mr, &lut, LodBudget::ratio(8.0).unwrap(), Interblock::Blend).unwrap();
    let full = mr.layout().full_voxels();
    assert!(sel.samples * 8 <= full);
    assert!(sel.samples * 10 > full, "{} of {full}: the budget was not used", sel.samples);
    assert!(LodBudget::ratio(0.5).is_err() && LodBudget::ratio(f64::NAN).is_err());
}

#[test]
fn sizes_parse() {
    assert_eq!(LodBudget::parse_bytes("256MiB").unwrap(), LodBudget::Bytes(256 << 20));
    assert_eq!(LodBudget::parse_bytes("1.5 GB").unwrap(), LodBudget::Bytes(1_500_000_000));
    assert_eq!(LodBudget::parse_bytes("4096").unwrap(), LodBudget::Bytes(4096));
    for bad in ["", "MiB", "12 parsecs", "-3MiB", "0", "1e30"] {
        assert!(LodBudget::parse_bytes(bad).is_err(), "{bad:?}");
    }
}

#[test]
fn an_update_repacks_only_the_blocks_whose_level_changed() {
    let vol = blobs();
    let mr = MultiresVolume::build_serial(vol.clone(), BlockSize::B8).unwrap();
    for layout in [Interblock::Blend, Interblock::Padded] {
        let lut_a = TfLut::for_volume(&ramp(5.0, 90.0), &vol).unwrap();
        let lut_b = TfLut::for_volume(&ramp(40.0, 60.0), &vol).unwrap();
        let a = select(&mr, &lut_a, LodBudget::Ratio(6.0), layout).unwrap();
        let b = select(&mr, &lut_b, LodBudget::Ratio(6.0), layout).unwrap();
        let mut atlas = Atlas::new(&mr, &a, layout).unwrap();
        let up = atlas.update(&mr, &b).unwrap();
        let changed = a.levels.iter().zip(&b.levels).filter(|(x, y)| x != y).count();
        assert!(changed > 0);
        assert!(!up.full);
        assert_eq!(up.repacked, changed);
        assert_eq!(up.ranges.len(), changed);
        // Every block holds what a fresh pack of the same selection holds.
        let fresh = Atlas::new(&mr, &b, layout).unwrap();
        for blk in 0..b.levels.len() {
            let (e1, e2) = (atlas.index()[blk], fresh.index()[blk]);
            assert_eq!(e1[1], e2[1], "entry of block {blk}");
            let n = layout.slot_samples(8 >> b.levels[blk]);
            assert_eq!(
                &atlas.data()[e1[0] as usize..e1[0] as usize + n],
                &fresh.data()[e2[0] as usize..e2[0] as usize + n]
            );
        }
        // The same selection again writes nothing.
        let again = atlas.update(&mr, &b).unwrap();
        assert_eq!((again.repacked, again.index_changed), (0, 0));
    }
}

#[test]
fn padded_slots_hold_the_neighbours_samples_at_their_own_level() {
    let vol = blobs();
    let mr = MultiresVolume::build_serial(vol.clone(), BlockSize::B16).unwrap();
    let lay = *mr.layout();
    let mut dst = vec![0f32; 18usize.pow(3)];
    let b = lay.linear([1, 1, 1]);
    atlas::write_block(&mr, &[], b, 0, Interblock::Padded, &mut dst);
    // Slot sample (0, 5, 5) is the voxel (15, 20, 20) of the left neighbour.
    assert_eq!(dst[18 * (5 + 18 * 5)], mr.volume().unwrap().value(15, 20, 20) as f32);
    // At level 2 (4 samples per edge), the border is the neighbour's level-2 sample.
    let mut d2 = vec![0f32; 6usize.pow(3)];
    atlas::write_block(&mr, &[], b, 2, Interblock::Padded, &mut d2);
    let left = mr.level(lay.linear([0, 1, 1]), 2);
    assert_eq!(d2[6 * (1 + 6)], left[3]);
    assert_eq!(d2[6 * (2 + 6 * 3)], left[3 + 4 * (1 + 4 * 2)]);
}

/// A scene written before the overlay existed reads it as off; the overlay round-trips.
#[test]
fn the_overlay_defaults_to_off_and_round_trips() {
    let mut old = serde_json::to_value(LodParams::with_budget(LodBudget::Ratio(8.0))).unwrap();
    old.as_object_mut().unwrap().remove("overlay").expect("the field is written");
    let p: LodParams = serde_json::from_value(old).unwrap();
    assert_eq!(p, LodParams::with_budget(LodBudget::Ratio(8.0)));
    assert!(!p.overlay);
    let on = LodParams { overlay: true, ..p };
    assert_eq!(serde_json::from_str::<LodParams>(&serde_json::to_string(&on).unwrap()).unwrap(), on);
}

/// The palette's hues are distinct: no two levels' colours are within 40° of hue.
#[test]
fn level_colors_have_distinct_hues() {
    let hue = |c: [f32; 3]| {
        let (r, g, b) = (c[0], c[1], c[2]);
        (3f32.sqrt() * (g - b)).atan2(2.0 * r - g - b).to_degrees()
    };
    for (i, &ci) in LEVEL_COLORS.iter().enumerate().take(MAX_LEVELS) {
        for (j, &cj) in LEVEL_COLORS.iter().enumerate().take(i) {
            let d = (hue(ci) - hue(cj)).rem_euclid(360.0);
            assert!(d.min(360.0 - d) > 40.0, "levels {i} and {j}: {d}°");
        }
    }
}
