//! All-or-nothing writing of a command's outputs, across errors and signals.
//!
//! Every output is first *staged*: checked (its directory exists, it is not a directory,
//! it is not named twice) and given an empty temporary sibling, before any long work starts.
//! Then each is written to its temporary; only when all have been written are they renamed
//! into place, together, in [`Outputs::commit`]. A failure anywhere before that removes every
//! temporary and leaves every existing file as it was. [`install_signal_cleanup`] makes
//! SIGINT, SIGTERM and SIGHUP do the same: remove the temporaries and exit `128 + signal`;
//! a signal arriving during the commit waits for it to finish, so the renames are never cut
//! in half.
//!
//! A symlink output is written through to its target (the link stays). A character device or
//! FIFO (`/dev/null`, `/dev/stdout`, a pipe) cannot be replaced and is written directly: such
//! an output cannot be taken back if a later one fails. Block devices and sockets are
//! refused. Temporaries are named `.cadapt-PID-K.tmp`, short whatever the target's name, so a
//! name at the file system's length limit still works.

use super::IoError;
use std::fs::{self, File, OpenOptions};
use std::io::{BufWriter, Write};
use std::os::unix::fs::FileTypeExt;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

/// Temporaries of all live [`Outputs`] in this process; a signal removes them. The lock is
/// held through [`Outputs::commit`]'s renames.
static STAGED: Mutex<Vec<PathBuf>> = Mutex::new(Vec::new());

/// Distinguishes the temporaries of one process.
static NEXT_TEMP: AtomicUsize = AtomicUsize::new(0);

/// Where an output's bytes go.
enum Sink {
    /// A regular file (existing or not), replaced by renaming `tmp` (open as `file` until
    /// written) onto `target`.
    Replace {
        tmp: PathBuf,
        target: PathBuf,
        file: Option<File>,
    },
    /// A character device or FIFO, written in place.
    Direct { file: Option<File> },
}

/// One staged output.
struct Staged {
    /// The path as the user gave it, for messages.
    shown: PathBuf,
    /// What identifies the file written: the canonical directory and name of the final
    /// target (after symlinks), or the canonical device path.
    key: PathBuf,
    sink: Sink,
    written: bool,
}

/// Handle of an output added to [`Outputs`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct OutputId(usize);

/// The outputs of one command, written all or nothing (see the module documentation).
/// Dropping it without [`Outputs::commit`] removes the temporaries.
#[derive(Default)]
pub struct Outputs {
    staged: Vec<Staged>,
}

fn io_err(path: &Path, what: &str, e: std::io::Error) -> IoError {
    IoError::new(path, format!("{what}: {e}"))
}

/// Follow `path` through symlinks to the path that would be written: itself when it is not a
/// symlink (or does not exist), else its final target, which may not exist yet.
fn resolve_symlinks(path: &Path) -> Result<PathBuf, IoError> {
    let mut p = path.to_path_buf();
    for _ in 0..40 {
        match fs::symlink_metadata(&p) {
            Ok(m) if m.file_type().is_symlink() => {
                let link = fs::read_link(&p).map_err(|e| io_err(path, "cannot read link", e))?;
                p = match p.parent() {
                    Some(dir) if link.is_relative() => dir.join(link),
                    _ => link,
                };
            }
            _ => return Ok(p),
        }
    }
    Err(IoError::new(path, "too many levels of symbolic links"))
}

impl Outputs {
    /// No outputs yet.
    pub fn new() -> Self {
        Self::default()
    }

    /// Stage `path` for writing: check it and create its empty temporary now, so that a
    /// missing directory, a directory in the way, a read-only place or the same file named
    /// twice is reported before any long work.
    pub fn add(&mut self, path: &Path) -> Result<OutputId, IoError> {
        // Asked of `path` itself, so that the kernel follows links as open() would, including
        // /proc's (`/dev/stdout` on a pipe leads to no path at all).
        let (key, sink) = match fs::metadata(path) {
            Ok(m) if m.is_dir() => return Err(IoError::new(path, "is a directory")),
            Ok(m) if m.file_type().is_char_device() || m.file_type().is_fifo() => {
                let key = fs::canonicalize(path).unwrap_or_else(|_| path.to_path_buf());
                let file = OpenOptions::new()
                    .write(true)
                    .open(path)
                    .map_err(|e| io_err(path, "cannot open for writing", e))?;
                (key, Sink::Direct { file: Some(file) })
            }
            Ok(m) if !m.is_file() => {
                return Err(IoError::new(
                    path,
                    "is neither a regular file nor a character device; refusing to write it",
                ))
            }
            _ => self.stage_file(path, &resolve_symlinks(path)?)?,
        };
        if let Some(other) = self.staged.iter().find(|s| s.key == key) {
            let _ = Self::discard(sink);
            return Err(IoError::new(
                path,
                format!(
                    "is the same file as the output {}: give each output its own path",
                    other.shown.display()
                ),
            ));
        }
        self.staged.push(Staged {
            shown: path.to_path_buf(),
            key,
            sink,
            written: false,
        });
        Ok(OutputId(self.staged.len() - 1))
    }

    /// Refuse an output that is one of the command's `inputs` (through symlinks too): writing
    /// it would replace a file the command reads (`-o in.msh`, `--report model.step`). Inputs
    /// that do not exist (presets such as `iso:0.1`) are skipped.
    pub fn refuse_inputs(&self, inputs: &[&Path]) -> Result<(), IoError> {
        for input in inputs {
            let Ok(key) = fs::canonicalize(input) else {
                continue;
            };
            if let Some(out) = self.staged.iter().find(|s| s.key == key) {
                return Err(IoError::new(
                    &out.shown,
                    format!(
                        "is the input {}: an output may not replace a file the command reads",
                        input.display()
                    ),
                ));
            }
        }
        Ok(())
    }

    /// The key and temporary of a regular-file output whose final path is `target`.
    fn stage_file(&self, path: &Path, target: &Path) -> Result<(PathBuf, Sink), IoError> {
        let name = target
            .file_name()
            .ok_or_else(|| IoError::new(path, "not a file name"))?;
        let dir = match target.parent() {
            Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
            _ => PathBuf::from("."),
        };
        let dir = fs::canonicalize(&dir).map_err(|e| {
            io_err(
                path,
                &format!("its directory {} is not usable", dir.display()),
                e,
            )
        })?;
        if !dir.is_dir() {
            return Err(IoError::new(
                path,
                format!("{} is not a directory", dir.display()),
            ));
        }
        let tmp = dir.join(format!(
            ".cadapt-{}-{}.tmp",
            std::process::id(),
            NEXT_TEMP.fetch_add(1, Ordering::Relaxed)
        ));
        let mut staged = STAGED.lock().unwrap_or_else(|e| e.into_inner());
        let file = OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&tmp)
            .map_err(|e| io_err(path, "cannot create a file beside it", e))?;
        // The replacement keeps the permissions of the file it replaces.
        if let Ok(m) = fs::metadata(target) {
            let _ = file.set_permissions(m.permissions());
        }
        staged.push(tmp.clone());
        Ok((
            dir.join(name),
            Sink::Replace {
                tmp,
                target: target.to_path_buf(),
                file: Some(file),
            },
        ))
    }

    /// Write output `id` by `body`, buffered, to its temporary (or its device).
    pub fn write(
        &mut self,
        id: OutputId,
        body: impl FnOnce(&mut dyn Write) -> std::io::Result<()>,
    ) -> Result<(), IoError> {
        let s = &mut self.staged[id.0];
        let shown = s.shown.clone();
        let (Sink::Replace { file, .. } | Sink::Direct { file }) = &mut s.sink;
        let file = file
            .take()
            .ok_or_else(|| IoError::new(&shown, "written twice (a cadapt bug)"))?;
        let direct = matches!(s.sink, Sink::Direct { .. });
        let result = (|| {
            let mut w = BufWriter::with_capacity(1 << 20, file);
            body(&mut w)?;
            w.flush()?;
            let f = w.into_inner().map_err(|e| e.into_error())?;
            if !direct {
                f.sync_all()?;
            }
            Ok(())
        })();
        result.map_err(|e: std::io::Error| io_err(&shown, "cannot write", e))?;
        s.written = true;
        Ok(())
    }

    /// Put every output in place. Every output must have been written. On a failed rename
    /// the outputs renamed before it stay in place (a rename within one directory fails
    /// only if the directory changed under us); the rest are removed.
    pub fn commit(mut self) -> Result<(), IoError> {
        if let Some(s) = self.staged.iter().find(|s| !s.written) {
            return Err(IoError::new(&s.shown, "was never written (a cadapt bug)"));
        }
        let mut staged = STAGED.lock().unwrap_or_else(|e| e.into_inner());
        let mut result = Ok(());
        for s in std::mem::take(&mut self.staged) {
            if let Sink::Replace { tmp, target, .. } = &s.sink {
                if result.is_ok() {
                    result = fs::rename(tmp, target)
                        .map_err(|e| io_err(&s.shown, "cannot put the written file in place", e));
                }
                if result.is_err() {
                    let _ = fs::remove_file(tmp);
                }
                staged.retain(|p| p != tmp);
            }
        }
        result
    }

    /// Remove a temporary that will not be used.
    fn discard(sink: Sink) -> std::io::Result<()> {
        if let Sink::Replace { tmp, .. } = sink {
            let mut staged = STAGED.lock().unwrap_or_else(|e| e.into_inner());
            staged.retain(|p| *p != tmp);
            fs::remove_file(tmp)?;
        }
        Ok(())
    }
}

impl Drop for Outputs {
    fn drop(&mut self) {
        for s in std::mem::take(&mut self.staged) {
            let _ = Self::discard(s.sink);
        }
    }
}

/// Write `path` all or nothing by `body` (a one-output [`Outputs`]).
pub fn write_atomic(
    path: &Path,
    body: impl FnOnce(&mut dyn Write) -> std::io::Result<()>,
) -> Result<(), IoError> {
    let mut out = Outputs::new();
    let id = out.add(path)?;
    out.write(id, body)?;
    out.commit()
}

/// Make SIGINT, SIGTERM and SIGHUP remove every staged temporary and exit with status
/// `128 + signal`, the shell's convention for a death by signal. Call once, from `main`.
pub fn install_signal_cleanup() -> std::io::Result<()> {
    use signal_hook::consts::{SIGHUP, SIGINT, SIGTERM};
    let mut signals = signal_hook::iterator::Signals::new([SIGINT, SIGTERM, SIGHUP])?;
    std::thread::Builder::new()
        .name("signal-cleanup".into())
        .spawn(move || {
            if let Some(sig) = signals.forever().next() {
                let staged = STAGED.lock().unwrap_or_else(|e| e.into_inner());
                for p in staged.iter() {
                    let _ = fs::remove_file(p);
                }
                // `_exit`, not `exit`: the main thread may be inside OCCT, whose static
                // destructors `exit` would run under it (a SIGSEGV instead of status 130).
                signal_hook::low_level::exit(128 + sig);
            }
        })?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn temps(dir: &Path) -> Vec<String> {
        fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .filter(|n| n.ends_with(".tmp"))
            .collect()
    }

    #[test]
    fn a_failure_leaves_every_old_file_and_no_temporary() {
        let dir = tempfile::tempdir().unwrap();
        let (a, b) = (dir.path().join("a.txt"), dir.path().join("b.txt"));
        fs::write(&a, "old a").unwrap();
        fs::write(&b, "old b").unwrap();
        let mut out = Outputs::new();
        let ia = out.add(&a).unwrap();
        let ib = out.add(&b).unwrap();
        out.write(ia, |w| w.write_all(b"new a")).unwrap();
        let e = out
            .write(ib, |_| Err(std::io::Error::other("disk on fire")))
            .unwrap_err();
        assert!(e.to_string().contains("disk on fire"), "{e}");
        drop(out);
        assert_eq!(fs::read_to_string(&a).unwrap(), "old a");
        assert_eq!(fs::read_to_string(&b).unwrap(), "old b");
        assert!(temps(dir.path()).is_empty(), "{:?}", temps(dir.path()));
    }

    #[test]
    fn same_file_twice_is_refused_even_through_a_symlink() {
        let dir = tempfile::tempdir().unwrap();
        let a = dir.path().join("a.txt");
        let link = dir.path().join("link.txt");
        std::os::unix::fs::symlink("a.txt", &link).unwrap();
        let mut out = Outputs::new();
        out.add(&a).unwrap();
        let e = out.add(&link).unwrap_err().to_string();
        assert!(e.contains("same file as the output"), "{e}");
        drop(out);
        assert!(temps(dir.path()).is_empty());
    }

    #[test]
    fn a_symlink_is_written_through_and_a_long_name_works() {
        let dir = tempfile::tempdir().unwrap();
        let long = dir.path().join(format!("{}.txt", "n".repeat(251)));
        let link = dir.path().join("link.txt");
        std::os::unix::fs::symlink(&long, &link).unwrap();
        write_atomic(&link, |w| w.write_all(b"through")).unwrap();
        assert!(fs::symlink_metadata(&link)
            .unwrap()
            .file_type()
            .is_symlink());
        assert_eq!(fs::read_to_string(&long).unwrap(), "through");
    }

    #[test]
    fn a_character_device_is_written_in_place() {
        write_atomic(Path::new("/dev/null"), |w| w.write_all(b"nothing")).unwrap();
        assert!(fs::metadata("/dev/null")
            .unwrap()
            .file_type()
            .is_char_device());
    }
}
