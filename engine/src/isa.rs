//! The hot kernels run compiled for the CPU's wider vector units when it has
//! them, with bit-identical results.
//!
//! The portable x86-64 build vectorises with 2-wide SSE2. The same code
//! compiled for AVX2 (Intel since 2013, AMD since 2015) runs these kernels
//! on 4-wide vectors (the measured gain is in docs/performance.md). Rust
//! never contracts `a * b + c` into a fused multiply-add nor reorders
//! floating-point operations, so both builds
//! perform the same IEEE operations in the same order and return the same
//! bits; libm is the same shared library either way. Each kernel's tests run
//! it both ways and compare the bits.
//!
//! A kernel `f` has three parts: `f_portable`, the code, `#[inline(always)]`
//! with its hot callees `#[inline(always)]` too; `f_wide`, which only calls
//! `f_portable` and is compiled with `#[target_feature(enable = "avx2,fma")]`,
//! so the whole body is inlined into it and compiled for AVX2; and `f`, which
//! calls `f_wide` when [`wide_vectors`] and `f_portable` otherwise. The
//! `kernel!` macro writes the last two from `f`'s signature. Kernels
//! must not nest: a kernel called inside another would pick again, and the
//! portable path of the outer one would not be portable throughout.
//!
//! Reading the CPU's feature flags is not state: it is a fact of the machine,
//! detected once and cached by `std`.

/// Whether the CPU has AVX2 and FMA, the features the kernels' `_wide`
/// copies are compiled for (false off x86-64).
#[inline]
pub fn wide_vectors() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// Defines a kernel's dispatcher `$name` and its AVX2 copy `$wide` around the
/// method `$portable` (which must be `#[inline(always)]`); see the module doc.
/// The receiver is `&self` or `&mut self`.
macro_rules! kernel {
    (
        $(#[$attr:meta])*
        $vis:vis fn $name:ident / $wide:ident => $portable:ident
        (&mut self $(, $arg:ident : $ty:ty)* $(,)?) $(-> $ret:ty)?
    ) => {
        $crate::isa::kernel!(@emit [$(#[$attr])*] $vis $name $wide $portable
            [&mut self] self [$($arg: $ty),*] [$($ret)?]);
    };
    (
        $(#[$attr:meta])*
        $vis:vis fn $name:ident / $wide:ident => $portable:ident
        (&self $(, $arg:ident : $ty:ty)* $(,)?) $(-> $ret:ty)?
    ) => {
        $crate::isa::kernel!(@emit [$(#[$attr])*] $vis $name $wide $portable
            [&self] self [$($arg: $ty),*] [$($ret)?]);
    };
    // `$this` is the `self` of the receiver above, so the bodies may use it
    // (`self` is hygienic: one written here would not name that parameter).
    (@emit [$($attr:tt)*] $vis:vis $name:ident $wide:ident $portable:ident
        [$($recv:tt)*] $this:ident [$($arg:ident : $ty:ty),*] [$($ret:ty)?]) => {
        $($attr)*
        #[allow(clippy::too_many_arguments)]
        $vis fn $name($($recv)* $(, $arg: $ty)*) $(-> $ret)? {
            #[cfg(target_arch = "x86_64")]
            if $crate::isa::wide_vectors() {
                // SAFETY: the CPU has AVX2 and FMA, all the AVX2 copy is compiled for.
                return unsafe { $this.$wide($($arg),*) };
            }
            $this.$portable($($arg),*)
        }

        #[doc = concat!("[`Self::", stringify!($portable), "`] compiled for AVX2 (`crate::isa`).")]
        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = "avx2,fma")]
        #[allow(clippy::too_many_arguments)]
        unsafe fn $wide($($recv)* $(, $arg: $ty)*) $(-> $ret)? {
            $this.$portable($($arg),*)
        }
    };
}
pub(crate) use kernel;
