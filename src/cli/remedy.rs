//! The command line's remedy for a library error: the flag that answers it. The library says
//! what is wrong in the field's terms; only here do its errors meet the flags.

use std::error::Error;

use seastate::annotate::output::AnnotateFileError;
use seastate::fuse::fusion::FusionError;
use seastate::fuse::output::FuseFileError;
use seastate::fuse::FuseError;

/// The flag that answers `e` or an error it wraps, where one does.
pub fn remedy(e: &(dyn Error + 'static)) -> Option<&'static str> {
    let mut next = Some(e);
    while let Some(err) = next {
        let found = of_annotate(err.downcast_ref())
            .or_else(|| of_fuse_file(err.downcast_ref()))
            .or_else(|| of_fuse(err.downcast_ref()))
            .or_else(|| of_fusion(err.downcast_ref()));
        if found.is_some() {
            return found;
        }
        next = err.source();
    }
    None
}

/// `e` on one line with its remedy, as the command line reports a failed input.
pub fn describe(e: &(dyn Error + 'static)) -> String {
    match remedy(e) {
        Some(r) => format!("{e} ({r})"),
        None => e.to_string(),
    }
}

// `#[error(transparent)]` wrappers pass `source()` through to the wrapped error's own source,
// so each wrapper is unwrapped here rather than by walking the chain.

fn of_annotate(e: Option<&AnnotateFileError>) -> Option<&'static str> {
    match e? {
        AnnotateFileError::Fuse(f) => of_fuse_file(Some(f)),
        _ => None,
    }
}

fn of_fuse_file(e: Option<&FuseFileError>) -> Option<&'static str> {
    match e? {
        FuseFileError::NoRig { .. } => Some("give the rig with --rig FILE"),
        FuseFileError::Fuse { source, .. } => of_fuse(Some(source)),
        _ => None,
    }
}

fn of_fuse(e: Option<&FuseError>) -> Option<&'static str> {
    match e? {
        FuseError::NoPose => Some("use --attitude gyros"),
        FuseError::Fusion(f) => of_fusion(Some(f)),
        _ => None,
    }
}

fn of_fusion(e: Option<&FusionError>) -> Option<&'static str> {
    match e? {
        FusionError::TooFew { method: "thesis", .. } | FusionError::Coplanar { .. } => {
            Some("use --method gyro-aided")
        }
        _ => None,
    }
}
