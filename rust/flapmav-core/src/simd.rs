//! Which build of the vectorised kernels this CPU runs (the lane stepper of
//! `vehicle/lanes.rs` is compiled three times, and the widest build the CPU supports is
//! chosen at run time).

/// The builds of the vectorised kernels.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Build {
    /// x86-64 with AVX-512 (F, DQ) and FMA: 8-wide vectors, fused multiply-adds.
    Avx512,
    /// x86-64 with AVX2 and FMA: 4-wide vectors, fused multiply-adds.
    Avx2,
    /// Any CPU: what the compiler makes of the baseline target, no fused multiply-adds.
    Portable,
}

impl Build {
    /// The build for this CPU (the features are detected once and cached by `std`).
    pub fn detect() -> Self {
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx512f") && std::arch::is_x86_feature_detected!("avx512dq") {
                return Build::Avx512;
            }
            if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma") {
                return Build::Avx2;
            }
        }
        Build::Portable
    }

    /// Whether this CPU can run the build: the detected one and every narrower one.
    pub fn runs_here(self) -> bool {
        match (self, Build::detect()) {
            (Build::Portable, _) | (Build::Avx2, Build::Avx2 | Build::Avx512) => true,
            (build, detected) => build == detected,
        }
    }

    /// "avx512", "avx2" or "portable".
    pub fn name(self) -> &'static str {
        match self {
            Build::Avx512 => "avx512",
            Build::Avx2 => "avx2",
            Build::Portable => "portable",
        }
    }
}
