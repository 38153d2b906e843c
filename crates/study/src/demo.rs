//! The embedded study of `canalid demo`: paper 000's eq. (17) under the paper's PRBS (the
//! nominal experiment) and two synthetic operating points, written as data files and a
//! study file that [`crate::Study::from_toml`] reads, so that the whole procedure runs on
//! something real from any front end (the command line's `demo`, Python's
//! `canalid.demo_study`).
//!
//! ```no_run
//! let dir = std::env::temp_dir().join("bocal-demo");
//! let study_file = canalid_study::demo::write_demo_study(&dir, 1)?;
//! let study = canalid_study::Study::from_toml(&study_file)?;
//! # Ok::<(), canalid_study::error::StudyError>(())
//! ```

use crate::error::StudyError;
use crate::report::write_atomic;
use canalid_data::{write_csv, Dataset};
use canalid_ident::synthetic::{
    bocal_experiment, paper000_operating_point, paper000_prbs, simulate_with_noise,
};
use std::path::{Path, PathBuf};

/// The data file of the nominal experiment.
pub const NOMINAL_DATA: &str = "bocal-prbs.csv";

/// The study file.
pub const STUDY_FILE: &str = "study.toml";

/// The operating points besides the nominal one: eq. (17) with its time constants, gain and
/// delay changed ([`paper000_operating_point`]: name, time scale, gain scale, `nk`), as
/// stand-ins for other flow regimes.
pub const OPERATING_POINTS: [(&str, f64, f64, usize); 2] =
    [("slower", 1.3, 1.25, 7), ("faster", 0.8, 0.8, 5)];

/// The files [`write_demo_study`] writes, in its folder.
pub const FILES: [&str; 4] = [
    NOMINAL_DATA,
    "bocal-slower.csv",
    "bocal-faster.csv",
    STUDY_FILE,
];

fn write_failed(path: &Path, e: impl std::fmt::Display) -> StudyError {
    StudyError::Write {
        path: path.display().to_string(),
        source: std::io::Error::other(e.to_string()),
    }
}

/// Writes `ds` as CSV (time column `time_s`) atomically: a temporary file, then a rename.
fn write_data(path: &Path, ds: &Dataset) -> Result<(), StudyError> {
    let tmp = path.with_extension("csv.tmp");
    if let Err(e) = write_csv(&tmp, ds, Some("time_s")) {
        let _ = std::fs::remove_file(&tmp);
        return Err(write_failed(path, e));
    }
    std::fs::rename(&tmp, path).map_err(|source| StudyError::Write {
        path: path.display().to_string(),
        source,
    })
}

/// The nominal experiment: eq. (17) under the paper's PRBS (±100 cm on multiples of 600 s,
/// holds of at most 3000 s), 7 h at 60 s, innovations N(0, 0.05^2), columns `gate_cm` and
/// `level` (deviation variables).
pub fn nominal_dataset(seed: u64) -> Result<Dataset, StudyError> {
    let exp = bocal_experiment(seed).map_err(|e| write_failed(Path::new(NOMINAL_DATA), e))?;
    Dataset::new(
        60.0,
        vec!["gate_cm".into(), "level".into()],
        vec![exp.u, exp.y],
    )
    .map_err(|e| write_failed(Path::new(NOMINAL_DATA), e))
}

/// Writes the experiments of the other operating points and the study file into `dir`
/// (the nominal data file is written by the caller, [`write_demo_study`] or the command
/// line's demo before its search); returns the study file's path.
pub fn write_operating_points_and_study(dir: &Path, seed: u64) -> Result<PathBuf, StudyError> {
    let mut experiments = vec![format!(
        "[[experiment]]\nname = \"nominal\"\ndata = \"{NOMINAL_DATA}\"\ninput = \"gate_cm\"\noutput = \"level\"\ntime = \"time_s\"\noperating_point = \"paper 000, eq. (17)\"\n"
    )];
    for (k, (name, time_scale, gain_scale, nk)) in OPERATING_POINTS.iter().enumerate() {
        let model = paper000_operating_point(*time_scale, *gain_scale, *nk);
        let seed = seed.wrapping_add(k as u64 + 1);
        let file = format!("bocal-{name}.csv");
        let path = dir.join(&file);
        let u = paper000_prbs(seed)
            .generate()
            .map_err(|e| write_failed(&path, e))?;
        let exp = simulate_with_noise(&model, &u, 0.05, seed ^ 0x5EED_0000_0000_0001);
        let ds = Dataset::new(
            60.0,
            vec!["gate_cm".into(), "level".into()],
            vec![exp.u, exp.y],
        )
        .map_err(|e| write_failed(&path, e))?;
        write_data(&path, &ds)?;
        experiments.push(format!(
            "[[experiment]]\nname = \"{name}\"\ndata = \"{file}\"\ninput = \"gate_cm\"\noutput = \"level\"\ntime = \"time_s\"\noperating_point = \"synthetic: eq. (17) with time constants x{time_scale}, gain x{gain_scale}, nk = {nk}\"\n"
        ));
    }
    let text = format!(
        "# The embedded study of `canalid demo` (format: crates/cli/STUDY.md).\n\
         name = \"Bocal pool, paper 000 (synthetic)\"\n\
         description = \"eq. (17) driven by the paper's PRBS, and two synthetic operating points\"\n\n\
         {}\n\
         # The structure of eq. (17), ARMAX with na = 2, its delay and B, C orders searched: the\n\
         # wider grid of the search above picks spare orders on some records, whose plant has no\n\
         # continuous equivalent (a pole on the negative real axis), and the model set needs a\n\
         # continuous model for every operating point.\n\
         [identify]\nstructures = [\"armax\"]\nna = 2\nnb = \"1..2\"\nnc = \"1..2\"\nnk = \"3..12\"\nsplit = 300\ndetrend = \"none\"\n\n\
         [uncertainty]\nconfidence = 0.95\n\n\
         # PM 45 deg on the nominal SOPDT; the robust PI keeps PM >= 45 deg and GM >= 1.5 on every\n\
         # member of the model set, which asks the nominal plant for a margin of 65 to 85 deg.\n\
         # (Coarse grids keep the demo fast; `canalid tune pi --help` for the method.)\n\
         [controller]\nphase_margin_deg = 45\nband = 0.05\nwc = [0.0004, 0.004]\nwc_step = 0.0004\nrobust = true\ngain_margin = 1.5\ndesign_pm = [65, 85]\ndesign_pm_step = 10\n",
        experiments.join("\n"),
    );
    let study_file = dir.join(STUDY_FILE);
    write_atomic(&study_file, text.as_bytes())?;
    Ok(study_file)
}

/// Writes the whole embedded study into `dir` (created if needed): the three data files
/// and `study.toml` ([`FILES`]); returns the study file's path. Existing files of those
/// names are replaced.
pub fn write_demo_study(dir: &Path, seed: u64) -> Result<PathBuf, StudyError> {
    std::fs::create_dir_all(dir).map_err(|source| StudyError::Write {
        path: dir.display().to_string(),
        source,
    })?;
    write_data(&dir.join(NOMINAL_DATA), &nominal_dataset(seed)?)?;
    write_operating_points_and_study(dir, seed)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_demo_study_reads_back_with_its_data() {
        let dir = std::env::temp_dir().join(format!("canalid-demo-study-{}", std::process::id()));
        let file = write_demo_study(&dir, 1).unwrap();
        let study = crate::Study::from_toml(&file).unwrap();
        assert_eq!(study.experiments.len(), 3);
        for f in FILES {
            assert!(dir.join(f).is_file(), "{f}");
        }
        // No temporary file is left behind.
        let left: Vec<_> = std::fs::read_dir(&dir)
            .unwrap()
            .filter_map(|e| e.ok())
            .filter(|e| e.file_name().to_string_lossy().ends_with(".tmp"))
            .collect();
        assert!(left.is_empty());
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
