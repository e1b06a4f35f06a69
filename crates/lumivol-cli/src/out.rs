//! Standard output for the commands' results: a reader that closes the pipe early
//! (`lumivol info scan.nii | head`) ends the program quietly, as Unix tools do, instead of the
//! panic `println!` gives ("failed printing to stdout: Broken pipe").

use std::io::Write;

/// Writes one line to stdout; on a closed pipe the program exits with status 0, on any other
/// write error with a one-line message and status 1.
pub fn line(args: std::fmt::Arguments) {
    let mut out = std::io::stdout().lock();
    if let Err(e) = writeln!(out, "{args}").and_then(|_| out.flush()) {
        if e.kind() == std::io::ErrorKind::BrokenPipe {
            std::process::exit(0);
        }
        eprintln!("error: writing to standard output: {e}");
        std::process::exit(1);
    }
}

/// `println!` through [`line`].
macro_rules! outln {
    ($($t:tt)*) => { $crate::out::line(format_args!($($t)*)) };
}
pub(crate) use outln;
