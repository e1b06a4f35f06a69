//! PNG pictures, written and read in one place for every front end: the renderers' images as
//! 8-bit RGBA, `lumivol compare`'s inputs (8- or 16-bit, any colour type) as RGB in 0..1.

use crate::{IoError, Result};
use lumivol_core::metrics::Rgb;
use lumivol_core::render::Image;
use std::path::Path;

fn io(path: &Path, err: std::io::Error) -> IoError {
    IoError::Io { path: path.to_path_buf(), err }
}

fn format(path: &Path, what: String) -> IoError {
    IoError::InFile {
        path: path.to_path_buf(),
        inner: Box::new(IoError::Format { format: "PNG", msg: what }),
    }
}

/// Writes 8-bit samples (`channels` = 1 grey, 3 RGB or 4 RGBA per pixel, rows top to bottom)
/// as a PNG.
pub fn write_bytes(path: &Path, width: usize, height: usize, channels: usize, bytes: &[u8]) -> Result<()> {
    let color = match channels {
        1 => png::ColorType::Grayscale,
        3 => png::ColorType::Rgb,
        4 => png::ColorType::Rgba,
        c => return Err(format(path, format!("{c} channels per pixel cannot be written"))),
    };
    if bytes.len() != width * height * channels {
        return Err(format(path, format!("{} bytes for {width}x{height}x{channels}", bytes.len())));
    }
    let file = std::fs::File::create(path).map_err(|e| io(path, e))?;
    let mut enc = png::Encoder::new(std::io::BufWriter::new(file), width as u32, height as u32);
    enc.set_color(color);
    enc.set_depth(png::BitDepth::Eight);
    let err = |e: png::EncodingError| format(path, e.to_string());
    let mut w = enc.write_header().map_err(err)?;
    w.write_image_data(bytes).map_err(err)?;
    w.finish().map_err(err)
}

/// Writes a rendered image as an 8-bit RGBA PNG ([`Image::to_rgba8`]).
pub fn write_image(path: &Path, img: &Image) -> Result<()> {
    write_bytes(path, img.width, img.height, 4, &img.to_rgba8())
}

/// Writes an RGB image (values in 0..1, clamped) as an 8-bit PNG.
pub fn write_rgb(path: &Path, img: &Rgb) -> Result<()> {
    let bytes: Vec<u8> =
        img.pixels.iter().flat_map(|p| p.map(|c| (c.clamp(0.0, 1.0) * 255.0 + 0.5) as u8)).collect();
    write_bytes(path, img.width, img.height, 3, &bytes)
}

/// Reads an 8-bit RGBA PNG as written by [`write_image`]: width, height and the bytes (other
/// colour types and depths are refused).
pub fn read_rgba8(path: &Path) -> Result<(usize, usize, Vec<u8>)> {
    let file = std::fs::File::open(path).map_err(|e| io(path, e))?;
    let dec = png::Decoder::new(std::io::BufReader::new(file));
    let mut reader = dec.read_info().map_err(|e| format(path, format!("not a PNG ({e})")))?;
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).map_err(|e| format(path, format!("corrupt PNG ({e})")))?;
    if info.color_type != png::ColorType::Rgba || info.bit_depth != png::BitDepth::Eight {
        return Err(format(path, format!("{:?} {:?}, not 8-bit RGBA", info.color_type, info.bit_depth)));
    }
    buf.truncate(info.buffer_size());
    Ok((info.width as usize, info.height as usize, buf))
}

/// Reads a PNG (8- or 16-bit; grey, grey+alpha, RGB or RGBA) as RGB in 0..1.
pub fn read_rgb(path: &Path) -> Result<Rgb> {
    let file = std::fs::File::open(path).map_err(|e| io(path, e))?;
    let mut dec = png::Decoder::new(std::io::BufReader::new(file));
    dec.set_transformations(png::Transformations::EXPAND);
    let mut reader = dec.read_info().map_err(|e| format(path, format!("not a PNG ({e})")))?;
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).map_err(|e| format(path, format!("corrupt PNG ({e})")))?;
    let (w, h) = (info.width as usize, info.height as usize);
    let channels = info.color_type.samples();
    let wide = info.bit_depth == png::BitDepth::Sixteen;
    if !(1..=4).contains(&channels) || buf.len() < w * h * channels * (1 + wide as usize) {
        return Err(format(path, "unsupported PNG colour type".into()));
    }
    let sample = |i: usize| -> f32 {
        if wide {
            u16::from_be_bytes([buf[2 * i], buf[2 * i + 1]]) as f32 / 65535.0
        } else {
            buf[i] as f32 / 255.0
        }
    };
    let pixels = (0..w * h)
        .map(|p| {
            let b = p * channels;
            if channels < 3 {
                [sample(b); 3]
            } else {
                [sample(b), sample(b + 1), sample(b + 2)]
            }
        })
        .collect();
    Ok(Rgb { width: w, height: h, pixels })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn images_round_trip_and_bad_files_are_errors() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a.png");
        let img = Image {
            width: 2,
            height: 1,
            pixels: vec![[1.0, 0.0, 0.5, 1.0], [0.0, 0.25, 1.0, 1.0]],
            depth: vec![0.0; 2],
        };
        write_image(&p, &img).unwrap();
        let (w, h, bytes) = read_rgba8(&p).unwrap();
        assert_eq!((w, h, bytes), (2, 1, img.to_rgba8()));
        let back = read_rgb(&p).unwrap();
        assert_eq!((back.width, back.height), (2, 1));
        for (a, b) in back.pixels.iter().zip(&img.pixels) {
            for c in 0..3 {
                assert!((a[c] - b[c]).abs() <= 0.5 / 255.0 + 1e-6);
            }
        }
        std::fs::write(&p, b"not a png").unwrap();
        assert!(read_rgb(&p).unwrap_err().to_string().contains("not a PNG"));
        assert!(write_bytes(&p, 2, 2, 4, &[0; 3]).is_err());
    }
}
