//! OME-Zarr throughput: convert (write a multiscale store) and read a level back, for NGFF
//! 0.5, 0.5 sharded and 0.4, on a generated u16 volume (a smooth field plus noise, about as
//! compressible as CT). Prints a Markdown table (BENCHMARKS.md, "OME-Zarr").
//!
//! `cargo run --profile test -p lumivol-zarr --example zarr_bench [EDGE] [DIR]`
//! (EDGE voxels per axis, default 256; DIR for the stores, default a temporary folder).

use lumivol_core::progress::NoProgress;
use lumivol_core::{Geometry, Limits, Volume, VoxelData};
use lumivol_zarr::{info::stored_bytes, NgffVersion, OmeZarr, Selection, WriteOptions};
use std::time::Instant;

fn generated(n: usize) -> Volume {
    let mut v = Vec::with_capacity(n * n * n);
    let mut seed = 0x2545_f491_u32;
    let c = n as f64 / 2.0;
    for z in 0..n {
        for y in 0..n {
            for x in 0..n {
                seed = seed.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
                let r = ((x as f64 - c).powi(2) + (y as f64 - c).powi(2) + (z as f64 - c).powi(2)).sqrt() / c;
                let body = if r < 0.8 {
                    1000.0 + 800.0 * (x as f64 * 0.05).sin() * (y as f64 * 0.07).cos()
                } else {
                    0.0
                };
                v.push((body + (seed >> 26) as f64) as u16);
            }
        }
    }
    Volume::new([n; 3], VoxelData::U16(v.into()), Geometry::default()).expect("volume")
}

fn best<T>(runs: usize, mut f: impl FnMut() -> T) -> (f64, T) {
    let mut best = f64::INFINITY;
    let mut out = None;
    for _ in 0..runs {
        let t = Instant::now();
        let r = f();
        best = best.min(t.elapsed().as_secs_f64());
        out = Some(r);
    }
    (best, out.expect("one run"))
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let n: usize = args.next().map_or(Ok(256), |a| a.parse())?;
    let tmp = tempfile::tempdir()?;
    let dir = args.next().map_or_else(|| tmp.path().to_path_buf(), std::path::PathBuf::from);
    let vol = generated(n);
    let mib = vol.byte_size() as f64 / 1048576.0;
    println!("{n}³ u16 ({mib:.0} MiB), {} threads, best of 3\n", rayon::current_num_threads());
    println!(
        "| store | chunks | write (all levels) | stored | read level 0 | read level 1 | read a 64³ box |"
    );
    println!("|---|---|---|---|---|---|---|");
    let variants = [
        ("NGFF 0.5", WriteOptions::default()),
        ("NGFF 0.5 sharded", WriteOptions { chunk: 32, shard: Some(4), ..WriteOptions::default() }),
        ("NGFF 0.4", WriteOptions { version: NgffVersion::V04, ..WriteOptions::default() }),
    ];
    for (i, (name, opts)) in variants.iter().enumerate() {
        let mut k = 0;
        let (tw, _) = best(3, || {
            k += 1;
            let out = dir.join(format!("bench{i}_{k}.ome.zarr"));
            lumivol_zarr::write(&vol, &out, opts, &NoProgress).expect("write");
        });
        let out = dir.join(format!("bench{i}_1.ome.zarr"));
        let stored = stored_bytes(&out) as f64 / 1048576.0;
        let z = OmeZarr::open(&out)?;
        let read = |level| {
            z.read_level(&Selection { level, ..Selection::default() }, &Limits::default()).expect("read")
        };
        let (t0, (v, _)) = best(3, || read(0));
        assert_eq!(v.data(), vol.data());
        let (t1, _) = best(3, || read(1));
        let (tb, _) =
            best(3, || z.read_box(&Selection::default(), [100, 100, 100], [64, 64, 64]).expect("box"));
        let chunks = match opts.shard {
            Some(s) => format!("{0}³ in {1}³ shards", opts.chunk, opts.chunk * s),
            None => format!("{}³", opts.chunk),
        };
        println!(
            "| {name} | {chunks} | {:.2} s ({:.0} MiB/s) | {stored:.1} MiB ({:.1}:1) | {:.3} s ({:.0} MiB/s) | {:.3} s | {:.1} ms |",
            tw,
            mib / tw,
            mib / stored,
            t0,
            mib / t0,
            t1,
            tb * 1e3
        );
    }
    Ok(())
}
