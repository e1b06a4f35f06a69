//! The `lumivol` command line. Thin: parsing and resolution here, the work in the library crates.

mod args;
mod illum;
mod info;
mod input;
mod progress;
mod render;

use clap::Parser;

fn main() {
    let cli = args::Cli::parse();
    let result = match cli.command {
        args::Command::Render(a) => render::run(&a),
        args::Command::Info(a) => info::run(&a),
        args::Command::Illum(a) => match a.pass {
            args::IllumPass::Lao(l) => illum::run_lao(&l),
        },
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
