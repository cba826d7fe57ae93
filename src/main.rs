//! The `raycsg` command. Only `main` chooses exit codes: 0 on success,
//! 1 when the input or a query fails, 2 for a bad command line.

use std::io::Write;
use std::process::ExitCode;

use clap::Parser;
use raycsg::bench::alloc::{Counting, mark_installed};
use raycsg::cli::{Cli, run};

/// Counts live bytes for `raycsg bench` (see `raycsg::bench::alloc`).
#[global_allocator]
static ALLOCATOR: Counting = Counting;

fn main() -> ExitCode {
    if !cpu::has_build_features() {
        // Plain writes of a constant: nothing here may use the features
        // being checked for.
        let _ = std::io::stderr().write_all(cpu::MISSING.as_bytes());
        return ExitCode::from(1);
    }
    run_command()
}

/// The command, once the processor is known to run this build.
#[inline(never)]
fn run_command() -> ExitCode {
    mark_installed();
    let cli = Cli::parse();
    let stdout = std::io::stdout();
    let mut out = std::io::BufWriter::new(stdout.lock());
    let result = run(cli, &mut out);
    let flushed = out.flush();
    match (result, flushed) {
        (Ok(()), Ok(())) => ExitCode::SUCCESS,
        (Err(e), _) => {
            eprintln!("error: {e}");
            ExitCode::from(1)
        }
        (Ok(()), Err(e)) if e.kind() == std::io::ErrorKind::BrokenPipe => ExitCode::SUCCESS,
        (Ok(()), Err(e)) => {
            eprintln!("error: cannot write <stdout>: {e}");
            ExitCode::from(1)
        }
    }
}

/// The processor check for builds that target x86-64-v3 (see
/// `.cargo/config.toml`): run before anything else, so that an older
/// processor gets an error naming the fix instead of an illegal
/// instruction.
mod cpu {
    /// What a processor without the build's features is told.
    pub const MISSING: &str = "error: this build of raycsg needs an x86-64-v3 processor (AVX2, FMA, BMI1, BMI2, \
        F16C, LZCNT, MOVBE: Intel Haswell, AMD Excavator or later), and this one lacks some of them; \
        build it for this machine with RUSTFLAGS=\"-C target-cpu=native\" cargo build --release\n";

    /// Whether the processor (and the operating system, for the AVX
    /// registers) has every feature the build was compiled for.
    #[cfg(all(target_arch = "x86_64", target_feature = "avx2"))]
    #[inline(never)]
    pub fn has_build_features() -> bool {
        use std::arch::x86_64::{__cpuid, __cpuid_count, _xgetbv};
        // Leaves past the largest the processor reports are not read.
        let (max, ext) = (__cpuid(0).eax, __cpuid(0x8000_0000).eax);
        if max < 7 || ext < 0x8000_0001 {
            return false;
        }
        let (l1, l7, e1) = (__cpuid(1), __cpuid_count(7, 0), __cpuid(0x8000_0001));
        // SAFETY: XGETBV exists when OSXSAVE is set, which is checked first.
        let xcr0 = || unsafe { _xgetbv(0) };
        v3_features(l1.ecx, l7.ebx, e1.ecx, xcr0)
    }

    /// Whether CPUID's leaf 1 ECX, leaf 7 EBX and leaf 0x8000_0001 ECX
    /// report x86-64-v3's features beyond x86-64-v2 (FMA, MOVBE, OSXSAVE,
    /// AVX, F16C; BMI1, AVX2, BMI2; LZCNT), and XCR0 (read only then) that
    /// the operating system saves the SSE and AVX registers.
    #[cfg_attr(not(all(target_arch = "x86_64", target_feature = "avx2")), allow(dead_code))]
    pub fn v3_features(l1_ecx: u32, l7_ebx: u32, e1_ecx: u32, xcr0: impl FnOnce() -> u64) -> bool {
        let bit = |reg: u32, k: u32| reg >> k & 1 == 1;
        let cpu = [12, 22, 27, 28, 29].iter().all(|&k| bit(l1_ecx, k))
            && [3, 5, 8].iter().all(|&k| bit(l7_ebx, k))
            && bit(e1_ecx, 5);
        cpu && xcr0() & 0b110 == 0b110
    }

    /// Builds for other targets assume nothing past their baseline.
    #[cfg(not(all(target_arch = "x86_64", target_feature = "avx2")))]
    pub fn has_build_features() -> bool {
        true
    }
}

#[cfg(test)]
mod tests {
    use super::cpu::v3_features;

    #[test]
    fn the_processor_check_wants_every_v3_feature() {
        // A Haswell's CPUID bits, then each feature taken away in turn.
        let (l1, l7, e1) = (0x7ffa_fbff_u32, 0x0000_27ab_u32, 0x0000_0121_u32);
        assert!(v3_features(l1, l7, e1, || 0b111));
        for k in [12, 22, 27, 28, 29] {
            assert!(!v3_features(l1 & !(1 << k), l7, e1, || 0b111), "leaf 1 bit {k}");
        }
        for k in [3, 5, 8] {
            assert!(!v3_features(l1, l7 & !(1 << k), e1, || 0b111), "leaf 7 bit {k}");
        }
        assert!(!v3_features(l1, l7, e1 & !(1 << 5), || 0b111), "LZCNT");
        // The operating system must save the AVX registers.
        assert!(!v3_features(l1, l7, e1, || 0b011));
        // Without OSXSAVE, XCR0 is never read (XGETBV would fault).
        assert!(!v3_features(l1 & !(1 << 27), l7, e1, || panic!("XCR0 read")));
    }

    /// This build runs here, so the check must pass on this processor.
    #[cfg(all(target_arch = "x86_64", target_feature = "avx2"))]
    #[test]
    fn the_processor_running_the_tests_passes_the_check() {
        assert!(super::cpu::has_build_features());
    }
}
