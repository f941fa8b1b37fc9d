//! The byte transport of the serial drivers (feature `serial`).

use std::io;
use std::time::Duration;

use serialport::{SerialPort, TTYPort};

use crate::ErrorKind;

/// Linux `EIO`: what a pseudo-terminal's reads and writes fail with once the
/// other side is closed (and a USB-serial adapter's once it is unplugged).
const EIO: i32 = 5;

/// A byte link to a device: writes everything, reads with a deadline.
pub trait Transport {
    /// Writes all of `bytes` (and pushes them out of any user-space buffer).
    fn write_all(&mut self, bytes: &[u8]) -> io::Result<()>;

    /// Reads what is available into `buf`, waiting at most `timeout` for the
    /// first byte. `Ok(0)` means the time passed with nothing to read; a
    /// closed link is an error (`UnexpectedEof`, `BrokenPipe` or `EIO`).
    fn read_timeout(&mut self, buf: &mut [u8], timeout: Duration) -> io::Result<usize>;

    /// Drops bytes received but not read yet (a late answer to an earlier
    /// request). The default does nothing.
    fn discard_input(&mut self) -> io::Result<()> {
        Ok(())
    }
}

impl<T: Transport + ?Sized> Transport for &mut T {
    fn write_all(&mut self, bytes: &[u8]) -> io::Result<()> {
        T::write_all(self, bytes)
    }

    fn read_timeout(&mut self, buf: &mut [u8], timeout: Duration) -> io::Result<usize> {
        T::read_timeout(self, buf, timeout)
    }

    fn discard_input(&mut self) -> io::Result<()> {
        T::discard_input(self)
    }
}

impl<T: Transport + ?Sized> Transport for Box<T> {
    fn write_all(&mut self, bytes: &[u8]) -> io::Result<()> {
        T::write_all(self, bytes)
    }

    fn read_timeout(&mut self, buf: &mut [u8], timeout: Duration) -> io::Result<usize> {
        T::read_timeout(self, buf, timeout)
    }

    fn discard_input(&mut self) -> io::Result<()> {
        T::discard_input(self)
    }
}

/// The smallest timeout handed to the serial port: `serialport` polls with
/// it, and a zero poll would turn "nothing yet" into a busy loop.
const MIN_POLL: Duration = Duration::from_millis(1);

/// How long one write may wait for room in the port's output buffer (the
/// port's single timeout is also set by every `read_timeout`).
const WRITE_TIMEOUT: Duration = Duration::from_secs(2);

fn serial_write_all<P: SerialPort + ?Sized>(port: &mut P, bytes: &[u8]) -> io::Result<()> {
    port.set_timeout(WRITE_TIMEOUT)?;
    io::Write::write_all(port, bytes)?;
    io::Write::flush(port)
}

fn serial_read_timeout<P: SerialPort + ?Sized>(
    port: &mut P,
    buf: &mut [u8],
    timeout: Duration,
) -> io::Result<usize> {
    port.set_timeout(timeout.max(MIN_POLL))?;
    match io::Read::read(port, buf) {
        Ok(0) if !buf.is_empty() => Err(io::Error::new(
            io::ErrorKind::UnexpectedEof,
            "serial link closed",
        )),
        Ok(n) => Ok(n),
        Err(e) if e.kind() == io::ErrorKind::TimedOut => Ok(0),
        Err(e) => Err(e),
    }
}

impl Transport for TTYPort {
    fn write_all(&mut self, bytes: &[u8]) -> io::Result<()> {
        serial_write_all(self, bytes)
    }

    fn read_timeout(&mut self, buf: &mut [u8], timeout: Duration) -> io::Result<usize> {
        serial_read_timeout(self, buf, timeout)
    }

    fn discard_input(&mut self) -> io::Result<()> {
        SerialPort::clear(self, serialport::ClearBuffer::Input).map_err(io::Error::from)
    }
}

impl Transport for dyn SerialPort {
    fn write_all(&mut self, bytes: &[u8]) -> io::Result<()> {
        serial_write_all(self, bytes)
    }

    fn read_timeout(&mut self, buf: &mut [u8], timeout: Duration) -> io::Result<usize> {
        serial_read_timeout(self, buf, timeout)
    }

    fn discard_input(&mut self) -> io::Result<()> {
        self.clear(serialport::ClearBuffer::Input)
            .map_err(io::Error::from)
    }
}

/// The hal kind of an I/O error on a device link: a closed or vanished link
/// is `Disconnected`, a missed deadline `Timeout`, anything else `Other`.
pub(crate) fn io_kind(err: &io::Error) -> ErrorKind {
    match err.kind() {
        io::ErrorKind::TimedOut | io::ErrorKind::WouldBlock => ErrorKind::Timeout,
        io::ErrorKind::BrokenPipe
        | io::ErrorKind::NotConnected
        | io::ErrorKind::ConnectionReset
        | io::ErrorKind::ConnectionAborted
        | io::ErrorKind::UnexpectedEof
        | io::ErrorKind::NotFound => ErrorKind::Disconnected,
        _ if err.raw_os_error() == Some(EIO) => ErrorKind::Disconnected,
        // serialport reports a failed poll (the other side went away) as a
        // plain `Other` error carrying EIO's text.
        _ if err.to_string().contains("I/O error") => ErrorKind::Disconnected,
        _ => ErrorKind::Other,
    }
}

/// An in-memory [`Transport`] for unit tests: records what is written and
/// answers each write with the next scripted reply.
#[cfg(test)]
pub(crate) mod mock {
    use std::collections::VecDeque;
    use std::io;
    use std::time::Duration;

    use super::Transport;

    /// What the mock does after one write.
    #[derive(Debug, Clone)]
    pub enum Reply {
        /// Queue these bytes for reading.
        Bytes(Vec<u8>),
        /// Queue nothing (the device stays silent).
        Silent,
        /// Fail the write as a closed link does.
        Closed,
    }

    /// Records writes; replies from a script, then with `default`.
    #[derive(Debug)]
    pub struct MockPort {
        pub written: Vec<u8>,
        pub writes: usize,
        pub script: VecDeque<Reply>,
        pub default: Reply,
        pub input: VecDeque<u8>,
    }

    impl MockPort {
        pub fn answering(default: Reply) -> Self {
            Self {
                written: Vec::new(),
                writes: 0,
                script: VecDeque::new(),
                default,
                input: VecDeque::new(),
            }
        }
    }

    impl Transport for MockPort {
        fn write_all(&mut self, bytes: &[u8]) -> io::Result<()> {
            let reply = self.script.pop_front().unwrap_or(self.default.clone());
            match reply {
                Reply::Closed => return Err(io::Error::from(io::ErrorKind::BrokenPipe)),
                Reply::Bytes(b) => self.input.extend(b),
                Reply::Silent => {}
            }
            self.written.extend_from_slice(bytes);
            self.writes += 1;
            Ok(())
        }

        fn read_timeout(&mut self, buf: &mut [u8], _timeout: Duration) -> io::Result<usize> {
            let mut n = 0;
            while n < buf.len() {
                match self.input.pop_front() {
                    Some(b) => {
                        buf[n] = b;
                        n += 1;
                    }
                    None => break,
                }
            }
            Ok(n)
        }

        fn discard_input(&mut self) -> io::Result<()> {
            self.input.clear();
            Ok(())
        }
    }
}
