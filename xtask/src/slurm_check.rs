//! `cargo xtask slurm-check`: the sharded runs on a real Slurm scheduler, merged and
//! compared bitwise with a single run.
//!
//! What it does, in order:
//! 1. installs Debian's Slurm and munge if `slurmctld`, `slurmd`, `sbatch` or `munged` is
//!    missing (`apt-get install slurmctld slurmd slurm-client munge`, as root or through
//!    `sudo -n`);
//! 2. starts a one-node cluster of its own in `target/slurm-check/`: a munge daemon on its
//!    own socket and key, `slurmctld` and `slurmd` on localhost on free ports, with the
//!    plugins that need no cgroups (`proctrack/linuxproc`, `task/none`) and no accounting;
//!    the machine's own Slurm configuration, if any, is never read (`SLURM_CONF`);
//! 3. submits `hhra review` (every condition), `hhra global` (one condition) and `hhra
//!    frequency --review` (a short grid) as job arrays with the project's scripts, `slurm/submit.sh --wait N SHARDS RESULTS ...`,
//!    which run `slurm/shard.sbatch` as the array and `slurm/merge.sbatch` after it;
//! 4. runs the same two runs as single runs on one thread (the shards run on
//!    `--cpus-per-task` threads), and compares every file of the merged results with the
//!    single run's, byte for byte, and checks that every shard ran as its own task;
//! 5. submits `slurm/shard.sbatch` as an array numbered 0-2, which each task must refuse
//!    (K/N needs 1-N) with the reason in its log, writing nothing;
//! 6. stops what it started (the jobs, the daemons), also when a step fails.
//!
//! It is the one task that runs the `hhra` binary, because what it checks is the command
//! line under a scheduler: `--hhra PATH` names one, else it is built in release.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use crate::{cargo, project_root, run, target_dir};

/// The Debian packages of a one-node cluster.
const PACKAGES: [&str; 4] = ["slurmctld", "slurmd", "slurm-client", "munge"];

/// The three runs: (name, shards, whether `submit.sh` waits for the merge, the run's
/// arguments). Small enough to take seconds, large enough that every shard holds several
/// of the fixed batches of eight. The global run is submitted with `--wait` (sbatch waits
/// for the merge, polling at growing intervals: the shortest run loses least), the others
/// without (the check polls the jobs' states): both ways a user would submit.
fn runs(short_frequency: &Path) -> Vec<(&'static str, usize, bool, Vec<String>)> {
    let review = project_root()
        .join("data/reviews/paper.toml")
        .to_string_lossy()
        .into_owned();
    let args = |a: &[&str]| a.iter().map(|s| s.to_string()).collect::<Vec<_>>();
    vec![
        (
            "review",
            4,
            false,
            args(&[
                "review",
                "--review",
                &review,
                "--condition",
                "all",
                "--samples",
                "400",
            ]),
        ),
        (
            "global",
            3,
            true,
            args(&[
                "global",
                "--review",
                &review,
                "--condition",
                "9",
                "--base-samples",
                "128",
                "--dgsm-samples",
                "16",
            ]),
        ),
        (
            "frequency",
            3,
            false,
            args(&["frequency", "--review", &short_frequency.to_string_lossy()]),
        ),
    ]
}

pub fn check(args: &[String]) -> Result<(), String> {
    let mut hhra = None;
    let mut it = args.iter();
    while let Some(a) = it.next() {
        match a.as_str() {
            "--hhra" => hhra = Some(PathBuf::from(it.next().ok_or("--hhra needs a path")?)),
            other => return Err(format!("slurm-check: unknown argument `{other}`")),
        }
    }
    let started = Instant::now();
    install()?;
    let hhra = match hhra {
        Some(p) => std::path::absolute(&p).map_err(|e| format!("{}: {e}", p.display()))?,
        None => {
            let mut c = cargo();
            c.args(["build", "--release", "--bin", "hhra"]);
            run("slurm-check: the hhra binary", c)?;
            target_dir().join("release/hhra")
        }
    };
    if !hhra.is_file() {
        return Err(format!("slurm-check: no hhra binary at {}", hhra.display()));
    }
    let dir = target_dir().join("slurm-check");
    let cluster = Cluster::start(&dir)?;
    eprintln!(
        "slurm-check: a one-node cluster ({} CPUs) up in {:.1} s since the start",
        cluster.cpus,
        started.elapsed().as_secs_f64()
    );
    let short = dir.join("frequency-review.toml");
    write_short_frequency_review(&short)?;
    let mut lines = Vec::new();
    for (name, shards, wait, run_args) in runs(&short) {
        lines.push(check_run(&cluster, &hhra, name, shards, wait, &run_args)?);
    }
    lines.push(check_refusal(&cluster, &hhra)?);
    drop(cluster);
    eprintln!(
        "\nslurm-check: passed in {:.1} s",
        started.elapsed().as_secs_f64()
    );
    for l in lines {
        eprintln!("  {l}");
    }
    Ok(())
}

/// The paper's review file with its `[frequency]` grid and samples cut to a check's size
/// (10 frequencies from 0.5 to 50 Hz, 48 samples).
fn write_short_frequency_review(path: &Path) -> Result<(), String> {
    let from = project_root().join("data/reviews/paper.toml");
    let text = std::fs::read_to_string(&from).map_err(|e| format!("{}: {e}", from.display()))?;
    let (samples, freqs) = ("samples = 256 ", "freqs = \"0.5:200:40\"");
    if !text.contains(samples) || !text.contains(freqs) {
        return Err(format!(
            "slurm-check: {} no longer has `{samples}` and `{freqs}` in [frequency]",
            from.display()
        ));
    }
    let text = text
        .replace(samples, "samples = 48 ")
        .replace(freqs, "freqs = \"0.5:50:10\"");
    std::fs::write(path, text).map_err(|e| format!("{}: {e}", path.display()))
}

/// One run as a job array and as a single run; their files compared. Returns a line for
/// the summary.
fn check_run(
    cluster: &Cluster,
    hhra: &Path,
    name: &str,
    shards: usize,
    wait: bool,
    run_args: &[String],
) -> Result<String, String> {
    let base = cluster.dir.join(name);
    let (shard_dir, merged, single) = (
        base.join("shards"),
        base.join("merged"),
        base.join("single"),
    );
    let logs = base.join("logs");
    std::fs::create_dir_all(&logs).map_err(|e| format!("{}: {e}", logs.display()))?;
    let started = Instant::now();
    let mut submit = cluster.command("bash");
    submit.arg(project_root().join("slurm/submit.sh"));
    if wait {
        submit.arg("--wait");
    }
    submit
        .arg(shards.to_string())
        .arg(&shard_dir)
        .arg(&merged)
        .args(run_args)
        .current_dir(&logs)
        .env("HHRA", hhra);
    let said = output(&format!("slurm-check: {name} on Slurm"), submit).map_err(|e| {
        format!(
            "{e}\nthe jobs' logs: {}\n{}",
            logs.display(),
            tail_logs(&logs)
        )
    })?;
    eprint!("{said}");
    let job = |prefix: &str| {
        said.lines()
            .find_map(|l| l.strip_prefix(prefix))
            .and_then(|l| l.split(':').next())
            .map(str::to_string)
            .ok_or_else(|| format!("slurm-check: submit.sh did not name its `{prefix}`:\n{said}"))
    };
    let (array, merge) = (job("submitted job array ")?, job("merge job ")?);
    if wait && !said.contains("ended COMPLETED with exit status 0") {
        return Err(format!(
            "slurm-check: submit.sh --wait did not report the merge's status:\n{said}"
        ));
    }
    // the merge runs once every task has succeeded: when it has ended, everything has
    let failed = |what: &str, states: &[String]| {
        format!(
            "slurm-check: {what} ended {states:?}\nthe jobs' logs: {}\n{}",
            logs.display(),
            tail_logs(&logs)
        )
    };
    let merge_state = cluster.wait(&merge, Duration::from_secs(600))?;
    let tasks = cluster.wait(&array, Duration::from_secs(10))?;
    if tasks.len() != shards || tasks.iter().any(|s| s != "COMPLETED") {
        return Err(failed(&format!("the job array {array}"), &tasks));
    }
    if merge_state != ["COMPLETED"] {
        return Err(failed(&format!("the merge job {merge}"), &merge_state));
    }
    let on_slurm = started.elapsed().as_secs_f64();
    // every shard ran as a task of the array, on the cluster
    for k in 1..=shards {
        let log = logs.join(format!("hhra-shard-{array}_{k}.out"));
        let text = std::fs::read_to_string(&log).map_err(|e| format!("{}: {e}", log.display()))?;
        let expect = format!(
            "hhra {}: shard {k}/{shards} on {}",
            run_args[0], cluster.host
        );
        if !text.contains(&expect) {
            return Err(format!("{}: no line `{expect}`:\n{text}", log.display()));
        }
    }
    let started = Instant::now();
    let mut c = Command::new(hhra);
    c.args(run_args)
        .arg("--out")
        .arg(&single)
        .env("RAYON_NUM_THREADS", "1");
    output(
        &format!("slurm-check: {name}, the single run on one thread"),
        c,
    )?;
    let alone = started.elapsed().as_secs_f64();
    let (files, bytes) = same_files(&single, &merged)?;
    let raw = std::fs::read_dir(&shard_dir)
        .map_err(|e| format!("{}: {e}", shard_dir.display()))?
        .count();
    Ok(format!(
        "hhra {}: {shards} array tasks ({raw} raw files) and the merge in {on_slurm:.1} s; the \
         single run on one thread {alone:.1} s; {files} files ({bytes} bytes) identical",
        run_args
            .join(" ")
            .replace(&project_root().to_string_lossy().into_owned(), "."),
    ))
}

/// A job array numbered 0-2 (K/N needs 1-N) is refused by every task of `shard.sbatch`
/// before hhra runs, each saying why.
fn check_refusal(cluster: &Cluster, hhra: &Path) -> Result<String, String> {
    let logs = cluster.dir.join("refused");
    std::fs::create_dir_all(&logs).map_err(|e| format!("{}: {e}", logs.display()))?;
    let mut c = cluster.command("sbatch");
    c.args(["--parsable", "--array=0-2"])
        .arg(project_root().join("slurm/shard.sbatch"))
        .arg(logs.join("shards"))
        .args(["review", "--condition", "9"])
        .current_dir(&logs)
        .env("HHRA", hhra);
    let id = output("slurm-check: an array numbered 0-2", c)?;
    let id = id.trim().split(';').next().unwrap_or_default().to_string();
    let states = cluster.wait(&id, Duration::from_secs(120))?;
    if states.len() != 3 || states.iter().any(|s| s != "FAILED") {
        return Err(format!(
            "slurm-check: the array 0-2 ended {states:?}, not refused"
        ));
    }
    for k in 0..3 {
        let log = logs.join(format!("hhra-shard-{id}_{k}.out"));
        let text = std::fs::read_to_string(&log).map_err(|e| format!("{}: {e}", log.display()))?;
        if !text.contains("the array must be 1-N with no gaps (it is 0-2, 3 tasks)") {
            return Err(format!(
                "{}: the refusal does not say why:\n{text}",
                log.display()
            ));
        }
    }
    if logs.join("shards").exists() {
        return Err("slurm-check: a refused array wrote shards".into());
    }
    Ok("an array numbered 0-2: its 3 tasks FAILED, each saying the array must be 1-N".into())
}

/// Runs `cmd`, returning its stdout; on failure its stdout and stderr in the error.
fn output(step: &str, mut cmd: Command) -> Result<String, String> {
    eprintln!("\n==> [{step}] {:?}", cmd.get_program());
    let o = cmd
        .output()
        .map_err(|e| format!("{step}: cannot start {:?}: {e}", cmd.get_program()))?;
    let out = String::from_utf8_lossy(&o.stdout).into_owned();
    if o.status.success() {
        Ok(out)
    } else {
        Err(format!(
            "{step} failed ({}):\n{out}{}",
            o.status,
            String::from_utf8_lossy(&o.stderr)
        ))
    }
}

/// The last lines of every log in `dir`, for a failure's message.
fn tail_logs(dir: &Path) -> String {
    let mut logs: Vec<PathBuf> = std::fs::read_dir(dir)
        .into_iter()
        .flatten()
        .filter_map(|e| e.ok().map(|e| e.path()))
        .collect();
    logs.sort();
    logs.iter()
        .map(|p| {
            let text = std::fs::read_to_string(p).unwrap_or_default();
            let lines: Vec<&str> = text.lines().collect();
            let tail = lines[lines.len().saturating_sub(5)..].join("\n");
            format!("--- {}\n{tail}", p.display())
        })
        .collect::<Vec<_>>()
        .join("\n")
}

/// Every file under `a` is under `b` with the same bytes, and `b` holds no others:
/// (files, bytes).
fn same_files(a: &Path, b: &Path) -> Result<(usize, u64), String> {
    fn walk(dir: &Path, rel: &Path, out: &mut Vec<PathBuf>) -> Result<(), String> {
        for e in std::fs::read_dir(dir).map_err(|e| format!("{}: {e}", dir.display()))? {
            let e = e.map_err(|e| e.to_string())?;
            let rel = rel.join(e.file_name());
            if e.path().is_dir() {
                walk(&e.path(), &rel, out)?;
            } else {
                out.push(rel);
            }
        }
        Ok(())
    }
    let (mut fa, mut fb) = (Vec::new(), Vec::new());
    walk(a, Path::new(""), &mut fa)?;
    walk(b, Path::new(""), &mut fb)?;
    fa.sort();
    fb.sort();
    if fa != fb {
        return Err(format!(
            "slurm-check: the merged run's files are not the single run's:\n  single: {fa:?}\n  merged: {fb:?}"
        ));
    }
    let mut bytes = 0;
    for f in &fa {
        let (x, y) = (std::fs::read(a.join(f)), std::fs::read(b.join(f)));
        let (x, y) = (x.map_err(|e| e.to_string())?, y.map_err(|e| e.to_string())?);
        if x != y {
            return Err(format!(
                "slurm-check: {} differs between the single run ({}) and the merged shards ({})",
                f.display(),
                a.display(),
                b.display()
            ));
        }
        bytes += x.len() as u64;
    }
    Ok((fa.len(), bytes))
}

/// Where `program` is: on PATH, or in /usr/sbin where Debian puts the daemons (not on a
/// user's PATH). Slurm's clients read the cluster's configuration even for `--version`, so
/// running one proves nothing before the cluster is up.
fn which(program: &str) -> Option<PathBuf> {
    use std::os::unix::fs::PermissionsExt;
    let path = std::env::var_os("PATH").unwrap_or_default();
    std::env::split_paths(&path)
        .chain([PathBuf::from("/usr/sbin"), PathBuf::from("/sbin")])
        .map(|d| d.join(program))
        .find(|p| {
            std::fs::metadata(p).is_ok_and(|m| m.is_file() && m.permissions().mode() & 0o111 != 0)
        })
}

/// A command for `program`, found by [`which`].
fn daemon(program: &str) -> Command {
    Command::new(which(program).unwrap_or_else(|| program.into()))
}

/// Installs [`PACKAGES`] unless every daemon and client is there.
fn install() -> Result<(), String> {
    let missing: Vec<&str> = ["slurmctld", "slurmd", "sbatch", "munged", "mungekey"]
        .into_iter()
        .filter(|p| which(p).is_none())
        .collect();
    if missing.is_empty() {
        return Ok(());
    }
    let root = Command::new("id")
        .arg("-u")
        .output()
        .is_ok_and(|o| String::from_utf8_lossy(&o.stdout).trim() == "0");
    let sudo = !root
        && Command::new("sudo")
            .args(["-n", "true"])
            .output()
            .is_ok_and(|o| o.status.success());
    if !root && !sudo {
        return Err(format!(
            "slurm-check: {} missing, and installing them needs root: run \
             `sudo apt-get install {}` and try again",
            missing.join(", "),
            PACKAGES.join(" ")
        ));
    }
    let apt = |args: &[&str]| {
        let mut c = Command::new(if sudo { "sudo" } else { "apt-get" });
        if sudo {
            c.arg("apt-get");
        }
        c.args(args).env("DEBIAN_FRONTEND", "noninteractive");
        c
    };
    eprintln!(
        "slurm-check: {} missing: installing {}",
        missing.join(", "),
        PACKAGES.join(" ")
    );
    let install = [
        &["install", "-y", "-q", "--no-install-recommends"][..],
        &PACKAGES,
    ]
    .concat();
    if run("slurm-check: apt-get install", apt(&install)).is_err() {
        // a machine whose package lists are old or missing
        run("slurm-check: apt-get update", apt(&["update", "-q"]))?;
        run("slurm-check: apt-get install", apt(&install))?;
    }
    Ok(())
}

/// The user the daemons run as and the jobs are submitted by: the one running the check.
fn cluster_user() -> String {
    Command::new("id")
        .arg("-un")
        .output()
        .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
        .ok()
        .filter(|u| !u.is_empty())
        .unwrap_or_else(|| "root".into())
}

/// A free TCP port on localhost (the kernel's choice; released before the daemon binds it).
fn free_port() -> Result<u16, String> {
    std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .map(|a| a.port())
        .map_err(|e| format!("slurm-check: no free port on localhost: {e}"))
}

/// The one-node cluster: its directory, configuration and daemons, stopped on drop.
struct Cluster {
    dir: PathBuf,
    conf: PathBuf,
    host: String,
    cpus: usize,
}

impl Cluster {
    fn start(dir: &Path) -> Result<Cluster, String> {
        // what an earlier check left running (it was killed before it could stop it)
        stop_daemons(dir);
        if dir.exists() {
            std::fs::remove_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
        }
        let sub = |s: &str| dir.join(s);
        for d in ["munge", "state", "spool", "log"] {
            std::fs::create_dir_all(sub(d)).map_err(|e| format!("{}: {e}", sub(d).display()))?;
        }
        // the name slurmd gives itself: the kernel's host name, short
        let host = std::fs::read_to_string("/proc/sys/kernel/hostname")
            .map_err(|e| format!("slurm-check: the host name: {e}"))?
            .trim()
            .split('.')
            .next()
            .unwrap_or_default()
            .to_string();
        let cpus = std::thread::available_parallelism().map_or(1, |n| n.get());
        // from here on, whatever has started is stopped if a later step fails
        let cluster = Cluster {
            dir: dir.to_path_buf(),
            conf: sub("slurm.conf"),
            host,
            cpus,
        };
        let (host, conf) = (&cluster.host, &cluster.conf);
        let key = sub("munge/munge.key");
        let mut c = daemon("mungekey");
        c.args(["--create", "--keyfile"]).arg(&key);
        run("slurm-check: a munge key of its own", c)?;
        let socket = sub("munge/munge.socket");
        let mut c = daemon("munged");
        c.arg("--force")
            .arg(format!("--socket={}", socket.display()))
            .arg(format!("--key-file={}", key.display()))
            .arg(format!("--log-file={}", sub("log/munged.log").display()))
            .arg(format!("--pid-file={}", sub("munged.pid").display()))
            .arg(format!("--seed-file={}", sub("munge/seed").display()));
        run("slurm-check: munged", c)?;
        let text = format!(
            "# written by cargo xtask slurm-check: a one-node cluster on localhost\n\
             ClusterName=hhra-check\n\
             SlurmctldHost={host}(127.0.0.1)\n\
             SlurmUser={user}\n\
             SlurmdUser={user}\n\
             SlurmctldPort={ctld}\n\
             SlurmdPort={d}\n\
             AuthType=auth/munge\n\
             CredType=cred/munge\n\
             AuthInfo=socket={socket}\n\
             ProctrackType=proctrack/linuxproc\n\
             TaskPlugin=task/none\n\
             JobAcctGatherType=jobacct_gather/none\n\
             AccountingStorageType=accounting_storage/none\n\
             SchedulerType=sched/backfill\n\
             SchedulerParameters=batch_sched_delay=0\n\
             SelectType=select/cons_tres\n\
             SelectTypeParameters=CR_Core\n\
             MpiDefault=none\n\
             ReturnToService=2\n\
             StateSaveLocation={state}\n\
             SlurmdSpoolDir={spool}\n\
             SlurmctldPidFile={dir}/slurmctld.pid\n\
             SlurmdPidFile={dir}/slurmd.pid\n\
             SlurmctldLogFile={dir}/log/slurmctld.log\n\
             SlurmdLogFile={dir}/log/slurmd.log\n\
             NodeName={host} NodeAddr=127.0.0.1 CPUs={cpus} State=UNKNOWN\n\
             PartitionName=check Nodes={host} Default=YES MaxTime=INFINITE State=UP\n",
            user = cluster_user(),
            ctld = free_port()?,
            d = free_port()?,
            socket = socket.display(),
            state = sub("state").display(),
            spool = sub("spool").display(),
            dir = dir.display(),
        );
        std::fs::write(conf, text).map_err(|e| format!("{}: {e}", conf.display()))?;
        for name in ["slurmctld", "slurmd"] {
            let mut c = self::daemon(name);
            c.arg("-f").arg(&cluster.conf);
            run(&format!("slurm-check: {name}"), c)?;
        }
        // the node reports to the controller within seconds
        let deadline = Instant::now() + Duration::from_secs(60);
        loop {
            let mut c = cluster.command("sinfo");
            c.args(["--noheader", "--Node", "--format=%T"]);
            let state = c
                .output()
                .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string());
            if state.as_deref().is_ok_and(|s| s == "idle") {
                return Ok(cluster);
            }
            if Instant::now() > deadline {
                return Err(format!(
                    "slurm-check: the node is not idle after 60 s (sinfo: {state:?}); the \
                     daemons' logs are in {}",
                    sub("log").display()
                ));
            }
            std::thread::sleep(Duration::from_millis(250));
        }
    }

    /// The states of job `id`'s records (one, or an array's tasks) once none is pending or
    /// running; refused after `limit`.
    fn wait(&self, id: &str, limit: Duration) -> Result<Vec<String>, String> {
        const ENDED: [&str; 9] = [
            "COMPLETED",
            "FAILED",
            "CANCELLED",
            "TIMEOUT",
            "NODE_FAIL",
            "OUT_OF_MEMORY",
            "PREEMPTED",
            "BOOT_FAIL",
            "DEADLINE",
        ];
        let deadline = Instant::now() + limit;
        loop {
            let mut c = self.command("scontrol");
            c.args(["--oneliner", "show", "job", id]);
            let o = c
                .output()
                .map_err(|e| format!("slurm-check: scontrol: {e}"))?;
            let states: Vec<String> = String::from_utf8_lossy(&o.stdout)
                .lines()
                .filter_map(|l| {
                    l.split_whitespace()
                        .find_map(|f| f.strip_prefix("JobState="))
                        .map(str::to_string)
                })
                .collect();
            if !states.is_empty() && states.iter().all(|s| ENDED.contains(&s.as_str())) {
                return Ok(states);
            }
            if Instant::now() > deadline {
                return Err(format!(
                    "slurm-check: job {id} has not ended after {} s ({states:?}); the \
                     daemons' logs are in {}",
                    limit.as_secs(),
                    self.dir.join("log").display()
                ));
            }
            std::thread::sleep(Duration::from_millis(200));
        }
    }

    /// A Slurm client command (or a script calling them) on this cluster.
    fn command(&self, program: &str) -> Command {
        let mut c = Command::new(program);
        c.env("SLURM_CONF", &self.conf);
        c
    }
}

impl Drop for Cluster {
    fn drop(&mut self) {
        // the jobs first, if the controller is up to cancel them
        if alive(&self.dir, "slurmctld").is_some() {
            let mut c = self.command("scancel");
            c.args(["--full", "--user", &cluster_user()]);
            let _ = c.output();
        }
        stop_daemons(&self.dir);
        eprintln!("slurm-check: the cluster in {} stopped", self.dir.display());
    }
}

/// The pid of daemon `name` from its pid file in `dir`, if that process is running.
fn alive(dir: &Path, name: &str) -> Option<u32> {
    let pid = std::fs::read_to_string(dir.join(format!("{name}.pid")))
        .ok()?
        .trim()
        .parse::<u32>()
        .ok()?;
    std::fs::read_to_string(format!("/proc/{pid}/comm"))
        .is_ok_and(|comm| comm.trim() == name)
        .then_some(pid)
}

/// Stops the daemons whose pid files are in `dir` (SIGTERM, then SIGKILL after 10 s).
fn stop_daemons(dir: &Path) {
    for name in ["slurmd", "slurmctld", "munged"] {
        let Some(pid) = alive(dir, name) else {
            continue;
        };
        let _ = Command::new("kill").arg(pid.to_string()).status();
        let deadline = Instant::now() + Duration::from_secs(10);
        while alive(dir, name).is_some() && Instant::now() < deadline {
            std::thread::sleep(Duration::from_millis(100));
        }
        if alive(dir, name).is_some() {
            let _ = Command::new("kill")
                .args(["-KILL", &pid.to_string()])
                .status();
        }
    }
}
