//! [`PrinterEmulator`]: a simulated ESC/POS thermal printer on a
//! pseudo-terminal, so the real
//! [`EscPosPrinter`](kinogram_hal::linux::escpos::EscPosPrinter) runs against
//! it.
//!
//! [`PrinterEmulator::start`] opens a pty pair, decodes the byte stream
//! read from the master side on its own thread, and hands back the slave
//! side for the driver. It understands what the driver sends (see
//! `kinogram_hal::linux::escpos` for the byte layout and its sources):
//!
//! - `ESC @` initialise: ends a print still open (a printer without cutter);
//! - `ESC a n` justification, `ESC d n` feed, `LF`: counted;
//! - `GS v 0 m xL xH yL yH d…`: rows appended to the open print (a change
//!   of row width starts a new print);
//! - `GS V m` / `GS V m n` (`m` = 65 or 66 take `n`): cut, which ends the
//!   print: its rows become a [`PrintRaster`] (`xL + 256·xH` bytes, so
//!   `8·` that many dots, wide) and `print-NNN.png` (black 0, paper 255);
//! - `DLE EOT n`: answered at once with one status byte (`n = 4`: `0x12`,
//!   or `0x72` when out of paper; other `n`: `0x12`), unless status is
//!   switched off;
//! - anything else is counted as ignored.
//!
//! With paper out the printer takes the data but prints nothing.

use std::path::{Path, PathBuf};
use std::sync::{Arc, Condvar, Mutex, MutexGuard, PoisonError};
use std::thread::JoinHandle;

use crate::watch::wait_until;
use std::time::{Duration, Instant};

use kinogram_hal::linux::Transport;
use kinogram_hal::{ErrorKind, PrintRaster};
use serialport::TTYPort;

use crate::display::{ensure_dir, write_grey_png};
use crate::SimError;

const POLL: Duration = Duration::from_millis(10);

/// Counters of the emulated printer.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct PrinterStats {
    /// Bytes received.
    pub bytes: u64,
    /// `GS v 0` bands received.
    pub bands: u64,
    /// `ESC d` / `LF` feeds.
    pub feeds: u64,
    /// Cuts.
    pub cuts: u64,
    /// `DLE EOT` requests.
    pub status_requests: u64,
    /// Bytes that were no command it knows.
    pub ignored: u64,
    /// Prints lost to a missing paper roll.
    pub lost: u64,
}

struct Job {
    stride: usize,
    rows: Vec<u8>,
}

struct State {
    stats: PrinterStats,
    paper_out: bool,
    status: bool,
    prints: Vec<PrintRaster>,
    stop: bool,
    error: Option<SimError>,
    last_rx: Instant,
}

struct Shared {
    state: Mutex<State>,
    changed: Condvar,
    dir: PathBuf,
}

impl Shared {
    fn lock(&self) -> MutexGuard<'_, State> {
        self.state.lock().unwrap_or_else(PoisonError::into_inner)
    }
}

/// The simulated printer. Dropping it stops the thread and closes the pty
/// master.
pub struct PrinterEmulator {
    shared: Arc<Shared>,
    thread: Option<JoinHandle<()>>,
}

impl std::fmt::Debug for PrinterEmulator {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PrinterEmulator")
            .field("stats", &self.stats())
            .finish_non_exhaustive()
    }
}

impl PrinterEmulator {
    /// Opens a pty pair and starts the printer on the master side; returns
    /// it with the slave side for the driver. PNGs go to `dir` (created now).
    pub fn start(dir: &Path) -> Result<(PrinterEmulator, TTYPort), SimError> {
        ensure_dir(dir)?;
        let (master, slave) = TTYPort::pair().map_err(|e| {
            SimError::new(
                "pseudo-terminal",
                ErrorKind::Other,
                format!("cannot open: {e}"),
            )
        })?;
        let shared = Arc::new(Shared {
            state: Mutex::new(State {
                stats: PrinterStats::default(),
                paper_out: false,
                status: true,
                prints: Vec::new(),
                stop: false,
                error: None,
                last_rx: Instant::now(),
            }),
            changed: Condvar::new(),
            dir: dir.to_path_buf(),
        });
        let worker = Arc::clone(&shared);
        let thread = std::thread::Builder::new()
            .name("printer-emulator".into())
            .spawn(move || run(master, &worker))
            .map_err(|e| SimError::io("printer emulator thread", &e))?;
        Ok((
            PrinterEmulator {
                shared,
                thread: Some(thread),
            },
            slave,
        ))
    }

    /// Takes the paper roll out (`true`) or puts it back.
    pub fn set_paper_out(&self, out: bool) {
        self.shared.lock().paper_out = out;
    }

    /// Whether `DLE EOT` is answered (a printer without status says nothing).
    pub fn set_status(&self, answers: bool) {
        self.shared.lock().status = answers;
    }

    /// The counters.
    pub fn stats(&self) -> PrinterStats {
        self.shared.lock().stats
    }

    /// How many prints came out.
    pub fn prints(&self) -> usize {
        self.shared.lock().prints.len()
    }

    /// Print `n` (1-based).
    pub fn print(&self, n: usize) -> Option<PrintRaster> {
        let st = self.shared.lock();
        n.checked_sub(1).and_then(|i| st.prints.get(i).cloned())
    }

    /// The file print `n` (1-based) is written to.
    pub fn path_of(&self, n: usize) -> PathBuf {
        self.shared.dir.join(format!("print-{n:03}.png"))
    }

    /// The last PNG write error, if any.
    pub fn take_error(&self) -> Option<SimError> {
        self.shared.lock().error.take()
    }

    /// Waits until `n` prints came out, at most `timeout`.
    pub fn wait_prints(&self, n: usize, timeout: Duration) -> bool {
        let sh = &self.shared;
        wait_until(&sh.state, &sh.changed, timeout, |st, _| {
            st.prints.len() >= n
        })
    }

    /// Waits until no byte has arrived for `quiet`, at most `timeout`.
    pub fn wait_quiet(&self, quiet: Duration, timeout: Duration) -> bool {
        let sh = &self.shared;
        wait_until(&sh.state, &sh.changed, timeout, |st, now| {
            now.duration_since(st.last_rx) >= quiet
        })
    }
}

impl Drop for PrinterEmulator {
    fn drop(&mut self) {
        self.shared.lock().stop = true;
        if let Some(t) = self.thread.take() {
            // A panicked emulator thread has nothing more to say.
            let _ = t.join();
        }
    }
}

/// One decoded step of the stream.
enum Step {
    /// Not enough bytes yet.
    More,
    /// `n` bytes taken.
    Took(usize),
}

fn run(mut master: TTYPort, shared: &Shared) {
    let mut buf: Vec<u8> = Vec::with_capacity(1 << 16);
    let mut rx = [0u8; 4096];
    let mut job: Option<Job> = None;
    loop {
        if shared.lock().stop {
            return;
        }
        let n = match master.read_timeout(&mut rx, POLL) {
            Ok(n) => n,
            Err(_) => {
                std::thread::sleep(POLL);
                0
            }
        };
        if n > 0 {
            let mut st = shared.lock();
            st.stats.bytes += n as u64;
            st.last_rx = Instant::now();
            buf.extend_from_slice(&rx[..n]);
        }
        let mut at = 0;
        while at < buf.len() {
            match step(&buf[at..], shared, &mut job, &mut master) {
                Step::More => break,
                Step::Took(k) => at += k,
            }
        }
        buf.drain(..at);
        shared.changed.notify_all();
    }
}

fn finish(job: &mut Option<Job>, shared: &Shared) {
    let Some(j) = job.take() else { return };
    if j.rows.is_empty() || j.stride == 0 {
        return;
    }
    let mut st = shared.lock();
    if st.paper_out {
        st.stats.lost += 1;
        return;
    }
    let width = u32::try_from(j.stride * 8).unwrap_or(u32::MAX);
    let height = u32::try_from(j.rows.len() / j.stride).unwrap_or(u32::MAX);
    let mut r = PrintRaster::new(width, height);
    for y in 0..height {
        for x in 0..width {
            let i = y as usize * j.stride + x as usize / 8;
            if j.rows[i] & (0x80 >> (x % 8)) != 0 {
                r.set(x, y, true);
            }
        }
    }
    let n = st.prints.len() + 1;
    let path = shared.dir.join(format!("print-{n:03}.png"));
    let pixels: Vec<u8> = (0..height)
        .flat_map(|y| (0..width).map(move |x| (x, y)))
        .map(|(x, y)| if r.get(x, y) { 0 } else { 255 })
        .collect();
    if let Err(e) = write_grey_png(&path, &pixels, width, height) {
        st.error = Some(e);
    }
    st.prints.push(r);
}

fn step(b: &[u8], shared: &Shared, job: &mut Option<Job>, master: &mut TTYPort) -> Step {
    let need = |n: usize| {
        if b.len() < n {
            Step::More
        } else {
            Step::Took(n)
        }
    };
    match b {
        [0x1B] | [0x1D] | [0x10] | [0x1D, 0x76] | [0x1D, 0x56] => Step::More,
        [0x1B, 0x40, ..] => {
            finish(job, shared);
            Step::Took(2)
        }
        [0x1B, 0x61, ..] => need(3),
        [0x1B, 0x64, ..] => {
            let s = need(3);
            if matches!(s, Step::Took(_)) {
                shared.lock().stats.feeds += 1;
            }
            s
        }
        [0x0A, ..] => {
            shared.lock().stats.feeds += 1;
            Step::Took(1)
        }
        [0x1D, 0x76, 0x30, ..] => {
            if b.len() < 8 {
                return Step::More;
            }
            let stride = usize::from(u16::from_le_bytes([b[4], b[5]]));
            let rows = usize::from(u16::from_le_bytes([b[6], b[7]]));
            let k = stride * rows;
            if b.len() < 8 + k {
                return Step::More;
            }
            if job.as_ref().is_some_and(|j| j.stride != stride) {
                finish(job, shared);
            }
            let j = job.get_or_insert_with(|| Job {
                stride,
                rows: Vec::new(),
            });
            j.rows.extend_from_slice(&b[8..8 + k]);
            shared.lock().stats.bands += 1;
            Step::Took(8 + k)
        }
        [0x1D, 0x56, m, ..] => {
            let len = if *m == 65 || *m == 66 { 4 } else { 3 };
            if b.len() < len {
                return Step::More;
            }
            shared.lock().stats.cuts += 1;
            finish(job, shared);
            Step::Took(len)
        }
        [0x10, 0x04, ..] => {
            if b.len() < 3 {
                return Step::More;
            }
            let answer = {
                let mut st = shared.lock();
                st.stats.status_requests += 1;
                let paper = if b[2] == 4 && st.paper_out { 0x60 } else { 0 };
                st.status.then_some(0x12 | paper)
            };
            if let Some(a) = answer {
                // A write error means the driver is gone; reads notice.
                let _ = master.write_all(&[a]);
            }
            Step::Took(3)
        }
        _ => {
            shared.lock().stats.ignored += 1;
            Step::Took(1)
        }
    }
}
