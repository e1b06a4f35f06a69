//! Diagnostics of the real window (`lumivol view --frames N --screenshot FILE`): once a
//! volume is shown, the camera orbits 2° on each of N UI passes (as a user dragging; frames
//! may be rendered at reduced resolution meanwhile), then stands still; once the viewer has
//! settled (or two minutes after the window opened) the window's own picture (panels, editor, image, as the
//! integration read it back) is written as a PNG, the frame times go to stderr, and the window
//! closes.

use super::ViewerApp;
use std::sync::{Arc, Mutex};

impl ViewerApp {
    /// Step 4 of a frame, with `exit_after_frames` set: the screenshot, the report, the close.
    pub(super) fn diagnostics(&mut self, ctx: &egui::Context) {
        let Some(n) = self.exit_after_frames else { return };
        if self.frames_shown > 0 {
            self.passes += 1;
            if self.passes <= n {
                self.state.orbit(2.0, 0.0);
            }
        }
        // Settled after the orbit, or (a load or a computation that fails or never ends) two
        // minutes after the window opened.
        let late = self.opened.elapsed() > std::time::Duration::from_secs(120);
        let due = (self.passes > n && self.is_settled()) || late;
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
        let median = |v: &[f64]| {
            let mut t = v.to_vec();
            t.sort_by(f64::total_cmp);
            t.get(t.len() / 2).copied().unwrap_or(f64::NAN)
        };
        let size = self.last_frame.as_ref().map(|f| (f.image.width, f.image.height)).unwrap_or_default();
        eprintln!(
            "viewer: {} UI passes, {} frames shown, last {}×{} on {}, render median {:.1} ms, interval between frames shown median {:.1} ms{}",
            self.passes,
            self.frames_shown,
            size.0,
            size.1,
            self.renderer_name,
            median(&self.render_ms),
            median(&self.intervals_ms),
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
