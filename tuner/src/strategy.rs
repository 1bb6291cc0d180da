//! Search strategies over the normalised cube [0,1]^d: grid, Sobol (Owen-scrambled, seeded),
//! Latin hypercube, and CMA-ES with a whole population per batch. All are deterministic for
//! a given spec and seed, which is what makes `resume` exact: a resumed sweep rebuilds its
//! strategy and replays the journal's scores into it.

use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::cmaes::CmaEs;
use crate::space::SearchSpace;

/// Which strategy, with its budget.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", tag = "kind")]
pub enum StrategySpec {
    /// Full factorial grid; each free parameter has `levels` levels unless the space gives
    /// its own (`levels = n` in its table). One level = the middle of the range.
    Grid { levels: usize },
    /// The first `candidates` points of an Owen-scrambled Sobol sequence (≤ 65 536).
    Sobol { candidates: usize },
    /// A Latin hypercube of `candidates` points.
    Lhs { candidates: usize },
    /// CMA-ES: ⌈candidates / population⌉ generations (fewer when it converges), starting
    /// from the base config's point (clamped into the box), step `sigma0` (normalised).
    Cmaes { candidates: usize, population: Option<usize>, sigma0: f64 },
}

/// Largest Sobol sample count `sobol_burley` supports.
pub const SOBOL_MAX: usize = 1 << 16;
/// Largest grid a sweep accepts.
pub const GRID_MAX: usize = 10_000_000;

/// A strategy by name, before its budget and the space's dimension are known (the CLI's
/// `--strategy`); [`StrategyKind::spec`] makes the [`StrategySpec`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum StrategyKind {
    Grid,
    #[default]
    Sobol,
    Lhs,
    Cmaes,
}

impl std::str::FromStr for StrategyKind {
    type Err = String;
    /// grid | sobol | lhs | cmaes (or cma-es).
    fn from_str(name: &str) -> Result<Self, String> {
        match name {
            "grid" => Ok(StrategyKind::Grid),
            "sobol" => Ok(StrategyKind::Sobol),
            "lhs" => Ok(StrategyKind::Lhs),
            "cmaes" | "cma-es" => Ok(StrategyKind::Cmaes),
            _ => Err(format!("unknown strategy `{name}` (known: grid, sobol, lhs, cmaes)")),
        }
    }
}

impl StrategyKind {
    /// The spec for a candidate budget over `dims` free parameters; for `grid`, the levels
    /// per parameter are the largest L with L^dims ≤ candidates (at least 2).
    pub fn spec(self, candidates: usize, dims: usize) -> StrategySpec {
        match self {
            StrategyKind::Grid => {
                let mut l = 2usize;
                while dims > 0 && (l + 1).checked_pow(dims as u32).is_some_and(|n| n <= candidates) {
                    l += 1;
                }
                StrategySpec::Grid { levels: l }
            }
            StrategyKind::Sobol => StrategySpec::Sobol { candidates },
            StrategyKind::Lhs => StrategySpec::Lhs { candidates },
            StrategyKind::Cmaes => StrategySpec::Cmaes { candidates, population: None, sigma0: 0.3 },
        }
    }
}

impl StrategySpec {
    /// From a CLI name and a candidate budget ([`StrategyKind`] parsed, then
    /// [`StrategyKind::spec`]).
    pub fn from_name(name: &str, candidates: usize, dims: usize) -> Result<Self, String> {
        Ok(name.parse::<StrategyKind>()?.spec(candidates, dims))
    }

    pub fn name(&self) -> &'static str {
        match self {
            StrategySpec::Grid { .. } => "grid",
            StrategySpec::Sobol { .. } => "sobol",
            StrategySpec::Lhs { .. } => "lhs",
            StrategySpec::Cmaes { .. } => "cmaes",
        }
    }

    /// Checks the budget against the space; the message names the bad field.
    pub fn validate(&self, space: &SearchSpace) -> Result<(), String> {
        let d = space.dims();
        if d == 0 {
            return Err("the search space has no free parameter".into());
        }
        match *self {
            StrategySpec::Grid { levels } => {
                if levels == 0 {
                    return Err("grid levels must be ≥ 1".into());
                }
                let n = grid_levels(space, levels).iter().try_fold(1usize, |a, &l| a.checked_mul(l));
                match n {
                    Some(n) if n <= GRID_MAX => Ok(()),
                    _ => Err(format!("the grid has more than {GRID_MAX} points; lower the levels")),
                }
            }
            StrategySpec::Sobol { candidates } => {
                if candidates == 0 || candidates > SOBOL_MAX {
                    return Err(format!("sobol candidates must be in 1..={SOBOL_MAX}, got {candidates}"));
                }
                if d > sobol_burley::NUM_DIMENSIONS as usize {
                    return Err(format!("sobol supports at most {} dimensions", sobol_burley::NUM_DIMENSIONS));
                }
                Ok(())
            }
            StrategySpec::Lhs { candidates } => {
                if candidates == 0 {
                    return Err("lhs candidates must be ≥ 1".into());
                }
                Ok(())
            }
            StrategySpec::Cmaes { candidates, population, sigma0 } => {
                if candidates == 0 {
                    return Err("cmaes candidates must be ≥ 1".into());
                }
                if population.is_some_and(|p| p < 2) {
                    return Err("cmaes population must be ≥ 2".into());
                }
                if !(sigma0 > 0.0 && sigma0 <= 1.0) {
                    return Err(format!("cmaes sigma0 must be in (0, 1], got {sigma0}"));
                }
                Ok(())
            }
        }
    }
}

fn grid_levels(space: &SearchSpace, default: usize) -> Vec<usize> {
    space.params().iter().filter(|p| p.is_free()).map(|p| p.levels.unwrap_or(default)).collect()
}

/// A strategy in ask/tell form.
pub trait Strategy {
    /// Next points to evaluate (at most `max` for the sampling strategies; one population for
    /// CMA-ES); `None` when the strategy is done.
    fn ask(&mut self, max: usize) -> Option<Vec<Vec<f64>>>;
    /// Scores of the points of the last `ask`, same order (lower is better, +∞ allowed).
    fn tell(&mut self, points: &[Vec<f64>], scores: &[f64]);
    /// Expected number of points in total (for the progress bar).
    fn total_hint(&self) -> usize;
    /// State for the state file (informational).
    fn snapshot(&self) -> serde_json::Value;
}

/// Build the strategy of `spec` for `space`. `start` is the normalised base point (CMA-ES
/// starts there).
pub fn build(spec: &StrategySpec, space: &SearchSpace, start: &[f64], seed: u64) -> Box<dyn Strategy> {
    match *spec {
        StrategySpec::Grid { levels } => Box::new(Grid::new(grid_levels(space, levels))),
        StrategySpec::Sobol { candidates } => Box::new(Sobol { dims: space.dims(), n: candidates, next: 0, seed }),
        StrategySpec::Lhs { candidates } => Box::new(Lhs::new(space.dims(), candidates, seed)),
        StrategySpec::Cmaes { candidates, population, sigma0 } => {
            let es = CmaEs::new(start, sigma0, population, seed);
            Box::new(Cmaes { es, budget: candidates, used: 0, done: false })
        }
    }
}

pub struct Grid {
    levels: Vec<usize>,
    total: usize,
    next: usize,
}

impl Grid {
    pub fn new(levels: Vec<usize>) -> Self {
        let total = levels.iter().product();
        Grid { levels, total, next: 0 }
    }
    fn point(&self, mut k: usize) -> Vec<f64> {
        // Last dimension fastest.
        let mut p = vec![0.0; self.levels.len()];
        for (i, &l) in self.levels.iter().enumerate().rev() {
            let j = k % l;
            k /= l;
            p[i] = if l == 1 { 0.5 } else { j as f64 / (l - 1) as f64 };
        }
        p
    }
}

impl Strategy for Grid {
    fn ask(&mut self, max: usize) -> Option<Vec<Vec<f64>>> {
        if self.next >= self.total {
            return None;
        }
        let end = (self.next + max.max(1)).min(self.total);
        let pts = (self.next..end).map(|k| self.point(k)).collect();
        self.next = end;
        Some(pts)
    }
    fn tell(&mut self, _: &[Vec<f64>], _: &[f64]) {}
    fn total_hint(&self) -> usize {
        self.total
    }
    fn snapshot(&self) -> serde_json::Value {
        serde_json::json!({ "levels": self.levels, "next": self.next })
    }
}

pub struct Sobol {
    dims: usize,
    n: usize,
    next: usize,
    seed: u64,
}

impl Strategy for Sobol {
    fn ask(&mut self, max: usize) -> Option<Vec<Vec<f64>>> {
        if self.next >= self.n {
            return None;
        }
        let end = (self.next + max.max(1)).min(self.n);
        let seed = (self.seed ^ (self.seed >> 32)) as u32;
        let pts = (self.next..end)
            .map(|i| (0..self.dims).map(|d| sobol_burley::sample(i as u32, d as u32, seed) as f64).collect())
            .collect();
        self.next = end;
        Some(pts)
    }
    fn tell(&mut self, _: &[Vec<f64>], _: &[f64]) {}
    fn total_hint(&self) -> usize {
        self.n
    }
    fn snapshot(&self) -> serde_json::Value {
        serde_json::json!({ "next": self.next, "seed": self.seed })
    }
}

pub struct Lhs {
    points: Vec<Vec<f64>>,
    next: usize,
}

impl Lhs {
    pub fn new(dims: usize, n: usize, seed: u64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut points = vec![vec![0.0; dims]; n];
        for d in 0..dims {
            let mut strata: Vec<usize> = (0..n).collect();
            strata.shuffle(&mut rng);
            for (p, s) in points.iter_mut().zip(strata) {
                p[d] = (s as f64 + rng.random::<f64>()) / n as f64;
            }
        }
        Lhs { points, next: 0 }
    }
}

impl Strategy for Lhs {
    fn ask(&mut self, max: usize) -> Option<Vec<Vec<f64>>> {
        if self.next >= self.points.len() {
            return None;
        }
        let end = (self.next + max.max(1)).min(self.points.len());
        let pts = self.points[self.next..end].to_vec();
        self.next = end;
        Some(pts)
    }
    fn tell(&mut self, _: &[Vec<f64>], _: &[f64]) {}
    fn total_hint(&self) -> usize {
        self.points.len()
    }
    fn snapshot(&self) -> serde_json::Value {
        serde_json::json!({ "next": self.next })
    }
}

struct Cmaes {
    es: CmaEs,
    budget: usize,
    used: usize,
    done: bool,
}

/// CMA-ES stops when its largest step falls below this (normalised units).
const CMA_TOL_X: f64 = 1e-9;

impl Strategy for Cmaes {
    fn ask(&mut self, _max: usize) -> Option<Vec<Vec<f64>>> {
        if self.done || self.used >= self.budget || self.es.max_std() < CMA_TOL_X {
            return None;
        }
        let mut pop = self.es.ask();
        pop.truncate((self.budget - self.used).max(2).min(pop.len()));
        self.used += pop.len();
        Some(pop)
    }
    fn tell(&mut self, points: &[Vec<f64>], scores: &[f64]) {
        if scores.iter().all(|s| !s.is_finite()) {
            // Nothing to rank: CMA-ES cannot move. Stop rather than wander.
            self.done = true;
            return;
        }
        self.es.tell(points, scores);
    }
    fn total_hint(&self) -> usize {
        self.budget
    }
    fn snapshot(&self) -> serde_json::Value {
        serde_json::to_value(self.es.snapshot()).unwrap_or_default()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grid_enumerates_every_level_combination() {
        let mut g = Grid::new(vec![3, 1, 2]);
        let mut all = Vec::new();
        while let Some(b) = g.ask(4) {
            assert!(b.len() <= 4);
            all.extend(b);
        }
        assert_eq!(all.len(), 6);
        let mut dedup = all.clone();
        dedup.sort_by(|a, b| a.partial_cmp(b).unwrap());
        dedup.dedup();
        assert_eq!(dedup.len(), 6);
        assert!(all.iter().all(|p| p[1] == 0.5));
        assert!(all.iter().any(|p| p[0] == 0.0) && all.iter().any(|p| p[0] == 1.0));
    }

    #[test]
    fn lhs_hits_every_stratum_once() {
        let n = 37;
        let mut l = Lhs::new(3, n, 5);
        let pts = l.ask(1000).unwrap();
        for d in 0..3 {
            let mut s: Vec<usize> = pts.iter().map(|p| (p[d] * n as f64).floor() as usize).collect();
            s.sort();
            assert_eq!(s, (0..n).collect::<Vec<_>>());
        }
    }

    #[test]
    fn sobol_is_seeded_and_fills_the_cube() {
        let mut a = Sobol { dims: 2, n: 256, next: 0, seed: 1 };
        let mut b = Sobol { dims: 2, n: 256, next: 0, seed: 2 };
        let pa = a.ask(256).unwrap();
        assert_ne!(pa, b.ask(256).unwrap());
        // Every cell of a 16×16 grid holds exactly one point (a (0,m,2)-net property).
        let mut cells = vec![0; 256];
        for p in &pa {
            cells[(p[0] * 16.0) as usize * 16 + (p[1] * 16.0) as usize] += 1;
        }
        assert!(cells.iter().all(|&c| c == 1));
    }
}
