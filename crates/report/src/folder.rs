//! Output folders that never destroy what a user put in them.
//!
//! A command that writes a whole folder (a study's report, the demo) keeps a manifest,
//! [`MANIFEST`], listing every file it wrote with a hash of its content. The next run into the
//! same folder then knows which files are its own and whether one was edited since:
//!
//! * a folder that is empty, missing, or holds only files of a manifest left unchanged, is
//!   written without asking;
//! * a folder with anything else in it (a user's files, an edited `study.toml`) is refused
//!   unless the caller forces it ([`check_folder`] with `force`);
//! * files of the previous manifest that the new run does not write (the models and figures
//!   of an experiment no longer in the study) are removed, so that the folder never mixes two
//!   runs;
//! * the index files (the caller lists them last, e.g. `report.json`, `report.html`) are
//!   removed first and written last, and the manifest after them: a run that is killed leaves
//!   no old report beside new models.
//!
//! Every file is written atomically (a hidden temporary file beside it, then a rename; the
//! temporary file is removed when the write fails).
//!
//! ```
//! use canalid_report::folder::{check_folder, write_folder};
//! let dir = tempfile::tempdir().unwrap();
//! let out = dir.path().join("report");
//! check_folder(&out, &[], false).unwrap();
//! let files = vec![("models/a.json".to_string(), b"{}".to_vec()), ("report.json".into(), b"{}".to_vec())];
//! write_folder(&out, &files, &[], 1).unwrap();
//! // Ours, unchanged: a second run may write again.
//! check_folder(&out, &[], false).unwrap();
//! // A user's file in it: refused unless forced.
//! std::fs::write(out.join("notes.txt"), "mine").unwrap();
//! assert!(check_folder(&out, &[], false).is_err());
//! check_folder(&out, &[], true).unwrap();
//! ```

use std::collections::BTreeMap;
use std::io::Write;
use std::path::{Path, PathBuf};

/// The manifest's file name in the output folder.
pub const MANIFEST: &str = ".canalid-manifest";

/// Why a folder cannot be written, or a write that failed.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum FolderError {
    /// The path exists and is not a folder.
    #[error("{path} is a file, not a folder")]
    NotAFolder {
        /// The path.
        path: PathBuf,
    },
    /// The folder holds files canalid did not write.
    #[error(
        "{path} is not empty and holds files that canalid did not write ({}{}); give an empty or new folder, or force it",
        .entries.iter().take(5).cloned().collect::<Vec<_>>().join(", "),
        if .entries.len() > 5 { ", ..." } else { "" }
    )]
    NotOurs {
        /// The folder.
        path: PathBuf,
        /// Some of the foreign entries.
        entries: Vec<String>,
    },
    /// A file canalid wrote was changed since.
    #[error(
        "{path} was edited since canalid wrote it; keep it by choosing another folder, or force it"
    )]
    Edited {
        /// The edited file.
        path: PathBuf,
    },
    /// Reading or writing failed.
    #[error("cannot write {path}: {source}")]
    Io {
        /// The file or folder.
        path: PathBuf,
        /// The error of the system.
        source: std::io::Error,
    },
}

/// FNV-1a, 64 bits: enough to notice an edit (not a cryptographic hash).
fn hash(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in bytes {
        h ^= u64::from(*b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

/// The manifest of `dir`: relative path to hash (empty when there is none or it is unreadable).
fn read_manifest(dir: &Path) -> BTreeMap<String, u64> {
    let Ok(text) = std::fs::read_to_string(dir.join(MANIFEST)) else {
        return BTreeMap::new();
    };
    text.lines()
        .filter_map(|l| {
            let (h, p) = l.split_once('\t')?;
            Some((p.to_string(), u64::from_str_radix(h, 16).ok()?))
        })
        .collect()
}

/// Every file below `dir` (relative paths with `/`), folders excluded.
fn files_below(dir: &Path) -> std::io::Result<Vec<String>> {
    let mut out = Vec::new();
    let mut stack = vec![(dir.to_path_buf(), String::new())];
    while let Some((d, prefix)) = stack.pop() {
        for e in std::fs::read_dir(&d)? {
            let e = e?;
            let name = e.file_name().to_string_lossy().into_owned();
            let rel = if prefix.is_empty() {
                name
            } else {
                format!("{prefix}/{name}")
            };
            if e.file_type()?.is_dir() {
                stack.push((e.path(), rel));
            } else {
                out.push(rel);
            }
        }
    }
    out.sort();
    Ok(out)
}

/// Checks that `dir` may be written: missing, empty, or holding only unchanged files of its
/// manifest (or names in `own_names`, the files an older canalid wrote without a manifest).
/// With `force`, anything is accepted.
///
/// Errors: [`FolderError::NotAFolder`], [`FolderError::NotOurs`], [`FolderError::Edited`],
/// [`FolderError::Io`].
pub fn check_folder(dir: &Path, own_names: &[&str], force: bool) -> Result<(), FolderError> {
    if !dir.exists() {
        return Ok(());
    }
    if !dir.is_dir() {
        return Err(FolderError::NotAFolder {
            path: dir.to_path_buf(),
        });
    }
    if force {
        return Ok(());
    }
    let manifest = read_manifest(dir);
    let files = files_below(dir).map_err(|source| FolderError::Io {
        path: dir.to_path_buf(),
        source,
    })?;
    let mut foreign = Vec::new();
    for f in files {
        if f == MANIFEST
            || f.split('/')
                .next_back()
                .is_some_and(|n| n.starts_with('.') && n.ends_with(".tmp"))
        {
            continue;
        }
        match manifest.get(&f) {
            Some(h) => {
                let path = dir.join(&f);
                let bytes = std::fs::read(&path).map_err(|source| FolderError::Io {
                    path: path.clone(),
                    source,
                })?;
                if hash(&bytes) != *h {
                    return Err(FolderError::Edited { path });
                }
            }
            None => {
                let top = f.split('/').next().unwrap_or(&f);
                if !(manifest.is_empty()
                    && (own_names.contains(&f.as_str()) || own_names.contains(&top)))
                {
                    foreign.push(f);
                }
            }
        }
    }
    if foreign.is_empty() {
        Ok(())
    } else {
        Err(FolderError::NotOurs {
            path: dir.to_path_buf(),
            entries: foreign,
        })
    }
}

/// Writes `bytes` to `path` atomically (temporary file, then rename; no temporary file is
/// left when a step fails).
///
/// Errors: [`FolderError::Io`].
pub fn write_atomic(path: &Path, bytes: &[u8], tag: u64) -> Result<(), FolderError> {
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let tmp = dir.join(format!(".{name}.{}-{tag}.tmp", std::process::id()));
    let io = |path: &Path| {
        let path = path.to_path_buf();
        move |source| FolderError::Io { path, source }
    };
    let result = (|| {
        let mut f = std::fs::File::create(&tmp).map_err(io(&tmp))?;
        f.write_all(bytes).map_err(io(&tmp))?;
        f.sync_all().map_err(io(&tmp))?;
        drop(f);
        std::fs::rename(&tmp, path).map_err(io(path))
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

/// Writes `files` (relative path, content) into `dir`, in their order, after [`check_folder`]
/// passed. The last `index_files` entries are the index (e.g. `report.json`, `report.html`):
/// they are removed before anything is written and written last. `also_own` are files the
/// caller wrote itself into `dir` before (e.g. the demo's data and `study.toml`): they join
/// the manifest. Files of the previous manifest not written now are removed.
///
/// Errors: [`FolderError::Io`].
pub fn write_folder(
    dir: &Path,
    files: &[(String, Vec<u8>)],
    also_own: &[&str],
    index_files: usize,
) -> Result<(), FolderError> {
    let io = |path: &Path| {
        let path = path.to_path_buf();
        move |source| FolderError::Io { path, source }
    };
    std::fs::create_dir_all(dir).map_err(io(dir))?;
    let old = read_manifest(dir);
    let index_from = files.len().saturating_sub(index_files);
    for (rel, _) in &files[index_from..] {
        let p = dir.join(rel);
        if p.is_file() {
            std::fs::remove_file(&p).map_err(io(&p))?;
        }
    }
    let mut manifest = BTreeMap::new();
    for (k, (rel, bytes)) in files.iter().enumerate() {
        let p = dir.join(rel);
        if let Some(parent) = p.parent() {
            std::fs::create_dir_all(parent).map_err(io(parent))?;
        }
        write_atomic(&p, bytes, k as u64)?;
        manifest.insert(rel.clone(), hash(bytes));
    }
    for rel in also_own {
        let p = dir.join(rel);
        let bytes = std::fs::read(&p).map_err(io(&p))?;
        manifest.insert(rel.to_string(), hash(&bytes));
    }
    // What the previous run wrote and this one does not: an experiment that left the study.
    for rel in old.keys() {
        if !manifest.contains_key(rel) {
            let p = dir.join(rel);
            if p.is_file() {
                std::fs::remove_file(&p).map_err(io(&p))?;
            }
        }
    }
    let text: String = manifest
        .iter()
        .map(|(p, h)| format!("{h:016x}\t{p}\n"))
        .collect();
    write_atomic(&dir.join(MANIFEST), text.as_bytes(), u64::MAX)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn f(rel: &str, text: &str) -> (String, Vec<u8>) {
        (rel.to_string(), text.as_bytes().to_vec())
    }

    #[test]
    fn stale_files_go_and_edits_are_kept() {
        let d = tempfile::tempdir().unwrap();
        let out = d.path().join("r");
        let first = vec![
            f("models/a.json", "a"),
            f("models/b.json", "b"),
            f("report.json", "1"),
        ];
        write_folder(&out, &first, &[], 1).unwrap();
        check_folder(&out, &[], false).unwrap();
        // The second run has no experiment b: its model goes.
        let second = vec![f("models/a.json", "a2"), f("report.json", "2")];
        write_folder(&out, &second, &[], 1).unwrap();
        assert!(!out.join("models/b.json").exists());
        assert_eq!(
            std::fs::read_to_string(out.join("models/a.json")).unwrap(),
            "a2"
        );
        // An edit is noticed, and forcing it through is the caller's choice.
        std::fs::write(out.join("models/a.json"), "mine").unwrap();
        assert!(matches!(
            check_folder(&out, &[], false),
            Err(FolderError::Edited { .. })
        ));
        check_folder(&out, &[], true).unwrap();
        // A file the caller wrote itself joins the manifest.
        std::fs::write(out.join("study.toml"), "x").unwrap();
        write_folder(&out, &second, &["study.toml"], 1).unwrap();
        check_folder(&out, &[], false).unwrap();
        std::fs::write(out.join("study.toml"), "edited").unwrap();
        assert!(check_folder(&out, &[], false).is_err());
        // No temporary file is left anywhere.
        assert!(files_below(&out)
            .unwrap()
            .iter()
            .all(|p| !p.ends_with(".tmp")));
    }

    #[test]
    fn an_old_output_without_manifest_is_recognised_by_its_names() {
        let d = tempfile::tempdir().unwrap();
        std::fs::create_dir_all(d.path().join("figures")).unwrap();
        std::fs::write(d.path().join("report.json"), "{}").unwrap();
        std::fs::write(d.path().join("figures/x.svg"), "<svg/>").unwrap();
        check_folder(d.path(), &["report.json", "figures"], false).unwrap();
        std::fs::write(d.path().join("mine.csv"), "1").unwrap();
        let e = check_folder(d.path(), &["report.json", "figures"], false).unwrap_err();
        assert!(e.to_string().contains("mine.csv"), "{e}");
        let file = d.path().join("report.json");
        assert!(matches!(
            check_folder(&file, &[], false),
            Err(FolderError::NotAFolder { .. })
        ));
    }
}
