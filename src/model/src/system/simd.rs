//! Which instruction set the right-hand side runs in, chosen once per model from what the
//! CPU reports. Every instance computes the same bits (lane-wise IEEE operations, no fused
//! multiply-add), so the choice is speed only: AVX2 packs four strips per value where the
//! x86-64 baseline (SSE2) packs two.

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Simd {
    /// The target's baseline: two strips per value.
    Baseline,
    /// AVX2, found on this CPU at run time: four strips per value.
    #[cfg(target_arch = "x86_64")]
    Avx2(Avx2),
}

/// Proof that this CPU has AVX2: its field is private to this module, so only `detect` makes
/// one.
#[cfg(target_arch = "x86_64")]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) struct Avx2(());

impl Simd {
    pub(super) fn detect() -> Self {
        #[cfg(target_arch = "x86_64")]
        if std::is_x86_feature_detected!("avx2") {
            return Simd::Avx2(Avx2(()));
        }
        Simd::Baseline
    }

    pub(super) fn name(self) -> &'static str {
        match self {
            Simd::Baseline => "baseline",
            #[cfg(target_arch = "x86_64")]
            Simd::Avx2(_) => "avx2",
        }
    }
}

/// The calls into code compiled for AVX2: the model's only `unsafe`.
#[cfg(target_arch = "x86_64")]
#[allow(unsafe_code)]
mod avx2_calls {
    use super::Avx2;
    use crate::system::Model;
    use crate::system::rhs::RhsArgs;

    // SAFETY (both): running code compiled for AVX2 is sound exactly on a CPU with AVX2, and
    // an `Avx2` value exists only after `is_x86_feature_detected!("avx2")` said so.

    /// One right-hand side (outputs, derivatives, linearisation); whether the stall
    /// derivatives are at rest.
    pub(in crate::system) fn rhs_avx2(_cpu_has_it: Avx2, args: RhsArgs<'_>) -> bool {
        unsafe { crate::system::rhs::rhs_avx2_body(args) }
    }

    /// One RK4 step's stages; whether the new state is sound.
    pub(in crate::system) fn rk4_avx2(_cpu_has_it: Avx2, m: &mut Model) -> bool {
        unsafe { crate::system::rk4_avx2_body(m) }
    }
}
#[cfg(target_arch = "x86_64")]
pub(super) use avx2_calls::{rhs_avx2, rk4_avx2};
