//! `cargo xtask size-effect [--quick] [--jobs N]`: the size-effect study of
//! `docs/size-effect.md`.
//!
//! It runs `crack size-effect` on `data/configs/size-effect-beam.toml` (a 2D notched beam
//! in three-point bending, every length a multiple of its depth D) with `direct-update`,
//! then writes `docs/size-effect.md` around the report crack makes (the table of nominal
//! strengths per depth, Bažant's fitted law) with the figure in `docs/figures/`. The full
//! study is [`FULL`]; `--quick` is [`QUICK`], into `results/size-effect-quick/` and
//! `docs/figures/size_effect_quick.png`, leaving the document alone. The study's
//! directory keeps every seed's result file, so a stopped study continues when run again.

use std::time::Instant;

use crate::reproduce::command_line;
use crate::root;

/// A study: its depths (cells along y) and seeds.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Study {
    depths: &'static str,
    seeds: &'static str,
    dir: &'static str,
    figure: &'static str,
}

/// Four depths over a factor 8 (16 to 128 cells, 1 024 to 65 536 cells), 16 seeds each.
const FULL: Study = Study {
    depths: "16,32,64,128",
    seeds: "1..=16",
    dir: "results/size-effect",
    figure: "size_effect.png",
};

/// Four depths over a factor 8 (8 to 64 cells), 8 seeds each: a minute or two.
const QUICK: Study = Study {
    depths: "8,16,32,64",
    seeds: "1..=8",
    dir: "results/size-effect-quick",
    figure: "size_effect_quick.png",
};

const CONFIG: &str = "data/configs/size-effect-beam.toml";

/// The options: `--quick`, `--jobs N`.
fn parse(args: &[String]) -> Result<(Study, usize), String> {
    let mut study = FULL;
    let mut jobs = 2;
    let mut it = args.iter();
    while let Some(a) = it.next() {
        match a.as_str() {
            "--quick" => study = QUICK,
            "--jobs" => {
                jobs = it
                    .next()
                    .and_then(|v| v.parse().ok())
                    .filter(|&j| j > 0)
                    .ok_or("--jobs needs a positive integer")?;
            }
            other => {
                return Err(format!(
                    "size-effect: unknown option `{other}` (--quick, --jobs N)"
                ));
            }
        }
    }
    Ok((study, jobs))
}

/// The `crack` arguments of `study`.
fn crack_args(study: &Study, jobs: usize) -> Vec<String> {
    let jobs = jobs.to_string();
    [
        "size-effect",
        "--config",
        CONFIG,
        "--solver",
        "direct-update",
        "--depths",
        study.depths,
        "--seeds",
        study.seeds,
        "--jobs",
        &jobs,
        "--out",
        study.dir,
    ]
    .map(String::from)
    .to_vec()
}

pub(crate) fn size_effect(args: &[String]) -> Result<(), String> {
    let (study, jobs) = parse(args)?;
    let crack = crate::build_crack()?;
    let start = Instant::now();
    let crack_args = crack_args(&study, jobs);
    eprintln!("xtask: $ {}", command_line(&crack_args));
    let status = std::process::Command::new(&crack)
        .args(&crack_args)
        .current_dir(root())
        .status()
        .map_err(|e| format!("cannot run {}: {e}", crack.display()))?;
    let dir = root().join(study.dir);
    let report = std::fs::read_to_string(dir.join("size-effect.md"))
        .map_err(|e| format!("{}: {e} (crack size-effect failed?)", dir.display()))?;
    let figures = root().join("docs/figures");
    std::fs::create_dir_all(&figures).map_err(|e| format!("{}: {e}", figures.display()))?;
    let png = figures.join(study.figure);
    std::fs::copy(dir.join("size_effect.png"), &png)
        .map_err(|e| format!("{}: {e}", png.display()))?;
    let minutes = start.elapsed().as_secs_f64() / 60.0;
    if !status.success() {
        return Err(format!(
            "crack size-effect failed; its report is {}",
            dir.join("size-effect.md").display()
        ));
    }
    if study == QUICK {
        eprintln!(
            "xtask: {} and {} in {minutes:.1} min",
            dir.join("size-effect.md").display(),
            png.display()
        );
        return Ok(());
    }
    let doc = root().join("docs/size-effect.md");
    let text = document(&report, &command_line(&crack_args));
    std::fs::write(&doc, text).map_err(|e| format!("{}: {e}", doc.display()))?;
    eprintln!("xtask: wrote {} in {minutes:.1} min", doc.display());
    Ok(())
}

/// `docs/size-effect.md`: what the study is, its commands, the figure and `report`.
fn document(report: &str, command: &str) -> String {
    format!(
        "# The size effect\n\n\
         Geometrically similar notched beams in three-point bending ({config}: length 4 D, \
         span 3.5 D on point supports, a point load at mid-span, a notch 0.3 D deep) of \
         four depths D over a factor 8, sixteen lattice seeds each. The lattice spacing h, the material's \
         length scale, is the same at every size, so the larger beams hold more particles \
         across their depth; the bond strengths are scattered by ±20 % (uniform) and only \
         tensile axial strain breaks a bond (`breaking = \"tension\"`). A run ends when \
         the force falls below 10 % of its peak or the crack cuts the load from the \
         supports. The nominal \
         strength of a seed is σ_N = P_max / (b D), P_max its peak force and b the \
         thickness.\n\n\
         Bažant's size-effect law σ_N = B f_t / √(1 + D/D₀) (Bažant 1984; Bažant & \
         Planas 1998, §1.4) goes from strength theory (σ_N constant, D ≪ D₀) to linear \
         elastic fracture mechanics (σ_N ∝ D^(−1/2), D ≫ D₀); it is fitted by the linear \
         regression of 1/σ_N² on D over every seed.\n\n\
         Made by `cargo xtask size-effect`, which runs\n\n\
         ```sh\n{command}\n```\n\n\
         (`cargo xtask size-effect --quick`: depths {qd}, seeds {qs}, into {qdir}). The \
         study's directory keeps every seed's result file: run again, it skips the \
         finished seeds. The last column of the table is the wall time of a depth's runs \
         summed (one thread each, two at once, on two cores shared with other work).\n\n\
         ![σ_N against D](figures/{fig})\n\n\
         {report}",
        config = format_args!("[`{CONFIG}`](../{CONFIG})"),
        qd = QUICK.depths,
        qs = QUICK.seeds,
        qdir = QUICK.dir,
        fig = FULL.figure,
    )
}

#[cfg(test)]
mod tests {
    use std::path::Path;

    use super::*;

    #[test]
    fn options_pick_the_study_and_reject_the_unknown() {
        assert_eq!(parse(&[]).unwrap(), (FULL, 2));
        let quick = ["--quick", "--jobs", "1"].map(String::from);
        assert_eq!(parse(&quick).unwrap(), (QUICK, 1));
        assert!(parse(&["--jobs".into(), "0".into()]).is_err());
        assert!(parse(&["--fast".into()]).unwrap_err().contains("--fast"));
    }

    #[test]
    fn both_studies_span_a_factor_eight_in_depth_with_at_least_eight_seeds() {
        for s in [FULL, QUICK] {
            let d: Vec<u32> = s.depths.split(',').map(|v| v.parse().unwrap()).collect();
            assert!(d.len() >= 4 && d[d.len() - 1] >= 8 * d[0], "{s:?}");
            let (a, b) = s.seeds.split_once("..=").unwrap();
            let n = b.parse::<u32>().unwrap() - a.parse::<u32>().unwrap() + 1;
            assert!(n >= 8, "{s:?}");
        }
        assert!(Path::new(&root().join(CONFIG)).is_file());
    }
}
