//! Diagnostics of the real window (`lumivol view --frames N --screenshot FILE`): after N
//! frames shown — earlier frames may still be loading or refining, so once the viewer has
//! settled, or at 2N frames at the latest — the window's own picture (panels, editor, image,
//! as the integration read it back) is written as a PNG, the frame times go to stderr, and
//! the window closes.

use super::ViewerApp;
use std::sync::{Arc, Mutex};

impl ViewerApp {
    /// Step 4 of a frame, with `exit_after_frames` set: the screenshot, the report, the close.
    pub(super) fn diagnostics(&mut self, ctx: &egui::Context) {
        let Some(n) = self.exit_after_frames else { return };
        let due = self.frames_shown >= n && (self.is_settled() || self.frames_shown >= 2 * n);
        if !due {
            ctx.request_repaint();
            return;
        }
        match (&self.screenshot_to, &self.shot) {
            (Some(path), None) => {
                let done = Arc::new(Mutex::new(None));
                self.shot = Some(done.clone());
                let (path, c) = (path.clone(), ctx.clone());
                ctx.request_screenshot(move |img| {
                    let msg = match write_color_image(&path, &img) {
                        Ok(()) => format!("wrote {} ({}×{})", path.display(), img.size[0], img.size[1]),
                        Err(e) => format!("screenshot: {e}"),
                    };
                    if let Ok(mut d) = done.lock() {
                        *d = Some(msg);
                    }
                    c.request_repaint();
                });
                ctx.request_repaint();
            }
            (Some(_), Some(done)) => {
                let msg = done.lock().ok().and_then(|d| d.clone());
                match msg {
                    Some(m) => {
                        eprintln!("{m}");
                        self.report_and_close(ctx);
                    }
                    None => ctx.request_repaint(),
                }
            }
            (None, _) => self.report_and_close(ctx),
        }
    }

    fn report_and_close(&mut self, ctx: &egui::Context) {
        let mut t = self.render_ms.clone();
        t.sort_by(f64::total_cmp);
        let median = t.get(t.len() / 2).copied().unwrap_or(f64::NAN);
        let size = self.last_frame.as_ref().map(|f| (f.image.width, f.image.height)).unwrap_or_default();
        eprintln!(
            "viewer: {} frames, last {}×{} on {}, render median {median:.1} ms, last frame interval {:.1} ms{}",
            self.frames_shown,
            size.0,
            size.1,
            self.renderer_name,
            self.frame_interval_ms,
            if self.message.is_empty() { String::new() } else { format!(", status: {}", self.message) }
        );
        self.exit_after_frames = None;
        ctx.send_viewport_cmd(egui::ViewportCommand::Close);
    }
}

fn write_color_image(path: &std::path::Path, img: &egui::ColorImage) -> Result<(), crate::ViewerError> {
    let file = std::fs::File::create(path).map_err(|e| crate::ViewerError::File(path.into(), e))?;
    let mut enc = png::Encoder::new(std::io::BufWriter::new(file), img.size[0] as u32, img.size[1] as u32);
    enc.set_color(png::ColorType::Rgba);
    enc.set_depth(png::BitDepth::Eight);
    let err = |e: png::EncodingError| crate::ViewerError::Png(path.into(), e.to_string());
    let mut w = enc.write_header().map_err(err)?;
    let bytes: Vec<u8> = img.pixels.iter().flat_map(|c| c.to_array()).collect();
    w.write_image_data(&bytes).map_err(err)?;
    Ok(())
}
