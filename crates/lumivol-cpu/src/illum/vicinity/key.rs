//! Voxel types as the sweeps compare them ([`Key`]): order-reversible, with a sentinel.

use lumivol_core::Voxel;

/// A voxel type as the sweeps compare it: in its own type, with the order reversed for a volume
/// whose rescale slope is negative (there the inside of an isosurface is the smaller raw value),
/// so that "exceeds" in data values is always `>`. The largest value of the type (∞ for floats,
/// whose data are finite) is the stacks' bottom sentinel: no value exceeds it, and the sweeps
/// never pop it.
pub trait Key: Voxel + PartialOrd {
    /// The largest value: the sentinel.
    const TOP: Self;
    /// An order-reversing bijection of the type: the bitwise complement (integers, `MAX − v` for
    /// unsigned ones), the negation (floats).
    fn rev(self) -> Self;
}

macro_rules! key_int {
    ($($t:ty),*) => {$(
        impl Key for $t {
            const TOP: $t = <$t>::MAX;
            #[inline(always)]
            fn rev(self) -> $t {
                !self
            }
        }
    )*};
}
key_int!(u8, i8, u16, i16, u32, i32);

macro_rules! key_float {
    ($($t:ty),*) => {$(
        impl Key for $t {
            const TOP: $t = <$t>::INFINITY;
            #[inline(always)]
            fn rev(self) -> $t {
                -self
            }
        }
    )*};
}
key_float!(f32, f64);
