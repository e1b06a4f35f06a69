//! Names of the core's enums, written once: [`named_enum!`](crate::named_enum) gives an enum
//! its `NAMES`, `name`, `Display` and `FromStr` from one table, so the CLI's flags, scene files
//! and the Python package spell every value alike.

/// Implements `name`, `NAMES`, `Display` and `FromStr` for an enum from one table of
/// (variant, name) pairs, so every front end (CLI flags, scene files, Python) spells the
/// values the same way and an unknown name's error lists the known ones.
#[macro_export]
macro_rules! named_enum {
    ($ty:ty, $what:literal, [$(($v:expr, $n:literal)),+ $(,)?]) => {
        impl $ty {
            /// Every value's name, in declaration order.
            pub const NAMES: &'static [&'static str] = &[$($n),+];
            /// The name as front ends spell it.
            pub fn name(self) -> &'static str {
                $(if self == $v { return $n; })+
                "?"
            }
        }
        impl std::fmt::Display for $ty {
            fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str(self.name())
            }
        }
        impl std::str::FromStr for $ty {
            type Err = $crate::CoreError;
            fn from_str(s: &str) -> $crate::Result<Self> {
                $(if s == $n { return Ok($v); })+
                Err($crate::CoreError::InvalidParameter(format!(
                    "unknown {} {s:?} (choose from {})", $what, <$ty>::NAMES.join(", ")
                )))
            }
        }
    };
}
