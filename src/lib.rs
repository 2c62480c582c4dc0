//! seastate: sea-state estimation (Hs, Tp, relative wave direction) for a dynamically
//! positioned vessel from its own motion.
//!
//! The pipeline's stages each have a pure core and a thin MCAP adapter; [`recording`] is the one
//! MCAP layer they share, [`schema`] and [`messages`] the channel contract.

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
