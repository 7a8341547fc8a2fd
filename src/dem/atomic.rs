//! Atomic output: every file is written to a temporary file in its own folder and renamed
//! into place, so an interrupted or failed write never leaves a broken file behind, and a
//! write never replaces one of the command's inputs.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use crate::error::{Error, Result};

/// Checks that `out` can be written: its folder exists and it is not one of `inputs`.
pub fn check_output_path(out: &Path, inputs: &[&Path]) -> Result<()> {
    let parent = parent_dir(out);
    if !parent.is_dir() {
        return Err(Error::format(
            out,
            format!(
                "the output folder {} does not exist; create it first",
                parent.display()
            ),
        ));
    }
    if out.is_dir() {
        return Err(Error::format(
            out,
            "the output path is a folder, not a file",
        ));
    }
    if inputs.iter().any(|input| would_overwrite(out, input)) {
        return Err(Error::format(
            out,
            "the output would overwrite the input; choose another output path",
        ));
    }
    Ok(())
}

/// True when writing `out` (which need not exist yet) would replace the existing file
/// `input`, by whatever path either is named.
pub fn would_overwrite(out: &Path, input: &Path) -> bool {
    let out_canon = std::fs::canonicalize(parent_dir(out))
        .ok()
        .and_then(|p| out.file_name().map(|n| p.join(n)));
    let in_canon = std::fs::canonicalize(input).ok();
    in_canon.is_some() && in_canon == out_canon
}

/// True when `a` and `b` (neither need exist) name the same file: the same name in the
/// same folder, by whatever path the folder is named.
pub fn same_file_name(a: &Path, b: &Path) -> bool {
    let canon = |p: &Path| {
        std::fs::canonicalize(parent_dir(p))
            .ok()
            .and_then(|dir| p.file_name().map(|n| dir.join(n)))
    };
    match (canon(a), canon(b)) {
        (Some(x), Some(y)) => x == y,
        _ => a == b,
    }
}

fn parent_dir(path: &Path) -> PathBuf {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    }
}

/// Writes `path` atomically: `write` fills a buffered temporary file beside it, which is
/// flushed, synced and renamed over `path` only when `write` succeeded.
pub fn write_atomic<F>(path: &Path, write: F) -> Result<()>
where
    F: FnOnce(&mut BufWriter<File>) -> Result<()>,
{
    let parent = parent_dir(path);
    let name = path
        .file_name()
        .ok_or_else(|| Error::format(path, "the output path has no file name"))?;
    let tmp = parent.join(format!(
        ".{}.tmp-{}",
        name.to_string_lossy(),
        std::process::id()
    ));
    let result = (|| {
        let file = File::create(&tmp).map_err(|e| Error::io(path, e))?;
        let mut w = BufWriter::new(file);
        write(&mut w)?;
        w.flush().map_err(|e| Error::io(path, e))?;
        let file = w
            .into_inner()
            .map_err(|e| Error::io(path, e.into_error()))?;
        file.sync_all().map_err(|e| Error::io(path, e))?;
        std::fs::rename(&tmp, path).map_err(|e| Error::io(path, e))
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

/// Writes bytes atomically.
pub fn write_bytes_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    write_atomic(path, |w| w.write_all(bytes).map_err(|e| Error::io(path, e)))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn failed_write_leaves_previous_file_and_no_temporary() {
        let dir = tempfile::tempdir().expect("tempdir");
        let path = dir.path().join("out.txt");
        write_bytes_atomic(&path, b"first").expect("write");
        let err = write_atomic(&path, |w| {
            w.write_all(b"partial").map_err(|e| Error::io(&path, e))?;
            Err(Error::invalid("simulated failure"))
        });
        assert!(err.is_err());
        assert_eq!(std::fs::read(&path).expect("read"), b"first");
        let names: Vec<_> = std::fs::read_dir(dir.path()).expect("ls").collect();
        assert_eq!(names.len(), 1, "temporary file left behind");
    }

    #[test]
    fn refuses_missing_folder_and_input_overwrite() {
        let dir = tempfile::tempdir().expect("tempdir");
        let input = dir.path().join("in.tif");
        std::fs::write(&input, b"x").expect("write");
        assert!(check_output_path(&input, &[&input]).is_err());
        let missing = dir.path().join("nope").join("out.tif");
        let msg = check_output_path(&missing, &[])
            .expect_err("missing")
            .to_string();
        assert!(msg.contains("does not exist"), "{msg}");
        assert!(check_output_path(&dir.path().join("ok.tif"), &[&input]).is_ok());
    }
}
