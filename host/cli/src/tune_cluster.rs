//! `egi tune` beyond one machine: `--shard I/N|auto` (one shard of the sweep's candidates),
//! `--slurm N` (a job array of the shards and a merge job, written and optionally submitted)
//! and `egi tune merge OUT`. The environment (`SLURM_ARRAY_TASK_ID`, `JOB_COMPLETION_INDEX`, …)
//! is read here only; the library takes a `Shard`. docs/cluster.md.

use std::path::{Path, PathBuf};
use std::process::Command;

use anyhow::{bail, Context, Result};
use clap::{Args, Parser, Subcommand};

use egi_host::tune::{self, TuneConfig, TuneOutcome};
use egi_tuner::shard::{self, Shard};

use crate::commands::TuneArgs;

/// The cluster flags of `egi tune`.
#[derive(Args, Debug, Default, Clone)]
pub struct ClusterArgs {
    /// Evaluate only shard I of N (0-based) of the sweep's candidates, journal under
    /// OUT/shards/I/ (resumed when it exists: a requeued task loses nothing); `egi tune merge OUT`
    /// then writes the sweep's results. `auto`: I and N from SLURM_ARRAY_TASK_ID and
    /// SLURM_ARRAY_TASK_COUNT, else JOB_COMPLETION_INDEX with --shard-count (Kubernetes).
    #[arg(long, value_name = "I/N|auto")]
    pub shard: Option<String>,
    /// The shard count for `--shard auto` under a Kubernetes indexed job (its completions).
    #[arg(long, value_name = "N")]
    pub shard_count: Option<usize>,
    /// Candidates per journalled batch of a shard (default: all of the shard's in one batch,
    /// at most 4096): a killed task loses at most one batch in progress; the results do not
    /// depend on it.
    #[arg(long, value_name = "N")]
    pub shard_batch: Option<usize>,
    /// Write OUT/sweep.sbatch (a Slurm job array of N tasks, each `egi tune … --shard auto`)
    /// and OUT/merge.sbatch (`egi tune merge OUT`, to run after the array); --submit submits both.
    #[arg(long, value_name = "N")]
    pub slurm: Option<usize>,
    /// Slurm partition of both jobs.
    #[arg(long, value_name = "P", requires = "slurm")]
    pub partition: Option<String>,
    /// Slurm time limit of each task and of the merge (e.g. 1:00:00).
    #[arg(long, value_name = "T", requires = "slurm")]
    pub time: Option<String>,
    /// CPUs of each task (also the CPU backend's threads).
    #[arg(long, value_name = "C", requires = "slurm")]
    pub cpus_per_task: Option<usize>,
    /// GPUs of each task.
    #[arg(long, value_name = "G", requires = "slurm")]
    pub gpus_per_task: Option<usize>,
    /// With --slurm: submit the array and the merge (`sbatch --parsable`, the merge with
    /// --dependency=afterok:ARRAY) and print their job ids.
    #[arg(long, requires = "slurm")]
    pub submit: bool,
    /// Set by `egi tune merge` (merge, with --partial or not), never a flag.
    #[arg(skip)]
    pub merge: Option<bool>,
}

/// Subcommands of `egi tune`.
#[derive(Subcommand, Debug)]
pub enum TuneAction {
    /// Merge the shard journals of a sharded sweep in OUT (`--shard` / `--slurm`) into what an
    /// unsharded sweep writes (leaderboard, best.toml, sensitivity), running the τ refinement,
    /// sensitivity and validation here, with the drives and arguments the shards were given.
    Merge(MergeArgs),
}

#[derive(Args, Debug)]
pub struct MergeArgs {
    /// The sweep's output directory (holding shards/sweep.json).
    pub out: PathBuf,
    /// Merge an incomplete set: the missing candidates score +∞ with the reason "not evaluated".
    #[arg(long)]
    pub partial: bool,
}

/// Flags of `egi tune` that belong to the launcher and not to the shards' command line.
const LAUNCH_FLAGS_WITH_VALUE: &[&str] =
    &["--shard", "--shard-count", "--slurm", "--partition", "--time", "--cpus-per-task", "--gpus-per-task"];
const LAUNCH_FLAGS: &[&str] = &["--submit", "--force", "-v", "-vv", "-vvv", "--verbose"];

/// The `egi tune` arguments of this process, without the launcher's flags: what every shard
/// and the merge are given.
fn sweep_args() -> Vec<String> {
    let argv: Vec<String> = std::env::args().skip(1).collect();
    let start = argv.iter().position(|a| a == "tune").map_or(0, |i| i + 1);
    let mut out = Vec::new();
    let mut it = argv[start..].iter();
    while let Some(a) = it.next() {
        let name = a.split_once('=').map_or(a.as_str(), |(n, _)| n);
        if LAUNCH_FLAGS_WITH_VALUE.contains(&name) {
            if !a.contains('=') {
                it.next();
            }
            continue;
        }
        if LAUNCH_FLAGS.contains(&a.as_str()) {
            continue;
        }
        out.push(a.clone());
    }
    out
}

fn launcher() -> Result<serde_json::Value> {
    Ok(serde_json::json!({
        "cwd": std::env::current_dir()?.display().to_string(),
        "args": sweep_args(),
        "egi": std::env::current_exe()?.display().to_string(),
    }))
}

/// The shard of `--shard` (and `--shard-count`), reading the job array's environment for
/// `auto`.
pub fn resolve_shard(arg: &str, count: Option<usize>) -> Result<Shard> {
    let env = |k: &str| std::env::var(k).ok().filter(|v| !v.is_empty());
    let num = |k: &str, v: String| v.trim().parse::<usize>().with_context(|| format!("{k}={v:?} is no number"));
    let shard = if arg != "auto" {
        arg.parse::<Shard>().map_err(anyhow::Error::msg)?
    } else if let Some(id) = env("SLURM_ARRAY_TASK_ID") {
        let id = num("SLURM_ARRAY_TASK_ID", id)?;
        let Some(n) = env("SLURM_ARRAY_TASK_COUNT") else {
            bail!("--shard auto: SLURM_ARRAY_TASK_ID is set but SLURM_ARRAY_TASK_COUNT is not (Slurm ≥ 20.02 sets it)");
        };
        let n = num("SLURM_ARRAY_TASK_COUNT", n)?;
        let min = env("SLURM_ARRAY_TASK_MIN").map(|v| num("SLURM_ARRAY_TASK_MIN", v)).transpose()?.unwrap_or(0);
        if let Some(step) = env("SLURM_ARRAY_TASK_STEP").filter(|s| s != "1") {
            bail!("--shard auto: an array with step {step}; submit --array=0-{} (what --slurm writes)", n - 1);
        }
        Shard::new(id.checked_sub(min).context("SLURM_ARRAY_TASK_ID below SLURM_ARRAY_TASK_MIN")?, n)
            .map_err(|e| anyhow::anyhow!("--shard auto (Slurm array task {id} of {n}): {e}"))?
    } else if let Some(i) = env("JOB_COMPLETION_INDEX") {
        let Some(n) = count else {
            bail!("--shard auto in a Kubernetes indexed job (JOB_COMPLETION_INDEX={i}) needs --shard-count N (the job's completions)");
        };
        Shard::new(num("JOB_COMPLETION_INDEX", i)?, n).map_err(|e| anyhow::anyhow!("--shard auto: {e}"))?
    } else {
        bail!(
            "--shard auto: neither SLURM_ARRAY_TASK_ID (a Slurm job array) nor JOB_COMPLETION_INDEX (a Kubernetes indexed job) is set; give --shard I/N"
        );
    };
    if let Some(c) = count.filter(|&c| c != shard.count) {
        bail!("--shard-count {c} disagrees with the shard count {} ({arg})", shard.count);
    }
    Ok(shard)
}

/// `egi tune merge OUT`: the `egi tune` arguments the shards were given (recorded in
/// OUT/shards/sweep.json), run from the working directory they were given in, as a merge.
pub fn merge_args(m: &MergeArgs) -> Result<TuneArgs> {
    let out = std::path::absolute(&m.out).with_context(|| format!("{}", m.out.display()))?;
    let rec = shard::read_sharded(&out).with_context(|| {
        format!("{} holds no sharded sweep (run `egi tune … --shard I/N --out {}` first)", out.display(), out.display())
    })?;
    let args: Vec<String> = rec
        .launcher
        .get("args")
        .and_then(|a| serde_json::from_value(a.clone()).ok())
        .context("shards/sweep.json records no `egi tune` arguments")?;
    if let Some(cwd) = rec.launcher.get("cwd").and_then(|c| c.as_str()) {
        std::env::set_current_dir(cwd).with_context(|| {
            format!("the shards' working directory {cwd} (relative drive paths are resolved there)")
        })?;
    }
    #[derive(Parser)]
    #[command(name = "egi tune")]
    struct Line {
        #[command(flatten)]
        a: TuneArgs,
    }
    let mut a = Line::try_parse_from(std::iter::once("egi tune".to_string()).chain(args.iter().cloned()))
        .with_context(|| format!("the recorded arguments `{}`", args.join(" ")))?
        .a;
    a.out = out;
    a.cluster.merge = Some(m.partial);
    Ok(a)
}

/// True when the existing-sweep check of `egi tune` does not apply (a shard or merge
/// continues what is in OUT; --slurm checks its own record).
pub fn continues_out(a: &ClusterArgs) -> bool {
    a.merge.is_some() || a.shard.is_some() || a.slurm.is_some()
}

/// Run what the cluster flags ask for; `Some` is an outcome for `egi tune` to print (the plain
/// sweep, or a merge), `None` means this function has printed everything.
pub fn run(a: &TuneArgs, cfg: TuneConfig) -> Result<Option<TuneOutcome>> {
    let c = &a.cluster;
    if (c.shard.is_some() || c.slurm.is_some() || c.merge.is_some()) && a.resume.is_some() {
        bail!("--resume is for an unsharded sweep; a shard resumes from its journal by itself");
    }
    if let Some(partial) = c.merge {
        let (o, m) = tune::tune_merge(cfg, partial)?;
        print!("{}", m.summary());
        return Ok(Some(o));
    }
    if let Some(arg) = &c.shard {
        if c.slurm.is_some() {
            bail!("--shard and --slurm: --slurm writes the job array whose tasks run --shard auto");
        }
        let s = resolve_shard(arg, c.shard_count)?;
        let out = cfg.out_dir.clone();
        let (r, reason) = tune::tune_shard(cfg, s, launcher()?, c.shard_batch)?;
        println!("backend choice: {reason}");
        println!("{}", r.summary());
        let st = shard::shard_status(&out)?;
        let done = st.iter().filter(|s| s.complete).count();
        println!("{done} of {} shards complete; merge them with `egi tune merge {}`", st.len(), out.display());
        return Ok(None);
    }
    if let Some(n) = c.slurm {
        slurm(a, &cfg, n)?;
        return Ok(None);
    }
    Ok(Some(tune::tune(cfg)?))
}

/// A word for the shell, single-quoted where needed.
fn sh(s: &str) -> String {
    if !s.is_empty() && s.chars().all(|c| c.is_ascii_alphanumeric() || "-_./=:,+@%".contains(c)) {
        s.to_string()
    } else {
        format!("'{}'", s.replace('\'', r"'\''"))
    }
}

/// The two batch scripts of a sharded sweep over `n` tasks.
pub struct SlurmScripts {
    pub sweep: String,
    pub merge: String,
}

pub fn slurm_scripts(c: &ClusterArgs, n: usize, egi: &Path, cwd: &Path, out: &Path, args: &[String]) -> SlurmScripts {
    let tag = out.file_name().map_or("sweep".into(), |f| f.to_string_lossy().into_owned());
    let mut common = String::new();
    if let Some(p) = &c.partition {
        common += &format!("#SBATCH --partition={p}\n");
    }
    if let Some(t) = &c.time {
        common += &format!("#SBATCH --time={t}\n");
    }
    if let Some(k) = c.cpus_per_task {
        common += &format!("#SBATCH --cpus-per-task={k}\n");
    }
    if let Some(g) = c.gpus_per_task {
        common += &format!("#SBATCH --gpus-per-task={g}\n");
    }
    let head = |name: &str, log: &str| {
        format!(
            "#!/bin/bash\n#SBATCH --job-name={name}\n#SBATCH --ntasks=1\n#SBATCH --requeue\n#SBATCH --open-mode=append\n#SBATCH --chdir={}\n#SBATCH --output={}\n{common}",
            sh(&cwd.display().to_string()),
            sh(&out.join("logs").join(log).display().to_string()),
        )
    };
    let words: Vec<String> = args.iter().map(|a| sh(a)).collect();
    let egi_s = sh(&egi.display().to_string());
    let sweep = format!(
        "{}#SBATCH --array=0-{last}\n\
         # Written by `egi tune --slurm {n}` (docs/cluster.md): shard I of {n} of the sweep in each\n\
         # array task. A requeued task (preemption, node failure, `scontrol requeue`) resumes from\n\
         # its journal OUT/shards/I/journal.jsonl and loses no finished candidate.\n\
         set -u\n\
         if [ -n \"${{SLURM_CPUS_PER_TASK:-}}\" ]; then export RAYON_NUM_THREADS=\"$SLURM_CPUS_PER_TASK\"; fi\n\
         echo \"$(date -Is) array task ${{SLURM_ARRAY_TASK_ID}} of ${{SLURM_ARRAY_TASK_COUNT}} on $(hostname), restart ${{SLURM_RESTART_COUNT:-0}}\"\n\
         {egi_s} tune {} --shard auto\n\
         rc=$?\n\
         # egi died of a signal (killed, out of memory): requeue this task, at most 3 times\n\
         if [ \"$rc\" -gt 128 ] && [ \"${{SLURM_RESTART_COUNT:-0}}\" -lt 3 ]; then\n\
         \x20 echo \"$(date -Is) egi exited with $rc: requeueing ${{SLURM_ARRAY_JOB_ID}}_${{SLURM_ARRAY_TASK_ID}}\"\n\
         \x20 scontrol requeue \"${{SLURM_ARRAY_JOB_ID}}_${{SLURM_ARRAY_TASK_ID}}\"\n\
         fi\n\
         exit \"$rc\"\n",
        head(&format!("egi-tune-{tag}"), "shard-%a.log"),
        words.join(" "),
        last = n - 1,
    );
    let merge = format!(
        "{}# Written by `egi tune --slurm {n}`: run after every array task succeeded\n\
         # (sbatch --dependency=afterok:ARRAY_JOB_ID); τ refinement and sensitivity run here.\n\
         set -u\n\
         if [ -n \"${{SLURM_CPUS_PER_TASK:-}}\" ]; then export RAYON_NUM_THREADS=\"$SLURM_CPUS_PER_TASK\"; fi\n\
         exec {egi_s} tune merge {}\n",
        head(&format!("egi-merge-{tag}"), "merge.log"),
        sh(&out.display().to_string()),
    );
    SlurmScripts { sweep, merge }
}

fn slurm(a: &TuneArgs, cfg: &TuneConfig, n: usize) -> Result<()> {
    if n == 0 {
        bail!("--slurm: the task count must be ≥ 1");
    }
    let out = std::path::absolute(&cfg.out_dir)?;
    if a.force && out.exists() {
        std::fs::remove_dir_all(&out).with_context(|| format!("removing {}", out.display()))?;
    }
    let l = launcher()?;
    let rec = tune::register_sharded(cfg, n, l)?;
    std::fs::create_dir_all(out.join("logs"))?;
    let egi = std::env::current_exe()?;
    let cwd = std::env::current_dir()?;
    let args: Vec<String> =
        rec.launcher.get("args").and_then(|v| serde_json::from_value(v.clone()).ok()).unwrap_or_else(sweep_args);
    let s = slurm_scripts(&a.cluster, n, &egi, &cwd, &out, &args);
    let (sp, mp) = (out.join("sweep.sbatch"), out.join("merge.sbatch"));
    std::fs::write(&sp, &s.sweep).with_context(|| format!("writing {}", sp.display()))?;
    std::fs::write(&mp, &s.merge).with_context(|| format!("writing {}", mp.display()))?;
    let mode = match rec.mode {
        shard::ShardMode::Partition => "candidates by id mod N",
        shard::ShardMode::Islands => "CMA-ES islands with derived seeds",
    };
    println!("wrote {} ({n} array tasks, {mode}) and {}", sp.display(), mp.display());
    if !a.cluster.submit {
        println!(
            "submit with:\n  jid=$(sbatch --parsable {}) && sbatch --dependency=afterok:${{jid%%;*}} {}",
            sh(&sp.display().to_string()),
            sh(&mp.display().to_string())
        );
        return Ok(());
    }
    let sbatch = |extra: &[String], script: &Path| -> Result<String> {
        let o = Command::new("sbatch").arg("--parsable").args(extra).arg(script).output().with_context(|| {
            format!("running sbatch (is Slurm installed here?); the scripts are in {}", out.display())
        })?;
        if !o.status.success() {
            bail!("sbatch {}: {}", script.display(), String::from_utf8_lossy(&o.stderr).trim());
        }
        let text = String::from_utf8_lossy(&o.stdout);
        Ok(text.trim().split(';').next().unwrap_or("").to_string())
    };
    let array = sbatch(&[], &sp)?;
    let merge = sbatch(&[format!("--dependency=afterok:{array}")], &mp)?;
    println!("array job: {array}");
    println!("merge job: {merge}");
    println!("follow them with:");
    println!("  squeue -j {array},{merge}");
    println!("  sacct -j {array},{merge} --format=JobID,JobName,State,ExitCode,Elapsed,NodeList");
    println!("logs in {}; results in {} once job {merge} has finished", out.join("logs").display(), out.display());
    Ok(())
}
