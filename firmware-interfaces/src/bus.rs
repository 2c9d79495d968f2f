//! What a CAN controller reports besides frames: fault-confinement transitions and
//! problems. Plain data, so the control step reacts to bus events without a CAN stack.

/// Fault-confinement state of the local CAN controller.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum BusState {
    #[default]
    ErrorActive,
    ErrorWarning,
    ErrorPassive,
    BusOff,
}

impl BusState {
    /// The state a controller is in after reporting `event`. Events that say
    /// nothing about fault confinement leave it unchanged.
    #[must_use]
    pub fn after(self, event: BusEvent) -> Self {
        match event {
            BusEvent::BusOff => Self::BusOff,
            BusEvent::ErrorPassive => Self::ErrorPassive,
            BusEvent::ErrorWarning => Self::ErrorWarning,
            BusEvent::ErrorActive | BusEvent::Restarted => Self::ErrorActive,
            _ => self,
        }
    }
}

/// Controller problems that are not fault-confinement transitions.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ControllerProblem {
    RxOverflow,
    TxOverflow,
    Unspecified,
}

/// Something the bus or the controller reported, other than a frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum BusEvent {
    BusOff,
    ErrorPassive,
    ErrorWarning,
    /// Error counters fell back below the warning level.
    ErrorActive,
    /// The controller was restarted after bus-off.
    Restarted,
    TxTimeout,
    NoAck,
    ArbitrationLost,
    ControllerProblem(ControllerProblem),
    ProtocolViolation,
    TransceiverFault,
    BusError,
    ErrorCounters {
        tx: u8,
        rx: u8,
    },
    /// Error class bits or data the decoder did not recognise.
    Unknown(u32),
    /// The backend's own event queue overflowed and dropped this many of the
    /// oldest events; the bus state is still tracked correctly.
    EventsDropped(u32),
}
