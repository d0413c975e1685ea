//! SocketCAN transport (feature `socketcan`, Linux): a [`CanBus`] on a raw
//! CAN socket from the `socketcan` crate, non-blocking, with kernel
//! receive filters and kernel receive timestamps.
//!
//! Timestamps are the kernel's `SO_TIMESTAMPNS` stamps (CLOCK_REALTIME),
//! returned as an [`Instant`] counted from an epoch the caller chooses
//! ([`SocketCanBus::with_epoch`], default the Unix epoch), so that they can
//! be compared with the caller's own `now`.
//!
//! Remote, error and extended-id frames are not part of the CANopen subset:
//! they are dropped and counted ([`SocketCanBus::dropped`]).

use crate::bus::{BusError, CanBus};
use crate::frame::CanFrame;
use crate::time::Instant;
use ::socketcan::{CanFilter, CanSocket, EmbeddedFrame, Id, Socket, SocketOptions, StandardId};
use std::io;
use std::time::{SystemTime, UNIX_EPOCH};
use std::vec::Vec;

/// Most non-data frames one `try_recv` skips before returning `Ok(None)`,
/// so a flood of error frames cannot make a call unbounded.
const MAX_SKIP: usize = 32;

/// A kernel acceptance filter: a frame passes if `id & mask == self.id & mask`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Filter {
    /// Identifier bits to match.
    pub id: u16,
    /// Which bits must match (0x7FF = exact id).
    pub mask: u16,
}

impl Filter {
    /// Exactly one identifier.
    pub const fn exact(id: u16) -> Filter {
        Filter { id, mask: 0x7FF }
    }

    /// Every function code of one node (id bits 6..0 = node).
    pub const fn node(node: u8) -> Filter {
        Filter {
            id: node as u16 & 0x7F,
            mask: 0x07F,
        }
    }
}

/// A [`CanBus`] on a SocketCAN interface.
#[derive(Debug)]
pub struct SocketCanBus {
    socket: CanSocket,
    epoch: SystemTime,
    dropped: u64,
    error_frames: u64,
}

/// Error frame class (can_id bits, linux/can/error.h): controller
/// problems, details in data byte 1.
pub const CAN_ERR_CRTL: u32 = 0x0004;
/// Error frame class: bus-off.
pub const CAN_ERR_BUSOFF: u32 = 0x0040;
/// Error frame class: the controller restarted.
pub const CAN_ERR_RESTARTED: u32 = 0x0100;
/// Controller problem (data byte 1): receive error-passive.
pub const CAN_ERR_CRTL_RX_PASSIVE: u8 = 0x10;
/// Controller problem (data byte 1): transmit error-passive.
pub const CAN_ERR_CRTL_TX_PASSIVE: u8 = 0x20;

/// What an error frame of class `bits` with `data` means for the bus:
/// bus-off and error-passive are errors, the rest (warnings, back to
/// error-active, a restart) is counted only.
pub fn classify_error_frame(bits: u32, data: &[u8]) -> Option<BusError> {
    let controller = data.get(1).copied().unwrap_or(0);
    if bits & CAN_ERR_BUSOFF != 0 {
        Some(BusError::BusOff)
    } else if bits & CAN_ERR_CRTL != 0
        && controller & (CAN_ERR_CRTL_RX_PASSIVE | CAN_ERR_CRTL_TX_PASSIVE) != 0
    {
        Some(BusError::ErrorPassive)
    } else {
        None
    }
}

/// Linux errno: no buffer space (the interface's transmit queue is full).
const ENOBUFS: i32 = 105;
/// Linux errno: network is down.
const ENETDOWN: i32 = 100;
/// Linux errno: invalid argument.
const EINVAL: i32 = 22;

fn bus_error(e: &io::Error) -> BusError {
    match (e.kind(), e.raw_os_error()) {
        (io::ErrorKind::WouldBlock, _) | (_, Some(ENOBUFS)) => BusError::Full,
        (_, Some(ENETDOWN)) => BusError::Down,
        (_, Some(errno)) => BusError::Io(errno),
        (_, None) => BusError::Io(0),
    }
}

impl SocketCanBus {
    /// Open `ifname` (e.g. `"can0"`, `"vcan0"`) in non-blocking mode with
    /// receive timestamps; `filters` empty accepts every frame.
    ///
    /// Opening allocates and makes syscalls: do it before the RT loop.
    pub fn open(ifname: &str, filters: &[Filter]) -> io::Result<SocketCanBus> {
        let socket = CanSocket::open(ifname)?;
        socket.set_nonblocking(true)?;
        socket.set_recv_timestamp(true)?;
        // Error frames of the controller's state: bus-off, error-passive.
        socket.set_error_filter(CAN_ERR_CRTL | CAN_ERR_BUSOFF | CAN_ERR_RESTARTED)?;
        if !filters.is_empty() {
            let kernel: Vec<CanFilter> = filters
                .iter()
                .map(|f| CanFilter::new(u32::from(f.id), u32::from(f.mask)))
                .collect();
            socket.set_filters(&kernel)?;
        }
        Ok(SocketCanBus {
            socket,
            epoch: UNIX_EPOCH,
            dropped: 0,
            error_frames: 0,
        })
    }

    /// Report receive timestamps relative to `epoch`.
    pub fn with_epoch(mut self, epoch: SystemTime) -> SocketCanBus {
        self.epoch = epoch;
        self
    }

    /// Let [`CanBus::try_recv`] wait up to `timeout` for a frame (`None`:
    /// back to non-blocking). The socket becomes blocking with
    /// `SO_RCVTIMEO = timeout` and `SO_SNDTIMEO = timeout`, so a full
    /// transmit queue still gives [`BusError::Full`] after at most
    /// `timeout`. For a loop on one interface, such as a test's master;
    /// not for an RT loop, which should sleep on its own clock and poll,
    /// nor for several interfaces (rtarm-sim polls their sockets).
    pub fn set_wait(&mut self, timeout: Option<std::time::Duration>) -> io::Result<()> {
        match timeout {
            Some(t) => {
                let t = t.max(std::time::Duration::from_micros(1));
                self.socket.set_read_timeout(t)?;
                self.socket.set_write_timeout(t)?;
                self.socket.set_nonblocking(false)
            }
            None => self.socket.set_nonblocking(true),
        }
    }

    /// Frames received and dropped (remote, extended id).
    pub const fn dropped(&self) -> u64 {
        self.dropped
    }

    /// Error frames received (each bus-off or error-passive one was also
    /// returned as an error by [`CanBus::try_recv`]).
    pub const fn error_frames(&self) -> u64 {
        self.error_frames
    }

    /// Send an error frame of class `bits` with `data` (≤ 8 bytes): what a
    /// CAN controller reports, for a simulator to inject on a virtual bus.
    pub fn send_error_frame(&mut self, bits: u32, data: &[u8]) -> io::Result<()> {
        let frame = ::socketcan::CanErrorFrame::new_error(bits, data)
            .map_err(|_| io::Error::from(io::ErrorKind::InvalidInput))?;
        self.socket.write_frame(&::socketcan::CanFrame::Error(frame))
    }

    /// The underlying socket (for options this type does not wrap).
    pub const fn socket(&self) -> &CanSocket {
        &self.socket
    }

    fn instant(&self, t: SystemTime) -> Instant {
        let d = t.duration_since(self.epoch).unwrap_or_default();
        Instant::from_micros(u64::try_from(d.as_micros()).unwrap_or(u64::MAX))
    }
}

/// The socket, for `poll`/`epoll` (rtarmd waits on it for its TPDOs).
impl std::os::fd::AsFd for SocketCanBus {
    fn as_fd(&self) -> std::os::fd::BorrowedFd<'_> {
        self.socket.as_fd()
    }
}

impl CanBus for SocketCanBus {
    /// One non-blocking `write`.
    ///
    /// # Real-time
    /// No allocation; one syscall; `Full` when the socket's queue is full.
    fn try_send(&mut self, frame: &CanFrame) -> Result<(), BusError> {
        let id = StandardId::new(frame.id()).ok_or(BusError::Io(EINVAL))?;
        let out = ::socketcan::CanFrame::new(id, frame.data()).ok_or(BusError::Io(EINVAL))?;
        self.socket.write_frame(&out).map_err(|e| bus_error(&e))
    }

    /// One non-blocking `recvmsg` per call (more only to skip non-data
    /// frames, at most 32).
    ///
    /// # Real-time
    /// No allocation; bounded syscalls; never blocks (unless
    /// [`SocketCanBus::set_wait`] asked it to wait).
    fn try_recv(&mut self) -> Result<Option<(CanFrame, Instant)>, BusError> {
        for _ in 0..MAX_SKIP {
            let (frame, at) = match self.socket.read_frame_with_timestamp() {
                Ok(x) => x,
                Err(e)
                    if matches!(
                        e.kind(),
                        io::ErrorKind::WouldBlock | io::ErrorKind::TimedOut | io::ErrorKind::Interrupted
                    ) =>
                {
                    return Ok(None);
                }
                Err(e) => return Err(bus_error(&e)),
            };
            if let ::socketcan::CanFrame::Error(e) = &frame {
                self.error_frames = self.error_frames.wrapping_add(1);
                match classify_error_frame(e.error_bits(), frame.data()) {
                    Some(error) => return Err(error),
                    None => continue,
                }
            }
            let data = match (&frame, frame.id()) {
                (::socketcan::CanFrame::Data(_), Id::Standard(id)) => {
                    CanFrame::new(id.as_raw(), frame.data()).ok()
                }
                _ => None,
            };
            match data {
                Some(f) => return Ok(Some((f, self.instant(at)))),
                None => self.dropped = self.dropped.wrapping_add(1),
            }
        }
        Ok(None)
    }

    /// CLOCK_REALTIME, the clock of the kernel's receive timestamps, on the
    /// same epoch.
    fn stamp_now(&self) -> Option<Instant> {
        Some(self.instant(SystemTime::now()))
    }
}
