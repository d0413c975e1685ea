//! CiA 402 drive profile: the power state machine on controlword 0x6040 /
//! statusword 0x6041, modes of operation 0x6060, the drive side
//! ([`Drive`], used by the simulator) and the master-side enable sequence
//! ([`Enabler`], used by the daemon).
//!
//! Statusword states are decoded with the (mask, value) pairs of CiA 402;
//! controlword commands with the CiA 402 table (bit 7 fault reset acts on
//! its rising edge only).

mod drive;
mod master;

pub use drive::{
    ABORT_CONNECTION_FAULT, Drive, DriveConfig, OVERSPEED_FAULT, Output, POSITION_LIMIT_FAULT, SW_FAULT,
    SW_INTERNAL_LIMIT, SW_WARNING,
};
pub use master::{EnableError, EnableStatus, Enabler};

/// Object indices of the CiA 402 objects this crate knows.
pub mod index {
    /// Error code (u16).
    pub const ERROR_CODE: u16 = 0x603F;
    /// Controlword (u16).
    pub const CONTROLWORD: u16 = 0x6040;
    /// Statusword (u16).
    pub const STATUSWORD: u16 = 0x6041;
    /// Modes of operation (i8).
    pub const MODES_OF_OPERATION: u16 = 0x6060;
    /// Modes of operation display (i8).
    pub const MODES_OF_OPERATION_DISPLAY: u16 = 0x6061;
    /// Position actual value (i32, counts).
    pub const POSITION_ACTUAL: u16 = 0x6064;
    /// Velocity actual value (i32, counts/s).
    pub const VELOCITY_ACTUAL: u16 = 0x606C;
    /// Target torque (i16, ‰ of rated torque).
    pub const TARGET_TORQUE: u16 = 0x6071;
    /// Max torque (u16, ‰ of rated torque).
    pub const MAX_TORQUE: u16 = 0x6072;
    /// Quick stop option code (i16): 1–4 stop, then switch on disabled;
    /// 5–8 stop and stay in quick stop active.
    pub const QUICK_STOP_OPTION: u16 = 0x605A;
    /// Abort connection option code (i16): the reaction to a lost master,
    /// 0 none, 1 fault, 2 disable voltage, 3 quick stop.
    pub const ABORT_CONNECTION_OPTION: u16 = 0x6007;
    /// Software position limit (array of i32, counts): sub 1 min, sub 2
    /// max; off while min ≥ max.
    pub const SOFTWARE_POSITION_LIMIT: u16 = 0x607D;
    /// Max motor speed (u32, the velocity units of 0x606C: counts/s here).
    pub const MAX_MOTOR_SPEED: u16 = 0x6080;
    /// Rated torque (u32, mN·m).
    pub const RATED_TORQUE: u16 = 0x6076;
    /// Torque actual value (i16, ‰ of rated torque).
    pub const TORQUE_ACTUAL: u16 = 0x6077;
    /// Target position (i32, counts).
    pub const TARGET_POSITION: u16 = 0x607A;
    /// Torque offset (i16, ‰), feedforward in CSP/CSV.
    pub const TORQUE_OFFSET: u16 = 0x60B2;
    /// Target velocity (i32, counts/s).
    pub const TARGET_VELOCITY: u16 = 0x60FF;
    /// Supported drive modes (u32).
    pub const SUPPORTED_DRIVE_MODES: u16 = 0x6502;
}

/// Controlword values of the CiA 402 commands.
pub mod controlword {
    /// Shutdown: → ready to switch on.
    pub const SHUTDOWN: u16 = 0x0006;
    /// Switch on (also "disable operation" from operation enabled).
    pub const SWITCH_ON: u16 = 0x0007;
    /// Enable operation (from switched on, or switch on + enable from ready).
    pub const ENABLE_OPERATION: u16 = 0x000F;
    /// Disable voltage: → switch on disabled.
    pub const DISABLE_VOLTAGE: u16 = 0x0000;
    /// Quick stop.
    pub const QUICK_STOP: u16 = 0x0002;
    /// Fault reset (acts on the rising edge of bit 7).
    pub const FAULT_RESET: u16 = 0x0080;
}

/// Power state of a CiA 402 drive.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum State {
    /// Statusword (0x4F, 0x00).
    NotReadyToSwitchOn,
    /// (0x4F, 0x40).
    SwitchOnDisabled,
    /// (0x6F, 0x21).
    ReadyToSwitchOn,
    /// (0x6F, 0x23).
    SwitchedOn,
    /// (0x6F, 0x27).
    OperationEnabled,
    /// (0x6F, 0x07).
    QuickStopActive,
    /// (0x4F, 0x0F).
    FaultReactionActive,
    /// (0x4F, 0x08).
    Fault,
    /// A statusword matching none of the above (the raw word).
    Unknown(u16),
}

impl State {
    /// Decode a statusword with the CiA 402 (mask, value) pairs.
    pub const fn from_statusword(sw: u16) -> State {
        match (sw & 0x4F, sw & 0x6F) {
            (0x00, _) => State::NotReadyToSwitchOn,
            (0x40, _) => State::SwitchOnDisabled,
            (_, 0x21) => State::ReadyToSwitchOn,
            (_, 0x23) => State::SwitchedOn,
            (_, 0x27) => State::OperationEnabled,
            (_, 0x07) => State::QuickStopActive,
            (0x0F, _) => State::FaultReactionActive,
            (0x08, _) => State::Fault,
            _ => State::Unknown(sw),
        }
    }

    /// The state bits of the statusword (bits 0-3, 5, 6); `Unknown` gives
    /// its raw word masked to those bits.
    pub const fn statusword_bits(self) -> u16 {
        match self {
            State::NotReadyToSwitchOn => 0x00,
            State::SwitchOnDisabled => 0x40,
            State::ReadyToSwitchOn => 0x21,
            State::SwitchedOn => 0x23,
            State::OperationEnabled => 0x27,
            State::QuickStopActive => 0x07,
            State::FaultReactionActive => 0x0F,
            State::Fault => 0x08,
            State::Unknown(sw) => sw & 0x6F,
        }
    }
}

/// A controlword command (CiA 402 table 32), without fault reset, which is
/// an edge and handled by the drive.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Command {
    /// `0xxx x110`.
    Shutdown,
    /// `0xxx 0111` (also disable operation).
    SwitchOn,
    /// `0xxx 1111` (switch on + enable operation).
    EnableOperation,
    /// `0xxx xx0x`.
    DisableVoltage,
    /// `0xxx x01x`.
    QuickStop,
}

impl Command {
    /// Decode the command bits of a controlword. `None` while bit 7 (fault
    /// reset) is set: the table defines no command then.
    pub const fn from_controlword(cw: u16) -> Option<Command> {
        if cw & 0x0080 != 0 {
            return None;
        }
        Some(if cw & 0x0002 == 0 {
            Command::DisableVoltage
        } else if cw & 0x0004 == 0 {
            Command::QuickStop
        } else if cw & 0x0001 == 0 {
            Command::Shutdown
        } else if cw & 0x0008 == 0 {
            Command::SwitchOn
        } else {
            Command::EnableOperation
        })
    }
}

/// Modes of operation (0x6060) this crate supports.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ModeOfOperation {
    /// 8: cyclic synchronous position.
    CyclicSynchronousPosition,
    /// 9: cyclic synchronous velocity.
    CyclicSynchronousVelocity,
    /// 10: cyclic synchronous torque.
    CyclicSynchronousTorque,
    /// Any other value (including 0 = no mode).
    Unknown(i8),
}

impl From<i8> for ModeOfOperation {
    fn from(v: i8) -> ModeOfOperation {
        match v {
            8 => ModeOfOperation::CyclicSynchronousPosition,
            9 => ModeOfOperation::CyclicSynchronousVelocity,
            10 => ModeOfOperation::CyclicSynchronousTorque,
            other => ModeOfOperation::Unknown(other),
        }
    }
}

impl From<ModeOfOperation> for i8 {
    fn from(m: ModeOfOperation) -> i8 {
        match m {
            ModeOfOperation::CyclicSynchronousPosition => 8,
            ModeOfOperation::CyclicSynchronousVelocity => 9,
            ModeOfOperation::CyclicSynchronousTorque => 10,
            ModeOfOperation::Unknown(v) => v,
        }
    }
}

#[cfg(test)]
mod test {
    use super::*;

    #[test]
    fn statusword_decoding_uses_spec_masks() {
        // (statusword, state); extra bits (voltage, remote, warning, mode
        // specific) must not change the decoded state.
        let cases = [
            (0x0000, State::NotReadyToSwitchOn),
            (0x0040, State::SwitchOnDisabled),
            (0x0260, State::SwitchOnDisabled),
            (0x0021, State::ReadyToSwitchOn),
            (0x0231, State::ReadyToSwitchOn),
            (0x0023, State::SwitchedOn),
            (0x0233, State::SwitchedOn),
            (0x0027, State::OperationEnabled),
            (0x1637, State::OperationEnabled),
            (0x0007, State::QuickStopActive),
            (0x0217, State::QuickStopActive),
            (0x000F, State::FaultReactionActive),
            (0x002F, State::FaultReactionActive),
            (0x0008, State::Fault),
            (0x0228, State::Fault),
            (0x0001, State::Unknown(0x0001)),
            (0x0061, State::Unknown(0x0061)),
        ];
        for (sw, state) in cases {
            assert_eq!(State::from_statusword(sw), state, "{sw:#06x}");
        }
        for s in [
            State::NotReadyToSwitchOn,
            State::SwitchOnDisabled,
            State::ReadyToSwitchOn,
            State::SwitchedOn,
            State::OperationEnabled,
            State::QuickStopActive,
            State::FaultReactionActive,
            State::Fault,
        ] {
            assert_eq!(State::from_statusword(s.statusword_bits()), s);
        }
    }

    #[test]
    fn controlword_commands_from_spec_values() {
        use controlword::*;
        assert_eq!(Command::from_controlword(SHUTDOWN), Some(Command::Shutdown));
        assert_eq!(Command::from_controlword(SWITCH_ON), Some(Command::SwitchOn));
        assert_eq!(
            Command::from_controlword(ENABLE_OPERATION),
            Some(Command::EnableOperation)
        );
        assert_eq!(
            Command::from_controlword(DISABLE_VOLTAGE),
            Some(Command::DisableVoltage)
        );
        assert_eq!(Command::from_controlword(QUICK_STOP), Some(Command::QuickStop));
        assert_eq!(Command::from_controlword(FAULT_RESET), None);
        // "x" bits do not matter: 0x0D (1101) is disable voltage, 0x0B (1011) quick stop.
        assert_eq!(Command::from_controlword(0x000D), Some(Command::DisableVoltage));
        assert_eq!(Command::from_controlword(0x000B), Some(Command::QuickStop));
        assert_eq!(Command::from_controlword(0x010E), Some(Command::Shutdown));
    }

    #[test]
    fn modes() {
        for (v, m) in [
            (10, ModeOfOperation::CyclicSynchronousTorque),
            (9, ModeOfOperation::CyclicSynchronousVelocity),
            (8, ModeOfOperation::CyclicSynchronousPosition),
            (1, ModeOfOperation::Unknown(1)),
        ] {
            assert_eq!(ModeOfOperation::from(v), m);
            assert_eq!(i8::from(m), v);
        }
    }
}
