//! The eframe application: panels around the rendered image, the transfer-function editor
//! below it, the status line at the bottom.
//!
//! Controls on the image: drag (left button) orbits, drag with the right or middle button or
//! with Shift pans, the wheel zooms, a double click resets the view. Files dropped on the
//! window are opened (a `.json` file as a scene); *Open…* shows the file browser
//! ([`crate::browser`]). The left panel is [`crate::controls`]; the illumination volumes are
//! computed by [`crate::illum::Illumination`].

use crate::browser::{self, FileBrowser, Outcome};
use crate::frame::{Frame, RenderWorker, WorkerReport};
use crate::illum::{DaoCache, Illumination};
use crate::load::{Loader, Source};
use crate::record::{Recorder, Turntable};
use crate::state::{LaoKey, ViewerState};
use crate::tf_widget::{self, EditorState};
use crate::ViewerError;
use lumivol_core::phantom::Builtin;
use lumivol_engine::{BackendRequest, PassBackends};
use std::path::{Path, PathBuf};

mod diag;
use std::time::{Duration, Instant};

/// How the viewer starts.
#[derive(Debug, Clone)]
pub struct ViewerOptions {
    /// What to open first (`None`: the built-in Shepp–Logan head).
    pub source: Option<Source>,
    /// Where frames are rendered (the engine's policy: `auto` takes a hardware GPU, else the
    /// CPU).
    pub backend: BackendRequest,
    /// Where the LAO and GLP passes run (the same policy; `auto` keeps them on the CPU on a
    /// software adapter, where the CPU's sweep is much faster).
    pub passes: PassBackends,
    /// Time budget of one LAO refinement step.
    pub refine_budget: Duration,
    /// Render time a frame should keep to while the view is being moved: frames predicted to
    /// take longer are rendered at a lower resolution (at least a quarter along each axis)
    /// and the full-resolution frame follows once the view stands still.
    pub frame_budget: Duration,
    /// Where the DAO preprocessing is cached.
    pub dao_cache: DaoCache,
    /// Diagnostics: orbit the camera on this many UI passes, then, once settled, write the
    /// window's picture to `screenshot` if set, report the frame times and close
    /// (see `app/diag.rs`).
    pub exit_after_frames: Option<u64>,
    /// Diagnostics: where [`ViewerOptions::exit_after_frames`] writes the window's picture.
    pub screenshot: Option<PathBuf>,
    /// The starting level of detail (`lumivol view --lod-ratio …`; `None`: full resolution;
    /// a scene's own replaces it).
    pub lod: Option<lumivol_core::multires::LodParams>,
}

impl Default for ViewerOptions {
    fn default() -> Self {
        ViewerOptions {
            source: None,
            backend: BackendRequest::Auto,
            passes: PassBackends::default(),
            refine_budget: Duration::from_millis(100),
            frame_budget: Duration::from_millis(60),
            dao_cache: DaoCache::Default,
            exit_after_frames: None,
            screenshot: None,
            lod: None,
        }
    }
}

/// Text fields of the top bar.
#[derive(Debug, Clone)]
struct Paths {
    open: String,
    scene: String,
    screenshot: String,
    movie: String,
}

/// The viewer application (see the module documentation).
pub struct ViewerApp {
    /// The state the UI edits.
    pub state: ViewerState,
    worker: RenderWorker,
    illum: Illumination,
    browser: Option<FileBrowser>,
    loader: Option<Loader>,
    backend: BackendRequest,
    texture: Option<egui::TextureHandle>,
    last_frame: Option<Frame>,
    last_shown: Option<Instant>,
    frame_interval_ms: f64,
    frames_shown: u64,
    need_frame: bool,
    volume_ready: bool,
    message: String,
    paths: Paths,
    builtin: (String, usize),
    editor: EditorState,
    light_angles: (f64, f64),
    renderer_name: String,
    view_rect: Option<egui::Rect>,
    frame_budget_ms: f64,
    /// Render milliseconds per pixel of the last frame.
    ms_per_pixel: Option<f64>,
    /// The last frame asked for was at reduced resolution.
    reduced: bool,
    last_change: Instant,
    /// Render milliseconds of the frames shown, and the intervals between them (for the
    /// diagnostics' report).
    render_ms: Vec<f64>,
    intervals_ms: Vec<f64>,
    /// UI passes so far and when the window opened (for the diagnostics).
    passes: u64,
    opened: Instant,
    exit_after_frames: Option<u64>,
    screenshot_to: Option<PathBuf>,
    /// The window screenshot asked for, and what came of it once written.
    shot: Option<std::sync::Arc<std::sync::Mutex<Option<String>>>>,
    /// Where recordings run their passes, and their DAO cache (the options').
    pass_backends: PassBackends,
    dao_cache: DaoCache,
    /// The turntable to record, and the recording under way.
    turntable: Turntable,
    recorder: Option<Recorder>,
}

impl ViewerApp {
    /// The application, starting to open `options.source`. `ctx` is woken by the background
    /// threads.
    pub fn new(ctx: &egui::Context, options: ViewerOptions) -> ViewerApp {
        let (c1, c2) = (ctx.clone(), ctx.clone());
        let mut app = ViewerApp {
            state: ViewerState::new(),
            worker: RenderWorker::new(move || c1.request_repaint()),
            illum: Illumination::new(
                options.refine_budget,
                options.dao_cache.clone(),
                options.passes,
                move || c2.request_repaint(),
            ),
            browser: None,
            loader: None,
            backend: options.backend,
            texture: None,
            last_frame: None,
            last_shown: None,
            frame_interval_ms: 0.0,
            frames_shown: 0,
            need_frame: false,
            volume_ready: false,
            message: String::new(),
            paths: Paths {
                open: String::new(),
                scene: "scene.json".into(),
                screenshot: "screenshot.png".into(),
                movie: "turntable.gif".into(),
            },
            builtin: ("shepp-logan".into(), 128),
            editor: EditorState::default(),
            light_angles: (30.0, 30.0),
            renderer_name: String::new(),
            view_rect: None,
            frame_budget_ms: options.frame_budget.as_secs_f64() * 1e3,
            ms_per_pixel: None,
            reduced: false,
            last_change: Instant::now(),
            render_ms: vec![],
            intervals_ms: vec![],
            passes: 0,
            opened: Instant::now(),
            exit_after_frames: options.exit_after_frames,
            screenshot_to: options.screenshot.clone(),
            shot: None,
            pass_backends: options.passes,
            dao_cache: options.dao_cache.clone(),
            turntable: Turntable::default(),
            recorder: None,
        };
        if let Err(e) = app.state.set_lod(options.lod) {
            app.message = e.to_string();
        }
        let source = options.source.unwrap_or(Source::Builtin { name: "shepp-logan".into(), size: 128 });
        if let Source::File(p) = &source {
            app.paths.open = p.display().to_string();
        }
        app.open(ctx, source);
        app
    }

    /// Starts opening `source` in the background (the current view stays until it is ready).
    pub fn open(&mut self, ctx: &egui::Context, source: Source) {
        let c = ctx.clone();
        self.loader = Some(Loader::start(source, move || c.request_repaint()));
    }

    /// Frames shown so far.
    pub fn frames_shown(&self) -> u64 {
        self.frames_shown
    }

    /// The last frame shown.
    pub fn last_frame(&self) -> Option<&Frame> {
        self.last_frame.as_ref()
    }

    /// LAO directions done and in all (0, 0 when no LAO technique ran).
    pub fn refine_progress(&self) -> (usize, usize) {
        self.illum.refiner().progress()
    }

    /// The key of the LAO volume under refinement.
    pub fn refine_key(&self) -> Option<LaoKey> {
        self.illum.refiner().key()
    }

    /// The illumination volumes' computations.
    pub fn illumination(&self) -> &Illumination {
        &self.illum
    }

    /// Render milliseconds of every frame shown so far.
    pub fn render_times(&self) -> &[f64] {
        &self.render_ms
    }

    /// The file browser, while it is open.
    pub fn browser(&mut self) -> Option<&mut FileBrowser> {
        self.browser.as_mut()
    }

    /// Where the image and the transfer-function editor (plot and colour bar) were drawn in
    /// the last frame, in points (for tests).
    pub fn layout(&self) -> (Option<egui::Rect>, Option<egui::Rect>) {
        (self.view_rect, self.editor.rect)
    }

    /// The status line's message (errors, saved files).
    pub fn message(&self) -> &str {
        &self.message
    }

    /// True when nothing is loading, refining or rendering and the last frame shows the state.
    pub fn is_settled(&self) -> bool {
        self.loader.is_none()
            && self.volume_ready
            && !self.illum.busy(&self.state)
            && self.illum.usable(&self.state)
            && !self.worker.busy()
            && !self.need_frame
            && !self.reduced
            && self.frames_shown > 0
    }

    /// Saves the current scene as JSON.
    pub fn save_scene(&self, path: &Path) -> Result<(), ViewerError> {
        let scene = self.state.scene().ok_or_else(|| {
            ViewerError::Core(lumivol_core::CoreError::InvalidParameter("no volume loaded".into()))
        })?;
        std::fs::write(path, scene.to_json_string()).map_err(|e| ViewerError::File(path.into(), e))
    }

    /// Starts recording a turntable of the scene on screen to the movie field's file (see
    /// [`crate::record`]); the status line follows it.
    pub fn record_turntable(&mut self, ctx: &egui::Context) {
        let (Some(scene), Some(vc)) = (self.state.scene(), self.state.context()) else {
            self.message = "no volume loaded".into();
            return;
        };
        let t = Turntable { out: PathBuf::from(self.paths.movie.trim()), ..self.turntable.clone() };
        let c = ctx.clone();
        let started = Recorder::start(
            scene,
            vc.volume().clone(),
            self.backend,
            self.pass_backends,
            self.dao_cache.clone(),
            &t,
            move || c.request_repaint(),
        );
        match started {
            Ok(r) => {
                self.message = format!("recording {}", t.out.display());
                self.recorder = Some(r);
            }
            Err(e) => self.message = e.to_string(),
        }
    }

    /// The recording under way.
    pub fn recorder(&self) -> Option<&Recorder> {
        self.recorder.as_ref()
    }

    /// Step 1b: the recording's progress or its end, on the status line.
    fn poll_recorder(&mut self, ctx: &egui::Context) {
        let Some(r) = self.recorder.as_mut() else { return };
        let out = r.out().display().to_string();
        match r.poll() {
            None => {
                let (stage, f) = r.stage();
                self.message = format!("recording {out}: {stage} {:.0} %", f * 100.0);
                ctx.request_repaint_after(Duration::from_millis(200));
            }
            Some(done) => {
                self.message = match done {
                    Ok(rec) => format!(
                        "wrote {out} ({} frames, {:.1} frames/s)",
                        rec.frame_ms.len(),
                        rec.frame_ms.len() as f64 / rec.frames_s.max(1e-9)
                    ),
                    Err(e) if e.is_cancelled() => format!("recording stopped; {out} not written"),
                    Err(e) => e.to_string(),
                };
                self.recorder = None;
            }
        }
    }

    /// Writes the last frame as a PNG.
    pub fn screenshot(&self, path: &Path) -> Result<(), ViewerError> {
        let f = self.last_frame.as_ref().ok_or_else(|| {
            ViewerError::Core(lumivol_core::CoreError::InvalidParameter("no frame yet".into()))
        })?;
        crate::write_png(path, &f.image)
    }

    /// Step 1 of a frame: what the background threads finished.
    fn poll_background(&mut self, ctx: &egui::Context) {
        if let Some(result) = self.loader.as_ref().and_then(Loader::poll) {
            self.loader = None;
            match result {
                Ok(l) => {
                    let tf = l.tf.clone();
                    match self.state.set_volume(l.volume, l.input, tf) {
                        Ok(()) => {
                            if let Some(scene) = &l.scene {
                                if let Err(e) = self.state.apply_scene(scene) {
                                    self.message = format!("scene: {e}");
                                }
                                if let Some(a) = self.state.light_angles() {
                                    self.light_angles = a;
                                }
                            }
                            self.volume_ready = false;
                            if let Some(ctx) = self.state.context() {
                                self.worker.set_volume(ctx.clone(), self.backend);
                            }
                            self.message = format!("opened {}", l_name(&self.state));
                        }
                        Err(e) => self.message = e.to_string(),
                    }
                }
                Err(e) => self.message = e,
            }
        }
        for r in self.worker.poll() {
            match r {
                WorkerReport::Ready { reason } => {
                    self.volume_ready = true;
                    self.need_frame = true;
                    if let Some(r) = reason {
                        self.message = r;
                    }
                }
                WorkerReport::Frame(f) => {
                    let img = egui::ColorImage::from_rgba_unmultiplied(
                        [f.image.width, f.image.height],
                        &f.image.to_rgba8(),
                    );
                    match &mut self.texture {
                        Some(t) => t.set(img, egui::TextureOptions::LINEAR),
                        None => {
                            self.texture =
                                Some(ctx.load_texture("lumivol-frame", img, egui::TextureOptions::LINEAR))
                        }
                    }
                    let now = Instant::now();
                    if let Some(t) = self.last_shown {
                        self.frame_interval_ms = (now - t).as_secs_f64() * 1e3;
                        self.intervals_ms.push(self.frame_interval_ms);
                    }
                    self.last_shown = Some(now);
                    self.renderer_name = f.renderer.clone();
                    self.ms_per_pixel = Some(f.render_ms / (f.image.width * f.image.height).max(1) as f64);
                    self.frames_shown += 1;
                    self.render_ms.push(f.render_ms);
                    self.last_frame = Some(*f);
                }
                WorkerReport::Cancelled(_) => {}
                WorkerReport::Error(e) => self.message = e,
            }
        }
        if let Some(v) = self.illum.poll(&self.state) {
            self.worker.set_illumination(Some(v));
            self.need_frame = true;
        }
        if let Some(n) = self.illum.take_notes().pop() {
            self.message = n;
        }
        if let Some(f) = self.illum.failure(&self.state) {
            self.message = f;
        }
    }

    /// Step 3 of a frame: what the UI changed goes to the threads; a frame is asked for.
    fn sync(&mut self) {
        let ch = self.state.take_changes();
        if ch.tf {
            self.worker.set_transfer_function(self.state.tf().clone());
        }
        self.need_frame |= ch.frame;
        // A multiresolution build for a block size no longer asked for is given up (its frame
        // comes back cancelled, and the state's is asked for).
        let building = self.worker.in_flight_block();
        if ch.frame && building.is_some() && self.state.lod().map(|l| l.block) != building {
            self.worker.cancel_preparation();
        }
        if let Err(e) = self.illum.sync(&self.state) {
            self.message = e.to_string();
        }
        // After a reduced frame, once the view has stood still for 150 ms, the full one.
        if ch.frame {
            self.last_change = Instant::now();
        } else if self.reduced && self.last_change.elapsed() > Duration::from_millis(150) {
            self.need_frame = true;
        }
        // A LAO frame waits for the first estimate of its key (published at once), a GLP frame
        // for its ambient term, a DAO frame for its volume under τ.
        let illum_ok = self.illum.usable(&self.state);
        if self.need_frame && self.volume_ready && illum_ok && !self.worker.busy() {
            if let Some(cam) = self.state.frame_camera() {
                let mut p = self.state.render_params();
                let s = if ch.frame { self.interactive_scale(p.width * p.height) } else { 1.0 };
                if s < 1.0 {
                    p.width = ((p.width as f64 * s).round() as usize).max(16);
                    p.height = ((p.height as f64 * s).round() as usize).max(16);
                }
                self.reduced = s < 1.0;
                self.worker.request(cam, p, self.state.lod().copied());
                self.need_frame = false;
            }
        }
    }

    /// The scale (1 or less) of a frame of `pixels` pixels that keeps to the frame budget,
    /// from the last frame's time per pixel: `√(budget / predicted)`, at least ¼.
    fn interactive_scale(&self, pixels: usize) -> f64 {
        match self.ms_per_pixel {
            Some(m) if m * pixels as f64 > self.frame_budget_ms => {
                (self.frame_budget_ms / (m * pixels as f64)).sqrt().clamp(0.25, 1.0)
            }
            _ => 1.0,
        }
    }

    /// The whole UI of one frame (what `eframe::App::ui` calls; tests call it headless).
    pub fn show(&mut self, ui: &mut egui::Ui) {
        let ctx = ui.ctx().clone();
        self.poll_background(&ctx);
        self.poll_recorder(&ctx);
        self.handle_drops(&ctx);
        egui::Panel::top("lumivol-top").show(ui, |ui| self.top_bar(ui));
        egui::Panel::bottom("lumivol-status").show(ui, |ui| self.status_line(ui));
        egui::Panel::bottom("lumivol-tf").resizable(true).default_size(230.0).show(ui, |ui| {
            if let Some(m) = tf_widget::show(ui, &mut self.state, &mut self.editor) {
                self.message = m;
            }
        });
        egui::Panel::left("lumivol-controls").default_size(230.0).show(ui, |ui| {
            let lod = crate::controls::LodStatus {
                preparing: self.worker.preparing(),
                report: self.last_frame.as_ref().and_then(|f| f.lod.as_ref()),
            };
            if let Some(m) = crate::controls::show(ui, &mut self.state, &mut self.light_angles, &lod) {
                self.message = m;
            }
        });
        egui::CentralPanel::no_frame().show(ui, |ui| self.view(ui));
        if let Some(b) = self.browser.as_mut() {
            match browser::show(&ctx, b, &mut self.message) {
                Outcome::Open => {}
                Outcome::Cancelled => self.browser = None,
                Outcome::Chosen(src) => {
                    self.browser = None;
                    if let Source::File(p) | Source::Scene(p) = &src {
                        self.paths.open = p.display().to_string();
                    }
                    self.open(&ctx, src);
                }
            }
        }
        self.sync();
        self.diagnostics(&ctx);
        if self.loader.is_some()
            || self.illum.busy(&self.state)
            || self.worker.busy()
            || self.need_frame
            || self.reduced
        {
            ctx.request_repaint_after(Duration::from_millis(30));
        }
    }

    fn handle_drops(&mut self, ctx: &egui::Context) {
        let dropped: Vec<PathBuf> = ctx.input(|i| {
            i.raw
                .dropped_files
                .iter()
                .map(|f| f.path().to_path_buf())
                .filter(|p| !p.as_os_str().is_empty())
                .collect()
        });
        if let Some(p) = dropped.into_iter().next() {
            let is_scene = p.extension().is_some_and(|e| e == "json");
            self.paths.open = p.display().to_string();
            self.open(ctx, if is_scene { Source::Scene(p) } else { Source::File(p) });
        }
    }

    fn top_bar(&mut self, ui: &mut egui::Ui) {
        let ctx = ui.ctx().clone();
        ui.horizontal_wrapped(|ui| {
            let l = ui.label("File:");
            ui.add(
                egui::TextEdit::singleline(&mut self.paths.open)
                    .desired_width(220.0)
                    .hint_text("path or drop a file"),
            )
            .labelled_by(l.id);
            if ui.button("Open").clicked() && !self.paths.open.trim().is_empty() {
                let p = PathBuf::from(self.paths.open.trim());
                self.open(&ctx, browser::source_for(&p));
            }
            if ui.button("Open…").clicked() {
                self.open_browser();
            }
            ui.separator();
            egui::ComboBox::from_label("built-in").selected_text(self.builtin.0.clone()).show_ui(ui, |ui| {
                for n in Builtin::NAMES {
                    ui.selectable_value(&mut self.builtin.0, n.to_string(), n);
                }
            });
            let l = ui.label("size");
            ui.add(egui::DragValue::new(&mut self.builtin.1).range(8..=512).suffix("³")).labelled_by(l.id);
            if ui.button("Built-in").clicked() {
                let (name, size) = self.builtin.clone();
                self.open(&ctx, Source::Builtin { name, size });
            }
            ui.separator();
            let l = ui.label("Scene:");
            ui.add(egui::TextEdit::singleline(&mut self.paths.scene).desired_width(120.0)).labelled_by(l.id);
            if ui.button("Save scene").clicked() {
                let p = PathBuf::from(&self.paths.scene);
                self.message = match self.save_scene(&p) {
                    Ok(()) => format!("saved {}", p.display()),
                    Err(e) => e.to_string(),
                };
            }
            if ui.button("Load scene").clicked() {
                self.open(&ctx, Source::Scene(PathBuf::from(&self.paths.scene)));
            }
            ui.separator();
            let l = ui.label("PNG:");
            ui.add(egui::TextEdit::singleline(&mut self.paths.screenshot).desired_width(120.0))
                .labelled_by(l.id);
            if ui.button("Screenshot").clicked() {
                let p = PathBuf::from(&self.paths.screenshot);
                self.message = match self.screenshot(&p) {
                    Ok(()) => format!("wrote {}", p.display()),
                    Err(e) => e.to_string(),
                };
            }
            ui.separator();
            let l = ui.label("Movie:");
            ui.add(egui::TextEdit::singleline(&mut self.paths.movie).desired_width(110.0)).labelled_by(l.id);
            ui.add(egui::DragValue::new(&mut self.turntable.frames).range(2..=3600).suffix(" frames"));
            if let Some(r) = &self.recorder {
                if ui.button("Stop recording").clicked() {
                    r.cancel();
                }
            } else if ui.button("Record turntable").clicked() {
                self.record_turntable(&ctx);
            }
        });
    }

    /// Shows the file browser in the folder of the path field's file, else the working folder.
    pub fn open_browser(&mut self) {
        let typed = PathBuf::from(self.paths.open.trim());
        let dir = if typed.is_dir() {
            typed
        } else {
            typed.parent().filter(|p| p.is_dir()).map(Path::to_path_buf).unwrap_or_else(|| PathBuf::from("."))
        };
        match FileBrowser::new(&dir).or_else(|_| FileBrowser::new(Path::new("."))) {
            Ok(b) => self.browser = Some(b),
            Err(e) => self.message = e.to_string(),
        }
    }

    fn report(&mut self, r: lumivol_core::Result<()>) {
        if let Err(e) = r {
            self.message = e.to_string();
        }
    }

    fn view(&mut self, ui: &mut egui::Ui) {
        let rect = ui.available_rect_before_wrap();
        self.view_rect = Some(rect);
        let ppp = ui.ctx().pixels_per_point();
        let (w, h) = (
            ((rect.width() * ppp).round() as usize).max(16),
            ((rect.height() * ppp).round() as usize).max(16),
        );
        let r = self.state.set_size(w, h);
        self.report(r);
        let resp = ui.allocate_rect(rect, egui::Sense::click_and_drag());
        ui.painter().rect_filled(rect, 0.0, egui::Color32::BLACK);
        if let Some(t) = &self.texture {
            let uv = egui::Rect::from_min_max(egui::pos2(0.0, 0.0), egui::pos2(1.0, 1.0));
            ui.painter().image(t.id(), rect, uv, egui::Color32::WHITE);
        } else {
            ui.painter().text(
                rect.center(),
                egui::Align2::CENTER_CENTER,
                "loading…",
                egui::FontId::proportional(18.0),
                egui::Color32::GRAY,
            );
        }
        // Mouse: orbit, pan, zoom, reset.
        let d = resp.drag_delta();
        let shift = ui.input(|i| i.modifiers.shift);
        if resp.dragged_by(egui::PointerButton::Primary) && !shift {
            self.state.orbit(-d.x as f64 * 0.4, d.y as f64 * 0.4);
        } else if resp.dragged_by(egui::PointerButton::Secondary)
            || resp.dragged_by(egui::PointerButton::Middle)
            || (resp.dragged_by(egui::PointerButton::Primary) && shift)
        {
            let s = 2.0 / (rect.height() as f64 * self.state.camera().zoom);
            self.state.pan_by(-d.x as f64 * s, d.y as f64 * s);
        }
        if resp.hovered() {
            let scroll = ui.input(|i| i.smooth_scroll_delta.y);
            if scroll != 0.0 {
                self.state.zoom_by((scroll as f64 * 0.003).exp());
            }
        }
        if resp.double_clicked() {
            self.state.reset_view();
        }
    }

    fn status_line(&mut self, ui: &mut egui::Ui) {
        ui.horizontal(|ui| {
            if let Some(l) = &self.loader {
                ui.spinner();
                ui.label(format!("loading {} ({:.1} s)", l.what, l.started.elapsed().as_secs_f64()));
                ui.separator();
            } else if !self.volume_ready && self.state.volume().is_some() {
                ui.spinner();
                ui.label("uploading…");
                ui.separator();
            } else if let Some((stage, done)) = self.worker.preparing() {
                ui.spinner();
                ui.label(format!("{stage} {:.0} %", done * 100.0));
                ui.separator();
            }
            if let Some(f) = &self.last_frame {
                ui.label(format!(
                    "frame {:.0} ms (render {:.0} ms) · {}×{} · {}",
                    self.frame_interval_ms, f.render_ms, f.image.width, f.image.height, self.renderer_name
                ));
            }
            if let Some(st) = self.illum.status(&self.state) {
                ui.separator();
                if self.illum.busy(&self.state) {
                    ui.spinner();
                }
                ui.label(st);
            }
            if !self.message.is_empty() {
                ui.separator();
                ui.label(&self.message);
            }
        });
    }
}

fn l_name(s: &ViewerState) -> String {
    s.volume().map(|v| format!("{} {:?}", v.name, v.dims())).unwrap_or_default()
}

impl eframe::App for ViewerApp {
    fn ui(&mut self, ui: &mut egui::Ui, _frame: &mut eframe::Frame) {
        self.show(ui);
    }
}

/// Opens the viewer window (eframe on wgpu) and runs it until it is closed.
pub fn run(options: ViewerOptions) -> Result<(), ViewerError> {
    let native = eframe::NativeOptions {
        viewport: egui::ViewportBuilder::default().with_inner_size([1280.0, 860.0]).with_title("lumivol"),
        ..Default::default()
    };
    eframe::run_native(
        "lumivol",
        native,
        Box::new(move |cc| Ok(Box::new(ViewerApp::new(&cc.egui_ctx, options)))),
    )
    .map_err(|e| ViewerError::Window(e.to_string()))
}
