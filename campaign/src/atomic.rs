//! Crash-safe file writes: a file appears under its name complete or not at all.
//!
//! The content goes to `<path>.partial`, is flushed to disk (`fsync`), and is
//! renamed over `path`; the directory is then synced so the rename itself
//! survives a power loss. Readers never see a half-written file, and a crash
//! leaves at most a `.partial` file, which [`is_partial`] recognises.

use std::ffi::OsString;
use std::fs::File;
use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::Context;

/// `<path>.<pid>.partial`: where [`write_with`] assembles `path`. The
/// process id keeps two writers of the same path (a campaign shard racing
/// its own resubmission, [`crate::shard`]) out of each other's temporary
/// file: each renames its own whole file, the last rename wins.
pub fn partial_path(path: &Path) -> PathBuf {
    let mut s: OsString = path.as_os_str().to_owned();
    s.push(format!(".{}.partial", std::process::id()));
    PathBuf::from(s)
}

/// Whether `path` is a temporary file a crash may have left behind.
pub fn is_partial(path: &Path) -> bool {
    path.extension().is_some_and(|x| x == "partial")
}

/// Writes `path` atomically: `fill` writes the content into a temporary file,
/// which is synced and renamed over `path`. On any error the temporary file
/// is removed and `path` is left as it was.
pub fn write_with<T>(
    path: &Path,
    fill: impl FnOnce(File) -> anyhow::Result<(T, File)>,
) -> anyhow::Result<T> {
    let tmp = partial_path(path);
    let result = (|| {
        let file = File::create(&tmp).with_context(|| format!("creating {}", tmp.display()))?;
        let (value, file) = fill(file)?;
        file.sync_all()
            .with_context(|| format!("syncing {}", tmp.display()))?;
        drop(file);
        std::fs::rename(&tmp, path)
            .with_context(|| format!("renaming {} to {}", tmp.display(), path.display()))?;
        sync_parent(path)?;
        Ok(value)
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

/// Writes `bytes` to `path` atomically.
pub fn write_bytes(path: &Path, bytes: &[u8]) -> anyhow::Result<()> {
    write_with(path, |mut f| {
        f.write_all(bytes)?;
        Ok(((), f))
    })
}

/// Syncs `path`'s directory, so a rename into it is durable.
pub(crate) fn sync_parent(path: &Path) -> anyhow::Result<()> {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    File::open(dir)
        .and_then(|d| d.sync_all())
        .with_context(|| format!("syncing directory {}", dir.display()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_failed_write_leaves_the_old_file_and_no_partial() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("meta.json");
        write_bytes(&path, b"first").unwrap();
        let err = write_with(&path, |mut f| -> anyhow::Result<((), File)> {
            f.write_all(b"half")?;
            anyhow::bail!("disk full")
        });
        assert!(err.is_err());
        assert_eq!(std::fs::read(&path).unwrap(), b"first");
        assert!(!partial_path(&path).exists());
        write_bytes(&path, b"second").unwrap();
        assert_eq!(std::fs::read(&path).unwrap(), b"second");
        assert!(is_partial(&partial_path(&path)) && !is_partial(&path));
    }
}
