//! The inner loops of steps 4 and 5: the window sums ([`window_sums`]) and the trilinear
//! interpolation of a row ([`trilerp_row`]), with AVX2 where the CPU has it.

/// Step 4's kernel: for every column `c` of `out`,
/// `out[c] = inv_m · Σ_m g[o_m + c]·Π_{l<m} b[o_l + c]` (`g` = 1 when absent), the rows of
/// the window's planes starting at `offsets`. Columns are taken 16 at a time with the running
/// products and sums in registers; with AVX2 where the CPU has it (the same operations, so the
/// same result).
pub(super) fn window_sums(b: &[f32], g: Option<&[f32]>, offsets: &[usize], out: &mut [f32], inv_m: f32) {
    #[cfg(target_arch = "x86_64")]
    if std::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2 (checked just above).
        unsafe { window_sums_avx2(b, g, offsets, out, inv_m) };
        return;
    }
    window_sums_impl(b, g, offsets, out, inv_m);
}

/// [`window_sums`] with AVX2 intrinsics: 16 columns in four registers (running products and
/// sums), the same multiplications and additions in the same order as the portable loop.
///
/// # Safety
/// The CPU must support AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn window_sums_avx2(b: &[f32], g: Option<&[f32]>, offsets: &[usize], out: &mut [f32], inv_m: f32) {
    use std::arch::x86_64::*;
    let w = out.len();
    let reach = offsets.iter().max().map_or(0, |&o| o + w);
    if reach > b.len() || g.is_some_and(|g| reach > g.len()) {
        return window_sums_impl(b, g, offsets, out, inv_m);
    }
    let k = _mm256_set1_ps(inv_m);
    let (pb, pg, po) = (b.as_ptr(), g.map(|g| g.as_ptr()), out.as_mut_ptr());
    let mut c = 0;
    // SAFETY (the blocks): every load is at o + c + 8r + 8 ≤ o + w ≤ reach ≤ the slice's length
    // (checked above), every store at c + 8R ≤ w = out.len().
    while c + 32 <= w {
        window_block_avx2::<4>(pb.add(c), pg.map(|g| g.add(c)), offsets, po.add(c), k);
        c += 32;
    }
    while c + 8 <= w {
        window_block_avx2::<1>(pb.add(c), pg.map(|g| g.add(c)), offsets, po.add(c), k);
        c += 8;
    }
    window_sums_columns(b, g, offsets, out, inv_m, c);
}

/// `8·R` columns of [`window_sums_avx2`], with `R` independent chains of products so that the
/// multiplications' latency overlaps.
///
/// # Safety
/// AVX2; `b + o`, `g + o` for every offset `o`, and `out`, valid for `8·R` floats.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline]
unsafe fn window_block_avx2<const R: usize>(
    b: *const f32,
    g: Option<*const f32>,
    offsets: &[usize],
    out: *mut f32,
    k: std::arch::x86_64::__m256,
) {
    use std::arch::x86_64::*;
    let mut t = [_mm256_set1_ps(1.0); R];
    let mut s = [_mm256_setzero_ps(); R];
    match g {
        Some(g) => {
            for &o in offsets {
                for r in 0..R {
                    s[r] = _mm256_add_ps(s[r], _mm256_mul_ps(t[r], _mm256_loadu_ps(g.add(o + 8 * r))));
                    t[r] = _mm256_mul_ps(t[r], _mm256_loadu_ps(b.add(o + 8 * r)));
                }
            }
        }
        None => {
            for &o in offsets {
                for r in 0..R {
                    s[r] = _mm256_add_ps(s[r], t[r]);
                    t[r] = _mm256_mul_ps(t[r], _mm256_loadu_ps(b.add(o + 8 * r)));
                }
            }
        }
    }
    for (r, &v) in s.iter().enumerate() {
        _mm256_storeu_ps(out.add(8 * r), _mm256_mul_ps(v, k));
    }
}

/// The portable [`window_sums`]: 8 columns at a time in arrays the compiler keeps in registers.
fn window_sums_impl(b: &[f32], g: Option<&[f32]>, offsets: &[usize], out: &mut [f32], inv_m: f32) {
    const CB: usize = 8;
    fn block(x: &[f32], o: usize, c: usize) -> Option<&[f32; 8]> {
        x.get(o + c..o + c + 8).and_then(|r| <&[f32; 8]>::try_from(r).ok())
    }
    let w = out.len();
    let mut c = 0;
    while c + CB <= w {
        let mut t = [1f32; CB];
        let mut s = [0f32; CB];
        for &o in offsets {
            let (Some(bb), gg) = (block(b, o, c), g.and_then(|g| block(g, o, c))) else { continue };
            match gg {
                Some(gg) => {
                    for l in 0..CB {
                        s[l] += t[l] * gg[l];
                    }
                }
                None => {
                    for l in 0..CB {
                        s[l] += t[l];
                    }
                }
            }
            for l in 0..CB {
                t[l] *= bb[l];
            }
        }
        for (o, &v) in out[c..c + CB].iter_mut().zip(&s) {
            *o = v * inv_m;
        }
        c += CB;
    }
    window_sums_columns(b, g, offsets, out, inv_m, c);
}

/// [`window_sums`] for the columns from `from` on, one at a time.
fn window_sums_columns(
    b: &[f32],
    g: Option<&[f32]>,
    offsets: &[usize],
    out: &mut [f32],
    inv_m: f32,
    from: usize,
) {
    for (cc, o) in out.iter_mut().enumerate().skip(from) {
        let (mut t, mut s) = (1f32, 0f32);
        for &off in offsets {
            s += match g {
                Some(g) => t * g.get(off + cc).copied().unwrap_or(1.0),
                None => t,
            };
            t *= b.get(off + cc).copied().unwrap_or(1.0);
        }
        *o = s * inv_m;
    }
}

/// Step 5's kernel: `out[x] = Σ_i w[i]·taps[i][x]`, with AVX2 where the CPU has it.
pub(super) fn trilerp_row(out: &mut [f32], taps: [&[f32]; 8], w: [f32; 8]) {
    #[cfg(target_arch = "x86_64")]
    if std::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2 (checked just above).
        unsafe { trilerp_row_avx2(out, taps, w) };
        return;
    }
    trilerp_row_impl(out, taps, w);
}

/// [`trilerp_row`] compiled for AVX2.
///
/// # Safety
/// The CPU must support AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn trilerp_row_avx2(out: &mut [f32], taps: [&[f32]; 8], w: [f32; 8]) {
    trilerp_row_impl(out, taps, w);
}

#[inline(always)]
fn trilerp_row_impl(out: &mut [f32], taps: [&[f32]; 8], w: [f32; 8]) {
    let [a, a1, b, b1, c, c1, d, d1] = taps;
    for (o, ((((a, a1), (b, b1)), (c, c1)), (d, d1))) in
        out.iter_mut().zip(a.iter().zip(a1).zip(b.iter().zip(b1)).zip(c.iter().zip(c1)).zip(d.iter().zip(d1)))
    {
        *o = w[0] * a + w[1] * a1 + w[2] * b + w[3] * b1 + w[4] * c + w[5] * c1 + w[6] * d + w[7] * d1;
    }
}

/// Two neighbouring runs of `n` values of a row from `r`: `p[r..r+n]` and `p[r+1..r+n+1]`.
#[inline(always)]
pub(super) fn taps(p: &[f32], r: usize, n: usize) -> (&[f32], &[f32]) {
    (&p[r..r + n], &p[r + 1..r + n + 1])
}
