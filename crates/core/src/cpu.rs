//! What the processor offers beyond the x86-64 baseline, detected at run
//! time: the hot paths with an AVX or AVX2 build beside their portable one
//! (the fitness kernel, the vision front end's classifier, and in
//! `seadock-sim` the blur and the sensor) ask here which to run. Every
//! answer is `false` off x86-64. The standard library caches the detection,
//! so asking once a frame costs nothing.

/// Whether every one of the named features is detected.
macro_rules! detected {
    ($($feature:tt),+) => {{
        #[cfg(target_arch = "x86_64")]
        {
            true $(&& std::arch::is_x86_feature_detected!($feature))+
        }
        #[cfg(not(target_arch = "x86_64"))]
        {
            false
        }
    }};
}

/// Whether the processor has AVX (256-bit floating-point registers).
pub fn has_avx() -> bool {
    detected!("avx")
}

/// Whether the processor has AVX2 (256-bit integer operations and gathers).
pub fn has_avx2() -> bool {
    detected!("avx2")
}

/// Whether the processor has AVX2, FMA and POPCNT: what the fitness
/// kernel's AVX2 build needs.
pub fn has_avx2_fma() -> bool {
    detected!("avx2", "fma", "popcnt")
}
