//! Atomic file output: every file is written to a temporary file in the same folder and renamed
//! into place, so that a failed or interrupted run never leaves a half-written file.
//!
//! Ctrl-C (SIGINT) ends the process at once while nothing is being written (the computation
//! writes no file, so an interrupted run leaves none); during [`uninterrupted`] writes, and so
//! during every [`write_with`], it waits for their end and then exits (status 130), so that no
//! temporary file and no partly updated output folder is left behind.

use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

use super::CliError;

/// How many [`uninterrupted`] sections are running.
static WRITING: AtomicUsize = AtomicUsize::new(0);
/// Whether SIGINT came during one.
static INTERRUPTED: AtomicBool = AtomicBool::new(false);

/// The exit status of a process ended by Ctrl-C (128 + SIGINT), as shells report it.
const INTERRUPTED_STATUS: i32 = 130;

/// Installs the SIGINT handler described in the module documentation (on Unix; elsewhere the
/// default behaviour stays).
pub fn handle_interrupts() {
    #[cfg(unix)]
    {
        extern "C" fn on_sigint(_: libc::c_int) {
            // async-signal-safe: atomics and _exit only
            if WRITING.load(Ordering::SeqCst) == 0 {
                // SAFETY: _exit is async-signal-safe and ends the process without unwinding
                unsafe { libc::_exit(INTERRUPTED_STATUS) }
            }
            INTERRUPTED.store(true, Ordering::SeqCst);
        }
        let handler: extern "C" fn(libc::c_int) = on_sigint;
        // SAFETY: the handler only touches atomics and calls _exit
        unsafe {
            libc::signal(libc::SIGINT, handler as libc::sighandler_t);
        }
    }
}

/// Runs `f` (writes of output files) so that Ctrl-C waits for its end: an interrupt during it
/// ends the process (status 130) once the outermost such section is done.
pub fn uninterrupted<T>(f: impl FnOnce() -> T) -> T {
    WRITING.fetch_add(1, Ordering::SeqCst);
    let out = f();
    if WRITING.fetch_sub(1, Ordering::SeqCst) == 1 && INTERRUPTED.load(Ordering::SeqCst) {
        eprintln!("interrupted");
        std::process::exit(INTERRUPTED_STATUS);
    }
    out
}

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
    let result = uninterrupted(|| {
        let r = write(&tmp).and_then(|()| fs::rename(&tmp, path).map_err(|e| e.to_string()));
        if r.is_err() {
            // best effort: the temporary file may not exist
            let _ = fs::remove_file(&tmp);
        }
        r
    });
    if let Err(e) = result {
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
