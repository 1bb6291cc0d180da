//! GPU-vs-CPU tests. Every test body runs once per backend and precision (see `gpu_tests!`):
//! the software adapter (lavapipe; CI installs it, and a missing adapter FAILS the test) and a
//! hardware GPU (ignored by default: `cargo test -p egi-host gpu -- --ignored` on a machine
//! with one). Sizes are small because lavapipe runs about 10 k filter-steps/s.

use egi_kernels::gpu_layout::{GpuImu, GpuNav, ToGpu};
use egi_kernels::mech::{Increment, Mechanizer, NavNominal};
use nalgebra::{UnitQuaternion, Vector3};

use egi_kernels::metrics::CandidateMetrics;
use egi_kernels::FilterParams;

use super::{AdapterPreference, GpuBatch, GpuContext, GpuOptions, Layout, LayoutPreference, Precision};
use egi_runner::run::{PreparedDrive, RunOptions};

/// Instantiate `body(pref, precision, layout)` for every backend/precision, in the
/// invocation-per-instance layout (`filter.wgsl`, `filter_f32.wgsl`).
macro_rules! gpu_tests {
    ($($name:ident => $body:path),* $(,)?) => {
        mod lavapipe_f64 {
            $(
                #[test]
                fn $name() {
                    $body(super::AdapterPreference::Software, super::Precision::F64, super::LayoutPreference::Invocation);
                }
            )*
        }
        mod lavapipe_f32 {
            $(
                #[test]
                fn $name() {
                    $body(super::AdapterPreference::Software, super::Precision::F32, super::LayoutPreference::Invocation);
                }
            )*
        }
        mod hardware_f64 {
            $(
                #[test]
                #[ignore = "needs a hardware GPU with SHADER_F64; run with --ignored there"]
                fn $name() {
                    $body(super::AdapterPreference::Hardware, super::Precision::F64, super::LayoutPreference::Invocation);
                }
            )*
        }
        mod hardware_f32 {
            $(
                #[test]
                #[ignore = "needs a hardware GPU; run with --ignored there"]
                fn $name() {
                    $body(super::AdapterPreference::Hardware, super::Precision::F32, super::LayoutPreference::Invocation);
                }
            )*
        }
    };
}

/// The same for the workgroup-per-instance layout (`filter_wg.wgsl`, f64 only).
macro_rules! gpu_tests_wg {
    ($($name:ident => $body:path),* $(,)?) => {
        mod lavapipe_f64_wg {
            $(
                #[test]
                fn $name() {
                    $body(super::AdapterPreference::Software, super::Precision::F64, super::LayoutPreference::Workgroup);
                }
            )*
        }
        mod hardware_f64_wg {
            $(
                #[test]
                #[ignore = "needs a hardware GPU with SHADER_F64; run with --ignored there"]
                fn $name() {
                    $body(super::AdapterPreference::Hardware, super::Precision::F64, super::LayoutPreference::Workgroup);
                }
            )*
        }
    };
}

pub(crate) fn open(pref: AdapterPreference, prec: Precision) -> GpuContext {
    match GpuContext::new(&GpuOptions { adapter: pref, precision: prec.into(), ..GpuOptions::default() }) {
        Ok(c) => {
            assert_eq!(c.precision, prec, "{}", c.reason);
            c
        }
        Err(e) => panic!("GPU test needs an adapter and none was found: {e}"),
    }
}

/// Batch options asking for `layout` (the rest default).
pub(crate) fn layout_opts(layout: LayoutPreference) -> GpuOptions {
    GpuOptions { layout, ..GpuOptions::default() }
}

/// The options of the `--ignored` hardware runs, from the test process's environment
/// (`EGI_GPU_ADAPTER=hardware` on a GPU machine; read here, in the test, not in the library).
fn env_opts() -> GpuOptions {
    GpuOptions::from_vars(|k| std::env::var(k).ok()).unwrap_or_else(|e| panic!("{e}"))
}

/// The agreement budgets of each precision (issue 6): final position GPU vs CPU, m.
pub(crate) fn pos_budget_m(prec: Precision) -> f64 {
    match prec {
        Precision::F64 => 1e-3,
        Precision::F32 => 1e-2,
    }
}

pub(crate) use egi_runner::synthetic::{random_params, SweepRng as Rng};

#[allow(clippy::needless_range_loop, clippy::neg_cmp_op_on_partial_ord)]
fn math_library_matches_libm(pref: AdapterPreference, prec: Precision, _layout: LayoutPreference) {
    if prec == Precision::F32 {
        return f32_math_library_and_df64_primitives_match_f64(pref);
    }
    let ctx = open(pref, prec);
    let mut rng = Rng::new(7);
    let mut xy = vec![];
    for _ in 0..4000 {
        xy.push((rng.uniform(-7.0, 7.0), rng.uniform(-3.0, 3.0)));
    }
    for _ in 0..1000 {
        // latitudes, small angles, tiny and large magnitudes
        xy.push((rng.uniform(-1.6, 1.6), rng.uniform(-1.1, 1.1)));
        xy.push((rng.uniform(-1e-3, 1e-3), rng.uniform(-1e-6, 1e-6)));
        xy.push((10f64.powf(rng.uniform(-12.0, 4.0)), -10f64.powf(rng.uniform(-12.0, 4.0))));
    }
    xy.extend([
        (0.0, 0.0),
        (1.0, 0.0),
        (-1.0, 0.0),
        (0.0, -1.0),
        (1e-300, 1.0),
        (1e300, -2.0),
        (std::f64::consts::FRAC_PI_4, 1.0),
    ]);
    let gpu = super::math::eval_math(&ctx, &xy).unwrap();
    let mut worst = [(0.0f64, 0usize); 8];
    for (k, (&(x, y), g)) in xy.iter().zip(&gpu).enumerate() {
        let cpu = [
            x.sin(),
            x.cos(),
            x.tan(),
            x.atan(),
            y.atan2(x),
            y.clamp(-1.0, 1.0).asin(),
            x.abs().ln(),
            egi_kernels::rot::wrap_pi(x),
        ];
        for f in 0..8 {
            if (f < 3 || f == 7) && x.abs() > 1e5 {
                continue; // sin/cos/tan/wrap_pi are specified for |x| < 1.6e6 only; 1e300 is out of range
            }
            if f == 6 && x == 0.0 {
                continue;
            }
            // error relative to max(|value|, 1e-300) for ln/tan/atan, absolute (rad or unit) otherwise,
            // except for tiny results where relative error is what matters
            let scale = match f {
                2 | 6 => cpu[f].abs().max(1e-300),
                // wrapping is exact only to the ulp of the argument
                7 => x.abs().max(1.0),
                _ => cpu[f].abs().clamp(1e-300, 1.0),
            };
            let err = (g[f] - cpu[f]).abs() / scale;
            if !(err <= worst[f].0) {
                worst[f] = (if err.is_nan() { f64::INFINITY } else { err }, k);
            }
        }
    }
    let tol = [3.5e-16, 3.5e-16, 1e-15, 6e-16, 6e-16, 7e-16, 4e-16, 1e-15];
    for f in 0..8 {
        let (e, k) = worst[f];
        eprintln!("{:<16} worst relative error {:.2e} at input {} {:?}", super::math::MATH_OUTPUTS[f], e, k, xy[k]);
    }
    for f in 0..8 {
        let (e, k) = worst[f];
        let (x, y) = xy[k];
        assert!(
            e <= tol[f],
            "{}: error {e:.3e} > {:.1e} at input {k} (x = {x:e}, y = {y:e}): GPU {:e}, CPU reference differs",
            super::math::MATH_OUTPUTS[f],
            tol[f],
            gpu[k][f]
        );
    }
}

/// A synthetic drive of increments: rates and specific forces varying smoothly per axis.
pub(crate) fn wobbly_increments(n: usize, dt: f64, seed: u64) -> Vec<GpuImu> {
    let mut rng = Rng::new(seed);
    let ph: Vec<f64> = (0..6).map(|_| rng.uniform(0.0, std::f64::consts::TAU)).collect();
    let fr: Vec<f64> = (0..6).map(|_| rng.uniform(0.05, 1.5)).collect();
    (0..n)
        .map(|i| {
            let t = i as f64 * dt;
            let w = |k: usize, a: f64| a * (2.0 * std::f64::consts::PI * fr[k] * t + ph[k]).sin();
            GpuImu {
                t_s: 1000.0 + t,
                dtheta_rad: [w(0, 0.05) * dt, w(1, 0.05) * dt, (0.02 + w(2, 0.2)) * dt],
                dvel_m_s: [(0.3 + w(3, 1.0)) * dt, w(4, 0.5) * dt, (-9.79 + w(5, 0.3)) * dt],
                _pad0: 0.0,
            }
        })
        .collect()
}

fn nav_of(g: &GpuNav) -> NavNominal {
    let q = nalgebra::Quaternion::new(
        g.q_ned_from_body[0],
        g.q_ned_from_body[1],
        g.q_ned_from_body[2],
        g.q_ned_from_body[3],
    );
    NavNominal {
        lat_rad: g.lat_rad,
        lon_rad: g.lon_rad,
        h_m: g.h_m,
        vel_ned_m_s: Vector3::from(g.vel_ned_m_s),
        ned_from_body: UnitQuaternion::new_unchecked(q),
    }
}

fn mechanization_matches_mechanizer_step(pref: AdapterPreference, prec: Precision, _layout: LayoutPreference) {
    let ctx = open(pref, prec);
    let mech = super::mech::GpuMechanizer::new(&ctx).unwrap();
    let n_inst = 24;
    let n_samples = 6000; // 30 s at 200 Hz
    let imu = wobbly_increments(n_samples, 0.005, 3);
    let mut rng = Rng::new(11);
    let navs: Vec<GpuNav> = (0..n_inst)
        .map(|_| {
            let rpy = [rng.uniform(-0.1, 0.1), rng.uniform(-0.1, 0.1), rng.uniform(-3.1, 3.1)];
            NavNominal {
                lat_rad: rng.uniform(-1.3, 1.3),
                lon_rad: rng.uniform(-3.0, 3.0),
                h_m: rng.uniform(-50.0, 3000.0),
                vel_ned_m_s: Vector3::new(rng.uniform(-30.0, 30.0), rng.uniform(-30.0, 30.0), rng.uniform(-1.0, 1.0)),
                ned_from_body: egi_kernels::rot::quat_from_euler(&rpy),
            }
            .to_gpu()
        })
        .collect();
    // 400 steps per dispatch: far below lavapipe's 65,535 loop iterations per invocation
    let gpu = mech.run(&ctx, &navs, &imu, 400).unwrap();
    let mut worst_pos = 0.0f64;
    let mut worst_att = 0.0f64;
    for k in 0..n_inst {
        let mut nav = nav_of(&navs[k]);
        let mut m = Mechanizer::new();
        for i in 1..n_samples {
            let inc = Increment {
                dtheta_rad: Vector3::from(imu[i].dtheta_rad),
                dvel_m_s: Vector3::from(imu[i].dvel_m_s),
                dt_s: imu[i].t_s - imu[i - 1].t_s,
            };
            m.step(&mut nav, &inc);
        }
        let g = nav_of(&gpu[k]);
        let d = egi_kernels::earth::ned_offset_m(nav.lat_rad, nav.lon_rad, nav.h_m, g.lat_rad, g.lon_rad, g.h_m).norm();
        let att_deg = nav.ned_from_body.angle_to(&g.ned_from_body).to_degrees();
        let dv = (nav.vel_ned_m_s - g.vel_ned_m_s).norm();
        // f64: to rounding; f32/df64: the 1 cm position budget, and 1 mm/s, 1e-5°
        let (tol_pos, tol_att, tol_vel) = match prec {
            Precision::F64 => (1e-3, 1e-6, 1e-6),
            Precision::F32 => (1e-2, 1e-5, 1e-3),
        };
        assert!(d <= tol_pos, "instance {k}: GPU and CPU positions differ by {d:e} m (CPU {nav:?}, GPU {g:?})");
        assert!(
            att_deg <= tol_att,
            "instance {k}: attitude differs by {att_deg:e} deg (CPU {:?}, GPU {:?})",
            nav.ned_from_body,
            g.ned_from_body
        );
        assert!(
            dv <= tol_vel,
            "instance {k}: velocity differs by {dv:e} m/s (CPU {:?}, GPU {:?})",
            nav.vel_ned_m_s,
            g.vel_ned_m_s
        );
        worst_pos = worst_pos.max(d);
        worst_att = worst_att.max(att_deg);
    }
    eprintln!("mechanization ({prec:?}), {n_inst} instances × {n_samples} steps: worst position {worst_pos:.3e} m, attitude {worst_att:.3e} deg");
}

/// Rotation angle between two unit quaternions, accurate for tiny angles (2·atan2(|v|, |w|)
/// of a⁻¹b, not 2·acos(w), whose f64 resolution is 1.5e-8 rad).
fn small_angle_rad(a: &UnitQuaternion<f64>, b: &UnitQuaternion<f64>) -> f64 {
    let r = a.inverse() * b;
    let q = r.quaternion();
    2.0 * q.imag().norm().atan2(q.w.abs())
}

/// The gyro bias of issue 6: 0.005 °/h is 1.2e-10 rad per 200 Hz increment. A 10-minute
/// constant-rate drive (0.2 rad/s yaw rate, so each increment is 1e-3 rad and its f32 ulp
/// 1.2e-10 rad: an f32 increment or quaternion would lose the bias) is mechanized with and
/// without the bias on every axis; the attitude drift the bias causes on the GPU must equal
/// the CPU f64 reference's within 1 %, and the biased GPU attitude must lie within 1 % of that
/// drift from the CPU's.
fn gyro_bias_drift_matches_cpu(pref: AdapterPreference, prec: Precision, _layout: LayoutPreference) {
    let ctx = open(pref, prec);
    let mech = super::mech::GpuMechanizer::new(&ctx).unwrap();
    let dt = 0.005;
    let n_samples = 120_001; // 600 s
    let bias_rad_s = 0.005f64.to_radians() / 3600.0;
    let rate = [1.3e-5, -2.1e-5, 0.2]; // rad/s, body axes
    let drive = |b: f64| -> Vec<GpuImu> {
        (0..n_samples)
            .map(|i| GpuImu {
                t_s: 5000.0 + i as f64 * dt,
                dtheta_rad: [(rate[0] + b) * dt, (rate[1] - b) * dt, (rate[2] + b) * dt],
                dvel_m_s: [0.0, 0.0, -9.806 * dt],
                _pad0: 0.0,
            })
            .collect()
    };
    let start = NavNominal {
        lat_rad: 0.7,
        lon_rad: 2.0,
        h_m: 50.0,
        vel_ned_m_s: Vector3::zeros(),
        ned_from_body: egi_kernels::rot::quat_from_euler(&[0.01, -0.02, 1.0]),
    };
    let navs = vec![start.to_gpu(); 2];
    let cpu_run = |imu: &[GpuImu]| -> NavNominal {
        let mut nav = start;
        let mut m = Mechanizer::new();
        for i in 1..imu.len() {
            let inc = Increment {
                dtheta_rad: Vector3::from(imu[i].dtheta_rad),
                dvel_m_s: Vector3::from(imu[i].dvel_m_s),
                dt_s: imu[i].t_s - imu[i - 1].t_s,
            };
            m.step(&mut nav, &inc);
        }
        nav
    };
    let (plain, biased) = (drive(0.0), drive(bias_rad_s));
    let g0 = nav_of(&mech.run(&ctx, &navs, &plain, 400).unwrap()[0]);
    let g1 = nav_of(&mech.run(&ctx, &navs, &biased, 400).unwrap()[0]);
    let (c0, c1) = (cpu_run(&plain), cpu_run(&biased));
    let drift_cpu = small_angle_rad(&c0.ned_from_body, &c1.ned_from_body);
    let drift_gpu = small_angle_rad(&g0.ned_from_body, &g1.ned_from_body);
    let off = small_angle_rad(&c1.ned_from_body, &g1.ned_from_body);
    let expected = bias_rad_s * 3f64.sqrt() * (n_samples - 1) as f64 * dt;
    eprintln!(
        "gyro bias 0.005 °/h ({prec:?}): drift over 600 s CPU {drift_cpu:.6e} rad, GPU {drift_gpu:.6e} rad (|b|·t = {expected:.3e}); \
         relative difference {:.2e}; biased attitude GPU vs CPU {off:.3e} rad",
        (drift_gpu - drift_cpu).abs() / drift_cpu
    );
    assert!(drift_cpu > 0.5 * expected, "the CPU reference must show the drift: {drift_cpu:e} vs {expected:e}");
    assert!(
        (drift_gpu - drift_cpu).abs() <= 0.01 * drift_cpu,
        "bias drift GPU {drift_gpu:e} rad vs CPU {drift_cpu:e} rad"
    );
    assert!(off <= 0.01 * drift_cpu, "biased attitude: GPU and CPU differ by {off:e} rad (drift {drift_cpu:e} rad)");
}

/// The f32 instance of `math_library_matches_libm`: the df64 error-free transforms and
/// arithmetic (two_sum and two_prod must be exact on this adapter: no reassociation, a true
/// fma), and the f32 math library, against Rust f64.
#[allow(clippy::needless_range_loop, clippy::neg_cmp_op_on_partial_ord)]
fn f32_math_library_and_df64_primitives_match_f64(pref: AdapterPreference) {
    let ctx = open(pref, Precision::F32);
    let mut rng = Rng::new(71);
    let sp = egi_kernels::gpu_layout::split_df;
    let mut xs: Vec<(f64, f64)> = vec![];
    for _ in 0..3000 {
        xs.push((rng.uniform(-7.0, 7.0), rng.uniform(-3.0, 3.0)));
    }
    for _ in 0..1000 {
        xs.push((rng.uniform(-1.6, 1.6), rng.uniform(-1.1, 1.1)));
        xs.push((rng.uniform(-1e-3, 1e-3) + 1.0, rng.uniform(-1e-6, 1e-6)));
        xs.push((10f64.powf(rng.uniform(-6.0, 4.0)), -10f64.powf(rng.uniform(-6.0, 4.0))));
        // cancellation: b ≈ −a
        let a = rng.uniform(-100.0, 100.0);
        xs.push((a, -a * (1.0 + rng.uniform(-1e-9, 1e-9))));
    }
    let ab: Vec<[f32; 4]> = xs
        .iter()
        .map(|&(a, b)| {
            let (x, y) = (sp(a), sp(b));
            [x[0], x[1], y[0], y[1]]
        })
        .collect();
    let gpu = super::math::eval_math_f32(&ctx, &ab).unwrap();
    let jd = |h: f32, l: f32| h as f64 + l as f64;
    let mut worst = [(0.0f64, 0usize); 12];
    for (k, (v, g)) in ab.iter().zip(&gpu).enumerate() {
        let a = jd(v[0], v[1]);
        let b = jd(v[2], v[3]);
        let (ah, bh) = (v[0] as f64, v[2] as f64);
        // error-free transforms: exact
        assert_eq!(jd(g[0], g[1]), ah + bh, "two_sum({ah:e}, {bh:e}) = {} + {} at input {k}", g[0], g[1]);
        assert_eq!(jd(g[2], g[3]), ah * bh, "two_prod({ah:e}, {bh:e}) = {} + {} at input {k}", g[2], g[3]);
        // df64 arithmetic: relative error (vs the f64 result of the df64 inputs) in units of 2⁻⁴⁸
        let rel = |got: f64, want: f64, scale: f64| (got - want).abs() / scale.max(1e-300);
        let errs = [
            rel(jd(g[4], g[5]), a + b, a.abs().max(b.abs())),
            rel(jd(g[6], g[7]), a * b, (a * b).abs()),
            rel(jd(g[8], g[9]), a / b, (a / b).abs()),
            rel(jd(g[10], g[11]), a.abs().sqrt(), a.abs().sqrt()),
        ];
        let (x, y) = (v[0], v[2]);
        let (xf, yf) = (x as f64, y as f64);
        let cpu = [xf.sin(), xf.cos(), xf.tan(), xf.atan(), yf.atan2(xf), yf.clamp(-1.0, 1.0).asin()];
        for f in 0..4 {
            if !(errs[f] <= worst[f].0) {
                worst[f] = (if errs[f].is_nan() { f64::INFINITY } else { errs[f] }, k);
            }
        }
        // f32 functions: absolute error for sin/cos/atan/atan2/asin (rad or unit), relative
        // for tan and ln
        let mut fe = vec![];
        for (f, c) in cpu.iter().enumerate() {
            let gv = g[12 + f] as f64;
            let e = if f == 2 { (gv - c).abs() / c.abs().max(1e-30) } else { (gv - c).abs() };
            fe.push(e);
        }
        if x != 0.0 {
            let c = xf.abs().ln();
            fe.push((g[18] as f64 - c).abs() / c.abs().max(1.0));
        } else {
            fe.push(0.0);
        }
        // wrapping is exact only to the ulp of the argument (and of 2π in f32)
        fe.push((g[19] as f64 - egi_kernels::rot::wrap_pi(xf)).abs() / xf.abs().max(1.0));
        for (i, e) in fe.iter().enumerate() {
            // sin/cos/tan/wrap_pi are specified for |x| < 400 only (range reduction)
            if xf.abs() > 50.0 && (i <= 2 || i == 7) {
                continue;
            }
            if !(*e <= worst[4 + i].0) {
                worst[4 + i] = (if e.is_nan() { f64::INFINITY } else { *e }, k);
            }
        }
    }
    let names = [
        "df_add",
        "df_mul",
        "df_div",
        "df_sqrt",
        "sin_d",
        "cos_d",
        "tan_d",
        "atan_d",
        "atan2_d",
        "asin_d",
        "ln_d",
        "wrap_pi_d",
    ];
    // df64: ≤ 2⁻⁴⁶ relative (a few units of its 2⁻⁴⁸ precision); f32 functions: ≤ 2 ulp of 1
    // (2.4e-7) absolute, tan and ln ≤ 4 ulp relative, wrap_pi ≤ 2 ulp of max(|x|, 1)
    let tol = [1.5e-14, 1.5e-14, 1.5e-14, 1.5e-14, 2.4e-7, 2.4e-7, 4.8e-7, 2.4e-7, 4.8e-7, 4.8e-7, 4.8e-7, 2.4e-7];
    for f in 0..12 {
        let (e, k) = worst[f];
        eprintln!("{:<9} worst error {:.2e} at input {k} {:?}", names[f], e, xs[k]);
    }
    for f in 0..12 {
        let (e, k) = worst[f];
        assert!(e <= tol[f], "{}: error {e:.3e} > {:.1e} at input {k} {:?}: GPU {:?}", names[f], tol[f], xs[k], gpu[k]);
    }
}

fn rel_ok(a: f64, b: f64, rel: f64, abs: f64) -> bool {
    (a - b).abs() <= rel * a.abs().max(b.abs()) + abs || (a.is_nan() && b.is_nan())
}

/// Compare GPU and CPU metrics of one instance; panics naming the instance and both values.
/// Per-sample absolute floors of the 1 % metric comparison, (rad, m or m/s): far below the
/// quantities' meaningful resolution, and above each precision's rounding (a signed error sum
/// can be near zero, where 1 % of it is below any arithmetic's resolution). f64: 1e-9 rad,
/// 1e-5 m. f32: 1e-6 rad (0.2″), 1e-4 m (1 % of its 1 cm position budget).
pub(crate) fn metric_floors(prec: Precision) -> (f64, f64) {
    match prec {
        Precision::F64 => (1e-9, 1e-5),
        Precision::F32 => (1e-6, 1e-4),
    }
}

/// EGI_GPU_TEST_DUMP=1: one line of relative GPU-vs-CPU differences per instance, printed for
/// every instance before any assertion (diagnostics).
/// Every error-sum metric of a GPU and a CPU result, named (the decimation's, the outage
/// drift, the GNSS epochs').
pub(crate) fn error_sum_pairs<'a>(
    g: &'a CandidateMetrics,
    c: &'a CandidateMetrics,
) -> [(&'static str, &'a egi_kernels::metrics::ErrorSums, &'a egi_kernels::metrics::ErrorSums); 23] {
    [
        ("pos_2d_m", &g.pos_2d_m, &c.pos_2d_m),
        ("pos_3d_m", &g.pos_3d_m, &c.pos_3d_m),
        ("vel_2d_m_s", &g.vel_2d_m_s, &c.vel_2d_m_s),
        ("vel_3d_m_s", &g.vel_3d_m_s, &c.vel_3d_m_s),
        ("roll_rad", &g.roll_rad, &c.roll_rad),
        ("pitch_rad", &g.pitch_rad, &c.pitch_rad),
        ("heading_rad", &g.heading_rad, &c.heading_rad),
        ("outage_drift_2d_m", &g.outage_drift_2d_m, &c.outage_drift_2d_m),
        ("outage_max_2d_m", &g.outage_max_2d_m, &c.outage_max_2d_m),
        ("at_gnss.pos_2d_m", &g.at_gnss.pos_2d_m, &c.at_gnss.pos_2d_m),
        ("at_gnss.pos_3d_m", &g.at_gnss.pos_3d_m, &c.at_gnss.pos_3d_m),
        ("at_gnss.vel_2d_m_s", &g.at_gnss.vel_2d_m_s, &c.at_gnss.vel_2d_m_s),
        ("at_gnss.vel_3d_m_s", &g.at_gnss.vel_3d_m_s, &c.at_gnss.vel_3d_m_s),
        ("at_gnss.roll_rad", &g.at_gnss.roll_rad, &c.at_gnss.roll_rad),
        ("at_gnss.pitch_rad", &g.at_gnss.pitch_rad, &c.at_gnss.pitch_rad),
        ("at_gnss.heading_rad", &g.at_gnss.heading_rad, &c.at_gnss.heading_rad),
        ("held_out.pos_2d_m", &g.held_out.pos_2d_m, &c.held_out.pos_2d_m),
        ("held_out.pos_3d_m", &g.held_out.pos_3d_m, &c.held_out.pos_3d_m),
        ("held_out.vel_2d_m_s", &g.held_out.vel_2d_m_s, &c.held_out.vel_2d_m_s),
        ("held_out.vel_3d_m_s", &g.held_out.vel_3d_m_s, &c.held_out.vel_3d_m_s),
        ("held_out.roll_rad", &g.held_out.roll_rad, &c.held_out.roll_rad),
        ("held_out.pitch_rad", &g.held_out.pitch_rad, &c.held_out.pitch_rad),
        ("held_out.heading_rad", &g.held_out.heading_rad, &c.held_out.heading_rad),
    ]
}

pub(crate) fn dump_metrics(k: usize, g: &CandidateMetrics, c: &CandidateMetrics) {
    let gn = g.final_nav.expect("GPU final nav");
    let cn = c.final_nav.expect("CPU final nav");
    let d = egi_kernels::earth::ned_offset_m(cn.lat_rad, cn.lon_rad, cn.h_m, gn.lat_rad, gn.lon_rad, gn.h_m).norm();
    let es = error_sum_pairs(g, c);
    let r = |a: f64, b: f64| (a - b).abs() / a.abs().max(b.abs()).max(1e-300);
    let mut line = format!("inst {k}: dpos {d:.2e}");
    for (name, a, b) in &es {
        line += &format!(
            " {name} n{}/{} ss {:.1e} mx {:.1e} s {:.1e};",
            a.count,
            b.count,
            r(a.sum_sq, b.sum_sq),
            r(a.max_abs, b.max_abs),
            r(a.sum, b.sum)
        );
    }
    for (name, a, b) in
        [("gnss", &g.gnss, &c.gnss), ("zupt", &g.zupt, &c.zupt), ("nhc", &g.nhc, &c.nhc), ("zihr", &g.zihr, &c.zihr)]
    {
        line += &format!(
            " {name} {}/{} rej {}/{} dw {}/{} wb {}/{} nis {:.1e} nll {:.1e};",
            a.count,
            b.count,
            a.rejected,
            b.rejected,
            a.downweighted,
            b.downweighted,
            a.way_back,
            b.way_back,
            r(a.nis_sum, b.nis_sum),
            r(a.nll_sum, b.nll_sum)
        );
    }
    eprintln!("{line}");
}

pub(crate) fn assert_metrics_agree(
    k: usize,
    g: &CandidateMetrics,
    c: &CandidateMetrics,
    pos_tol_m: f64,
    prec: Precision,
) -> f64 {
    let (floor_rad, floor_m) = metric_floors(prec);
    let gn = g.final_nav.expect("GPU final nav");
    let cn = c.final_nav.expect("CPU final nav");
    let d = egi_kernels::earth::ned_offset_m(cn.lat_rad, cn.lon_rad, cn.h_m, gn.lat_rad, gn.lon_rad, gn.h_m).norm();
    assert!(d <= pos_tol_m, "instance {k}: final positions differ by {d:e} m\n GPU {gn:?}\n CPU {cn:?}");
    assert_eq!(g.steps, c.steps, "instance {k}: steps GPU {} CPU {}", g.steps, c.steps);
    assert_eq!(
        g.diverged.map(|x| x.reason),
        c.diverged.map(|x| x.reason),
        "instance {k}: divergence GPU {:?} CPU {:?}",
        g.diverged,
        c.diverged
    );
    for (name, a, b) in error_sum_pairs(g, c) {
        assert_eq!(a.count, b.count, "instance {k}: {name}.count GPU {} CPU {}", a.count, b.count);
        // 1 % relative; the absolute floors are far below the quantities' meaningful resolution
        let floor = if name.ends_with("rad") { floor_rad } else { floor_m };
        assert!(
            rel_ok(a.sum_sq, b.sum_sq, 0.01, floor * floor * a.count as f64),
            "instance {k}: {name}.sum_sq GPU {:e} CPU {:e}",
            a.sum_sq,
            b.sum_sq
        );
        assert!(
            rel_ok(a.max_abs, b.max_abs, 0.01, floor),
            "instance {k}: {name}.max_abs GPU {:e} CPU {:e}",
            a.max_abs,
            b.max_abs
        );
        // a signed sum can cancel far below its terms: 1 % of it, or 1 % of Σ|e|'s bound
        // √(n·Σe²) (the mean within 1 % of the RMS)
        let scale = (a.count as f64 * a.sum_sq.max(b.sum_sq)).sqrt();
        assert!(
            rel_ok(a.sum, b.sum, 0.01, floor * a.count as f64 + 0.01 * scale),
            "instance {k}: {name}.sum GPU {:e} CPU {:e}",
            a.sum,
            b.sum
        );
    }
    // the outage windows' spread (the outage objectives' standard errors)
    let (a, b) = (&g.outage_spread, &c.outage_spread);
    assert_eq!(a.count, b.count, "instance {k}: outage_spread.count");
    let f4 = floor_m.powi(4) * a.count as f64;
    assert!(
        rel_ok(a.max_pow4, b.max_pow4, 0.04, f4) && rel_ok(a.end_pow4, b.end_pow4, 0.04, f4),
        "instance {k}: outage_spread GPU {a:?} CPU {b:?}"
    );
    // the time blocks' spread (the truth objectives' standard errors): same blocks, sums to 1 %
    for (p, (a, b)) in g.block_spread.iter().zip(&c.block_spread).enumerate() {
        assert_eq!(a.blocks, b.blocks, "instance {k}: block_spread[{p}].blocks GPU {} CPU {}", a.blocks, b.blocks);
        assert_eq!(a.sum_n2, b.sum_n2, "instance {k}: block_spread[{p}].sum_n2");
        for j in 0..7 {
            // a squared error's floor (ERRS_ORDER: the attitude errors from index 4 on)
            let f = if j >= 4 { floor_rad * floor_rad } else { floor_m * floor_m };
            assert!(
                rel_ok(a.sum_sn[j], b.sum_sn[j], 0.01, f * a.sum_n2)
                    && rel_ok(a.sum_s2[j], b.sum_s2[j], 0.02, f * f * a.sum_n2),
                "instance {k}: block_spread[{p}] quantity {j}: GPU {a:?} CPU {b:?}"
            );
        }
    }
    for (name, a, b) in
        [("gnss", &g.gnss, &c.gnss), ("zupt", &g.zupt, &c.zupt), ("nhc", &g.nhc, &c.nhc), ("zihr", &g.zihr, &c.zihr)]
    {
        assert_eq!(
            (a.count, a.rejected, a.downweighted, a.way_back, a.fault_track, a.dim),
            (b.count, b.rejected, b.downweighted, b.way_back, b.fault_track, b.dim),
            "instance {k}: {name} (count, rejected, down-weighted, way back, fault track, dim) GPU {:?} CPU {:?}",
            (a.count, a.rejected, a.downweighted, a.way_back, a.fault_track, a.dim),
            (b.count, b.rejected, b.downweighted, b.way_back, b.fault_track, b.dim)
        );
        assert!(
            rel_ok(a.nis_sum, b.nis_sum, 0.01, 1e-9),
            "instance {k}: {name}.nis_sum GPU {:e} CPU {:e}",
            a.nis_sum,
            b.nis_sum
        );
        assert!(
            rel_ok(a.nll_sum, b.nll_sum, 0.01, 1e-6 * (a.count as f64)),
            "instance {k}: {name}.nll_sum GPU {:e} CPU {:e}",
            a.nll_sum,
            b.nll_sum
        );
    }
    d
}

/// The largest relative GPU-vs-CPU difference over every metric of one instance (error sums,
/// squares and maxima, NIS and NLL sums), skipping values below the comparison's floors.
pub(crate) fn max_metric_rel_diff(g: &CandidateMetrics, c: &CandidateMetrics, prec: Precision) -> f64 {
    let (fr, fm) = metric_floors(prec);
    let mut worst = 0.0f64;
    let mut upd = |a: f64, b: f64, floor: f64| {
        let m = a.abs().max(b.abs());
        if m > floor {
            worst = worst.max((a - b).abs() / m);
        }
    };
    for (name, a, b) in error_sum_pairs(g, c) {
        let f = if name.ends_with("rad") { fr } else { fm };
        let n = a.count as f64;
        upd(a.sum_sq, b.sum_sq, f * f * n);
        upd(a.sum, b.sum, f * n);
        upd(a.max_abs, b.max_abs, f);
    }
    for (a, b) in [(&g.gnss, &c.gnss), (&g.zupt, &c.zupt), (&g.nhc, &c.nhc), (&g.zihr, &c.zihr)] {
        upd(a.nis_sum, b.nis_sum, 1e-9);
        upd(a.nll_sum, b.nll_sum, 1e-6 * a.count as f64);
    }
    worst
}

pub(crate) fn cpu_reference(drive: &PreparedDrive, params: &[FilterParams], run: &RunOptions) -> Vec<CandidateMetrics> {
    use rayon::prelude::*;
    params.par_iter().map(|p| egi_runner::run::run_instance(drive, p, run, &mut |_| {})).collect()
}

/// Agreement (issue 6), CI size on lavapipe: 24 random parameter sets × 90 s of 200 Hz data
/// (18,000 steps each) with an artificial outage; the full-size check (256 × 10 min) is
/// `gpu_filter_agreement_full_256x10min`, ignored by default.
fn filter_agrees_with_cpu(pref: AdapterPreference, prec: Precision, layout: LayoutPreference) {
    agreement(pref, prec, layout, wg_size(layout, 24, 8), 90.0, pos_budget_m(prec));
}

/// The same with recorded-data defects: stamp jitter of ±0.3 ms, a duplicated sample and a
/// backward stamp (skipped by the filter), so GNSS epochs split increments at every τ, and
/// three dropped samples of a one-sample-interval source, filled in (`FilterCore::dropped_fill`,
/// mirrored in `push_imu`).
fn filter_agrees_with_cpu_on_jittered_stamps(pref: AdapterPreference, prec: Precision, layout: LayoutPreference) {
    let drive = egi_runner::synthetic::with_recorded_defects(egi_runner::synthetic::synthetic_drive(60.0, 6));
    let cpu = agreement_on(pref, prec, layout, drive, 12, pos_budget_m(prec));
    for (k, m) in cpu.iter().enumerate() {
        if m.diverged.is_none() {
            assert_eq!(m.gaps.filled_samples, 3, "instance {k}: the CPU must fill in the three dropped samples");
        }
    }
    assert!(cpu.iter().map(|m| m.gnss.rejected).sum::<u64>() > 0, "the outliers must trip the gate of some instance");
    let judged = |f: fn(&CandidateMetrics) -> u64| cpu.iter().map(f).sum::<u64>();
    assert!(
        judged(|m| m.gnss.downweighted) > 0 && judged(|m| m.gnss.way_back) > 0,
        "the GNSS judgment must down-weight some fixes ({}) and take some on its way back ({})",
        judged(|m| m.gnss.downweighted),
        judged(|m| m.gnss.way_back)
    );
    assert!(judged(|m| m.gnss.fault_track) > 0, "the wrong RTK fix must put some instance on the fault track");
}

/// The fixes' Gauss-Markov error (`state::MP`; `UpdateParams::gnss_multipath_std_scale` = 2,
/// `gnss_multipath_tau_s` = 20 s on every instance; `FilterCore::multipath_to`, mirrored by
/// `mp_gm_step` of filter.wgsl) on the jittered drive of recorded defects, whose fixes change
/// solution type (RTK float at fixes 10-21, so the error starts afresh at 10 and at 22) and
/// trip the judgment (outliers, the wrong RTK fix) into down-weighting and the bounded way
/// back; half the instances on the IGG-III judgment with a way back after one exclusion and no
/// fault track, two thirds with the way back bounded (`gnss_robust_way_back_bounded`). GPU and CPU agree within the precision's budgets, the CPU takes fixes on the
/// way back, and the MP block is carried: its final variances (GPU covariance read back) are
/// non-zero and within 1 % (f32: 2 %) of the CPU's, the estimate m̂ within 1e-4 m (f32: 1e-3 m)
/// and, in some instance, more than 1 cm off zero (a kernel that ignored the model would
/// leave the block and m̂ at zero).
fn filter_agrees_with_cpu_with_the_fixes_gauss_markov_error(
    pref: AdapterPreference,
    prec: Precision,
    layout: LayoutPreference,
) {
    use egi_kernels::gpu_layout::packed_index;
    use egi_kernels::state::MP;
    let drive = egi_runner::synthetic::with_recorded_defects(egi_runner::synthetic::synthetic_drive(60.0, 6));
    let n = wg_size(layout, 12, 6);
    let mut rng = Rng::new(43);
    let mut params: Vec<FilterParams> = (0..n).map(|_| random_params(&mut rng)).collect();
    for (k, p) in params.iter_mut().enumerate() {
        let u = &mut p.updates;
        u.gnss_multipath_std_scale = 2.0;
        u.gnss_multipath_tau_s = 20.0;
        if k % 2 == 0 {
            u.gnss_gate_chi2 = 0.0;
            u.gnss_robust_k0_chi2 = 6.0;
            u.gnss_robust_k1_chi2 = 30.0;
            u.gnss_robust_way_back_n = 1;
            u.gnss_fault_step_chi2 = 0.0;
        }
        // the way back bounded (as the navigation-grade data-sheet config has it) on all but
        // every third instance
        u.gnss_robust_way_back_bounded = k % 3 != 2;
    }
    let run = RunOptions { truth_blocks: drive.truth_blocks(6), ..RunOptions::default() };
    let mut batch = GpuBatch::new(open(pref, prec), &layout_opts(layout)).unwrap();
    let id = batch.add_drive(drive.clone()).unwrap();
    let gpu = batch.evaluate(id, &params, &run).unwrap();
    let gpu_cov = batch.read_covariances(n).unwrap();
    let gpu_st = batch.read_states(n).unwrap();
    // the CPU reference, with its final covariance and m̂ (after the last used step)
    let cpu: Vec<(CandidateMetrics, [f64; 3], [f64; 3])> = {
        use rayon::prelude::*;
        params
            .par_iter()
            .map(|p| {
                let (mut var, mut m) = ([0.0; 3], [0.0; 3]);
                let metrics = egi_runner::run::run_instance(&drive, p, &run, &mut |f| {
                    let c = f.covariance();
                    var = [0, 1, 2].map(|i| c[(MP + i, MP + i)]);
                    m = f.core().multipath_m().into();
                });
                (metrics, var, m)
            })
            .collect()
    };
    if std::env::var_os("EGI_GPU_TEST_DUMP").is_some() {
        for k in 0..n {
            dump_metrics(k, &gpu[k], &cpu[k].0);
        }
    }
    let (var_rel, m_tol) = match prec {
        Precision::F64 => (0.01, 1e-4),
        Precision::F32 => (0.02, 1e-3),
    };
    let (mut worst, mut worst_rel, mut ran, mut m_max) = (0.0f64, 0.0f64, 0, 0.0f64);
    let (mut var_diff, mut m_diff) = (0.0f64, 0.0f64);
    for k in 0..n {
        let (c, cpu_var, cpu_m) = &cpu[k];
        worst = worst.max(assert_metrics_agree(k, &gpu[k], c, pos_budget_m(prec), prec));
        worst_rel = worst_rel.max(max_metric_rel_diff(&gpu[k], c, prec));
        if c.diverged.is_some() {
            continue;
        }
        ran += 1;
        let p = gpu_cov[k].as_flattened();
        let g_var = [0, 1, 2].map(|i| p[packed_index(MP + i, MP + i)]);
        assert!(g_var[0] > 0.0 && g_var[1] > 0.0, "instance {k}: the GPU's MP block is zero: {g_var:?}");
        assert_eq!(g_var[2], 0.0, "instance {k}: the down component is not modelled");
        for i in 0..2 {
            assert!(
                rel_ok(g_var[i], cpu_var[i], var_rel, 0.0),
                "instance {k}: MP variance {i} GPU {:e} CPU {:e}",
                g_var[i],
                cpu_var[i]
            );
            let gm = gpu_st[k].mp_m[i];
            var_diff = var_diff.max((g_var[i] - cpu_var[i]).abs() / cpu_var[i]);
            m_diff = m_diff.max((gm - cpu_m[i]).abs());
            assert!((gm - cpu_m[i]).abs() <= m_tol, "instance {k}: m̂[{i}] GPU {gm:e} m CPU {:e} m", cpu_m[i]);
            m_max = m_max.max(cpu_m[i].abs());
        }
        assert_eq!(gpu_st[k].mp_m[2], 0.0);
    }
    assert!(ran >= n / 2, "{ran} of {n} instances ran to the end");
    assert!(m_max > 0.01, "the fixes' error estimate never left zero (largest |m̂| {m_max:e} m)");
    let judged = |f: fn(&CandidateMetrics) -> u64| cpu.iter().map(|c| f(&c.0)).sum::<u64>();
    assert!(
        judged(|m| m.gnss.way_back) > 0 && judged(|m| m.gnss.downweighted) > 0,
        "the judgment must take some fixes on its way back ({}) and down-weight some ({})",
        judged(|m| m.gnss.way_back),
        judged(|m| m.gnss.downweighted)
    );
    eprintln!(
        "fixes' Gauss-Markov error ({prec:?}, {}), {n} × 60 s: worst final-position difference {worst:.3e} m, worst metric relative difference {worst_rel:.2e}, largest |m̂| {m_max:.3} m (GPU vs CPU: ≤ {m_diff:.1e} m, MP variances ≤ {var_diff:.1e} relative), {} way back",
        batch.layout.name(),
        judged(|m| m.gnss.way_back)
    );
}

/// Recording gaps (`FilterCore::begin_imu` / `next_coast`, mirrored in `push_imu` of
/// filter.wgsl): the synthetic drive with the IMU cut for 5 s while the vehicle stands
/// (t0 + 12…17 s: the coast holds it still) and for 8 s while it drives (t0 + 48…56 s), once
/// with the GNSS fixes inside the gaps kept (applied at their times during the coast) and once
/// with them cut too. Every instance's CPU run coasts across both gaps (its `GapStats`), and
/// the GPU agrees with it within the precision's budgets.
fn filter_agrees_with_cpu_across_recording_gaps(pref: AdapterPreference, prec: Precision, layout: LayoutPreference) {
    let n = wg_size(layout, 12, 6);
    for gnss_too in [false, true] {
        let mut drive = egi_runner::synthetic::synthetic_drive(70.0, 7);
        let t0 = drive.imu[drive.start_index].t_s;
        let (n_imu, n_gnss) = (drive.imu.len(), drive.gnss.len());
        for (a, b) in [(12.0, 17.0), (48.0, 56.0)] {
            drive.imu.retain(|s| !(s.t_s > t0 + a && s.t_s < t0 + b));
            if gnss_too {
                drive.gnss.retain(|f| !(f.t_s > t0 + a && f.t_s < t0 + b));
            }
        }
        assert!(n_imu - drive.imu.len() > 2500, "{} IMU samples cut", n_imu - drive.imu.len());
        assert_eq!(n_gnss > drive.gnss.len(), gnss_too);
        let cpu = agreement_on(pref, prec, layout, drive.clone(), n, pos_budget_m(prec));
        let mut coasted = 0;
        for (k, m) in cpu.iter().enumerate() {
            if m.diverged.is_some() {
                continue;
            }
            assert_eq!(m.gaps.count, 2, "instance {k} (GNSS cut too: {gnss_too}): the CPU must coast across both gaps");
            assert!((m.gaps.total_s - 13.0).abs() < 0.05, "instance {k}: gaps {} s in all", m.gaps.total_s);
            coasted += 1;
        }
        assert!(coasted >= n / 2, "{coasted} of {n} instances ran to the end");
    }
}

/// Test sizes: the workgroup layout runs ~15× slower than the invocation one on lavapipe
/// (one instance per workgroup of 36 threads that all redo the scalar work, on 8-lane SIMD),
/// so its CI tests use fewer instances (the same drives, updates and budgets).
fn wg_size(layout: LayoutPreference, invocation: usize, workgroup: usize) -> usize {
    if layout == LayoutPreference::Workgroup {
        workgroup
    } else {
        invocation
    }
}

pub(crate) fn agreement(
    pref: AdapterPreference,
    prec: Precision,
    layout: LayoutPreference,
    n: usize,
    duration_s: f64,
    pos_tol_m: f64,
) {
    let drive = egi_runner::synthetic::synthetic_drive(duration_s, 5);
    agreement_on(pref, prec, layout, drive, n, pos_tol_m);
}

pub(crate) fn agreement_on(
    pref: AdapterPreference,
    prec: Precision,
    layout: LayoutPreference,
    drive: PreparedDrive,
    n: usize,
    pos_tol_m: f64,
) -> Vec<CandidateMetrics> {
    let duration_s = drive.imu.last().map(|s| s.t_s).unwrap_or(0.0) - drive.t_first_s;
    let mut batch = GpuBatch::new(open(pref, prec), &layout_opts(layout)).unwrap();
    let id = batch.add_drive(drive.clone()).unwrap();
    let mut rng = Rng::new(99);
    let mut params: Vec<FilterParams> = (0..n).map(|_| random_params(&mut rng)).collect();
    // every third instance without the fault track, so that the judgment's way back is taken
    // (on the fault track the outliers and the wrong fix are excluded without it)
    for p in params.iter_mut().step_by(3) {
        p.updates.gnss_fault_step_chi2 = 0.0;
    }
    // with the truth errors split into time blocks (held out and spread compared too)
    let run = RunOptions {
        outage: Some(egi_kernels::outage::OutagePlan { period_s: 40.0, length_s: 10.0, start_after_s: 30.0 }),
        truth_blocks: drive.truth_blocks(6),
        ..RunOptions::default()
    };
    assert!(run.truth_blocks.is_some(), "the agreement drive has truth to split");
    let gpu = batch.evaluate(id, &params, &run).unwrap();
    let cpu = cpu_reference(&drive, &params, &run);
    assert!(
        cpu.iter().all(|m| m.diverged.is_some()
            || (m.held_out.pos_2d_m.count > 0 && m.block_spread[1].blocks >= 2 && m.outage_max_2d_m.count > 0)),
        "every instance that ran holds held-out blocks and outage windows"
    );
    if std::env::var_os("EGI_GPU_TEST_DUMP").is_some() {
        for (k, p) in params.iter().enumerate() {
            let u = &p.updates;
            eprintln!("params {k}: judgment {} {} {} zupt {} {:.4} zihr {} {:.2e} nhc {} {:.3} gate {:.1} gnss_scale {:.2} corr {:?} bg {:.2e} arw {:.2e} fault {} learn {} multipath {:.2} {}", u.gnss_robust_k0_chi2, u.gnss_robust_k1_chi2, u.gnss_robust_way_back_n, u.zupt_enabled, u.zupt_std_m_s, u.zihr_enabled, u.zihr_std_rad, u.nhc_enabled, u.nhc_std_m_s, u.gnss_gate_chi2, u.gnss_std_scale[0], p.imu_noise.corr_time_s, p.imu_noise.gyro_bias_std_rad_s[0], p.imu_noise.arw_rad_sqrt_s[0], u.gnss_fault_step_chi2, u.gnss_std_learn_fixes, u.gnss_multipath_std_scale, u.gnss_multipath_tau_s);
        }
    }
    assert_eq!(gpu.len(), n);
    if std::env::var_os("EGI_GPU_TEST_DUMP").is_some() {
        for k in 0..n {
            dump_metrics(k, &gpu[k], &cpu[k]);
        }
    }
    let mut worst = 0.0f64;
    let mut worst_rel = 0.0f64;
    for k in 0..n {
        worst = worst.max(assert_metrics_agree(k, &gpu[k], &cpu[k], pos_tol_m, prec));
        worst_rel = worst_rel.max(max_metric_rel_diff(&gpu[k], &cpu[k], prec));
    }
    let zupts: u64 = cpu.iter().map(|m| m.zupt.count).sum();
    let nhcs: u64 = cpu.iter().map(|m| m.nhc.count).sum();
    let gnss: u64 = cpu.iter().map(|m| m.gnss.count).sum();
    let rejected: u64 = cpu.iter().map(|m| m.gnss.rejected).sum();
    assert!(
        zupts > 0 && nhcs > 0 && gnss > 0,
        "the test drive must exercise ZUPT ({zupts}), NHC ({nhcs}) and GNSS ({gnss})"
    );
    eprintln!(
        "agreement {n} instances × {duration_s:.0} s on {}: worst final-position difference {worst:.3e} m, worst metric relative difference {worst_rel:.2e} (updates: {gnss} GNSS, {rejected} gated out, {zupts} ZUPT, {nhcs} NHC)",
        batch.describe()
    );
    cpu
}

/// A diverged instance never affects the others: instance 3 gets a NaN noise parameter; all
/// other instances must be bit-identical to a batch without it.
fn diverged_instance_is_isolated(pref: AdapterPreference, prec: Precision, layout: LayoutPreference) {
    let drive = egi_runner::synthetic::synthetic_drive(30.0, 8);
    let mut batch = GpuBatch::new(open(pref, prec), &layout_opts(layout)).unwrap();
    let id = batch.add_drive(drive.clone()).unwrap();
    let mut rng = Rng::new(5);
    let clean: Vec<FilterParams> = (0..12).map(|_| random_params(&mut rng)).collect();
    let mut bad = clean.clone();
    bad[3].imu_noise.vrw_m_s_sqrt_s[1] = f64::NAN;
    bad[7].imu_noise.gyro_bias_std_rad_s[0] = 1e200; // overflows the covariance
    let run = RunOptions::default();
    let a = batch.evaluate(id, &clean, &run).unwrap();
    let b = batch.evaluate(id, &bad, &run).unwrap();
    for k in [3usize, 7] {
        assert!(b[k].diverged.is_some(), "instance {k} should have diverged: {:?}", b[k]);
        assert!(b[k].steps < a[k].steps, "instance {k} should have stopped early");
    }
    let cpu = cpu_reference(&drive, &bad, &run);
    assert_eq!(
        b[3].diverged.map(|d| d.reason),
        cpu[3].diverged.map(|d| d.reason),
        "GPU {:?} CPU {:?}",
        b[3].diverged,
        cpu[3].diverged
    );
    for k in (0..12).filter(|k| *k != 3 && *k != 7) {
        let (x, y) = (a[k].final_nav.unwrap(), b[k].final_nav.unwrap());
        assert!(
            x.lat_rad.to_bits() == y.lat_rad.to_bits()
                && x.lon_rad.to_bits() == y.lon_rad.to_bits()
                && x.h_m.to_bits() == y.h_m.to_bits(),
            "instance {k} changed: {x:?} vs {y:?}"
        );
        assert_eq!(a[k], b[k], "instance {k}: metrics changed by a diverged neighbour");
    }
}

/// Device loss is an error that names the batch, not a panic or silent garbage.
fn device_loss_is_an_error_naming_the_batch(pref: AdapterPreference, prec: Precision, layout: LayoutPreference) {
    let drive = egi_runner::synthetic::synthetic_drive(2.0, 1);
    let mut batch = GpuBatch::new(open(pref, prec), &layout_opts(layout)).unwrap();
    let id = batch.add_drive(drive).unwrap();
    let ok = batch.evaluate(id, &[FilterParams::default()], &RunOptions::default());
    assert!(ok.is_ok(), "{ok:?}");
    batch.ctx.device.destroy();
    match batch.evaluate(id, &[FilterParams::default(); 3], &RunOptions::default()) {
        Ok(m) => panic!("a destroyed device returned results: {m:?}"),
        Err(e) => {
            let msg = e.to_string();
            assert!(msg.contains("#2 (3 candidates on drive 0)"), "error does not name the batch: {msg}");
        }
    }
}

/// The default simulated drive of the CLI (IMU1000 on the OEM7720 track: alignment at the
/// start, recorded-style stamp jitter), 16 variants of its base config (6 in the workgroup layout) × 2 minutes.
fn filter_agrees_with_cpu_on_the_default_drive(pref: AdapterPreference, prec: Precision, layout: LayoutPreference) {
    let ld = egi_drive_io::load::default_drive(None).unwrap();
    let drive = PreparedDrive::new(&ld.drive, &ld.base, &ld.init).unwrap();
    let mut params = vec![ld.base; wg_size(layout, 16, 6)];
    let mut rng = Rng::new(17);
    for (k, p) in params.iter_mut().enumerate() {
        p.imu_time_offset_s = rng.uniform(-0.01, 0.01);
        p.updates.nhc_enabled = k % 2 == 0;
        p.updates.zupt_enabled = k % 3 != 0;
        p.updates.zihr_enabled = k % 4 == 0;
        for a in &mut p.imu_noise.arw_rad_sqrt_s {
            *a *= rng.uniform(0.5, 2.0);
        }
        p.updates.gnss_std_scale = [rng.uniform(0.5, 3.0); 4];
    }
    let run = RunOptions { max_steps: Some(24_000), ..RunOptions::default() };
    let mut batch = GpuBatch::new(open(pref, prec), &layout_opts(layout)).unwrap();
    let id = batch.add_drive(drive.clone()).unwrap();
    let gpu = batch.evaluate(id, &params, &run).unwrap();
    let cpu = cpu_reference(&drive, &params, &run);
    let mut worst = 0.0f64;
    let mut worst_rel = 0.0f64;
    for k in 0..params.len() {
        worst = worst.max(assert_metrics_agree(k, &gpu[k], &cpu[k], pos_budget_m(prec), prec));
        worst_rel = worst_rel.max(max_metric_rel_diff(&gpu[k], &cpu[k], prec));
    }
    assert!(cpu.iter().all(|m| m.gnss.count > 0 && m.pos_2d_m.count > 0));
    eprintln!("default drive ({prec:?}, {}), {} × 24 000 steps: worst final-position difference {worst:.3e} m, worst metric relative difference {worst_rel:.2e}", batch.layout.name(), params.len());
}

/// The GNSS speed's expiry (`GNSS_SPEED_MAX_AGE_S`) in the WGSL: on the built-in
/// `tunnel-stop` drive (a 30 s stop inside a GNSS outage, up to the stop's end) GPU and CPU
/// agree, ZUPT/ZIHR counts included, and the CPU reference does hold the stop (its
/// stationarity updates outnumber the static start's by the stop's).
fn filter_agrees_with_cpu_on_a_stop_inside_an_outage(
    pref: AdapterPreference,
    prec: Precision,
    layout: LayoutPreference,
) {
    let ld = egi_drive_io::load::scenario_drive("tunnel-stop", Some(1)).unwrap();
    let drive = PreparedDrive::new(&ld.drive, &ld.base, &ld.init).unwrap();
    // the longest gap between fixes is the outage, with the stop in it
    let gap = ld.drive.gnss.windows(2).max_by(|a, b| (a[1].t_s - a[0].t_s).total_cmp(&(b[1].t_s - b[0].t_s))).unwrap();
    let (gap_from_s, gap_to_s) = (gap[0].t_s, gap[1].t_s);
    let steps_to =
        |t_s: f64| drive.imu.partition_point(|s| s.t_s < t_s) - drive.imu.partition_point(|s| s.t_s < drive.t_first_s);
    let steps = steps_to(gap_to_s + 5.0);
    let mut params = vec![ld.base; wg_size(layout, 8, 4)];
    let mut rng = Rng::new(29);
    for p in params.iter_mut().skip(1) {
        p.imu_time_offset_s = rng.uniform(-0.01, 0.01);
        p.updates.gnss_std_scale = [rng.uniform(0.5, 3.0); 4];
    }
    let run = RunOptions { max_steps: Some(steps), ..RunOptions::default() };
    let mut batch = GpuBatch::new(open(pref, prec), &layout_opts(layout)).unwrap();
    let id = batch.add_drive(drive.clone()).unwrap();
    let gpu = batch.evaluate(id, &params, &run).unwrap();
    let cpu = cpu_reference(&drive, &params, &run);
    for k in 0..params.len() {
        assert_metrics_agree(k, &gpu[k], &cpu[k], pos_budget_m(prec), prec);
    }
    // the stop inside the outage has its ZUPTs (the GNSS speed before it, at speed, expired)
    let (mut in_outage, mut last) = (0u64, 0u64);
    egi_runner::run::run_instance(&drive, &params[0], &run, &mut |f| {
        if f.stats.zupt.count > last {
            if f.time_s() > gap_from_s && f.time_s() < gap_to_s {
                in_outage += f.stats.zupt.count - last;
            }
            last = f.stats.zupt.count;
        }
    });
    assert!(in_outage >= 10, "{in_outage} ZUPTs inside the outage, {} in all", cpu[0].zupt.count);
}

/// State carried across dispatches and instance chunks is exact: splitting the instances
/// into 64-instance chunks gives bit-identical metrics; 7-sample instead of 64-sample
/// dispatches agree to rounding (on lavapipe 2 of 150 instances differ in the last bit of a
/// velocity error sum: the JIT compiles the first iteration of a dispatch's sample loop
/// differently, e.g. with other FMA contractions; the same plan is always bit-identical).
fn dispatch_chunking_does_not_change_results(pref: AdapterPreference, prec: Precision, layout: LayoutPreference) {
    let drive = egi_runner::synthetic::synthetic_drive(20.0, 2);
    let mut batch = GpuBatch::new(open(pref, prec), &layout_opts(layout)).unwrap();
    // time blocks of 4 s: the block being accumulated crosses the dispatches' sample chunks
    let run = RunOptions { truth_blocks: drive.truth_blocks(5), ..RunOptions::default() };
    let id = batch.add_drive(drive).unwrap();
    let mut rng = Rng::new(23);
    let params: Vec<FilterParams> = (0..150).map(|_| random_params(&mut rng)).collect();
    let a = batch.evaluate(id, &params, &run).unwrap();
    let again = batch.evaluate(id, &params, &run).unwrap();
    batch.plan.max_instance_steps_per_dispatch = 64 * 64;
    batch.plan.dispatches_per_submit = 3;
    let b = batch.evaluate(id, &params, &run).unwrap();
    batch.plan.max_samples_per_dispatch = 7;
    batch.plan.max_instance_steps_per_dispatch = 7 * 64;
    let c = batch.evaluate(id, &params, &run).unwrap();
    for k in 0..params.len() {
        assert_eq!(a[k], again[k], "instance {k}: the same batch twice differs");
        assert_eq!(a[k], b[k], "instance {k}: results depend on the instance chunking");
        // f64: rounding; f32: 1 % of its 1 cm budget
        let tol = if prec == Precision::F64 { 1e-9 } else { 1e-4 };
        assert_metrics_agree(k, &c[k], &a[k], tol, prec);
    }
}

/// The top-k replay from the GPU: the kernel records the trajectories of the instances that
/// ask, in the same batch as the others. Per recorded sample, against the CPU replay
/// (`replay::replay`) of the same parameters: same times and count (a diverging instance's
/// trajectory ends where the CPU's does), position within the precision's budget (1 mm / 1 cm),
/// velocity 1e-5 / 1e-3 m/s, attitude 1e-6° / 1e-4°, σ of position, velocity and attitude
/// within 1e-6 / 1 % relative, IMU error estimates within 1e-6 / 1 % of their scale, every
/// update type's NIS event count equal and mean NIS within 1e-6 / 1 %. The instances that
/// record nothing are bit-identical to a batch that records nothing.
fn trajectories_match_the_cpu_replay(pref: AdapterPreference, prec: Precision, layout: LayoutPreference) {
    use egi_runner::replay::{replay, replay_from_gpu_points, UpdateKind};
    let drive = egi_runner::synthetic::synthetic_drive(wg_size(layout, 40, 15) as f64, 8);
    let n = wg_size(layout, 10, 4);
    let mut rng = Rng::new(77);
    let mut params: Vec<FilterParams> = (0..n).map(|_| random_params(&mut rng)).collect();
    // the second recorded instance diverges after a few seconds: a NaN lever arm poisons the
    // first GNSS update
    let rec: Vec<usize> = if n >= 10 { vec![1, 4, 8] } else { vec![0, 2] };
    params[rec[1]].lever_arm_body_m[1] = f64::NAN;
    let every_n = 20;
    let run = RunOptions::default();
    let mut batch = GpuBatch::new(open(pref, prec), &layout_opts(layout)).unwrap();
    let id = batch.add_drive(drive.clone()).unwrap();
    let plain = batch.evaluate(id, &params, &run).unwrap();
    for (bad, why) in [(vec![rec[0], rec[0]], "asked for twice"), (vec![n], "only")] {
        match batch.evaluate_recording(id, &params, &run, &super::TrajRequest { instances: bad, every_n }) {
            Ok(_) => panic!("a bad trajectory request ran"),
            Err(e) => assert!(e.to_string().contains(why), "{e}"),
        }
    }
    let req = super::TrajRequest { instances: rec.clone(), every_n };
    let (metrics, trajs) = batch.evaluate_recording(id, &params, &run, &req).unwrap();
    assert_eq!(trajs.len(), rec.len());
    for k in 0..n {
        assert_eq!(metrics[k], plain[k], "instance {k}: recording trajectories changed its results");
    }
    let f64p = prec == Precision::F64;
    let (vel_tol, att_tol_deg, rel_tol) = if f64p { (1e-5, 1e-6, 1e-6) } else { (1e-3, 1e-4, 1e-2) };
    let mut worst_pos = 0.0f64;
    let mut worst_att_deg = 0.0f64;
    for (slot, &k) in rec.iter().enumerate() {
        let cpu = replay(&drive, &params[k], "cpu", every_n);
        let gpu = replay_from_gpu_points(&drive, &params[k], "gpu", metrics[k].clone(), &trajs[slot], every_n);
        assert_eq!(
            gpu.samples.len(),
            cpu.samples.len(),
            "instance {k}: {} GPU samples, {} CPU samples",
            gpu.samples.len(),
            cpu.samples.len()
        );
        assert_eq!(cpu.metrics.diverged.is_some(), k == rec[1], "instance {k}: {:?}", cpu.metrics.diverged);
        if k != rec[1] {
            assert!(
                gpu.samples.len() >= drive.steps() / every_n - 1,
                "instance {k}: only {} samples",
                gpu.samples.len()
            );
        } else {
            assert!(
                gpu.samples.len() < drive.steps() / every_n - 1,
                "the diverged instance's trajectory must end early"
            );
            assert!(!gpu.samples.is_empty(), "the diverged instance ran a while before it diverged");
        }
        for (i, (g, c)) in gpu.samples.iter().zip(&cpu.samples).enumerate() {
            let at = format!("instance {k}, sample {i} (t = {:.3} s)", c.nav.t_s);
            assert_eq!(g.nav.t_s, c.nav.t_s, "{at}: time");
            let d = egi_kernels::earth::ned_offset_m(
                c.nav.lat_rad,
                c.nav.lon_rad,
                c.nav.h_m,
                g.nav.lat_rad,
                g.nav.lon_rad,
                g.nav.h_m,
            )
            .norm();
            assert!(d <= pos_budget_m(prec), "{at}: position differs by {d:.3e} m (GPU {:?}, CPU {:?})", g.nav, c.nav);
            worst_pos = worst_pos.max(d);
            for j in 0..3 {
                let dv = (g.nav.vel_ned_m_s[j] - c.nav.vel_ned_m_s[j]).abs();
                assert!(dv <= vel_tol, "{at}: velocity {j}: GPU {} CPU {}", g.nav.vel_ned_m_s[j], c.nav.vel_ned_m_s[j]);
                let da = egi_kernels::rot::wrap_pi(g.nav.rpy_rad[j] - c.nav.rpy_rad[j]).abs().to_degrees();
                assert!(
                    da <= att_tol_deg,
                    "{at}: attitude {j}: GPU {}° CPU {}°",
                    g.nav.rpy_rad[j].to_degrees(),
                    c.nav.rpy_rad[j].to_degrees()
                );
                worst_att_deg = worst_att_deg.max(da);
                for (what, a, b) in [
                    ("pos σ", g.pos_std_ned_m[j], c.pos_std_ned_m[j]),
                    ("vel σ", g.vel_std_ned_m_s[j], c.vel_std_ned_m_s[j]),
                    ("att σ", g.rpy_std_rad[j], c.rpy_std_rad[j]),
                ] {
                    assert!((a - b).abs() <= rel_tol * b.abs(), "{at}: {what} {j}: GPU {a:e} CPU {b:e}");
                }
                // IMU errors: relative to their prior σ (an estimate can cross zero)
                let n0 = &params[k].imu_noise;
                for (what, a, b, scale) in [
                    ("gyro bias", g.gyro_bias_rad_s[j], c.gyro_bias_rad_s[j], n0.gyro_bias_std_rad_s[j]),
                    ("accel bias", g.accel_bias_m_s2[j], c.accel_bias_m_s2[j], n0.accel_bias_std_m_s2[j]),
                    ("gyro scale", g.gyro_scale[j], c.gyro_scale[j], n0.gyro_scale_std[j]),
                    ("accel scale", g.accel_scale[j], c.accel_scale[j], n0.accel_scale_std[j]),
                ] {
                    assert!((a - b).abs() <= rel_tol * scale, "{at}: {what} {j}: GPU {a:e} CPU {b:e} (σ {scale:e})");
                }
            }
            assert_eq!(g.errors.is_some(), c.errors.is_some(), "{at}: truth coverage");
        }
        for kind in UpdateKind::ALL {
            let (ge, ce): (Vec<_>, Vec<_>) = (
                gpu.nis.iter().filter(|e| e.kind == kind).collect(),
                cpu.nis.iter().filter(|e| e.kind == kind).collect(),
            );
            let (gc, cc) = (ge.len(), ce.len());
            let (gs, cs) = (ge.iter().map(|e| e.nis).sum::<f64>(), ce.iter().map(|e| e.nis).sum::<f64>());
            // the CPU has one event per step with an update, the GPU one per recorded interval:
            // equal where at most one update of the type falls in an interval (GNSS at 1 Hz)
            if kind == UpdateKind::Gnss {
                assert_eq!(gc, cc, "instance {k}: GNSS NIS events");
                assert!((gs - cs).abs() <= rel_tol * cs.abs().max(1.0), "instance {k}: GNSS NIS sum GPU {gs} CPU {cs}");
            } else {
                assert!(
                    gc <= cc && (gc == 0) == (cc == 0),
                    "instance {k}: {} NIS events GPU {gc} CPU {cc}",
                    kind.name()
                );
            }
        }
        let stats = [metrics[k].gnss, metrics[k].zupt, metrics[k].nhc, metrics[k].zihr];
        assert!(k == rec[1] || stats[0].count > 0, "instance {k}: no GNSS updates");
    }
    eprintln!("trajectories ({prec:?}, {}): {} recorded instances, worst position difference {worst_pos:.3e} m, worst attitude difference {worst_att_deg:.3e}°", batch.layout.name(), rec.len());
}

gpu_tests! {
    gpu_filter_agrees_with_cpu_with_the_fixes_gauss_markov_error => super::filter_agrees_with_cpu_with_the_fixes_gauss_markov_error,
    gpu_dispatch_chunking_does_not_change_results => super::dispatch_chunking_does_not_change_results,
    gpu_filter_agrees_with_cpu_on_the_default_drive => super::filter_agrees_with_cpu_on_the_default_drive,
    gpu_device_loss_is_an_error_naming_the_batch => super::device_loss_is_an_error_naming_the_batch,
    gpu_filter_agrees_with_cpu => super::filter_agrees_with_cpu,
    gpu_filter_agrees_with_cpu_on_jittered_stamps => super::filter_agrees_with_cpu_on_jittered_stamps,
    gpu_filter_agrees_with_cpu_across_recording_gaps => super::filter_agrees_with_cpu_across_recording_gaps,
    gpu_filter_agrees_with_cpu_on_a_stop_inside_an_outage => super::filter_agrees_with_cpu_on_a_stop_inside_an_outage,
    gpu_diverged_instance_is_isolated => super::diverged_instance_is_isolated,
    gpu_math_library_matches_libm => super::math_library_matches_libm,
    gpu_mechanization_matches_mechanizer_step => super::mechanization_matches_mechanizer_step,
    gpu_gyro_bias_drift_matches_cpu => super::gyro_bias_drift_matches_cpu,
    gpu_trajectories_match_the_cpu_replay => super::trajectories_match_the_cpu_replay,
}

// The workgroup-per-instance layout on the agreement tests (GPU vs CPU within the budgets),
// divergence isolation, device loss and a direct comparison with the invocation layout.
gpu_tests_wg! {
    gpu_filter_agrees_with_cpu_with_the_fixes_gauss_markov_error => super::filter_agrees_with_cpu_with_the_fixes_gauss_markov_error,
    gpu_filter_agrees_with_cpu_on_the_default_drive => super::filter_agrees_with_cpu_on_the_default_drive,
    gpu_filter_agrees_with_cpu => super::filter_agrees_with_cpu,
    gpu_filter_agrees_with_cpu_on_jittered_stamps => super::filter_agrees_with_cpu_on_jittered_stamps,
    gpu_filter_agrees_with_cpu_across_recording_gaps => super::filter_agrees_with_cpu_across_recording_gaps,
    gpu_filter_agrees_with_cpu_on_a_stop_inside_an_outage => super::filter_agrees_with_cpu_on_a_stop_inside_an_outage,
    gpu_diverged_instance_is_isolated => super::diverged_instance_is_isolated,
    gpu_device_loss_is_an_error_naming_the_batch => super::device_loss_is_an_error_naming_the_batch,
    gpu_layouts_agree_with_each_other => super::layouts_agree_with_each_other,
    gpu_trajectories_match_the_cpu_replay => super::trajectories_match_the_cpu_replay,
}

/// The two f64 layouts on the same 16 instances × 20 s, the workgroup one in 4-instance
/// dispatch chunks: identical counts and divergence, final positions ≤ 1e-9 m, metrics to
/// rounding; and the workgroup layout with the same plan twice is bit-identical.
fn layouts_agree_with_each_other(pref: AdapterPreference, prec: Precision, layout: LayoutPreference) {
    assert_eq!(layout, LayoutPreference::Workgroup);
    let drive = egi_runner::synthetic::synthetic_drive(20.0, 4);
    let mut rng = Rng::new(41);
    let params: Vec<FilterParams> = (0..16).map(|_| random_params(&mut rng)).collect();
    let run = RunOptions {
        outage: Some(egi_kernels::outage::OutagePlan { period_s: 12.0, length_s: 4.0, start_after_s: 6.0 }),
        ..RunOptions::default()
    };
    let mut inv = GpuBatch::new(open(pref, prec), &layout_opts(LayoutPreference::Invocation)).unwrap();
    assert_eq!(inv.layout, Layout::InvocationPerInstance);
    let id = inv.add_drive(drive.clone()).unwrap();
    let a = inv.evaluate(id, &params, &run).unwrap();
    let mut wg = GpuBatch::new(open(pref, prec), &layout_opts(layout)).unwrap();
    assert_eq!(wg.layout, Layout::WorkgroupPerInstance);
    wg.plan.max_instance_steps_per_dispatch = 4 * 64;
    wg.plan.dispatches_per_submit = 3;
    let id = wg.add_drive(drive).unwrap();
    let b = wg.evaluate(id, &params, &run).unwrap();
    let again = wg.evaluate(id, &params, &run).unwrap();
    let mut identical = 0;
    let mut worst = 0.0f64;
    for k in 0..params.len() {
        assert_eq!(b[k], again[k], "instance {k}: the same workgroup batch twice differs");
        worst = worst.max(assert_metrics_agree(k, &b[k], &a[k], 1e-9, prec));
        identical += usize::from(a[k] == b[k]);
    }
    assert!(a.iter().map(|m| m.gnss.count + m.zupt.count + m.nhc.count).sum::<u64>() > 0);
    eprintln!("layouts: {identical} of {} instances bit-identical between the invocation and workgroup layouts, worst final-position difference {worst:.3e} m", params.len());
}

/// Layout choice: auto picks the measured faster layout per adapter and says why; the
/// workgroup layout is f64 only and a bad thread count is an error, not a panic.
#[test]
fn gpu_layout_choice() {
    use super::{AdapterKind, PrecisionPreference};
    assert_eq!(Layout::auto_for(AdapterKind::Software, Precision::F32).0, Layout::InvocationPerInstance);
    assert_eq!(Layout::auto_for(AdapterKind::Hardware, Precision::F32).0, Layout::InvocationPerInstance);
    let sw = GpuOptions { adapter: AdapterPreference::Software, ..GpuOptions::default() };
    let f32c = GpuContext::new(&GpuOptions { precision: PrecisionPreference::F32, ..sw })
        .unwrap_or_else(|e| panic!("GPU test needs lavapipe: {e}"));
    match GpuBatch::new(f32c, &layout_opts(LayoutPreference::Workgroup)) {
        Ok(_) => panic!("the workgroup layout has no f32 kernel"),
        Err(e) => assert!(e.to_string().contains("f64 only"), "{e}"),
    }
    let ctx = open(AdapterPreference::Software, Precision::F64);
    // (28 covered the 7 × 7 blocks of the 21 states; the 24 states' 8 × 8 have 36 pairs)
    let opts = GpuOptions { threads_per_instance: Some(28), ..layout_opts(LayoutPreference::Workgroup) };
    match GpuBatch::new(ctx, &opts) {
        Ok(_) => panic!("28 threads cannot cover the 36 block pairs"),
        Err(e) => assert!(e.to_string().contains("needs 36"), "{e}"),
    }
    let auto =
        GpuBatch::new(open(AdapterPreference::Software, Precision::F64), &layout_opts(LayoutPreference::Auto)).unwrap();
    assert_eq!(auto.layout, Layout::auto_for(AdapterKind::Software, Precision::F64).0);
    assert!(auto.describe().contains(&format!("layout {} (auto: ", auto.layout.name())), "{}", auto.describe());
}

/// Issue 6's full agreement check: 256 random parameter sets on a 10-minute drive. About
/// 30 M filter-steps: hours on lavapipe, so ignored by default (run it on a GPU machine:
/// `cargo test --release -p egi-host gpu_filter_agreement_full -- --ignored`).
#[test]
#[ignore = "256 × 10 min: run with --ignored on a hardware GPU (EGI_GPU_ADAPTER=hardware)"]
fn gpu_filter_agreement_full_256x10min() {
    agreement(env_opts().adapter, Precision::F64, env_opts().layout, 256, 600.0, pos_budget_m(Precision::F64));
}

/// The same for the f32 variant (budget 1 cm). Met with the compensated (hi + lo) f32
/// covariance (December 2026, lavapipe: final positions ≤ 3.7e-4 m, metrics ≤ 1.9e-3); the
/// plain f32 covariance missed it (13 of 256 final positions > 1 cm, max 0.27 m, ZIHR NIS sums
/// 1.1 % apart); `docs/gpu.md` has the numbers.
#[test]
#[ignore = "256 × 10 min: run with --ignored (EGI_GPU_ADAPTER=hardware on a GPU machine)"]
fn gpu_filter_agreement_full_256x10min_f32() {
    agreement(
        env_opts().adapter,
        Precision::F32,
        LayoutPreference::Invocation,
        256,
        600.0,
        pos_budget_m(Precision::F32),
    );
}

/// Precision selection on lavapipe (which offers SHADER_F64): auto takes f64 and says why; a
/// forced f32 context does not request SHADER_F64 from the device and says so.
#[test]
fn gpu_precision_choice_on_lavapipe() {
    use super::PrecisionPreference;
    let sw = GpuOptions { adapter: AdapterPreference::Software, ..GpuOptions::default() };
    let auto = GpuContext::new(&sw).unwrap_or_else(|e| panic!("GPU test needs lavapipe: {e}"));
    assert!(auto.has_f64, "lavapipe offers SHADER_F64");
    assert_eq!(auto.precision, Precision::F64);
    assert!(auto.reason.contains("precision f64 (auto: the adapter offers SHADER_F64)"), "{}", auto.reason);
    assert!(auto.device.features().contains(wgpu::Features::SHADER_F64));
    let f32c = GpuContext::new(&GpuOptions { precision: PrecisionPreference::F32, ..sw }).unwrap();
    assert_eq!(f32c.precision, Precision::F32);
    assert!(!f32c.device.features().contains(wgpu::Features::SHADER_F64), "F32 must not request SHADER_F64");
    assert!(f32c.reason.contains("precision f32 (requested"), "{}", f32c.reason);
    // and the f32 batch describes itself as such
    let b = GpuBatch::new(f32c, &sw).unwrap();
    assert!(b.describe().starts_with("gpu f32 on "), "{}", b.describe());
}
