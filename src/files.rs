//! Writing result files so that an interrupted run never leaves a half-written one, and
//! reading stored JSON files with errors that name the file ([`read_json`],
//! [`StoredFileError`]).
use std::io::Write as _;
use std::path::Path;

/// Writes `bytes` to `path` through a temporary file in the same folder, flushed to disk,
/// then renamed over `path` (atomic on POSIX file systems). The temporary file's name is
/// unique to this process and call (host, process id, a counter), so that processes
/// sharing a folder (the shards of a run on a shared file system) never write into each
/// other's.
pub fn write_atomically(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let tmp = temp_path(path, "partial");
    {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
    }
    std::fs::rename(&tmp, path)
}

/// A temporary name beside `path` unique to this process and call:
/// `.<name>.<host>.<pid>.<n>.<suffix>`.
pub fn temp_path(path: &Path, suffix: &str) -> std::path::PathBuf {
    use std::sync::atomic::{AtomicU64, Ordering};
    static COUNTER: AtomicU64 = AtomicU64::new(0);
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    path.with_file_name(format!(
        ".{name}.{}.{}.{n}.{suffix}",
        host_name(),
        std::process::id()
    ))
}

/// This machine's host name (`host` if it cannot be read).
pub fn host_name() -> String {
    static NAME: std::sync::OnceLock<String> = std::sync::OnceLock::new();
    NAME.get_or_init(|| {
        std::fs::read_to_string("/proc/sys/kernel/hostname")
            .ok()
            .map(|h| h.trim().to_string())
            .or_else(|| std::env::var("HOSTNAME").ok())
            .filter(|h| !h.is_empty() && !h.contains('/'))
            .unwrap_or_else(|| "host".into())
    })
    .clone()
}

/// Writes `bytes` at `path` only if nothing is there yet: through a temporary file, then a
/// hard link to `path`, which fails when `path` exists (also on NFS), so concurrent writers
/// never replace each other's file and a reader never sees half of it. Returns whether
/// this call wrote the file.
pub fn create_once(path: &Path, bytes: &[u8]) -> std::io::Result<bool> {
    let tmp = temp_path(path, "new");
    {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
    }
    let linked = std::fs::hard_link(&tmp, path);
    let _ = std::fs::remove_file(&tmp);
    match linked {
        Ok(()) => Ok(true),
        Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => Ok(false),
        Err(e) => Err(e),
    }
}

/// The file that records why an item (an object, a run's cell) failed.
pub const ERROR_FILE: &str = "error.txt";

/// Records a failed item: `message` on one line in `dir/error.txt` (the folder is created
/// if need be), written atomically.
pub fn record_failure(dir: &Path, message: &str) -> anyhow::Result<()> {
    use anyhow::Context as _;
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    write_atomically(
        &dir.join(ERROR_FILE),
        format!("{}\n", message.replace('\n', " ")).as_bytes(),
    )?;
    Ok(())
}

/// CSV text (RFC 4180, `\n` line ends) of `records`, the header first: fields holding a
/// comma, a quote or a line break are quoted, so any object name survives.
pub fn csv_text<R, F>(records: impl IntoIterator<Item = R>) -> String
where
    R: IntoIterator<Item = F>,
    F: AsRef<[u8]>,
{
    let mut w = csv::WriterBuilder::new()
        .flexible(true)
        .from_writer(Vec::new());
    for r in records {
        w.write_record(r).expect("writing CSV to memory");
    }
    String::from_utf8(w.into_inner().expect("writing CSV to memory"))
        .expect("UTF-8 fields give UTF-8 CSV")
}

/// What is wrong with a stored file (a run's `run.json`, `grasps.json`, validation files):
/// each variant names the file and what it was to be.
#[derive(Debug, thiserror::Error)]
pub enum StoredFileError {
    /// The file cannot be read (missing, a folder, no permission).
    #[error("cannot read {}: {io}", path.display())]
    Unreadable {
        path: std::path::PathBuf,
        io: std::io::Error,
    },
    /// The file ends early (a write that was cut off, a copy cut short).
    #[error("{} is truncated: the {what} ends early ({detail})", path.display())]
    Truncated {
        path: std::path::PathBuf,
        what: &'static str,
        detail: String,
    },
    /// The file is whole but is no such file: not JSON, the wrong fields, or numbers that
    /// do not fit together.
    #[error("{} is garbled: not a {what} as dualgrasp writes it ({detail})", path.display())]
    Garbled {
        path: std::path::PathBuf,
        what: &'static str,
        detail: String,
    },
}

impl StoredFileError {
    /// The file the error is about.
    pub fn path(&self) -> &Path {
        match self {
            StoredFileError::Unreadable { path, .. }
            | StoredFileError::Truncated { path, .. }
            | StoredFileError::Garbled { path, .. } => path,
        }
    }

    /// A garbled `what` at `path`, for the checks after parsing.
    pub fn garbled(path: &Path, what: &'static str, detail: impl Into<String>) -> Self {
        StoredFileError::Garbled {
            path: path.to_path_buf(),
            what,
            detail: detail.into(),
        }
    }
}

/// Reads the JSON file `path`, a `what` (`grasps file`, `run spec`, …): truncated when the
/// text ends inside a value, garbled when it is not JSON or not that structure.
pub fn read_json<T: serde::de::DeserializeOwned>(
    path: &Path,
    what: &'static str,
) -> Result<T, StoredFileError> {
    let bytes = std::fs::read(path).map_err(|io| StoredFileError::Unreadable {
        path: path.to_path_buf(),
        io,
    })?;
    serde_json::from_slice(&bytes).map_err(|e| {
        let detail = e.to_string();
        match e.classify() {
            serde_json::error::Category::Eof => StoredFileError::Truncated {
                path: path.to_path_buf(),
                what,
                detail,
            },
            _ => StoredFileError::garbled(path, what, detail),
        }
    })
}
