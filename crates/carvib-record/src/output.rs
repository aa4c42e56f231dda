//! The write policy of every carvib command, in one place (docs/architecture.md, "Writing
//! outputs"):
//!
//! * a command's outputs are written into a staging folder of its own inside the output
//!   folder (`.carvib-stage-<pid>-<n>/`), and only when all are complete are they renamed
//!   into place together ([`OutputSet::commit`]) — a failure, a full disk or Ctrl-C before
//!   that leaves the folder as it was;
//! * the output folder is locked for the whole command (`.carvib.lock`, an OS lock that
//!   dies with the process): a second command writing to the same folder is refused at
//!   once instead of both corrupting one file;
//! * existing outputs are refused before any work unless `--overwrite`
//!   ([`OutputSet::refuse_existing`], [`OutputSet::refuse_earlier_run`]);
//! * while the renames run, a marker [`MARKER`] in the folder says that it holds a mix of
//!   old and new files; it is removed when the last rename is done, so it survives only a
//!   commit that was killed (SIGKILL, power); the next command refuses the folder (or with
//!   `--overwrite` replaces it whole) and says why;
//! * a target that is not a regular file (`/dev/null`, a FIFO) is never replaced: it is
//!   written to directly ([`is_special`]);
//! * a full disk is reported as `no space left on <dir> (needed ~N MB)` ([`no_space`]).
use crate::{RecordError, Result};
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

/// Left in an output folder while its files are being replaced (and only then).
pub const MARKER: &str = "INTERRUPTED-REPLACE.txt";
/// The names the last command that wrote the folder as a unit (`run`, `frf`) put there.
pub const MANIFEST: &str = ".carvib-outputs";
const LOCK: &str = ".carvib.lock";
const STAGE_PREFIX: &str = ".carvib-stage-";
const OLD_PREFIX: &str = ".carvib-old-";

static COMMITTING: AtomicBool = AtomicBool::new(false);
static INTERRUPTED: AtomicBool = AtomicBool::new(false);
static UNIQUE: AtomicU64 = AtomicU64::new(0);

/// Called from the Ctrl-C handler (async-signal-safe: one atomic store): a commit that
/// has not started yet is then refused, so an interrupted command changes nothing.
pub fn note_interrupt() {
    INTERRUPTED.store(true, Ordering::SeqCst);
}

/// Forgets an interrupt, for a process that goes on after its interrupted command (the
/// Python module, crates/carvib-py): its next command commits again.
pub fn clear_interrupt() {
    INTERRUPTED.store(false, Ordering::SeqCst);
}

/// Whether Ctrl-C was pressed (see [`note_interrupt`]).
pub fn interrupted() -> bool {
    INTERRUPTED.load(Ordering::SeqCst)
}

/// Fault injection for the fault tests (crates/carvib-cli/tests/faults.rs): with
/// `CARVIB_FAULT=<signal>:<point>` (signal `sigint` or `sigkill`) the process sends itself
/// that signal when it reaches `point` (`simulate`, `analysis`, `outputs`, `before-commit`,
/// `commit`: after the first rename) —
/// an interrupt at exactly that phase, without timing. No effect otherwise.
pub fn fault_point(point: &str) {
    let Ok(v) = std::env::var("CARVIB_FAULT") else {
        return;
    };
    let Some((sig, at)) = v.split_once(':') else {
        return;
    };
    if at != point {
        return;
    }
    #[cfg(unix)]
    {
        let s = match sig {
            "sigint" => libc::SIGINT,
            "sigkill" => libc::SIGKILL,
            _ => return,
        };
        // Twice for SIGINT: the second Ctrl-C is the one that kills outside a commit.
        unsafe {
            libc::raise(s);
            if s == libc::SIGINT && point == "commit" {
                libc::raise(s);
            }
        }
    }
}

/// True while a commit renames files into place: the Ctrl-C handler then lets it finish
/// (a few renames) instead of leaving a half-replaced folder.
pub fn committing() -> bool {
    COMMITTING.load(Ordering::SeqCst)
}

/// Whether `path` exists and is neither a regular file nor a folder (a device, a FIFO,
/// a socket): such targets are written to, never replaced by a new file.
pub fn is_special(path: &Path) -> bool {
    std::fs::metadata(path)
        .map(|m| !m.is_file() && !m.is_dir())
        .unwrap_or(false)
}

/// Whether an error (or one of its sources) is a full disk or quota.
pub fn is_no_space(e: &(dyn std::error::Error + 'static)) -> bool {
    let mut cur = Some(e);
    while let Some(x) = cur {
        if let Some(RecordError::NoSpace { .. }) = x.downcast_ref::<RecordError>() {
            return true;
        }
        if let Some(io) = x.downcast_ref::<std::io::Error>() {
            if io.kind() == std::io::ErrorKind::StorageFull
                || io.kind() == std::io::ErrorKind::QuotaExceeded
                || io.raw_os_error() == Some(28)
            {
                return true;
            }
        }
        // Libraries that keep only the text of the I/O error (mcap, hound, plotters).
        let t = x.to_string();
        if t.contains("os error 28")
            || t.contains("No space left on device")
            || t.starts_with("no space left on ")
        {
            return true;
        }
        cur = x.source();
    }
    false
}

/// The error for a full disk at `dir` when about `needed` bytes were to be written.
pub fn no_space(dir: &Path, needed: Option<u64>) -> RecordError {
    RecordError::NoSpace {
        path: dir.to_owned(),
        needed_mb: needed.map(|b| b as f64 / 1e6),
        // A device (`/dev/full`) has no free space of its own to tell.
        free_mb: (!is_special(dir))
            .then(|| free_bytes(dir))
            .flatten()
            .map(|b| b as f64 / 1e6),
    }
}

/// `needed ~N MB, M MB free` (what is known of it).
pub fn space_note(needed_mb: Option<f64>, free_mb: Option<f64>) -> String {
    let mb = |x: f64| {
        if x < 10.0 {
            format!("{x:.1} MB")
        } else {
            format!("{x:.0} MB")
        }
    };
    match (needed_mb, free_mb) {
        (Some(n), Some(f)) => format!("needed ~{}, {} free", mb(n), mb(f)),
        (Some(n), None) => format!("needed ~{}", mb(n)),
        (None, Some(f)) => format!("{} free", mb(f)),
        (None, None) => "the disk is full".into(),
    }
}

/// Refuses before any work if the file system of `dir` has less than `needed` bytes free.
pub fn check_space(dir: &Path, needed: u64) -> Result<()> {
    // The fault tests fill a disk during the writing: `CARVIB_FAULT=skip:space-check`.
    if std::env::var("CARVIB_FAULT").is_ok_and(|v| v == "skip:space-check") {
        return Ok(());
    }
    match free_bytes(dir) {
        Some(free) if free < needed => Err(no_space(dir, Some(needed))),
        _ => Ok(()),
    }
}

/// A full-disk error anywhere in `e`'s chain, restated for `dir` with the bytes needed.
pub fn restate_no_space(
    e: &(dyn std::error::Error + 'static),
    dir: &Path,
    needed: u64,
) -> Option<RecordError> {
    is_no_space(e).then(|| no_space(dir, Some(needed)))
}

/// Free bytes for an unprivileged writer on the file system of `dir` (None if unknown).
pub fn free_bytes(dir: &Path) -> Option<u64> {
    #[cfg(unix)]
    {
        use std::os::unix::ffi::OsStrExt;
        let c = std::ffi::CString::new(dir.as_os_str().as_bytes()).ok()?;
        let mut s: libc::statvfs = unsafe { std::mem::zeroed() };
        if unsafe { libc::statvfs(c.as_ptr(), &mut s) } != 0 {
            return None;
        }
        Some((s.f_bavail as u64).saturating_mul(s.f_frsize as u64))
    }
    #[cfg(not(unix))]
    {
        let _ = dir;
        None
    }
}

fn io(path: &Path, what: &str, e: std::io::Error) -> RecordError {
    if is_no_space(&e) {
        return no_space(path, None);
    }
    crate::io_err(path, what, e)
}

/// An OS lock on `dir/name` held as long as the returned file lives (it dies with the
/// process): for outputs that are not written as one unit but must have one writer at a
/// time — a study shard's rows, appended as they finish and resumed after a stop, while
/// other shards write beside it. `what` names the unit in the refusal.
pub fn lock_in(dir: &Path, name: &str, what: &str) -> Result<std::fs::File> {
    std::fs::create_dir_all(dir).map_err(|e| io(dir, "cannot create the output folder", e))?;
    let path = dir.join(name);
    let f = std::fs::OpenOptions::new()
        .create(true)
        .truncate(false)
        .write(true)
        .open(&path)
        .map_err(|e| io(dir, "cannot write in the output folder", e))?;
    match f.try_lock() {
        Ok(()) => Ok(f),
        Err(std::fs::TryLockError::WouldBlock) => Err(RecordError::Usage(format!(
            "{}: another carvib command is writing to this folder ({what}); wait for it to finish or choose another output",
            dir.display()
        ))),
        Err(std::fs::TryLockError::Error(e)) => Err(io(&path, "cannot lock the output folder", e)),
    }
}

/// One command's outputs in one folder, written as a unit. Dropped without
/// [`commit`](Self::commit) (an error, Ctrl-C), the staged files are removed and the
/// folder is as it was.
pub struct OutputSet {
    dir: PathBuf,
    stage: PathBuf,
    overwrite: bool,
    committed: bool,
    /// The folder did not exist before [`open`](Self::open): a command that fails leaves
    /// no empty folder behind (it is removed on drop if nothing else was put there).
    created: bool,
    _lock: std::fs::File,
}

impl OutputSet {
    /// Creates `dir` if needed, locks it against other carvib commands, refuses it if an
    /// earlier replace was interrupted (unless `overwrite`) and creates the staging folder.
    /// Every refusal here comes before the command does its work.
    pub fn open(dir: &Path, overwrite: bool) -> Result<OutputSet> {
        let dir = if dir.as_os_str().is_empty() {
            Path::new(".")
        } else {
            dir
        };
        if dir.exists() && !dir.is_dir() {
            return Err(RecordError::Usage(format!(
                "{}: exists and is not a folder; choose another output folder",
                dir.display()
            )));
        }
        let created = !dir.exists();
        std::fs::create_dir_all(dir).map_err(|e| io(dir, "cannot create the output folder", e))?;
        let lock_path = dir.join(LOCK);
        let lock = std::fs::OpenOptions::new()
            .create(true)
            .truncate(false)
            .write(true)
            .open(&lock_path)
            .map_err(|e| io(dir, "cannot write in the output folder", e))?;
        match lock.try_lock() {
            Ok(()) => {}
            Err(std::fs::TryLockError::WouldBlock) => {
                return Err(RecordError::Usage(format!(
                    "{}: another carvib command is writing to this folder; wait for it to finish or choose another output",
                    dir.display()
                )))
            }
            Err(std::fs::TryLockError::Error(e)) => {
                return Err(io(&lock_path, "cannot lock the output folder", e))
            }
        }
        let marker = dir.join(MARKER);
        if marker.exists() && !overwrite {
            return Err(RecordError::Usage(format!(
                "{}: an earlier command was stopped while it replaced the files here ({} says so): they are a mix of two runs; pass --overwrite to replace them, or choose another output",
                dir.display(),
                marker.display()
            )));
        }
        // We hold the lock: staging folders left here are those of killed commands.
        if let Ok(rd) = std::fs::read_dir(dir) {
            for e in rd.flatten() {
                let n = e.file_name().to_string_lossy().into_owned();
                if n.starts_with(STAGE_PREFIX) {
                    let _ = std::fs::remove_dir_all(e.path());
                }
            }
        }
        let stage = dir.join(unique(STAGE_PREFIX));
        std::fs::create_dir(&stage).map_err(|e| io(dir, "cannot write in the output folder", e))?;
        Ok(OutputSet {
            dir: dir.to_owned(),
            stage,
            overwrite,
            committed: false,
            created,
            _lock: lock,
        })
    }

    /// The output folder.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// A full-disk error anywhere in `e`'s chain, restated for the output folder with the
    /// bytes needed: those staged so far plus 4 MB of headroom.
    pub fn restate_no_space(&self, e: &(dyn std::error::Error + 'static)) -> Option<RecordError> {
        let staged: u64 = std::fs::read_dir(&self.stage)
            .map(|rd| {
                rd.flatten()
                    .filter_map(|e| e.metadata().ok())
                    .map(|m| m.len())
                    .sum()
            })
            .unwrap_or(0);
        restate_no_space(e, &self.dir, staged + 4_000_000)
    }

    /// The staging folder: write every output here (same names as in the final folder).
    pub fn stage(&self) -> &Path {
        &self.stage
    }

    /// Where a file named `name` is written now (in the staging folder).
    pub fn path(&self, name: &str) -> PathBuf {
        self.stage.join(name)
    }

    /// Where a staged path will be after the commit.
    pub fn final_path(&self, staged: &Path) -> PathBuf {
        (self.mover())(staged)
    }

    /// [`final_path`](Self::final_path) as a function that outlives the commit.
    pub fn mover(&self) -> impl Fn(&Path) -> PathBuf + use<> {
        let (stage, dir) = (self.stage.clone(), self.dir.clone());
        move |staged| match staged.strip_prefix(&stage) {
            Ok(rel) => dir.join(rel),
            Err(_) => staged.to_owned(),
        }
    }

    /// Refuses (unless `overwrite`) if one of `names` exists in the folder.
    pub fn refuse_existing(&self, names: &[&str]) -> Result<()> {
        if self.overwrite {
            return Ok(());
        }
        let mut found: Vec<&str> = Vec::new();
        for n in names {
            if self.dir.join(n).exists() && !found.contains(n) {
                found.push(n);
            }
        }
        if found.is_empty() {
            return Ok(());
        }
        let more = found.len().saturating_sub(4);
        Err(RecordError::Usage(format!(
            "{}: {}{} exist{} (an earlier run); pass --overwrite to replace, or choose another output",
            self.dir.display(),
            found[..found.len().min(4)].join(", "),
            if more > 0 {
                format!(" and {more} more")
            } else {
                String::new()
            },
            if found.len() == 1 { "s" } else { "" }
        )))
    }

    /// The names in the folder other than the write policy's own (lock, manifest, staging
    /// and moved-aside folders): what a command that owns the whole folder would replace.
    pub fn existing_entries(&self) -> Vec<String> {
        let mut v: Vec<String> = std::fs::read_dir(&self.dir)
            .into_iter()
            .flatten()
            .flatten()
            .map(|e| e.file_name().to_string_lossy().into_owned())
            .filter(|n| {
                n != LOCK
                    && n != MANIFEST
                    && !n.starts_with(STAGE_PREFIX)
                    && !n.starts_with(OLD_PREFIX)
            })
            .collect();
        v.sort();
        v
    }

    /// Refuses (unless `overwrite`) a folder holding the outputs of an earlier command
    /// that wrote it as a unit (its manifest), or any of `known` (folders written before
    /// the manifest existed).
    pub fn refuse_earlier_run(&self, known: &[&str]) -> Result<()> {
        // The well-known names first: they say best what the folder holds.
        let mut names: Vec<String> = known.iter().map(|s| s.to_string()).collect();
        names.extend(read_manifest(&self.dir));
        let refs: Vec<&str> = names.iter().map(|s| s.as_str()).collect();
        self.refuse_existing(&refs)
    }

    /// Moves every staged entry into the folder (replacing those of the same name; old
    /// ones are moved aside first and deleted at the end) and removes `stale`: names of
    /// an earlier run this one did not write. `None`: the command owns the folder (`run`):
    /// the stale names are those of the folder's manifest, which is then rewritten.
    /// Returns the final paths of the staged entries.
    pub fn commit(mut self, stale: Option<&[&str]>) -> Result<Vec<PathBuf>> {
        let mut names: Vec<String> = std::fs::read_dir(&self.stage)
            .map_err(|e| io(&self.stage, "cannot list", e))?
            .flatten()
            .map(|e| e.file_name().to_string_lossy().into_owned())
            .collect();
        names.sort();
        fault_point("before-commit");
        if interrupted() {
            return Err(RecordError::Usage(format!(
                "interrupted: nothing was written to {} (earlier outputs there are unchanged)",
                self.dir.display()
            )));
        }
        if !self.overwrite {
            if let Some(n) = names.iter().find(|n| self.dir.join(n).exists()) {
                return Err(RecordError::Usage(format!(
                    "{}: appeared while this command ran and --overwrite is off; nothing was written",
                    self.dir.join(n).display()
                )));
            }
        }
        let old_manifest = read_manifest(&self.dir);
        let owns_folder = stale.is_none();
        let stale: Vec<String> = match stale {
            Some(s) => s.iter().map(|s| s.to_string()).collect::<Vec<_>>(),
            None => old_manifest.iter().cloned().collect(),
        }
        .into_iter()
        .filter(|s| !names.contains(s) && self.dir.join(s).exists())
        .collect();
        let replaced = names.iter().any(|n| self.dir.join(n).exists()) || !stale.is_empty();
        let old = self.dir.join(unique(OLD_PREFIX));
        COMMITTING.store(true, Ordering::SeqCst);
        let r = (|| -> Result<()> {
            let marker = self.dir.join(MARKER);
            if names.len() > 1 || replaced {
                let text = format!(
                    "carvib (process {}) was replacing the outputs in this folder and was stopped\n\
                     before the end: the files here are a mix of the old and the new outputs\n\
                     (old ones already moved aside are in {OLD_PREFIX}*/). Run the command again\n\
                     with --overwrite.\n",
                    std::process::id()
                );
                std::fs::write(&marker, text).map_err(|e| io(&marker, "cannot write", e))?;
            }
            if replaced {
                std::fs::create_dir(&old).map_err(|e| io(&self.dir, "cannot write in", e))?;
            }
            for n in stale.iter().chain(&names) {
                let target = self.dir.join(n);
                if is_special(&target) {
                    // A device or FIFO under an output's name: written to, not replaced.
                    let src = self.stage.join(n);
                    let mut from =
                        std::fs::File::open(&src).map_err(|e| io(&src, "cannot read", e))?;
                    let mut to = std::fs::OpenOptions::new()
                        .write(true)
                        .open(&target)
                        .map_err(|e| io(&target, "cannot open", e))?;
                    std::io::copy(&mut from, &mut to)
                        .map_err(|e| io(&target, "cannot write", e))?;
                    continue;
                }
                if std::fs::symlink_metadata(&target).is_ok() {
                    std::fs::rename(&target, old.join(n))
                        .map_err(|e| io(&target, "cannot move aside", e))?;
                }
            }
            for (i, n) in names.iter().enumerate() {
                let (src, target) = (self.stage.join(n), self.dir.join(n));
                if src.exists() && !is_special(&target) {
                    std::fs::rename(&src, &target)
                        .map_err(|e| io(&target, "cannot rename into place", e))?;
                }
                if i == 0 {
                    fault_point("commit");
                }
            }
            // The manifest: what the command that owns the folder left here (for the
            // next refusal and the next replace); other commands only add files.
            if owns_folder {
                let text: String = names.iter().map(|n| format!("{n}\n")).collect();
                let mp = self.dir.join(MANIFEST);
                std::fs::write(&mp, text).map_err(|e| io(&mp, "cannot write", e))?;
            }
            if marker.exists() {
                std::fs::remove_file(&marker).map_err(|e| io(&marker, "cannot remove", e))?;
            }
            Ok(())
        })();
        COMMITTING.store(false, Ordering::SeqCst);
        r?;
        self.committed = true;
        let _ = std::fs::remove_dir_all(&old);
        let _ = std::fs::remove_dir_all(&self.stage);
        // Files a killed commit had moved aside: replaced now (we hold the lock).
        for e in std::fs::read_dir(&self.dir).into_iter().flatten().flatten() {
            if e.file_name().to_string_lossy().starts_with(OLD_PREFIX) {
                let _ = std::fs::remove_dir_all(e.path());
            }
        }
        Ok(names.iter().map(|n| self.dir.join(n)).collect())
    }
}

impl Drop for OutputSet {
    fn drop(&mut self) {
        if !self.committed {
            let _ = std::fs::remove_dir_all(&self.stage);
            if self.created {
                let _ = std::fs::remove_file(self.dir.join(LOCK));
                let _ = std::fs::remove_dir(&self.dir); // only if empty
            }
        }
    }
}

fn unique(prefix: &str) -> String {
    let ns = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_nanos())
        .unwrap_or(0);
    format!(
        "{prefix}{}-{ns}-{}",
        std::process::id(),
        UNIQUE.fetch_add(1, Ordering::Relaxed)
    )
}

fn read_manifest(dir: &Path) -> BTreeSet<String> {
    std::fs::read_to_string(dir.join(MANIFEST))
        .unwrap_or_default()
        .lines()
        .map(|l| l.trim().to_string())
        .filter(|l| !l.is_empty() && !l.contains('/') && l != "." && l != "..")
        .collect()
}

/// The folder and file name of a single-file output (`export`): the folder is `.` for a
/// bare name.
pub fn split_target(path: &Path) -> Result<(PathBuf, String)> {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .ok_or_else(|| RecordError::Usage(format!("{}: not a file name", path.display())))?;
    let dir = path
        .parent()
        .filter(|d| !d.as_os_str().is_empty())
        .map(Path::to_path_buf)
        .unwrap_or_else(|| PathBuf::from("."));
    Ok((dir, name))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tmp(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("carvib-output-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        d
    }

    #[test]
    fn staged_files_appear_together_or_not_at_all() {
        let d = tmp("unit");
        let s = OutputSet::open(&d, false).unwrap();
        std::fs::write(s.path("a.txt"), "new a").unwrap();
        std::fs::write(s.path("b.txt"), "new b").unwrap();
        assert!(!d.join("a.txt").exists(), "nothing before the commit");
        let files = s.commit(None).unwrap();
        assert_eq!(files, vec![d.join("a.txt"), d.join("b.txt")]);
        assert_eq!(std::fs::read_to_string(d.join("b.txt")).unwrap(), "new b");
        // Refused without overwrite (manifest), before any work.
        let s = OutputSet::open(&d, false).unwrap();
        let e = s.refuse_earlier_run(&[]).unwrap_err().to_string();
        assert!(e.contains("a.txt, b.txt exist"), "{e}");
        drop(s);
        // A failed command leaves the old files and no staging folder.
        let s = OutputSet::open(&d, true).unwrap();
        std::fs::write(s.path("a.txt"), "newer a").unwrap();
        let stage = s.stage().to_owned();
        drop(s);
        assert!(!stage.exists());
        assert_eq!(std::fs::read_to_string(d.join("a.txt")).unwrap(), "new a");
        // Overwrite: b.txt (of the earlier run, not written now) goes with the manifest.
        let s = OutputSet::open(&d, true).unwrap();
        std::fs::write(s.path("a.txt"), "newer a").unwrap();
        s.commit(None).unwrap();
        assert_eq!(std::fs::read_to_string(d.join("a.txt")).unwrap(), "newer a");
        assert!(!d.join("b.txt").exists());
        assert!(!d.join(MARKER).exists());
        let left: Vec<String> = std::fs::read_dir(&d)
            .unwrap()
            .flatten()
            .map(|e| e.file_name().to_string_lossy().into_owned())
            .filter(|n| n.starts_with(".carvib-stage") || n.starts_with(".carvib-old"))
            .collect();
        assert!(left.is_empty(), "{left:?}");
        let _ = std::fs::remove_dir_all(&d);
    }

    #[test]
    fn a_failed_command_leaves_no_folder_it_created() {
        let d = tmp("created");
        let s = OutputSet::open(&d, false).unwrap();
        std::fs::write(s.path("a.txt"), "a").unwrap();
        drop(s);
        assert!(!d.exists(), "the folder made for the outputs is gone again");
        // A folder that existed stays (with what was in it).
        std::fs::create_dir_all(&d).unwrap();
        std::fs::write(d.join("mine.txt"), "x").unwrap();
        drop(OutputSet::open(&d, false).unwrap());
        assert_eq!(std::fs::read_to_string(d.join("mine.txt")).unwrap(), "x");
        let _ = std::fs::remove_dir_all(&d);
    }

    #[test]
    fn a_second_writer_is_refused_and_a_marker_blocks_the_folder() {
        let d = tmp("lock");
        std::fs::create_dir_all(&d).unwrap();
        let s = OutputSet::open(&d, true).unwrap();
        let e = OutputSet::open(&d, true).err().unwrap().to_string();
        assert!(e.contains("another carvib command is writing"), "{e}");
        drop(s);
        std::fs::write(d.join(MARKER), "x").unwrap();
        let e = OutputSet::open(&d, false).err().unwrap().to_string();
        assert!(e.contains("stopped while it replaced"), "{e}");
        let s = OutputSet::open(&d, true).unwrap();
        std::fs::write(s.path("x"), "1").unwrap();
        s.commit(None).unwrap();
        assert!(
            !d.join(MARKER).exists(),
            "a completed replace clears the marker"
        );
        let _ = std::fs::remove_dir_all(&d);
    }

    #[cfg(unix)]
    #[test]
    fn a_device_under_an_output_name_is_written_to_not_replaced() {
        let d = tmp("dev");
        std::fs::create_dir_all(&d).unwrap();
        std::os::unix::fs::symlink("/dev/null", d.join("out.bin")).unwrap();
        let s = OutputSet::open(&d, true).unwrap();
        std::fs::write(s.path("out.bin"), "data").unwrap();
        s.commit(Some(&[])).unwrap();
        assert!(is_special(Path::new("/dev/null")));
        assert!(std::fs::symlink_metadata(d.join("out.bin"))
            .unwrap()
            .file_type()
            .is_symlink());
        let _ = std::fs::remove_dir_all(&d);
    }
}
