//! `--clip NX,NY,NZ,D` (repeatable) and `--crop X0,Y0,Z0,X1,Y1,Z1` as a
//! [`lumivol_core::clip::Clip`] (world millimetres; checked by the core: a zero normal, a
//! non-finite value or an inverted box is an error naming the flag).

use crate::args::RenderArgs;
use anyhow::{bail, Context, Result};
use lumivol_core::clip::Clip;

/// `N` comma-separated numbers of flag `what`.
fn numbers<const N: usize>(s: &str, what: &str) -> Result<[f64; N]> {
    let v: Vec<f64> = s
        .split(',')
        .map(|t| t.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .map_err(|_| anyhow::anyhow!("{what} {s:?}: expected {N} comma-separated numbers"))?;
    match <[f64; N]>::try_from(v) {
        Ok(a) => Ok(a),
        Err(_) => bail!("{what} {s:?}: expected {N} comma-separated numbers"),
    }
}

/// The clip of a render's `--clip` and `--crop` flags (none without them).
pub fn clip(a: &RenderArgs) -> Result<Clip> {
    let planes = a.clip.iter().map(|s| numbers::<4>(s, "--clip")).collect::<Result<Vec<_>>>()?;
    let crop = a.crop.as_deref().map(|s| numbers::<6>(s, "--crop")).transpose()?;
    Clip::new(&planes, crop).context("--clip / --crop")
}

#[cfg(test)]
mod tests {
    use crate::args::{Cli, Command};
    use clap::Parser;

    fn parse(args: &[&str]) -> anyhow::Result<lumivol_core::clip::Clip> {
        let mut v = vec!["lumivol", "render"];
        v.extend_from_slice(args);
        let Command::Render(r) = Cli::parse_from(v).command else { panic!("not render") };
        super::clip(&r)
    }

    #[test]
    fn clip_flags_parse_and_bad_ones_are_clear_errors() {
        assert!(parse(&[]).unwrap().is_none());
        let c = parse(&["--clip", "1,0,0,-12.5", "--clip", "0,-1,0,3", "--crop", "-10,-10,-10,10,10,10"])
            .unwrap();
        assert_eq!(c.planes(), &[[1.0, 0.0, 0.0, -12.5], [0.0, -1.0, 0.0, 3.0]]);
        assert_eq!(c.crop(), Some([-10.0, -10.0, -10.0, 10.0, 10.0, 10.0]));
        for (args, why) in [
            (&["--clip", "0,0,0,1"][..], "normal must not be zero"),
            (&["--clip", "NaN,0,1,1"][..], "finite"),
            (&["--clip", "1,0,0"][..], "expected 4 comma-separated numbers"),
            (&["--crop", "1,1,1,0,2,2"][..], "x0 ≤ x1"),
            (&["--crop", "0,0,0,1,1"][..], "expected 6 comma-separated numbers"),
        ] {
            let e = format!("{:#}", parse(args).unwrap_err());
            assert!(e.contains(why), "{args:?}: {e}");
        }
    }
}
