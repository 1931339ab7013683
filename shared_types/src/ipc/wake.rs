//! Wake-ups paid only when someone sleeps.
//!
//! An iceoryx2 notification is a datagram on a Unix socket: a `sendto` for the sender and a
//! `recvfrom` for the receiver to consume it, whether or not the receiver was blocked. In a
//! lockstep handshake the receiver is usually still polling when the sample lands (the
//! hybrid wait), so those system calls buy nothing. Each topic therefore has one shared word,
//! the number of its receivers that may be blocked ([`Sleepers`]). A receiver about to block
//! announces itself, re-checks its subscribers, blocks, and retracts; a sender notifies only
//! when the word is non-zero. Both sides put a sequentially consistent fence between their
//! write (the sample, the announcement) and their read (the word, the subscribers), so at
//! least one of them sees the other's write: either the sender notifies, or the receiver
//! finds the sample before it blocks. No wake-up is lost.
//!
//! A receiver killed while announced leaves the count raised: its topic then notifies on
//! every send (the cost of the old scheme, never a lost wake-up).
//!
//! A second word counts *lazy* receivers: recorders that take samples in batches (the
//! launcher's log of every snapshot and vehicle state). A sender wakes them only on every
//! `every`-th message ([`Sleepers::should_notify`]), so a lazy reader is woken before its
//! queue can fill but not once per message — in lockstep the launcher, woken by each
//! snapshot, competed with the emulator and path planner for the two cores.
//!
//! The word lives in a POSIX shared-memory object named after the run's file prefix and the
//! topic. Every user holds a shared `flock` on it; the last one to leave (an exclusive lock
//! succeeds) unlinks it. An opener that finds, once it holds its lock, that the name now
//! points at another object (it raced with that unlink) opens again.

use std::ffi::CString;
use std::num::NonZeroUsize;
use std::os::fd::{AsFd, OwnedFd};
use std::ptr::NonNull;
use std::sync::atomic::{AtomicU32, Ordering, fence};

use nix::fcntl::{Flock, FlockArg, OFlag};
use nix::sys::mman::{MapFlags, ProtFlags, mmap, munmap, shm_open, shm_unlink};
use nix::sys::stat::{Mode, fstat};

use super::{IpcError, RunId};

/// Bytes of the shared object: one cache line, so the word shares it with nothing else.
const OBJECT_LEN: usize = 64;

/// How a receiver wants to be woken while it blocks.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Wake {
    /// By every message (the roles: a handshake waits for each answer).
    Prompt,
    /// By every `every`-th message of the topic, at the latest (recorders).
    Lazy,
}

/// The shared counts of a topic's receivers that may be blocked: prompt and lazy.
pub struct Sleepers {
    word: NonNull<AtomicU32>,
    lock: Flock<OwnedFd>,
    name: CString,
}

// SAFETY: the pointer is to a shared mapping that lives as long as `self`; it is only used
// through an atomic.
unsafe impl Send for Sleepers {}
// SAFETY: as above; every access is atomic.
unsafe impl Sync for Sleepers {}

fn wake_err(name: &str, what: &str, e: nix::Error) -> IpcError {
    IpcError::Service {
        service: name.to_string(),
        reason: format!("wake flag: {what}: {e}"),
    }
}

impl Sleepers {
    /// The word of `topic` in `run` (created zero by the first opener).
    pub fn open(run: &RunId, topic: &str) -> Result<Sleepers, IpcError> {
        let name = format!(
            "/{}wake.{}",
            run.file_prefix(),
            topic.replace(['/', '.'], "-")
        );
        let cname = CString::new(name.clone()).map_err(|_| IpcError::Service {
            service: name.clone(),
            reason: "wake flag: NUL in the name".into(),
        })?;
        // A lost race with the last user's unlink repeats at most once per such user.
        for _ in 0..64 {
            let fd = shm_open(
                cname.as_c_str(),
                OFlag::O_RDWR | OFlag::O_CREAT | OFlag::O_CLOEXEC,
                Mode::S_IRUSR | Mode::S_IWUSR,
            )
            .map_err(|e| wake_err(&name, "shm_open", e))?;
            let lock = Flock::lock(fd, FlockArg::LockShared)
                .map_err(|(_, e)| wake_err(&name, "flock", e))?;
            if !still_named(&cname, &*lock) {
                continue;
            }
            let len = fstat(lock.as_fd())
                .map_err(|e| wake_err(&name, "fstat", e))?
                .st_size;
            if (len as usize) < OBJECT_LEN {
                // Every opener truncates to the same length: idempotent, and the kernel
                // zero-fills, so the count starts at 0 whoever comes first.
                nix::unistd::ftruncate(lock.as_fd(), OBJECT_LEN as i64)
                    .map_err(|e| wake_err(&name, "ftruncate", e))?;
            }
            // SAFETY: a fresh shared mapping of an object at least OBJECT_LEN long.
            let ptr = unsafe {
                mmap(
                    None,
                    NonZeroUsize::new(OBJECT_LEN).expect("non-zero"),
                    ProtFlags::PROT_READ | ProtFlags::PROT_WRITE,
                    MapFlags::MAP_SHARED,
                    lock.as_fd(),
                    0,
                )
            }
            .map_err(|e| wake_err(&name, "mmap", e))?;
            return Ok(Sleepers {
                word: ptr.cast(),
                lock,
                name: cname,
            });
        }
        Err(IpcError::Service {
            service: name,
            reason: "wake flag: removed under us 64 times in a row".into(),
        })
    }

    fn word(&self, kind: Wake) -> &AtomicU32 {
        let index = match kind {
            Wake::Prompt => 0,
            Wake::Lazy => 1,
        };
        // SAFETY: the mapping is live, page-aligned and OBJECT_LEN (64) bytes long, so both
        // 4-byte words lie inside it, aligned; AtomicU32 over shared memory is how every
        // side accesses them.
        unsafe { &*self.word.as_ptr().add(index) }
    }

    /// Sender side, after the sample is sent: whether a prompt receiver may be blocked.
    pub fn anyone_asleep(&self) -> bool {
        fence(Ordering::SeqCst);
        self.word(Wake::Prompt).load(Ordering::Relaxed) > 0
    }

    /// Sender side, after sending message number `seq`: whether to notify — a prompt
    /// receiver may be blocked (and `prompt` notifications are wanted on this topic), or a
    /// lazy one may be and this is an `every`-th message.
    pub fn should_notify(&self, prompt: bool, seq: u64, every: u64) -> bool {
        fence(Ordering::SeqCst);
        (prompt && self.word(Wake::Prompt).load(Ordering::Relaxed) > 0)
            || (seq.is_multiple_of(every.max(1))
                && self.word(Wake::Lazy).load(Ordering::Relaxed) > 0)
    }

    /// Receiver side, before its last look at the subscribers: "I may block".
    pub(crate) fn announce(&self, kind: Wake) {
        self.word(kind).fetch_add(1, Ordering::SeqCst);
    }

    /// Receiver side, after it woke.
    pub(crate) fn retract(&self, kind: Wake) {
        // Never below zero, even if a count was lost (a torn-down object re-created).
        let _ = self
            .word(kind)
            .fetch_update(Ordering::SeqCst, Ordering::SeqCst, |n| n.checked_sub(1));
    }

    /// Remove the words of `run` that nobody uses any more (their last user was killed before
    /// it could): every object under the run's prefix on which an exclusive lock succeeds.
    /// Returns how many were removed.
    pub fn sweep(run: &RunId) -> usize {
        Self::sweep_prefix(&run.file_prefix())
    }

    /// [`Sleepers::sweep`] of the domain whose files start with `prefix`.
    pub(crate) fn sweep_prefix(prefix: &str) -> usize {
        let start = format!("{prefix}wake.");
        Self::sweep_where(|file| file.starts_with(&start))
    }

    /// [`Sleepers::sweep`] of every word whose file name `ours` accepts.
    pub(crate) fn sweep_where(ours: impl Fn(&str) -> bool) -> usize {
        let Ok(dir) = std::fs::read_dir("/dev/shm") else {
            return 0;
        };
        let mut removed = 0;
        for entry in dir.flatten() {
            let file = entry.file_name();
            let Some(file) = file.to_str().filter(|f| ours(f)) else {
                continue;
            };
            let Ok(name) = CString::new(format!("/{file}")) else {
                continue;
            };
            let Ok(fd) = shm_open(
                name.as_c_str(),
                OFlag::O_RDWR | OFlag::O_CLOEXEC,
                Mode::empty(),
            ) else {
                continue;
            };
            if let Ok(lock) = Flock::lock(fd, FlockArg::LockExclusiveNonblock)
                && still_named(&name, &*lock)
                && shm_unlink(name.as_c_str()).is_ok()
            {
                removed += 1;
            }
        }
        removed
    }

    /// How many prompt receivers are announced now (tests and diagnostics).
    pub fn count(&self) -> u32 {
        self.word(Wake::Prompt).load(Ordering::SeqCst)
    }
}

/// Whether `name` still refers to the object `fd` holds open.
fn still_named(name: &CString, fd: &impl AsFd) -> bool {
    let Ok(ours) = fstat(fd.as_fd()) else {
        return false;
    };
    let Ok(again) = shm_open(
        name.as_c_str(),
        OFlag::O_RDONLY | OFlag::O_CLOEXEC,
        Mode::empty(),
    ) else {
        return false;
    };
    match fstat(again.as_fd()) {
        Ok(now) => now.st_ino == ours.st_ino && now.st_dev == ours.st_dev,
        Err(_) => false,
    }
}

impl Drop for Sleepers {
    fn drop(&mut self) {
        // SAFETY: the mapping made in `open`, unmapped once.
        let _ = unsafe { munmap(self.word.cast(), OBJECT_LEN) };
        // The last user (no other shared lock) removes the object; others just leave. The
        // name is checked again: after an unlink by another last user, it may already name
        // a new object that a newcomer uses.
        if self.lock.relock(FlockArg::LockExclusiveNonblock).is_ok()
            && still_named(&self.name, &*self.lock)
        {
            let _ = shm_unlink(self.name.as_c_str());
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run(tag: &str) -> RunId {
        RunId::new(&format!("wake-{tag}-{}", std::process::id())).unwrap()
    }

    fn exists(r: &RunId, topic: &str) -> bool {
        std::path::Path::new(&format!("/dev/shm/{}wake.{topic}", r.file_prefix())).exists()
    }

    #[test]
    fn two_openers_share_one_count() {
        let r = run("share");
        let a = Sleepers::open(&r, "route").unwrap();
        let b = Sleepers::open(&r, "route").unwrap();
        assert!(!a.anyone_asleep());
        b.announce(Wake::Prompt);
        assert!(a.anyone_asleep());
        assert_eq!(a.count(), 1);
        b.retract(Wake::Prompt);
        assert!(!a.anyone_asleep());
        // Another topic is another word.
        let c = Sleepers::open(&r, "local_path").unwrap();
        a.announce(Wake::Prompt);
        assert_eq!(c.count(), 0);
        a.retract(Wake::Prompt);
    }

    #[test]
    fn the_last_user_removes_the_object_and_a_new_one_starts_at_zero() {
        let r = run("last");
        let a = Sleepers::open(&r, "path_ack").unwrap();
        let b = Sleepers::open(&r, "path_ack").unwrap();
        a.announce(Wake::Prompt);
        drop(a);
        assert!(exists(&r, "path_ack"), "b still uses it");
        assert_eq!(b.count(), 1);
        drop(b);
        assert!(!exists(&r, "path_ack"));
        let c = Sleepers::open(&r, "path_ack").unwrap();
        assert_eq!(c.count(), 0);
    }

    #[test]
    fn a_sweep_removes_the_words_nobody_holds_and_keeps_the_others() {
        let r = run("sweep");
        let held = Sleepers::open(&r, "route").unwrap();
        // An orphan: created, then its holder gone without removing it (as after SIGKILL).
        let orphan = CString::new(format!("/{}wake.path_ack", r.file_prefix())).unwrap();
        drop(
            shm_open(
                orphan.as_c_str(),
                OFlag::O_RDWR | OFlag::O_CREAT,
                Mode::S_IRUSR | Mode::S_IWUSR,
            )
            .unwrap(),
        );
        assert!(exists(&r, "path_ack"));
        assert_eq!(Sleepers::sweep(&r), 1);
        assert!(!exists(&r, "path_ack"));
        assert!(exists(&r, "route"), "in use: kept");
        assert_eq!(held.count(), 0);
        // Another run's words are not touched.
        let other = run("sweep-other");
        let _o = Sleepers::open(&other, "route").unwrap();
        drop(held);
        assert_eq!(Sleepers::sweep(&r), 0);
        assert!(exists(&other, "route"));
    }

    #[test]
    fn a_lazy_receiver_is_notified_on_every_nth_message_only() {
        let r = run("lazy");
        let a = Sleepers::open(&r, "obstacle_snapshot").unwrap();
        let b = Sleepers::open(&r, "obstacle_snapshot").unwrap();
        assert!(
            !(1..=64).any(|seq| a.should_notify(true, seq, 16)),
            "nobody asleep"
        );
        b.announce(Wake::Lazy);
        let woken: Vec<u64> = (1..=64)
            .filter(|&seq| a.should_notify(true, seq, 16))
            .collect();
        assert_eq!(woken, [16, 32, 48, 64]);
        assert_eq!(a.count(), 0, "a lazy sleeper is not a prompt one");
        b.announce(Wake::Prompt);
        assert!((1..=64).all(|seq| a.should_notify(true, seq, 16)));
        // A topic that never notifies prompt receivers still wakes the lazy ones.
        assert_eq!(
            (1..=64).filter(|&s| a.should_notify(false, s, 16)).count(),
            4
        );
        b.retract(Wake::Lazy);
        assert!(!(1..=64).any(|seq| a.should_notify(false, seq, 16)));
    }

    #[test]
    fn retract_never_goes_below_zero() {
        let r = run("zero");
        let a = Sleepers::open(&r, "heartbeat/x").unwrap();
        a.retract(Wake::Prompt);
        assert_eq!(a.count(), 0);
        a.announce(Wake::Prompt);
        a.announce(Wake::Prompt);
        a.retract(Wake::Prompt);
        assert_eq!(a.count(), 1);
    }
}
