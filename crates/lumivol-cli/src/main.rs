//! The `lumivol` command line. Thin: parsing and resolution here, the work in the library crates.

mod animate;
mod args;
mod clip;
mod compare;
mod convert;
mod flags;
mod illum;
mod info;
mod input;
mod out;
mod progress;
mod render;
mod scene;
mod stream;
mod view;

/// Mesa's Vulkan drivers warn on every device when `XDG_RUNTIME_DIR` is unset (as on a
/// headless server or in CI); give them a private one so that errors stay one line.
fn quiet_mesa() {
    if std::env::var_os("XDG_RUNTIME_DIR").is_none() {
        let dir = std::env::temp_dir().join("lumivol-xdg-runtime");
        if std::fs::create_dir_all(&dir).is_ok() {
            #[cfg(unix)]
            {
                use std::os::unix::fs::PermissionsExt;
                let _ = std::fs::set_permissions(&dir, std::fs::Permissions::from_mode(0o700));
            }
            // Before any thread starts: nothing else reads the environment concurrently.
            std::env::set_var("XDG_RUNTIME_DIR", dir);
        }
    }
}

fn main() {
    quiet_mesa();
    let matches = <args::Cli as clap::CommandFactory>::command().get_matches();
    let cli = match <args::Cli as clap::FromArgMatches>::from_arg_matches(&matches) {
        Ok(c) => c,
        Err(e) => e.exit(),
    };
    let result = match cli.command {
        args::Command::Animate(a) => {
            // Whether --out was given: its default is the single picture's, lumivol.png.
            let out_given = matches.subcommand_matches("animate").and_then(|m| m.value_source("out"))
                == Some(clap::parser::ValueSource::CommandLine);
            animate::run(&a, out_given)
        }
        args::Command::Render(a) => render::run(&a),
        args::Command::Info(a) => info::run(&a),
        args::Command::Convert(a) => convert::run(&a),
        args::Command::Illum(a) => illum::run(&a.pass),
        args::Command::Compare(a) => compare::run(&a.image, &a.reference, a.diff.as_deref(), a.gain),
        args::Command::View(a) => view::run(&a),
        args::Command::Presets => {
            info::presets();
            Ok(())
        }
    };
    if let Err(e) = result {
        // One line: the chain of causes joined, never a panic or a backtrace.
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
}
