//! `convert`: lab logs (Qualisys TSV, NI VeriStand text logs, NI TDMS, generic CSV) into the
//! project's MCAP form. The readers here are pure parsers of bytes or text into tables; the MCAP
//! adapter maps their columns onto channels as the rig file says.

pub mod error;
pub mod export;
pub mod lab;
pub mod output;
pub mod qtm;
pub mod rig;
pub mod runsheet;
pub mod table;
pub mod tdms;
pub mod veristand;

pub use error::ConvertError;
