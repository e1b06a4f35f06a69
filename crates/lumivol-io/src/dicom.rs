//! A minimal DICOM reader: one series of single-frame, uncompressed, single-sample slices.
//!
//! [`read`] takes a directory (every file in it that looks like DICOM, whatever its name: the
//! 128-byte preamble + `DICM`, or a data set that starts with group 0002 or 0008; files of
//! other kinds and DICOM objects without image attributes, such as a DICOMDIR, are passed
//! over) or a single file.
//!
//! Encoding (DICOM PS3.5): data elements per section 7.1 (explicit VR with 2- or 4-byte
//! lengths, section 7.1.2; implicit VR, section 7.1.3, with the VRs of the attributes read taken
//! from a small dictionary, PS3.6), the file meta group in explicit VR little endian (PS3.10
//! section 7.1), sequences and items of defined or undefined length skipped per section 7.5
//! (and UN of undefined length per section 6.2.2). Transfer syntaxes (PS3.5 section 10 and
//! annex A): implicit VR little endian `1.2.840.10008.1.2`, explicit VR little endian
//! `1.2.840.10008.1.2.1` and explicit VR big endian `1.2.840.10008.1.2.2`; any other
//! (JPEG, JPEG-LS, JPEG 2000, RLE, deflate) is [`IoError::Unsupported`] naming the syntax.
//!
//! Attributes (PS3.3 section C.7.6.2 Image Plane, C.7.6.3 Image Pixel, C.11.1 Modality LUT):
//! slices are sorted by the projection of ImagePositionPatient onto the slice normal (row
//! cosine × column cosine from ImageOrientationPatient), else by InstanceNumber, else by file
//! name. The z spacing is the median step between sorted positions; a step more than 10% off
//! the median (a missing slice, duplicated positions, irregular spacing) is an error. Without
//! positions, or for a single slice, SpacingBetweenSlices, else SliceThickness, else 1 mm.
//! Geometry (LPS, as DICOM's patient coordinates are): direction columns are the row cosine
//! (index x, along a row), the column cosine (index y) and the normal (index z); spacing is
//! `(PixelSpacing[1], PixelSpacing[0], dz)` since PixelSpacing gives the row spacing first.
//! When the slice positions do not step along the normal (a gantry-tilted CT), index z takes
//! the direction in which they step, so every slice stays where its position says.
//! RescaleSlope/RescaleIntercept become the volume's [`Rescale`] and must agree between slices.
//! Voxels: 8, 16 or 32 bits allocated, unsigned or two's complement per PixelRepresentation.
//!
//! Refused: several series (the error lists their UIDs and slice counts), slices of different
//! size or bit depth, multi-frame objects, SamplesPerPixel other than 1, encapsulated pixel
//! data. Not applied: BitsStored masking, MONOCHROME1 inversion, VOI windowing.

use crate::files::read_file;
use crate::util::{bad, decode_voxels};
use crate::vtk_legacy::geometry;
use crate::{IoError, Result};
use lumivol_core::{Limits, Rescale, ScalarType, Volume};
use std::collections::BTreeMap;
use std::io::Read;
use std::path::Path;

const FORMAT: &str = "DICOM";
const UNDEFINED: u32 = 0xFFFF_FFFF;
const PIXEL_DATA: u32 = 0x7FE0_0010;
const ITEM: u32 = 0xFFFE_E000;
const ITEM_END: u32 = 0xFFFE_E00D;
const SEQ_END: u32 = 0xFFFE_E0DD;
const MAX_DEPTH: usize = 32;

/// Reads a DICOM series from a directory, or a single DICOM file.
pub fn read(path: &Path, limits: &Limits) -> Result<Volume> {
    let mut slices = Vec::new();
    if path.is_dir() {
        let io = |err| IoError::Io { path: path.to_path_buf(), err };
        let mut files = Vec::new();
        for entry in std::fs::read_dir(path).map_err(io)? {
            let p = entry.map_err(io)?.path();
            if p.is_file() && looks_like_dicom(&p)? {
                files.push(p);
            }
        }
        files.sort();
        for f in files {
            slices.extend(read_slice(&f, limits)?);
        }
        if slices.is_empty() {
            return Err(bad(FORMAT, format!("{}: no DICOM images in the directory", path.display())));
        }
    } else {
        let s = read_slice(path, limits)?;
        slices.push(s.ok_or_else(|| bad(FORMAT, format!("{}: not a DICOM image", path.display())))?);
    }
    assemble(slices, limits)
}

/// True if the file starts with the preamble and `DICM`, or with an element of group 0002/0008.
fn looks_like_dicom(p: &Path) -> Result<bool> {
    let mut head = Vec::with_capacity(132);
    let f = std::fs::File::open(p).map_err(|err| IoError::Io { path: p.to_path_buf(), err })?;
    f.take(132).read_to_end(&mut head).map_err(|err| IoError::Io { path: p.to_path_buf(), err })?;
    Ok(head.get(128..132) == Some(b"DICM") || (head.len() >= 8 && matches!(head[..2], [2, 0] | [8, 0])))
}

/// One image, as the reader keeps it.
struct Slice {
    file: String,
    rows: usize,
    cols: usize,
    ty: ScalarType,
    pixel_spacing: Option<[f64; 2]>,
    thickness: Option<f64>,
    between: Option<f64>,
    position: Option<[f64; 3]>,
    orientation: Option<[f64; 6]>,
    rescale: Rescale,
    series: String,
    instance: Option<i64>,
    /// The pixels, little-endian.
    pixels: Vec<u8>,
}

/// Reads one file; `None` for a DICOM object without image attributes (e.g. a DICOMDIR).
fn read_slice(path: &Path, limits: &Limits) -> Result<Option<Slice>> {
    let name = path.display().to_string();
    parse_slice(&read_file(path)?, &name, limits).map_err(|e| match e {
        IoError::Format { format, msg } => IoError::Format { format, msg: format!("{name}: {msg}") },
        IoError::Unsupported { format, msg } => {
            IoError::Unsupported { format, msg: format!("{name}: {msg}") }
        }
        e => e,
    })
}

/// Attribute values found at the top level of a data set.
#[derive(Default)]
struct Found<'a> {
    text: BTreeMap<u32, &'a [u8]>,
    pixels: Option<&'a [u8]>,
    le: bool,
}

impl Found<'_> {
    fn str(&self, tag: u32) -> Option<String> {
        let v = self.text.get(&tag)?;
        Some(String::from_utf8_lossy(v).trim_matches(|c: char| c.is_whitespace() || c == '\0').to_string())
    }

    fn nums<const N: usize>(&self, tag: u32) -> Result<Option<[f64; N]>> {
        let Some(s) = self.str(tag) else { return Ok(None) };
        let v: Vec<f64> =
            s.split('\\').filter_map(|t| t.trim().parse().ok()).filter(|x: &f64| x.is_finite()).collect();
        match <[f64; N]>::try_from(v) {
            Ok(a) => Ok(Some(a)),
            Err(_) if s.is_empty() => Ok(None),
            Err(_) => Err(bad(
                FORMAT,
                format!("({:04X},{:04X}) {s:?}: {N} numbers expected", tag >> 16, tag & 0xFFFF),
            )),
        }
    }

    fn us(&self, tag: u32) -> Option<u16> {
        let v = self.text.get(&tag)?.get(..2)?;
        Some(if self.le { u16::from_le_bytes([v[0], v[1]]) } else { u16::from_be_bytes([v[0], v[1]]) })
    }
}

fn parse_slice(b: &[u8], name: &str, limits: &Limits) -> Result<Option<Slice>> {
    let mut p = Parser { b, pos: 0, explicit: true, le: true };
    let has_preamble = b.get(128..132) == Some(b"DICM");
    if has_preamble {
        p.pos = 132;
    }
    let mut syntax = None;
    if has_preamble || b.get(..2) == Some(&[2, 0]) {
        while p.peek_group() == Some(0x0002) {
            let (tag, value) = p.element(0)?;
            if tag == 0x0002_0010 {
                syntax = Some(String::from_utf8_lossy(value).trim_end_matches(['\0', ' ']).to_string());
            }
        }
    } else if b.len() < 8 || !matches!(b[..2], [8, 0]) {
        return Err(bad(FORMAT, "not a DICOM file (no DICM preamble, no group 0002 or 0008 element)"));
    }
    let syntax = match syntax {
        Some(s) => s,
        None if b.get(p.pos + 4..p.pos + 6).is_some_and(|v| v.iter().all(u8::is_ascii_uppercase)) => {
            "1.2.840.10008.1.2.1".into()
        }
        None => "1.2.840.10008.1.2".into(),
    };
    (p.explicit, p.le) = match syntax.as_str() {
        "1.2.840.10008.1.2" => (false, true),
        "1.2.840.10008.1.2.1" => (true, true),
        "1.2.840.10008.1.2.2" => (true, false),
        s => {
            return Err(IoError::Unsupported {
                format: FORMAT,
                msg: format!("transfer syntax {s} ({})", syntax_name(s)),
            })
        }
    };
    let mut found = Found { le: p.le, ..Default::default() };
    while p.pos < b.len() {
        let (tag, value) = p.element(0)?;
        if tag == PIXEL_DATA {
            found.pixels = Some(value);
            break;
        }
        found.text.insert(tag, value);
    }
    let Some(rows) = found.us(0x0028_0010) else {
        return match found.pixels {
            Some(_) => Err(bad(FORMAT, "PixelData without Rows")),
            None => Ok(None),
        };
    };
    let cols = found.us(0x0028_0011).ok_or_else(|| bad(FORMAT, "no Columns"))?;
    let bits = found.us(0x0028_0100).ok_or_else(|| bad(FORMAT, "no BitsAllocated"))?;
    let signed = found.us(0x0028_0103).unwrap_or(0) == 1;
    let samples = found.us(0x0028_0002).unwrap_or(1);
    if samples != 1 {
        return Err(IoError::Unsupported {
            format: FORMAT,
            msg: format!("SamplesPerPixel {samples} (only 1)"),
        });
    }
    let frames = found.str(0x0028_0008).filter(|s| !s.is_empty()).unwrap_or_else(|| "1".into());
    if frames.parse::<u64>().ok() != Some(1) {
        return Err(IoError::Unsupported {
            format: FORMAT,
            msg: format!("NumberOfFrames {frames} (only 1)"),
        });
    }
    let ty = match (bits, signed) {
        (8, false) => ScalarType::U8,
        (8, true) => ScalarType::I8,
        (16, false) => ScalarType::U16,
        (16, true) => ScalarType::I16,
        (32, false) => ScalarType::U32,
        (32, true) => ScalarType::I32,
        _ => return Err(IoError::Unsupported { format: FORMAT, msg: format!("BitsAllocated {bits}") }),
    };
    let (rows, cols) = (rows as usize, cols as usize);
    let count = limits.check([cols, rows, 1], ty)?;
    let need = count * ty.size();
    let pixels = found.pixels.ok_or_else(|| bad(FORMAT, "no PixelData (file truncated?)"))?;
    if pixels.len() < need {
        return Err(IoError::Truncated { format: FORMAT, expected: need as u64, found: pixels.len() as u64 });
    }
    let mut pixels = pixels[..need].to_vec();
    if !p.le {
        pixels.chunks_exact_mut(ty.size()).for_each(|c| c.reverse());
    }
    let [slope] = found.nums::<1>(0x0028_1053)?.unwrap_or([1.0]);
    let [intercept] = found.nums::<1>(0x0028_1052)?.unwrap_or([0.0]);
    Ok(Some(Slice {
        file: name.to_string(),
        rows,
        cols,
        ty,
        pixel_spacing: found.nums(0x0028_0030)?,
        thickness: found.nums::<1>(0x0018_0050)?.map(|[t]| t),
        between: found.nums::<1>(0x0018_0088)?.map(|[t]| t),
        position: found.nums(0x0020_0032)?,
        orientation: found.nums(0x0020_0037)?,
        rescale: Rescale { slope, intercept },
        series: found.str(0x0020_000E).unwrap_or_default(),
        instance: found.str(0x0020_0013).and_then(|s| s.parse::<f64>().ok()).map(|v| v as i64),
        pixels,
    }))
}

fn syntax_name(uid: &str) -> &'static str {
    match uid {
        "1.2.840.10008.1.2.1.99" => "deflated explicit VR little endian",
        "1.2.840.10008.1.2.5" => "RLE lossless",
        u if u.starts_with("1.2.840.10008.1.2.4.5") || u.starts_with("1.2.840.10008.1.2.4.7") => "JPEG",
        "1.2.840.10008.1.2.4.80" | "1.2.840.10008.1.2.4.81" => "JPEG-LS",
        u if u.starts_with("1.2.840.10008.1.2.4.9") || u.starts_with("1.2.840.10008.1.2.4.20") => "JPEG 2000",
        u if u.starts_with("1.2.840.10008.1.2.4.10") => "MPEG",
        _ => "compressed or unknown",
    }
}

/// Sorts the slices of one series and stacks them into a volume.
fn assemble(mut slices: Vec<Slice>, limits: &Limits) -> Result<Volume> {
    let mut series: BTreeMap<&str, usize> = BTreeMap::new();
    slices.iter().for_each(|s| *series.entry(&s.series).or_default() += 1);
    if series.len() > 1 {
        let list: Vec<String> = series
            .iter()
            .map(|(uid, n)| format!("{uid:?} ({n} slice{})", if *n == 1 { "" } else { "s" }))
            .collect();
        return Err(bad(
            FORMAT,
            format!("{} series found, read one at a time: {}", series.len(), list.join(", ")),
        ));
    }
    let first = slices.first().ok_or_else(|| bad(FORMAT, "no slices"))?;
    let close = |a: f64, b: f64| (a - b).abs() <= 1e-6 * a.abs().max(b.abs()).max(1.0);
    for s in &slices {
        let differ = |what: &str| bad(FORMAT, format!("{} and {} differ in {what}", s.file, first.file));
        if (s.rows, s.cols, s.ty) != (first.rows, first.cols, first.ty) {
            let size = |s: &Slice| format!("{}x{} {}", s.cols, s.rows, s.ty.name());
            return Err(differ(&format!("size ({} vs {})", size(s), size(first))));
        }
        if !close(s.rescale.slope, first.rescale.slope)
            || !close(s.rescale.intercept, first.rescale.intercept)
        {
            return Err(differ("RescaleSlope/RescaleIntercept"));
        }
        let (a, b) = (s.orientation, first.orientation);
        if a.is_some() != b.is_some()
            || a.zip(b).is_some_and(|(a, b)| (0..6).any(|i| (a[i] - b[i]).abs() > 1e-4))
        {
            return Err(differ("ImageOrientationPatient"));
        }
    }
    let o = first.orientation.unwrap_or([1.0, 0.0, 0.0, 0.0, 1.0, 0.0]);
    let row = unit([o[0], o[1], o[2]]).ok_or_else(|| bad(FORMAT, "ImageOrientationPatient is degenerate"))?;
    let col = unit([o[3], o[4], o[5]]).ok_or_else(|| bad(FORMAT, "ImageOrientationPatient is degenerate"))?;
    let n = [
        row[1] * col[2] - row[2] * col[1],
        row[2] * col[0] - row[0] * col[2],
        row[0] * col[1] - row[1] * col[0],
    ];
    let normal =
        unit(n).ok_or_else(|| bad(FORMAT, "ImageOrientationPatient rows and columns are parallel"))?;
    let dot = |a: [f64; 3], b: [f64; 3]| a[0] * b[0] + a[1] * b[1] + a[2] * b[2];

    let mut z_dir = normal;
    let mut dz = None;
    if slices.iter().all(|s| s.position.is_some()) {
        slices.sort_by(|a, b| {
            let key = |s: &Slice| s.position.map_or(0.0, |p| dot(p, normal));
            key(a).total_cmp(&key(b))
        });
        let keys: Vec<f64> = slices.iter().map(|s| s.position.map_or(0.0, |p| dot(p, normal))).collect();
        if keys.len() > 1 {
            let steps: Vec<f64> = keys.windows(2).map(|w| w[1] - w[0]).collect();
            let median = {
                let mut s = steps.clone();
                s.sort_by(f64::total_cmp);
                s[s.len() / 2]
            };
            if median <= 1e-6 {
                return Err(bad(
                    FORMAT,
                    "several slices share one position (time points or echoes in one series?)",
                ));
            }
            if let Some(i) = steps.iter().position(|&d| (d - median).abs() > 0.1 * median) {
                return Err(bad(FORMAT, format!(
                    "uneven slice spacing: {:.4} mm between {} and {}, median {median:.4} mm (missing or extra slices?)",
                    steps[i], slices[i].file, slices[i + 1].file
                )));
            }
            // Where the slices step in world space; off the normal for a gantry tilt.
            let (p0, p1) =
                (slices[0].position.unwrap_or_default(), slices[keys.len() - 1].position.unwrap_or_default());
            let step = [0, 1, 2].map(|k| (p1[k] - p0[k]) / (keys.len() - 1) as f64);
            let along = dot(step, normal);
            if (0..3).any(|k| (step[k] - along * normal[k]).abs() > 1e-3 * along) {
                z_dir = unit(step).unwrap_or(normal);
                dz = Some(dot(step, step).sqrt());
            } else {
                dz = Some(median);
            }
        }
    } else if slices.iter().all(|s| s.instance.is_some()) {
        slices.sort_by_key(|s| s.instance);
    }
    let first = slices.first().ok_or_else(|| bad(FORMAT, "no slices"))?;
    let dz = dz
        .or(first.between.map(f64::abs).filter(|&d| d > 0.0))
        .or(first.thickness.filter(|&d| d > 0.0))
        .unwrap_or(1.0);
    let [row_spacing, col_spacing] = first.pixel_spacing.unwrap_or([1.0, 1.0]);
    let ty = first.ty;
    let dims = [first.cols, first.rows, slices.len()];
    let count = limits.check(dims, ty)?;
    let mut bytes = Vec::with_capacity(count * ty.size());
    let (origin, rescale) = (first.position.unwrap_or_default(), first.rescale);
    for s in slices {
        bytes.extend_from_slice(&s.pixels);
    }
    let data = decode_voxels(FORMAT, ty, &bytes, count, true)?;
    let geom = geometry([col_spacing, row_spacing, dz], origin, [row, col, z_dir]);
    Ok(Volume::new(dims, data, geom)?.with_rescale(rescale)?)
}

fn unit(v: [f64; 3]) -> Option<[f64; 3]> {
    let l = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    (l.is_finite() && l > 1e-6).then(|| v.map(|x| x / l))
}

/// The VR of the attributes read, for implicit VR data sets (PS3.6); others read as UN.
fn implicit_vr(tag: u32) -> [u8; 2] {
    match tag {
        0x0028_0002 | 0x0028_0010 | 0x0028_0011 | 0x0028_0100 | 0x0028_0101 | 0x0028_0103 => *b"US",
        0x0018_0050 | 0x0018_0088 | 0x0020_0032 | 0x0020_0037 | 0x0028_0030 | 0x0028_1052 | 0x0028_1053 => {
            *b"DS"
        }
        0x0020_0013 | 0x0028_0008 => *b"IS",
        0x0002_0010 | 0x0020_000E => *b"UI",
        PIXEL_DATA => *b"OW",
        _ => *b"UN",
    }
}

/// A read position in a data set, with its encoding.
struct Parser<'a> {
    b: &'a [u8],
    pos: usize,
    explicit: bool,
    le: bool,
}

impl<'a> Parser<'a> {
    fn take(&mut self, n: usize) -> Result<&'a [u8]> {
        let v = self.pos.checked_add(n).and_then(|end| self.b.get(self.pos..end));
        let v =
            v.ok_or_else(|| bad(FORMAT, format!("data set ends inside an element at byte {}", self.pos)))?;
        self.pos += n;
        Ok(v)
    }

    fn u16(&mut self) -> Result<u16> {
        let v = self.take(2)?;
        Ok(if self.le { u16::from_le_bytes([v[0], v[1]]) } else { u16::from_be_bytes([v[0], v[1]]) })
    }

    fn u32(&mut self) -> Result<u32> {
        let v = self.take(4)?;
        let a = [v[0], v[1], v[2], v[3]];
        Ok(if self.le { u32::from_le_bytes(a) } else { u32::from_be_bytes(a) })
    }

    fn tag(&mut self) -> Result<u32> {
        Ok((self.u16()? as u32) << 16 | self.u16()? as u32)
    }

    fn peek_group(&self) -> Option<u16> {
        let g = self.b.get(self.pos..self.pos + 2)?;
        Some(if self.le { u16::from_le_bytes([g[0], g[1]]) } else { u16::from_be_bytes([g[0], g[1]]) })
    }

    /// The next element's tag and value (empty for a skipped undefined-length sequence).
    fn element(&mut self, depth: usize) -> Result<(u32, &'a [u8])> {
        let tag = self.tag()?;
        let (vr, len) = if !self.explicit || tag >> 16 == 0xFFFE {
            (implicit_vr(tag), self.u32()?)
        } else {
            let vr = self.take(2)?;
            let vr = [vr[0], vr[1]];
            if !vr.iter().all(u8::is_ascii_uppercase) {
                return Err(bad(
                    FORMAT,
                    format!("invalid VR {:?} at byte {}", String::from_utf8_lossy(&vr), self.pos - 2),
                ));
            }
            if matches!(
                &vr,
                b"OB"
                    | b"OD"
                    | b"OF"
                    | b"OL"
                    | b"OV"
                    | b"OW"
                    | b"SQ"
                    | b"SV"
                    | b"UC"
                    | b"UN"
                    | b"UR"
                    | b"UT"
                    | b"UV"
            ) {
                self.take(2)?;
                (vr, self.u32()?)
            } else {
                (vr, self.u16()? as u32)
            }
        };
        if len == UNDEFINED {
            if tag == PIXEL_DATA {
                return Err(IoError::Unsupported {
                    format: FORMAT,
                    msg: "encapsulated (compressed) pixel data".into(),
                });
            }
            // UN of undefined length holds implicit VR little endian (PS3.5 section 6.2.2).
            let saved = (self.explicit, self.le);
            if &vr == b"UN" && self.explicit {
                (self.explicit, self.le) = (false, true);
            }
            let r = self.skip_sequence(depth + 1);
            (self.explicit, self.le) = saved;
            r?;
            return Ok((tag, &[]));
        }
        let len = len as usize;
        if tag == PIXEL_DATA && self.b.len() - self.pos < len {
            let found = (self.b.len() - self.pos) as u64;
            return Err(IoError::Truncated { format: FORMAT, expected: len as u64, found });
        }
        Ok((tag, self.take(len)?))
    }

    /// Skips the items of an undefined-length sequence up to its delimiter (PS3.5 section 7.5).
    fn skip_sequence(&mut self, depth: usize) -> Result<()> {
        if depth > MAX_DEPTH {
            return Err(bad(FORMAT, "sequences nested too deep"));
        }
        loop {
            let (tag, len) = (self.tag()?, self.u32()?);
            match (tag, len) {
                (SEQ_END, _) => return Ok(()),
                (ITEM, UNDEFINED) => loop {
                    if self.peek_group() == Some(0xFFFE) && self.b.get(self.pos + 2..self.pos + 4).is_some() {
                        let save = self.pos;
                        if self.tag()? == ITEM_END {
                            self.u32()?;
                            break;
                        }
                        self.pos = save;
                    }
                    self.element(depth)?;
                },
                (ITEM, n) => {
                    self.take(n as usize)?;
                }
                _ => {
                    return Err(bad(
                        FORMAT,
                        format!("unexpected tag ({:04X},{:04X}) in a sequence", tag >> 16, tag & 0xFFFF),
                    ))
                }
            }
        }
    }
}
