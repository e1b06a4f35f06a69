//! Vicinity shading on the CPU (Stewart, IEEE Visualization 2003; TECHNIQUES.md §1).
//!
//! What is computed is specified in [`lumivol_core::illum::vicinity`]: for every voxel `x` and
//! direction `ω_k`, the nearest voxel along `ω_k` on `x`'s digital line whose value exceeds
//! `f(x)` (its occluder, at distance `d_k`), and `V(x) = (1/D)·Σ_k min(d_k/R_v, 1)` (1 for a
//! direction without occluder). [`occluder_steps`] gives the occluders of one direction with
//! the plain monotonic stack of [`sweep_line`], the readable specification (and what tests
//! compare with a brute-force march); [`compute`] gives the vicinity volume, with the two
//! directions of each antipodal pair found in one stack pass ([`sweep_pair`]).
//!
//! ## The sweep (how [`compute`] does a pair of directions)
//! 1. **Lines.** The directions come in antipodal pairs `ω, −ω`, which share their digital
//!    lines ([`DigitalLines`]): the lines of a pair are built once, with the memory offset of
//!    every slice `r` of the dominant axis, `o_p(r)·stride_p + o_q(r)·stride_q + r·stride_r`, so
//!    that voxel `r` of line `(i, j)` is at `i·stride_p + j·stride_q + offset(r)`.
//! 2. **Gather a row.** The lines of one row (fixed `j`) are neighbours along the lateral axis
//!    `p`, the index axis of smaller stride: in every slice the row's voxels are one run along
//!    `p`. The row is copied a slice at a time into a row buffer (one column per line), in the
//!    voxels' own type ([`Key`]: order-reversed when the rescale slope is negative, so that
//!    "exceeds" is always `>`; the type's largest value is the stacks' sentinel). When x is
//!    the dominant axis, `p` would be y; those pairs sweep a copy of the volume with x and y
//!    exchanged (the same digital lines, made once and kept for all such pairs), where `p` is
//!    the fastest axis again, into a sum of their own. Working a slice at a time is what makes
//!    the pass fast: a single line steps by a whole slice (64 KiB in a 256³ volume), so
//!    line-by-line access puts each of its voxels into the same cache set, and for x-dominant
//!    lines each cache line of the data would serve two voxels before it is evicted. Rows run
//!    in parallel.
//! 3. **One stack pass per line.** Each line is swept once toward larger `r`; the stack gives
//!    every voxel its nearest earlier voxel of larger value (its occluder toward smaller `r`)
//!    when it is pushed, and its nearest later one (toward larger `r`) when it is popped.
//! 4. **Irradiance.** `ρ = min(s·ℓ/R_v, 1)` is read from a table indexed by the step count `s`
//!    (`ℓ` the step's world length), 1 for a voxel without occluder; the pair's two `ρ` are
//!    summed per voxel in the row buffer and added to the running sum a slice at a time: one
//!    read-modify-write per voxel and pair.
//! 5. **Normalise.** After all pairs, the exchanged copy's sum is added back (transposed), and
//!    `V = sum/D`.
//!
//! [`occluder_steps`] runs the same frames with [`sweep_line`], without the exchanged copy: for
//! x-dominant directions its rows are gathered a line at a time (`p` = y, each line then runs
//! along x).
//!
//! Each voxel lies on exactly one line of a pair, so the rows write disjoint voxels; each
//! voxel's sums are added in the same order (pair by pair) whatever the thread count, so the
//! result is deterministic. Memory: the sum (4 bytes per voxel), and once an x-dominant pair
//! comes, the exchanged copy and its sum (the voxel size + 4 bytes per voxel), plus a row
//! buffer per thread (6 to 12 bytes per voxel of a row).

mod frame;
mod key;
mod shared;
mod sweep;
mod transpose;

pub use key::Key;
pub use lumivol_core::illum::vicinity::{directions, DigitalLines, VicinityParams, DEPENDS};
pub use sweep::{sweep_line, sweep_pair, Entry, Line, PairEntry};

use frame::Frame;
use lumivol_core::illum::vicinity::irradiance;
use lumivol_core::illum::IllumVolume;
use lumivol_core::progress::Progress;
use lumivol_core::{with_voxels, CoreError, Result, Volume};
use rayon::prelude::*;
use shared::Shared;
use transpose::{add_transposed_xy, swap_xy, transpose_xy};

/// The vicinity volume of `volume` (Stewart 2003): one value per voxel, `V ∈ [0, 1]`, on the
/// volume's own grid and geometry, valid for every iso-value. Progress is one unit per
/// direction; cancellation is checked between pairs of directions.
pub fn compute(volume: &Volume, params: &VicinityParams, progress: &dyn Progress) -> Result<IllumVolume> {
    params.validate()?;
    check_dims(volume)?;
    let data = with_voxels!(volume.data(), v => compute_typed(v, volume, params, progress))?;
    Ok(IllumVolume { dims: volume.dims(), channels: 1, data, geometry: volume.geometry })
}

/// [`compute`] on the voxels in their own type.
fn compute_typed<T: Key>(
    data: &[T],
    volume: &Volume,
    params: &VicinityParams,
    progress: &dyn Progress,
) -> Result<Vec<f32>> {
    let dirs = directions(params.directions);
    let (dims, geometry) = (volume.dims(), &volume.geometry);
    let invert = volume.rescale.slope < 0.0;
    let mut sum = crate::zeroed_sum::<f32>(volume.voxel_count());
    // The directions with dominant axis x sweep a copy with x and y exchanged (y fastest): the
    // same digital lines, but their rows are then runs along the fastest axis (step 2).
    let swapped_dims = [dims[1], dims[0], dims[2]];
    let swapped_geometry = swap_xy(geometry);
    let mut swapped: Option<(Vec<T>, Vec<f32>)> = None;
    progress.start("vicinity", dirs.len() as u64);
    for pair in dirs.chunks_exact(2) {
        if progress.cancelled() {
            return Err(CoreError::Cancelled);
        }
        // Step 1: the pair's lines and slice offsets, and the irradiance per step count.
        let frame = Frame::new(dims, geometry, pair[0])?;
        let tables = Tables::new(frame.nr, frame.lines.step_length(), params.radius);
        let alt = if frame.lines.axes()[2] == 0 {
            Some(Frame::new(swapped_dims, &swapped_geometry, pair[0])?)
                .filter(|f| f.lines.axes() == [0, 2, 1])
        } else {
            None
        };
        match alt {
            Some(alt) => {
                let (copy, alt_sum) = swapped
                    .get_or_insert_with(|| (transpose_xy(data, dims), crate::zeroed_sum::<f32>(data.len())));
                alt.run_pair(copy, invert, &tables, &Shared::new(alt_sum));
            }
            None => frame.run_pair(data, invert, &tables, &Shared::new(&mut sum)),
        }
        progress.advance(2);
    }
    progress.finish();
    // Step 5: the exchanged directions' sum back, and normalise.
    if let Some((_, alt_sum)) = swapped {
        add_transposed_xy(&alt_sum, swapped_dims, &mut sum);
    }
    let inv = 1.0 / dirs.len() as f32;
    sum.par_iter_mut().for_each(|s| *s = (*s * inv).clamp(0.0, 1.0));
    Ok(sum)
}

/// The occluders of one world direction: per voxel (x fastest) the number of line steps from
/// the voxel to the nearest voxel toward `direction` on its digital line whose value exceeds
/// its own (for a negative rescale slope: whose raw value is smaller), or 0 where there is none.
/// The distance is `steps · DigitalLines::step_length()`.
pub fn occluder_steps(volume: &Volume, direction: [f64; 3]) -> Result<Vec<u32>> {
    check_dims(volume)?;
    let frame = Frame::new(volume.dims(), &volume.geometry, direction)?;
    let mut steps = vec![0u32; volume.voxel_count()];
    let out = Shared::new(&mut steps);
    let invert = volume.rescale.slope < 0.0;
    with_voxels!(volume.data(), v => frame.run_single(v, invert, &out));
    Ok(steps)
}

/// Refuses grids whose lines cannot be indexed by the sweep's 32-bit positions.
fn check_dims(volume: &Volume) -> Result<()> {
    let d = volume.dims();
    if d.iter().any(|&n| n > MAX_LINE) {
        return Err(CoreError::InvalidVolume(format!(
            "{}x{}x{}: more than {MAX_LINE} voxels along an axis for the vicinity pass",
            d[0], d[1], d[2]
        )));
    }
    Ok(())
}

/// Longest line the sweeps index (positions are i32, and the tables hold `2·n` entries).
const MAX_LINE: usize = 1 << 24;

/// The irradiance per step count for one pair: `rho[s] = ρ(s·ℓ)` for `s < n` (`n` the longest
/// line), and 1 (the open sky) for `n ≤ s < 2n`, where the pair sweep's sentinel, at position
/// `−n`, puts every voxel without occluder; `rho_m1 = rho − 1` (ρ less the open sky) for the
/// pass's corrections.
struct Tables {
    rho: Vec<f32>,
    rho_m1: Vec<f32>,
}

impl Tables {
    fn new(n: usize, ell: f64, radius: f64) -> Tables {
        let rho: Vec<f32> = (0..2 * n.max(1))
            .map(|s| if s < n { irradiance(Some(s as f64 * ell), radius) as f32 } else { 1.0 })
            .collect();
        let rho_m1 = rho.iter().map(|r| r - 1.0).collect();
        Tables { rho, rho_m1 }
    }
}
