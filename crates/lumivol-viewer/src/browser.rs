//! The "Open…" dialog: an in-app file browser (no toolkit dependency). [`FileBrowser`] is the
//! model — the current folder, its listing filtered to what the viewer opens, navigation, the
//! path field — tested without a window; [`show`] draws it as an egui window.
//!
//! Listed: folders (entered by a double click; *Open* on a folder reads it as a DICOM
//! series), volume files `lumivol_io::detect_format` recognises (NRRD/NHDR, NIfTI .nii and
//! .nii.gz, MetaImage .mha/.mhd, VTK .vtk/.vti, SLC, DICOM .dcm) and scenes (`.json`). Hidden
//! entries (a leading dot) only when asked for.

use crate::load::Source;
use crate::ViewerError;
use std::path::{Path, PathBuf};

/// What an entry is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EntryKind {
    /// A folder (entered; or opened as a DICOM series).
    Dir,
    /// A volume file of a format `lumivol_io` reads.
    Volume,
    /// A scene file (`.json`).
    Scene,
}

/// One listed entry.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Entry {
    /// Its file name.
    pub name: String,
    /// Its path.
    pub path: PathBuf,
    /// Folder, volume or scene.
    pub kind: EntryKind,
}

/// The file browser's model (see the module documentation).
#[derive(Debug, Clone)]
pub struct FileBrowser {
    dir: PathBuf,
    entries: Vec<Entry>,
    selected: Option<usize>,
    /// The path field: a path absolute or relative to the current folder.
    pub path: String,
    /// List hidden entries too.
    pub show_hidden: bool,
}

/// What opening `path` means: a scene for `.json`, else a volume file or DICOM folder.
pub fn source_for(path: &Path) -> Source {
    let scene = path.extension().is_some_and(|e| e.eq_ignore_ascii_case("json"));
    if scene {
        Source::Scene(path.to_path_buf())
    } else {
        Source::File(path.to_path_buf())
    }
}

/// The kind of `path` if the browser lists it.
fn kind_of(path: &Path) -> Option<EntryKind> {
    if path.is_dir() {
        return Some(EntryKind::Dir);
    }
    if path.extension().is_some_and(|e| e.eq_ignore_ascii_case("json")) {
        return Some(EntryKind::Scene);
    }
    lumivol_io::detect_format(path).map(|_| EntryKind::Volume)
}

impl FileBrowser {
    /// The browser in `dir` (made absolute). Errors: a folder that cannot be read.
    pub fn new(dir: &Path) -> Result<FileBrowser, ViewerError> {
        let mut b = FileBrowser {
            dir: PathBuf::new(),
            entries: vec![],
            selected: None,
            path: String::new(),
            show_hidden: false,
        };
        b.cd(dir)?;
        Ok(b)
    }

    /// The current folder.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// The listing: folders first, then files, each by name (case-insensitive).
    pub fn entries(&self) -> &[Entry] {
        &self.entries
    }

    /// The selected entry.
    pub fn selected(&self) -> Option<&Entry> {
        self.selected.and_then(|i| self.entries.get(i))
    }

    /// Enters `dir` (relative paths are relative to the current folder) and lists it; on an
    /// error the browser stays where it was.
    pub fn cd(&mut self, dir: &Path) -> Result<(), ViewerError> {
        let dir = self.absolute(dir);
        let dir = std::fs::canonicalize(&dir).map_err(|e| ViewerError::File(dir.clone(), e))?;
        let read = std::fs::read_dir(&dir).map_err(|e| ViewerError::File(dir.clone(), e))?;
        let mut entries: Vec<Entry> = read
            .filter_map(|e| e.ok())
            .filter_map(|e| {
                let name = e.file_name().to_string_lossy().into_owned();
                if name.starts_with('.') && !self.show_hidden {
                    return None;
                }
                let path = e.path();
                kind_of(&path).map(|kind| Entry { name, path, kind })
            })
            .collect();
        entries.sort_by_key(|e| (e.kind != EntryKind::Dir, e.name.to_lowercase()));
        self.dir = dir;
        self.entries = entries;
        self.selected = None;
        self.path = self.dir.display().to_string();
        Ok(())
    }

    /// Lists the current folder again (after `show_hidden` changed, or files appeared).
    pub fn refresh(&mut self) -> Result<(), ViewerError> {
        let d = self.dir.clone();
        self.cd(&d)
    }

    /// Goes to the parent folder (none above the root: stays).
    pub fn up(&mut self) -> Result<(), ViewerError> {
        match self.dir.parent().map(Path::to_path_buf) {
            Some(p) => self.cd(&p),
            None => Ok(()),
        }
    }

    /// Selects entry `i`: the path field shows its path.
    pub fn select(&mut self, i: usize) {
        if let Some(e) = self.entries.get(i) {
            self.path = e.path.display().to_string();
            self.selected = Some(i);
        }
    }

    /// A double click on entry `i`: a folder is entered (`None`), a file is what to open.
    pub fn activate(&mut self, i: usize) -> Result<Option<Source>, ViewerError> {
        let Some(e) = self.entries.get(i).cloned() else { return Ok(None) };
        match e.kind {
            EntryKind::Dir => self.cd(&e.path).map(|_| None),
            EntryKind::Volume | EntryKind::Scene => Ok(Some(source_for(&e.path))),
        }
    }

    /// Enter in the path field: a folder is entered (`None`), an existing file is what to
    /// open. Errors: a path that does not exist.
    pub fn go(&mut self) -> Result<Option<Source>, ViewerError> {
        let p = self.absolute(Path::new(self.path.trim()));
        if p.is_dir() {
            return self.cd(&p).map(|_| None);
        }
        if p.is_file() {
            return Ok(Some(source_for(&p)));
        }
        Err(ViewerError::File(p, std::io::Error::new(std::io::ErrorKind::NotFound, "no such file or folder")))
    }

    /// *Open*: the path field's file, or its folder as a DICOM series. Errors: an empty
    /// field, a path that does not exist.
    pub fn open(&self) -> Result<Source, ViewerError> {
        let field = self.path.trim();
        if field.is_empty() {
            return Err(ViewerError::Core(lumivol_core::CoreError::InvalidParameter(
                "choose a file or type a path".into(),
            )));
        }
        let p = self.absolute(Path::new(field));
        if !p.exists() {
            return Err(ViewerError::File(
                p,
                std::io::Error::new(std::io::ErrorKind::NotFound, "no such file or folder"),
            ));
        }
        Ok(source_for(&p))
    }

    fn absolute(&self, p: &Path) -> PathBuf {
        if p.is_absolute() || self.dir.as_os_str().is_empty() {
            p.to_path_buf()
        } else {
            self.dir.join(p)
        }
    }
}

/// What the browser window asks for.
#[derive(Debug, Clone, PartialEq)]
pub enum Outcome {
    /// Still open.
    Open,
    /// Open this.
    Chosen(Source),
    /// Closed without a choice.
    Cancelled,
}

/// Draws the browser window; errors go to `message`.
pub fn show(ctx: &egui::Context, b: &mut FileBrowser, message: &mut String) -> Outcome {
    let mut out = Outcome::Open;
    let report = |r: Result<(), ViewerError>, message: &mut String| {
        if let Err(e) = r {
            *message = e.to_string();
        }
    };
    let mut open = true;
    egui::Window::new("Open a volume or scene")
        .open(&mut open)
        .default_size([520.0, 420.0])
        .collapsible(false)
        .show(ctx, |ui| {
            ui.horizontal(|ui| {
                if ui.button("⬆ Parent").clicked() {
                    report(b.up(), message);
                }
                ui.label(b.dir().display().to_string());
            });
            ui.horizontal(|ui| {
                let l = ui.label("Path:");
                let r =
                    ui.add(egui::TextEdit::singleline(&mut b.path).desired_width(380.0)).labelled_by(l.id);
                if ui.button("Go").clicked()
                    || (r.lost_focus() && ui.input(|i| i.key_pressed(egui::Key::Enter)))
                {
                    match b.go() {
                        Ok(Some(s)) => out = Outcome::Chosen(s),
                        Ok(None) => {}
                        Err(e) => *message = e.to_string(),
                    }
                }
            });
            ui.separator();
            let mut clicked = None;
            let mut activated = None;
            egui::ScrollArea::vertical().max_height(280.0).auto_shrink([false, false]).show(ui, |ui| {
                for (i, e) in b.entries().iter().enumerate() {
                    let label = match e.kind {
                        EntryKind::Dir => format!("📁 {}/", e.name),
                        EntryKind::Volume => format!("🗋 {}", e.name),
                        EntryKind::Scene => format!("🎬 {}", e.name),
                    };
                    let r = ui.selectable_label(b.selected == Some(i), label);
                    if r.double_clicked() {
                        activated = Some(i);
                    } else if r.clicked() {
                        clicked = Some(i);
                    }
                }
                if b.entries().is_empty() {
                    ui.weak("no folders or files lumivol opens here");
                }
            });
            if let Some(i) = clicked {
                b.select(i);
            }
            if let Some(i) = activated {
                match b.activate(i) {
                    Ok(Some(s)) => out = Outcome::Chosen(s),
                    Ok(None) => {}
                    Err(e) => *message = e.to_string(),
                }
            }
            ui.separator();
            ui.horizontal(|ui| {
                if ui.button("Open").clicked() {
                    match b.open() {
                        Ok(s) => out = Outcome::Chosen(s),
                        Err(e) => *message = e.to_string(),
                    }
                }
                if ui.button("Cancel").clicked() {
                    out = Outcome::Cancelled;
                }
                let mut hidden = b.show_hidden;
                if ui.checkbox(&mut hidden, "hidden files").changed() {
                    b.show_hidden = hidden;
                    report(b.refresh(), message);
                }
            });
        });
    if !open && out == Outcome::Open {
        out = Outcome::Cancelled;
    }
    out
}
