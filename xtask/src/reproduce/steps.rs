//! The runs of each step: which `crack` commands it issues, at which size, and which
//! figures it draws from them. Each step hands its outcomes to the function of
//! [`super::sections`] that writes its section.

use super::sections::{
    self, CrackRun, FIG2_FILE, FIG3_FILES, LargePlots, LargeRuns, TimingRuns, int, mode_note,
};
use super::{
    COARSE_INCREMENT, FINE_INCREMENT, Large, NOTCHED, PA_SWEEP_FASTEST, Repro, RunResult, XI_SWEEP,
};

impl Repro {
    /// The section of `docs/results.md` of one step.
    pub(super) fn step(&self, step: &str) -> String {
        match step {
            "table1" => self.table1(),
            "table2" => self.table2(),
            "p0" => self.p0_solvers(),
            "fig2-3" => self.fig2_3(),
            "pa" => self.large(Large::Pa),
            "pb" => self.large(Large::Pb),
            "timing" => self.timing(),
            super::failure::STEP => self.pb_failure(),
            _ => self.cracks(),
        }
    }

    /// Table 1: `crack mesh` of P0, PA and PB at the paper's sizes.
    fn table1(&self) -> String {
        let meshes: Vec<(&str, _)> = ["p0", "pa", "pb"]
            .into_iter()
            .map(|p| {
                let inv =
                    self.crack(&["mesh".into(), "--problem".into(), p.into(), "--json".into()]);
                if inv.error.is_none() {
                    eprintln!(
                        "xtask:   {} dofs, {} nonzeros, fill {:.4} %",
                        inv.num("dofs"),
                        inv.num("nnz"),
                        100.0 * inv.num("fill_ratio")
                    );
                }
                (p, inv)
            })
            .collect();
        sections::table1(&self.paper, &meshes)
    }

    /// Table 2: PCG on P0 for each ξ of [`XI_SWEEP`].
    fn table2(&self) -> String {
        let runs: Vec<(&str, RunResult)> = XI_SWEEP
            .into_iter()
            .map(|xi| {
                let mut extra = vec!["--xi", xi];
                extra.extend_from_slice(self.sizes().p0);
                let name = format!("xi-{xi}");
                (
                    xi,
                    self.run(&["--problem", "p0"], "pcg", &extra, "table2", &name),
                )
            })
            .collect();
        sections::table2(&self.paper, self.quick.get(), &runs)
    }

    /// Figs 6–7: the six solvers on P0 and their iterations per system.
    fn p0_solvers(&self) -> String {
        let solvers = [
            "pcg",
            "girks",
            "srks",
            "srks-explicit",
            "direct",
            "direct-update",
        ];
        let results: Vec<RunResult> = solvers
            .iter()
            .map(|solver| self.run(&["--problem", "p0"], solver, self.sizes().p0, "p0", solver))
            .collect();
        let iterative: Vec<&str> = results
            .iter()
            .filter(|r| r.ok() && !r.row.solver.starts_with("direct"))
            .map(|r| r.h5.as_str())
            .collect();
        let plot = self.plot(&iterative, "p0", &[("iterations.png", "p0_iterations.png")]);
        sections::p0_solvers(&self.paper, self.quick.get(), &results, plot)
    }

    /// Figs 2–3: elastic prediction and monotonic loading on the notched specimen.
    fn fig2_3(&self) -> String {
        let cfg = ["--config", NOTCHED];
        let notched = self.sizes().notched;
        let monotonic = |increment| {
            let mut args = vec!["--algorithm", "monotonic", "--increment", increment];
            args.extend_from_slice(notched);
            args
        };
        let fine = monotonic(FINE_INCREMENT);
        let coarse = monotonic(COARSE_INCREMENT);
        let mut literal = coarse.clone();
        literal.push("--no-equilibrate");
        let runs = [
            (
                "elastic prediction",
                self.run(&cfg, "direct-update", notched, "fig2-3", "elastic"),
            ),
            (
                "monotonic, increment 0.02",
                self.run(&cfg, "direct", &fine, "fig2-3", "monotonic-fine"),
            ),
            (
                "monotonic, increment 0.5",
                self.run(&cfg, "pcg", &coarse, "fig2-3", "monotonic-coarse"),
            ),
            (
                "monotonic, increment 0.5, one solve per increment (paper §2.2.1)",
                self.run(&cfg, "srks", &literal, "fig2-3", "monotonic-coarse-paper"),
            ),
        ];
        let files: Vec<&str> = runs
            .iter()
            .filter(|(_, r)| r.ok())
            .map(|(_, r)| r.h5.as_str())
            .collect();
        let fig2 = self.plot(&files, "fig2", &[("force_displacement.png", FIG2_FILE)]);
        let fig3 = runs
            .iter()
            .zip(FIG3_FILES)
            .map(|((_, r), file)| {
                r.ok().then(|| {
                    let dir = file.trim_end_matches(".png");
                    self.plot(&[r.h5.as_str()], dir, &[("crack.png", file)])
                })
            })
            .collect();
        sections::fig2_3(&runs, fig2, fig3)
    }

    /// Tables 3–4 and Figs 8–10: PCG, direct-update and SRKS-explicit for a δ sweep on
    /// PA or PB.
    fn large(&self, problem: Large) -> String {
        let name = problem.name();
        let sizes = problem.comparison(self.sizes());
        let prefix = problem.sweep(self.sizes());
        let paper_delta = problem.best(&self.paper).delta_arg();
        let on = ["--problem", name];
        let srks = |delta: &str, extra: &[&str], file: String| -> RunResult {
            let mut args = vec!["--delta", delta];
            args.extend_from_slice(extra);
            self.run(&on, "srks-explicit", &args, name, &file)
        };
        let full_pa = problem == Large::Pa && !self.quick.get();
        let pcg = self.run(&on, "pcg", sizes, name, "pcg");
        let direct = self.run(&on, "direct-update", sizes, name, "direct-update");
        let main = prefix.map(|_| {
            srks(
                &paper_delta,
                sizes,
                format!("srks-explicit-delta-{paper_delta}"),
            )
        });
        let fastest = full_pa.then(|| {
            srks(
                PA_SWEEP_FASTEST,
                sizes,
                format!("srks-explicit-delta-{PA_SWEEP_FASTEST}"),
            )
        });
        let prefix_pcg = prefix.map(|extra| self.run(&on, "pcg", extra, name, "pcg-sweep"));
        let sweep = self
            .sizes()
            .deltas
            .iter()
            .map(|d| {
                let r = match prefix {
                    Some(extra) => srks(d, extra, format!("srks-explicit-sweep-delta-{d}")),
                    None => srks(d, sizes, format!("srks-explicit-delta-{d}")),
                };
                (*d, r)
            })
            .collect();
        let shared = {
            let st = self.stats.borrow();
            st.jobs > 1 || st.resumed > 0
        };
        let runs = LargeRuns {
            problem,
            quick: self.quick.get(),
            prefix,
            pcg,
            direct,
            main,
            fastest,
            prefix_pcg,
            sweep,
            shared,
            paper_delta,
        };
        let plots = self.large_plots(&runs);
        sections::large(&self.paper, &runs, plots)
    }

    /// The δ sweep's figure and the iterations per system of PCG and the best SRKS run.
    fn large_plots(&self, runs: &LargeRuns) -> LargePlots {
        let name = runs.problem.name();
        let upper = runs.problem.upper();
        let sweep_png = format!("{name}_delta_sweep.png");
        let sweep = match (runs.prefix, &runs.main, &runs.prefix_pcg) {
            (Some(extra), Some(_), Some(prefix_pcg)) => self.plot_sweep(
                Some(prefix_pcg),
                &runs.sweep,
                &format!("{upper}: δ sweep ({})", extra.join(" ")),
                &sweep_png,
            ),
            _ => self.plot_sweep(
                Some(&runs.pcg),
                &runs.sweep,
                &format!(
                    "{upper}: δ sweep ({})",
                    mode_note(runs.quick, "paper sizes")
                ),
                &sweep_png,
            ),
        };
        let files: Vec<&str> = [Some(&runs.pcg), runs.best().map(|(_, b)| b)]
            .into_iter()
            .flatten()
            .filter(|r| r.ok())
            .map(|r| r.h5.as_str())
            .collect();
        let iterations_png = format!("{name}_iterations.png");
        let iterations = self.plot(&files, name, &[("iterations.png", &iterations_png)]);
        LargePlots { sweep, iterations }
    }

    /// PCG against SRKS-explicit (at the paper's δ) on the first systems of PA and PB,
    /// for times to compare: with `--jobs 1` each run has the machine to itself.
    fn timing(&self) -> String {
        let problems: Vec<TimingRuns> = [Large::Pa, Large::Pb]
            .into_iter()
            .map(|problem| {
                let name = problem.name();
                let extra = problem.timing(self.sizes());
                let on = ["--problem", name];
                let pcg = self.run(&on, "pcg", extra, "timing", &format!("{name}-pcg"));
                let delta = problem.best(&self.paper).delta_arg();
                let mut args = vec!["--delta", delta.as_str()];
                args.extend_from_slice(extra);
                let file = format!("{name}-srks-explicit");
                let srks = self.run(&on, "srks-explicit", &args, "timing", &file);
                TimingRuns { problem, pcg, srks }
            })
            .collect();
        sections::timing(&self.paper, &problems)
    }

    /// Crack pictures: P0, PA and PB run to failure (or their step limit).
    fn cracks(&self) -> String {
        let sizes = self.sizes();
        let runs: Vec<CrackRun> = [
            ("p0", sizes.crack_p0),
            ("pa", sizes.crack_pa),
            ("pb", sizes.crack_pb),
        ]
        .into_iter()
        .map(|(p, (extra, solver))| {
            (
                p,
                solver,
                self.run(&["--problem", p], solver, extra, "cracks", p),
            )
        })
        .collect();
        let plots = runs
            .iter()
            .map(|(p, _, r)| {
                r.ok().then(|| {
                    let (crack, fd) = sections::crack_files(p);
                    self.plot(
                        &[r.h5.as_str()],
                        &format!("{p}-crack"),
                        &[("crack.png", &crack), ("force_displacement.png", &fd)],
                    )
                })
            })
            .collect();
        sections::cracks(&runs, plots)
    }

    /// `crack plot-sweep` of the successful runs of a δ sweep, with the PCG run (if any)
    /// as the reference line, drawn to `docs/figures/FILE`. Returns the command, or why it failed.
    pub(super) fn plot_sweep(
        &self,
        pcg: Option<&RunResult>,
        sweep: &[(&str, RunResult)],
        title: &str,
        file: &str,
    ) -> Result<String, String> {
        let ok: Vec<&(&str, RunResult)> = sweep.iter().filter(|(_, r)| r.ok()).collect();
        if ok.is_empty() {
            return Err("no SRKS-explicit run succeeded".into());
        }
        let list = |f: &dyn Fn(&RunResult) -> String| -> String {
            ok.iter().map(|(_, r)| f(r)).collect::<Vec<_>>().join(",")
        };
        let mut args: Vec<String> = vec![
            "plot-sweep".into(),
            "--delta".into(),
            ok.iter().map(|(d, _)| *d).collect::<Vec<_>>().join(","),
            "--ritz".into(),
            list(&|r| int(r.row.ritz_vectors)),
            "--iterations".into(),
            list(&|r| int(r.row.total_iterations)),
            "--time".into(),
            list(&|r| format!("{:.2}", r.row.wall_s)),
        ];
        if let Some(pcg) = pcg.filter(|p| p.ok()) {
            args.extend([
                "--pcg-iterations".into(),
                int(pcg.row.total_iterations),
                "--pcg-time".into(),
                format!("{:.2}", pcg.row.wall_s),
            ]);
        }
        args.extend([
            "--title".into(),
            title.to_string(),
            "--out".into(),
            format!("docs/figures/{file}"),
        ]);
        let inv = self.crack(&args);
        match inv.error {
            None => {
                eprintln!("xtask:   docs/figures/{file}");
                Ok(inv.cmd)
            }
            Some(e) => Err(format!("`{}` failed: {e}", inv.cmd)),
        }
    }
}
