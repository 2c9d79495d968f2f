//! The one error type every backend returns.

use crate::can::backend::BackendState;

#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum CanError {
    /// Frames, and above all motor commands, are only sent by an `Active`
    /// backend; anything else is refused rather than queued.
    #[error("backend is {state}, not active: frame refused")]
    NotActive { state: BackendState },
    /// The controller left the bus. It stays off until someone restarts it on
    /// purpose (never automatically during a run).
    #[error("controller is bus-off: frame refused until the bus is restarted")]
    BusOff,
    #[error("cannot {transition} a backend that is {from}")]
    InvalidTransition {
        from: BackendState,
        transition: &'static str,
    },
    /// The kernel's transmit queue is full. Not fatal: the frame is dropped
    /// and the caller counts it.
    #[error("transmit queue of {name} is full: frame dropped")]
    TxQueueFull { name: String },
    #[error("CAN interface {name:?} could not be opened: {source}")]
    Interface {
        name: String,
        #[source]
        source: std::io::Error,
    },
    #[error("I/O error on CAN interface {name:?} while trying to {op}: {source}")]
    Io {
        name: String,
        op: &'static str,
        #[source]
        source: std::io::Error,
    },
    #[cfg(feature = "socketcan")]
    #[error("unsupported frame: {0}")]
    UnsupportedFrame(#[from] crate::can::socketcan_backend::FrameConversionError),
    #[error("iceoryx2 bus {bus:?}: could not {op}: {detail}")]
    Ipc {
        bus: String,
        op: &'static str,
        detail: String,
    },
    #[error("iceoryx2 bus {bus:?}: malformed frame from sender {sender}: {detail}")]
    MalformedIpcFrame {
        bus: String,
        sender: u32,
        detail: String,
    },
    #[error("no virtual rig on bus {bus:?}: start `gustrig sim-rig` first")]
    NoVirtualRig { bus: String },
    #[error("a virtual rig is already running on bus {bus:?}")]
    VirtualRigAlreadyRunning { bus: String },
    #[error("restarting {name:?} is not supported by this backend")]
    RestartUnsupported { name: String },
}
