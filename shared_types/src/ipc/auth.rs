//! Who may speak on a run's topics: the run key and the message authentication code.
//!
//! The launcher draws a fresh 256-bit key from the OS for every run and hands it to each
//! child through an inherited socket pair (never argv, the environment or a file in the run
//! directory: those are readable by any process of the same user). A role started by hand
//! reads it from an owner-only key file (`auv-stack keygen FILE`). Every sample carries a
//! keyed BLAKE3 MAC over its whole content after the MAC field (header with publisher id and
//! sequence number, then payload), bound to the message type; receivers verify it on their
//! private copy before anything else.

use std::io::Read;
use std::os::unix::fs::{OpenOptionsExt, PermissionsExt};
use std::path::Path;

/// Length of a run key and of a MAC, in bytes.
pub const KEY_LEN: usize = 32;

/// Errors of key handling.
#[derive(Debug, thiserror::Error)]
pub enum KeyError {
    #[error("cannot draw a run key from the OS: {0}")]
    Random(String),
    #[error("key file {path}: {reason}")]
    File { path: String, reason: String },
    #[error(
        "key file {path} is readable or writable by others (mode {mode:03o}); make it owner-only: chmod 600 {path}"
    )]
    NotOwnerOnly { path: String, mode: u32 },
    #[error("key pipe (fd {fd}): {reason}")]
    Pipe { fd: i32, reason: String },
}

/// A run's secret: whoever holds it may publish on the run's topics.
#[derive(Clone, PartialEq, Eq)]
pub struct RunKey([u8; KEY_LEN]);

impl std::fmt::Debug for RunKey {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("RunKey(<secret>)")
    }
}

impl RunKey {
    /// A fresh key from the OS's random source.
    pub fn generate() -> Result<RunKey, KeyError> {
        let mut k = [0u8; KEY_LEN];
        getrandom::fill(&mut k).map_err(|e| KeyError::Random(e.to_string()))?;
        Ok(RunKey(k))
    }

    pub fn from_bytes(bytes: [u8; KEY_LEN]) -> RunKey {
        RunKey(bytes)
    }

    pub fn as_bytes(&self) -> &[u8; KEY_LEN] {
        &self.0
    }

    /// Read a key file (64 hex digits); refused unless only its owner may read or write it.
    pub fn from_file(path: &Path) -> Result<RunKey, KeyError> {
        let shown = path.display().to_string();
        let file_err = |reason: String| KeyError::File {
            path: shown.clone(),
            reason,
        };
        let meta = std::fs::metadata(path).map_err(|e| file_err(e.to_string()))?;
        let mode = meta.permissions().mode() & 0o777;
        if mode & 0o077 != 0 {
            return Err(KeyError::NotOwnerOnly { path: shown, mode });
        }
        let text = std::fs::read_to_string(path).map_err(|e| file_err(e.to_string()))?;
        parse_hex(text.trim())
            .ok_or_else(|| file_err(format!("expected {} hex digits on one line", 2 * KEY_LEN)))
    }

    /// Write a new key file, mode 0600; an existing file is never overwritten.
    pub fn write_new_file(&self, path: &Path) -> Result<(), KeyError> {
        use std::io::Write;
        let file_err = |e: std::io::Error| KeyError::File {
            path: path.display().to_string(),
            reason: e.to_string(),
        };
        let mut f = std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .mode(0o600)
            .open(path)
            .map_err(file_err)?;
        let hex: String = self.0.iter().map(|b| format!("{b:02x}")).collect();
        writeln!(f, "{hex}").map_err(file_err)?;
        f.sync_all().map_err(file_err)
    }

    /// Read exactly one key from the inherited channel ([`pass_key`]) and close it.
    pub fn from_fd(fd: i32) -> Result<RunKey, KeyError> {
        use std::os::fd::FromRawFd;
        let pipe_err = |reason: String| KeyError::Pipe { fd, reason };
        if fd < 3 {
            return Err(pipe_err("not a key pipe (stdin, stdout or stderr)".into()));
        }
        // The fd must be open (fcntl fails on a closed one) before we take ownership of it.
        nix::fcntl::fcntl(
            unsafe { std::os::fd::BorrowedFd::borrow_raw(fd) },
            nix::fcntl::FcntlArg::F_GETFD,
        )
        .map_err(|e| pipe_err(e.to_string()))?;
        // SAFETY: the fd is open (checked above) and handed to this process for this purpose
        // only; the File owns and closes it.
        let mut f = unsafe { std::fs::File::from_raw_fd(fd) };
        let mut k = [0u8; KEY_LEN];
        f.read_exact(&mut k)
            .map_err(|e| pipe_err(format!("expected {KEY_LEN} bytes: {e}")))?;
        Ok(RunKey(k))
    }

    /// The MAC of a sample of message type `type_tag` whose bytes after the MAC field are
    /// `content`.
    pub fn mac(&self, type_tag: &str, content: &[u8]) -> [u8; KEY_LEN] {
        self.mac_parts(type_tag, &[content])
    }

    /// The MAC of content given in parts (a sample without its unused capacity): the same
    /// as of the parts joined.
    pub fn mac_parts(&self, type_tag: &str, parts: &[&[u8]]) -> [u8; KEY_LEN] {
        let mut h = blake3::Hasher::new_keyed(&self.0);
        h.update(type_tag.as_bytes());
        h.update(&[0]);
        for p in parts {
            h.update(p);
        }
        *h.finalize().as_bytes()
    }

    /// Whether `mac` is the MAC of `content` (constant-time comparison).
    pub fn verify(&self, type_tag: &str, content: &[u8], mac: &[u8; KEY_LEN]) -> bool {
        self.verify_parts(type_tag, &[content], mac)
    }

    /// [`RunKey::verify`] of content given in parts.
    pub fn verify_parts(&self, type_tag: &str, parts: &[&[u8]], mac: &[u8; KEY_LEN]) -> bool {
        blake3::Hash::from_bytes(self.mac_parts(type_tag, parts)) == blake3::Hash::from_bytes(*mac)
    }
}

fn parse_hex(s: &str) -> Option<RunKey> {
    if s.len() != 2 * KEY_LEN || !s.is_ascii() {
        return None;
    }
    let mut k = [0u8; KEY_LEN];
    for (i, b) in k.iter_mut().enumerate() {
        *b = u8::from_str_radix(&s[2 * i..2 * i + 2], 16).ok()?;
    }
    Some(RunKey(k))
}

/// Hand `key` to the process `cmd` will start, through a channel it inherits: the key is in
/// it before the child exists, and `--key-fd N` tells the child where to read. The channel
/// is a connected socket pair, not a FIFO-like pipe, because a socket cannot be reopened
/// through `/proc/PID/fd/N` by another process. Keep the returned fd until `cmd` has been
/// spawned, then drop it (the child holds its own copy).
pub fn pass_key(
    cmd: &mut std::process::Command,
    key: &RunKey,
) -> Result<std::os::fd::OwnedFd, KeyError> {
    use std::io::Write;
    use std::os::fd::AsRawFd;
    use std::os::unix::process::CommandExt;
    let chan_err = |fd: i32, e: &dyn std::fmt::Display| KeyError::Pipe {
        fd,
        reason: e.to_string(),
    };
    // Both ends close on exec (std's default); the child's copy of its end is made
    // inheritable in the child alone, between fork and exec.
    let (mut ours, theirs) =
        std::os::unix::net::UnixStream::pair().map_err(|e| chan_err(-1, &e))?;
    let fd = theirs.as_raw_fd();
    ours.write_all(key.as_bytes())
        .map_err(|e| chan_err(fd, &e))?;
    drop(ours);
    cmd.arg("--key-fd").arg(fd.to_string());
    // SAFETY: runs between fork and exec; fcntl(F_SETFD) is async-signal-safe and allocates
    // nothing.
    unsafe {
        cmd.pre_exec(move || {
            let borrowed = std::os::fd::BorrowedFd::borrow_raw(fd);
            nix::fcntl::fcntl(
                borrowed,
                nix::fcntl::FcntlArg::F_SETFD(nix::fcntl::FdFlag::empty()),
            )
            .map(|_| ())
            .map_err(std::io::Error::from)
        });
    }
    Ok(std::os::fd::OwnedFd::from(theirs))
}

/// This process's memory and file descriptors are out of reach of other processes of the
/// same user (`/proc/PID/fd`, `/proc/PID/mem` and core dumps become root-only), so the key
/// it holds stays private. Call first thing in a process that will hold a run key.
pub fn keep_key_private() {
    let _ = nix::sys::prctl::set_dumpable(false);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_mac_binds_key_type_and_every_byte() {
        let k = RunKey::from_bytes([7; KEY_LEN]);
        let other = RunKey::from_bytes([8; KEY_LEN]);
        let content = vec![1u8, 2, 3, 4, 5];
        let mac = k.mac("Route", &content);
        assert!(k.verify("Route", &content, &mac));
        assert!(!other.verify("Route", &content, &mac));
        assert!(!k.verify("LocalPath", &content, &mac));
        for i in 0..content.len() {
            let mut c = content.clone();
            c[i] ^= 1;
            assert!(!k.verify("Route", &c, &mac), "byte {i}");
        }
    }

    #[test]
    fn key_files_are_owner_only_and_never_overwritten() {
        let dir = std::env::temp_dir().join(format!("auv-key-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("run.key");
        let _ = std::fs::remove_file(&path);
        let k = RunKey::generate().unwrap();
        k.write_new_file(&path).unwrap();
        let mode = std::fs::metadata(&path).unwrap().permissions().mode() & 0o777;
        assert_eq!(mode, 0o600);
        assert_eq!(RunKey::from_file(&path).unwrap(), k);
        assert!(RunKey::generate().unwrap().write_new_file(&path).is_err());
        assert_eq!(RunKey::from_file(&path).unwrap(), k, "not overwritten");
        std::fs::set_permissions(&path, std::fs::Permissions::from_mode(0o640)).unwrap();
        let e = RunKey::from_file(&path).unwrap_err();
        assert!(
            matches!(e, KeyError::NotOwnerOnly { mode: 0o640, .. }),
            "{e}"
        );
        std::fs::set_permissions(&path, std::fs::Permissions::from_mode(0o600)).unwrap();
        std::fs::write(&path, "not a key\n").unwrap();
        assert!(matches!(
            RunKey::from_file(&path),
            Err(KeyError::File { .. })
        ));
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
