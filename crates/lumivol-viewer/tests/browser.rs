//! The *Open…* dialog's model on a temporary folder: the listing and its filter, navigation,
//! the path field, and errors for paths that are not there.

use lumivol_viewer::browser::{EntryKind, FileBrowser};
use lumivol_viewer::load::Source;
use std::fs;

fn names(b: &FileBrowser) -> Vec<(String, EntryKind)> {
    b.entries().iter().map(|e| (e.name.clone(), e.kind)).collect()
}

#[test]
fn lists_folders_then_readable_files_and_navigates() {
    let t = tempfile::tempdir().unwrap();
    let root = fs::canonicalize(t.path()).unwrap();
    for f in ["b.nrrd", "A.nii.gz", "c.mha", "d.vti", "e.vtk", "f.nhdr", "g.mhd", "h.nii", "view.json"] {
        fs::write(root.join(f), b"").unwrap();
    }
    for f in ["notes.txt", "image.png", "raw.bin", ".hidden.nrrd"] {
        fs::write(root.join(f), b"").unwrap();
    }
    fs::create_dir(root.join("series")).unwrap();
    fs::write(root.join("series").join("1.dcm"), b"").unwrap();
    fs::create_dir(root.join("Zeta")).unwrap();
    fs::create_dir(root.join(".git")).unwrap();

    let mut b = FileBrowser::new(&root).unwrap();
    assert_eq!(b.dir(), root);
    use EntryKind::*;
    let want: Vec<(String, EntryKind)> = [
        ("series", Dir),
        ("Zeta", Dir),
        ("A.nii.gz", Volume),
        ("b.nrrd", Volume),
        ("c.mha", Volume),
        ("d.vti", Volume),
        ("e.vtk", Volume),
        ("f.nhdr", Volume),
        ("g.mhd", Volume),
        ("h.nii", Volume),
        ("view.json", Scene),
    ]
    .iter()
    .map(|(n, k)| (n.to_string(), *k))
    .collect();
    assert_eq!(names(&b), want, "folders first, then what lumivol opens, by name; nothing else");
    // Hidden entries on request.
    b.show_hidden = true;
    b.refresh().unwrap();
    let hidden: Vec<_> = names(&b).into_iter().filter(|(n, _)| n.starts_with('.')).collect();
    assert_eq!(hidden, [(".git".to_string(), Dir), (".hidden.nrrd".to_string(), Volume)]);
    b.show_hidden = false;
    b.refresh().unwrap();

    // Selecting fills the path field; a double click on a file chooses it, a scene as a scene.
    let i = b.entries().iter().position(|e| e.name == "b.nrrd").unwrap();
    b.select(i);
    assert_eq!(b.path, root.join("b.nrrd").display().to_string());
    assert_eq!(b.open().unwrap(), Source::File(root.join("b.nrrd")));
    let j = b.entries().iter().position(|e| e.name == "view.json").unwrap();
    assert_eq!(b.activate(j).unwrap(), Some(Source::Scene(root.join("view.json"))));

    // A double click on a folder enters it; Open on it reads it as a DICOM series.
    let k = b.entries().iter().position(|e| e.name == "series").unwrap();
    assert_eq!(b.activate(k).unwrap(), None);
    assert_eq!(b.dir(), root.join("series"));
    assert_eq!(names(&b), [("1.dcm".to_string(), Volume)]);
    assert_eq!(b.path, root.join("series").display().to_string());
    assert_eq!(b.open().unwrap(), Source::File(root.join("series")));
    // Parent.
    b.up().unwrap();
    assert_eq!(b.dir(), root);

    // The path field: relative to the folder; a folder is entered, a file chosen.
    b.path = "Zeta".into();
    assert_eq!(b.go().unwrap(), None);
    assert_eq!(b.dir(), root.join("Zeta"));
    assert!(b.entries().is_empty());
    b.path = "../c.mha".into();
    assert_eq!(b.go().unwrap(), Some(Source::File(root.join("Zeta").join("../c.mha"))));
    b.path = root.join("view.json").display().to_string();
    assert_eq!(b.go().unwrap(), Some(Source::Scene(root.join("view.json"))));

    // Errors: a path that is not there (the browser stays), an empty field, a bad folder.
    b.path = "missing.nrrd".into();
    let e = b.go().unwrap_err().to_string();
    assert!(e.contains("missing.nrrd") && e.contains("no such"), "{e}");
    assert!(b.open().unwrap_err().to_string().contains("missing.nrrd"));
    assert_eq!(b.dir(), root.join("Zeta"));
    b.path = "  ".into();
    assert!(b.open().unwrap_err().to_string().contains("choose a file"));
    assert!(b.cd(&root.join("nope")).is_err());
    assert_eq!(b.dir(), root.join("Zeta"), "a failed cd stays where it was");
    assert!(FileBrowser::new(&root.join("notes.txt")).is_err(), "a file is not a folder");
}

#[test]
fn up_at_the_root_stays() {
    let mut b = FileBrowser::new(std::path::Path::new("/")).unwrap();
    b.up().unwrap();
    assert_eq!(b.dir(), std::path::Path::new("/"));
}
