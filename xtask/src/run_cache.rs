//! Finished `crack run` invocations kept beside their result files, so that `reproduce`
//! can be stopped and resumed, and its runs spread over several cores.
//!
//! A run that succeeded leaves `NAME.h5.run` beside `NAME.h5`: the command, the code key,
//! the one-line JSON summary `crack run --json` printed, and how many runs were going at
//! once when it ran (`jobs N`; its times are only comparable with that in mind). A later
//! `reproduce` that would issue the same command with the same code key takes the JSON
//! from there instead of running again; the times in it are those of the original run.
//! The code key is the git tree of `crates/`, `data/` and `Cargo.lock`, so any change to
//! what the `crack` binary computes makes every kept run stale. With uncommitted changes
//! under those paths there is no key: nothing is reused and nothing is kept.
//!
//! The summary is written to a temporary file and renamed, so a killed run leaves either
//! no summary or a whole one, never a summary of a result file that was not finished.
//!
//! A run in progress is marked by `NAME.h5.partial` (command, code key, jobs). If it is
//! killed (a stopped reproduction, a machine shut down), the next `reproduce` that issues
//! the same command with the same code key continues it with `crack run --resume`, which
//! gives the broken bonds of an uninterrupted run (the iterative solvers' result file bit
//! for bit, `direct-update`'s forces to rounding). Its summary is the one that
//! invocation prints, which counts the whole file (its `wall_s` adds the stored systems'
//! solve time to the last invocation's wall time), with `"resumed":true` added.

use std::path::Path;
use std::process::Command;
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

use crate::json::set_json_value;
use crate::{root, stdout_of};

/// The kept-summary store of one `reproduce` invocation.
pub(crate) struct RunCache {
    /// Code key, or `None` when runs can be neither reused nor kept (a dirty tree, no git).
    key: Option<String>,
    /// False with `--fresh`: runs are kept but not reused.
    reuse: bool,
}

impl RunCache {
    /// The store for the code as checked out; `fresh` disables reuse (runs are still kept).
    pub(crate) fn new(fresh: bool) -> (RunCache, String) {
        let git = |args: &[&str]| stdout_of("git", args);
        let paths = ["crates", "data", "Cargo.lock"];
        let mut status = vec!["status", "--porcelain", "--"];
        status.extend(paths);
        let tree = paths
            .iter()
            .map(|p| git(&["rev-parse", &format!("HEAD:{p}")]))
            .collect::<Option<Vec<_>>>()
            .map(|v| v.join("+"));
        let (key, why) = match (git(&status), tree) {
            (Some(s), Some(t)) if s.is_empty() => (Some(t), String::new()),
            (Some(_), Some(_)) => (
                None,
                "uncommitted changes under crates/, data/ or Cargo.lock: no run is reused or kept"
                    .into(),
            ),
            _ => (None, "not a git checkout: no run is reused or kept".into()),
        };
        let note = if fresh && key.is_some() {
            "--fresh: every run is repeated".into()
        } else {
            why
        };
        (RunCache { key, reuse: !fresh }, note)
    }

    /// The code key, `None` when runs can be neither reused nor kept.
    pub(crate) fn key(&self) -> Option<&str> {
        self.key.as_deref()
    }

    /// Whether every run is repeated (`--fresh`).
    pub(crate) fn fresh(&self) -> bool {
        !self.reuse
    }

    /// The JSON summary of an earlier run of `cmd` writing `h5` and the number of runs
    /// that were going at once, if it may be reused.
    pub(crate) fn lookup(&self, h5: &str, cmd: &str) -> Option<(String, usize)> {
        let key = self.key.as_ref().filter(|_| self.reuse)?;
        let text = std::fs::read_to_string(root().join(summary_path(h5))).ok()?;
        let mut lines = text.lines();
        let (kept_cmd, kept_key, json) = (lines.next()?, lines.next()?, lines.next()?);
        let jobs = lines.next()?.strip_prefix("jobs ")?.parse().ok()?;
        let whole = kept_cmd == cmd && kept_key == key && root().join(h5).is_file();
        whole.then(|| (json.to_string(), jobs))
    }

    /// Keeps the summary of a successful run made with `jobs` runs at once (not when there
    /// is no code key).
    pub(crate) fn store(&self, h5: &str, cmd: &str, json: &str, jobs: usize) -> Result<(), String> {
        let Some(key) = &self.key else {
            return Ok(());
        };
        let path = root().join(summary_path(h5));
        let tmp = path.with_extension("run.tmp");
        std::fs::write(&tmp, format!("{cmd}\n{key}\n{json}\njobs {jobs}\n"))
            .and_then(|()| std::fs::rename(&tmp, &path))
            .map_err(|e| format!("{}: {e}", path.display()))
    }

    /// Runs `cmd` (arguments `args`, result file `h5`), continuing a killed run of the
    /// same command and code key when there is one, and keeps its summary.
    pub(crate) fn run(
        &self,
        crack: &Path,
        h5: &str,
        cmd: &str,
        args: &[String],
        jobs: usize,
    ) -> Result<String, String> {
        let marker = root().join(partial_path(h5));
        if let Some(jobs_before) = self.resumable(h5, cmd) {
            eprintln!("xtask:   continuing the killed run in {h5}");
            let resume: Vec<String> = ["run", "--resume", h5, "--json"]
                .iter()
                .map(|s| s.to_string())
                .collect();
            match execute(crack, &resume) {
                Ok(json) => {
                    let json = set_json_value(&json, "resumed", "true");
                    self.store(h5, cmd, &json, jobs.max(jobs_before))?;
                    let _ = std::fs::remove_file(&marker);
                    return Ok(json);
                }
                Err(e) => eprintln!("xtask:   cannot continue it ({e}); running it again"),
            }
        }
        let _ = std::fs::remove_file(root().join(h5));
        let _ = std::fs::remove_file(root().join(summary_path(h5)));
        if let Some(key) = &self.key {
            let tmp = marker.with_extension("partial.tmp");
            std::fs::write(&tmp, format!("{cmd}\n{key}\njobs {jobs}\n"))
                .and_then(|()| std::fs::rename(&tmp, &marker))
                .map_err(|e| format!("{}: {e}", marker.display()))?;
        }
        let json = execute(crack, args)?;
        self.store(h5, cmd, &json, jobs)?;
        let _ = std::fs::remove_file(&marker);
        Ok(json)
    }

    /// The jobs count of a killed run of `cmd` into `h5` that may be continued.
    fn resumable(&self, h5: &str, cmd: &str) -> Option<usize> {
        let key = self.key.as_ref().filter(|_| self.reuse)?;
        let text = std::fs::read_to_string(root().join(partial_path(h5))).ok()?;
        let mut lines = text.lines();
        let (kept_cmd, kept_key) = (lines.next()?, lines.next()?);
        let jobs = lines.next()?.strip_prefix("jobs ")?.parse().ok()?;
        (kept_cmd == cmd && kept_key == key && root().join(h5).is_file()).then_some(jobs)
    }
}

fn summary_path(h5: &str) -> String {
    format!("{h5}.run")
}

fn partial_path(h5: &str) -> String {
    format!("{h5}.partial")
}

/// Runs `crack ARGS` from the workspace root: its last stdout line, or the last line of
/// its error output when it fails.
pub(crate) fn execute(crack: &Path, args: &[String]) -> Result<String, String> {
    match Command::new(crack).args(args).current_dir(root()).output() {
        Ok(o) if o.status.success() => {
            let stdout = String::from_utf8_lossy(&o.stdout);
            Ok(stdout.lines().last().unwrap_or("").to_string())
        }
        Ok(o) => {
            let stderr = String::from_utf8_lossy(&o.stderr);
            let last = stderr.lines().rev().find(|l| !l.trim().is_empty());
            Err(last.unwrap_or("no message").trim().to_string())
        }
        Err(e) => Err(format!("cannot run crack: {e}")),
    }
}

/// One run that the first pass of a `--jobs N` reproduction found missing.
pub(crate) struct Planned {
    pub(crate) cmd: String,
    pub(crate) args: Vec<String>,
    pub(crate) h5: String,
}

/// Runs `planned` with `jobs` processes at a time, in order, keeping each success in
/// `cache`. Returns every outcome (the JSON line or the error) by result file.
pub(crate) fn run_all(
    crack: &Path,
    cache: &RunCache,
    planned: &[Planned],
    jobs: usize,
) -> Vec<(String, Result<String, String>)> {
    let next = AtomicUsize::new(0);
    let outcomes = Mutex::new(Vec::new());
    std::thread::scope(|scope| {
        for _ in 0..jobs.max(1) {
            scope.spawn(|| {
                loop {
                    let i = next.fetch_add(1, Ordering::Relaxed);
                    let Some(p) = planned.get(i) else { break };
                    eprintln!("xtask: [{}/{}] $ {}", i + 1, planned.len(), p.cmd);
                    let outcome = cache.run(crack, &p.h5, &p.cmd, &p.args, jobs);
                    match &outcome {
                        Ok(_) => eprintln!("xtask: [{}/{}] done: {}", i + 1, planned.len(), p.h5),
                        Err(e) => eprintln!("xtask: [{}/{}] FAILED: {e}", i + 1, planned.len()),
                    }
                    outcomes
                        .lock()
                        .unwrap_or_else(|p| p.into_inner())
                        .push((p.h5.clone(), outcome));
                }
            });
        }
    });
    outcomes.into_inner().unwrap_or_else(|p| p.into_inner())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::json::json_value;

    fn cache(key: Option<&str>, reuse: bool) -> RunCache {
        RunCache {
            key: key.map(String::from),
            reuse,
        }
    }

    /// A result-file path under `target/` with no summary kept beside it.
    fn fresh_h5(name: &str) -> String {
        let dir = "target/xtask-run-cache-test";
        std::fs::create_dir_all(root().join(dir)).unwrap();
        let h5 = format!("{dir}/{name}");
        let _ = std::fs::remove_file(root().join(summary_path(&h5)));
        h5
    }

    #[test]
    fn a_kept_run_is_reused_only_for_the_same_command_code_and_result_file() {
        let h5 = fresh_h5("run.h5");
        std::fs::write(root().join(&h5), b"result").unwrap();
        let json = r#"{"wall_s":1.5}"#;
        let kept = cache(Some("tree-a"), true);
        kept.store(&h5, "crack run --problem p0", json, 2).unwrap();

        assert_eq!(
            kept.lookup(&h5, "crack run --problem p0"),
            Some((json.to_string(), 2))
        );
        assert_eq!(kept.lookup(&h5, "crack run --problem pa"), None);
        assert_eq!(
            cache(Some("tree-b"), true).lookup(&h5, "crack run --problem p0"),
            None
        );
        assert_eq!(
            cache(Some("tree-a"), false).lookup(&h5, "crack run --problem p0"),
            None
        );
        assert_eq!(
            cache(None, true).lookup(&h5, "crack run --problem p0"),
            None
        );

        std::fs::remove_file(root().join(&h5)).unwrap();
        assert_eq!(
            kept.lookup(&h5, "crack run --problem p0"),
            None,
            "result file gone"
        );
    }

    /// A stand-in for `crack`: a fresh run writes "done" to its `--out` file; `--resume`
    /// of an unfinished file finishes it and prints the whole file's counts; `--resume` of
    /// a finished file fails, so that a second invocation would be seen.
    fn fake_crack() -> std::path::PathBuf {
        let path = root().join("target/xtask-run-cache-test/fake-crack.sh");
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        let script = r#"#!/bin/sh
if [ "$2" = "--resume" ]; then
  if [ "$(cat "$3")" = done ]; then
    echo "$3 is finished" >&2
    exit 1
  fi
  echo done > "$3"
  echo '{"steps":9,"total_iterations":40,"ritz_vectors":7,"wall_s":23,"solve_s":20}'
else
  for last in "$@"; do :; done
  echo done > "$last"
  echo '{"steps":9,"total_iterations":40,"ritz_vectors":7,"wall_s":25,"solve_s":20}'
fi
"#;
        std::fs::write(&path, script).unwrap();
        let status = Command::new("chmod").arg("+x").arg(&path).status().unwrap();
        assert!(status.success());
        path
    }

    #[test]
    fn a_killed_run_is_continued_only_for_the_same_command_and_code() {
        let crack = fake_crack();
        let h5 = fresh_h5("killed.h5");
        let args: Vec<String> = ["run", "--out", &h5]
            .iter()
            .map(|s| s.to_string())
            .collect();
        let cmd = "crack run --out killed.h5";
        let kill = |key: &str| {
            std::fs::write(root().join(&h5), "partial\n").unwrap();
            std::fs::write(
                root().join(partial_path(&h5)),
                format!("{cmd}\n{key}\njobs 2\n"),
            )
            .unwrap();
        };
        let kept = cache(Some("tree-a"), true);

        kill("tree-a");
        let json = kept.run(&crack, &h5, cmd, &args, 1).unwrap();
        assert_eq!(json_value(&json, "resumed"), Some("true"));
        assert_eq!(json_value(&json, "total_iterations"), Some("40"));
        assert_eq!(json_value(&json, "ritz_vectors"), Some("7"));
        assert_eq!(json_value(&json, "wall_s"), Some("23"));
        assert!(!root().join(partial_path(&h5)).exists());
        assert_eq!(kept.lookup(&h5, cmd), Some((json, 2)));

        // Another code key, or --fresh: the killed file is run again from the start.
        for (c, key) in [
            (cache(Some("tree-b"), true), "tree-a"),
            (cache(Some("tree-a"), false), "tree-a"),
        ] {
            kill(key);
            let json = c.run(&crack, &h5, cmd, &args, 1).unwrap();
            assert_eq!(json_value(&json, "resumed"), None, "{json}");
            assert_eq!(json_value(&json, "wall_s"), Some("25"));
            assert!(!root().join(partial_path(&h5)).exists());
        }
    }

    #[test]
    fn without_a_code_key_nothing_is_kept() {
        let h5 = fresh_h5("unkept.h5");
        cache(None, true).store(&h5, "crack run", "{}", 1).unwrap();
        assert!(!root().join(summary_path(&h5)).exists());
    }
}
