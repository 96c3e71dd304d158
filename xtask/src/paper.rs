//! The paper's numbers that the reproduction prints beside ours, read from
//! `data/paper.toml` (each entry there names the table, figure or section it comes from).
//!
//! The report never writes one of the paper's values as a literal: it takes it from here,
//! so that a reader can check every one against the paper in one file, and a typo is
//! fixed in one place.
//!
//! # References
//! S. Gavoille, A. Delaplace, C. Rey, "Application of a recycling Krylov subspace strategy
//! for discrete element method applied to brittle crack problems", European Journal of
//! Computational Mechanics 18 (2009) 647–667, doi:10.3166/EJCM.18.647-667.

use serde::Deserialize;

use crate::root;

/// Where the paper's numbers live, relative to the workspace root.
pub(crate) const PAPER_TOML: &str = "data/paper.toml";

/// Everything `data/paper.toml` holds.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct Paper {
    /// Particles per side of each problem's lattice (§2.3).
    pub(crate) lattice: Lattice,
    /// Table 1: the initial stiffness matrices.
    pub(crate) table1: Table1,
    /// Table 2: IC(ξ) on P0.
    pub(crate) table2: Table2,
    /// §3.2: GIRKS against PCG on P0.
    pub(crate) girks: Girks,
    /// Table 3: best results on PA.
    pub(crate) table3: Best,
    /// Table 4: best results on PB.
    pub(crate) table4: Best,
}

/// Particles per side of each problem's lattice.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct Lattice {
    pub(crate) p0: Vec<u64>,
    pub(crate) pa: Vec<u64>,
    pub(crate) pb: Vec<u64>,
}

/// Table 1, one row per problem.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct Table1 {
    pub(crate) p0: Matrix,
    pub(crate) pa: Matrix,
    pub(crate) pb: Matrix,
}

/// One row of Table 1.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct Matrix {
    pub(crate) dofs: u64,
    /// Nonzeros of the stiffness, both triangles.
    pub(crate) nnz: u64,
    /// nnz/dofs², in per cent.
    pub(crate) fill_percent: f64,
}

/// Table 2, one entry per column in each row.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct Table2 {
    /// Systems of P0 to failure.
    pub(crate) systems: u64,
    /// The ξ the paper keeps after this table (one of `xi`).
    pub(crate) chosen_xi: f64,
    pub(crate) xi: Vec<f64>,
    pub(crate) nnz: Vec<u64>,
    /// nnz of the factor over nnz of K.
    pub(crate) size_ratio: Vec<f64>,
    pub(crate) ic_time_s: Vec<f64>,
    pub(crate) first_iterations: Vec<u64>,
    pub(crate) total_time_s: Vec<u64>,
}

impl Table2 {
    /// The factor size ratio of the chosen ξ.
    pub(crate) fn chosen_size_ratio(&self) -> f64 {
        self.xi
            .iter()
            .position(|&x| x == self.chosen_xi)
            .map_or(f64::NAN, |i| self.size_ratio[i])
    }
}

/// Total iterations on P0 to failure, §3.2.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct Girks {
    pub(crate) girks_iterations: u64,
    pub(crate) pcg_iterations: u64,
}

/// Tables 3 and 4: the paper's best SRKS run against PCG on PA or PB.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct Best {
    /// Systems of the compared runs.
    pub(crate) systems: u64,
    /// Whether those runs go to failure (PA) or are the first systems of a longer one (PB).
    pub(crate) to_failure: bool,
    /// Ritz threshold δ of the best SRKS run.
    pub(crate) delta: f64,
    pub(crate) pcg_first_iterations: u64,
    pub(crate) pcg_time_min: u64,
    pub(crate) pcg_iterations: u64,
    pub(crate) srks_ritz_vectors: u64,
    pub(crate) srks_time_min: u64,
    pub(crate) srks_iterations: u64,
    /// PCG time over SRKS time.
    pub(crate) time_ratio: f64,
    /// PCG iterations over SRKS iterations.
    pub(crate) iteration_ratio: f64,
}

impl Best {
    /// δ as the paper writes it and as `crack run --delta` takes it (`1e-10`).
    pub(crate) fn delta_arg(&self) -> String {
        format!("{:e}", self.delta)
    }
}

impl Paper {
    /// Reads and checks `data/paper.toml`.
    pub(crate) fn load() -> Result<Paper, String> {
        let path = root().join(PAPER_TOML);
        let text =
            std::fs::read_to_string(&path).map_err(|e| format!("{}: {e}", path.display()))?;
        Paper::parse(&text).map_err(|e| format!("{PAPER_TOML}: {e}"))
    }

    /// Parses the text of `data/paper.toml`: an error names a missing, unknown or
    /// ill-typed key, or a Table 2 row of the wrong length.
    pub(crate) fn parse(text: &str) -> Result<Paper, String> {
        let paper: Paper = toml::from_str(text).map_err(|e| e.to_string())?;
        paper.check()?;
        Ok(paper)
    }

    fn check(&self) -> Result<(), String> {
        let t = &self.table2;
        let columns = t.xi.len();
        for (row, len) in [
            ("nnz", t.nnz.len()),
            ("size_ratio", t.size_ratio.len()),
            ("ic_time_s", t.ic_time_s.len()),
            ("first_iterations", t.first_iterations.len()),
            ("total_time_s", t.total_time_s.len()),
        ] {
            if len != columns {
                return Err(format!(
                    "[table2] {row} has {len} entries, but xi has {columns}"
                ));
            }
        }
        if !t.xi.contains(&t.chosen_xi) {
            return Err(format!(
                "[table2] chosen_xi = {:e} is none of the xi columns",
                t.chosen_xi
            ));
        }
        for (name, cells) in [
            ("p0", &self.lattice.p0),
            ("pa", &self.lattice.pa),
            ("pb", &self.lattice.pb),
        ] {
            if !(2..=3).contains(&cells.len()) {
                return Err(format!(
                    "[lattice] {name} has {} sides; a lattice has 2 or 3",
                    cells.len()
                ));
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn text() -> String {
        std::fs::read_to_string(root().join(PAPER_TOML)).expect("data/paper.toml is readable")
    }

    #[test]
    fn the_paper_file_parses_with_every_value_the_report_needs() {
        let paper = Paper::load().unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(paper.table3.delta_arg(), "1e-10");
        assert_eq!(paper.table4.delta_arg(), "1e-5");
        assert_eq!(paper.table2.chosen_size_ratio(), 0.902);
    }

    /// The dotted paths of every value and table in `table`.
    fn keys(prefix: &str, table: &toml::Table, out: &mut Vec<String>) {
        for (k, v) in table {
            let path = if prefix.is_empty() {
                k.clone()
            } else {
                format!("{prefix}.{k}")
            };
            if let toml::Value::Table(t) = v {
                keys(&path, t, out);
            }
            out.push(path);
        }
    }

    /// `table` without the value at the dotted `path`.
    fn without(mut table: toml::Table, path: &str) -> toml::Table {
        let mut parts: Vec<&str> = path.split('.').collect();
        let last = parts.pop().expect("a key");
        let mut t = &mut table;
        for p in parts {
            t = t
                .get_mut(p)
                .and_then(toml::Value::as_table_mut)
                .expect("a table");
        }
        t.remove(last).expect("the key is there");
        table
    }

    #[test]
    fn every_missing_key_is_named_in_the_error() {
        let table: toml::Table = toml::from_str(&text()).unwrap();
        let mut all = Vec::new();
        keys("", &table, &mut all);
        assert!(all.len() > 30, "the file has its keys: {all:?}");
        for path in all {
            let cut = toml::to_string(&without(table.clone(), &path)).unwrap();
            let err = Paper::parse(&cut).expect_err("a key was removed, the file must not parse");
            let key = path.rsplit('.').next().unwrap();
            assert!(
                err.contains(key),
                "error for {path} does not name it: {err}"
            );
        }
    }

    #[test]
    fn inconsistent_tables_are_refused_with_a_reason() {
        let text = text();
        let short = text.replace(
            "first_iterations = [138, 94, 67, 45, 36, 20]",
            "first_iterations = [138, 94, 67, 45, 36]",
        );
        assert_ne!(short, text, "the row to shorten is in the file");
        let err = Paper::parse(&short).expect_err("a short row");
        assert!(err.contains("first_iterations has 5 entries"), "{err}");

        let unchosen = text.replace("chosen_xi = 1e-8", "chosen_xi = 3e-8");
        assert_ne!(unchosen, text);
        assert!(
            Paper::parse(&unchosen)
                .expect_err("no such column")
                .contains("chosen_xi")
        );

        let typo = text.replace("pcg_time_min = 133", "pcg_time_mins = 133");
        assert_ne!(typo, text);
        assert!(
            Paper::parse(&typo)
                .expect_err("unknown key")
                .contains("pcg_time_mins")
        );

        let ill_typed = text.replace("delta = 1e-10", "delta = \"1e-10\"");
        assert!(Paper::parse(&ill_typed).is_err());
        assert!(Paper::parse("not = [toml").is_err());
    }
}
