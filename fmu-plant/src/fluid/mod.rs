//! Fluid properties of the refrigeration plant, from tables generated with CoolProp 8.0.0 by
//! `scripts/gen_fluid_tables.py` and embedded in the crate (no CoolProp at run time).
//!
//! SI units throughout: Pa, K, J/kg, kg/m³, J/(kg K), Pa s, W/(m K). The interpolants are C1 and
//! every derivative returned is the derivative of the interpolant evaluated, so an implicit
//! solver's Jacobian matches its residual. Tables are parsed once per load of the library
//! ([`Loaded`]) and released by [`release`] when it is unloaded; the hot path neither allocates
//! nor locks. Out-of-range or non-finite input gives a [`FluidError`], never NaN.
//!
//! R404A coverage (see [`r404a`]; the grid is `scripts/gen_fluid_tables.py`'s): pressure 0.3 to
//! 33.7 bar; vapour from 2 % of the span below the dew line (extrapolated, room for solver
//! iterates) up to 500 K at every pressure (compressor discharge, near 480 K at a starved
//! evaporator); liquid from 2 % above the bubble line down to 50 K subcooling (floored smoothly at
//! 201 K near CoolProp's Tmin). `Saturation::t` is the dew temperature: CoolProp's pseudo-pure
//! R404A has a small glide (≈ 0.8 K at 0.5 bar, 0.2 K at 30 bar), the bubble one is `t_f`.
//!
//! Measured against 8 000 CoolProp points off the grid (`tests/fluid_accuracy.rs`, 0.8 to 30 bar,
//! 0 to 60 K superheat, 0 to 15 K subcooling): |ΔT| < 4e-5 K, relative h < 2e-7, ρ < 2e-6,
//! ∂ρ/∂p|h and ∂ρ/∂h|p within 7e-5 of CoolProp's analytic derivatives.
//! Cost (`cargo run --release -p fmu-plant --example fluid_bench`): saturation ≈ 40 ns, vapour /
//! liquid ≈ 90 ns, the (p, s) and (p, T) inversions ≈ 200 ns; first use parses ≈ 2.5 ms of tables
//! (call [`preload`] at instantiation to move that off the first step).

pub mod r404a;
pub mod secondary;
mod table;

pub use r404a::{
    Saturation, SinglePhase, h_from_p_s_vapour, h_liquid_from_p_t, h_vapour_from_p_t, liquid,
    liquid_rho, saturation, vapour, vapour_t,
};

/// A property request the tables cannot answer (out of range, non-finite input).
#[derive(Debug, Clone, PartialEq)]
pub struct FluidError {
    /// The fluid function that refused.
    pub function: &'static str,
    /// What was out of range, with the values.
    pub message: String,
}

impl FluidError {
    pub(crate) fn new(function: &'static str, message: String) -> Self {
        Self { function, message }
    }
}

impl std::fmt::Display for FluidError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}: {}", self.function, self.message)
    }
}

impl std::error::Error for FluidError {}

/// Parse all embedded tables now rather than on first use.
pub fn preload() {
    r404a::preload();
    secondary::preload();
}

/// Frees the parsed tables (about 1.6 MB of heap).
///
/// # Safety
/// No property function may run during or after the call: it is for the library's unload,
/// after its last instance is freed. A property call after it panics rather than read freed
/// memory.
pub unsafe fn release() {
    unsafe {
        r404a::release();
        secondary::release();
    }
}

/// A value built once on first use and kept on the heap until [`Loaded::release`]. A `static
/// OnceLock` would hold the same, but nothing frees a static's heap memory when a library is
/// unloaded: fmpy unloads an FMU's library after every `simulate_fmu` and its `freeInstance`,
/// and each load then kept 1.6 MB of tables (200 calls of `simulate_fmu`: 30 -> 353 MB).
pub(crate) struct Loaded<T> {
    once: std::sync::Once,
    ptr: std::sync::atomic::AtomicPtr<T>,
    /// Shared and dropped like a `T` (`AtomicPtr` alone would be `Sync` for any `T`).
    _owns: std::marker::PhantomData<T>,
}

impl<T> Loaded<T> {
    pub const fn new() -> Self {
        Self {
            once: std::sync::Once::new(),
            ptr: std::sync::atomic::AtomicPtr::new(std::ptr::null_mut()),
            _owns: std::marker::PhantomData,
        }
    }

    /// The value, built by `init` on the first call.
    #[inline]
    pub fn get(&'static self, init: impl FnOnce() -> T) -> &'static T {
        use std::sync::atomic::Ordering;
        self.once.call_once(|| {
            self.ptr
                .store(Box::into_raw(Box::new(init())), Ordering::Release)
        });
        let p = self.ptr.load(Ordering::Acquire);
        assert!(!p.is_null(), "fluid tables used after `fluid::release`");
        // SAFETY: set once from a Box above and freed only by `release`, whose contract is that
        // no reference from here is used afterwards.
        unsafe { &*p }
    }

    /// Drops the value (if it was built).
    ///
    /// # Safety
    /// No reference returned by [`Loaded::get`] may be used afterwards.
    pub unsafe fn release(&self) {
        let p = self
            .ptr
            .swap(std::ptr::null_mut(), std::sync::atomic::Ordering::AcqRel);
        if !p.is_null() {
            // SAFETY: from Box::into_raw in `get`, swapped out once.
            drop(unsafe { Box::from_raw(p) });
        }
    }
}

#[cfg(test)]
mod tests {
    use super::Loaded;
    use std::sync::atomic::{AtomicUsize, Ordering};

    static DROPPED: AtomicUsize = AtomicUsize::new(0);
    struct Counted(u32);
    impl Drop for Counted {
        fn drop(&mut self) {
            DROPPED.fetch_add(1, Ordering::SeqCst);
        }
    }

    #[test]
    fn a_loaded_value_is_built_once_and_freed_by_release() {
        static V: Loaded<Counted> = Loaded::new();
        let mut built = 0;
        for _ in 0..3 {
            assert_eq!(
                V.get(|| {
                    built += 1;
                    Counted(7)
                })
                .0,
                7
            );
        }
        assert_eq!((built, DROPPED.load(Ordering::SeqCst)), (1, 0));
        unsafe { V.release() };
        assert_eq!(DROPPED.load(Ordering::SeqCst), 1);
        // a second release frees nothing twice, and a use after it panics
        unsafe { V.release() };
        assert_eq!(DROPPED.load(Ordering::SeqCst), 1);
        assert!(std::panic::catch_unwind(|| V.get(|| Counted(8)).0).is_err());
    }
}
