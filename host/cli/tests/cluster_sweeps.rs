//! Sweeps beyond one machine (docs/cluster.md), through the `egi` binary.
//!
//! Without Slurm (always run): the shards of a sweep run one after another by hand
//! (`egi tune … --shard I/4`) and `egi tune merge OUT` give the unsharded sweep's leaderboard,
//! sensitivity table and best.toml bit for bit, for Sobol and grid on a 120-s simulated drive;
//! duplicate journal lines count once; a missing shard is named with its missing candidates and
//! nothing is merged; a shard given a different drive file is refused; `--shard auto` reads the
//! Slurm and Kubernetes variables; `--slurm` writes the two batch scripts.
//!
//! With Slurm (`a_slurm_job_array_…`): a one-node cluster is started by hand in a temporary
//! directory (munged, slurmctld and slurmd as root, per /work/shared/design/slurm-single-node.md),
//! `egi tune --slurm 4 --submit` runs a 4-task array and its merge job over the default drive,
//! one task is requeued (`scontrol requeue`) after its first batch, and the merged leaderboard
//! is compared with the unsharded run. The test installs nothing: it needs Slurm and munge
//! installed (`.ci/run` installs them) and root. Under `CI=true` a missing `sbatch` (or not
//! being root) fails it; elsewhere it prints that it did not run and passes, and then only the
//! no-Slurm tests above have checked anything.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::{Duration, Instant};

fn egi(dir: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_egi"))
        .current_dir(dir)
        .args(args)
        .env_remove("SLURM_ARRAY_TASK_ID")
        .env_remove("SLURM_ARRAY_TASK_COUNT")
        .env_remove("JOB_COMPLETION_INDEX")
        .output()
        .expect("run egi")
}

fn ok(o: &Output) -> String {
    let out = String::from_utf8_lossy(&o.stdout).into_owned();
    assert!(o.status.success(), "egi failed:\n{out}\n{}", String::from_utf8_lossy(&o.stderr));
    out
}

fn failed(o: &Output) -> String {
    assert!(!o.status.success(), "egi should have failed:\n{}", String::from_utf8_lossy(&o.stdout));
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn read(p: &Path) -> String {
    std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

fn assert_same_results(a: &Path, b: &Path) {
    for f in ["leaderboard.csv", "leaderboard.json", "sensitivity.csv"] {
        assert_eq!(read(&a.join(f)), read(&b.join(f)), "{f} of {} and {} differ", a.display(), b.display());
    }
    let best = |d: &Path| {
        read(&d.join("best.toml")).lines().filter(|l| !l.starts_with("created_unix_s")).collect::<Vec<_>>().join("\n")
    };
    assert_eq!(best(a), best(b), "best.toml differs");
}

const SPACE3: &str = "[arw_deg_sqrt_h]\nmin = 0.003\nmax = 0.3\nscale = \"log\"\n\
                      [gnss_std_scale]\nmin = 0.3\nmax = 10.0\nscale = \"log\"\n\
                      [imu_time_offset_ms]\nmin = -20\nmax = 20\n";
const SPACE2: &str = "[arw_deg_sqrt_h]\nmin = 0.003\nmax = 0.3\nscale = \"log\"\n\
                      [gnss_std_scale]\nmin = 0.3\nmax = 10.0\nscale = \"log\"\n";

/// A scratch folder with a 120-s simulated open-sky drive and the 3-parameter space.
fn workdir(name: &str) -> tempfile::TempDir {
    let d = tempfile::Builder::new().prefix(&format!("egi-cluster-{name}-")).tempdir().unwrap();
    std::fs::write(d.path().join("space.toml"), SPACE3).unwrap();
    ok(&egi(d.path(), &["simulate", "--scenario", "open-sky", "--duration-s", "120", "--out", "short.mcap"]));
    d
}

fn sweep_args<'a>(strategy: &'a str, candidates: &'a str, out: &'a str) -> Vec<&'a str> {
    vec![
        "tune",
        "short.mcap",
        "--space",
        "space.toml",
        "--backend",
        "cpu",
        "--strategy",
        strategy,
        "--candidates",
        candidates,
        "--out",
        out,
    ]
}

#[test]
fn shards_run_by_hand_merge_into_the_unsharded_sweep_bit_for_bit_for_sobol_and_grid() {
    let d = workdir("by-hand");
    for (strategy, n) in [("sobol", "16"), ("grid", "8")] {
        let whole = format!("whole-{strategy}");
        let sharded = format!("sharded-{strategy}");
        ok(&egi(d.path(), &sweep_args(strategy, n, &whole)));
        for i in 0..4 {
            let shard = format!("{i}/4");
            let mut a = sweep_args(strategy, n, &sharded);
            a.extend(["--shard", &shard, "--shard-batch", "2"]);
            let out = ok(&egi(d.path(), &a));
            assert!(out.contains(&format!("shard {i}/4 (partition)")), "{out}");
        }
        let out = ok(&egi(d.path(), &["tune", "merge", &sharded]));
        assert!(out.contains("merged 4 shards (partition)"), "{out}");
        assert_same_results(&d.path().join(&whole), &d.path().join(&sharded));

        // a requeued task that wrote its batches again: counted once, same results (the
        // merge resumes its own journal, so nothing is evaluated again)
        let j = d.path().join(&sharded).join("shards/0/journal.jsonl");
        let text = read(&j);
        std::fs::write(&j, format!("{text}{text}")).unwrap();
        let out = ok(&egi(d.path(), &["tune", "merge", &sharded]));
        let dups = text.lines().map(|l| l.matches("\"id\":").count()).sum::<usize>();
        assert!(out.contains(&format!("{dups} duplicate journal entries counted once")), "{out}");
        assert_same_results(&d.path().join(&whole), &d.path().join(&sharded));
    }
}

#[test]
fn a_merge_with_a_missing_shard_names_it_and_merges_nothing() {
    let d = workdir("missing");
    for i in [0, 1, 3] {
        let shard = format!("{i}/4");
        let mut a = sweep_args("sobol", "16", "out");
        a.extend(["--shard", &shard]);
        ok(&egi(d.path(), &a));
    }
    let err = failed(&egi(d.path(), &["tune", "merge", "out"]));
    assert!(err.contains("1 of 4 shards are incomplete: shard 2 (no journal, 4 of its 4 candidates missing)"), "{err}");
    assert!(!d.path().join("out/leaderboard.csv").exists());
    let out = ok(&egi(d.path(), &["tune", "merge", "out", "--partial"]));
    assert!(out.contains("4 candidates missing (--partial)"), "{out}");
    assert_eq!(read(&d.path().join("out/leaderboard.csv")).matches("not evaluated: shard 2 of 4").count(), 4);
}

#[test]
fn a_shard_given_a_different_drive_file_is_refused() {
    let d = workdir("drive");
    let mut a = sweep_args("sobol", "8", "out");
    a.extend(["--shard", "0/2"]);
    ok(&egi(d.path(), &a));
    // another drive under the same name
    ok(&egi(d.path(), &["simulate", "--scenario", "open-sky", "--duration-s", "121", "--out", "short.mcap"]));
    let mut a = sweep_args("sobol", "8", "out");
    a.extend(["--shard", "1/2"]);
    let err = failed(&egi(d.path(), &a));
    assert!(
        err.contains("drive 0 (short.mcap, short.mcap): its SHA-256 is") && err.contains("a different file"),
        "{err}"
    );
    assert!(!d.path().join("out/shards/1/journal.jsonl").exists());
    let err = failed(&egi(d.path(), &["tune", "merge", "out"]));
    assert!(err.contains("a different file"), "{err}");
}

#[test]
fn shard_auto_reads_the_slurm_and_kubernetes_variables() {
    let d = workdir("auto");
    let run = |env: &[(&str, &str)], extra: &[&str]| {
        let mut c = Command::new(env!("CARGO_BIN_EXE_egi"));
        c.current_dir(d.path()).args(sweep_args("sobol", "8", "out")).args(["--shard", "auto"]).args(extra);
        for k in ["SLURM_ARRAY_TASK_ID", "SLURM_ARRAY_TASK_COUNT", "SLURM_ARRAY_TASK_MIN", "JOB_COMPLETION_INDEX"] {
            c.env_remove(k);
        }
        c.envs(env.iter().copied()).output().unwrap()
    };
    let out =
        ok(&run(&[("SLURM_ARRAY_TASK_ID", "1"), ("SLURM_ARRAY_TASK_COUNT", "2"), ("SLURM_ARRAY_TASK_MIN", "0")], &[]));
    assert!(out.contains("shard 1/2"), "{out}");
    let err = failed(&run(&[("JOB_COMPLETION_INDEX", "0")], &[]));
    assert!(err.contains("needs --shard-count"), "{err}");
    let out = ok(&run(&[("JOB_COMPLETION_INDEX", "0")], &["--shard-count", "2"]));
    assert!(out.contains("shard 0/2") && out.contains("2 of 2 shards complete"), "{out}");
    let err = failed(&run(&[], &[]));
    assert!(err.contains("neither SLURM_ARRAY_TASK_ID"), "{err}");
    ok(&egi(d.path(), &["tune", "merge", "out"]));
}

#[test]
fn slurm_writes_a_requeueable_array_and_a_merge_job() {
    let d = workdir("scripts");
    let mut a = sweep_args("sobol", "8", "out");
    a.extend([
        "--slurm",
        "4",
        "--partition",
        "gpu",
        "--time",
        "0:30:00",
        "--cpus-per-task",
        "8",
        "--gpus-per-task",
        "1",
        "-v",
    ]);
    let out = ok(&egi(d.path(), &a));
    assert!(out.contains("sbatch --dependency=afterok:"), "{out}");
    let s = read(&d.path().join("out/sweep.sbatch"));
    for want in [
        "#SBATCH --array=0-3",
        "#SBATCH --requeue",
        "#SBATCH --partition=gpu",
        "#SBATCH --time=0:30:00",
        "#SBATCH --cpus-per-task=8",
        "#SBATCH --gpus-per-task=1",
        "--out out --shard auto",
        "scontrol requeue",
    ] {
        assert!(s.contains(want), "{want:?} missing from\n{s}");
    }
    let line = s.lines().find(|l| l.contains("--shard auto")).unwrap();
    assert!(!line.contains("--slurm") && !line.contains(" -v ") && !line.contains("--partition"), "{line}");
    let m = read(&d.path().join("out/merge.sbatch"));
    assert!(m.contains(" tune merge ") && m.contains("#SBATCH --partition=gpu"), "{m}");
    assert!(d.path().join("out/shards/sweep.json").exists());
}

// ---- with Slurm -------------------------------------------------------------------------------

/// A one-node Slurm cluster in a temporary directory, stopped (by the pids in its pid files)
/// when dropped.
struct Cluster {
    dir: tempfile::TempDir,
    conf: PathBuf,
}

impl Cluster {
    fn start() -> Cluster {
        let dir = tempfile::Builder::new().prefix("egi-slurm-").tempdir().unwrap();
        let p = dir.path();
        let m = p.join("munge");
        std::fs::create_dir_all(&m).unwrap();
        std::fs::write(
            m.join("munge.key"),
            (0..1024).map(|i| (i * 7919 % 251) as u8 ^ std::process::id() as u8).collect::<Vec<u8>>(),
        )
        .unwrap();
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(p, std::fs::Permissions::from_mode(0o700)).unwrap();
        std::fs::set_permissions(&m, std::fs::Permissions::from_mode(0o700)).unwrap();
        std::fs::set_permissions(m.join("munge.key"), std::fs::Permissions::from_mode(0o400)).unwrap();
        let sock = m.join("munge.socket");
        let st = Command::new("/usr/sbin/munged")
            .arg("--force")
            .arg(format!("--socket={}", sock.display()))
            .arg(format!("--key-file={}", m.join("munge.key").display()))
            .arg(format!("--pid-file={}", m.join("munged.pid").display()))
            .arg(format!("--log-file={}", m.join("munged.log").display()))
            .arg(format!("--seed-file={}", m.join("munged.seed").display()))
            .status()
            .expect("munged");
        assert!(st.success(), "munged did not start");
        let host =
            String::from_utf8(Command::new("hostname").arg("-s").output().unwrap().stdout).unwrap().trim().to_string();
        let cpus = std::thread::available_parallelism().map_or(1, |n| n.get());
        let mem_kb: u64 = read(Path::new("/proc/meminfo"))
            .lines()
            .find_map(|l| l.strip_prefix("MemTotal:").map(|v| v.trim().trim_end_matches("kB").trim().parse().unwrap()))
            .unwrap();
        let port = 30000 + (std::process::id() % 10000) * 2;
        for d in ["state", "spool", "log"] {
            std::fs::create_dir_all(p.join(d)).unwrap();
        }
        let conf = p.join("slurm.conf");
        let pd = p.display();
        std::fs::write(
            &conf,
            format!(
                "ClusterName=egitest\nSlurmctldHost={host}\nSlurmctldPort={port}\nSlurmdPort={}\n\
                 AuthType=auth/munge\nCredType=cred/munge\nAuthInfo=socket={}\nSlurmUser=root\nSlurmdUser=root\n\
                 StateSaveLocation={pd}/state\nSlurmdSpoolDir={pd}/spool\nSlurmctldPidFile={pd}/slurmctld.pid\n\
                 SlurmdPidFile={pd}/slurmd.pid\nSlurmctldLogFile={pd}/log/slurmctld.log\nSlurmdLogFile={pd}/log/slurmd.log\n\
                 ProctrackType=proctrack/linuxproc\nTaskPlugin=task/none\nSelectType=select/cons_tres\n\
                 SelectTypeParameters=CR_Core\nReturnToService=2\nMpiDefault=none\n\
                 NodeName={host} CPUs={cpus} RealMemory={} State=UNKNOWN\n\
                 PartitionName=debug Nodes=ALL Default=YES MaxTime=INFINITE State=UP\n",
                port + 1,
                sock.display(),
                mem_kb / 1024 * 8 / 10
            ),
        )
        .unwrap();
        let c = Cluster { dir, conf };
        for daemon in ["/usr/sbin/slurmctld", "/usr/sbin/slurmd"] {
            let st = Command::new(daemon).arg("-f").arg(&c.conf).env("SLURM_CONF", &c.conf).status().expect(daemon);
            assert!(st.success(), "{daemon} did not start");
        }
        let t0 = Instant::now();
        loop {
            let o = c.cmd("sinfo", &["-h", "-o", "%T"]);
            if String::from_utf8_lossy(&o.stdout).trim() == "idle" {
                break;
            }
            assert!(t0.elapsed() < Duration::from_secs(30), "the node is not idle after 30 s: {}", c.logs());
            std::thread::sleep(Duration::from_millis(300));
        }
        c
    }

    fn cmd(&self, prog: &str, args: &[&str]) -> Output {
        Command::new(prog).args(args).env("SLURM_CONF", &self.conf).output().unwrap_or_else(|e| panic!("{prog}: {e}"))
    }

    fn logs(&self) -> String {
        let p = self.dir.path();
        ["log/slurmctld.log", "log/slurmd.log"]
            .iter()
            .map(|f| std::fs::read_to_string(p.join(f)).unwrap_or_default())
            .collect()
    }
}

impl Drop for Cluster {
    fn drop(&mut self) {
        let p = self.dir.path();
        for f in ["slurmd.pid", "slurmctld.pid", "munge/munged.pid"] {
            let Some(pid) = std::fs::read_to_string(p.join(f)).ok().and_then(|t| t.trim().parse::<i32>().ok()) else {
                continue;
            };
            // SAFETY: signalling a process by the pid its own daemon wrote.
            unsafe { libc::kill(pid, libc::SIGTERM) };
            let t0 = Instant::now();
            while Path::new(&format!("/proc/{pid}")).exists() && t0.elapsed() < Duration::from_secs(10) {
                std::thread::sleep(Duration::from_millis(100));
            }
        }
    }
}

fn slurm_usable() -> bool {
    let ci = std::env::var("CI").is_ok_and(|v| v == "true");
    // `sbatch --version` needs a configuration; look for the programs instead
    let on_path = |prog: &str| {
        std::env::var_os("PATH").is_some_and(|p| std::env::split_paths(&p).any(|d| d.join(prog).is_file()))
    };
    let have = on_path("sbatch")
        && on_path("squeue")
        && on_path("scontrol")
        && Path::new("/usr/sbin/slurmctld").exists()
        && Path::new("/usr/sbin/munged").exists();
    // SAFETY: geteuid has no preconditions.
    let root = unsafe { libc::geteuid() } == 0;
    if have && root {
        return true;
    }
    let why = if have {
        "not root (slurmd must run as root)"
    } else {
        "Slurm (sbatch, slurmctld) or munged is not installed"
    };
    assert!(!ci, "CI=true and {why}: .ci/run installs slurm-wlm and munge and runs as root");
    eprintln!("a_slurm_job_array_…: DID NOT RUN: {why}; only the no-Slurm tests of this file have checked anything");
    false
}

#[test]
fn a_slurm_job_array_of_4_shards_merges_into_the_unsharded_sweep_and_a_requeued_task_loses_nothing() {
    if !slurm_usable() {
        return;
    }
    let t_start = Instant::now();
    let c = Cluster::start();
    let w = tempfile::Builder::new().prefix("egi-slurm-work-").tempdir().unwrap();
    std::fs::write(w.path().join("space.toml"), SPACE2).unwrap();
    let sweep = ["tune", "--space", "space.toml", "--backend", "cpu", "--candidates", "32"];
    let o = Command::new(env!("CARGO_BIN_EXE_egi"))
        .current_dir(w.path())
        .args(sweep)
        .args(["--out", "out", "--slurm", "4", "--submit", "--shard-batch", "2"])
        .env("SLURM_CONF", &c.conf)
        .output()
        .unwrap();
    let out = ok(&o);
    let id = |what: &str| {
        out.lines()
            .find_map(|l| l.strip_prefix(what))
            .map(|s| s.trim().to_string())
            .unwrap_or_else(|| panic!("{what} in {out}"))
    };
    let (array, merge) = (id("array job:"), id("merge job:"));
    assert!(out.contains(&format!("squeue -j {array},{merge}")) && out.contains("sacct -j"), "{out}");

    // requeue task 1 once its first batch is in its journal
    let j1 = w.path().join("out/shards/1/journal.jsonl");
    let t0 = Instant::now();
    while std::fs::read_to_string(&j1).map_or(0, |t| t.lines().count()) == 0 {
        assert!(t0.elapsed() < Duration::from_secs(60), "task 1 wrote no batch in 60 s: {}", c.logs());
        std::thread::sleep(Duration::from_millis(100));
    }
    let task1 = format!("{array}_1");
    let o = c.cmd("scontrol", &["requeue", &task1]);
    assert!(o.status.success(), "scontrol requeue: {}", String::from_utf8_lossy(&o.stderr));

    // wait for the array and the merge (a requeued job waits ~150 s for its begin time; let it
    // start now)
    let t0 = Instant::now();
    loop {
        let q = String::from_utf8_lossy(&c.cmd("squeue", &["-h", "-o", "%i %T %r"]).stdout).into_owned();
        if q.trim().is_empty() {
            break;
        }
        if q.lines().any(|l| l.starts_with(&task1) && l.contains("BeginTime")) {
            c.cmd("scontrol", &["update", &format!("JobId={task1}"), "StartTime=now"]);
        }
        assert!(
            !q.contains("DependencyNeverSatisfied"),
            "a task failed: {q}\n{}",
            read(&w.path().join("out/logs/shard-1.log"))
        );
        assert!(t0.elapsed() < Duration::from_secs(150), "jobs still queued after 150 s:\n{q}");
        std::thread::sleep(Duration::from_millis(500));
    }
    let show = String::from_utf8_lossy(&c.cmd("scontrol", &["show", "job", &merge]).stdout).into_owned();
    assert!(show.contains("JobState=COMPLETED"), "merge job: {show}\n{}", read(&w.path().join("out/logs/merge.log")));

    // the requeued task ran twice and took its finished batches from its journal
    let log1 = read(&w.path().join("out/logs/shard-1.log"));
    assert!(log1.contains("restart 1"), "{log1}");
    let last = log1.lines().rfind(|l| l.starts_with("shard 1/4")).unwrap_or_else(|| panic!("{log1}"));
    let nums: Vec<u64> =
        last.split(|ch: char| !ch.is_ascii_digit()).filter(|s| !s.is_empty()).map(|s| s.parse().unwrap()).collect();
    // "shard 1/4 (partition): K candidates (X evaluated now, Y from its journal), …"
    let (k, x, y) = (nums[2], nums[3], nums[4]);
    assert!(y >= 2 && x + y == k, "{last}");

    // the unsharded sweep with the same arguments
    ok(&egi(w.path(), &[&sweep[..], &["--out", "whole"]].concat()));
    assert_same_results(&w.path().join("whole"), &w.path().join("out"));
    eprintln!("slurm test: {:.0} s", t_start.elapsed().as_secs_f64());
}
