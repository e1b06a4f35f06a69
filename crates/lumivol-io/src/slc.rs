//! VolVis SLC (`.slc`) volumes: 8-bit voxels, optionally run-length encoded per slice.
//!
//! Layout, as the VolVis 2.1 file format description gives it and VTK's `vtkSLCReader` reads
//! it (and as `sim/neghip.slc` is laid out, checked byte by byte): an ASCII header of
//! whitespace-separated numbers `magic(11111) xdim ydim zdim bits(8)`, `xspacing yspacing
//! zspacing`, `unit_type data_origin data_modification compression(0 none, 1 RLE)`, then the
//! icon: `icon_width icon_height X` followed by `icon_width·icon_height` bytes each of red, green
//! and blue. Then `zdim` slices of `xdim·ydim` bytes, x fastest. Uncompressed slices follow one
//! another directly; an RLE slice is preceded by its compressed size in ASCII and an `X`
//! (`"71 X"`), then that many bytes of runs: a byte `c`, `count = c & 0x7f`; `count == 0` ends
//! the slice; `c & 0x80` copies the next `count` bytes, otherwise the next byte is repeated
//! `count` times.
//!
//! Supported: 8 bits per voxel, compression 0 and 1. Refused ([`IoError::Unsupported`]): other
//! bit depths and compressions. The unit type is not applied (spacing is taken as millimetres);
//! the axes are lumivol's LPS axes, origin at zero.

use crate::files::read_file;
use crate::util::bad;
use crate::vtk_legacy::geometry;
use crate::{IoError, Result};
use lumivol_core::{Limits, ScalarType, Volume, VoxelData};
use std::path::Path;

const FORMAT: &str = "SLC";

/// The magic number opening every SLC file.
const MAGIC: u32 = 11111;

/// Reads a VolVis SLC file.
pub fn read(path: &Path, limits: &Limits) -> Result<Volume> {
    parse(&read_file(path)?, limits)
}

/// Parses the bytes of an SLC file.
pub(crate) fn parse(bytes: &[u8], limits: &Limits) -> Result<Volume> {
    let mut c = Cursor { b: bytes, pos: 0 };
    if c.num::<u32>("magic number").ok() != Some(MAGIC) {
        return Err(bad(FORMAT, format!("not an SLC file (no magic number {MAGIC})")));
    }
    let dims = [c.num::<usize>("x size")?, c.num("y size")?, c.num("z size")?];
    let bits: u32 = c.num("bits per voxel")?;
    let spacing = [c.num::<f64>("x spacing")?, c.num("y spacing")?, c.num("z spacing")?];
    let (_unit, _origin, _modification): (i64, i64, i64) =
        (c.num("unit")?, c.num("origin")?, c.num("modification")?);
    let compression: i64 = c.num("compression")?;
    if bits != 8 {
        return Err(IoError::Unsupported { format: FORMAT, msg: format!("{bits} bits per voxel (only 8)") });
    }
    if compression != 0 && compression != 1 {
        return Err(IoError::Unsupported {
            format: FORMAT,
            msg: format!("compression {compression} (0 or 1)"),
        });
    }
    let count = limits.check(dims, ScalarType::U8)?;
    let (iw, ih): (usize, usize) = (c.num("icon width")?, c.num("icon height")?);
    c.marker()?;
    let icon = iw.checked_mul(ih).and_then(|n| n.checked_mul(3));
    let icon =
        icon.filter(|&n| n <= c.rest().len()).ok_or_else(|| bad(FORMAT, "icon is larger than the file"))?;
    c.pos += icon;

    let plane = dims[0] * dims[1];
    let voxels = if compression == 0 {
        let rest = c.rest();
        if rest.len() < count {
            return Err(IoError::Truncated {
                format: FORMAT,
                expected: count as u64,
                found: rest.len() as u64,
            });
        }
        rest[..count].to_vec()
    } else {
        // Room for what the runs present can decode to (two bytes give at most 127), not for
        // the header's claim.
        let mut out = Vec::with_capacity(count.min(c.rest().len().saturating_mul(64)));
        for z in 0..dims[2] {
            let truncated =
                || IoError::Truncated { format: FORMAT, expected: count as u64, found: out.len() as u64 };
            if c.rest().iter().all(|b| b.is_ascii_whitespace()) {
                return Err(truncated());
            }
            let size: usize = c.num("compressed slice size")?;
            c.marker()?;
            let runs = c.rest().get(..size).ok_or_else(truncated)?;
            c.pos += size;
            let before = out.len();
            rle_decode(runs, plane, &mut out);
            if out.len() - before != plane {
                return Err(bad(
                    FORMAT,
                    format!("slice {z}: runs decode to {} bytes, {plane} expected", out.len() - before),
                ));
            }
        }
        out
    };
    Ok(Volume::new(dims, VoxelData::U8(voxels.into()), geometry(spacing, [0.0; 3], IDENTITY))?)
}

const IDENTITY: [[f64; 3]; 3] = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];

/// Appends the decoded runs to `out`, stopping at the end marker, the end of the input, or
/// once more than `max` bytes would have been written (so the caller sees the mismatch).
fn rle_decode(runs: &[u8], max: usize, out: &mut Vec<u8>) {
    let (start, mut i) = (out.len(), 0);
    while let Some(&c) = runs.get(i) {
        let n = (c & 0x7f) as usize;
        if n == 0 {
            return;
        }
        if out.len() - start + n > max {
            out.resize(start + max + 1, 0); // flag the overflow without writing more
            return;
        }
        if c & 0x80 != 0 {
            let lit = &runs[(i + 1).min(runs.len())..(i + 1 + n).min(runs.len())];
            out.extend_from_slice(lit);
            i += 1 + n;
        } else {
            match runs.get(i + 1) {
                Some(&v) => out.resize(out.len() + n, v),
                None => return,
            }
            i += 2;
        }
    }
}

/// A read position in the file's bytes.
struct Cursor<'a> {
    b: &'a [u8],
    pos: usize,
}

impl<'a> Cursor<'a> {
    fn rest(&self) -> &'a [u8] {
        self.b.get(self.pos..).unwrap_or(&[])
    }

    fn skip_space(&mut self) {
        self.pos += self.rest().iter().take_while(|b| b.is_ascii_whitespace()).count();
    }

    /// The next ASCII number (at most 32 characters).
    fn num<T: std::str::FromStr>(&mut self, what: &str) -> Result<T> {
        self.skip_space();
        let rest = self.rest();
        let len = rest.iter().take(33).take_while(|b| !b.is_ascii_whitespace()).count();
        let word = std::str::from_utf8(&rest[..len]).ok().filter(|w| !w.is_empty() && len <= 32);
        let v = word.and_then(|w| w.parse().ok());
        let v = v.ok_or_else(|| bad(FORMAT, format!("{what}: expected a number")))?;
        self.pos += len;
        Ok(v)
    }

    /// The `X` that ends the icon size and every compressed-slice size.
    fn marker(&mut self) -> Result<()> {
        self.skip_space();
        if self.rest().first() != Some(&b'X') {
            return Err(bad(FORMAT, "expected the 'X' marker after a size"));
        }
        self.pos += 1;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const L: Limits = Limits { max_voxels: 1 << 31, max_bytes: 8 << 30 };

    /// Runs of the VolVis encoding: repeats for runs of 3 or more, literals otherwise.
    fn rle_encode(data: &[u8]) -> Vec<u8> {
        let mut out = Vec::new();
        let mut i = 0;
        while i < data.len() {
            let run = data[i..].iter().take(127).take_while(|&&b| b == data[i]).count();
            if run >= 3 {
                out.extend([run as u8, data[i]]);
                i += run;
            } else {
                let mut j = i;
                while j < data.len()
                    && j - i < 127
                    && !(j + 2 < data.len() && data[j] == data[j + 1] && data[j] == data[j + 2])
                {
                    j += 1;
                }
                out.push(0x80 | (j - i) as u8);
                out.extend(&data[i..j]);
                i = j;
            }
        }
        out.push(0);
        out
    }

    fn volume() -> ([usize; 3], Vec<u8>) {
        let dims = [5, 4, 3];
        let data = (0..60u32).map(|i| if i % 7 < 4 { 9 } else { (i * 37 % 256) as u8 }).collect();
        (dims, data)
    }

    fn write(dims: [usize; 3], data: &[u8], rle: bool) -> Vec<u8> {
        let mut f = format!(
            "{MAGIC}\n{} {} {} 8\n0.5 1.25 2.000000\n1 6 0 {}\n2 1 X",
            dims[0], dims[1], dims[2], rle as u8
        )
        .into_bytes();
        f.extend([255, 0, 10, 20, 30, 40]); // the 2x1 icon: red, green, blue planes
        for slice in data.chunks(dims[0] * dims[1]) {
            if rle {
                let runs = rle_encode(slice);
                f.extend(format!("{} X", runs.len()).bytes());
                f.extend(runs);
            } else {
                f.extend(slice);
            }
        }
        f
    }

    #[test]
    fn slc_round_trip_plain_and_rle() {
        let (dims, data) = volume();
        for rle in [false, true] {
            let v = parse(&write(dims, &data, rle), &L).unwrap();
            assert_eq!(v.dims(), dims);
            assert_eq!(v.data(), &VoxelData::U8(data.clone().into()));
            assert_eq!(v.geometry.spacing.to_array(), [0.5, 1.25, 2.0]);
        }
        // Runs of 127 and literals with bytes that look like markers or whitespace.
        let dims = [200, 3, 1];
        let data: Vec<u8> = (0..600).map(|i| if i < 300 { 7 } else { b"X \n\x80\x00"[i % 5] }).collect();
        assert_eq!(parse(&write(dims, &data, true), &L).unwrap().data(), &VoxelData::U8(data.into()));
    }

    #[test]
    fn slc_bad_input_is_an_error() {
        let (dims, data) = volume();
        for rle in [false, true] {
            let good = write(dims, &data, rle);
            for n in 0..good.len() {
                assert!(parse(&good[..n], &L).is_err(), "rle {rle} prefix {n}");
            }
        }
        let plain = write(dims, &data, false);
        assert!(matches!(parse(&plain[..plain.len() - 1], &L), Err(IoError::Truncated { .. })));
        // A slice whose runs overflow the plane, and one that decodes short.
        let mut f = write([2, 2, 1], &[], true);
        f.extend(b"3 X\x05\x01\x00");
        assert!(matches!(parse(&f, &L), Err(IoError::Format { .. })));
        let mut f = write([2, 2, 1], &[], true);
        f.extend(b"3 X\x03\x01\x00");
        assert!(matches!(parse(&f, &L), Err(IoError::Format { .. })));
        let huge = write([100000, 100000, 100000], &[], false);
        let e = parse(&huge, &L).unwrap_err();
        assert!(e.to_string().contains("limit"), "{e}");
        let e = parse(&String::from_utf8_lossy(&plain).replace(" 8\n", " 16\n").into_bytes(), &L);
        assert!(matches!(e, Err(IoError::Unsupported { .. })));
        let mut f = b"11111 2 2 1 8 1 1 1 1 6 0 1 999999999999 999999999999 X".to_vec();
        f.extend([0; 10]);
        assert!(matches!(parse(&f, &L), Err(IoError::Format { .. })));
        for garbage in [&b""[..], b"11112 1 1 1 8", b"\xff\xd8\xff\xe0 JFIF", b"11111 1 1"] {
            assert!(matches!(parse(garbage, &L), Err(IoError::Format { .. })), "{garbage:?}");
        }
    }

    #[test]
    fn slc_real_neghip() {
        let Some(p) = crate::testdata::shared_file("sim/neghip.slc", "slc_real_neghip") else { return };
        let v = read(&p, &Limits::default()).unwrap();
        assert_eq!(v.dims(), [66, 66, 66]);
        assert_eq!(v.scalar_type(), ScalarType::U8);
        assert_eq!(v.geometry.spacing.to_array(), [1.0; 3]);
        let r = v.raw_range();
        assert_eq!((r.min, r.max), (0.0, 255.0));
        // Reference facts from an independent Python decode of the RLE slices.
        let VoxelData::U8(d) = v.data() else { unreachable!() };
        assert_eq!(d.iter().map(|&x| x as u64).sum::<u64>(), 4824177);
        assert_eq!(d.iter().filter(|&&x| x > 0).count(), 121586);
        assert_eq!(d.iter().filter(|&&x| x > 100).count(), 14257);
        // A blob: every voxel on the six faces is 0, and the centre is denser than the mean.
        let face = |i: usize| [i % 66, i / 66 % 66, i / 4356].iter().any(|&c| c == 0 || c == 65);
        assert!(d.iter().enumerate().all(|(i, &x)| x == 0 || !face(i)));
        let vr = &v;
        let inner: u64 = (16..50)
            .flat_map(|z| (16..50).flat_map(move |y| (16..50).map(move |x| vr.value(x, y, z) as u64)))
            .sum();
        assert!(inner as f64 / 34f64.powi(3) > 3.0 * 16.78);
    }
}
