//! Atomic, consistent output directories: an [`OutputDir`] checks `--out` before anything is
//! integrated, stages every file of a run in a temporary directory, and only when all of them are
//! written and synced moves them into place, so a failed or interrupted run leaves the previous
//! output as it was.
//!
//! - `--out DIR` that does not exist: files are staged in `PARENT/.DIR.cayley-staging-PID`, which
//!   is renamed to `DIR` at the end (one atomic rename).
//! - `DIR` that exists (on Linux, when `DIR` and its parent are one file system): files are staged
//!   in the same place; at the end, the user's own files of `DIR` (those no cayley run wrote) are
//!   hard-linked into the staging directory, which is then exchanged with `DIR` in one atomic
//!   `renameat2(RENAME_EXCHANGE)`, and the old directory, now at the staging path, is removed. A
//!   reader sees the old output or the new one, never a mixture, even if the run is killed.
//! - Otherwise (another system, `DIR` a mount point, a file system without the exchange, or an
//!   entry of the user's in `DIR` that is not a plain file): files are staged in
//!   `DIR/.cayley-staging-PID` or beside it, then each is renamed over its old version.
//!
//! Either way the run's `manifest.json` lists what it wrote, and files an earlier run wrote (its
//! manifest, or cayley's known file names) that this run did not write are gone afterwards, so no
//! stale figure of another model stays beside the new ones. Other files in `DIR` are kept.
//!
//! An interrupted run (killed, Ctrl-C) leaves only its staging directory behind, which the next
//! run into the same `--out` removes. [`OutputDir::with_write_limit`] simulates a full disk (for
//! tests).

use std::cell::Cell;
use std::fs::File;
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};
use std::rc::Rc;

use thiserror::Error;

/// The manifest of a run's files, written last.
pub const MANIFEST: &str = "manifest.json";

/// File names cayley writes; without a manifest (output of an older version), these are the
/// files an earlier run may have left.
const KNOWN_FILES: [&str; 7] = [
    "trajectory.csv",
    "summary.json",
    "fig1_spacecraft_motion.svg",
    "fig2_spacecraft_quasi_velocities.svg",
    "fig3_wheels_motion.svg",
    "fig4_wheels_quasi_velocities.svg",
    "translation.svg",
];

/// `--out` cannot be used (checked before integrating; exit code 2).
#[derive(Debug, Error)]
pub enum OutDirError {
    /// The path exists and is not a directory.
    #[error("{0}: exists and is not a directory")]
    NotADirectory(String),
    /// The directory (or its staging directory) cannot be created or written.
    #[error("{path}: cannot write there: {source}")]
    NotWritable {
        /// The path.
        path: String,
        /// Why.
        source: io::Error,
    },
}

/// A file being written into the staging directory.
pub struct OutFile {
    inner: BufWriter<Limited>,
}

impl Write for OutFile {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        self.inner.write(buf)
    }
    fn flush(&mut self) -> io::Result<()> {
        self.inner.flush()
    }
}

impl OutFile {
    /// Flushes and syncs the file to disk (where a full disk shows at the latest).
    pub fn finish(mut self) -> io::Result<()> {
        self.inner.flush()?;
        self.inner.get_ref().file.sync_all()
    }
}

/// A file with an optional shared budget of bytes, after which writes fail like a full disk.
struct Limited {
    file: File,
    budget: Option<Rc<Cell<u64>>>,
}

impl Write for Limited {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        if let Some(b) = &self.budget {
            if b.get() < buf.len() as u64 {
                return Err(io::Error::new(
                    io::ErrorKind::StorageFull,
                    "No space left on device (simulated)",
                ));
            }
            b.set(b.get() - buf.len() as u64);
        }
        self.file.write(buf)
    }
    fn flush(&mut self) -> io::Result<()> {
        self.file.flush()
    }
}

/// How the staged files reach the target (see the module docs).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Mode {
    /// The target does not exist: the staging directory beside it is renamed to it.
    New,
    /// The staging directory beside the existing target is exchanged with it.
    Exchange,
    /// Each staged file is renamed into the existing target.
    PerFile,
}

/// How the last [`OutputDir::commit`] of this process reached its target (for tests).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Committed {
    /// A new directory, by one rename.
    Renamed,
    /// An existing directory, by one atomic exchange.
    Exchanged,
    /// An existing directory, file by file.
    FileByFile,
}

/// The output directory of one run: validated, staged, committed at the end (see the module
/// docs). Dropping it without [`commit`](OutputDir::commit) removes the staging directory and
/// leaves the target as it was.
#[derive(Debug)]
pub struct OutputDir {
    target: PathBuf,
    staging: PathBuf,
    mode: Mode,
    written: Vec<String>,
    budget: Option<Rc<Cell<u64>>>,
    committed: bool,
}

impl OutputDir {
    /// Checks `target` (not a file, writable) and creates the staging directory.
    pub fn prepare(target: &Path) -> Result<Self, OutDirError> {
        let shown = target.display().to_string();
        let not_writable = |source| OutDirError::NotWritable {
            path: shown.clone(),
            source,
        };
        let pid = std::process::id();
        let name = target
            .file_name()
            .ok_or_else(|| not_writable(io::Error::other("no directory name")))?;
        let parent = match target.parent() {
            Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
            _ => PathBuf::from("."),
        };
        let beside_prefix = format!(".{}.cayley-staging-", name.to_string_lossy());
        let beside = parent.join(format!("{beside_prefix}{pid}"));
        let (staging, mode) = match std::fs::metadata(target) {
            Ok(m) if !m.is_dir() => return Err(OutDirError::NotADirectory(shown)),
            Ok(m) => {
                remove_stale_staging(target, ".cayley-staging-");
                if exchange_possible(&m, &parent) {
                    remove_stale_staging(&parent, &beside_prefix);
                    (beside, Mode::Exchange)
                } else {
                    (target.join(format!(".cayley-staging-{pid}")), Mode::PerFile)
                }
            }
            Err(e) if e.kind() == io::ErrorKind::NotFound => {
                std::fs::create_dir_all(&parent).map_err(not_writable)?;
                remove_stale_staging(&parent, &beside_prefix);
                (beside, Mode::New)
            }
            Err(e) => return Err(not_writable(e)),
        };
        if staging.exists() {
            std::fs::remove_dir_all(&staging).map_err(not_writable)?;
        }
        std::fs::create_dir(&staging).map_err(not_writable)?;
        Ok(Self {
            target: target.to_path_buf(),
            staging,
            mode,
            written: Vec::new(),
            budget: None,
            committed: false,
        })
    }

    /// Makes writes fail as on a full disk once `bytes` bytes have been written in total.
    pub fn with_write_limit(mut self, bytes: u64) -> Self {
        self.budget = Some(Rc::new(Cell::new(bytes)));
        self
    }

    /// The directory the files go to in the end.
    pub fn target(&self) -> &Path {
        &self.target
    }

    /// Creates the staged file `name` (a plain file name).
    pub fn create(&mut self, name: &str) -> io::Result<OutFile> {
        let file = File::create(self.staging.join(name))?;
        self.written.push(name.to_string());
        Ok(OutFile {
            inner: BufWriter::with_capacity(
                1 << 16,
                Limited {
                    file,
                    budget: self.budget.clone(),
                },
            ),
        })
    }

    /// Writes the staged file `name` with `bytes`, synced.
    pub fn write(&mut self, name: &str, bytes: &[u8]) -> io::Result<()> {
        let mut f = self.create(name)?;
        f.write_all(bytes)?;
        f.finish()
    }

    /// Writes the manifest and moves everything into place (see the module docs); says how.
    pub fn commit(mut self) -> io::Result<Committed> {
        let mut files = self.written.clone();
        files.sort();
        files.dedup();
        let manifest = serde_json::json!({ "written_by": "cayley", "files": files });
        let mut text = serde_json::to_string_pretty(&manifest).map_err(io::Error::other)?;
        text.push('\n');
        self.write(MANIFEST, text.as_bytes())?;
        files.push(MANIFEST.to_string());
        let how = match self.mode {
            Mode::New => {
                std::fs::rename(&self.staging, &self.target)?;
                Committed::Renamed
            }
            Mode::Exchange if self.try_exchange(&files)? => {
                // The old output is now at the staging path.
                let _ = std::fs::remove_dir_all(&self.staging);
                Committed::Exchanged
            }
            Mode::Exchange | Mode::PerFile => {
                self.file_by_file(&files)?;
                Committed::FileByFile
            }
        };
        self.committed = true;
        Ok(how)
    }

    /// Links the user's files of the target into the staging directory and exchanges the two;
    /// `false` (nothing changed in the target) when an entry of the user's is not a plain file
    /// or the file system cannot exchange.
    fn try_exchange(&self, files: &[String]) -> io::Result<bool> {
        let previous = previous_files(&self.target);
        for entry in std::fs::read_dir(&self.target)? {
            let entry = entry?;
            let name = entry.file_name();
            let shown = name.to_string_lossy();
            let cayleys = shown == MANIFEST
                || previous.iter().any(|p| *p == shown)
                || shown.starts_with(".cayley-staging-");
            if cayleys || files.iter().any(|f| *f == shown) {
                continue;
            }
            if !entry.file_type()?.is_file()
                || std::fs::hard_link(entry.path(), self.staging.join(&name)).is_err()
            {
                return Ok(false);
            }
        }
        Ok(exchange(&self.staging, &self.target).is_ok())
    }

    /// Renames each staged file over its old version, then removes what an earlier run wrote
    /// and this one did not.
    fn file_by_file(&self, files: &[String]) -> io::Result<()> {
        let previous = previous_files(&self.target);
        // The manifest last: until it is replaced, the old one still lists the old files.
        for name in files.iter().filter(|f| *f != MANIFEST) {
            std::fs::rename(self.staging.join(name), self.target.join(name))?;
        }
        std::fs::rename(self.staging.join(MANIFEST), self.target.join(MANIFEST))?;
        for stale in previous.iter().filter(|p| !files.contains(p)) {
            let path = self.target.join(stale);
            if path.is_file() {
                std::fs::remove_file(path)?;
            }
        }
        std::fs::remove_dir_all(&self.staging)
    }
}

/// Whether an existing target (`meta`) can be replaced by exchanging it with a staging
/// directory in `parent`: on Linux, when both are one file system.
fn exchange_possible(meta: &std::fs::Metadata, parent: &Path) -> bool {
    #[cfg(target_os = "linux")]
    {
        use std::os::unix::fs::MetadataExt;
        std::fs::metadata(parent).is_ok_and(|p| p.dev() == meta.dev())
    }
    #[cfg(not(target_os = "linux"))]
    {
        let _ = (meta, parent);
        false
    }
}

/// Exchanges two directories atomically (`renameat2` with `RENAME_EXCHANGE`).
#[cfg(target_os = "linux")]
fn exchange(a: &Path, b: &Path) -> io::Result<()> {
    use rustix::fs::{renameat_with, RenameFlags, CWD};
    renameat_with(CWD, a, CWD, b, RenameFlags::EXCHANGE).map_err(io::Error::from)
}

#[cfg(not(target_os = "linux"))]
fn exchange(_a: &Path, _b: &Path) -> io::Result<()> {
    Err(io::Error::from(io::ErrorKind::Unsupported))
}

impl Drop for OutputDir {
    fn drop(&mut self) {
        if !self.committed {
            let _ = std::fs::remove_dir_all(&self.staging);
        }
    }
}

/// The files an earlier run wrote into `dir`: its manifest's list, or cayley's known names.
fn previous_files(dir: &Path) -> Vec<String> {
    let listed = std::fs::read_to_string(dir.join(MANIFEST))
        .ok()
        .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
        .and_then(|v| {
            v["files"].as_array().map(|a| {
                a.iter()
                    .filter_map(|f| f.as_str())
                    // Only plain names inside the directory.
                    .filter(|f| !f.contains('/') && !f.contains('\\') && !f.starts_with('.'))
                    .map(str::to_string)
                    .collect::<Vec<_>>()
            })
        });
    listed.unwrap_or_else(|| KNOWN_FILES.iter().map(|s| s.to_string()).collect())
}

/// Removes the staging directories named `prefix` + PID in `dir` that interrupted runs left (on
/// Linux only those whose process is gone, so a concurrent run is not disturbed).
fn remove_stale_staging(dir: &Path, prefix: &str) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    let me = std::process::id().to_string();
    for e in entries.flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        let Some(pid) = name.strip_prefix(prefix) else {
            continue;
        };
        let alive = Path::new("/proc").join(pid).exists() && Path::new("/proc/self").exists();
        if pid != me && !alive && pid.bytes().all(|b| b.is_ascii_digit()) {
            let _ = std::fs::remove_dir_all(e.path());
        }
    }
}
