//! seastate: sea-state estimation (Hs, Tp, relative wave direction) for a dynamically
//! positioned vessel from its own motion.
//!
//! The pipeline's stages each have a pure core and a thin MCAP adapter; [`recording`] is the one
//! MCAP layer they share, [`schema`] and [`messages`] the channel contract.
//!
//! The method follows J. N. Alfsen, *IMU-based sea state estimation using convolutional neural
//! networks for DP vessels*, MSc thesis, Norwegian University of Science and Technology (NTNU),
//! Trondheim, June 2020 (supervisor R. Skjetne), on the 1:90 model ship C/S Arctic Drillship
//! (CSAD). "The thesis" and its equation, table and section numbers in this crate's comments
//! refer to it.

#![warn(missing_docs)]

pub mod annotate;
pub mod batch;
pub mod convert;
pub mod dataset;
pub mod evaluate;
pub mod fuse;
pub mod hydro;
pub mod inspect;
pub mod messages;
pub mod output;
pub mod recording;
pub mod schema;
pub mod simulate;
pub mod text;
