//! Drive side of CiA 402: the power state machine a drive (or the
//! simulator's emulated drive) runs, and its profile objects.

use super::{Command, ModeOfOperation, State, index};
use crate::sdo::ObjectDictionary;
use crate::time::{Duration, Instant};
use crate::wire::sdo::{AbortCode, Value};

/// Statusword bit 4: voltage enabled.
const SW_VOLTAGE_ENABLED: u16 = 1 << 4;
/// Statusword bit 9: remote (controlled over the network).
const SW_REMOTE: u16 = 1 << 9;
/// Statusword bit 12 in CSP/CSV/CST: drive follows the command value.
const SW_FOLLOWING: u16 = 1 << 12;
/// Statusword bit 3: fault (set in *fault* and *fault reaction active*).
pub const SW_FAULT: u16 = 1 << 3;
/// Statusword bit 7: warning (a condition that is not a fault).
pub const SW_WARNING: u16 = 1 << 7;
/// Statusword bit 11: internal limit active (e.g. torque limited).
pub const SW_INTERNAL_LIMIT: u16 = 1 << 11;
/// Supported drive modes 0x6502: CSP bit 7, CSV bit 8, CST bit 9.
const SUPPORTED_MODES: u32 = (1 << 7) | (1 << 8) | (1 << 9);

/// Timing of the automatic transitions.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct DriveConfig {
    /// How long fault reaction active lasts before fault (transition 14).
    pub fault_reaction_time: Duration,
    /// How long quick stop active lasts before switch on disabled (quick
    /// stop option code 2: stop, then disable).
    pub quick_stop_time: Duration,
    /// Rated torque 0x6076 in mN·m.
    pub rated_torque_mnm: u32,
    /// Max torque 0x6072 in ‰ of rated torque: the drive limits its torque
    /// command to ±this.
    pub max_torque_permille: u16,
    /// Quick stop option code 0x605A: 1–4 stop, then switch on disabled
    /// after `quick_stop_time`; 5–8 stop and stay in quick stop active
    /// until the master disables voltage (transition 12).
    pub quick_stop_option: i16,
    /// Abort connection option code 0x6007: what the drive does when it
    /// loses its master (heartbeat consumer timeout): 0 nothing, 1 fault
    /// ([`ABORT_CONNECTION_FAULT`]), 2 disable voltage, 3 quick stop.
    pub abort_connection_option: i16,
    /// Software position limit 0x607D [min, max] in counts; off while
    /// min ≥ max.
    pub position_limit: [i32; 2],
    /// Max motor speed 0x6080 in counts/s.
    pub max_motor_speed: u32,
}

/// Error code of a position beyond the software position limit 0x607D
/// (CiA 402 0x8612, reference limit).
pub const POSITION_LIMIT_FAULT: u16 = 0x8612;
/// Error code of a motor faster than 0x6080 (CiA 402 0x8400, velocity
/// speed controller).
pub const OVERSPEED_FAULT: u16 = 0x8400;

/// Error code of a lost connection (CiA 301 0x8130: life guard or
/// heartbeat error), the fault of abort connection option 1.
pub const ABORT_CONNECTION_FAULT: u16 = 0x8130;

impl Default for DriveConfig {
    fn default() -> DriveConfig {
        DriveConfig {
            fault_reaction_time: Duration::ZERO,
            quick_stop_time: Duration::from_millis(10),
            rated_torque_mnm: 1000,
            max_torque_permille: 3000,
            quick_stop_option: 2,
            abort_connection_option: 1,
            position_limit: [0, 0],
            max_motor_speed: u32::MAX,
        }
    }
}

/// What the power stage must do now, from state and mode.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Output {
    /// No torque (power stage off or not following commands).
    Disabled,
    /// Decelerate to standstill (quick stop or fault reaction).
    Stop,
    /// CST: apply this torque, ‰ of rated torque.
    Torque {
        /// Target torque 0x6071.
        permille: i16,
    },
    /// CSV: follow this velocity, with torque feedforward.
    Velocity {
        /// Target velocity 0x60FF, counts/s.
        counts_per_s: i32,
        /// Torque offset 0x60B2, ‰.
        torque_offset: i16,
    },
    /// CSP: follow this position, with torque feedforward.
    Position {
        /// Target position 0x607A, counts.
        counts: i32,
        /// Torque offset 0x60B2, ‰.
        torque_offset: i16,
    },
}

/// Drive-side CiA 402 state machine and profile objects.
///
/// Commands arrive as controlword writes ([`set_controlword`](Self::set_controlword),
/// or an SDO/RPDO write of 0x6040 through the [`ObjectDictionary`] impl);
/// they act at once. Automatic transitions (not ready → switch on disabled,
/// fault reaction → fault, quick stop → switch on disabled) happen in
/// [`poll`](Self::poll), which takes the time.
#[derive(Debug, Clone)]
pub struct Drive {
    config: DriveConfig,
    state: State,
    since: Option<Instant>,
    controlword: u16,
    mode: i8,
    error_code: u16,
    target_torque: i16,
    target_velocity: i32,
    target_position: i32,
    torque_offset: i16,
    position: i32,
    velocity: i32,
    torque: i16,
    warning: bool,
    internal_limit: bool,
}

impl Drive {
    /// A drive in "not ready to switch on", mode 0 (none).
    pub const fn new(config: DriveConfig) -> Drive {
        Drive {
            config,
            state: State::NotReadyToSwitchOn,
            since: None,
            controlword: 0,
            mode: 0,
            error_code: 0,
            target_torque: 0,
            target_velocity: 0,
            target_position: 0,
            torque_offset: 0,
            position: 0,
            velocity: 0,
            torque: 0,
            warning: false,
            internal_limit: false,
        }
    }

    /// Current power state.
    pub const fn state(&self) -> State {
        self.state
    }

    /// Statusword 0x6041: the state bits, voltage enabled (bit 4), warning
    /// (bit 7), remote (bit 9), internal limit active (bit 11), and in
    /// operation enabled with a cyclic mode bit 12.
    pub fn statusword(&self) -> u16 {
        let mut sw = self.state.statusword_bits() | SW_REMOTE;
        if self.warning {
            sw |= SW_WARNING;
        }
        if self.internal_limit {
            sw |= SW_INTERNAL_LIMIT;
        }
        if matches!(
            self.state,
            State::ReadyToSwitchOn | State::SwitchedOn | State::OperationEnabled | State::QuickStopActive
        ) {
            sw |= SW_VOLTAGE_ENABLED;
        }
        if self.state == State::OperationEnabled && !matches!(self.mode(), ModeOfOperation::Unknown(_)) {
            sw |= SW_FOLLOWING;
        }
        sw
    }

    /// Last controlword written.
    pub const fn controlword(&self) -> u16 {
        self.controlword
    }

    /// Modes of operation (0x6060 = display 0x6061: modes switch at once).
    pub fn mode(&self) -> ModeOfOperation {
        ModeOfOperation::from(self.mode)
    }

    /// Error code 0x603F (0 when no fault).
    pub const fn error_code(&self) -> u16 {
        self.error_code
    }

    fn enter(&mut self, state: State) {
        self.state = state;
        self.since = None;
    }

    /// Apply a controlword (CiA 402 transitions 2-12, 15).
    ///
    /// # Real-time
    /// No allocation, no panic, constant time.
    pub fn set_controlword(&mut self, cw: u16) {
        let rising_reset = cw & 0x80 != 0 && self.controlword & 0x80 == 0;
        self.controlword = cw;
        if rising_reset {
            if self.state == State::Fault {
                self.error_code = 0;
                self.enter(State::SwitchOnDisabled); // 15
            }
            return;
        }
        if let Some(command) = Command::from_controlword(cw) {
            self.command(command);
        }
    }

    /// Carry out a device control command (from a controlword or the
    /// drive's own reaction to a lost connection).
    fn command(&mut self, command: Command) {
        use Command as C;
        use State as S;
        let next = match (self.state, command) {
            (S::SwitchOnDisabled, C::Shutdown) => S::ReadyToSwitchOn, // 2
            (S::ReadyToSwitchOn, C::SwitchOn) => S::SwitchedOn,       // 3
            (S::ReadyToSwitchOn, C::EnableOperation) => S::OperationEnabled, // 3 + 4
            (S::SwitchedOn, C::EnableOperation) => S::OperationEnabled, // 4
            (S::OperationEnabled, C::SwitchOn) => S::SwitchedOn,      // 5
            (S::SwitchedOn, C::Shutdown) => S::ReadyToSwitchOn,       // 6
            (S::ReadyToSwitchOn, C::DisableVoltage | C::QuickStop) => S::SwitchOnDisabled, // 7
            (S::OperationEnabled, C::Shutdown) => S::ReadyToSwitchOn, // 8
            (S::OperationEnabled, C::DisableVoltage) => S::SwitchOnDisabled, // 9
            (S::SwitchedOn, C::DisableVoltage | C::QuickStop) => S::SwitchOnDisabled, // 10
            (S::OperationEnabled, C::QuickStop) => S::QuickStopActive, // 11
            (S::QuickStopActive, C::DisableVoltage) => S::SwitchOnDisabled, // 12
            (s, _) => s,
        };
        if next != self.state {
            self.enter(next);
        }
    }

    /// The connection to the master is lost (its heartbeat timed out):
    /// the reaction of 0x6007. Returns whether it changed the state.
    ///
    /// # Real-time
    /// No allocation, no panic, constant time.
    pub fn abort_connection(&mut self) -> bool {
        let before = self.state;
        match self.config.abort_connection_option {
            1 => self.set_fault(ABORT_CONNECTION_FAULT),
            2 => self.command(Command::DisableVoltage),
            3 => self.command(Command::QuickStop),
            _ => {}
        }
        self.state != before
    }

    /// Abort connection option code 0x6007.
    pub const fn abort_connection_option(&self) -> i16 {
        self.config.abort_connection_option
    }

    /// A fault occurred (transition 13): enter fault reaction active from
    /// any state, with `error_code` in 0x603F. A fault while already in
    /// fault reaction or fault only updates the code.
    pub fn set_fault(&mut self, error_code: u16) {
        self.error_code = error_code;
        if !matches!(self.state, State::FaultReactionActive | State::Fault) {
            self.enter(State::FaultReactionActive);
        }
    }

    /// Run the automatic transitions: 1 (not ready → switch on disabled,
    /// at the first poll), 14 (fault reaction → fault after
    /// `fault_reaction_time`), quick stop → switch on disabled after
    /// `quick_stop_time`.
    ///
    /// # Real-time
    /// No allocation, no panic, constant time.
    pub fn poll(&mut self, now: Instant) {
        let since = *self.since.get_or_insert(now);
        let elapsed = now - since;
        match self.state {
            State::NotReadyToSwitchOn => self.enter(State::SwitchOnDisabled),
            State::FaultReactionActive if elapsed >= self.config.fault_reaction_time => {
                self.enter(State::Fault)
            }
            State::QuickStopActive if elapsed >= self.config.quick_stop_time && self.leaves_quick_stop() => {
                self.enter(State::SwitchOnDisabled)
            }
            _ => {}
        }
    }

    /// Whether the quick stop option code ends quick stop by itself (0–4).
    const fn leaves_quick_stop(&self) -> bool {
        self.config.quick_stop_option <= 4
    }

    /// When [`poll`](Self::poll) has a transition to make, if any.
    pub fn poll_at(&self) -> Option<Instant> {
        let after = |d: Duration| Some(self.since.map_or(Instant::ZERO, |s| s + d));
        match self.state {
            State::NotReadyToSwitchOn => Some(Instant::ZERO),
            State::FaultReactionActive => after(self.config.fault_reaction_time),
            State::QuickStopActive if self.leaves_quick_stop() => after(self.config.quick_stop_time),
            _ => None,
        }
    }

    /// What the power stage must do now.
    pub fn output(&self) -> Output {
        match self.state {
            State::OperationEnabled => match self.mode() {
                ModeOfOperation::CyclicSynchronousTorque => Output::Torque {
                    permille: self.target_torque,
                },
                ModeOfOperation::CyclicSynchronousVelocity => Output::Velocity {
                    counts_per_s: self.target_velocity,
                    torque_offset: self.torque_offset,
                },
                ModeOfOperation::CyclicSynchronousPosition => Output::Position {
                    counts: self.target_position,
                    torque_offset: self.torque_offset,
                },
                ModeOfOperation::Unknown(_) => Output::Disabled,
            },
            State::QuickStopActive | State::FaultReactionActive => Output::Stop,
            _ => Output::Disabled,
        }
    }

    /// Set the actual values the drive reports (0x6064, 0x606C, 0x6077).
    pub fn set_actual(&mut self, position: i32, velocity: i32, torque_permille: i16) {
        self.position = position;
        self.velocity = velocity;
        self.torque = torque_permille;
    }

    /// The fault the drive's own limits call for while it is enabled: the
    /// actual position outside 0x607D ([`POSITION_LIMIT_FAULT`]) or the
    /// actual velocity beyond 0x6080 ([`OVERSPEED_FAULT`]).
    ///
    /// # Real-time
    /// No allocation, no panic, constant time.
    pub fn limit_violation(&self) -> Option<u16> {
        if self.state != State::OperationEnabled {
            return None;
        }
        let [lo, hi] = self.config.position_limit;
        if lo < hi && !(lo..=hi).contains(&self.position) {
            return Some(POSITION_LIMIT_FAULT);
        }
        if self.velocity.unsigned_abs() > self.config.max_motor_speed {
            return Some(OVERSPEED_FAULT);
        }
        None
    }

    /// Rated torque 0x6076 in mN·m.
    pub const fn rated_torque_mnm(&self) -> u32 {
        self.config.rated_torque_mnm
    }

    /// Max torque 0x6072 in ‰ of rated torque.
    pub const fn max_torque_permille(&self) -> u16 {
        self.config.max_torque_permille
    }

    /// Set or clear the warning bit 7 of the statusword.
    pub fn set_warning(&mut self, on: bool) {
        self.warning = on;
    }

    /// Set or clear "internal limit active" (statusword bit 11), e.g. while
    /// the torque command is clipped to 0x6072.
    pub fn set_internal_limit(&mut self, on: bool) {
        self.internal_limit = on;
    }
}

impl ObjectDictionary for Drive {
    fn read(&mut self, idx: u16, sub: u8) -> Result<Value, AbortCode> {
        if idx == index::SOFTWARE_POSITION_LIMIT {
            return match sub {
                0 => Ok(Value::u8(2)),
                1 | 2 => Ok(Value::i32(self.config.position_limit[usize::from(sub) - 1])),
                _ => Err(AbortCode::NO_SUB),
            };
        }
        let value = match idx {
            index::ERROR_CODE => Value::u16(self.error_code),
            index::CONTROLWORD => Value::u16(self.controlword),
            index::STATUSWORD => Value::u16(self.statusword()),
            index::MODES_OF_OPERATION | index::MODES_OF_OPERATION_DISPLAY => Value::i8(self.mode),
            index::POSITION_ACTUAL => Value::i32(self.position),
            index::VELOCITY_ACTUAL => Value::i32(self.velocity),
            index::TARGET_TORQUE => Value::i16(self.target_torque),
            index::MAX_TORQUE => Value::u16(self.config.max_torque_permille),
            index::QUICK_STOP_OPTION => Value::i16(self.config.quick_stop_option),
            index::ABORT_CONNECTION_OPTION => Value::i16(self.config.abort_connection_option),
            index::RATED_TORQUE => Value::u32(self.config.rated_torque_mnm),
            index::MAX_MOTOR_SPEED => Value::u32(self.config.max_motor_speed),
            index::TORQUE_ACTUAL => Value::i16(self.torque),
            index::TARGET_POSITION => Value::i32(self.target_position),
            index::TORQUE_OFFSET => Value::i16(self.torque_offset),
            index::TARGET_VELOCITY => Value::i32(self.target_velocity),
            index::SUPPORTED_DRIVE_MODES => Value::u32(SUPPORTED_MODES),
            _ => return Err(AbortCode::NO_OBJECT),
        };
        if sub != 0 {
            return Err(AbortCode::NO_SUB);
        }
        Ok(value)
    }

    fn write(&mut self, idx: u16, sub: u8, value: Value) -> Result<(), AbortCode> {
        // Existence first, then sub-index, then access, then size and range.
        self.read(idx, sub)?;
        match idx {
            index::CONTROLWORD => self.set_controlword(value.as_u16()?),
            index::MODES_OF_OPERATION => {
                let m = value.as_i8()?;
                // 0 is "no mode"; otherwise only the supported cyclic modes.
                if m != 0 && matches!(ModeOfOperation::from(m), ModeOfOperation::Unknown(_)) {
                    return Err(AbortCode::INVALID_VALUE);
                }
                self.mode = m;
            }
            index::TARGET_TORQUE => self.target_torque = value.as_i16()?,
            index::TARGET_VELOCITY => self.target_velocity = value.as_i32()?,
            index::TARGET_POSITION => self.target_position = value.as_i32()?,
            index::TORQUE_OFFSET => self.torque_offset = value.as_i16()?,
            index::MAX_TORQUE => self.config.max_torque_permille = value.as_u16()?,
            index::QUICK_STOP_OPTION => {
                let option = value.as_i16()?;
                if !(0..=8).contains(&option) {
                    return Err(AbortCode::INVALID_VALUE);
                }
                self.config.quick_stop_option = option;
            }
            index::SOFTWARE_POSITION_LIMIT if sub == 0 => return Err(AbortCode::READ_ONLY),
            index::SOFTWARE_POSITION_LIMIT => {
                self.config.position_limit[usize::from(sub) - 1] = value.as_i32()?;
            }
            index::MAX_MOTOR_SPEED => self.config.max_motor_speed = value.as_u32()?,
            index::ABORT_CONNECTION_OPTION => {
                let option = value.as_i16()?;
                if !(0..=3).contains(&option) {
                    return Err(AbortCode::INVALID_VALUE);
                }
                self.config.abort_connection_option = option;
            }
            index::RATED_TORQUE => {
                let t = value.as_u32()?;
                if t == 0 {
                    return Err(AbortCode::VALUE_TOO_LOW);
                }
                self.config.rated_torque_mnm = t;
            }
            _ => return Err(AbortCode::READ_ONLY),
        }
        Ok(())
    }
}

#[cfg(test)]
mod test {
    use super::*;
    use crate::ds402::controlword::*;

    fn booted() -> Drive {
        let mut d = Drive::new(DriveConfig::default());
        assert_eq!(d.state(), State::NotReadyToSwitchOn);
        d.poll(Instant::ZERO);
        assert_eq!(d.state(), State::SwitchOnDisabled);
        d
    }

    #[test]
    fn enable_and_disable_paths() {
        let mut d = booted();
        d.set_controlword(SWITCH_ON); // not allowed from switch on disabled
        assert_eq!(d.state(), State::SwitchOnDisabled);
        for (cw, state) in [
            (SHUTDOWN, State::ReadyToSwitchOn),
            (SWITCH_ON, State::SwitchedOn),
            (ENABLE_OPERATION, State::OperationEnabled),
            (SWITCH_ON, State::SwitchedOn),              // 5: disable operation
            (SHUTDOWN, State::ReadyToSwitchOn),          // 6
            (ENABLE_OPERATION, State::OperationEnabled), // 3+4
            (SHUTDOWN, State::ReadyToSwitchOn),          // 8
            (DISABLE_VOLTAGE, State::SwitchOnDisabled),  // 7
        ] {
            d.set_controlword(cw);
            assert_eq!(d.state(), state, "after {cw:#06x}");
            assert_eq!(State::from_statusword(d.statusword()), state);
        }
    }

    #[test]
    fn quick_stop_then_disabled_after_quick_stop_time() {
        let mut d = booted();
        for cw in [SHUTDOWN, SWITCH_ON, ENABLE_OPERATION] {
            d.set_controlword(cw);
        }
        d.write(index::MODES_OF_OPERATION, 0, Value::i8(10)).unwrap();
        d.write(index::TARGET_TORQUE, 0, Value::i16(-300)).unwrap();
        assert_eq!(d.output(), Output::Torque { permille: -300 });
        assert_eq!(d.statusword() & SW_FOLLOWING, SW_FOLLOWING);
        d.set_controlword(QUICK_STOP);
        assert_eq!(d.state(), State::QuickStopActive);
        assert_eq!(d.statusword() & 0x6F, 0x07);
        assert_eq!(d.output(), Output::Stop);
        d.poll(Instant::from_millis(100));
        d.poll(Instant::from_micros(109_999));
        assert_eq!(d.state(), State::QuickStopActive);
        d.poll(Instant::from_millis(110));
        assert_eq!(d.state(), State::SwitchOnDisabled);
        assert_eq!(d.output(), Output::Disabled);
    }

    #[test]
    fn quick_stop_options_5_to_8_stay_until_voltage_is_disabled() {
        let mut d = booted();
        assert_eq!(d.read(index::QUICK_STOP_OPTION, 0), Ok(Value::i16(2)));
        assert_eq!(
            d.write(index::QUICK_STOP_OPTION, 0, Value::i16(9)),
            Err(AbortCode::INVALID_VALUE)
        );
        d.write(index::QUICK_STOP_OPTION, 0, Value::i16(6)).unwrap();
        for cw in [SHUTDOWN, SWITCH_ON, ENABLE_OPERATION, QUICK_STOP] {
            d.set_controlword(cw);
        }
        d.poll(Instant::from_millis(100));
        d.poll(Instant::from_millis(10_000));
        assert_eq!(d.state(), State::QuickStopActive);
        assert_eq!(d.poll_at(), None);
        d.set_controlword(DISABLE_VOLTAGE); // 12
        assert_eq!(d.state(), State::SwitchOnDisabled);
    }

    #[test]
    fn fault_and_fault_reset_on_rising_edge_only() {
        let mut d = booted();
        for cw in [SHUTDOWN, SWITCH_ON, ENABLE_OPERATION] {
            d.set_controlword(cw);
        }
        d.set_fault(0x2310);
        assert_eq!(d.state(), State::FaultReactionActive);
        assert_eq!(d.output(), Output::Stop);
        d.poll(Instant::from_millis(1));
        assert_eq!(d.state(), State::Fault);
        assert_eq!(d.statusword() & 0x4F, 0x08);
        assert_eq!(d.read(index::ERROR_CODE, 0), Ok(Value::u16(0x2310)));
        d.set_controlword(SHUTDOWN); // ignored in fault
        assert_eq!(d.state(), State::Fault);
        d.set_fault(0x2310);
        d.set_controlword(FAULT_RESET);
        assert_eq!(d.state(), State::SwitchOnDisabled);
        assert_eq!(d.error_code(), 0);
        d.set_fault(0x3210);
        d.poll(Instant::from_millis(2));
        d.set_controlword(FAULT_RESET | SHUTDOWN);
        assert_eq!(d.state(), State::Fault, "bit 7 held high is not an edge");
        d.set_controlword(SHUTDOWN);
        assert_eq!(d.state(), State::Fault);
        d.set_controlword(FAULT_RESET);
        assert_eq!(d.state(), State::SwitchOnDisabled);
    }

    #[test]
    fn objects_and_abort_codes() {
        let mut d = booted();
        assert_eq!(d.read(0x2000, 0), Err(AbortCode::NO_OBJECT));
        assert_eq!(d.read(index::STATUSWORD, 1), Err(AbortCode::NO_SUB));
        assert_eq!(
            d.write(index::STATUSWORD, 0, Value::u16(0)),
            Err(AbortCode::READ_ONLY)
        );
        assert_eq!(
            d.write(index::TARGET_TORQUE, 0, Value::u32(1)),
            Err(AbortCode::TOO_LONG)
        );
        assert_eq!(
            d.write(index::MODES_OF_OPERATION, 0, Value::i8(1)),
            Err(AbortCode::INVALID_VALUE)
        );
        d.write(index::MODES_OF_OPERATION, 0, Value::i8(8)).unwrap();
        assert_eq!(d.read(index::MODES_OF_OPERATION_DISPLAY, 0), Ok(Value::i8(8)));
        d.write(index::CONTROLWORD, 0, Value::u16(SHUTDOWN)).unwrap();
        assert_eq!(d.state(), State::ReadyToSwitchOn);
        d.set_actual(-5, 7, 12);
        assert_eq!(d.read(index::POSITION_ACTUAL, 0), Ok(Value::i32(-5)));
        assert_eq!(d.read(index::SUPPORTED_DRIVE_MODES, 0), Ok(Value::u32(0x380)));
    }

    #[test]
    fn own_limits_fault_only_while_enabled() {
        let mut d = Drive::new(DriveConfig {
            position_limit: [-1000, 1000],
            max_motor_speed: 500,
            ..DriveConfig::default()
        });
        d.poll(Instant::ZERO);
        d.set_actual(2000, 0, 0);
        assert_eq!(d.limit_violation(), None, "not enabled");
        for cw in [SHUTDOWN, ENABLE_OPERATION] {
            d.set_controlword(cw);
        }
        assert_eq!(d.limit_violation(), Some(POSITION_LIMIT_FAULT));
        d.set_actual(0, -501, 0);
        assert_eq!(d.limit_violation(), Some(OVERSPEED_FAULT));
        d.set_actual(1000, 500, 0);
        assert_eq!(d.limit_violation(), None, "on the limits");
        assert_eq!(
            d.write(index::SOFTWARE_POSITION_LIMIT, 0, Value::u8(2)),
            Err(AbortCode::READ_ONLY)
        );
        d.write(index::SOFTWARE_POSITION_LIMIT, 1, Value::i32(0)).unwrap();
        d.write(index::SOFTWARE_POSITION_LIMIT, 2, Value::i32(0)).unwrap();
        d.set_actual(1_000_000, 0, 0);
        assert_eq!(d.limit_violation(), None, "min = max: off");
    }
}
