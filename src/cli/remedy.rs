//! The command line's remedy for a library error: the flag that answers it. The library says
//! what is wrong in the field's terms; only here do its errors meet the flags.

use std::error::Error;

use seastate::annotate::output::AnnotateFileError;
use seastate::annotate::AnnotateError;
use seastate::convert::output::ConvertRunError;
use seastate::dataset::{source::CO_ACCELERATION, DatasetError, Skip};
use seastate::fuse::fusion::FusionError;
use seastate::fuse::output::FuseFileError;
use seastate::fuse::FuseError;
use seastate::output::OutputError;
use seastate::recording::RecordingError;
use seastate::simulate::output::SimulateError;

/// The flag that answers `e` or an error it wraps, where one does.
pub fn remedy(e: &(dyn Error + 'static)) -> Option<&'static str> {
    let mut next = Some(e);
    while let Some(err) = next {
        let found = of_annotate(err.downcast_ref())
            .or_else(|| of_fuse_file(err.downcast_ref()))
            .or_else(|| of_fuse(err.downcast_ref()))
            .or_else(|| of_fusion(err.downcast_ref()))
            .or_else(|| of_output(output_error(err)));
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
        AnnotateFileError::Annotate {
            source: AnnotateError::NotFused(_),
            ..
        } => Some("run `seastate fuse` first, or use --fuse to fuse the IMUs here"),
        AnnotateFileError::Damaged { source, .. } => of_annotate(Some(source)),
        _ => None,
    }
}

/// The output error inside `e`, through the library's transparent wrappers of it.
fn output_error<'a>(e: &'a (dyn Error + 'static)) -> Option<&'a OutputError> {
    e.downcast_ref::<OutputError>()
        .or_else(|| output_of_recording(e.downcast_ref()))
        .or_else(|| match e.downcast_ref::<DatasetError>()? {
            DatasetError::Output(o) => Some(o),
            DatasetError::Recording(r) => output_of_recording(Some(r)),
            _ => None,
        })
        .or_else(|| match e.downcast_ref::<ConvertRunError>()? {
            ConvertRunError::Output(o) => Some(o),
            ConvertRunError::Recording(r) => output_of_recording(Some(r)),
            _ => None,
        })
        .or_else(|| match e.downcast_ref::<FuseFileError>()? {
            FuseFileError::Recording(r) => output_of_recording(Some(r)),
            _ => None,
        })
        .or_else(|| match e.downcast_ref::<AnnotateFileError>()? {
            AnnotateFileError::Recording(r) => output_of_recording(Some(r)),
            _ => None,
        })
        .or_else(|| match e.downcast_ref::<SimulateError>()? {
            SimulateError::Recording(r) => output_of_recording(Some(r)),
            _ => None,
        })
}

fn output_of_recording(e: Option<&RecordingError>) -> Option<&OutputError> {
    match e? {
        RecordingError::Output(o) => Some(o),
        _ => None,
    }
}

fn of_output(e: Option<&OutputError>) -> Option<&'static str> {
    match e? {
        OutputError::Exists { .. } => Some("use --force to overwrite"),
        _ => None,
    }
}

/// The flag that helps with a recording a dataset build left out, where one does.
pub fn of_skip(s: &Skip) -> Option<String> {
    match s {
        Skip::NoAcceleration { topic } if topic == CO_ACCELERATION => {
            Some("run `seastate fuse` first or use --fuse".into())
        }
        Skip::NoLabel => Some("use --keep-unlabelled to keep its windows".into()),
        Skip::RateTooLow { source_hz, .. } => Some(format!("choose --rate {source_hz:.0} or lower")),
        Skip::Damaged { skip, .. } => of_skip(skip),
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
