//! [`DisplayMailbox`]: a one-slot mailbox in front of a slow [`CardDisplay`],
//! so capture never waits for the panel.
//!
//! An e-ink refresh takes seconds. The mailbox owns the display on its own
//! thread; [`DisplayMailbox::post`] puts a screen in the single slot and
//! returns at once, replacing a screen that is still waiting (only the
//! newest screen matters on a panel). The thread shows one screen at a
//! time and records the outcome in a [`MailboxStatus`] that the firmware
//! polls; a failure does not stop the thread, so the next posted screen is
//! tried again (the drivers resynchronise at the start of every screen).
//!
//! Dropping the mailbox lets the screen being shown finish, drops a screen
//! still waiting, and joins the thread.

use std::sync::{Arc, Condvar, Mutex, MutexGuard, PoisonError};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use crate::display::{CardDisplay, Screen, Size};
use crate::error::{Error, ErrorKind};

/// The last failure of the display behind a mailbox.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct MailboxError {
    /// The error's kind.
    pub kind: ErrorKind,
    /// The error, in words.
    pub message: String,
}

/// What the display thread has done so far.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct MailboxStatus {
    /// Screens shown without error.
    pub shown: u64,
    /// Screens whose show failed.
    pub failed: u64,
    /// Screens replaced in the slot before they were shown.
    pub replaced: u64,
    /// A screen is waiting in the slot.
    pub pending: bool,
    /// The thread is showing a screen now.
    pub busy: bool,
    /// The last failure, kept until the next success; `None` after a
    /// success.
    pub last_error: Option<MailboxError>,
}

#[derive(Default)]
struct State {
    slot: Option<Screen>,
    status: MailboxStatus,
    stop: bool,
}

struct Shared {
    state: Mutex<State>,
    /// Signals the thread (a screen or stop) and waiters (an outcome).
    changed: Condvar,
}

impl Shared {
    fn lock(&self) -> MutexGuard<'_, State> {
        // A panic in the display thread cannot leave State half-updated
        // (every update is a few field writes), so a poisoned lock is used.
        self.state.lock().unwrap_or_else(PoisonError::into_inner)
    }
}

/// A display served by its own thread through a one-slot mailbox.
pub struct DisplayMailbox {
    shared: Arc<Shared>,
    size: Size,
    thread: Option<JoinHandle<()>>,
}

impl core::fmt::Debug for DisplayMailbox {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("DisplayMailbox")
            .field("size", &self.size)
            .field("status", &self.status())
            .finish()
    }
}

impl DisplayMailbox {
    /// Moves `display` onto a new thread named `display` and returns the
    /// mailbox in front of it. Fails only if the thread cannot be started.
    pub fn spawn<D>(mut display: D) -> std::io::Result<Self>
    where
        D: CardDisplay + Send + 'static,
    {
        let size = display.size();
        let shared = Arc::new(Shared {
            state: Mutex::new(State::default()),
            changed: Condvar::new(),
        });
        let worker = Arc::clone(&shared);
        let thread = std::thread::Builder::new()
            .name("display".into())
            .spawn(move || serve(&mut display, &worker))?;
        Ok(Self {
            shared,
            size,
            thread: Some(thread),
        })
    }

    /// The display's size.
    pub fn size(&self) -> Size {
        self.size
    }

    /// Puts `screen` in the slot, replacing a screen not shown yet, and
    /// returns at once.
    pub fn post(&self, screen: Screen) {
        let old = {
            let mut st = self.shared.lock();
            let old = st.slot.replace(screen);
            if old.is_some() {
                st.status.replaced += 1;
            }
            st.status.pending = true;
            old
        };
        self.shared.changed.notify_all();
        // The replaced screen is freed outside the lock.
        drop(old);
    }

    /// Screens whose show failed so far (cheaper than [`Self::status`]: no
    /// clone, for polling every frame).
    pub fn failures(&self) -> u64 {
        self.shared.lock().status.failed
    }

    /// A snapshot of what the thread has done.
    pub fn status(&self) -> MailboxStatus {
        self.shared.lock().status.clone()
    }

    /// Waits until nothing is pending or being shown, at most `timeout`;
    /// returns whether that happened (for tests and orderly shutdown).
    pub fn wait_idle(&self, timeout: Duration) -> bool {
        let deadline = Instant::now() + timeout;
        let mut st = self.shared.lock();
        loop {
            if !st.status.pending && !st.status.busy {
                return true;
            }
            let now = Instant::now();
            if now >= deadline {
                return false;
            }
            st = self
                .shared
                .changed
                .wait_timeout(st, deadline - now)
                .unwrap_or_else(PoisonError::into_inner)
                .0;
        }
    }
}

impl Drop for DisplayMailbox {
    fn drop(&mut self) {
        self.shared.lock().stop = true;
        self.shared.changed.notify_all();
        if let Some(t) = self.thread.take() {
            // A panicking display thread has nothing left to report.
            let _ = t.join();
        }
    }
}

fn serve<D: CardDisplay>(display: &mut D, shared: &Shared) {
    loop {
        let screen = {
            let mut st = shared.lock();
            loop {
                if st.stop {
                    st.slot = None;
                    st.status.pending = false;
                    drop(st);
                    shared.changed.notify_all();
                    return;
                }
                if let Some(s) = st.slot.take() {
                    st.status.pending = false;
                    st.status.busy = true;
                    break s;
                }
                st = shared
                    .changed
                    .wait(st)
                    .unwrap_or_else(PoisonError::into_inner);
            }
        };
        let outcome = display.show(&screen).map_err(|e| MailboxError {
            kind: e.kind(),
            message: e.to_string(),
        });
        drop(screen);
        {
            let mut st = shared.lock();
            st.status.busy = false;
            match outcome {
                Ok(()) => {
                    st.status.shown += 1;
                    st.status.last_error = None;
                }
                Err(e) => {
                    st.status.failed += 1;
                    st.status.last_error = Some(e);
                }
            }
        }
        shared.changed.notify_all();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::display::{Cmd, Gray, VectorList};
    use crate::error::ErrorType;
    use std::sync::mpsc;

    #[derive(Debug)]
    struct FakeError(ErrorKind);

    impl core::fmt::Display for FakeError {
        fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
            write!(f, "fake panel: {}", self.0)
        }
    }

    impl std::error::Error for FakeError {}

    impl Error for FakeError {
        fn kind(&self) -> ErrorKind {
            self.0
        }
    }

    /// A display that blocks in `show` until the test lets it go, reports
    /// what it was asked to show, and fails screens with no commands.
    struct SlowDisplay {
        started: mpsc::Sender<usize>,
        go: mpsc::Receiver<()>,
    }

    impl ErrorType for SlowDisplay {
        type Error = FakeError;
    }

    impl CardDisplay for SlowDisplay {
        fn size(&self) -> Size {
            Size {
                width: 8,
                height: 4,
            }
        }

        fn show(&mut self, screen: &Screen) -> Result<(), FakeError> {
            let n = match screen {
                Screen::Vector(l) => l.cmds.len(),
                Screen::Raster(_) => usize::MAX,
            };
            self.started.send(n).unwrap();
            // A test that dropped `go` lets every later show through.
            let _ = self.go.recv();
            if n == 0 {
                Err(FakeError(ErrorKind::Timeout))
            } else {
                Ok(())
            }
        }
    }

    fn screen(n: usize) -> Screen {
        let mut l = VectorList::new();
        for _ in 0..n {
            l.push(Cmd::Clear(Gray::WHITE));
        }
        Screen::Vector(l)
    }

    const LONG: Duration = Duration::from_secs(10);

    #[test]
    fn post_returns_at_once_and_keeps_only_the_newest() {
        let (started_tx, started) = mpsc::channel();
        let (go, go_rx) = mpsc::channel();
        let mb = DisplayMailbox::spawn(SlowDisplay {
            started: started_tx,
            go: go_rx,
        })
        .unwrap();
        assert_eq!(mb.size().width, 8);
        mb.post(screen(1));
        // The thread is now inside show(1), blocked.
        assert_eq!(started.recv_timeout(LONG).unwrap(), 1);
        let t = Instant::now();
        mb.post(screen(2));
        mb.post(screen(3));
        mb.post(screen(4));
        assert!(t.elapsed() < Duration::from_secs(1), "post never waits");
        let st = mb.status();
        assert!(st.busy && st.pending);
        assert_eq!(st.replaced, 2);
        go.send(()).unwrap();
        // Screens 2 and 3 were replaced; 4 is shown next.
        assert_eq!(started.recv_timeout(LONG).unwrap(), 4);
        go.send(()).unwrap();
        assert!(mb.wait_idle(LONG));
        let st = mb.status();
        assert_eq!((st.shown, st.failed, st.replaced), (2, 0, 2));
        assert!(!st.busy && !st.pending && st.last_error.is_none());
    }

    #[test]
    fn errors_are_reported_and_the_next_screen_is_tried() {
        let (started_tx, started) = mpsc::channel();
        let (go, go_rx) = mpsc::channel();
        let mb = DisplayMailbox::spawn(SlowDisplay {
            started: started_tx,
            go: go_rx,
        })
        .unwrap();
        mb.post(screen(0));
        assert_eq!(started.recv_timeout(LONG).unwrap(), 0);
        go.send(()).unwrap();
        assert!(mb.wait_idle(LONG));
        let st = mb.status();
        assert_eq!(st.failed, 1);
        let e = st.last_error.unwrap();
        assert_eq!(e.kind, ErrorKind::Timeout);
        assert!(e.message.contains("fake panel"));
        mb.post(screen(1));
        assert_eq!(started.recv_timeout(LONG).unwrap(), 1);
        go.send(()).unwrap();
        assert!(mb.wait_idle(LONG));
        let st = mb.status();
        assert_eq!((st.shown, st.failed), (1, 1));
        assert!(st.last_error.is_none());
    }

    #[test]
    fn drop_finishes_the_current_screen_and_joins() {
        let (started_tx, started) = mpsc::channel();
        let (go, go_rx) = mpsc::channel();
        let mb = DisplayMailbox::spawn(SlowDisplay {
            started: started_tx,
            go: go_rx,
        })
        .unwrap();
        mb.post(screen(1));
        assert_eq!(started.recv_timeout(LONG).unwrap(), 1);
        mb.post(screen(2));
        go.send(()).unwrap();
        // Later shows return at once (their `go` is gone), so the join in
        // drop cannot hang whichever way the race below goes.
        drop(go);
        drop(mb);
        // The thread has ended: its sender is gone. Screen 2 was shown only
        // if the thread took it before it saw the stop.
        let rest: Vec<usize> = started.iter().collect();
        assert!(rest.is_empty() || rest == [2], "{rest:?}");
    }
}
