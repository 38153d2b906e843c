//! Writing results: atomic files, output paths checked before the work starts.

use crate::bad_input;
use anyhow::{Context, Result};
use std::io::Write;
use std::path::{Path, PathBuf};

/// A number for a message (at most six significant digits; see [`canalid_data::fmt::short`]).
pub fn num(x: f64) -> String {
    canalid_data::fmt::short(x)
}

/// A data error as the command line reports it (exit code 2): the library's message, with the
/// flag that fixes it where the command has one (`--resample` for a gapped time column,
/// `--ts` for a file too short to infer its sample time).
pub fn csv_error(e: canalid_data::DataError, has_resample: bool) -> anyhow::Error {
    use canalid_data::DataError as E;
    let hint = match &e {
        E::NonUniform { .. } if has_resample => " (pass --resample)",
        E::TooFewRows { .. } => " (--ts SECONDS)",
        E::InvalidSampleTime { .. } => " (--ts)",
        _ => "",
    };
    crate::bad_input(format!("{e}{hint}"))
}

/// Checks that `path` can be written (its folder exists and accepts a file) before a long
/// computation, so a typo in `--json` does not throw away minutes of work.
pub fn check_writable(path: &Path, flag: &str) -> Result<()> {
    let dir = parent_dir(path);
    if !dir.is_dir() {
        return Err(bad_input(format!(
            "{flag} {}: the folder {} does not exist; create it or choose another path",
            path.display(),
            dir.display()
        )));
    }
    if path.is_dir() {
        return Err(bad_input(format!(
            "{flag} {}: is a folder, give a file name",
            path.display()
        )));
    }
    let probe = dir.join(format!(".canalid-probe-{}", std::process::id()));
    match std::fs::File::create(&probe) {
        Ok(_) => {
            let _ = std::fs::remove_file(&probe);
            Ok(())
        }
        Err(e) => Err(bad_input(format!(
            "{flag} {}: cannot write in {} ({e}); choose a writable folder",
            path.display(),
            dir.display()
        ))),
    }
}

fn parent_dir(path: &Path) -> PathBuf {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    }
}

/// Writes `bytes` to `path` atomically: a temporary file in the same folder, then a rename
/// ([`canalid_report::folder::write_atomic`]: a full disk or a failed rename leaves no
/// temporary file behind, and the previous file at `path` untouched).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    canalid_report::folder::write_atomic(path, bytes, 0).map_err(anyhow::Error::new)
}

/// Writes to standard output; a closed pipe (`canalid ... | head`) ends the output quietly
/// instead of panicking as `print!` would.
pub fn stdout(text: &str) {
    let mut out = std::io::stdout().lock();
    if let Err(e) = out.write_all(text.as_bytes()).and_then(|_| out.flush()) {
        if e.kind() == std::io::ErrorKind::BrokenPipe {
            std::process::exit(0);
        }
    }
}

/// The `schema_version` of a subcommand's JSON that does not carry its own: incremented when
/// a key is renamed or removed (adding keys keeps it).
pub const JSON_SCHEMA_VERSION: u32 = 1;

/// Prints JSON to stdout (`-`) or writes it atomically to a file, with a `schema_version`
/// ([`JSON_SCHEMA_VERSION`] unless the value carries its own).
pub fn emit_json<T: serde::Serialize>(target: &str, value: &T) -> Result<()> {
    let mut value = serde_json::to_value(value).context("cannot serialise the result")?;
    // Every subcommand's JSON says its schema, so that scripts can tell a change (issue 13);
    // reports that carry their own (identify, run) keep theirs.
    if let serde_json::Value::Object(map) = &mut value {
        map.entry("schema_version")
            .or_insert(serde_json::Value::from(JSON_SCHEMA_VERSION));
    }
    let text = serde_json::to_string_pretty(&value).context("cannot serialise the result")?;
    if target == "-" {
        stdout(&format!("{text}\n"));
        Ok(())
    } else {
        write_atomic(Path::new(target), format!("{text}\n").as_bytes())
    }
}

/// `FILE.svg` -> `FILE-<suffix>.svg`.
pub fn sibling(path: &Path, suffix: &str) -> PathBuf {
    let stem = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let ext = path
        .extension()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    path.with_file_name(format!("{stem}-{suffix}.{ext}"))
}

/// Checks a figure path's extension.
pub fn check_plot_path(path: &Path) -> Result<()> {
    let ext = path
        .extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase());
    match ext.as_deref() {
        Some("svg") | Some("png") => check_writable(path, "--plot"),
        _ => Err(bad_input(format!(
            "--plot {}: the figure format is taken from the extension; use .svg or .png",
            path.display()
        ))),
    }
}
