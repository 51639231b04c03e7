//! The layout hash in every frame's header: a 64-bit FNV-1a over a payload type's name, size,
//! alignment and every leaf field (path, scalar type, offset, size), computed at compile time, so
//! two sites built from different payload structs refuse each other's samples instead of
//! misreading them.
//!
//! FNV-1a: Fowler, Noll, Vo; parameters from the IETF draft `draft-eastlake-fnv` (§2.1, 64-bit
//! offset basis and prime). Not a cryptographic hash: it detects accidents, not adversaries
//! (the link's TLS does that).

/// The 64-bit FNV offset basis (draft-eastlake-fnv §2.1).
const OFFSET_BASIS: u64 = 0xcbf2_9ce4_8422_2325;
/// The 64-bit FNV prime, 2^40 + 2^8 + 0xb3 (draft-eastlake-fnv §2.1).
const PRIME: u64 = 0x0000_0100_0000_01b3;

/// A running 64-bit FNV-1a hash, usable in `const` context: `hash = (hash ^ byte) * prime` for
/// each byte.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Fnv1a(u64);

impl Default for Fnv1a {
    fn default() -> Self {
        Self::new()
    }
}

impl Fnv1a {
    /// The empty hash (the offset basis).
    pub const fn new() -> Self {
        Fnv1a(OFFSET_BASIS)
    }

    /// Feeds `bytes`.
    pub const fn bytes(self, bytes: &[u8]) -> Self {
        let mut h = self.0;
        let mut i = 0;
        while i < bytes.len() {
            h ^= bytes[i] as u64;
            h = h.wrapping_mul(PRIME);
            i += 1;
        }
        Fnv1a(h)
    }

    /// Feeds a string and a terminating 0, so that `"ab" + "c"` and `"a" + "bc"` differ.
    pub const fn str(self, s: &str) -> Self {
        self.bytes(s.as_bytes()).bytes(&[0])
    }

    /// Feeds a number as its 8 little-endian bytes.
    pub const fn u64(self, v: u64) -> Self {
        self.bytes(&v.to_le_bytes())
    }

    /// The hash value.
    pub const fn finish(self) -> u64 {
        self.0
    }
}

/// A field type the layout hash can name: the scalars a `Pod` payload is built of, and arrays
/// of them. The code names the type itself (not its spelling in the source, which
/// `stringify!` does not promise to keep across compiler versions).
pub trait Leaf {
    /// The type's code in the hash.
    const CODE: u64;
}

macro_rules! leaf {
    ($($t:ty),+) => {
        $(impl Leaf for $t {
            const CODE: u64 = Fnv1a::new().str(stringify!($t)).finish();
        })+
    };
}
leaf!(u8, u16, u32, u64, i8, i16, i32, i64, f32, f64);

impl<T: Leaf, const N: usize> Leaf for [T; N] {
    const CODE: u64 = Fnv1a::new().str("[]").u64(T::CODE).u64(N as u64).finish();
}

/// The layout hash of a `#[repr(C)]` payload type, as a `const` `u64`.
///
/// Lists the type's name (its iceoryx2 `type_name`) and every leaf field in declaration order,
/// nested structs flattened with dotted paths:
///
/// ```
/// #[repr(C)]
/// #[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
/// struct Inner { a: u32, b: u32 }
/// #[repr(C)]
/// #[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
/// struct Outer { inner: Inner, x: [f64; 2] }
///
/// const OUTER: u64 = teleop_wire::layout_hash!(Outer as "demo::Outer" {
///     inner.a: u32,
///     inner.b: u32,
///     x: [f64; 2],
/// });
/// ```
///
/// The list is checked at compile time against the type: each field must have exactly the type
/// written, start where the previous one ended, and the last end where the type does. A field
/// added, removed, retyped or moved in the struct therefore stops the build until the list says
/// so too, and then the hash changes with it.
/// Assign it to a `const` so that the checks run at compile time. A field left out does not
/// build:
///
/// ```compile_fail
/// # #[repr(C)]
/// # #[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
/// # struct Inner { a: u32, b: u32 }
/// # #[repr(C)]
/// # #[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
/// # struct Outer { inner: Inner, x: [f64; 2] }
/// const OUTER: u64 = teleop_wire::layout_hash!(Outer as "demo::Outer" { inner.a: u32, x: [f64; 2] });
/// ```
///
/// nor does a field of another type than the struct's:
///
/// ```compile_fail
/// # #[repr(C)]
/// # #[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
/// # struct Inner { a: u32, b: u32 }
/// # #[repr(C)]
/// # #[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
/// # struct Outer { inner: Inner, x: [f64; 2] }
/// const OUTER: u64 =
///     teleop_wire::layout_hash!(Outer as "demo::Outer" { inner.a: u32, inner.b: u32, x: [u64; 2] });
/// ```
#[macro_export]
macro_rules! layout_hash {
    ($ty:ty as $name:literal { $($($field:ident).+ : $fty:ty),+ $(,)? }) => {{
        let mut hash = $crate::layout::Fnv1a::new()
            .str($name)
            .u64(::core::mem::size_of::<$ty>() as u64)
            .u64(::core::mem::align_of::<$ty>() as u64);
        let mut end = 0usize;
        $(
            {
                // Type check only: the field at this path is exactly `$fty`.
                #[allow(dead_code)]
                fn field_has_the_listed_type(s: &$ty) -> &$fty {
                    &s.$($field).+
                }
            }
            let offset = ::core::mem::offset_of!($ty, $($field).+);
            let size = ::core::mem::size_of::<$fty>();
            assert!(
                offset == end,
                concat!(
                    "layout_hash!: `", stringify!($($field).+),
                    "` does not start where the previous field ends: list every leaf field in declaration order"
                )
            );
            end = offset + size;
            $( hash = hash.str(stringify!($field)); )+
            hash = hash
                .u64(<$fty as $crate::layout::Leaf>::CODE)
                .u64(offset as u64)
                .u64(size as u64);
        )+
        assert!(
            end == ::core::mem::size_of::<$ty>(),
            "layout_hash!: the listed fields do not cover the whole type"
        );
        hash.finish()
    }};
}

#[cfg(test)]
mod tests {
    use super::*;
    use bytemuck::{Pod, Zeroable};

    #[test]
    fn fnv1a_matches_the_published_test_vectors() {
        // draft-eastlake-fnv, Appendix C / the FNV reference test suite.
        assert_eq!(Fnv1a::new().bytes(b"").finish(), 0xcbf2_9ce4_8422_2325);
        assert_eq!(Fnv1a::new().bytes(b"a").finish(), 0xaf63_dc4c_8601_ec8c);
        assert_eq!(
            Fnv1a::new().bytes(b"foobar").finish(),
            0x8594_4171_f739_67e8
        );
    }

    #[repr(C)]
    #[derive(Clone, Copy, Pod, Zeroable)]
    struct Inner {
        a: u32,
        b: u32,
    }

    #[repr(C)]
    #[derive(Clone, Copy, Pod, Zeroable)]
    struct Outer {
        inner: Inner,
        x: [f64; 2],
    }

    /// The same bytes as `Outer`, fields renamed.
    #[repr(C)]
    #[derive(Clone, Copy, Pod, Zeroable)]
    struct Renamed {
        inner: Inner,
        y: [f64; 2],
    }

    /// Same size, one array element fewer and a scalar instead.
    #[repr(C)]
    #[derive(Clone, Copy, Pod, Zeroable)]
    struct Retyped {
        inner: Inner,
        x: [f64; 1],
        z: u64,
    }

    const OUTER: u64 =
        layout_hash!(Outer as "demo::Outer" { inner.a: u32, inner.b: u32, x: [f64; 2] });

    #[test]
    fn the_hash_is_deterministic_and_changes_with_name_field_names_and_types() {
        let again =
            layout_hash!(Outer as "demo::Outer" { inner.a: u32, inner.b: u32, x: [f64; 2] });
        assert_eq!(OUTER, again);
        let other_name =
            layout_hash!(Outer as "demo::Other" { inner.a: u32, inner.b: u32, x: [f64; 2] });
        let renamed =
            layout_hash!(Renamed as "demo::Outer" { inner.a: u32, inner.b: u32, y: [f64; 2] });
        let retyped = layout_hash!(Retyped as "demo::Outer" {
            inner.a: u32, inner.b: u32, x: [f64; 1], z: u64
        });
        let all = [OUTER, other_name, renamed, retyped];
        for i in 0..all.len() {
            for j in i + 1..all.len() {
                assert_ne!(all[i], all[j], "{i} and {j}");
            }
        }
    }

    #[test]
    fn array_codes_depend_on_element_and_length() {
        assert_ne!(<[f64; 2]>::CODE, <[f64; 3]>::CODE);
        assert_ne!(<[f64; 2]>::CODE, <[u64; 2]>::CODE);
        assert_ne!(<f64>::CODE, <u64>::CODE);
    }
}
