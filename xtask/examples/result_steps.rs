//! `result_steps --in FILE [--time-png PNG --title TITLE]`: the per-step records of a `crack`
//! result file as text, for `cargo xtask reproduce`, which keeps HDF5 out of its own build
//! (xtask must build on a machine that still lacks the HDF5 library it installs).
//!
//! Built by `cargo build --release -p xtask --example result_steps --features result-steps`. It reads the file with
//! `crack_driver::results::read_results` and prints tab-separated lines:
//!
//! - `meta KEY VALUE`: `problem`, `solver`, `status`, `dim`, `particles`, `bonds`, and
//!   `axis_min`, `axis_max`, the extent of the nuclei along the last axis (the loading axis
//!   of P0 and PB: y in 2D, z in 3D);
//! - `step I FORCE DISPLACEMENT ITERATIONS SOLVE_TIME N_BROKEN`, one per row of `/steps`;
//! - `broken BOND CENTROID |NORMAL|`, one per broken bond of `/final/broken`: the facet
//!   centroid's coordinate and the absolute normal component along the last axis.
//!
//! Floating-point values are printed in Rust's shortest round-trip form, so they read back
//! bit for bit. With `--time-png` it also draws the solve time of each system with
//! `crack_driver::plot::per_system`.

use std::path::PathBuf;
use std::process::ExitCode;

fn main() -> ExitCode {
    match run(&std::env::args().skip(1).collect::<Vec<_>>()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("result_steps: {e}");
            ExitCode::FAILURE
        }
    }
}

fn run(args: &[String]) -> Result<(), String> {
    let mut input = None;
    let mut png = None;
    let mut title = String::from("time per system");
    let mut it = args.iter();
    while let Some(a) = it.next() {
        let mut value = || it.next().cloned().ok_or(format!("{a} needs a value"));
        match a.as_str() {
            "--in" => input = Some(PathBuf::from(value()?)),
            "--time-png" => png = Some(PathBuf::from(value()?)),
            "--title" => title = value()?,
            other => return Err(format!("unknown option {other}")),
        }
    }
    let input = input.ok_or("--in FILE is required")?;
    let (meta, mesh, steps, state) =
        crack_driver::results::read_results(&input).map_err(|e| e.to_string())?;
    let axis = meta.dim as usize - 1;
    let (lo, hi) = mesh
        .nuclei
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), x| {
            (lo.min(x[axis]), hi.max(x[axis]))
        });
    let mut out = String::new();
    for (k, v) in [
        ("problem", meta.problem.clone()),
        ("solver", meta.solver.clone()),
        ("status", state.status.replace(['\t', '\n'], " ")),
        ("dim", meta.dim.to_string()),
        ("particles", mesh.nuclei.len().to_string()),
        ("bonds", mesh.bonds.len().to_string()),
        ("axis_min", format!("{lo:?}")),
        ("axis_max", format!("{hi:?}")),
    ] {
        out.push_str(&format!("meta\t{k}\t{v}\n"));
    }
    for (i, s) in steps.iter().enumerate() {
        out.push_str(&format!(
            "step\t{i}\t{:?}\t{:?}\t{}\t{:?}\t{}\t{:?}\t{:?}\t{:?}\n",
            s.force,
            s.displacement,
            s.iterations,
            s.solve_time,
            s.n_broken,
            s.update_time,
            s.criterion_time,
            s.step_time
        ));
    }
    for (b, _) in state.broken.iter().enumerate().filter(|(_, x)| **x != 0) {
        out.push_str(&format!(
            "broken\t{b}\t{:?}\t{:?}\n",
            mesh.facet_centroid[b][axis],
            mesh.facet_normal[b][axis].abs()
        ));
    }
    // Written, not printed: a closed pipe is an error to report, not a panic.
    std::io::Write::write_all(&mut std::io::stdout(), out.as_bytes())
        .map_err(|e| format!("writing the records: {e}"))?;
    if let Some(png) = png {
        let times: Vec<f64> = steps.iter().map(|s| s.solve_time).collect();
        crack_driver::plot::per_system(
            &[(meta.solver.as_str(), &times)],
            &png,
            &title,
            "solve time (s)",
        )
        .map_err(|e| e.to_string())?;
    }
    Ok(())
}
