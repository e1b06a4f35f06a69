//! Writes a generated multiscale OME-Zarr store of any size chunk by chunk (never a level in
//! memory): the out-of-core benchmark's data (`bench/out_of_core.sh`, BENCHMARKS.md "Out of
//! core"). u16, NGFF 0.5, 64³ zstd chunks (level 1), a pyramid down to one chunk.
//!
//! The field: an ellipsoidal body of smooth tissue (1000 ± 400) with a lattice of denser
//! spheres (2500) inside, zero outside, plus 0–7 of noise inside, about as compressible as CT.
//! A coarse level's voxel is the field at its cell's centre (near the cell's mean).
//!
//! `cargo run --release -p lumivol-zarr --example big_store -- NX,NY,NZ OUT`

use lumivol_core::progress::Progress;
use lumivol_core::Geometry;
use lumivol_zarr::write::write_generated;
use lumivol_zarr::WriteOptions;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Instant;

/// Prints a line every 5 % of a level.
struct Dots {
    total: AtomicU64,
    done: AtomicU64,
    t: Instant,
}

impl Progress for Dots {
    fn start(&self, label: &str, total: u64) {
        self.total.store(total, Ordering::Relaxed);
        self.done.store(0, Ordering::Relaxed);
        eprintln!("{label}: {total} chunks ({:.0} s)", self.t.elapsed().as_secs_f64());
    }
    fn advance(&self, n: u64) {
        let d = self.done.fetch_add(n, Ordering::Relaxed) + n;
        let t = self.total.load(Ordering::Relaxed).max(1);
        if (d * 20 / t) != ((d - n) * 20 / t) {
            eprintln!("  {}% ({:.0} s)", d * 100 / t, self.t.elapsed().as_secs_f64());
        }
    }
}

fn field(dims: [usize; 3], l: usize, p: [usize; 3]) -> u16 {
    let s = (1usize << l) as f64;
    let q = [0, 1, 2].map(|a| (p[a] as f64 + 0.5) * s - 0.5);
    let u = [0, 1, 2].map(|a| 2.0 * q[a] / (dims[a] - 1) as f64 - 1.0);
    let r2 = u[0] * u[0] / 0.85 + u[1] * u[1] / 0.7 + u[2] * u[2] / 0.9;
    if r2 > 1.0 {
        return 0;
    }
    let tissue = 1000.0 + 400.0 * (q[0] * 0.011).sin() * (q[1] * 0.013).cos() + 200.0 * (q[2] * 0.02).sin();
    let cell = [0, 1, 2].map(|a| (q[a] / 96.0).fract() - 0.5);
    let bone = cell.iter().map(|c| c * c).sum::<f64>() < 0.04;
    let h = (p[0] as u32).wrapping_mul(0x9e37_79b1)
        ^ (p[1] as u32).wrapping_mul(0x85eb_ca77)
        ^ (p[2] as u32).wrapping_mul(0xc2b2_ae3d);
    let noise = (h.wrapping_mul(0x2545_f491) >> 29) as f64;
    ((if bone { 2500.0 } else { tissue }) + noise) as u16
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let usage = "usage: big_store NX,NY,NZ OUT";
    let dims: Vec<usize> = args.next().ok_or(usage)?.split(',').map(str::parse).collect::<Result<_, _>>()?;
    let dims: [usize; 3] = dims.try_into().map_err(|_| usage)?;
    let out = std::path::PathBuf::from(args.next().ok_or(usage)?);
    let opts = WriteOptions { zstd_level: 1, ..WriteOptions::default() };
    let t = Instant::now();
    let dots = Dots { total: AtomicU64::new(0), done: AtomicU64::new(0), t };
    let geo = Geometry::with_spacing(glam::DVec3::splat(0.5));
    let r = write_generated(&out, "big", dims, geo, &opts, &|l, p| field(dims, l, p), &dots)?;
    let gib = dims.iter().product::<usize>() as f64 * 2.0 / (1u64 << 30) as f64;
    println!(
        "wrote {} ({gib:.1} GiB of voxels at level 0, levels {:?}) in {:.1} s",
        out.display(),
        r.levels,
        t.elapsed().as_secs_f64()
    );
    Ok(())
}
