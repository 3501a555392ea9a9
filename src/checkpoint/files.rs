//! Files and directories: the atomic replacement of a checkpoint, and the errors of I/O.

use super::*;

/// `<dir>.partial` and `<dir>.previous`, beside `dir`.
pub(super) fn siblings(dir: &Path) -> Result<(PathBuf, PathBuf), Error> {
    let name = dir
        .file_name()
        .ok_or_else(|| fail(dir, "a checkpoint path must end in a directory name"))?
        .to_string_lossy()
        .into_owned();
    Ok((
        dir.with_file_name(format!("{name}.partial")),
        dir.with_file_name(format!("{name}.previous")),
    ))
}

/// An existing `dir` may be replaced only if it is empty or a checkpoint.
pub(super) fn is_replaceable(dir: &Path) -> bool {
    let marked = fs::read_to_string(dir.join(PARAMS_FILE)).is_ok_and(|t| {
        t.lines().any(|l| {
            l.split_once('=')
                .map(|(k, v)| (k.trim(), v.trim().trim_matches('"')))
                == Some(("format", FORMAT_NAME))
        })
    });
    marked || fs::read_dir(dir).is_ok_and(|mut d| d.next().is_none())
}

/// Creates `dir/name`, fills it with `fill`, flushes it and syncs it to disk.
pub(super) fn write_file<E: std::fmt::Display>(
    dir: &Path,
    name: &str,
    fill: impl FnOnce(&mut BufWriter<File>) -> Result<(), E>,
) -> Result<(), Error> {
    let path = dir.join(name);
    let file = File::create(&path).map_err(|e| io(&path, e))?;
    let mut w = BufWriter::new(file);
    fill(&mut w).map_err(|e| fail(&path, e.to_string()))?;
    let file = w.into_inner().map_err(|e| io(&path, e.into_error()))?;
    file.sync_all().map_err(|e| io(&path, e))
}

/// Syncs a directory's entries to disk (on Unix; elsewhere a no-op).
pub(super) fn sync_dir(dir: &Path) -> Result<(), Error> {
    #[cfg(unix)]
    File::open(dir)
        .and_then(|d| d.sync_all())
        .map_err(|e| io(dir, e))?;
    #[cfg(not(unix))]
    let _ = dir;
    Ok(())
}

pub(super) fn fail(path: &Path, reason: impl Into<String>) -> Error {
    Error::Checkpoint {
        path: path.display().to_string(),
        reason: reason.into(),
    }
}

pub(super) fn io(path: &Path, e: std::io::Error) -> Error {
    fail(path, e.to_string())
}

pub(super) fn invalid(dir: &Path, e: Error) -> Error {
    fail(dir, format!("the stored state is invalid: {e}"))
}
