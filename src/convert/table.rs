//! (reader under construction)
