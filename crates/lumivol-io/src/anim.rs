//! Animations written frame by frame (`lumivol animate`, the viewer's recorder): animated PNG
//! (APNG, through the `png` crate) and GIF (the `gif` crate, 256 colours per frame by NeuQuant)
//! with no external program, MP4 (H.264) through an installed `ffmpeg`, or a folder of
//! numbered PNGs for one's own encoder. Frames stream to the file: memory stays one frame.

use crate::{IoError, Result};
use lumivol_core::render::Image;
use std::fs::File;
use std::io::{BufWriter, Read, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};

/// What the output path asks for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AnimFormat {
    /// `.png` / `.apng`: an animated PNG, lossless; browsers and most viewers play it.
    Apng,
    /// `.gif`: 256 colours per frame, plays everywhere.
    Gif,
    /// `.mp4`: H.264 by `ffmpeg` (`$LUMIVOL_FFMPEG`, else `ffmpeg` on `PATH`).
    Mp4,
    /// An existing folder (or a path ending in `/`): `frame-0000.png`, `frame-0001.png`…
    Frames,
}

impl AnimFormat {
    /// The format `path` names (by extension, or a folder).
    pub fn of(path: &Path) -> Result<AnimFormat> {
        if path.is_dir() || path.as_os_str().to_string_lossy().ends_with('/') {
            return Ok(AnimFormat::Frames);
        }
        let ext = path.extension().map(|e| e.to_string_lossy().to_lowercase()).unwrap_or_default();
        Ok(match ext.as_str() {
            "png" | "apng" => AnimFormat::Apng,
            "gif" => AnimFormat::Gif,
            "mp4" => AnimFormat::Mp4,
            _ => {
                return Err(IoError::Format {
                    format: "animation",
                    msg: format!(
                        "{}: write .mp4, .gif, .png (animated PNG) or a folder/ of PNG frames",
                        path.display()
                    ),
                })
            }
        })
    }
}

/// The `ffmpeg` lumivol runs for MP4: `$LUMIVOL_FFMPEG`, else the first `ffmpeg` on `PATH`.
pub fn ffmpeg() -> Option<PathBuf> {
    if let Some(p) = std::env::var_os("LUMIVOL_FFMPEG") {
        return Some(PathBuf::from(p));
    }
    std::env::split_paths(&std::env::var_os("PATH")?).map(|d| d.join("ffmpeg")).find(|p| p.is_file())
}

enum Sink {
    Apng(png::Writer<BufWriter<File>>),
    Gif(gif::Encoder<BufWriter<File>>),
    Mp4(Child),
    Frames(PathBuf),
}

/// An animation being written: [`AnimWriter::push`] each frame, then [`AnimWriter::finish`].
pub struct AnimWriter {
    path: PathBuf,
    width: usize,
    height: usize,
    frames: usize,
    fps: f64,
    pushed: usize,
    sink: Option<Sink>,
}

fn err(path: &Path, msg: impl std::fmt::Display) -> IoError {
    IoError::InFile {
        path: path.to_path_buf(),
        inner: Box::new(IoError::Format { format: "animation", msg: msg.to_string() }),
    }
}

fn create(path: &Path) -> Result<BufWriter<File>> {
    File::create(path).map(BufWriter::new).map_err(|e| IoError::Io { path: path.to_path_buf(), err: e })
}

impl AnimWriter {
    /// Starts `path` (format by [`AnimFormat::of`]) for `frames` frames of `width`×`height`
    /// at `fps` frames per second, looping forever where the format loops.
    pub fn create(path: &Path, width: usize, height: usize, frames: usize, fps: f64) -> Result<AnimWriter> {
        if !(fps.is_finite() && (0.1..=240.0).contains(&fps)) {
            return Err(err(path, format!("{fps} frames per second: give 0.1 to 240")));
        }
        if frames == 0 || width == 0 || height == 0 || width > u16::MAX as usize || height > u16::MAX as usize
        {
            return Err(err(path, format!("{frames} frames of {width}x{height}: nothing to write")));
        }
        let sink = match AnimFormat::of(path)? {
            AnimFormat::Apng => {
                let mut enc = png::Encoder::new(create(path)?, width as u32, height as u32);
                enc.set_color(png::ColorType::Rgba);
                enc.set_depth(png::BitDepth::Eight);
                let e = |x: png::EncodingError| err(path, x);
                enc.set_animated(frames as u32, 0).map_err(e)?;
                // The delay as a fraction of a second: fps = 24 gives 1/24; 12.5 gives 2/25.
                let den = (fps * 1000.0).round() as u32;
                let g = gcd(1000, den);
                enc.set_frame_delay((1000 / g) as u16, (den / g).min(u16::MAX as u32) as u16).map_err(e)?;
                Sink::Apng(enc.write_header().map_err(e)?)
            }
            AnimFormat::Gif => {
                let mut enc = gif::Encoder::new(create(path)?, width as u16, height as u16, &[])
                    .map_err(|x| err(path, x))?;
                enc.set_repeat(gif::Repeat::Infinite).map_err(|x| err(path, x))?;
                Sink::Gif(enc)
            }
            AnimFormat::Mp4 => Sink::Mp4(spawn_ffmpeg(path, width, height, fps)?),
            AnimFormat::Frames => {
                std::fs::create_dir_all(path)
                    .map_err(|e| IoError::Io { path: path.to_path_buf(), err: e })?;
                Sink::Frames(path.to_path_buf())
            }
        };
        Ok(AnimWriter { path: path.to_path_buf(), width, height, frames, fps, pushed: 0, sink: Some(sink) })
    }

    /// Frames written so far.
    pub fn pushed(&self) -> usize {
        self.pushed
    }

    /// Writes the next frame (the size given to [`AnimWriter::create`]).
    pub fn push(&mut self, img: &Image) -> Result<()> {
        if (img.width, img.height) != (self.width, self.height) {
            return Err(err(
                &self.path,
                format!("a {}x{} frame in a {}x{} animation", img.width, img.height, self.width, self.height),
            ));
        }
        if self.pushed == self.frames {
            return Err(err(&self.path, format!("more than the {} frames announced", self.frames)));
        }
        let rgba = img.to_rgba8();
        let path = self.path.clone();
        match self.sink.as_mut() {
            Some(Sink::Apng(w)) => {
                // One call, one frame: the first is the default image, then fcTL + fdAT.
                w.write_image_data(&rgba).map_err(|e| err(&path, e))?;
            }
            Some(Sink::Gif(enc)) => {
                let rgb: Vec<u8> = rgba.chunks_exact(4).flat_map(|p| [p[0], p[1], p[2]]).collect();
                let mut f = gif::Frame::from_rgb_speed(self.width as u16, self.height as u16, &rgb, 10);
                f.delay = (100.0 / self.fps).round().clamp(1.0, u16::MAX as f64) as u16;
                enc.write_frame(&f).map_err(|e| err(&path, e))?;
            }
            Some(Sink::Mp4(child)) => {
                let stdin = child.stdin.as_mut().ok_or_else(|| err(&path, "ffmpeg's input is closed"))?;
                if let Err(e) = stdin.write_all(&rgba) {
                    let why = ffmpeg_failure(child);
                    return Err(err(&path, format!("ffmpeg stopped taking frames ({e}){why}")));
                }
            }
            Some(Sink::Frames(dir)) => {
                crate::png::write_bytes(
                    &dir.join(format!("frame-{:04}.png", self.pushed)),
                    self.width,
                    self.height,
                    4,
                    &rgba,
                )?;
            }
            None => return Err(err(&path, "the animation is finished")),
        }
        self.pushed += 1;
        Ok(())
    }

    /// Ends the file (an animation with fewer frames than announced is an error: its player
    /// would wait for the rest).
    pub fn finish(mut self) -> Result<()> {
        let path = self.path.clone();
        if self.pushed != self.frames {
            return Err(err(&path, format!("{} of {} frames written", self.pushed, self.frames)));
        }
        match self.sink.take() {
            Some(Sink::Apng(w)) => w.finish().map_err(|e| err(&path, e)),
            Some(Sink::Gif(enc)) => {
                enc.into_inner().map_err(|e| err(&path, e))?.flush().map_err(|e| err(&path, e))
            }
            Some(Sink::Mp4(mut child)) => {
                drop(child.stdin.take());
                let status = child.wait().map_err(|e| err(&path, format!("ffmpeg: {e}")))?;
                if status.success() {
                    Ok(())
                } else {
                    Err(err(&path, format!("ffmpeg failed ({status}){}", ffmpeg_failure(&mut child))))
                }
            }
            Some(Sink::Frames(_)) | None => Ok(()),
        }
    }
}

impl Drop for AnimWriter {
    /// An animation abandoned before [`AnimWriter::finish`] (an error, a cancel): ffmpeg is
    /// stopped rather than left waiting, and the partial file removed, so no half movie is
    /// mistaken for a whole one (a folder's frames stay).
    fn drop(&mut self) {
        match self.sink.take() {
            Some(Sink::Mp4(mut child)) => {
                let _ = child.kill();
                let _ = child.wait();
                let _ = std::fs::remove_file(&self.path);
            }
            Some(sink @ (Sink::Apng(_) | Sink::Gif(_))) => {
                drop(sink);
                let _ = std::fs::remove_file(&self.path);
            }
            Some(Sink::Frames(_)) | None => {}
        }
    }
}

fn gcd(a: u32, b: u32) -> u32 {
    if b == 0 {
        a.max(1)
    } else {
        gcd(b, a % b)
    }
}

fn spawn_ffmpeg(path: &Path, width: usize, height: usize, fps: f64) -> Result<Child> {
    let Some(exe) = ffmpeg() else {
        return Err(err(
            path,
            "MP4 needs ffmpeg, which is not installed (not on PATH, LUMIVOL_FFMPEG unset): \
             install it (apt-get install ffmpeg), or write .gif or .png (animated PNG), which need nothing",
        ));
    };
    Command::new(&exe)
        .args(["-hide_banner", "-loglevel", "error", "-y", "-f", "rawvideo", "-pix_fmt", "rgba"])
        .args(["-s", &format!("{width}x{height}"), "-framerate", &format!("{fps}"), "-i", "-"])
        // H.264 wants even sizes and 4:2:0 for players to accept it.
        .args(["-vf", "pad=ceil(iw/2)*2:ceil(ih/2)*2", "-c:v", "libx264", "-pix_fmt", "yuv420p"])
        .arg(path)
        .stdin(Stdio::piped())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .map_err(|e| err(path, format!("cannot run {}: {e}", exe.display())))
}

/// ffmpeg's own words on why it stopped (a short excerpt), after it exited.
fn ffmpeg_failure(child: &mut Child) -> String {
    let _ = child.wait();
    let mut text = String::new();
    if let Some(mut e) = child.stderr.take() {
        let _ = (&mut e).take(4096).read_to_string(&mut text);
    }
    let line: String =
        text.lines().rev().find(|l| !l.trim().is_empty()).unwrap_or("").chars().take(200).collect();
    if line.is_empty() {
        String::new()
    } else {
        format!(": {line}")
    }
}
