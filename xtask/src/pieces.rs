//! A `crack run` too long for one sitting, made in pieces: each time the same command is
//! issued, the run continues from its result file's last checkpoint with
//! `crack run --resume`, and a journal beside the file keeps what every piece cost, so that
//! the run's times and memory are those of the whole run however many pieces it took.
//!
//! `NAME.h5.pieces` holds the command, the code key ([`crate::run_cache`]) and one line per
//! invocation of `crack` on the file (a piece): its process id, when it started, when it was
//! last seen running, the largest resident memory seen (Linux `VmHWM` of the process,
//! sampled every [`SAMPLE`]), and once it has ended, how: `done` with its own wall time and
//! its JSON summary, `failed` with its error, or `interrupted`. The journal is rewritten to a
//! temporary file and renamed after every change, so a killed reproduction leaves it whole.
//!
//! A piece still marked running when the next invocation reads the journal was killed with
//! the reproduction. Its own time is taken up to when it was last seen (at most one
//! [`SAMPLE`] short), and the part of it after the result file's last checkpoint (the file's
//! modification time) is counted as redone: the next piece repeats those systems. A piece
//! whose process is still alive (a reproduction killed without its `crack`) stops the
//! invocation with an error rather than letting two processes write one file.
//!
//! The journal is reused only for the same command and code key. Without a key (uncommitted
//! changes under `crates/`, `data/` or `Cargo.lock`) every invocation starts the run again,
//! as [`crate::run_cache`] does for its runs.

use std::path::Path;
use std::process::{Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use crate::json::{json_num, json_text};
use crate::root;

/// How often a running piece's memory is sampled and its journal line refreshed.
pub(crate) const SAMPLE: Duration = Duration::from_secs(5);

/// How a piece ended, or that it has not (yet).
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum Outcome {
    /// Going, or killed with the reproduction before the journal could say.
    Running,
    /// Killed part-way; `redone_s` of its time came after the last checkpoint.
    Interrupted { redone_s: f64 },
    /// `crack` exited successfully and printed this JSON summary.
    Done { json: String },
    /// `crack` exited with this error.
    Failed { error: String },
}

/// One invocation of `crack` on the result file.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Piece {
    pub(crate) pid: u32,
    /// Seconds since the Unix epoch.
    pub(crate) start: f64,
    /// Last time the piece was seen running (its end once it has ended).
    pub(crate) seen: f64,
    /// Largest resident memory seen, MiB (NaN when never sampled).
    pub(crate) rss_mib: f64,
    /// Its own wall time, s (up to `seen` for a piece that did not end by itself).
    pub(crate) own_s: f64,
    /// The piece's arguments, as shown.
    pub(crate) cmd: String,
    pub(crate) outcome: Outcome,
}

impl Piece {
    /// Peak memory of the piece: the larger of the sampled one and the summary's.
    pub(crate) fn peak_mib(&self) -> f64 {
        match &self.outcome {
            Outcome::Done { json } => self.rss_mib.max(json_num(json, "peak_rss_mib")),
            _ => self.rss_mib,
        }
    }
}

/// The journal of one result file.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Journal {
    pub(crate) cmd: String,
    /// Code key, `-` when there was none.
    pub(crate) key: String,
    pub(crate) pieces: Vec<Piece>,
}

impl Journal {
    /// Sum of the pieces' own wall times, s.
    pub(crate) fn wall_s(&self) -> f64 {
        self.pieces.iter().map(|p| p.own_s).sum()
    }

    /// The part of [`Journal::wall_s`] after a piece's last checkpoint, repeated by the next.
    pub(crate) fn redone_s(&self) -> f64 {
        self.pieces
            .iter()
            .map(|p| match p.outcome {
                Outcome::Interrupted { redone_s } => redone_s,
                _ => 0.0,
            })
            .sum()
    }

    /// Largest peak memory over the pieces, MiB (NaN when none was measured).
    pub(crate) fn peak_mib(&self) -> f64 {
        self.pieces
            .iter()
            .map(Piece::peak_mib)
            .fold(f64::NAN, f64::max)
    }

    /// The summary of the last piece when it ended successfully.
    pub(crate) fn last_json(&self) -> Option<&str> {
        match &self.pieces.last()?.outcome {
            Outcome::Done { json } => Some(json),
            _ => None,
        }
    }

    /// The error of the last piece when it failed.
    pub(crate) fn last_error(&self) -> Option<&str> {
        match &self.pieces.last()?.outcome {
            Outcome::Failed { error } => Some(error),
            _ => None,
        }
    }

    fn text(&self) -> String {
        let mut s = format!("command\t{}\nkey\t{}\n", self.cmd, self.key);
        for p in &self.pieces {
            let (state, detail) = match &p.outcome {
                Outcome::Running => ("running", String::new()),
                Outcome::Interrupted { redone_s } => ("interrupted", redone_s.to_string()),
                Outcome::Done { json } => ("done", json.clone()),
                Outcome::Failed { error } => ("failed", error.clone()),
            };
            s.push_str(&format!(
                "piece\t{}\t{}\t{}\t{}\t{}\t{}\t{state}\t{}\n",
                p.pid,
                p.start,
                p.seen,
                p.rss_mib,
                p.own_s,
                one_field(&p.cmd),
                one_field(&detail)
            ));
        }
        s
    }

    /// Reads a journal written by [`Journal::text`]; `None` when it is not one.
    fn parse(text: &str) -> Option<Journal> {
        let mut lines = text.lines();
        let cmd = lines.next()?.strip_prefix("command\t")?.to_string();
        let key = lines.next()?.strip_prefix("key\t")?.to_string();
        let pieces = lines.map(parse_piece).collect::<Option<Vec<_>>>()?;
        Some(Journal { cmd, key, pieces })
    }

    /// Reads the journal of `h5` (relative to the root), if there is a readable one.
    pub(crate) fn load(h5: &str) -> Option<Journal> {
        Journal::parse(&std::fs::read_to_string(root().join(journal_path(h5))).ok()?)
    }

    fn save(&self, h5: &str) -> Result<(), String> {
        let path = root().join(journal_path(h5));
        let tmp = path.with_extension("pieces.tmp");
        std::fs::write(&tmp, self.text())
            .and_then(|()| std::fs::rename(&tmp, &path))
            .map_err(|e| format!("{}: {e}", path.display()))
    }
}

fn parse_piece(line: &str) -> Option<Piece> {
    let f: Vec<&str> = line.strip_prefix("piece\t")?.split('\t').collect();
    let [pid, start, seen, rss, own, cmd, state, detail] = f.as_slice() else {
        return None;
    };
    let outcome = match *state {
        "running" => Outcome::Running,
        "interrupted" => Outcome::Interrupted {
            redone_s: detail.parse().ok()?,
        },
        "done" => Outcome::Done {
            json: detail.to_string(),
        },
        "failed" => Outcome::Failed {
            error: detail.to_string(),
        },
        _ => return None,
    };
    Some(Piece {
        pid: pid.parse().ok()?,
        start: start.parse().ok()?,
        seen: seen.parse().ok()?,
        rss_mib: rss.parse().ok()?,
        own_s: own.parse().ok()?,
        cmd: cmd.to_string(),
        outcome,
    })
}

/// `text` on one journal field: no tab, no line break.
fn one_field(text: &str) -> String {
    text.replace(['\t', '\n', '\r'], " ")
}

pub(crate) fn journal_path(h5: &str) -> String {
    format!("{h5}.pieces")
}

/// One run to make in pieces.
#[derive(Debug)]
pub(crate) struct PieceRun<'a> {
    pub(crate) crack: &'a Path,
    /// Result file, relative to the workspace root (it is in `args` as `--out`).
    pub(crate) h5: &'a str,
    /// The run's command as shown; a journal of another command is not continued.
    pub(crate) cmd: &'a str,
    /// Arguments of a fresh run. Its `--max-steps` is the run's own limit, and its
    /// `--threads` and `--checkpoint-every` are passed on to every resumed piece.
    pub(crate) args: &'a [String],
    /// Code key; `None`: nothing is continued.
    pub(crate) key: Option<&'a str>,
}

/// Whether a piece's summary says the run is over: any status but `running` and a
/// `stopped: max-steps` short of `target` systems.
pub(crate) fn finished(json: &str, target: Option<f64>) -> bool {
    match json_text(json, "status").as_str() {
        "running" => false,
        "stopped: max-steps" => target.is_some_and(|t| json_num(json, "steps") >= t),
        _ => true,
    }
}

/// The value after `flag` in `args`.
pub(crate) fn option<'a>(args: &'a [String], flag: &str) -> Option<&'a str> {
    let i = args.iter().position(|a| a == flag)?;
    args.get(i + 1).map(String::as_str)
}

/// `args` with the value of `flag` set to `value` (appended when absent).
fn with_option(args: &[String], flag: &str, value: &str) -> Vec<String> {
    let mut out = args.to_vec();
    match out.iter().position(|a| a == flag) {
        Some(i) if i + 1 < out.len() => out[i + 1] = value.to_string(),
        _ => out.extend([flag.to_string(), value.to_string()]),
    }
    out
}

fn now() -> f64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0.0, |d| d.as_secs_f64())
}

/// Modification time of `path` in seconds since the epoch.
fn mtime(path: &Path) -> Option<f64> {
    let m = std::fs::metadata(path).ok()?.modified().ok()?;
    Some(m.duration_since(UNIX_EPOCH).ok()?.as_secs_f64())
}

/// `VmHWM` of process `pid` in MiB, if it is still there to be read.
fn vm_hwm_mib(pid: u32) -> Option<f64> {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kib: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib / 1024.0)
}

/// Whether process `pid` is alive and has `h5` on its command line.
fn writes_file(pid: u32, h5: &str) -> bool {
    std::fs::read(format!("/proc/{pid}/cmdline"))
        .is_ok_and(|c| String::from_utf8_lossy(&c).split('\0').any(|a| a == h5))
}

impl PieceRun<'_> {
    /// Makes the run, or its next piece: continues an unfinished run of the same command
    /// and code key, starts a new one otherwise (always with `fresh`). `limit` stops the
    /// piece after that many systems of the whole run (the run's own limit when `None`).
    /// Does nothing when the journal says the run is over and no `limit` is given.
    ///
    /// # Errors
    /// The journal cannot be written, `crack` cannot be started, or the file's last piece
    /// is still running. A `crack` that fails is not an error: the journal's last piece
    /// says why.
    pub(crate) fn run(&self, fresh: bool, limit: Option<usize>) -> Result<Journal, String> {
        let target = self.target();
        let mut journal = match self.continued(fresh)? {
            Some(j) => j,
            None => {
                let _ = std::fs::remove_file(root().join(self.h5));
                Journal {
                    cmd: self.cmd.to_string(),
                    key: self.key.unwrap_or("-").to_string(),
                    pieces: Vec::new(),
                }
            }
        };
        if limit.is_none() && journal.last_json().is_some_and(|j| finished(j, target)) {
            return Ok(journal);
        }
        let args = if journal.pieces.is_empty() {
            match limit {
                Some(m) => with_option(self.args, "--max-steps", &m.to_string()),
                None => self.args.to_vec(),
            }
        } else {
            self.resume_args(limit.map(|m| m as f64).or(target))
        };
        self.piece(&mut journal, &args)?;
        Ok(journal)
    }

    /// The run's own step limit (`--max-steps` of its arguments).
    pub(crate) fn target(&self) -> Option<f64> {
        option(self.args, "--max-steps").and_then(|m| m.parse().ok())
    }

    /// The journal to continue, its killed piece closed; `None` to start again.
    fn continued(&self, fresh: bool) -> Result<Option<Journal>, String> {
        let Some(mut journal) = Journal::load(self.h5) else {
            return Ok(None);
        };
        let same = self.key.is_some_and(|k| k == journal.key) && journal.cmd == self.cmd;
        if fresh || !same || !root().join(self.h5).is_file() || journal.pieces.is_empty() {
            return Ok(None);
        }
        let checkpoint = mtime(&root().join(self.h5));
        if let Some(last) = journal.pieces.last_mut()
            && last.outcome == Outcome::Running
        {
            if writes_file(last.pid, self.h5) {
                return Err(format!(
                    "{} is still being written by process {} (a piece of an earlier \
                     reproduction): wait for it to end or stop it, then run this again",
                    self.h5, last.pid
                ));
            }
            let checkpoint = checkpoint
                .unwrap_or(last.start)
                .clamp(last.start, last.seen);
            last.own_s = last.seen - last.start;
            last.outcome = Outcome::Interrupted {
                redone_s: last.seen - checkpoint,
            };
            journal.save(self.h5)?;
        }
        Ok(Some(journal))
    }

    /// `crack run --resume FILE` with the run's threads and checkpoints, up to `max_steps`.
    fn resume_args(&self, max_steps: Option<f64>) -> Vec<String> {
        let mut args: Vec<String> = ["run", "--resume", self.h5]
            .iter()
            .map(|s| s.to_string())
            .collect();
        for flag in ["--threads", "--checkpoint-every"] {
            if let Some(v) = option(self.args, flag) {
                args.extend([flag.to_string(), v.to_string()]);
            }
        }
        if let Some(m) = max_steps {
            args.extend(["--max-steps".to_string(), format!("{m:.0}")]);
        }
        args.push("--json".into());
        args
    }

    /// Runs one piece with `args`, sampling its memory and keeping the journal current.
    fn piece(&self, journal: &mut Journal, args: &[String]) -> Result<(), String> {
        let cmd = crate::reproduce::command_line(args);
        eprintln!("$ {cmd}");
        let child = Command::new(self.crack)
            .args(args)
            .current_dir(root())
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .map_err(|e| format!("cannot run {}: {e}", self.crack.display()))?;
        let t = Instant::now();
        let start = now();
        let pid = child.id();
        journal.pieces.push(Piece {
            pid,
            start,
            seen: start,
            rss_mib: f64::NAN,
            own_s: 0.0,
            cmd,
            outcome: Outcome::Running,
        });
        journal.save(self.h5)?;
        let (tx, rx) = mpsc::channel();
        let waiter = std::thread::spawn(move || {
            let out = child.wait_with_output();
            let _ = tx.send(());
            out
        });
        let i = journal.pieces.len() - 1;
        while rx.recv_timeout(SAMPLE).is_err() {
            let p = &mut journal.pieces[i];
            p.seen = now();
            p.own_s = t.elapsed().as_secs_f64();
            if let Some(m) = vm_hwm_mib(pid) {
                p.rss_mib = p.rss_mib.max(m);
            }
            journal.save(self.h5)?;
        }
        let p = &mut journal.pieces[i];
        p.own_s = t.elapsed().as_secs_f64();
        p.seen = now();
        p.outcome = match waiter.join() {
            Ok(Ok(o)) if o.status.success() => Outcome::Done {
                json: String::from_utf8_lossy(&o.stdout)
                    .lines()
                    .last()
                    .unwrap_or("")
                    .to_string(),
            },
            Ok(Ok(o)) => {
                let stderr = String::from_utf8_lossy(&o.stderr);
                let last = stderr.lines().rev().find(|l| !l.trim().is_empty());
                Outcome::Failed {
                    error: last.unwrap_or("no message").trim().to_string(),
                }
            }
            Ok(Err(e)) => Outcome::Failed {
                error: format!("waiting for crack: {e}"),
            },
            Err(_) => Outcome::Failed {
                error: "the thread waiting for crack panicked".into(),
            },
        };
        journal.save(self.h5)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_journal_reads_back_what_it_wrote() {
        let j = Journal {
            cmd: "crack run --problem pb --out x.h5".into(),
            key: "tree".into(),
            pieces: vec![
                Piece {
                    pid: 12,
                    start: 1000.5,
                    seen: 1100.25,
                    rss_mib: 512.0,
                    own_s: 99.75,
                    cmd: "crack run --problem pb".into(),
                    outcome: Outcome::Interrupted { redone_s: 3.5 },
                },
                Piece {
                    pid: 13,
                    start: 1200.0,
                    seen: 1300.0,
                    rss_mib: f64::NAN,
                    own_s: 100.0,
                    cmd: "crack run --resume x.h5".into(),
                    outcome: Outcome::Failed {
                        error: "tab\there".into(),
                    },
                },
                Piece {
                    pid: 14,
                    start: 1400.0,
                    seen: 1450.0,
                    rss_mib: 700.0,
                    own_s: 50.0,
                    cmd: "crack run --resume x.h5".into(),
                    outcome: Outcome::Done {
                        json: r#"{"steps":9,"peak_rss_mib":800.5,"status":"failed: cut"}"#.into(),
                    },
                },
            ],
        };
        let back = Journal::parse(&j.text()).expect("a journal");
        assert_eq!(back.pieces.len(), 3);
        assert_eq!(back.pieces[0], j.pieces[0]);
        assert!(back.pieces[1].rss_mib.is_nan());
        assert_eq!(
            back.pieces[1].outcome,
            Outcome::Failed {
                error: "tab here".into()
            }
        );
        assert_eq!(back.pieces[2], j.pieces[2]);
        assert_eq!(back.wall_s(), 99.75 + 100.0 + 50.0);
        assert_eq!(back.redone_s(), 3.5);
        assert_eq!(
            back.peak_mib(),
            800.5,
            "the summary's peak beats the sample"
        );
        assert!(Journal::parse("not a journal\n").is_none());
        assert!(Journal::parse("command\tc\nkey\tk\npiece\t1\n").is_none());
    }

    #[test]
    fn a_run_is_over_unless_running_or_short_of_its_limit() {
        let json = |status: &str, steps: u32| format!(r#"{{"steps":{steps},"status":"{status}"}}"#);
        assert!(finished(&json("failed: cut from the supports", 5), None));
        assert!(!finished(&json("running", 5), None));
        assert!(!finished(&json("stopped: max-steps", 5), Some(10.0)));
        assert!(finished(&json("stopped: max-steps", 10), Some(10.0)));
        assert!(!finished(&json("stopped: max-steps", 10), None));
        let args: Vec<String> = ["run", "--max-steps", "7"].map(String::from).to_vec();
        assert_eq!(option(&args, "--max-steps"), Some("7"));
        assert_eq!(option(&args, "--threads"), None);
        assert_eq!(with_option(&args, "--max-steps", "3")[2], "3");
        assert_eq!(
            with_option(&args, "--threads", "2")[3..],
            ["--threads", "2"]
        );
    }
}
