//! The integration tests: one test binary (linking the library and its dependencies once, not
//! once per file), one module per stage or concern. `cargo test --test integration fuse::` runs
//! one module's tests.
//!
//! Shared support: `common` (a recording checkable by hand, the binary, the Python
//! environments, the allocator that bounds what a reader allocates), `dataset_support` and
//! `tdms_writer`.

mod common;
mod dataset_support;
mod tdms_writer;

mod annotate;
mod cli;
mod convert;
mod convert_tdms;
mod convert_text;
mod damaged_chunks;
mod damaged_mcap;
mod dataset;
mod dataset_python;
mod dist;
mod domain_flag;
mod evaluate;
mod faults;
mod fixture;
mod fuse;
mod fuse_cli;
mod fuzz;
mod interop;
mod lab_loop;
mod model;
mod recording;
mod seas;
mod simulate;
mod simulate_cli;
mod training;
mod uncertainty;
mod vessel_import;
mod vessel_recipe;
