//! VTK XML ImageData (`.vti`) files, read with a small tag scanner (no XML crate).
//!
//! Layout per "VTK File Formats" (VTK User's Guide, section "XML File Formats"): a `VTKFile`
//! element (`type="ImageData"`, `byte_order`, `header_type`, `compressor`) holding an
//! `ImageData` element (`WholeExtent`, `Origin`, `Spacing`, optional row-major `Direction`) with
//! one `Piece`, whose `PointData` names its active scalars (`Scalars="name"`, else the first
//! `DataArray` is taken). A `DataArray` is `format="ascii"` (text values), `format="binary"`
//! (inline base64) or `format="appended"` (at `offset` into the `AppendedData` section, after its
//! `_` marker, `encoding="raw"` or `"base64"`).
//!
//! Binary data is a header of `header_type` integers followed by the data. Uncompressed the
//! header is the byte count; with `compressor="vtkZLibDataCompressor"` it is
//! `[nblocks, blocksize, lastblocksize, compsize_1 … compsize_n]` (a `lastblocksize` of 0 means
//! the last block is full) followed by the zlib blocks. VTK base64-encodes the header and the
//! data as two separate streams; both that and one stream are read, since decoding goes
//! through every padded stream in turn.
//!
//! Supported: types `Int8`, `UInt8`, `Int16`, `UInt16`, `Int32`, `UInt32`, `Float32`, `Float64`,
//! one component, either byte order, `UInt32`/`UInt64` headers. Refused
//! ([`IoError::Unsupported`]): other dataset types, several pieces, other compressors (LZ4,
//! LZMA), 64-bit integer types, more than one component. The axes are taken as lumivol's LPS
//! axes; the origin is moved to the first voxel of the piece's extent.

use crate::files::read_file;
use crate::stream::MAX_INFLATE_RATIO;
use crate::util::{bad, decode_voxels, inflate_zlib};
use crate::vtk_legacy::{geometry, parse_ascii_voxels};
use crate::{IoError, Result};
use base64::engine::{
    general_purpose::GeneralPurpose, general_purpose::GeneralPurposeConfig, DecodePaddingMode,
};
use base64::Engine;
use lumivol_core::{Limits, ScalarType, Volume};
use std::path::Path;

const FORMAT: &str = "VTK XML";

/// Reads a VTK XML ImageData file.
pub fn read(path: &Path, limits: &Limits) -> Result<Volume> {
    parse(&read_file(path)?, limits)
}

fn unsupported(msg: impl Into<String>) -> IoError {
    IoError::Unsupported { format: FORMAT, msg: msg.into() }
}

/// Parses the bytes of a `.vti` file.
pub(crate) fn parse(bytes: &[u8], limits: &Limits) -> Result<Volume> {
    // Raw appended data may hold any byte, so the XML scanned is what precedes it.
    let app = find(bytes, b"<AppendedData");
    let text = std::str::from_utf8(&bytes[..app.unwrap_or(bytes.len())])
        .map_err(|_| bad(FORMAT, "the XML is not UTF-8 text"))?;
    let doc = Doc::scan(text)?;
    let file = doc.vtkfile.as_ref().ok_or_else(|| bad(FORMAT, "no <VTKFile> element"))?;
    match attr(file, "type") {
        Some("ImageData") => {}
        t => return Err(unsupported(format!("VTKFile type {:?} (only ImageData)", t.unwrap_or("")))),
    }
    let le = match attr(file, "byte_order").unwrap_or("LittleEndian") {
        "LittleEndian" => true,
        "BigEndian" => false,
        o => return Err(bad(FORMAT, format!("byte_order {o:?}"))),
    };
    let header_size = match attr(file, "header_type").unwrap_or("UInt32") {
        "UInt32" => 4,
        "UInt64" => 8,
        h => return Err(bad(FORMAT, format!("header_type {h:?}"))),
    };
    let compressed = match attr(file, "compressor").unwrap_or("") {
        "" => false,
        "vtkZLibDataCompressor" => true,
        c => return Err(unsupported(format!("compressor {c} (only vtkZLibDataCompressor)"))),
    };
    let image = doc.image.as_ref().ok_or_else(|| bad(FORMAT, "no <ImageData> element"))?;
    if doc.pieces != 1 {
        return Err(unsupported(format!("{} pieces (exactly one is read)", doc.pieces)));
    }
    let extent = doc.piece_extent.as_deref().or(attr(image, "WholeExtent"));
    let e = numbers::<i64>("Extent", extent.ok_or_else(|| bad(FORMAT, "no WholeExtent"))?, 6)?;
    let mut dims = [0usize; 3];
    for i in 0..3 {
        let n = e[2 * i + 1].checked_sub(e[2 * i]).and_then(|d| d.checked_add(1));
        dims[i] = n
            .and_then(|n| usize::try_from(n).ok())
            .filter(|&n| n > 0)
            .ok_or_else(|| bad(FORMAT, format!("extent {:?} is empty or inverted", &e[..])))?;
    }
    let origin = numbers::<f64>("Origin", attr(image, "Origin").unwrap_or("0 0 0"), 3)?;
    let spacing = numbers::<f64>("Spacing", attr(image, "Spacing").unwrap_or("1 1 1"), 3)?;
    let d = numbers::<f64>("Direction", attr(image, "Direction").unwrap_or("1 0 0 0 1 0 0 0 1"), 9)?;
    let cols = [[d[0], d[3], d[6]], [d[1], d[4], d[7]], [d[2], d[5], d[8]]];
    // Voxel (0,0,0) of the piece is index (e0, e2, e4) of the image.
    let mut o = [origin[0], origin[1], origin[2]];
    for (j, col) in cols.iter().enumerate() {
        for (k, ok) in o.iter_mut().enumerate() {
            *ok += col[k] * spacing[j] * e[2 * j] as f64;
        }
    }

    let name = doc.point_data.as_ref().and_then(|p| attr(p, "Scalars"));
    let array = match name {
        Some(n) => doc.arrays.iter().find(|a| attr(&a.0, "Name") == Some(n)),
        None => doc.arrays.first(),
    };
    let (array, content) = array.ok_or_else(|| match name {
        Some(n) => bad(FORMAT, format!("PointData names Scalars={n:?} but has no such DataArray")),
        None => bad(FORMAT, "no point-data DataArray"),
    })?;
    let ty = match attr(array, "type").unwrap_or("") {
        "Int8" => ScalarType::I8,
        "UInt8" => ScalarType::U8,
        "Int16" => ScalarType::I16,
        "UInt16" => ScalarType::U16,
        "Int32" => ScalarType::I32,
        "UInt32" => ScalarType::U32,
        "Float32" => ScalarType::F32,
        "Float64" => ScalarType::F64,
        t => return Err(unsupported(format!("DataArray type {t:?}"))),
    };
    match attr(array, "NumberOfComponents").unwrap_or("1").trim() {
        "1" => {}
        n => return Err(unsupported(format!("{n} components per voxel (only 1)"))),
    }
    let count = limits.check(dims, ty)?;
    let expected = count * ty.size();
    let blob = Blob { header_size, le, compressed, expected };
    let data = match attr(array, "format").unwrap_or("ascii") {
        "ascii" => parse_ascii_voxels(FORMAT, ty, content.as_bytes(), count)?,
        "binary" => {
            decode_voxels(FORMAT, ty, &blob.payload(&base64_streams(content.as_bytes())?)?, count, le)?
        }
        "appended" => {
            let app = app.ok_or_else(|| bad(FORMAT, "format=\"appended\" but no <AppendedData>"))?;
            let offset =
                attr(array, "offset").ok_or_else(|| bad(FORMAT, "appended DataArray without offset"))?;
            let offset: usize =
                offset.trim().parse().map_err(|_| bad(FORMAT, format!("offset {offset:?}")))?;
            let payload = appended(&bytes[app..], offset, &blob)?;
            decode_voxels(FORMAT, ty, &payload, count, le)?
        }
        f => return Err(bad(FORMAT, format!("DataArray format {f:?}"))),
    };
    Ok(Volume::new(dims, data, geometry([spacing[0], spacing[1], spacing[2]], o, cols))?)
}

/// The payload of an appended array: `section` starts at `<AppendedData`.
fn appended(section: &[u8], offset: usize, blob: &Blob) -> Result<Vec<u8>> {
    let gt =
        section.iter().position(|&b| b == b'>').ok_or_else(|| bad(FORMAT, "unterminated <AppendedData"))?;
    let head = std::str::from_utf8(&section[..=gt]).map_err(|_| bad(FORMAT, "<AppendedData> is not text"))?;
    let tag = Doc::tags(head)?.into_iter().next().ok_or_else(|| bad(FORMAT, "malformed <AppendedData>"))?;
    let after = &section[gt + 1..];
    let mark = after.iter().position(|b| !b.is_ascii_whitespace());
    let start = match mark {
        Some(m) if after[m] == b'_' => m + 1,
        _ => return Err(bad(FORMAT, "AppendedData does not start with '_'")),
    };
    let data = start.checked_add(offset).and_then(|s| after.get(s..));
    let data =
        data.ok_or_else(|| bad(FORMAT, format!("appended offset {offset} is past the end of the file")))?;
    match attr(&tag.attrs, "encoding").unwrap_or("raw") {
        "raw" => blob.payload(data),
        "base64" => {
            let end = data.iter().position(|&b| b == b'<').unwrap_or(data.len());
            blob.payload(&base64_streams(&data[..end])?)
        }
        e => Err(bad(FORMAT, format!("AppendedData encoding {e:?}"))),
    }
}

/// How the binary arrays of the file are laid out.
struct Blob {
    header_size: usize,
    le: bool,
    compressed: bool,
    /// Bytes of voxel data the extent and type call for.
    expected: usize,
}

impl Blob {
    fn word(&self, b: &[u8], i: usize) -> Result<usize> {
        let s = self.header_size;
        let w = i.checked_mul(s).and_then(|at| b.get(at..at + s));
        let w = w.ok_or(IoError::Truncated { format: FORMAT, expected: self.expected as u64, found: 0 })?;
        let mut a = [0u8; 8];
        let v = if self.le {
            a[..s].copy_from_slice(w);
            u64::from_le_bytes(a)
        } else {
            a[8 - s..].copy_from_slice(w);
            u64::from_be_bytes(a)
        };
        usize::try_from(v).map_err(|_| bad(FORMAT, format!("header value {v} too large")))
    }

    /// The voxel bytes of an array from its header + data bytes.
    fn payload(&self, b: &[u8]) -> Result<Vec<u8>> {
        let truncated = |found: usize| IoError::Truncated {
            format: FORMAT,
            expected: self.expected as u64,
            found: found as u64,
        };
        if !self.compressed {
            let n = self.word(b, 0)?;
            let data = &b[self.header_size..];
            if n < self.expected || data.len() < self.expected {
                return Err(truncated(n.min(data.len())));
            }
            return Ok(data[..self.expected].to_vec());
        }
        let (nblocks, block, last) = (self.word(b, 0)?, self.word(b, 1)?, self.word(b, 2)?);
        let last = if last == 0 { block } else { last };
        let total =
            nblocks.checked_sub(1).and_then(|n| n.checked_mul(block)).and_then(|t| t.checked_add(last));
        match total {
            Some(t) if t == self.expected && last <= block => {}
            Some(t) if t < self.expected => return Err(truncated(t)),
            _ => {
                return Err(bad(
                    FORMAT,
                    format!(
                    "compression header ({nblocks} blocks of {block}, last {last}) does not match {} bytes",
                    self.expected
                ),
                ))
            }
        }
        let mut at = (nblocks + 3) * self.header_size; // nblocks ≤ expected, so no overflow
                                                       // Room for what the blocks present can inflate to, not for the header's claim.
        let room = (b.len().saturating_sub(at) as u64).saturating_mul(MAX_INFLATE_RATIO);
        let mut out =
            Vec::with_capacity(usize::try_from(room).map_or(self.expected, |r| r.min(self.expected)));
        for i in 0..nblocks {
            let size = self.word(b, 3 + i)?;
            let comp =
                at.checked_add(size).and_then(|end| b.get(at..end)).ok_or_else(|| truncated(out.len()))?;
            at += size;
            let want = if i + 1 == nblocks { last } else { block };
            let raw = inflate_zlib(comp, want as u64, FORMAT)?;
            if raw.len() != want {
                return Err(bad(
                    FORMAT,
                    format!("zlib block {i} inflates to {} bytes, {want} expected", raw.len()),
                ));
            }
            out.extend_from_slice(&raw);
        }
        Ok(out)
    }
}

/// Decodes base64 text made of one or more concatenated padded streams (VTK encodes the
/// header and the data separately); whitespace is ignored.
fn base64_streams(text: &[u8]) -> Result<Vec<u8>> {
    let engine = GeneralPurpose::new(
        &base64::alphabet::STANDARD,
        GeneralPurposeConfig::new()
            .with_decode_padding_mode(DecodePaddingMode::Indifferent)
            .with_decode_allow_trailing_bits(true),
    );
    let clean: Vec<u8> = text.iter().copied().filter(|b| !b.is_ascii_whitespace()).collect();
    let mut out = Vec::with_capacity(clean.len() / 4 * 3);
    let mut start = 0;
    for (i, quad) in clean.chunks(4).enumerate() {
        let end = i * 4 + quad.len();
        if quad.contains(&b'=') || end == clean.len() {
            engine
                .decode_vec(&clean[start..end], &mut out)
                .map_err(|e| bad(FORMAT, format!("bad base64 data: {e}")))?;
            start = end;
        }
    }
    Ok(out)
}

fn find(hay: &[u8], needle: &[u8]) -> Option<usize> {
    hay.windows(needle.len()).position(|w| w == needle)
}

fn numbers<T: std::str::FromStr>(what: &str, s: &str, n: usize) -> Result<Vec<T>> {
    let v = crate::util::parse_numbers::<T>(FORMAT, what, s)?;
    if v.len() != n {
        return Err(bad(FORMAT, format!("{what} has {} numbers, {n} expected", v.len())));
    }
    Ok(v)
}

type Attrs = Vec<(String, String)>;

fn attr<'a>(attrs: &'a Attrs, name: &str) -> Option<&'a str> {
    attrs.iter().find(|(k, _)| k == name).map(|(_, v)| v.as_str())
}

/// One start, end or empty-element tag.
struct Tag {
    name: String,
    attrs: Attrs,
    close: bool,
    empty: bool,
    /// Byte index just after the `>`.
    end: usize,
}

/// What the reader needs from the XML.
#[derive(Default)]
struct Doc {
    vtkfile: Option<Attrs>,
    image: Option<Attrs>,
    pieces: usize,
    piece_extent: Option<String>,
    point_data: Option<Attrs>,
    /// The first piece's point-data arrays with their text content.
    arrays: Vec<(Attrs, String)>,
}

impl Doc {
    fn scan(text: &str) -> Result<Doc> {
        let mut doc = Doc::default();
        let mut stack: Vec<String> = Vec::new();
        for tag in Doc::tags(text)? {
            if tag.close {
                match stack.pop() {
                    Some(open) if open == tag.name => continue,
                    _ => return Err(bad(FORMAT, format!("unexpected </{}>", tag.name))),
                }
            }
            let parent = stack.last().map(String::as_str);
            match (tag.name.as_str(), parent) {
                ("VTKFile", None) => doc.vtkfile = Some(tag.attrs.clone()),
                ("ImageData", Some("VTKFile")) => doc.image = Some(tag.attrs.clone()),
                ("Piece", Some("ImageData")) => {
                    doc.pieces += 1;
                    if doc.pieces == 1 {
                        doc.piece_extent = attr(&tag.attrs, "Extent").map(str::to_string);
                    }
                }
                ("PointData", Some("Piece")) if doc.pieces == 1 => doc.point_data = Some(tag.attrs.clone()),
                ("DataArray", Some("PointData")) if doc.pieces == 1 && stack.len() == 4 => {
                    let body = if tag.empty { "" } else { &text[tag.end..] };
                    let body = &body[..body.find('<').unwrap_or(body.len())];
                    doc.arrays.push((tag.attrs.clone(), body.to_string()));
                }
                _ => {}
            }
            if !tag.empty {
                stack.push(tag.name);
            }
        }
        Ok(doc)
    }

    /// The tags of `text`, skipping `<?…?>`, comments and other `<!…>` declarations.
    fn tags(text: &str) -> Result<Vec<Tag>> {
        let unterminated = || bad(FORMAT, "unterminated XML tag");
        let mut out = Vec::new();
        let mut pos = 0;
        while let Some(off) = text[pos..].find('<') {
            let start = pos + off;
            let rest = &text[start..];
            let skip = [("<?", "?>"), ("<!--", "-->"), ("<![CDATA[", "]]>"), ("<!", ">")];
            if let Some((_, close)) = skip.iter().find(|(open, _)| rest.starts_with(open)) {
                pos = start + rest.find(close).ok_or_else(unterminated)? + close.len();
                continue;
            }
            let close = rest.starts_with("</");
            let mut i = start + if close { 2 } else { 1 };
            let b = text.as_bytes();
            let name_end = text[i..]
                .find(|c: char| c.is_whitespace() || c == '/' || c == '>')
                .ok_or_else(unterminated)?;
            let name = text[i..i + name_end].to_string();
            if name.is_empty() {
                return Err(bad(FORMAT, "malformed XML tag"));
            }
            i += name_end;
            let mut attrs = Vec::new();
            let empty = loop {
                while b.get(i).is_some_and(|c| c.is_ascii_whitespace()) {
                    i += 1;
                }
                match b.get(i) {
                    None => return Err(unterminated()),
                    Some(b'>') => break false,
                    Some(b'/') if b.get(i + 1) == Some(&b'>') => {
                        i += 1;
                        break true;
                    }
                    _ => {}
                }
                let eq = text[i..].find('=').ok_or_else(unterminated)?;
                let key = text[i..i + eq].trim().to_string();
                i += eq + 1;
                while b.get(i).is_some_and(|c| c.is_ascii_whitespace()) {
                    i += 1;
                }
                let q = match b.get(i) {
                    Some(&q) if q == b'"' || q == b'\'' => q as char,
                    _ => return Err(bad(FORMAT, format!("attribute {key} of <{name}> is not quoted"))),
                };
                let len = text[i + 1..].find(q).ok_or_else(unterminated)?;
                let value = &text[i + 1..i + 1 + len];
                attrs.push((key, unescape(value)));
                i += len + 2;
            };
            pos = i + 1;
            out.push(Tag { name, attrs, close, empty, end: pos });
        }
        Ok(out)
    }
}

fn unescape(s: &str) -> String {
    s.replace("&quot;", "\"")
        .replace("&apos;", "'")
        .replace("&lt;", "<")
        .replace("&gt;", ">")
        .replace("&amp;", "&")
}

#[cfg(test)]
mod tests {
    use super::*;
    use base64::engine::general_purpose::STANDARD as B64;
    use flate2::{write::ZlibEncoder, Compression};
    use lumivol_core::VoxelData;
    use std::io::Write;

    const L: Limits = Limits { max_voxels: 1 << 31, max_bytes: 8 << 30 };
    const VALS: [i16; 12] = [-7, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 30000];

    fn file(file_attrs: &str, array_attrs: &str, body: &str, tail: &str) -> Vec<u8> {
        format!(
            "<?xml version=\"1.0\"?>\n<!-- written by a test -->\n<VTKFile type=\"ImageData\" version=\"1.0\" {file_attrs}>\n\
             <ImageData WholeExtent=\"0 3 0 1 0 1\" Origin=\"10 20 30\" Spacing=\"0.5 2 3\" Direction=\"0 -1 0 1 0 0 0 0 1\">\n\
             <Piece Extent=\"1 3 0 1 0 1\">\n<PointData Scalars=\"rho\">\n\
             <DataArray type=\"Float32\" Name=\"other\" format=\"ascii\">1 2 3</DataArray>\n\
             <DataArray type=\"Int16\" Name=\"rho\" {array_attrs}>{body}</DataArray>\n\
             </PointData>\n<CellData/>\n</Piece>\n</ImageData>\n{tail}</VTKFile>\n"
        )
        .into_bytes()
    }

    fn data_bytes(le: bool) -> Vec<u8> {
        VALS.iter().flat_map(|v| if le { v.to_le_bytes() } else { v.to_be_bytes() }).collect()
    }

    fn word(v: usize, wide: bool, le: bool) -> Vec<u8> {
        match (wide, le) {
            (false, true) => (v as u32).to_le_bytes().to_vec(),
            (false, false) => (v as u32).to_be_bytes().to_vec(),
            (true, true) => (v as u64).to_le_bytes().to_vec(),
            (true, false) => (v as u64).to_be_bytes().to_vec(),
        }
    }

    /// zlib header and blocks, with `block` bytes per block.
    fn compressed(data: &[u8], block: usize, wide: bool, le: bool) -> (Vec<u8>, Vec<u8>) {
        let chunks: Vec<Vec<u8>> = data
            .chunks(block)
            .map(|c| {
                let mut e = ZlibEncoder::new(Vec::new(), Compression::default());
                e.write_all(c).unwrap();
                e.finish().unwrap()
            })
            .collect();
        let mut h = [chunks.len(), block, data.len() % block]
            .iter()
            .flat_map(|&v| word(v, wide, le))
            .collect::<Vec<_>>();
        h.extend(chunks.iter().flat_map(|c| word(c.len(), wide, le)));
        (h, chunks.concat())
    }

    fn check(v: &Volume) {
        assert_eq!(v.dims(), [3, 2, 2]);
        assert_eq!(v.data(), &VoxelData::I16(VALS.to_vec().into()));
        assert_eq!(v.geometry.spacing.to_array(), [0.5, 2.0, 3.0]);
        // Direction rows "0 -1 0 / 1 0 0 / 0 0 1": index x runs along world +y.
        assert_eq!(v.geometry.direction.col(0).to_array(), [0.0, 1.0, 0.0]);
        assert_eq!(v.geometry.direction.col(1).to_array(), [-1.0, 0.0, 0.0]);
        // The piece starts at index x = 1: origin moves by 0.5 along world +y.
        assert_eq!(v.geometry.origin.to_array(), [10.0, 20.5, 30.0]);
    }

    #[test]
    fn vti_ascii() {
        let body: Vec<String> = VALS.iter().map(|v| v.to_string()).collect();
        check(
            &parse(&file("byte_order=\"LittleEndian\"", "format=\"ascii\"", &body.join(" "), ""), &L)
                .unwrap(),
        );
    }

    #[test]
    fn vti_base64_uncompressed_one_or_two_streams() {
        for le in [true, false] {
            let order = if le { "byte_order=\"LittleEndian\"" } else { "byte_order=\"BigEndian\"" };
            let mut all = word(24, false, le);
            let separate = format!("{}\n  {}", B64.encode(&all), B64.encode(data_bytes(le)));
            all.extend(data_bytes(le));
            for body in [B64.encode(&all), separate] {
                check(&parse(&file(order, "format=\"binary\"", &body, ""), &L).unwrap());
            }
        }
    }

    #[test]
    fn vti_zlib_base64_and_uint64_headers() {
        for (wide, le, block) in [(false, true, 10), (true, true, 24), (true, false, 7), (false, false, 12)] {
            let (h, d) = compressed(&data_bytes(le), block, wide, le);
            let attrs = format!(
                "byte_order=\"{}\" header_type=\"{}\" compressor=\"vtkZLibDataCompressor\"",
                if le { "LittleEndian" } else { "BigEndian" },
                if wide { "UInt64" } else { "UInt32" }
            );
            let together = B64.encode([h.clone(), d.clone()].concat());
            for body in [format!("{}{}", B64.encode(&h), B64.encode(&d)), together] {
                check(&parse(&file(&attrs, "format=\"binary\"", &body, ""), &L).unwrap());
            }
        }
    }

    #[test]
    fn vti_appended_raw_and_base64() {
        // A first array of 5 junk bytes, then ours at offset 5.
        let mut raw = file("byte_order=\"LittleEndian\"", "format=\"appended\" offset=\"5\"", "", "");
        let tail = raw.split_off(raw.len() - "</VTKFile>\n".len());
        raw.extend(b"<AppendedData encoding=\"raw\">\n   _<<>>\x00");
        raw.extend(word(24, false, true));
        raw.extend(data_bytes(true));
        raw.extend(b"\n</AppendedData>\n");
        raw.extend(tail);
        check(&parse(&raw, &L).unwrap());

        let (h, d) = compressed(&data_bytes(true), 16, false, true);
        let enc = format!("{}{}", B64.encode(&h), B64.encode(&d));
        let attrs = "byte_order=\"LittleEndian\" compressor=\"vtkZLibDataCompressor\"";
        let tail = format!("<AppendedData encoding=\"base64\">_AAAA{enc}\n</AppendedData>\n");
        check(&parse(&file(attrs, "format=\"appended\" offset=\"4\"", "", &tail), &L).unwrap());
    }

    #[test]
    fn vti_bad_input_is_an_error() {
        let le = "byte_order=\"LittleEndian\"";
        let full = [word(24, false, true), data_bytes(true)].concat();
        let short = B64.encode(&full[..full.len() - 1]);
        let e = parse(&file(le, "format=\"binary\"", &short, ""), &L);
        assert!(matches!(e, Err(IoError::Truncated { .. })), "{e:?}");
        let e = parse(&file(le, "format=\"ascii\"", "1 2 3", ""), &L);
        assert!(matches!(e, Err(IoError::Format { .. })), "{e:?}");
        let (h, d) = compressed(&data_bytes(true), 10, false, true);
        let cut = format!("{}{}", B64.encode(&h), B64.encode(&d[..d.len() - 3]));
        let z = "compressor=\"vtkZLibDataCompressor\"";
        assert!(parse(&file(z, "format=\"binary\"", &cut, ""), &L).is_err());
        let e = parse(&file(z, "format=\"binary\"", "####", ""), &L);
        assert!(matches!(e, Err(IoError::Format { .. })), "{e:?}");
        let e = parse(&file("compressor=\"vtkLZ4DataCompressor\"", "format=\"binary\"", "", ""), &L);
        assert!(matches!(e, Err(IoError::Unsupported { .. })), "{e:?}");
        let e = parse(&file(le, "format=\"ascii\" NumberOfComponents=\"3\"", "", ""), &L);
        assert!(matches!(e, Err(IoError::Unsupported { .. })), "{e:?}");
        let huge = String::from_utf8(file(le, "format=\"binary\"", "AAAA", ""))
            .unwrap()
            .replace("Extent=\"1 3 0 1 0 1\"", "Extent=\"0 99999 0 99999 0 99999\"");
        let e = parse(huge.as_bytes(), &L).unwrap_err();
        assert!(e.to_string().contains("limit"), "{e}");
        let e = parse(&file(le, "format=\"appended\" offset=\"0\"", "", ""), &L);
        assert!(matches!(e, Err(IoError::Format { .. })), "{e:?}");
        for garbage in
            [&b""[..], b"\xff\xfe<", b"<VTKFile type=\"ImageData\"", b"<?xml?><VTKFile type=PolyData>"]
        {
            assert!(matches!(parse(garbage, &L), Err(IoError::Format { .. })), "{garbage:?}");
        }
        let good = file(le, "format=\"binary\"", &B64.encode(&full), "");
        for n in 0..good.len() {
            let _ = parse(&good[..n], &L); // no panic on any prefix
        }
    }

    #[test]
    fn vti_real_hydrogen() {
        let Some(p) = crate::testdata::shared_file("sim/hydrogen.vti", "vti_real_hydrogen") else { return };
        let v = read(&p, &Limits::default()).unwrap();
        assert_eq!(v.dims(), [64, 64, 64]);
        assert_eq!(v.scalar_type(), ScalarType::F32);
        assert_eq!(v.geometry.spacing.to_array(), [1.0; 3]);
        let r = v.raw_range();
        assert_eq!((r.min, r.max), (0.0, 1.0));
        // Reference facts computed from the file with Python (base64 + zlib).
        let VoxelData::F32(d) = v.data() else { unreachable!() };
        let mean = d.iter().map(|&x| x as f64).sum::<f64>() / d.len() as f64;
        assert!((mean - 0.018524204).abs() < 1e-7, "{mean}");
        assert_eq!(d.iter().filter(|&&x| x > 0.5).count(), 1184);
        assert_eq!(v.value(32, 32, 10), 0.13904300332069397);
        assert_eq!(v.value(10, 32, 32), 0.03476100042462349);
    }
}
