//! From an arm file to the simulated drives: per-axis drive parameters
//! ([`AxisSpec`]) and what the plant adds to the arm's rigid-body model.
//!
//! The rule, which a test master can rebuild from the same file:
//!
//! * plant: the arm's model ([`rtarm_config::ArmFile::model`]) as the true
//!   dynamics; per joint the actuator's viscous + mean Coulomb friction
//!   ([`Friction::from_actuator`]) as unmodelled friction; when the file
//!   gives a DC motor for every joint, the motors as the drives (rotor
//!   inertia, viscous and gearbox friction, no current limit: the torque
//!   limit is the drive's); ideal sensors (the drive quantises to counts);
//!   no delay (frame delays are a fault); 10 kHz RK4 sub-steps;
//! * drive units: encoder of `counts_per_rev` on the motor, gear |G| from
//!   the actuator (its sign is the motor's direction), rated torque 0x6076
//!   = `--rated-torque` or, when the actuator has a torque limit τ_max,
//!   τ_max / (3 |G|) so that max torque 0x6072 = 3000 ‰ is that limit, else
//!   10 N·m / |G| (10 N·m at the joint);
//! * torque limit: the actuator's (joint side), until a fault lowers it.

use rtarm_canopen::units::AxisUnits;
use rtarm_canopen::wire::cob_id::NodeId;
use rtarm_config::ArmFile;
use rtarm_plant::{Friction, PlantConfig, Sensor};

/// Rated torque at the joint when the actuator gives no torque limit (N·m).
const DEFAULT_RATED_JOINT_TORQUE: f64 = 10.0;
/// 0x6072 when the actuator has a torque limit: 3 × rated.
const MAX_TORQUE_PERMILLE: u16 = 3000;

/// Drive-side parameters of one axis.
#[derive(Debug, Clone)]
pub struct AxisSpec {
    /// CANopen node id.
    pub node: NodeId,
    /// Joint name from the arm file.
    pub name: String,
    /// Counts ↔ rad, ‰ ↔ N·m (with |G|).
    pub units: AxisUnits,
    /// Sign of the gear ratio: motor counts = direction · |G| · q · cpr / 2π.
    pub direction: f64,
    /// 0x6076 (mN·m, motor side).
    pub rated_torque_mnm: u32,
    /// 0x6072 (‰ of rated).
    pub max_torque_permille: u16,
    /// Actuator torque limit at the joint (N·m; infinite: none).
    pub torque_limit: f64,
}

/// Why the drives of an arm cannot be built.
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub enum DrivesError {
    /// Not one node id per axis.
    NodeCount {
        /// The arm file.
        arm: std::path::PathBuf,
        /// Its axes.
        axes: usize,
        /// Node ids given.
        nodes: usize,
    },
    /// An axis whose counts per revolution, gear ratio or rated torque is
    /// not positive.
    Units {
        /// The joint's name.
        axis: String,
    },
    /// Per-axis data for another number of axes than the plant's.
    Dimension {
        /// What the data is for.
        what: &'static str,
        /// Entries given.
        given: usize,
        /// The plant's axes.
        expected: usize,
    },
    /// The SYNC period is not positive.
    BadPeriod,
    /// Buses numbered 0..=max with one that has no node.
    EmptyBus,
    /// The setup stage refused the arm's axes.
    Setup(rtarm_config::setup::SetupError),
}

impl std::fmt::Display for DrivesError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            DrivesError::NodeCount { arm, axes, nodes } => write!(
                f,
                "{} has {axes} axes but {nodes} node ids were given (--nodes needs one id per axis)",
                arm.display()
            ),
            DrivesError::Units { axis } => {
                write!(
                    f,
                    "axis {axis}: counts per rev, gear ratio and rated torque must be positive"
                )
            }
            DrivesError::Dimension {
                what,
                given,
                expected,
            } => {
                write!(f, "{given} {what} for {expected} axes")
            }
            DrivesError::BadPeriod => f.write_str("the SYNC period must be positive"),
            DrivesError::EmptyBus => f.write_str("a bus without nodes"),
            DrivesError::Setup(e) => write!(f, "{e}"),
        }
    }
}

impl std::error::Error for DrivesError {}

/// Options that shape the drives.
#[derive(Debug, Clone, Copy)]
pub struct DriveOptions {
    /// Encoder counts per motor revolution.
    pub counts_per_rev: f64,
    /// Rated motor torque 0x6076 for every axis (N·m), overriding the rule.
    pub rated_torque: Option<f64>,
}

/// Everything built from the arm file, before the dimension is fixed.
#[derive(Debug, Clone)]
pub struct ArmSetup {
    /// One per axis.
    pub axes: Vec<AxisSpec>,
    /// Plant friction per axis.
    pub friction: Vec<Friction>,
    /// Plant drives (motors) per axis, when every joint has one.
    pub motors: Option<Vec<rtarm_plant::Drive>>,
}

/// Build the axes and plant extras of `arm` for drives `nodes`.
pub fn setup(arm: &ArmFile, nodes: &[NodeId], opts: DriveOptions) -> Result<ArmSetup, DrivesError> {
    // The same per-axis data rtarmd gets from the setup stage.
    let axes_data = rtarm_config::setup::axes(arm, None).map_err(DrivesError::Setup)?;
    let acts = &arm.actuators;
    if nodes.len() != acts.len() {
        return Err(DrivesError::NodeCount {
            arm: arm.path.clone(),
            axes: acts.len(),
            nodes: nodes.len(),
        });
    }
    let mut axes = Vec::with_capacity(acts.len());
    for (a, node) in axes_data.iter().zip(nodes) {
        let name = a.name.clone();
        let g = a.gear_ratio.abs();
        let rated = match opts.rated_torque {
            Some(r) => r,
            None if a.torque.is_finite() => a.torque / (3.0 * g),
            None => DEFAULT_RATED_JOINT_TORQUE / g,
        };
        let rated_torque_mnm = (rated * 1000.0).round().clamp(1.0, f64::from(u32::MAX)) as u32;
        let units = AxisUnits::from_rated_torque_mnm(opts.counts_per_rev, g, rated_torque_mnm)
            .map_err(|_| DrivesError::Units { axis: name.clone() })?;
        let max_torque_permille = if a.torque.is_finite() && opts.rated_torque.is_none() {
            MAX_TORQUE_PERMILLE
        } else {
            i16::MAX as u16
        };
        axes.push(AxisSpec {
            node: *node,
            name,
            units,
            direction: a.direction(),
            rated_torque_mnm,
            max_torque_permille,
            torque_limit: a.torque,
        });
    }
    let friction = acts.iter().map(Friction::from_actuator).collect();
    let motors = arm
        .motors
        .iter()
        .zip(acts.iter())
        .map(|(m, a)| m.map(|m| rtarm_plant::Drive::new(m.dc_motor(a.gear_ratio), f64::INFINITY)))
        .collect::<Option<Vec<_>>>()
        .filter(|m| m.len() == acts.len());
    Ok(ArmSetup {
        axes,
        friction,
        motors,
    })
}

/// The plant configuration of the rule above, for dimension `N`.
pub fn plant_config<const N: usize>(setup: &ArmSetup) -> Result<PlantConfig<N>, DrivesError> {
    let dimension = |what, given| DrivesError::Dimension {
        what,
        given,
        expected: N,
    };
    let friction: [Friction; N] = setup
        .friction
        .clone()
        .try_into()
        .map_err(|_| dimension("friction entries", setup.friction.len()))?;
    let drives = match &setup.motors {
        Some(m) => {
            Some(<[rtarm_plant::Drive; N]>::try_from(m.clone()).map_err(|_| dimension("motors", m.len()))?)
        }
        None => None,
    };
    Ok(PlantConfig {
        friction,
        drives,
        sensors: [Sensor::IDEAL; N],
        delay: 0,
        max_substep: 1e-4,
        seed: 1,
    })
}
