//! Unit tests: the inner peaks against their definition, and the vector
//! lanes against the portable ones.

use super::kernels::for_each_inner_peak;
use super::scan::{sweep, sweep_isa};
#[cfg(target_arch = "x86_64")]
use super::scan::{sweep_avx2, sweep_avx512};
use super::types::{SweepGrid, SweepResult};
use crate::kinematics::admissible::{admissible_set, AdmissibleSet};
use crate::kinematics::lanes::Portable;
#[cfg(target_arch = "x86_64")]
use crate::kinematics::lanes::{Avx2Fma, Avx512};
use crate::kinematics::manipulability::NullSpaceCoeffs;
use crate::kinematics::{Branch, RobotModel, TaskParams};
use rand::{Rng, SeedableRng};

fn same(a: &SweepResult, b: &SweepResult) -> bool {
    let bits = |r: &SweepResult| {
        (0..r.n_grid)
            .map(|k| r.mu_sq_at_grid(k).to_bits())
            .collect::<Vec<_>>()
    };
    a.n_grid == b.n_grid
        && bits(a) == bits(b)
        && a.peaks() == b.peaks()
        && a.global == b.global
        && a.evaluations == b.evaluations
        && a.truncated == b.truncated
}

/// The vector peak scan against the definition, sample by sample, in
/// every instruction set the CPU has: all lengths up to 80 (so every
/// split into whole steps and a final overlapping one), values from a
/// small set so that plateaus and ties abound.
#[test]
fn inner_peaks_are_the_samples_above_left_and_not_below_right() {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(29);
    // each instruction set's scan, run by its `#[target_feature]` entry
    type Scan = Box<dyn Fn(&[f64], &mut Vec<usize>)>;
    let mut isas: Vec<(&str, Scan)> = vec![(
        "portable",
        Box::new(|v, got| for_each_inner_peak(Portable, v, |j| got.push(j))),
    )];
    #[cfg(target_arch = "x86_64")]
    {
        if let Some(isa) = Avx512::detect() {
            // SAFETY: `isa` exists, so detection found AVX-512F.
            isas.push((
                "avx512",
                Box::new(move |v, got| unsafe { avx512_peaks(isa, v, got) }),
            ));
        }
        if let Some(isa) = Avx2Fma::detect() {
            // SAFETY: `isa` exists, so detection found AVX2 and FMA.
            isas.push((
                "avx2",
                Box::new(move |v, got| unsafe { avx2_peaks(isa, v, got) }),
            ));
        }
    }
    let mut peaks = 0;
    for k in 0..20_000 {
        let len: usize = k % 81;
        let levels = 2 + k % 5;
        let v: Vec<f64> = (0..len).map(|_| rng.gen_range(0..levels) as f64).collect();
        let want: Vec<usize> = (1..len.saturating_sub(1))
            .filter(|&j| v[j] > v[j - 1] && v[j] >= v[j + 1])
            .collect();
        peaks += want.len();
        for (name, scan) in &isas {
            let mut got = Vec::new();
            scan(&v, &mut got);
            assert_eq!(got, want, "{name}, {v:?}");
        }
    }
    assert!(peaks > 50_000, "{peaks}");
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn avx2_peaks(isa: Avx2Fma, v: &[f64], got: &mut Vec<usize>) {
    for_each_inner_peak(isa, v, |j| got.push(j))
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
fn avx512_peaks(isa: Avx512, v: &[f64], got: &mut Vec<usize>) {
    for_each_inner_peak(isa, v, |j| got.push(j))
}

#[test]
fn simd_paths_equal_the_portable_one_bit_for_bit() {
    let robot = RobotModel::kuka_iiwa14_r820();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(17);
    let (lo, hi) = crate::kinematics::sampling::r_ref_range_m(&robot);
    let mut checked = 0;
    for k in 0..3000 {
        let p = TaskParams {
            r_ref_m: rng.gen_range(lo..hi),
            gamma_ref_rad: rng.gen_range(-3.2..3.2),
            beta_ref_rad: rng.gen_range(0.0..3.2),
            gamma_ee_rad: rng.gen_range(-3.2..3.2),
            beta_ee_rad: rng.gen_range(0.0..3.2),
            psi_ee_rad: rng.gen_range(-3.2..3.2),
        };
        let Ok(c) = NullSpaceCoeffs::new(&robot, &p) else {
            continue;
        };
        // joint limits on and off (full-circle intervals), three grids
        let set = if k % 4 == 0 {
            AdmissibleSet::full_circle()
        } else {
            match admissible_set(&robot, &p, Branch::ALL[k % 8], 0.0) {
                Ok(s) => s,
                Err(_) => continue,
            }
        };
        let grid = SweepGrid::new([1.0f64, 0.25, 7.0][k % 3].to_radians()).unwrap();
        let mut want = SweepResult::default();
        sweep_isa(Portable, &c, &set, &grid, &mut want);
        let mut got = SweepResult::default();
        sweep(&c, &set, &grid, &mut got);
        assert!(same(&got, &want), "dispatched path, case {k}");
        #[cfg(target_arch = "x86_64")]
        {
            if let Some(isa) = Avx512::detect() {
                let mut got = SweepResult::default();
                // SAFETY: `isa` exists, so detection found AVX-512F.
                unsafe { sweep_avx512(isa, &c, &set, &grid, &mut got) };
                assert!(same(&got, &want), "avx512 path, case {k}");
            }
            if let Some(isa) = Avx2Fma::detect() {
                let mut got = SweepResult::default();
                // SAFETY: `isa` exists, so detection found AVX2 and FMA.
                unsafe { sweep_avx2(isa, &c, &set, &grid, &mut got) };
                assert!(same(&got, &want), "avx2 path, case {k}");
            }
        }
        checked += !set.is_empty() as usize;
    }
    assert!(checked > 1000, "{checked}");
}
