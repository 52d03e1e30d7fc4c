//! Atomic file output: every file is written to a temporary file in the same folder and renamed
//! into place, so that a failed or interrupted run never leaves a half-written file.

use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};

use super::CliError;

/// A temporary path next to `path`: `.NAME.tmp-PID.EXT` (the extension is kept, since some
/// writers choose the format from it).
fn temp_path(path: &Path) -> PathBuf {
    let dir = path.parent().unwrap_or_else(|| Path::new("."));
    let stem = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let ext = path
        .extension()
        .map(|e| format!(".{}", e.to_string_lossy()))
        .unwrap_or_default();
    dir.join(format!(".{stem}.tmp-{}{ext}", std::process::id()))
}

/// Runs `write` on a temporary path next to `path` and renames the result to `path`; on any
/// error the temporary file is removed and `path` is left as it was.
pub fn write_with<F>(path: &Path, write: F) -> Result<(), CliError>
where
    F: FnOnce(&Path) -> Result<(), String>,
{
    let tmp = temp_path(path);
    let result = write(&tmp).and_then(|()| fs::rename(&tmp, path).map_err(|e| e.to_string()));
    if let Err(e) = result {
        // best effort: the temporary file may not exist
        let _ = fs::remove_file(&tmp);
        return Err(CliError::Failure(format!(
            "cannot write {}: {e}",
            path.display()
        )));
    }
    Ok(())
}

/// Writes `bytes` to `path` atomically.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), CliError> {
    write_with(path, |tmp| {
        let mut f = fs::File::create(tmp).map_err(|e| e.to_string())?;
        f.write_all(bytes).map_err(|e| e.to_string())?;
        f.sync_all().map_err(|e| e.to_string())
    })
}

/// Creates the output folder (and its parents).
pub fn create_dir(dir: &Path) -> Result<(), CliError> {
    fs::create_dir_all(dir).map_err(|e| {
        CliError::Failure(format!(
            "cannot create the output folder {}: {e}",
            dir.display()
        ))
    })
}
