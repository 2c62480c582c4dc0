//! `seastate simulate`: CSAD in DP in long- or short-crested, single- or two-peaked seas, with
//! any IMU rig, to labelled MCAP.
//!
//! Pure physics modules (waves, vessel, excitation, fluid memory, IMU, DP, the vessel's
//! uncertainty) and a thin MCAP adapter.

pub mod campaign;
pub mod case;
pub mod dp;
pub mod dynamics;
pub mod excitation;
pub mod imu;
pub mod kinematics;
pub mod memory;
pub mod output;
pub mod rao;
pub mod seas;
pub mod uncertainty;
pub mod vessel;
pub mod waves;
