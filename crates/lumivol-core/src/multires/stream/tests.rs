use super::*;
use crate::multires::tests::{field, ramp};
use crate::multires::{select, Atlas, Interblock, LodBudget};
use crate::progress::NoProgress;
use crate::tf::TfLut;

/// Two blobs over a faint ramp: 64×48×40 in 16³ blocks (partial blocks at the far faces).
fn blobs() -> Arc<Volume> {
    field([64, 48, 40], |x, y, z| {
        let r = ((x - 20.0).powi(2) + (y - 24.0).powi(2) + (z - 20.0).powi(2)).sqrt();
        let s = ((x - 48.0).powi(2) + (y - 14.0).powi(2) + (z - 22.0).powi(2)).sqrt();
        (100.0 * (1.0 - r / 14.0)).max(0.0) + (60.0 * (1.0 - s / 8.0)).max(0.0) + 0.05 * x
    })
}

/// The range of the voxels of block `c` (edge `bs`) and a border of `border` voxels.
fn voxel_range(vol: &Volume, c: [usize; 3], bs: usize, border: usize) -> (f32, f32) {
    let d = vol.dims();
    let r = |a: usize| (c[a] * bs).saturating_sub(border)..(c[a] * bs + bs + border).min(d[a]);
    let (mut lo, mut hi) = (f32::INFINITY, f32::NEG_INFINITY);
    for z in r(2) {
        for y in r(1) {
            for x in r(0) {
                let v = vol.value(x, y, z) as f32;
                lo = lo.min(v);
                hi = hi.max(v);
            }
        }
    }
    (lo, hi)
}

fn open(vol: &Arc<Volume>, budget: u64) -> (Arc<VolumeSource>, StreamedVolume) {
    let src = Arc::new(VolumeSource::new(vol.clone()));
    let sv = StreamedVolume::open(src.clone(), BlockSize::B16, budget, &NoProgress).unwrap();
    (src, sv)
}

fn lut_of(info: &VolumeInfo) -> TfLut {
    TfLut::new(&ramp(5.0, 100.0), info.raw_range, info.rescale, info.value_range()).unwrap()
}

#[test]
fn the_base_levels_are_the_in_memory_ones() {
    let vol = blobs();
    let mem = MultiresVolume::build_serial(vol.clone(), BlockSize::B16).unwrap();
    let (_, sv) = open(&vol, 1 << 20);
    let base = sv.base();
    assert!(base >= 1, "the base is never level 0");
    let sk = sv.skeleton().unwrap();
    for b in 0..mem.layout().block_count() {
        for l in base..mem.layout().levels {
            assert_eq!(sk.level(b, l), mem.level(b, l), "block {b} level {l}");
        }
        assert!(!sk.is_resident(b, base - 1));
        // The means are the 1³ level: exact. The range of the base samples (a border of one
        // base sample) lies inside the range of the voxels they average.
        let (e, m) = (&sk.stats()[b], &mem.stats()[b]);
        assert_eq!(e.mean, m.mean);
        let (lo, hi) = voxel_range(&vol, sk.layout().coords(b), 16, 1 << base);
        assert!(e.range[0] >= lo - 1e-4 && e.range[1] <= hi + 1e-4, "block {b}: {:?} in {lo}..{hi}", e.range);
        let inside: u32 = e.hist.iter().map(|&h| h as u32).sum();
        let voxels: u32 = m.hist.iter().map(|&h| h as u32).sum();
        assert_eq!(inside, voxels, "block {b}: the histogram weighs the voxels inside the volume");
        assert!(e.rms[..sk.layout().levels].windows(2).all(|w| w[0] <= w[1]), "rms grows with the level");
    }
}

#[test]
fn a_budget_too_small_for_the_base_is_refused() {
    let vol = blobs();
    let src = Arc::new(VolumeSource::new(vol));
    let err = StreamedVolume::open(src, BlockSize::B16, 1000, &NoProgress).unwrap_err();
    assert!(err.to_string().contains("too small"), "{err}");
}

#[test]
fn snapshots_fall_back_to_held_levels_then_converge_to_the_selection() {
    let vol = blobs();
    let (src, sv) = open(&vol, 8 << 20);
    let sk = sv.skeleton().unwrap();
    let lut = lut_of(sv.info());
    let sel = select(&sk, &lut, LodBudget::Unlimited, Interblock::Blend).unwrap();
    let (_, now) = sv.snapshot(&sel.levels).unwrap();
    for (b, (&want, &got)) in sel.levels.iter().zip(&now).enumerate() {
        assert_eq!(got as usize, (want as usize).max(sv.base()), "block {b} before any read");
    }
    let (errors, _) = select::level_errors(&sk, &lut, &select::lab_table(&lut));
    let opened = src.reads();
    let near = |b: usize| 1.0 / (1.0 + b as f32);
    let plan = sv.plan(&sel, &errors, Some(&near));
    assert!(!plan.is_empty());
    let wanted =
        sel.levels.iter().enumerate().filter(|&(b, &l)| !sel.empty[b] && (l as usize) < sv.base()).count();
    assert_eq!(plan.len(), wanted, "one read per block below the base");
    // Most wanted first: gain times weight falls along the plan.
    let gain = |k: BlockKey| errors[k.0 as usize][sv.base()] - errors[k.0 as usize][k.1 as usize];
    let score = |k: BlockKey| gain(k) * near(k.0 as usize);
    assert!(gain(plan[0]) > 0.0);
    assert!(plan.windows(2).all(|w| score(w[0]) >= score(w[1])));
    let half = plan.len() / 2;
    sv.fetch(&plan[..half], &NoProgress).unwrap();
    let (_, mid) = sv.snapshot(&sel.levels).unwrap();
    let done = mid.iter().zip(&sel.levels).filter(|(a, b)| a == b).count();
    assert!(done > now.iter().zip(&sel.levels).filter(|(a, b)| a == b).count());
    let rest = sv.plan(&sel, &errors, None);
    assert_eq!(rest.len(), plan.len() - half, "the plan asks only for what is missing");
    sv.fetch(&rest, &NoProgress).unwrap();
    assert!(sv.plan(&sel, &errors, None).is_empty());
    let (mr, last) = sv.snapshot(&sel.levels).unwrap();
    assert_eq!(last, sel.levels, "every block at its selected level once read");
    assert_eq!(src.reads() - opened, plan.len() as u64, "no block read twice");
    // Packed, the streamed blocks are the in-memory ones, sample for sample.
    let mem = MultiresVolume::build_serial(vol.clone(), BlockSize::B16).unwrap();
    let a = Atlas::new(&mr, &sel, Interblock::Blend).unwrap();
    let b = Atlas::new(&mem, &sel, Interblock::Blend).unwrap();
    assert_eq!(a.index(), b.index());
    assert_eq!(a.data(), b.data());
}

#[test]
fn packing_a_block_not_read_is_refused() {
    let vol = blobs();
    let (_, sv) = open(&vol, 8 << 20);
    let sk = sv.skeleton().unwrap();
    let sel = Selection::forced(&sk, Interblock::Blend, |_| 0);
    let err = Atlas::new(&sk, &sel, Interblock::Blend).unwrap_err();
    assert!(err.to_string().contains("not held"), "{err}");
    let coarse = Selection::forced(&sk, Interblock::Padded, |_| sv.base() as u8);
    let err = Atlas::new(&sk, &coarse, Interblock::Padded).unwrap_err();
    assert!(err.to_string().contains("padded"), "{err}");
}

#[test]
fn resident_bytes_never_exceed_the_budget_and_old_blocks_go_first() {
    let vol = blobs();
    let budget = 300 << 10;
    let (_, sv) = open(&vol, budget);
    let n = sv.layout().block_count();
    let block = 16 * 16 * 16 * 4u64;
    assert!(sv.cache_budget() < n as u64 * block, "the budget holds fewer than all full-resolution blocks");
    for b in 0..n {
        sv.fetch(&[(b as u32, 0)], &NoProgress).unwrap();
        let c = sv.counters();
        assert!(c.resident_bytes <= budget, "{} > {budget}", c.resident_bytes);
    }
    let c = sv.counters();
    assert!(c.peak_bytes <= budget && c.evicted > 0, "{c:?}");
    assert_eq!(c.blocks_read, n as u64);
    // The last blocks read are held, the first ones were evicted.
    let mut want = vec![sv.base() as u8; n];
    want[n - 1] = 0;
    want[0] = 0;
    let (_, got) = sv.snapshot(&want).unwrap();
    assert_eq!(got[n - 1], 0);
    assert_eq!(got[0] as usize, sv.base());
}

/// A source whose block 3 fails to read below the base.
struct Flaky(VolumeSource);
impl BlockSource for Flaky {
    fn info(&self) -> &VolumeInfo {
        self.0.info()
    }
    fn read_block(&self, layout: &BlockLayout, b: usize, l: usize) -> Result<Vec<f32>> {
        if b == 3 && l == 0 {
            return Err(CoreError::InvalidVolume("chunk 3 is truncated".into()));
        }
        self.0.read_block(layout, b, l)
    }
}

#[test]
fn a_block_that_fails_is_reported_drawn_coarser_and_not_asked_again() {
    let vol = blobs();
    let sv =
        StreamedVolume::open(Arc::new(Flaky(VolumeSource::new(vol))), BlockSize::B16, 8 << 20, &NoProgress)
            .unwrap();
    let r = sv.fetch(&[(2, 0), (3, 0)], &NoProgress).unwrap();
    assert_eq!(r.read, 1);
    assert_eq!(r.failed.len(), 1);
    assert!(r.failed[0].1.contains("truncated"));
    assert_eq!(sv.counters().failed, 1);
    let sk = sv.skeleton().unwrap();
    let sel = Selection::forced(&sk, Interblock::Blend, |_| 0);
    assert!(!sv.plan(&sel, &[[0.0; MAX_LEVELS]; 0], None).contains(&(3, 0)));
    let (_, now) = sv.snapshot(&sel.levels).unwrap();
    assert_eq!((now[2], now[3] as usize), (0, sv.base()));
}
