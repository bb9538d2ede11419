//! The user's cache folders (`~/.cache/heritage-lod/*/KEY.bin`) stay bounded: every input that
//! changes (a shader, a tree, a driver update, a new crate version) gives a new key, and nothing
//! else would ever remove the old files. A hit refreshes its file's time; after a write, the least
//! recently used files of that folder go until it is within its budget ([`store`], [`load`]). Only files named as the
//! caches name theirs (16 hex digits, `.bin`) are ever removed, and never the one just written.

use std::path::Path;
use std::time::SystemTime;

/// Stores `bytes` at `path` (written aside, then renamed, so a reader never sees half a file; the
/// temporary name is unique per process, so two runs storing the same entry do not share it), then
/// prunes its folder to `max_bytes`. A failed prune is only logged: the entry itself was stored.
pub fn store(path: &Path, bytes: &[u8], max_bytes: u64) -> std::io::Result<()> {
    let Some(dir) = path.parent() else {
        return std::fs::write(path, bytes);
    };
    std::fs::create_dir_all(dir)?;
    let tmp = path.with_extension(format!("partial.{}", std::process::id()));
    std::fs::write(&tmp, bytes)?;
    std::fs::rename(&tmp, path)?;
    if let Err(e) = prune(dir, path, max_bytes) {
        log::debug!("cache folder {} not pruned: {e}", dir.display());
    }
    Ok(())
}

/// The entry at `path`, marked as used now; `None` when it cannot be read.
pub fn load(path: &Path) -> Option<Vec<u8>> {
    let bytes = std::fs::read(path).ok()?;
    touch(path);
    Some(bytes)
}

/// Marks `path` as used now, so pruning keeps it over older ones. Best effort: a cache that cannot
/// be touched only risks being pruned early.
pub fn touch(path: &Path) {
    if let Ok(file) = std::fs::File::options().append(true).open(path) {
        let _ = file.set_modified(SystemTime::now());
    }
}

/// Whether `path` is named as a cache entry: `0123456789abcdef.bin`.
fn is_cache_entry(path: &Path) -> bool {
    path.extension().is_some_and(|e| e == "bin")
        && path
            .file_stem()
            .and_then(|s| s.to_str())
            .is_some_and(|s| s.len() == 16 && s.bytes().all(|b| b.is_ascii_hexdigit()))
}

/// Removes the least recently used cache entries of `dir` until the entries together take at most
/// `max_bytes`: `keep` counts first and always stays; then the rest, newest first, and from the
/// first that does not fit, every older one goes. Returns how many were removed.
pub fn prune(dir: &Path, keep: &Path, max_bytes: u64) -> std::io::Result<usize> {
    let mut entries: Vec<(SystemTime, u64, std::path::PathBuf)> = Vec::new();
    let mut total = 0u64;
    for entry in std::fs::read_dir(dir)? {
        let path = entry?.path();
        if !is_cache_entry(&path) {
            continue;
        }
        let Ok(meta) = std::fs::metadata(&path) else {
            continue;
        };
        if path == keep {
            total += meta.len();
            continue;
        }
        let used = meta.modified().unwrap_or(SystemTime::UNIX_EPOCH);
        entries.push((used, meta.len(), path));
    }
    entries.sort_by_key(|e| std::cmp::Reverse(e.0));
    let mut removed = 0;
    let mut over = false;
    for (_, bytes, path) in entries {
        over = over || total + bytes > max_bytes;
        if !over {
            total += bytes;
        } else if std::fs::remove_file(&path).is_ok() {
            removed += 1;
        }
    }
    Ok(removed)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Duration;

    #[test]
    fn the_least_recently_used_entries_go_first_and_nothing_else_is_touched() {
        let dir = tempfile::tempdir().unwrap();
        let entry = |i: u64| dir.path().join(format!("{i:016x}.bin"));
        let start = SystemTime::now() - Duration::from_secs(3600);
        // Five entries of 100 bytes, entry i used at start + i minutes.
        for i in 0..5 {
            std::fs::write(entry(i), [0u8; 100]).unwrap();
            let file = std::fs::File::options()
                .append(true)
                .open(entry(i))
                .unwrap();
            file.set_modified(start + Duration::from_secs(60 * i))
                .unwrap();
        }
        // Not cache entries: kept whatever their age.
        let other = dir.path().join("notes.bin");
        std::fs::write(&other, [0u8; 1000]).unwrap();
        let partial = dir.path().join("0000000000000000.partial.7");
        std::fs::write(&partial, [0u8; 1000]).unwrap();
        // Entry 0 was just read: it is now the newest.
        touch(&entry(0));
        // Entry 1 (the oldest by time) was just written: it stays and counts first, then entries
        // 0 and 4 fit the 300 bytes, and 3 and 2 go.
        let removed = prune(dir.path(), &entry(1), 300).unwrap();
        assert_eq!(removed, 2);
        let left: Vec<bool> = (0..5).map(|i| entry(i).exists()).collect();
        assert_eq!(left, [true, true, false, false, true]);
        assert!(other.exists() && partial.exists());
        // Within the budget, nothing goes.
        assert_eq!(prune(dir.path(), &entry(1), 10_000).unwrap(), 0);
    }
}
