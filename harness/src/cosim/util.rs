//! File writing shared by the writers: single files through a temporary file renamed into
//! place, output folders through a temporary folder swapped into place, and the removal of
//! both when the process is interrupted.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

/// Temporary files and folders being written; an interrupt removes them before the process
/// ends (see [`remove_partial_output_on_interrupt`]).
static PARTIAL: Mutex<Vec<PathBuf>> = Mutex::new(Vec::new());

fn register(p: &Path) {
    PARTIAL
        .lock()
        .unwrap_or_else(|e| e.into_inner())
        .push(p.to_path_buf());
}

fn unregister(p: &Path) {
    PARTIAL
        .lock()
        .unwrap_or_else(|e| e.into_inner())
        .retain(|q| q != p);
}

/// On SIGINT, SIGTERM or SIGHUP: remove every temporary file and folder still being written,
/// then end with 128 + the signal's number, so an interrupted run leaves its previous results
/// as they were and nothing beside them. Call once, before any other thread starts: the signals
/// are blocked in every thread and taken by one thread of ours (a handler may not free memory).
#[cfg(unix)]
pub fn remove_partial_output_on_interrupt() {
    // SAFETY: plain libc calls on a local signal set, before other threads exist.
    unsafe {
        let mut set: libc::sigset_t = std::mem::zeroed();
        libc::sigemptyset(&mut set);
        for s in [libc::SIGINT, libc::SIGTERM, libc::SIGHUP] {
            libc::sigaddset(&mut set, s);
        }
        libc::pthread_sigmask(libc::SIG_BLOCK, &set, std::ptr::null_mut());
        std::thread::spawn(move || {
            let mut sig = 0;
            libc::sigwait(&set, &mut sig);
            // held to the end: a commit cannot swap a folder in while it is being removed
            let paths = PARTIAL.lock().unwrap_or_else(|e| e.into_inner());
            for p in paths.iter() {
                // other threads may still be writing into a folder: remove until it is gone
                for _ in 0..100 {
                    let gone = if p.is_dir() {
                        std::fs::remove_dir_all(p).is_ok() || !p.exists()
                    } else {
                        std::fs::remove_file(p).is_ok() || !p.exists()
                    };
                    if gone {
                        break;
                    }
                    std::thread::sleep(std::time::Duration::from_millis(5));
                }
            }
            eprintln!("\ninterrupted: nothing written");
            // no destructors: other threads may be inside FMU code
            libc::_exit(128 + sig);
        });
    }
}

#[cfg(not(unix))]
pub fn remove_partial_output_on_interrupt() {}

/// Write through a temporary file in the same directory and rename, so a failed or interrupted
/// write never leaves a truncated file where a good one was (see [`AtomicFile`] for links and
/// devices).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let mut f = AtomicFile::create(path)?;
    f.write_all(bytes)?;
    f.commit()
}

/// Where a write to `path` goes.
enum Destination {
    /// A regular file, or none yet, at this path (symbolic links followed, so that a link is
    /// written through rather than replaced by a file).
    File(PathBuf),
    /// Not a regular file: a device, a FIFO, or an open file of this process named through
    /// `/dev/stdout`, `/dev/fd/N` or `/proc/<pid>/fd/N` (whose link targets are no paths),
    /// written directly through `path` itself.
    Stream,
}

fn destination(path: &Path) -> std::io::Result<Destination> {
    let fd_link = |p: &Path| {
        let s = p.to_string_lossy();
        s.starts_with("/dev/fd/")
            || s.starts_with("/proc/")
                && s.split('/').nth(3) == Some("fd")
                && s.split('/').nth(4).is_some()
    };
    // the kernel follows every link, /proc's included
    if std::fs::metadata(path).is_ok_and(|m| !m.is_file() && !m.is_dir()) {
        return Ok(Destination::Stream);
    }
    let mut p = path.to_path_buf();
    // the system's own bound on a chain of links
    for _ in 0..40 {
        if fd_link(&p) {
            return Ok(Destination::Stream);
        }
        let Ok(t) = std::fs::read_link(&p) else {
            return Ok(Destination::File(p));
        };
        p = match p.parent() {
            Some(d) if t.is_relative() => d.join(t),
            _ => t,
        };
    }
    Err(std::io::Error::other(
        "too many levels of symbolic links (a loop?)",
    ))
}

/// `e` as a message naming `path` (the user's path): tempfile's errors name its temporary
/// file, which the user never gave and which no longer exists.
fn named(path: &Path, e: std::io::Error) -> std::io::Error {
    let msg = e.to_string();
    let msg = msg.split(" at path \"").next().unwrap_or(&msg);
    std::io::Error::new(e.kind(), format!("{}: {msg}", path.display()))
}

/// Check before a long run that `path` can take a result file, so that the work is not lost at
/// the end: not one of the command's `inputs` (which the write would destroy), not a folder,
/// and its folder exists and is writable. The message names `option`.
pub fn check_output_file(path: &Path, option: &str, inputs: &[&Path]) -> anyhow::Result<()> {
    // a path that does not exist yet is no input; links and `..` are compared resolved
    if let Ok(out) = std::fs::canonicalize(path)
        && let Some(i) = inputs
            .iter()
            .find(|i| std::fs::canonicalize(i).is_ok_and(|i| i == out))
    {
        anyhow::bail!(
            "{option} {}: is the input {}; writing there would destroy it, give another path",
            path.display(),
            i.display()
        );
    }
    let stream = matches!(
        destination(path).map_err(|e| anyhow::anyhow!("{option} {}", named(path, e)))?,
        Destination::Stream
    );
    // a FIFO is not opened here: that would wait for its reader
    if !stream {
        drop(AtomicFile::create(path).map_err(|e| anyhow::anyhow!("{option} {e}"))?);
    }
    Ok(())
}

/// `p` with links and `..` resolved as far as it exists (a file not made yet: its folder).
fn resolved(p: &Path) -> PathBuf {
    if let Ok(r) = std::fs::canonicalize(p) {
        return r;
    }
    let abs = std::path::absolute(p).unwrap_or_else(|_| p.to_path_buf());
    match (abs.parent(), abs.file_name()) {
        (Some(d), Some(n)) => resolved(d).join(n),
        _ => abs,
    }
}

/// Check before a run that writing the output folder `dir` (which replaces the whole folder,
/// [`Staged`]) cannot delete one of the command's `inputs` (path, and the option that gave it),
/// an existing file or one the run will write, such as a learning memory.
fn check_output_folder(dir: &Path, option: &str, inputs: &[(&Path, &str)]) -> anyhow::Result<()> {
    let out = resolved(dir);
    if let Some((p, given)) = inputs.iter().find(|(p, _)| resolved(p).starts_with(&out)) {
        anyhow::bail!(
            "{option} {}: holds {given} {}, which replacing the folder would delete; give \
             another folder, or move the file out of it",
            dir.display(),
            p.display()
        );
    }
    Ok(())
}

/// Whether `path` is a regular file (links followed): the result file a failed run keeps.
pub fn is_file(path: &Path) -> bool {
    std::fs::metadata(path).is_ok_and(|m| m.is_file())
}

/// `e` of a run that wrote nothing to `path`, saying that the file already there (`existed`,
/// see [`is_file`]) is not this run's: a failure keeps it, as an interrupt does.
pub fn previous_kept(e: anyhow::Error, path: &Path, existed: bool) -> anyhow::Error {
    if existed {
        anyhow::anyhow!(
            "{e:#} (nothing written: {} is as it was before this run)",
            path.display()
        )
    } else {
        e
    }
}

/// `run`, a command that writes `path` last (nothing on a failure): its error says so when a
/// file was there before ([`previous_kept`]).
pub fn keeping_previous<T>(
    path: &Path,
    run: impl FnOnce() -> anyhow::Result<T>,
) -> anyhow::Result<T> {
    let existed = is_file(path);
    run().map_err(|e| previous_kept(e, path, existed))
}

/// Where an [`AtomicFile`] writes.
enum Sink {
    /// A temporary file beside the target, renamed over it on commit.
    Temp(tempfile::NamedTempFile),
    /// The target itself: a device, a FIFO or an open file of this process (`/dev/stdout`),
    /// which a rename would replace by a regular file. Appended to, so that a shell's `>>`
    /// keeps what came before.
    Direct(std::fs::File),
}

/// A file written all-or-nothing, as it is produced: the bytes go to a temporary file beside
/// `path`, which [`AtomicFile::commit`] renames into place. Dropped without a commit (a failed
/// run) or interrupted, the temporary file is removed and `path` stays as it was. A symbolic
/// link is followed (the file it names is replaced, in that file's folder); a path that is
/// neither a file nor a folder (a device, a FIFO) is written directly. Errors name `path`.
pub struct AtomicFile {
    sink: Option<Sink>,
    /// The user's path, for messages.
    shown: PathBuf,
    /// The file the rename replaces (links followed).
    target: PathBuf,
}

impl AtomicFile {
    pub fn create(path: &Path) -> std::io::Result<AtomicFile> {
        let e = |e| named(path, e);
        let target = match destination(path).map_err(e)? {
            Destination::Stream => {
                let f = std::fs::OpenOptions::new()
                    .append(true)
                    .open(path)
                    .map_err(e)?;
                return Ok(AtomicFile {
                    sink: Some(Sink::Direct(f)),
                    shown: path.to_path_buf(),
                    target: path.to_path_buf(),
                });
            }
            Destination::File(t) => t,
        };
        let sink = match std::fs::metadata(&target) {
            Ok(m) if m.is_dir() => {
                return Err(e(std::io::Error::new(
                    std::io::ErrorKind::IsADirectory,
                    "is a folder, not a file",
                )));
            }
            _ => {
                let dir = match target.parent() {
                    Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
                    _ => PathBuf::from("."),
                };
                if !dir.is_dir() {
                    return Err(e(std::io::Error::new(
                        std::io::ErrorKind::NotFound,
                        format!("the folder {} does not exist", dir.display()),
                    )));
                }
                let tmp = tempfile::NamedTempFile::new_in(&dir).map_err(e)?;
                register(tmp.path());
                Sink::Temp(tmp)
            }
        };
        Ok(AtomicFile {
            sink: Some(sink),
            shown: path.to_path_buf(),
            target,
        })
    }

    fn file(&mut self) -> &mut std::fs::File {
        match self.sink.as_mut().expect("not committed") {
            Sink::Temp(t) => t.as_file_mut(),
            Sink::Direct(f) => f,
        }
    }

    pub fn commit(mut self) -> std::io::Result<()> {
        let shown = self.shown.clone();
        let tmp = match self.sink.take().expect("committed once") {
            Sink::Temp(t) => t,
            // written as it went; a device has nothing to sync (a pipe would refuse)
            Sink::Direct(mut f) => return f.flush().map_err(|e| named(&shown, e)),
        };
        let tmp_path = tmp.path().to_path_buf();
        let target = self.target.clone();
        let r = (move || {
            tmp.as_file().sync_all()?;
            // the replaced file's mode (a 0600 result stays private), else the usual 0644
            match std::fs::metadata(&target) {
                Ok(m) => tmp.as_file().set_permissions(m.permissions())?,
                Err(_) => readable(tmp.as_file())?,
            }
            tmp.persist(&target).map_err(|e| e.error)?;
            Ok(())
        })();
        // after the rename: an interrupt before it still removes the temporary file
        unregister(&tmp_path);
        r.map_err(|e| named(&shown, e))
    }
}

impl Write for AtomicFile {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        let r = self.file().write(buf);
        r.map_err(|e| named(&self.shown, e))
    }
    fn flush(&mut self) -> std::io::Result<()> {
        let r = self.file().flush();
        r.map_err(|e| named(&self.shown, e))
    }
}

impl Drop for AtomicFile {
    fn drop(&mut self) {
        // the NamedTempFile removes itself
        if let Some(Sink::Temp(t)) = &self.sink {
            unregister(t.path());
        }
    }
}

/// Bytes free for an unprivileged user on the file system `path` would be written to, if known.
pub fn free_space(path: &Path) -> Option<u64> {
    #[cfg(unix)]
    {
        use std::os::unix::ffi::OsStrExt;
        let dir = match path.parent() {
            Some(d) if !d.as_os_str().is_empty() => d,
            _ => Path::new("."),
        };
        let c = std::ffi::CString::new(dir.as_os_str().as_bytes()).ok()?;
        // SAFETY: a valid NUL-terminated path and a zeroed struct for the call to fill.
        let mut st: libc::statvfs = unsafe { std::mem::zeroed() };
        if unsafe { libc::statvfs(c.as_ptr(), &mut st) } != 0 {
            return None;
        }
        Some(st.f_bavail as u64 * st.f_frsize as u64)
    }
    #[cfg(not(unix))]
    {
        let _ = path;
        None
    }
}

/// Temporary files are created owner-only; a result file is an ordinary file (0644).
pub fn readable(f: &std::fs::File) -> std::io::Result<()> {
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        f.set_permissions(std::fs::Permissions::from_mode(0o644))?;
    }
    #[cfg(not(unix))]
    let _ = f;
    Ok(())
}

/// An output folder written all-or-nothing: the files go into a hidden temporary folder beside
/// the target, which [`Staged::commit`] puts in the target's place. Dropped without a commit
/// (a failed run) or interrupted, the temporary folder is removed and the target stays as it
/// was.
pub struct Staged {
    tmp: Option<tempfile::TempDir>,
    target: PathBuf,
}

/// The file that makes a folder a previous result of one command: named `file`, holding the
/// text `holds` (a key only that command writes), so that neither a stray file of that name nor
/// an empty one passes.
#[derive(Debug, Clone, Copy)]
pub struct Marker {
    pub file: &'static str,
    pub holds: &'static str,
}

impl Marker {
    fn found_in(&self, dir: &Path) -> bool {
        std::fs::read_to_string(dir.join(self.file)).is_ok_and(|t| t.contains(self.holds))
    }
}

impl Staged {
    /// `option` names the command-line option in messages; an existing `target` is replaced
    /// only if it is empty or holds `marker` (a previous result of the same command), so that
    /// `--out .` cannot swap away a folder of other files, and only if it holds none of the
    /// command's `inputs` ([`check_output_folder`]): every command that replaces a folder says
    /// what it reads.
    pub fn new(
        target: &Path,
        option: &str,
        marker: Marker,
        inputs: &[(&Path, &str)],
    ) -> anyhow::Result<Staged> {
        check_output_folder(target, option, inputs)?;
        let shown = target.display();
        if target.exists() {
            if !target.is_dir() {
                anyhow::bail!("{option} {shown}: exists and is not a folder");
            }
            let empty = std::fs::read_dir(target)
                .map_err(|e| anyhow::anyhow!("{option} {shown}: {e}"))?
                .next()
                .is_none();
            if !empty && !marker.found_in(target) {
                anyhow::bail!(
                    "{option} {shown}: the folder holds other files (no {} of a previous run); \
                     give a new or empty folder",
                    marker.file
                );
            }
        }
        let name = target
            .file_name()
            .filter(|n| *n != "." && *n != "..")
            .ok_or_else(|| anyhow::anyhow!("{option} {shown}: name a folder, not `.` or `..`"))?
            .to_string_lossy()
            .to_string();
        let parent = match target.parent() {
            Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
            _ => PathBuf::from("."),
        };
        std::fs::create_dir_all(&parent)
            .map_err(|e| anyhow::anyhow!("{option} {}: {e}", parent.display()))?;
        let tmp = tempfile::Builder::new()
            .prefix(&format!(".{name}.partial-"))
            .tempdir_in(&parent)
            .map_err(|e| anyhow::anyhow!("{option} {shown}: temporary folder: {e}"))?;
        register(tmp.path());
        Ok(Staged {
            tmp: Some(tmp),
            target: target.to_path_buf(),
        })
    }

    /// Where to write the files.
    pub fn path(&self) -> &Path {
        self.tmp.as_ref().expect("not committed").path()
    }

    /// Put the written folder in the target's place (atomically where the system can swap
    /// two folders) and remove the previous one.
    pub fn commit(mut self) -> std::io::Result<()> {
        let tmp = self.tmp.take().expect("committed once");
        let from = tmp.path().to_path_buf();
        // from here the TempDir does not remove `from`: after a swap it holds the old folder
        let from = {
            let mut t = tmp;
            t.disable_cleanup(true);
            drop(t);
            from
        };
        // under the lock: an interrupt waits for the swap and the old folder's removal
        let mut partial = PARTIAL.lock().unwrap_or_else(|e| e.into_inner());
        let r = swap_into_place(&from, &self.target);
        if from.exists() {
            let _ = std::fs::remove_dir_all(&from);
        }
        partial.retain(|q| q != &from);
        drop(partial);
        let _ = readable_dir(&self.target);
        r
    }
}

impl Drop for Staged {
    fn drop(&mut self) {
        if let Some(t) = &self.tmp {
            unregister(t.path());
        }
    }
}

/// A result folder is an ordinary folder (0755), not the temporary folder's 0700.
fn readable_dir(p: &Path) -> std::io::Result<()> {
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(p, std::fs::Permissions::from_mode(0o755))?;
    }
    #[cfg(not(unix))]
    let _ = p;
    Ok(())
}

/// `from` to `to`; an existing `to` ends up at `from`.
fn swap_into_place(from: &Path, to: &Path) -> std::io::Result<()> {
    if !to.exists() {
        return std::fs::rename(from, to);
    }
    #[cfg(target_os = "linux")]
    {
        use std::os::unix::ffi::OsStrExt;
        let c = |p: &Path| {
            std::ffi::CString::new(p.as_os_str().as_bytes()).map_err(std::io::Error::other)
        };
        let (a, b) = (c(from)?, c(to)?);
        // SAFETY: two valid NUL-terminated paths.
        let rc = unsafe {
            libc::renameat2(
                libc::AT_FDCWD,
                a.as_ptr(),
                libc::AT_FDCWD,
                b.as_ptr(),
                libc::RENAME_EXCHANGE,
            )
        };
        if rc == 0 {
            return Ok(());
        }
    }
    // no atomic swap here: move the old folder aside, then the new one in
    // (called with the lock held: an interrupt cannot come between the two renames)
    let aside = from.with_extension("old");
    std::fs::rename(to, &aside)?;
    let r = std::fs::rename(from, to);
    if r.is_err() {
        let _ = std::fs::rename(&aside, to);
    } else {
        let _ = std::fs::remove_dir_all(&aside);
    }
    r
}

#[cfg(test)]
mod tests {
    use super::*;

    const REPORT: Marker = Marker {
        file: "report.md",
        holds: "old",
    };

    #[test]
    fn a_staged_folder_replaces_the_previous_result_only_on_commit() {
        let d = tempfile::tempdir().unwrap();
        let out = d.path().join("out");
        std::fs::create_dir(&out).unwrap();
        std::fs::write(out.join("report.md"), "old").unwrap();
        std::fs::write(out.join("stale.csv"), "old").unwrap();
        // dropped without commit: the old folder stays, nothing beside it
        let s = Staged::new(&out, "--out", REPORT, &[]).unwrap();
        std::fs::write(s.path().join("report.md"), "new").unwrap();
        drop(s);
        let names = |p: &Path| {
            let mut v: Vec<String> = std::fs::read_dir(p)
                .unwrap()
                .map(|e| e.unwrap().file_name().to_string_lossy().to_string())
                .collect();
            v.sort();
            v
        };
        assert_eq!(names(d.path()), ["out"]);
        assert_eq!(names(&out), ["report.md", "stale.csv"]);
        assert_eq!(
            std::fs::read_to_string(out.join("report.md")).unwrap(),
            "old"
        );
        // committed: only the new files, nothing beside the folder
        let s = Staged::new(&out, "--out", REPORT, &[]).unwrap();
        std::fs::write(s.path().join("report.md"), "new").unwrap();
        s.commit().unwrap();
        assert_eq!(names(d.path()), ["out"]);
        assert_eq!(names(&out), ["report.md"]);
        assert_eq!(
            std::fs::read_to_string(out.join("report.md")).unwrap(),
            "new"
        );
    }

    #[cfg(unix)]
    #[test]
    fn a_link_is_written_through_and_a_device_or_fifo_written_directly() {
        let d = tempfile::tempdir().unwrap();
        let real = d.path().join("real.csv");
        std::fs::write(&real, "old").unwrap();
        let link = d.path().join("link.csv");
        std::os::unix::fs::symlink("real.csv", &link).unwrap();
        write_atomic(&link, b"new").unwrap();
        assert!(
            std::fs::symlink_metadata(&link)
                .unwrap()
                .file_type()
                .is_symlink()
        );
        assert_eq!(std::fs::read_to_string(&real).unwrap(), "new");
        // a dangling link: the file it names is created
        let dangling = d.path().join("dangling.csv");
        std::os::unix::fs::symlink("made.csv", &dangling).unwrap();
        write_atomic(&dangling, b"made").unwrap();
        assert!(
            std::fs::symlink_metadata(&dangling)
                .unwrap()
                .file_type()
                .is_symlink()
        );
        assert_eq!(
            std::fs::read_to_string(d.path().join("made.csv")).unwrap(),
            "made"
        );
        // a device: written, not replaced, and a full one is an error naming it
        write_atomic(Path::new("/dev/null"), b"x").unwrap();
        assert!(!std::fs::metadata("/dev/null").unwrap().is_file());
        let e = write_atomic(Path::new("/dev/full"), b"x").unwrap_err();
        assert!(e.to_string().starts_with("/dev/full: "), "{e}");
        assert!(!std::fs::metadata("/dev/full").unwrap().is_file());
        // a FIFO: its reader gets the bytes, and it stays a FIFO
        let fifo = d.path().join("fifo");
        let c = std::ffi::CString::new(fifo.to_str().unwrap()).unwrap();
        // SAFETY: a valid NUL-terminated path.
        assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o600) }, 0);
        let f2 = fifo.clone();
        let reader = std::thread::spawn(move || std::fs::read_to_string(f2).unwrap());
        write_atomic(&fifo, b"piped").unwrap();
        assert_eq!(reader.join().unwrap(), "piped");
        assert!(!std::fs::metadata(&fifo).unwrap().is_file());
        let mut names: Vec<String> = std::fs::read_dir(d.path())
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().to_string())
            .collect();
        names.sort();
        assert_eq!(
            names,
            ["dangling.csv", "fifo", "link.csv", "made.csv", "real.csv"]
        );
    }

    #[cfg(unix)]
    #[test]
    fn a_replaced_file_keeps_its_mode_and_a_loop_of_links_is_refused() {
        use std::os::unix::fs::PermissionsExt;
        let d = tempfile::tempdir().unwrap();
        let private = d.path().join("private.json");
        std::fs::write(&private, "old").unwrap();
        std::fs::set_permissions(&private, std::fs::Permissions::from_mode(0o600)).unwrap();
        write_atomic(&private, b"new").unwrap();
        let mode = std::fs::metadata(&private).unwrap().permissions().mode();
        assert_eq!(mode & 0o777, 0o600);
        let fresh = d.path().join("fresh.json");
        write_atomic(&fresh, b"new").unwrap();
        let mode = std::fs::metadata(&fresh).unwrap().permissions().mode();
        assert_eq!(mode & 0o777, 0o644);
        let (a, b) = (d.path().join("a"), d.path().join("b"));
        std::os::unix::fs::symlink("b", &a).unwrap();
        std::os::unix::fs::symlink("a", &b).unwrap();
        let e = write_atomic(&a, b"x").unwrap_err().to_string();
        assert!(e.contains("too many levels of symbolic links"), "{e}");
        assert!(
            std::fs::symlink_metadata(&a)
                .unwrap()
                .file_type()
                .is_symlink()
        );
        assert!(
            std::fs::symlink_metadata(&b)
                .unwrap()
                .file_type()
                .is_symlink()
        );
    }

    #[test]
    fn write_errors_name_the_given_path_not_a_temporary_file() {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("nodir").join("s.json");
        let e = write_atomic(&p, b"x").unwrap_err().to_string();
        assert!(e.starts_with(&format!("{}: ", p.display())), "{e}");
        assert!(!e.contains("nodir/.tmp"), "{e}");
        let e = check_output_file(d.path(), "--out", &[])
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with(&format!("--out {}: ", d.path().display())) && e.contains("folder"),
            "{e}"
        );
        check_output_file(&d.path().join("new.json"), "--out", &[]).unwrap();
        assert_eq!(std::fs::read_dir(d.path()).unwrap().count(), 0);
    }

    #[test]
    fn a_folder_holding_an_input_is_refused_before_anything_is_staged() {
        let d = tempfile::tempdir().unwrap();
        let out = d.path().join("out");
        std::fs::create_dir(&out).unwrap();
        std::fs::write(out.join("report.md"), "old").unwrap();
        let memory = out.join("sub").join("mem.bin");
        // through `..`: the same folder
        std::fs::create_dir(d.path().join("x")).unwrap();
        let spelled = d.path().join("x").join("..").join("out");
        let e = Staged::new(&spelled, "--out", REPORT, &[(memory.as_path(), "--memory")])
            .err()
            .unwrap()
            .to_string();
        assert!(e.contains("holds --memory") && e.contains("mem.bin"), "{e}");
        // nothing staged beside it, the folder as it was
        let names: Vec<_> = std::fs::read_dir(d.path()).unwrap().collect();
        assert_eq!(names.len(), 2, "{names:?}");
        assert!(out.join("report.md").exists());
        // an input elsewhere is no obstacle
        let other = d.path().join("mem.bin");
        assert!(Staged::new(&out, "--out", REPORT, &[(other.as_path(), "--memory")]).is_ok());
    }

    #[test]
    fn a_folder_of_other_files_or_a_file_is_refused() {
        let d = tempfile::tempdir().unwrap();
        std::fs::write(d.path().join("notes.txt"), "mine").unwrap();
        let e = Staged::new(d.path(), "--out", REPORT, &[])
            .err()
            .unwrap()
            .to_string();
        assert!(
            e.contains("holds other files") && e.contains("report.md"),
            "{e}"
        );
        // a marker of that name that is not the command's own (`{}`): still other files
        std::fs::write(d.path().join("report.md"), "{}").unwrap();
        let e = Staged::new(d.path(), "--out", REPORT, &[])
            .err()
            .unwrap()
            .to_string();
        assert!(e.contains("holds other files"), "{e}");
        assert_eq!(
            std::fs::read_to_string(d.path().join("notes.txt")).unwrap(),
            "mine"
        );
        let f = d.path().join("notes.txt");
        let e = Staged::new(&f, "--out", REPORT, &[])
            .err()
            .unwrap()
            .to_string();
        assert!(e.contains("is not a folder"), "{e}");
        let e = Staged::new(Path::new("."), "--out", REPORT, &[])
            .err()
            .unwrap()
            .to_string();
        assert!(
            e.contains("holds other files") || e.contains("not `.`"),
            "{e}"
        );
    }
}
