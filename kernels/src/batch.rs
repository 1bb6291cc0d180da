//! The batched CPU kernel: `L` filter instances stepped together, structure-of-arrays, with
//! the covariance propagation Φ (P + ½Q dt) Φᵀ + ½Q dt vectorised *across instances*.
//!
//! # Why across instances
//! The scalar reference (`filter.rs`, `ekf::propagate_covariance`) spends most of a step in
//! the sparse propagation (≈ 90 non-zeros of F, two row passes over 21-wide rows). 21 is a
//! poor SIMD width (5¼ vectors of 4) and the sparse entries differ per row, so vectorising one
//! instance leaves lanes idle and shuffles. Across instances every element of P is one SIMD
//! vector of `L` lanes (`LaneCov`: `p[i][j][l]`), every non-zero of F is one vector (its value
//! in each lane), and the propagation is the scalar algorithm written once over those vectors:
//! no shuffles, no gathers, no horizontal operations — a lane only ever meets itself, so a
//! lane that diverged (NaN, ∞) cannot change another one.
//!
//! # Mechanism
//! Plain `[f64; L]` arrays in fixed-size loops, one generic implementation over the lane
//! width `L` (a const generic), compiled a second time inside a
//! `#[target_feature(enable = "avx2,fma")]` wrapper chosen at run time with
//! `is_x86_feature_detected!` (the portable build is the SSE2 baseline of x86-64 or whatever
//! the target offers). LLVM turns every `[f64; 4]` loop into one 256-bit instruction. Why not
//! `wide`/`pulp`/`std::arch`: the kernel needs only element-wise add/mul/select on vectors,
//! which the array loops express exactly; a dependency or intrinsics would buy nothing but
//! per-width code, and `std::simd` is not stable. The arithmetic is written in the scalar
//! path's order with separate multiply and add (Rust never contracts them into FMA), so the
//! batched covariance propagation is **bit-identical** to the scalar one on every width and
//! instruction set.
//!
//! # Lane width
//! [`preferred_lanes`]: 4 with AVX2 + FMA (one ymm per element), 2 otherwise (SSE2). AVX-512
//! (8 lanes) would be one more wrapper; the development machine (AMD EPYC, Zen) has none, and
//! `#[target_feature(enable = "avx512f")]` needs Rust ≥ 1.89 (the workspace's MSRV is 1.85).
//! The generic code runs at any `L` (tests: 1, 2, 4, 8).
//!
//! # The rest of a step: one source for one lane and for `L`
//! The mechanization (`mech::step_core`) and F/Q (`fill_fq`) are written over
//! `lanes::Real` and run here on `V<L>` (the scalar filter runs the same code on `f64`), so
//! they are SIMD too and bit-identical lane by lane.
//!
//! # Control flow: masks, not grouping
//! What does branch per instance — the status of each pushed sample (before start,
//! duplicate, backward), the GNSS splits, every update and gate, the static detector,
//! divergence — runs per lane with the scalar reference's own functions
//! (`ekf::joseph_update`, `updates::*`, `StaticDetector`), in the scalar filter's order. The
//! propagation is shared, with a per-lane mask: a lane that does not propagate in a sub-step
//! gets F = 0 and ½Q·dt = 0 there (selected), and its mechanization result is discarded
//! (x + 0·y = x on its finite covariance). GNSS splits: instances whose τ put a GNSS epoch at different points of an
//! increment (or in different increments) split exactly as the scalar path does — each
//! sub-step is one masked propagation in which every lane with a fix propagates its own part
//! `fix.t − t`; then those lanes update; lanes without a fix in that increment do their whole
//! increment in the final sub-step. This costs one extra (masked) propagation per increment
//! in which any lane splits (≈ L/200 of the increments at 1 Hz GNSS, 200 Hz IMU), which is
//! cheaper and simpler than regrouping lanes by event schedule, and keeps a batch's lanes
//! fixed for the whole drive.
//!
//! The scalar reference stays the definition: `host` tests compare both on 256 random
//! parameter sets at every width.

use nalgebra::{Matrix3, Vector3};

use crate::earth;
use crate::ekf::{self, Cov, SparseF, StateVec, F_CAP};
use crate::filter::ImuStatus;
use crate::filter_core::{
    initial_covariance, Coast, CovStore, FilterCore, Measurement, SampleSpan, UpdateResult, GAP_Q_HEADING,
    GAP_Q_VEL_NED,
};
use crate::lanes::{Real, V};
use crate::mech::{dcm_from_quat, mat_vec, step_core, Increment, MechInc, MechState, NavNominal};
use crate::params::{FilterParams, InitialState};
use crate::state::*;
use crate::types::{GnssFix, ImuSample};

const NS: usize = N_STATES;

/// The lane width this CPU runs best: 4 with AVX2 + FMA, else 2.
pub fn preferred_lanes() -> usize {
    if avx2_fma() {
        4
    } else {
        2
    }
}

/// Kernel build of a batch: portable (separate multiply and add, the scalar reference's
/// rounding), AVX2 with the same rounding, or AVX2 with fused multiply-adds in the
/// propagation (fewer instructions; rounds differently from the scalar reference).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Isa {
    Portable,
    Avx2,
    Avx2Fma,
}

impl Isa {
    /// The build the backend uses: AVX2 where the CPU has it, with the scalar rounding (FMA
    /// measured no faster: the propagation is bound by loads, not by arithmetic).
    pub fn best() -> Self {
        if avx2_fma() {
            Isa::Avx2
        } else {
            Isa::Portable
        }
    }
}

/// Whether the AVX2 + FMA build of the kernel runs here.
pub fn avx2_fma() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// `L` covariances, structure of arrays: `self.0[i][j][l]` is lane `l`'s element that
/// `ekf::propagate_covariance` calls `a[i][j]` (P's column-major storage read as rows, i.e.
/// P(j, i); P is symmetric).
#[derive(Clone)]
#[repr(C, align(64))]
pub struct LaneCov<const L: usize>(pub [[[f64; L]; NS]; NS]);

impl<const L: usize> LaneCov<L> {
    fn zeroed() -> Box<Self> {
        Box::new(LaneCov([[[0.0; L]; NS]; NS]))
    }
    /// Lane `l` as a `Cov`.
    pub fn get(&self, l: usize) -> Cov {
        Cov::from_fn(|r, c| self.0[c][r][l])
    }
    /// Set lane `l` from a `Cov`.
    pub fn set(&mut self, l: usize, p: &Cov) {
        let s = p.as_slice();
        for i in 0..NS {
            for j in 0..NS {
                self.0[i][j][l] = s[i * NS + j];
            }
        }
    }
}

/// The structural non-zeros of F in `ekf::system_matrix`'s push order, grouped by row for the
/// row passes (within a row in push order, so every element sums in the scalar order).
#[derive(Clone, Debug)]
pub struct FPattern {
    pub len: usize,
    /// Slot of (row, col), `NONE` where F is structurally zero.
    pub slot: [[u8; NS]; NS],
    /// Column of each slot.
    pub col: [u8; F_CAP],
    /// Slots of row i: `row_start[i]..row_start[i + 1]` (slots are numbered row by row).
    pub row_start: [u8; NS + 1],
}

impl FPattern {
    pub const NONE: u8 = u8::MAX;

    /// The pattern, found by running `ekf::system_matrix` at a state with no zero among its
    /// generic terms (every velocity component, attitude angle, specific force and rate
    /// non-zero): every entry that is not zero by construction appears.
    pub fn new() -> Self {
        let nav = NavNominal {
            lat_rad: 0.61,
            lon_rad: 1.9,
            h_m: 45.0,
            vel_ned_m_s: Vector3::new(7.3, -3.1, 0.37),
            ned_from_body: crate::rot::quat_from_euler(&[0.071, -0.043, 1.17]),
        };
        let mut f = SparseF::default();
        ekf::system_matrix(
            &nav,
            &Vector3::new(0.53, -0.31, -9.7),
            &Vector3::new(0.013, -0.021, 0.11),
            &crate::params::ImuNoise::kf_gins_demo(),
            &mut f,
        );
        Self::from_entries(&f.row[..f.len], &f.col[..f.len])
    }

    fn from_entries(rows: &[u8], cols: &[u8]) -> Self {
        let mut p = FPattern { len: rows.len(), slot: [[Self::NONE; NS]; NS], col: [0; F_CAP], row_start: [0; NS + 1] };
        let mut n = 0usize;
        for i in 0..NS {
            p.row_start[i] = n as u8;
            for (&r, &c) in rows.iter().zip(cols) {
                if r as usize == i {
                    assert_eq!(p.slot[i][c as usize], Self::NONE, "F({i}, {c}) pushed twice");
                    p.slot[i][c as usize] = n as u8;
                    p.col[n] = c;
                    n += 1;
                }
            }
        }
        p.row_start[NS] = n as u8;
        p
    }
}

impl Default for FPattern {
    fn default() -> Self {
        Self::new()
    }
}

/// ½·dt·Q of every lane, in `ekf::ProcessNoise`'s block form.
#[derive(Clone, Copy)]
struct LaneQ<const L: usize> {
    vel: [[[f64; L]; 3]; 3],
    att: [[[f64; L]; 3]; 3],
    imu_diag: [[f64; L]; 12],
}

impl<const L: usize> LaneQ<L> {
    const ZERO: Self = LaneQ { vel: [[[0.0; L]; 3]; 3], att: [[[0.0; L]; 3]; 3], imu_diag: [[0.0; L]; 12] };
}

/// a += kq, as `ekf::add_q` (both triangles of the blocks).
#[inline(always)]
fn add_q<const L: usize>(a: &mut [[[f64; L]; NS]; NS], kq: &LaneQ<L>) {
    for i in 0..3 {
        for j in 0..3 {
            for l in 0..L {
                a[VEL + i][VEL + j][l] += kq.vel[i][j][l];
                a[ATT + i][ATT + j][l] += kq.att[i][j][l];
            }
        }
    }
    for i in 0..12 {
        for l in 0..L {
            a[BG + i][BG + i][l] += kq.imu_diag[i][l];
        }
    }
}

/// Columns per register block of the row passes.
const JB: usize = 3;

/// F's structural pattern as constants (`FPattern::new()`'s, checked by a test), so that the
/// row passes below know every slot's column at compile time and unroll completely.
const PAT_COL: [usize; 90] = [
    0, 2, 3, 0, 1, 2, 4, 5, 0, 2, 3, 4, 5, 7, 8, 12, 13, 14, 18, 19, 20, 0, 2, 3, 4, 5, 6, 8, 12, 13, 14, 18, 19, 20,
    0, 2, 3, 4, 6, 7, 12, 13, 14, 18, 19, 20, 0, 2, 4, 7, 8, 9, 10, 11, 15, 16, 17, 2, 3, 6, 8, 9, 10, 11, 15, 16, 17,
    0, 2, 4, 6, 7, 9, 10, 11, 15, 16, 17, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19, 20,
];
const PAT_ROW_START: [usize; NS + 1] =
    [0, 3, 7, 8, 21, 34, 46, 57, 67, 78, 79, 80, 81, 82, 83, 84, 85, 86, 87, 88, 89, 90, 90, 90, 90];

/// Slot of (row, col) in the constant pattern (`FPattern::NONE` where F is zero).
const PAT_SLOT: [[u8; NS]; NS] = {
    let mut t = [[FPattern::NONE; NS]; NS];
    let mut i = 0;
    while i < NS {
        let mut e = PAT_ROW_START[i];
        while e < PAT_ROW_START[i + 1] {
            t[i][PAT_COL[e]] = e as u8;
            e += 1;
        }
        i += 1;
    }
    t
};

/// One register block of a row pass over row `I` of the constant pattern:
/// out[jj] = src[I][j0 + jj] + Σ_e v_e · src[col_e][j0 + jj] over the row's slots, in slot order.
#[inline(always)]
fn row_block<const L: usize, const FMA: bool, const I: usize>(
    src: &[[[f64; L]; NS]; NS],
    vdt: &[[f64; L]; F_CAP],
    j0: usize,
) -> [[f64; L]; JB] {
    let mut acc = [[0.0; L]; JB];
    acc.copy_from_slice(&src[I][j0..j0 + JB]);
    let (start, end) = (PAT_ROW_START[I], PAT_ROW_START[I + 1]);
    for k in 0..13 {
        let e = start + k;
        if e >= end {
            break;
        }
        let v = vdt[e];
        let s = &src[PAT_COL[e]][j0..j0 + JB];
        for jj in 0..JB {
            for l in 0..L {
                if FMA {
                    acc[jj][l] = v[l].mul_add(s[jj][l], acc[jj][l]);
                } else {
                    acc[jj][l] += v[l] * s[jj][l];
                }
            }
        }
    }
    acc
}

macro_rules! each_row {
    ($m:ident) => {
        $m!(0);
        $m!(1);
        $m!(2);
        $m!(3);
        $m!(4);
        $m!(5);
        $m!(6);
        $m!(7);
        $m!(8);
        $m!(9);
        $m!(10);
        $m!(11);
        $m!(12);
        $m!(13);
        $m!(14);
        $m!(15);
        $m!(16);
        $m!(17);
        $m!(18);
        $m!(19);
        $m!(20);
        $m!(21);
        $m!(22);
        $m!(23);
    };
}

/// P ← Φ (P + kq) Φᵀ + kq for every lane, Φ = I + F·dt with `vdt[slot] = F·dt`, `kq` = ½·dt·Q:
/// `ekf::propagate_covariance`'s algorithm and summation order, over lanes. `m` is scratch.
/// The pattern is a constant and every row is its own instance of `row_block` (`each_row!`),
/// so each row's slots and columns are known at compile time and the loops unroll.
#[inline(always)]
#[allow(unused_comparisons)]
fn propagate_lanes_generic<const L: usize, const FMA: bool>(
    p: &mut LaneCov<L>,
    m: &mut LaneCov<L>,
    vdt: &[[f64; L]; F_CAP],
    kq: &LaneQ<L>,
) {
    let a = &mut p.0;
    let m = &mut m.0;
    add_q(a, kq);
    macro_rules! pass1 {
        ($i:literal) => {
            for jb in 0..NS / JB {
                let acc = row_block::<L, FMA, $i>(a, vdt, jb * JB);
                for jj in 0..JB {
                    m[jb * JB + jj][$i] = acc[jj];
                }
            }
        };
    }
    each_row!(pass1);
    macro_rules! pass2 {
        ($i:literal) => {
            for jb in $i / JB..NS / JB {
                let mut acc = row_block::<L, FMA, $i>(m, vdt, jb * JB);
                for jj in 0..JB {
                    let j = jb * JB + jj;
                    if j < $i {
                        continue;
                    }
                    if (VEL..VEL + 3).contains(&$i) && (VEL..VEL + 3).contains(&j) {
                        for l in 0..L {
                            acc[jj][l] += kq.vel[($i as usize).wrapping_sub(VEL)][j - VEL][l];
                        }
                    } else if (ATT..ATT + 3).contains(&$i) && (ATT..ATT + 3).contains(&j) {
                        for l in 0..L {
                            acc[jj][l] += kq.att[($i as usize).wrapping_sub(ATT)][j - ATT][l];
                        }
                    } else if $i == j && $i >= BG && $i < N_INS_STATES {
                        for l in 0..L {
                            acc[jj][l] += kq.imu_diag[($i as usize).wrapping_sub(BG)][l];
                        }
                    }
                    a[$i][j] = acc[jj];
                    a[j][$i] = acc[jj];
                }
            }
        };
    }
    each_row!(pass2);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn propagate_lanes_avx2<const L: usize>(
    p: &mut LaneCov<L>,
    m: &mut LaneCov<L>,
    vdt: &[[f64; L]; F_CAP],
    kq: &LaneQ<L>,
    fma: bool,
) {
    if fma {
        propagate_lanes_generic::<L, true>(p, m, vdt, kq)
    } else {
        propagate_lanes_generic::<L, false>(p, m, vdt, kq)
    }
}

#[inline(never)]
fn propagate_lanes<const L: usize>(
    p: &mut LaneCov<L>,
    m: &mut LaneCov<L>,
    vdt: &[[f64; L]; F_CAP],
    kq: &LaneQ<L>,
    isa: Isa,
) {
    #[cfg(target_arch = "x86_64")]
    {
        if isa != Isa::Portable {
            assert!(avx2_fma(), "the AVX2 kernel needs AVX2 and FMA");
            // SAFETY: the CPU has AVX2 and FMA (checked above).
            unsafe { propagate_lanes_avx2(p, m, vdt, kq, isa == Isa::Avx2Fma) };
            return;
        }
    }
    let _ = isa;
    propagate_lanes_generic::<L, false>(p, m, vdt, kq)
}

/// The parameters' constants of F and Q, lane-wise (`Lane::gm_f` … as vectors).
#[derive(Clone, Copy)]
struct LaneConsts<const L: usize> {
    gm_f: [V<L>; 12],
    gm_q: [V<L>; 12],
    vrw2: [V<L>; 3],
    arw2: [V<L>; 3],
}

impl<const L: usize> LaneConsts<L> {
    fn new(lanes: &[Lane]) -> Self {
        let v = |f: &dyn Fn(&Lane) -> f64| V(std::array::from_fn(|l| f(&lanes[l])));
        LaneConsts {
            gm_f: std::array::from_fn(|i| v(&|ln| ln.gm_f[i])),
            gm_q: std::array::from_fn(|i| v(&|ln| ln.gm_q[i])),
            vrw2: std::array::from_fn(|i| v(&|ln| ln.vrw2[(i, i)])),
            arw2: std::array::from_fn(|i| v(&|ln| ln.arw2[(i, i)])),
        }
    }
}

/// What F and Q are computed from: the lanes' state after the mechanization, the corrected
/// specific force and rate, dt (0 in lanes that do not propagate), the mask and the constants.
#[derive(Clone, Copy)]
struct FqInput<'a, const L: usize> {
    nav: &'a MechState<V<L>>,
    accel_in_body_m_s2: [V<L>; 3],
    gyro_in_body_rad_s: [V<L>; 3],
    dt: V<L>,
    active: &'a [bool; L],
    k: &'a LaneConsts<L>,
    /// Q's velocity (NED) and heading diagonal added while coasting across a gap, per lane.
    gap_q_vel: [V<L>; 3],
    gap_q_heading: V<L>,
}

/// F·dt and ½·dt·Q of every lane straight into the batch's slots, lanes outside `active` set
/// to 0: `ekf::system_matrix` and `ekf::process_noise` with the same arithmetic in the same
/// order (so the same values, bit for bit, lane by lane), over `V<L>`, without the sparse
/// list's pushes and their zero tests, with sin/cos/tan of the latitude computed once per
/// lane and the parameters' constants computed at construction.
#[inline(always)]
fn fill_fq<const L: usize>(inp: &FqInput<L>, vdt: &mut [[f64; L]; F_CAP], kq: &mut LaneQ<L>) -> (V<L>, V<L>) {
    let FqInput { nav, accel_in_body_m_s2, gyro_in_body_rad_s, dt, active, k, gap_q_vel, gap_q_heading } = *inp;
    let sp = V::<L>::splat;
    let pat = &PAT_SLOT;
    let mut set = |r: usize, c: usize, v: V<L>| vdt[pat[r][c] as usize] = (v * dt).or_zero(active).0;
    let lat = nav.lat_rad;
    let h = nav.h_m;
    let (sl, cl) = lat.sin_cos();
    // earth::radii_m
    let w2 = sp(1.0) - sp(earth::WGS84_E2) * sl * sl;
    let w = w2.sqrt();
    let rn = sp(earth::WGS84_A_M) / w;
    let rm = sp(earth::WGS84_A_M) * sp(1.0 - earth::WGS84_E2) / (w2 * w);
    let (rmh, rnh) = (rm + h, rn + h);
    let [vn, ve, vd] = nav.vel_ned_m_s;
    let tl = sl / cl;
    let wie = sp(earth::WGS84_WIE_RAD_S);
    let two = sp(2.0);
    // earth::normal_gravity_m_s2
    let s2 = sl * sl;
    let g0 = sp(9.780_326_771_5) * (sp(1.0) + sp(0.005_279_041_4) * s2 + sp(0.000_023_271_8) * s2 * s2);
    let g = g0 - (sp(3.087_691_089e-6) - sp(4.397_731e-9) * s2) * h + sp(0.721e-12) * h * h;
    let c = dcm_from_quat(nav.q_ned_from_body);

    // δr
    set(POS, POS, -vd / rmh);
    set(POS, POS + 2, vn / rmh);
    set(POS + 1, POS, ve * tl / rnh);
    set(POS + 1, POS + 1, -(vd + vn * tl) / rnh);
    set(POS + 1, POS + 2, ve / rnh);
    for i in 0..3 {
        set(POS + i, VEL + i, sp(1.0));
    }
    // δv
    set(VEL, POS, -two * ve * wie * cl / rmh - ve * ve / (rnh * rmh * cl * cl));
    set(VEL, POS + 2, vn * vd / (rmh * rmh) - ve * ve * tl / (rnh * rnh));
    set(VEL + 1, POS, two * wie * (vn * cl - vd * sl) / rmh + vn * ve / (rnh * rmh * cl * cl));
    set(VEL + 1, POS + 2, (ve * vd + vn * ve * tl) / (rnh * rnh));
    set(VEL + 2, POS, two * wie * ve * sl / rmh);
    set(VEL + 2, POS + 2, -ve * ve / (rnh * rnh) - vn * vn / (rmh * rmh) + two * g / ((rm * rn).sqrt() + h));
    set(VEL, VEL, vd / rmh);
    set(VEL, VEL + 1, -two * (wie * sl + ve * tl / rnh));
    set(VEL, VEL + 2, vn / rmh);
    set(VEL + 1, VEL, two * wie * sl + ve * tl / rnh);
    set(VEL + 1, VEL + 1, (vd + vn * tl) / rnh);
    set(VEL + 1, VEL + 2, two * wie * cl + ve / rnh);
    set(VEL + 2, VEL, -two * vn / rmh);
    set(VEL + 2, VEL + 1, -two * (wie * cl + ve / rnh));
    let f_n = mat_vec(&c, accel_in_body_m_s2);
    // skew(f_n)
    set(VEL, ATT + 1, -f_n[2]);
    set(VEL, ATT + 2, f_n[1]);
    set(VEL + 1, ATT, f_n[2]);
    set(VEL + 1, ATT + 2, -f_n[0]);
    set(VEL + 2, ATT, -f_n[1]);
    set(VEL + 2, ATT + 1, f_n[0]);
    for i in 0..3 {
        for j in 0..3 {
            set(VEL + i, BA + j, -c[i][j]);
            set(VEL + i, SA + j, -c[i][j] * accel_in_body_m_s2[j]);
        }
    }
    // φ
    set(ATT, POS, -wie * sl / rmh);
    set(ATT, POS + 2, ve / (rnh * rnh));
    set(ATT + 1, POS + 2, -vn / (rmh * rmh));
    set(ATT + 2, POS, -wie * cl / rmh - ve / (rmh * rnh * cl * cl));
    set(ATT + 2, POS + 2, -ve * tl / (rnh * rnh));
    set(ATT, VEL + 1, sp(1.0) / rnh);
    set(ATT + 1, VEL, -sp(1.0) / rmh);
    set(ATT + 2, VEL + 1, -tl / rnh);
    // ω_in = earth::earth_rate_ned_rad_s + earth::transport_rate_ned_rad_s; −skew(ω_in)
    let w_in = [wie * cl + ve / rnh, sp(0.0) + -vn / rmh, -wie * sl + -ve * tl / rnh];
    set(ATT, ATT + 1, w_in[2]);
    set(ATT, ATT + 2, -w_in[1]);
    set(ATT + 1, ATT, -w_in[2]);
    set(ATT + 1, ATT + 2, w_in[0]);
    set(ATT + 2, ATT, w_in[1]);
    set(ATT + 2, ATT + 1, -w_in[0]);
    for i in 0..3 {
        for j in 0..3 {
            set(ATT + i, BG + j, c[i][j]);
            set(ATT + i, SG + j, c[i][j] * gyro_in_body_rad_s[j]);
        }
    }
    for i in 0..12 {
        set(BG + i, BG + i, k.gm_f[i]);
    }
    // ½·dt·Q (ekf::process_noise)
    let kk = (sp(0.5) * dt).or_zero(active);
    // c·diag(σ²)·cᵀ in nalgebra's product order: (c·D)(i, k) = c(i, k)·σ²(k), then the sum
    // over k left to right
    let (dv, da) = (k.vrw2, k.arw2);
    for i in 0..3 {
        let cv = [c[i][0] * dv[0], c[i][1] * dv[1], c[i][2] * dv[2]];
        let ca = [c[i][0] * da[0], c[i][1] * da[1], c[i][2] * da[2]];
        for j in 0..3 {
            let mut qv = cv[0] * c[j][0] + cv[1] * c[j][1] + cv[2] * c[j][2];
            let mut qa = ca[0] * c[j][0] + ca[1] * c[j][1] + ca[2] * c[j][2];
            if i == j {
                qv = qv + gap_q_vel[i];
                if i == 2 {
                    qa = qa + gap_q_heading;
                }
            }
            kq.vel[i][j] = (kk * qv).0;
            kq.att[i][j] = (kk * qa).0;
        }
    }
    for i in 0..12 {
        kq.imu_diag[i] = (kk * k.gm_q[i]).0;
    }
    (sl, cl)
}

/// `mech::step_core` over the lanes, in the AVX2 build when `isa` asks for it.
#[inline(never)]
fn step_lanes<const L: usize>(
    st: &mut MechState<V<L>>,
    inc: &MechInc<V<L>>,
    trig: (V<L>, V<L>),
    isa: Isa,
) -> [V<L>; 3] {
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn avx2<const L: usize>(st: &mut MechState<V<L>>, inc: &MechInc<V<L>>, trig: (V<L>, V<L>)) -> [V<L>; 3] {
        step_core(st, inc, trig)
    }
    #[cfg(target_arch = "x86_64")]
    if isa != Isa::Portable {
        assert!(avx2_fma(), "the AVX2 kernel needs AVX2 and FMA");
        // SAFETY: the CPU has AVX2 and FMA (checked above).
        return unsafe { avx2(st, inc, trig) };
    }
    let _ = isa;
    step_core(st, inc, trig)
}

/// `fill_fq`, in the AVX2 build when `isa` asks for it.
#[inline(never)]
fn fill_fq_lanes<const L: usize>(
    inp: &FqInput<L>,
    vdt: &mut [[f64; L]; F_CAP],
    kq: &mut LaneQ<L>,
    isa: Isa,
) -> (V<L>, V<L>) {
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn avx2<const L: usize>(inp: &FqInput<L>, vdt: &mut [[f64; L]; F_CAP], kq: &mut LaneQ<L>) -> (V<L>, V<L>) {
        fill_fq(inp, vdt, kq)
    }
    #[cfg(target_arch = "x86_64")]
    if isa != Isa::Portable {
        assert!(avx2_fma(), "the AVX2 kernel needs AVX2 and FMA");
        // SAFETY: the CPU has AVX2 and FMA (checked above).
        return unsafe { avx2(inp, vdt, kq) };
    }
    let _ = isa;
    fill_fq(inp, vdt, kq)
}

/// One lane of a batch: the instance's [`FilterCore`] (shared with the scalar filter) and
/// what only the batch keeps per lane.
#[derive(Clone, Debug)]
struct Lane {
    core: FilterCore,
    /// No longer stepped (its run ended); its lane still computes, unused.
    retired: bool,
    /// Constants of F and Q from the parameters: the Gauss-Markov diagonal −1/T of F (states
    /// BG..), Q's Gauss-Markov diagonal, and diag(σ²) of the velocity and angle random walks.
    gm_f: [f64; 12],
    gm_q: [f64; 12],
    vrw2: Matrix3<f64>,
    arw2: Matrix3<f64>,
    /// (lat, sin lat, cos lat) of the last F, for the next mechanization step.
    lat_trig: [f64; 3],
}

/// Lane `l` of a batch's covariance as an update reaches it: taken out, updated by
/// `ekf::joseph_update`, put back when the update was applied.
struct LaneSlot<'a, const L: usize> {
    p: &'a mut LaneCov<L>,
    l: usize,
}

impl<const L: usize> CovStore for LaneSlot<'_, L> {
    fn update<const M: usize>(&mut self, _t_s: f64, m: &Measurement<M>, dx: &mut StateVec) -> UpdateResult {
        let mut p = self.p.get(self.l);
        let o = ekf::joseph_update(&mut p, dx, &m.h, &m.z, &m.r, m.gate)?;
        if o.accepted {
            self.p.set(self.l, &p);
        }
        Ok(o)
    }
    fn scale_block(&mut self, _t_s: f64, blk: usize, phi: f64, var_add: [f64; 3]) {
        // `filter::scale_block`'s operations in its order, on this lane
        let (p, l) = (&mut self.p.0, self.l);
        for i in blk..blk + 3 {
            for j in 0..NS {
                p[i][j][l] *= phi;
                p[j][i][l] *= phi;
            }
        }
        for (k, v) in var_add.iter().enumerate() {
            p[blk + k][blk + k][l] += v;
        }
    }
    fn var(&self, i: usize) -> f64 {
        self.p.0[i][i][self.l]
    }
}

/// `L` instances of the EKF on one IMU stream, each with its own parameters (τ
/// included); `push_imu` steps all of them. Semantics per lane are `filter::Filter`'s.
pub struct BatchFilter<const L: usize> {
    lanes: Vec<Lane>,
    p: Box<LaneCov<L>>,
    scratch: Box<LaneCov<L>>,
    /// F·dt per slot and lane (0 for lanes that do not propagate in a sub-step).
    vdt: Box<[[f64; L]; F_CAP]>,
    kq: LaneQ<L>,
    consts: LaneConsts<L>,
    isa: Isa,
}

/// `ekf::process_noise`'s diag(a²).
fn sq_diag(a: [f64; 3]) -> Matrix3<f64> {
    Matrix3::from_diagonal(&Vector3::new(a[0] * a[0], a[1] * a[1], a[2] * a[2]))
}

impl<const L: usize> BatchFilter<L> {
    /// `params.len()` and `inits.len()` must be `L`; lane `l` starts at `inits[l]` with
    /// `params[l]` (as `Filter::new`). The lanes must start at one instant.
    pub fn new(params: &[FilterParams], inits: &[InitialState]) -> Self {
        assert_eq!(params.len(), L, "one parameter set per lane");
        assert_eq!(inits.len(), L, "one initial state per lane");
        assert!(inits.iter().all(|i| i.nav.t_s == inits[0].nav.t_s), "the lanes start at one instant");
        let mut p = LaneCov::<L>::zeroed();
        let mut lanes = Vec::with_capacity(L);
        for (l, (params, init)) in params.iter().zip(inits).enumerate() {
            p.set(l, &initial_covariance(params, init));
            lanes.push(Lane {
                core: FilterCore::new(*params, init),
                retired: false,
                gm_f: std::array::from_fn(|i| ekf::imu_error_f(params.imu_noise.corr_time_s[i / 3])),
                gm_q: ekf::process_noise(&NavNominal::from_nav_state(&init.nav), &params.imu_noise).imu_diag,
                vrw2: sq_diag(params.imu_noise.vrw_m_s_sqrt_s),
                arw2: sq_diag(params.imu_noise.arw_rad_sqrt_s),
                lat_trig: [f64::NAN; 3],
            });
        }
        let consts = LaneConsts::new(&lanes);
        BatchFilter {
            consts,
            lanes,
            p,
            scratch: LaneCov::zeroed(),
            vdt: Box::new([[0.0; L]; F_CAP]),
            kq: LaneQ::ZERO,
            isa: Isa::best(),
        }
    }

    /// Say what one increment of the drive's source covers, for every lane
    /// ([`FilterCore::set_increment_span`]).
    pub fn set_increment_span(&mut self, span: crate::types::ImuIncrementSpan) {
        for ln in &mut self.lanes {
            ln.core.set_increment_span(span);
        }
    }

    /// Choose the kernel build (default `Isa::best()`; tests and benchmarks pick others).
    pub fn set_isa(&mut self, isa: Isa) {
        self.isa = isa;
    }

    /// Lane `l`'s instance: time, nominal state, IMU errors, counters, divergence.
    pub fn lane(&self, l: usize) -> &FilterCore {
        &self.lanes[l].core
    }
    /// Lane `l`'s covariance.
    pub fn covariance(&self, l: usize) -> Cov {
        self.p.get(l)
    }
    /// Stop stepping lane `l` (its run ended): `push_imu` reports it `Diverged` from now on.
    pub fn retire(&mut self, l: usize) {
        self.lanes[l].retired = true;
    }

    /// Lane `l`'s core and its covariance slot, borrowed apart.
    fn split(&mut self, l: usize) -> (&mut FilterCore, LaneSlot<'_, L>) {
        (&mut self.lanes[l].core, LaneSlot { p: &mut self.p, l })
    }

    /// Queue a GNSS fix for lane `l` (`Filter::push_gnss`).
    pub fn push_gnss(&mut self, l: usize, fix: &GnssFix) {
        let (core, mut cov) = self.split(l);
        core.push_gnss(&mut cov, fix);
    }

    /// Process one IMU increment (stamped time) in every lane (`Filter::push_imu` per lane).
    pub fn push_imu(&mut self, s: &ImuSample) -> [ImuStatus; L] {
        let mut status = [ImuStatus::Diverged; L];
        let mut span: [Option<SampleSpan>; L] = [None; L];
        for l in 0..L {
            let ln = &mut self.lanes[l];
            if ln.retired {
                continue;
            }
            match ln.core.begin_imu(s) {
                Ok(sp) => span[l] = Some(sp),
                Err(st) => status[l] = st,
            }
        }
        // across a recording gap: lanes coast (one masked hold step, or one fix inside the gap,
        // per lane and round)
        loop {
            let mut part = [None; L];
            let mut coast = [false; L];
            let mut fix_of = [None; L];
            for l in 0..L {
                let Some(sp) = &mut span[l] else { continue };
                match self.lanes[l].core.next_coast(sp) {
                    Some(Coast::Step(hold)) => (part[l], coast[l]) = (Some(hold), true),
                    Some(Coast::Fix(fix)) => fix_of[l] = Some(fix),
                    None => {}
                }
            }
            if !coast.contains(&true) && fix_of.iter().all(Option::is_none) {
                break;
            }
            self.propagate(&part, &coast);
            for l in 0..L {
                if let Some(fix) = fix_of[l] {
                    let (core, mut cov) = self.split(l);
                    core.gnss_update(&mut cov, &fix);
                }
            }
        }
        // GNSS epochs inside the increment: one masked sub-step per fix and lane
        loop {
            let mut part = [None; L];
            let mut fix_of = [None; L];
            for l in 0..L {
                let Some(sp) = &mut span[l] else { continue };
                if let Some((p, fix)) = self.lanes[l].core.next_gnss_split(sp) {
                    part[l] = p;
                    fix_of[l] = Some(fix);
                }
            }
            if fix_of.iter().all(Option::is_none) {
                break;
            }
            self.propagate(&part, &[false; L]);
            for l in 0..L {
                if let Some(fix) = fix_of[l] {
                    let (core, mut cov) = self.split(l);
                    core.gnss_update(&mut cov, &fix);
                }
            }
        }
        let rest: [Option<Increment>; L] = std::array::from_fn(|l| span[l].as_ref().and_then(FilterCore::rest_of));
        self.propagate(&rest, &[false; L]);
        for l in 0..L {
            if let Some(sp) = &span[l] {
                let (core, mut cov) = self.split(l);
                status[l] = core.end_imu(&mut cov, sp);
            }
        }
        status
    }

    /// Mechanize the lanes' (parts of) increments and propagate their covariances together;
    /// `None` lanes are left as they are. The mechanization (`mech::step_core`) and F/Q run
    /// over `V<L>`: every lane's own arithmetic, side by side.
    fn propagate(&mut self, raw: &[Option<Increment>; L], coast: &[bool; L]) {
        if raw.iter().all(Option::is_none) {
            return;
        }
        let z3 = [V::splat(0.0); 3];
        let mut st = MechState {
            lat_rad: V::splat(0.0),
            lon_rad: V::splat(0.0),
            h_m: V::splat(0.0),
            vel_ned_m_s: z3,
            q_ned_from_body: [V::splat(1.0), V::splat(0.0), V::splat(0.0), V::splat(0.0)],
        };
        // lanes that do not step run on a placeholder dt and are not written back
        let mut inc = MechInc {
            dtheta_rad: z3,
            dvel_m_s: z3,
            dt_s: V::splat(0.005),
            prev_dtheta_rad: z3,
            prev_dvel_m_s: z3,
            prev_dvel_ned_m_s: z3,
        };
        let mut active = [false; L];
        let mut mech_on = [false; L];
        let (mut s0, mut c0) = (V::splat(0.0), V::splat(1.0));
        // the raw increments, IMU errors and mechanization memory, lane-wise
        let (mut raw_dth, mut raw_dv, mut bg, mut ba, mut sg, mut sa) = (z3, z3, z3, z3, z3, z3);
        let (mut p_dth, mut p_dv, mut p_dt) = (z3, z3, V::splat(1.0));
        let mut has_prev = [false; L];
        for l in 0..L {
            let ln = &self.lanes[l];
            let n = MechState::from_nominal(&ln.core.nav);
            // libm's sin/cos of the latitude, from the last F when no update has moved it since
            (s0.0[l], c0.0[l]) = if ln.lat_trig[0].to_bits() == n.lat_rad.to_bits() {
                (ln.lat_trig[1], ln.lat_trig[2])
            } else {
                n.lat_rad.sin_cos()
            };
            st.lat_rad.0[l] = n.lat_rad;
            st.lon_rad.0[l] = n.lon_rad;
            st.h_m.0[l] = n.h_m;
            for i in 0..3 {
                st.vel_ned_m_s[i].0[l] = n.vel_ned_m_s[i];
            }
            for i in 0..4 {
                st.q_ned_from_body[i].0[l] = n.q_ned_from_body[i];
            }
            let Some(raw) = raw[l] else { continue };
            active[l] = true;
            let e = &ln.core.imu;
            inc.dt_s.0[l] = raw.dt_s;
            mech_on[l] = raw.dt_s > 0.0;
            let pd = ln.core.mech.prev_dvel_ned_m_s();
            for i in 0..3 {
                raw_dth[i].0[l] = raw.dtheta_rad[i];
                raw_dv[i].0[l] = raw.dvel_m_s[i];
                bg[i].0[l] = e.gyro_bias_rad_s[i];
                ba[i].0[l] = e.accel_bias_m_s2[i];
                sg[i].0[l] = e.gyro_scale[i];
                sa[i].0[l] = e.accel_scale[i];
                inc.prev_dvel_ned_m_s[i].0[l] = pd[i];
            }
            if let Some(p) = ln.core.mech.prev().filter(|p| p.dt_s > 0.0) {
                has_prev[l] = true;
                p_dt.0[l] = p.dt_s;
                for i in 0..3 {
                    p_dth[i].0[l] = p.dtheta_rad[i];
                    p_dv[i].0[l] = p.dvel_m_s[i];
                }
            }
        }
        // corrected increments (`Filter`'s (raw − b·dt) / (1 + s)) and the previous increment
        // scaled to this one (`Mechanizer::prev_scaled`), in SIMD
        let dt_in = inc.dt_s;
        let one = V::splat(1.0);
        for i in 0..3 {
            inc.dtheta_rad[i] = (raw_dth[i] - bg[i] * dt_in) / (one + sg[i]);
            inc.dvel_m_s[i] = (raw_dv[i] - ba[i] * dt_in) / (one + sa[i]);
        }
        let fraction = dt_in / p_dt;
        for i in 0..3 {
            let (th, v) = (p_dth[i] * fraction, p_dv[i] * fraction);
            for l in 0..L {
                inc.prev_dtheta_rad[i].0[l] = if has_prev[l] { th.0[l] } else { inc.dtheta_rad[i].0[l] };
                inc.prev_dvel_m_s[i].0[l] = if has_prev[l] { v.0[l] } else { inc.dvel_m_s[i].0[l] };
            }
        }
        let corrected: [Increment; L] = std::array::from_fn(|l| Increment {
            dtheta_rad: Vector3::new(inc.dtheta_rad[0].0[l], inc.dtheta_rad[1].0[l], inc.dtheta_rad[2].0[l]),
            dvel_m_s: Vector3::new(inc.dvel_m_s[0].0[l], inc.dvel_m_s[1].0[l], inc.dvel_m_s[2].0[l]),
            dt_s: dt_in.0[l],
        });
        for l in 0..L {
            if active[l] && !mech_on[l] {
                // Mechanizer::step does nothing at dt <= 0; a placeholder dt for the SIMD step
                inc.dt_s.0[l] = 0.005;
            }
        }
        let mut st1 = st;
        let dvel_ned = step_lanes(&mut st1, &inc, (s0, c0), self.isa);
        let mut dt = V::splat(0.0);
        for l in 0..L {
            if !active[l] {
                continue;
            }
            let ln = &mut self.lanes[l];
            let c = &corrected[l];
            dt.0[l] = c.dt_s;
            if mech_on[l] {
                let lane = MechState {
                    lat_rad: st1.lat_rad.0[l],
                    lon_rad: st1.lon_rad.0[l],
                    h_m: st1.h_m.0[l],
                    vel_ned_m_s: st1.vel_ned_m_s.map(|v| v.0[l]),
                    q_ned_from_body: st1.q_ned_from_body.map(|v| v.0[l]),
                };
                lane.to_nominal(&mut ln.core.nav);
                ln.core.mech.record(c, Vector3::new(dvel_ned[0].0[l], dvel_ned[1].0[l], dvel_ned[2].0[l]));
            } else {
                // Mechanizer::step does nothing at dt <= 0: the lane's state as it was
                st1.lat_rad.0[l] = st.lat_rad.0[l];
                st1.lon_rad.0[l] = st.lon_rad.0[l];
                st1.h_m.0[l] = st.h_m.0[l];
                for i in 0..3 {
                    st1.vel_ned_m_s[i].0[l] = st.vel_ned_m_s[i].0[l];
                }
                for i in 0..4 {
                    st1.q_ned_from_body[i].0[l] = st.q_ned_from_body[i].0[l];
                }
            }
            ln.core.t_s += c.dt_s;
        }
        // the specific force and rate of F: corrected increments over dt (lanes off: 0/0, masked)
        let f_b = inc.dvel_m_s.map(|v| v / dt);
        let w_b = inc.dtheta_rad.map(|v| v / dt);
        // the coast's extra process noise (0 in the other lanes: x + 0 = x)
        let gap_q = |q: f64| V(std::array::from_fn(|l| if coast[l] { q } else { 0.0 }));
        let inp = FqInput {
            nav: &st1,
            accel_in_body_m_s2: f_b,
            gyro_in_body_rad_s: w_b,
            dt,
            active: &active,
            k: &self.consts,
            gap_q_vel: [gap_q(GAP_Q_VEL_NED[0]), gap_q(GAP_Q_VEL_NED[1]), gap_q(GAP_Q_VEL_NED[2])],
            gap_q_heading: gap_q(GAP_Q_HEADING),
        };
        let (s1, c1) = fill_fq_lanes(&inp, &mut self.vdt, &mut self.kq, self.isa);
        for l in 0..L {
            if active[l] {
                self.lanes[l].lat_trig = [st1.lat_rad.0[l], s1.0[l], c1.0[l]];
            }
        }
        propagate_lanes(&mut self.p, &mut self.scratch, &self.vdt, &self.kq, self.isa);
        // one vector test of every diagonal first (its minimum ≥ 0, and Σ 0·d = 0, which NaN
        // and ±∞ break); the lane-by-lane reasons only when it fails
        let (mut min_d, mut zero) = ([f64::INFINITY; L], [0.0f64; L]);
        for i in 0..NS {
            let d = self.p.0[i][i];
            for l in 0..L {
                min_d[l] = if d[l] < min_d[l] { d[l] } else { min_d[l] };
                zero[l] += d[l] * 0.0;
            }
        }
        let all_ok = (0..L).all(|l| min_d[l] >= 0.0 && zero[l] == 0.0);
        for l in 0..L {
            if raw[l].is_none() {
                continue;
            }
            let core = &mut self.lanes[l].core;
            if all_ok {
                core.check_nav_finite();
            } else {
                let p = &self.p;
                core.check_propagation(|i| p.0[i][i][l]);
            }
        }
    }
}

/// Times `iters` propagations of one batch (random F, Q, P), with or without fused
/// multiply-adds: seconds, best of `rounds`. For the kernel's documentation and benchmarks.
#[doc(hidden)]
pub fn time_propagation<const L: usize>(fma: bool, iters: usize, rounds: usize) -> f64 {
    let pat = FPattern::new();
    let mut p = LaneCov::<L>::zeroed();
    let mut m = LaneCov::<L>::zeroed();
    for i in 0..NS {
        for l in 0..L {
            p.0[i][i][l] = 1.0;
        }
    }
    let mut vdt = Box::new([[0.0; L]; F_CAP]);
    for (e, v) in vdt.iter_mut().enumerate().take(pat.len) {
        *v = [1e-4 * ((e % 7) as f64 - 3.0); L];
    }
    let kq = LaneQ::<L>::ZERO;
    let isa = if !avx2_fma() {
        Isa::Portable
    } else if fma {
        Isa::Avx2Fma
    } else {
        Isa::Avx2
    };
    let mut best = f64::INFINITY;
    for _ in 0..rounds {
        let t = std::time::Instant::now();
        for _ in 0..iters {
            propagate_lanes(&mut p, &mut m, &vdt, &kq, isa);
            std::hint::black_box(&mut p);
        }
        best = best.min(t.elapsed().as_secs_f64());
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rot::quat_from_euler;

    /// The pattern holds every entry `system_matrix` pushes, once, row by row, and the
    /// kernel's constant tables are that pattern.
    #[test]
    fn pattern_is_the_structure_of_f() {
        let p = FPattern::new();
        assert_eq!(p.len, 90, "≈ 90 structural non-zeros");
        assert_eq!(p.len, PAT_COL.len());
        assert_eq!(p.col[..p.len].iter().map(|&c| c as usize).collect::<Vec<_>>(), PAT_COL.to_vec());
        assert_eq!(p.row_start.map(|r| r as usize), PAT_ROW_START);
        assert_eq!(p.slot, PAT_SLOT);
        assert!((0..NS).all(|i| PAT_ROW_START[i + 1] - PAT_ROW_START[i] <= 13), "row_block unrolls 13 slots");
        for i in 0..NS {
            for e in p.row_start[i] as usize..p.row_start[i + 1] as usize {
                assert_eq!(p.slot[i][p.col[e] as usize] as usize, e);
            }
        }
    }

    /// The batched propagation is bit-identical to `ekf::propagate_covariance` in every lane,
    /// with and without AVX2, and leaves masked lanes (F = 0, dt = 0) exactly as they were.
    fn propagation_matches_scalar<const L: usize>() {
        let noise = crate::params::ImuNoise::kf_gins_demo();
        let pat = FPattern::new();
        let mut cov = LaneCov::<L>::zeroed();
        let mut scratch = LaneCov::<L>::zeroed();
        let mut vdt = Box::new([[0.0; L]; F_CAP]);
        let mut kq = LaneQ::<L>::ZERO;
        let mut want = Vec::new();
        for l in 0..L {
            let x = l as f64;
            let nav = NavNominal {
                lat_rad: 0.53 + 0.01 * x,
                lon_rad: 2.0,
                h_m: 30.0 + x,
                vel_ned_m_s: Vector3::new(10.0 - x, -4.0, 0.2 * x),
                ned_from_body: quat_from_euler(&[0.05, -0.02 * x, 1.2 + x]),
            };
            let mut f = SparseF::default();
            let acc = Vector3::new(0.5, 0.3 * x, -9.8);
            system_matrix_into(&nav, &acc, &Vector3::new(0.01, -0.02, 0.1 * x), &noise, &mut f);
            let mut p = Cov::identity() * 1e-4;
            for i in 0..NS {
                for j in 0..NS {
                    if i != j {
                        p[(i, j)] = 1e-6 * ((i * 7 + j * 7 + l) % 11) as f64;
                    }
                }
            }
            cov.set(l, &p);
            let q = ekf::process_noise(&nav, &noise);
            let dt = if l % 3 == 2 { 0.0 } else { 0.005 + 0.001 * x };
            if dt > 0.0 {
                for e in 0..f.len {
                    vdt[pat.slot[f.row[e] as usize][f.col[e] as usize] as usize][l] = f.val[e] * dt;
                }
                let k = 0.5 * dt;
                for i in 0..3 {
                    for j in 0..3 {
                        kq.vel[i][j][l] = k * q.vel[(i, j)];
                        kq.att[i][j][l] = k * q.att[(i, j)];
                    }
                }
                for i in 0..12 {
                    kq.imu_diag[i][l] = k * q.imu_diag[i];
                }
                ekf::propagate_covariance(&mut p, &f, &q, dt);
            }
            want.push(p);
        }
        let isas: &[Isa] = if avx2_fma() { &[Isa::Portable, Isa::Avx2, Isa::Avx2Fma] } else { &[Isa::Portable] };
        for &isa in isas {
            let mut c = cov.clone();
            propagate_lanes(&mut c, &mut scratch, &vdt, &kq, isa);
            for l in 0..L {
                let got = c.get(l);
                for k in 0..NS * NS {
                    let (g, w) = (got.as_slice()[k], want[l].as_slice()[k]);
                    if isa == Isa::Avx2Fma {
                        // fused rounding: a few ulp of the largest term
                        assert!((g - w).abs() <= 1e-15 * w.abs().max(1e-4), "lane {l}, element {k}: {g:e} vs {w:e}");
                    } else {
                        assert_eq!(g.to_bits(), w.to_bits(), "lane {l}, element {k}, {isa:?}");
                    }
                }
            }
        }
    }

    fn system_matrix_into(nav: &NavNominal, a: &Vector3<f64>, w: &Vector3<f64>, n: &crate::ImuNoise, f: &mut SparseF) {
        ekf::system_matrix(nav, a, w, n, f)
    }

    #[test]
    fn propagation_matches_scalar_at_every_width() {
        propagation_matches_scalar::<1>();
        propagation_matches_scalar::<2>();
        propagation_matches_scalar::<4>();
        propagation_matches_scalar::<8>();
    }
}
