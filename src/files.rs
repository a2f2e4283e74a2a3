//! Writing result files so that an interrupted run never leaves a half-written one.
use std::io::Write as _;
use std::path::Path;

/// Writes `bytes` to `path` through a temporary file in the same folder, flushed to disk,
/// then renamed over `path` (atomic on POSIX file systems).
pub fn write_atomically(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let tmp = path.with_file_name(format!(".{name}.partial"));
    {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
    }
    std::fs::rename(&tmp, path)
}

/// The file that records why an item (an object, a run's cell) failed.
pub const ERROR_FILE: &str = "error.txt";

/// Records a failed item: `message` on one line in `dir/error.txt` (the folder is created
/// if need be), written atomically.
pub fn record_failure(dir: &Path, message: &str) -> anyhow::Result<()> {
    use anyhow::Context as _;
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    write_atomically(&dir.join(ERROR_FILE), format!("{}\n", message.replace('\n', " ")).as_bytes())?;
    Ok(())
}

/// CSV text (RFC 4180, `\n` line ends) of `records`, the header first: fields holding a
/// comma, a quote or a line break are quoted, so any object name survives.
pub fn csv_text<R, F>(records: impl IntoIterator<Item = R>) -> String
where
    R: IntoIterator<Item = F>,
    F: AsRef<[u8]>,
{
    let mut w = csv::WriterBuilder::new().flexible(true).from_writer(Vec::new());
    for r in records {
        w.write_record(r).expect("writing CSV to memory");
    }
    String::from_utf8(w.into_inner().expect("writing CSV to memory")).expect("UTF-8 fields give UTF-8 CSV")
}
