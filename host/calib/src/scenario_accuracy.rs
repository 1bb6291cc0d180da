//! `egi accuracy --scenario NAME --seeds LIST`: simulate a scenario once per seed, run the
//! forward filter (and, when asked, the smoother) over it, and check each GNSS outage against
//! eq. 15, the paper's 4.3 m (Table 6) and 1 m (issue 26), with the filter's own error budget
//! of the outage ([`crate::budget`]). Scenarios without an outage report the whole drive's 2D
//! RMSE and maximum instead.

use egi_datasets::sim::{simulate, SimError, SimSpec};
use egi_kernels::metrics::{CandidateMetrics, DivergenceReason};
use egi_kernels::{FilterParams, ImuNoise, NavState};
use serde::Serialize;

use crate::accuracy::{outage_check, OutageCheck, OutageError};
use crate::budget::{mean_shares, BudgetError, BudgetReplay, ErrorBudget, Source};
use egi_runner::eval::{evaluate, EvalError, EvalReport};
use egi_runner::run::{run_instance_recording, InitSpec, PrepareError, PreparedDrive, RunOptions};
use egi_runner::smooth::{smooth, SmoothError, SmoothOptions};

/// The paper's GNSS-denied horizontal maximum (Table 6, 215 s tunnel), m.
pub const PAPER_TUNNEL_MAX_M: f64 = 4.318;
/// Issue 26's target for the forward filter, m.
pub const TARGET_FORWARD_M: f64 = 1.0;
/// Issue 26's target for the smoothed solution, m.
pub const TARGET_SMOOTHED_M: f64 = 0.3;
/// Most seeds one list may name.
pub const MAX_SEEDS: usize = 10_000;

#[derive(Debug, thiserror::Error, PartialEq, Eq)]
pub enum SeedListError {
    #[error("the seed list is empty (give e.g. `1-10`, `3` or `1,4,9`)")]
    Empty,
    #[error("`{0}` is not a seed: seeds are whole numbers ≥ 0 (e.g. `1-10`, `3` or `1,4,9`)")]
    NotANumber(String),
    #[error("the range `{0}` runs backwards (write the smaller seed first, e.g. `1-10`)")]
    Backwards(String),
    #[error("seed {0} is named twice")]
    Duplicate(u64),
    #[error("the list names more than {MAX_SEEDS} seeds")]
    TooMany,
}

/// A seed list: `7`, `1-10`, `1,4,9` or a mix (`1-3,7`), in the order given.
pub fn parse_seeds(text: &str) -> Result<Vec<u64>, SeedListError> {
    let num = |s: &str| s.trim().parse::<u64>().map_err(|_| SeedListError::NotANumber(s.trim().to_string()));
    let mut out: Vec<u64> = Vec::new();
    for item in text.split(',') {
        let item = item.trim();
        if item.is_empty() {
            if text.trim().is_empty() {
                return Err(SeedListError::Empty);
            }
            return Err(SeedListError::NotANumber(String::new()));
        }
        let (a, b) = match item.split_once('-') {
            Some((a, b)) => (num(a)?, num(b)?),
            None => {
                let a = num(item)?;
                (a, a)
            }
        };
        if b < a {
            return Err(SeedListError::Backwards(item.to_string()));
        }
        if (b - a) as usize >= MAX_SEEDS || out.len() + (b - a) as usize >= MAX_SEEDS {
            return Err(SeedListError::TooMany);
        }
        for s in a..=b {
            if out.contains(&s) {
                return Err(SeedListError::Duplicate(s));
            }
            out.push(s);
        }
    }
    Ok(out)
}

/// Which filter configuration runs each seed.
#[derive(Clone, Debug, PartialEq)]
pub enum ConfigChoice {
    /// The IMU1000 data sheet with the simulation's lever arm.
    DataSheet,
    /// A whole filter config (best.toml).
    Full(Box<FilterParams>),
    /// The data sheet with this noise block (e.g. from `egi allan --out`).
    NoiseOnly(ImuNoise),
}

/// What to run per seed.
#[derive(Clone, Debug, PartialEq)]
pub struct ScenarioAccuracy {
    pub scenario: String,
    pub config: ConfigChoice,
    /// Measure the IMU time offset with the eq. 1 check and use it.
    pub sync: bool,
    /// Also smooth each seed's drive and check the smoothed solution.
    pub smoothed: bool,
    /// The outage error budget from the filter's covariance.
    pub budget: bool,
    /// b_g of eq. 15, rad/s.
    pub b_g_rad_s: f64,
    /// Shorten the simulated drive to this many seconds (tests).
    pub duration_s: Option<f64>,
}

impl ScenarioAccuracy {
    pub fn new(scenario: &str) -> ScenarioAccuracy {
        ScenarioAccuracy {
            scenario: scenario.into(),
            config: ConfigChoice::DataSheet,
            sync: false,
            smoothed: false,
            budget: true,
            b_g_rad_s: 0.005f64.to_radians() / 3600.0,
            duration_s: None,
        }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum ScenarioAccuracyError {
    #[error("simulating seed {seed}: {source}")]
    Sim { seed: u64, source: SimError },
    #[error("seed {seed}: time-sync check: {source}")]
    Sync { seed: u64, source: crate::sync::SyncError },
    #[error("seed {seed}: {source}")]
    Prepare { seed: u64, source: PrepareError },
    #[error("seed {seed}: the filter diverged at {t_s:.1} s ({reason:?})")]
    Diverged { seed: u64, t_s: f64, reason: DivergenceReason },
    #[error("seed {seed}: {source}")]
    Eval { seed: u64, source: EvalError },
    #[error("seed {seed}: {source}")]
    Outage { seed: u64, source: OutageError },
    #[error("seed {seed}: error budget: {source}")]
    Budget { seed: u64, source: BudgetError },
    #[error("seed {seed}: smoothing: {source}")]
    Smooth { seed: u64, source: SmoothError },
    #[error("seed {seed}: learning the static thresholds from the drive's static start: {source}")]
    Thresholds { seed: u64, source: egi_drive_io::static_learn::LearnError },
}

/// One seed's result.
#[derive(Clone, Debug, Serialize)]
pub struct SeedResult {
    pub seed: u64,
    /// The IMU time offset the eq. 1 check measured, ms (with `sync`).
    pub sync_delay_ms: Option<f64>,
    pub eval: EvalReport,
    /// Each GNSS outage of the drive, forward filter.
    pub outages: Vec<OutageCheck>,
    /// Each outage's error budget (with `budget`), in the same order.
    pub budgets: Vec<ErrorBudget>,
    /// The smoothed solution (with `smoothed`).
    pub smoothed_eval: Option<EvalReport>,
    pub smoothed_outages: Vec<OutageCheck>,
    /// The forward solution at 10 Hz (reports and plots), not serialised.
    #[serde(skip)]
    pub navs: Vec<NavState>,
    #[serde(skip)]
    pub truth: Vec<NavState>,
}

impl SeedResult {
    /// The longest outage's index (the per-seed table's row).
    pub fn main_outage(&self) -> Option<usize> {
        (0..self.outages.len()).max_by(|a, b| self.outages[*a].duration_s.total_cmp(&self.outages[*b].duration_s))
    }
    /// Horizontal error at the outage's end (its last compared epoch), m.
    pub fn end_horizontal_m(o: &OutageCheck) -> f64 {
        o.series.last().map_or(f64::NAN, |x| x[1])
    }
}

/// Run one seed (None: the scenario's own seed).
pub fn run_seed(run: &ScenarioAccuracy, seed: Option<u64>) -> Result<SeedResult, ScenarioAccuracyError> {
    let mut spec = SimSpec::preset(&run.scenario);
    spec.seed = seed;
    spec.duration_override_s = run.duration_s;
    let sd = seed.unwrap_or(0);
    let d = simulate(&spec).map_err(|source| ScenarioAccuracyError::Sim { seed: sd, source })?;
    let seed = d.meta.seed.unwrap_or(sd);
    let mut sheet = egi_drive_io::load::spec_sheet_params("imu1000-spec", d.meta.lever_arm_body_m.unwrap_or([0.0; 3]));
    // As `egi run` configures a drive (its `--static-thresholds auto` default): the static
    // detector's thresholds learned where the drive starts static.
    let learn = |p: &mut FilterParams| {
        egi_drive_io::static_learn::apply_threshold_mode(
            &d,
            &mut p.static_detect,
            egi_drive_io::static_learn::ThresholdMode::Auto,
        )
        .map_err(|source| ScenarioAccuracyError::Thresholds { seed, source })
    };
    let mut base = sheet;
    match &run.config {
        ConfigChoice::DataSheet => {}
        ConfigChoice::Full(p) => base = **p,
        ConfigChoice::NoiseOnly(n) => base.imu_noise = *n,
    }
    learn(&mut base)?;
    learn(&mut sheet)?;
    let mut sync_delay_ms = None;
    if run.sync {
        let s = crate::sync::estimate_delay_drive(&d, &crate::sync::SyncOptions::default())
            .map_err(|source| ScenarioAccuracyError::Sync { seed, source })?;
        base.imu_time_offset_s = s.delay_ms * 1e-3;
        sync_delay_ms = Some(s.delay_ms);
    }
    // the drive is prepared with its data sheet, as `egi run` and `egi tune` prepare a drive
    // with its base config; the config's filter aligns again with its own noise over that
    // alignment's span (`PreparedDrive::init_for`)
    let prep = PreparedDrive::new(&d, &sheet, &InitSpec::Auto(Default::default()))
        .map_err(|source| ScenarioAccuracyError::Prepare { seed, source })?;
    let windows = d.meta.gnss_outages_s.clone();
    let (m, navs, budgets) = run_with_budgets(&prep, &base, if run.budget { &windows } else { &[] });
    if let Some(dv) = m.diverged {
        return Err(ScenarioAccuracyError::Diverged { seed, t_s: dv.t_s, reason: dv.reason });
    }
    let budgets = budgets
        .into_iter()
        .collect::<Result<Vec<_>, _>>()
        .map_err(|source| ScenarioAccuracyError::Budget { seed, source })?;
    let eval = evaluate(&navs, &d.truth).map_err(|source| ScenarioAccuracyError::Eval { seed, source })?;
    let check = |navs: &[NavState]| {
        windows
            .iter()
            .map(|iv| outage_check(navs, &d.truth, *iv, run.b_g_rad_s))
            .collect::<Result<Vec<_>, _>>()
            .map_err(|source| ScenarioAccuracyError::Outage { seed, source })
    };
    let outages = check(&navs)?;
    let (mut smoothed_eval, mut smoothed_outages) = (None, Vec::new());
    if run.smoothed {
        let s = smooth(&prep, &base, &SmoothOptions { every_n: 20, ..SmoothOptions::default() })
            .map_err(|source| ScenarioAccuracyError::Smooth { seed, source })?;
        let sn = s.smoothed_navs();
        smoothed_eval = Some(evaluate(&sn, &d.truth).map_err(|source| ScenarioAccuracyError::Eval { seed, source })?);
        smoothed_outages = check(&sn)?;
    }
    Ok(SeedResult {
        seed,
        sync_delay_ms,
        eval,
        outages,
        budgets,
        smoothed_eval,
        smoothed_outages,
        navs,
        truth: d.truth,
    })
}

/// Run the forward filter over `prep` keeping its state at 10 Hz (every 20th used step), and
/// the error budget of each window of `windows` (filter time, s; in time order): P₀ at the
/// first used step at or past the window's start, the trace replayed until one step (50 ms)
/// before its end, where the first fix after an outage is due, or the drive's end.
pub fn run_with_budgets(
    prep: &PreparedDrive,
    params: &FilterParams,
    windows: &[[f64; 2]],
) -> (CandidateMetrics, Vec<NavState>, Vec<Result<ErrorBudget, BudgetError>>) {
    let mut navs = Vec::new();
    let mut k = 0usize;
    // the window being budgeted (index into `windows`) and its replay
    let mut next = 0usize;
    let mut replay: Option<BudgetReplay> = None;
    let mut budgets: Vec<Result<ErrorBudget, BudgetError>> = Vec::new();
    let m = run_instance_recording(prep, params, &RunOptions::default(), &mut |f| {
        k += 1;
        if k == 20 {
            k = 0;
            navs.push(f.nav_state());
        }
        let t = f.time_s();
        if let Some(r) = replay.as_mut() {
            let n = f.trace_len();
            let buf = f.take_trace_buffer();
            for e in &buf[..n] {
                r.push(e);
            }
            f.set_trace_buffer(buf);
            // stop one step before the first fix after the outage reaches the filter
            if t >= windows[next][1] - 0.05 {
                f.set_trace(false);
                budgets.push(replay.take().expect("a replay").finish(Some(f.covariance())));
                next += 1;
            }
        } else if next < windows.len() && t >= windows[next][0] {
            if t >= windows[next][1] - 0.05 {
                next += 1; // a window shorter than a step: nothing to budget
            } else {
                replay = Some(BudgetReplay::new(f.covariance(), t));
                f.set_trace(true);
            }
        }
    });
    if let Some(r) = replay.take() {
        // the drive ended inside the window
        budgets.push(r.finish(None));
    }
    (m, navs, budgets)
}

/// Every seed's result, and the table over them.
#[derive(Clone, Debug, Serialize)]
pub struct SeedTable {
    pub scenario: String,
    pub rows: Vec<SeedResult>,
}

/// Run `seeds` (empty: the scenario's own seed once), calling `progress` after each.
pub fn run_seeds(
    run: &ScenarioAccuracy,
    seeds: &[u64],
    progress: &mut dyn FnMut(&SeedResult),
) -> Result<SeedTable, ScenarioAccuracyError> {
    let list: Vec<Option<u64>> = if seeds.is_empty() { vec![None] } else { seeds.iter().map(|s| Some(*s)).collect() };
    let mut rows = Vec::with_capacity(list.len());
    for s in list {
        let r = run_seed(run, s)?;
        progress(&r);
        rows.push(r);
    }
    Ok(SeedTable { scenario: run.scenario.clone(), rows })
}

fn yes(b: bool) -> &'static str {
    if b {
        "yes"
    } else {
        "NO"
    }
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    match v.len() {
        0 => f64::NAN,
        n if n % 2 == 1 => v[n / 2],
        n => 0.5 * (v[n / 2 - 1] + v[n / 2]),
    }
}

/// A short name of a budget source for the table's "dominant" column.
fn short(s: Source) -> &'static str {
    match s {
        Source::InitialPosition => "init pos",
        Source::InitialVelocity => "init vel",
        Source::InitialAttitude => "attitude",
        Source::GyroBias => "gyro bias",
        Source::AccelBias => "accel bias",
        Source::GyroScale => "gyro scale",
        Source::AccelScale => "accel scale",
        Source::Correlation => "correlation",
        Source::VelocityRandomWalk => "VRW",
        Source::AngleRandomWalk => "ARW",
        Source::GyroBiasInstability => "gyro BI",
        Source::AccelBiasInstability => "accel BI",
        Source::ScaleFactorInstability => "scale BI",
        Source::UpdateNoise => "update R",
    }
}

impl SeedTable {
    /// Whether the scenario has a GNSS outage (else the table is of the whole drive).
    pub fn has_outage(&self) -> bool {
        self.rows.iter().any(|r| !r.outages.is_empty())
    }
    pub fn smoothed(&self) -> bool {
        self.rows.iter().any(|r| r.smoothed_eval.is_some())
    }

    /// The per-seed table, one row per seed (the longest outage of each), and the summary.
    pub fn to_table(&self) -> String {
        let sm = self.smoothed();
        let mut s = String::new();
        if !self.has_outage() {
            s += &format!(
                "`{}` has no GNSS outage: the whole drive's horizontal (2D) error per seed instead\n",
                self.scenario
            );
            s += &format!("{:>6}{:>12}{:>12}", "seed", "2D RMSE m", "2D max m");
            if sm {
                s += &format!("{:>14}{:>14}", "smoothed RMSE", "smoothed max");
            }
            s += "\n";
            for r in &self.rows {
                s += &format!("{:>6}{:>12.3}{:>12.3}", r.seed, r.eval.position_2d_m.rmse, r.eval.position_2d_m.max);
                if let Some(e) = &r.smoothed_eval {
                    s += &format!("{:>14.3}{:>14.3}", e.position_2d_m.rmse, e.position_2d_m.max);
                }
                s += "\n";
            }
            s += &self.summary();
            return s;
        }
        s += &format!(
            "{:>6}{:>9}{:>10}{:>10}{:>9}{:>7}{:>7}{:>6}{:>10}{:>8}  {:<12}",
            "seed",
            "outage s",
            "max h m",
            "end h m",
            "eq15 m",
            "≤eq15",
            "≤4.3m",
            "≤1m",
            "budget σ",
            "end/σ",
            "dominant"
        );
        if sm {
            s += &format!("{:>12}{:>8}", "smoothed m", "≤0.3m");
        }
        s += "\n";
        for r in &self.rows {
            let Some(i) = r.main_outage() else {
                s += &format!("{:>6}  (no outage in this seed's drive)\n", r.seed);
                continue;
            };
            let o = &r.outages[i];
            let b = r.budgets.get(i);
            s += &format!(
                "{:>6}{:>9.1}{:>10.3}{:>10.3}{:>9.3}{:>7}{:>7}{:>6}",
                r.seed,
                o.duration_s,
                o.max_horizontal_m,
                SeedResult::end_horizontal_m(o),
                o.bound_m,
                yes(o.within_bound),
                yes(o.max_horizontal_m <= PAPER_TUNNEL_MAX_M),
                yes(o.max_horizontal_m <= TARGET_FORWARD_M),
            );
            match b {
                Some(b) => {
                    s += &format!(
                        "{:>10.3}{:>8.2}  {:<12}",
                        b.sigma_horizontal_m(),
                        SeedResult::end_horizontal_m(o) / b.sigma_horizontal_m(),
                        format!("{} {:.0}%", short(b.dominant()), 100.0 * b.share(b.dominant()))
                    )
                }
                None => s += &format!("{:>10}{:>8}  {:<12}", "-", "-", "-"),
            }
            if let Some(so) = r.smoothed_outages.get(i) {
                s += &format!("{:>12.3}{:>8}", so.max_horizontal_m, yes(so.max_horizontal_m <= TARGET_SMOOTHED_M));
            }
            s += "\n";
        }
        s += &self.summary();
        s
    }

    /// The summary line(s): how many seeds within each limit, worst and median; the budget's
    /// mean shares.
    pub fn summary(&self) -> String {
        let n = self.rows.len();
        if !self.has_outage() {
            let rm: Vec<f64> = self.rows.iter().map(|r| r.eval.position_2d_m.rmse).collect();
            let mx: Vec<f64> = self.rows.iter().map(|r| r.eval.position_2d_m.max).collect();
            let mut s = format!(
                "{}: {n} seed(s), whole-drive 2D RMSE median {:.3} m (worst {:.3} m), 2D max median {:.3} m (worst {:.3} m)\n",
                self.scenario,
                median(rm.clone()),
                rm.iter().cloned().fold(0.0, f64::max),
                median(mx.clone()),
                mx.iter().cloned().fold(0.0, f64::max)
            );
            let srm: Vec<f64> =
                self.rows.iter().filter_map(|r| r.smoothed_eval.as_ref().map(|e| e.position_2d_m.rmse)).collect();
            let smx: Vec<f64> =
                self.rows.iter().filter_map(|r| r.smoothed_eval.as_ref().map(|e| e.position_2d_m.max)).collect();
            if !srm.is_empty() {
                s += &format!(
                    "smoothed: 2D RMSE median {:.3} m (worst {:.3} m), 2D max median {:.3} m (worst {:.3} m)\n",
                    median(srm.clone()),
                    srm.iter().cloned().fold(0.0, f64::max),
                    median(smx.clone()),
                    smx.iter().cloned().fold(0.0, f64::max)
                );
            }
            return s;
        }
        let mains: Vec<(&SeedResult, usize)> =
            self.rows.iter().filter_map(|r| r.main_outage().map(|i| (r, i))).collect();
        let maxes: Vec<f64> = mains.iter().map(|(r, i)| r.outages[*i].max_horizontal_m).collect();
        let count = |lim: f64| maxes.iter().filter(|m| **m <= lim).count();
        let eq15 = mains.iter().filter(|(r, i)| r.outages[*i].within_bound).count();
        let (worst_seed, worst) = mains
            .iter()
            .map(|(r, i)| (r.seed, r.outages[*i].max_horizontal_m))
            .max_by(|a, b| a.1.total_cmp(&b.1))
            .unwrap_or((0, f64::NAN));
        let mut s = format!(
            "{}: max horizontal error in the outage within the paper's 4.3 m on {}/{n} seeds, within 1 m on {}/{n}, \
             within eq. 15 on {eq15}/{n}; median {:.3} m, worst {:.3} m (seed {worst_seed})\n",
            self.scenario,
            count(PAPER_TUNNEL_MAX_M),
            count(TARGET_FORWARD_M),
            median(maxes.clone()),
            worst,
        );
        if self.smoothed() {
            let sm: Vec<f64> =
                mains.iter().filter_map(|(r, i)| r.smoothed_outages.get(*i).map(|o| o.max_horizontal_m)).collect();
            s += &format!(
                "smoothed: within 0.3 m on {}/{} seeds; median {:.3} m, worst {:.3} m\n",
                sm.iter().filter(|m| **m <= TARGET_SMOOTHED_M).count(),
                sm.len(),
                median(sm.clone()),
                sm.iter().cloned().fold(0.0, f64::max)
            );
        }
        let budgets: Vec<&ErrorBudget> = mains.iter().filter_map(|(r, i)| r.budgets.get(*i)).collect();
        if !budgets.is_empty() {
            let mut shares = mean_shares(&budgets);
            shares.retain(|(s, _)| *s != Source::Correlation);
            shares.sort_by(|a, b| b.1.total_cmp(&a.1));
            let ratio: Vec<f64> = mains
                .iter()
                .filter_map(|(r, i)| {
                    r.budgets.get(*i).map(|b| SeedResult::end_horizontal_m(&r.outages[*i]) / b.sigma_horizontal_m())
                })
                .collect();
            s += &format!(
                "error budget (mean over seeds): drift dominated by {} ({:.0} % of the horizontal variance at the outage end), \
                 then {} ({:.0} %), {} ({:.0} %); actual end error / predicted 1σ: median {:.2}, RMS {:.2}\n",
                shares[0].0.name(),
                100.0 * shares[0].1,
                shares[1].0.name(),
                100.0 * shares[1].1,
                shares[2].0.name(),
                100.0 * shares[2].1,
                median(ratio.clone()),
                (ratio.iter().map(|x| x * x).sum::<f64>() / ratio.len() as f64).sqrt()
            );
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn seed_lists_parse_ranges_and_lists_in_order() {
        assert_eq!(parse_seeds("1-10").unwrap(), (1..=10).collect::<Vec<_>>());
        assert_eq!(parse_seeds("7").unwrap(), vec![7]);
        assert_eq!(parse_seeds(" 4, 1 ,9").unwrap(), vec![4, 1, 9]);
        assert_eq!(parse_seeds("1-3,7").unwrap(), vec![1, 2, 3, 7]);
    }

    #[test]
    fn bad_seed_lists_say_what_is_wrong() {
        assert_eq!(parse_seeds(""), Err(SeedListError::Empty));
        assert_eq!(parse_seeds("a"), Err(SeedListError::NotANumber("a".into())));
        assert_eq!(parse_seeds("-3"), Err(SeedListError::NotANumber("".into())));
        assert_eq!(parse_seeds("1,,2"), Err(SeedListError::NotANumber("".into())));
        assert_eq!(parse_seeds("10-1"), Err(SeedListError::Backwards("10-1".into())));
        assert_eq!(parse_seeds("1-3,2"), Err(SeedListError::Duplicate(2)));
        assert_eq!(parse_seeds("0-99999"), Err(SeedListError::TooMany));
        assert!(parse_seeds("x").unwrap_err().to_string().contains("e.g. `1-10`"));
    }

    /// The per-seed table of a short drive with an outage: one row per seed, a budget per
    /// outage, the summary counting the seeds. (The default scenario's first 200 s hold no
    /// outage, so the tunnel is cut just past the outage's start: the check needs an epoch
    /// inside it.)
    #[test]
    fn the_seed_table_has_one_row_per_seed() {
        let mut run = ScenarioAccuracy::new("tunnel");
        run.duration_s = Some(340.0);
        let t = run_seeds(&run, &[1, 2], &mut |_| {}).unwrap();
        assert_eq!(t.rows.len(), 2);
        assert_eq!(t.rows.iter().map(|r| r.seed).collect::<Vec<_>>(), vec![1, 2]);
        assert!(t.has_outage(), "{:?}", t.rows[0].outages);
        for r in &t.rows {
            assert_eq!(r.budgets.len(), r.outages.len());
            let b = &r.budgets[0];
            assert!((b.sum_of_parts_m2() - b.total_horizontal_var_m2).abs() <= 1e-9 * b.total_horizontal_var_m2);
        }
        let table = t.to_table();
        let data_rows = table.lines().filter(|l| l.trim_start().starts_with(['1', '2'])).count();
        assert_eq!(data_rows, 2, "{table}");
        assert!(table.contains("/2 seeds"), "{table}");
    }

    /// The tunnel's drive with an error-free IMU (exact increments, ideal stamps) started 1 s
    /// into the outage at the true state, every uncertainty of the filter's model near zero and
    /// no constraint updates (free inertial); `adjust` puts one error into the drive or the
    /// initial state and its σ into the filter. The budget, and the horizontal error at the end.
    fn perfect_imu_case(
        adjust: impl FnOnce(&mut egi_datasets::Drive, &mut NavState, &mut FilterParams, &mut [f64; 3]),
    ) -> (ErrorBudget, f64) {
        let mut spec = SimSpec::preset("tunnel");
        spec.error_free_imu = true;
        spec.duration_override_s = Some(345.0);
        let mut d = simulate(&spec).unwrap();
        let [w0, w1] = d.meta.gnss_outages_s[0];
        let mut nav = *d.truth.iter().find(|s| s.t_s >= w0 + 1.0).unwrap();
        let t0 = nav.t_s;
        let mut params = egi_drive_io::load::spec_sheet_params("imu1000-spec", d.meta.lever_arm_body_m.unwrap());
        params.imu_noise =
            ImuNoise { corr_time_s: params.imu_noise.corr_time_s, ..crate::budget::tests::quiet_noise() };
        // free inertial: the constraints would observe the tilt (and their R adds a part)
        params.updates.nhc_enabled = false;
        params.updates.zupt_enabled = false;
        params.updates.zihr_enabled = false;
        let mut att_std = [1e-9; 3];
        adjust(&mut d, &mut nav, &mut params, &mut att_std);
        let init = egi_kernels::InitialState::new(nav, [1e-6; 3], [1e-6; 3], att_std);
        let prep = PreparedDrive::new(&d, &params, &InitSpec::Explicit(init)).unwrap();
        let (m, navs, budgets) = run_with_budgets(&prep, &params, &[[t0, w1]]);
        assert!(m.diverged.is_none());
        let b = budgets.into_iter().next().unwrap().unwrap();
        assert!(b.end_s - b.start_s > 35.0, "{} .. {}", b.start_s, b.end_s);
        let end = crate::accuracy::error_series(&navs, &d.truth).last().copied().unwrap();
        assert!(end[0] > b.end_s - 0.2, "last compared epoch {} vs budget end {}", end[0], b.end_s);
        (b, end[1])
    }

    fn part_m(b: &ErrorBudget, s: Source) -> f64 {
        b.parts.iter().find(|p| p.source == s).unwrap().horizontal_var_m2().sqrt()
    }

    /// A perfect IMU started with a roll error of exactly its roll σ: the budget gives the
    /// drift to the initial attitude, and its 1σ is the error the drive shows (the replay is
    /// the error's own linear propagation; the true error is 1σ along P₀'s one direction).
    #[test]
    fn a_perfect_imu_with_a_tilt_error_drifts_as_its_budget_predicts() {
        let roll_err_rad = 0.01 * egi_kernels::params::DEG;
        let (b, end_m) = perfect_imu_case(|_, nav, _, att_std| {
            nav.rpy_rad[0] += roll_err_rad;
            att_std[0] = roll_err_rad;
        });
        assert_eq!(b.dominant(), Source::InitialAttitude, "{}", b.to_table(Some(end_m)));
        assert!(b.share(Source::InitialAttitude) > 0.99, "{}", b.to_table(Some(end_m)));
        // a roll error only: the attitude's part is its tilt
        let a = b.share(Source::InitialAttitude) * b.total_horizontal_var_m2;
        assert!((b.attitude_tilt_var_m2 / a - 1.0).abs() < 1e-3, "{}", b.to_table(Some(end_m)));
        assert!(b.statement().contains("(tilt 100 %, heading 0 % of it)"), "{}", b.statement());
        let att_m = part_m(&b, Source::InitialAttitude);
        assert!(end_m > 0.5, "the tilt makes a visible drift: {end_m} m");
        assert!((end_m / att_m - 1.0).abs() < 0.03, "actual {end_m:.4} m vs the attitude part's 1σ {att_m:.4} m");
    }

    /// A perfect IMU with a constant forward accelerometer bias of 20 µg added to its samples,
    /// the filter's accel-bias σ that bias: attributed to the accel bias, whose 1σ is the drift.
    #[test]
    fn a_perfect_imu_with_an_accel_bias_drifts_as_its_budget_predicts() {
        let bias_m_s2 = 20e-6 * egi_kernels::earth::G0_M_S2;
        let (b, end_m) = perfect_imu_case(|d, _, p, _| {
            let mut prev_t = d.imu[0].t_s;
            for s in d.imu.iter_mut().skip(1) {
                s.dvel_m_s[0] += bias_m_s2 * (s.t_s - prev_t);
                prev_t = s.t_s;
            }
            p.imu_noise.accel_bias_std_m_s2 = [bias_m_s2; 3];
            p.imu_noise.corr_time_s[1] = 1e9; // constant
        });
        assert_eq!(b.dominant(), Source::AccelBias, "{}", b.to_table(Some(end_m)));
        assert!(b.share(Source::AccelBias) > 0.9, "{}", b.to_table(Some(end_m)));
        // the filter's bias σ is the same on both horizontal axes, the drive's bias is on the
        // forward one only: its error is one axis' worth of the part's 1σ, 1/√2 of it
        let ba_m = part_m(&b, Source::AccelBias);
        let ratio = end_m / ba_m;
        assert!(
            (ratio - std::f64::consts::FRAC_1_SQRT_2).abs() < 0.03,
            "actual {end_m:.4} m vs the accel-bias part's 1σ {ba_m:.4} m"
        );
    }
}
