//! `fixtures/example.mcap` is the recording the README's main command inspects. It is written
//! by the test generator; this test fails when the two drift apart.
//! Regenerate with `SEASTATE_UPDATE_FIXTURES=1 cargo test --test integration fixture::`.

use crate::common;

use std::path::Path;

use seastate::recording::Recording;

type Content = (Vec<common::StoredMessage>, Vec<(String, Vec<u8>)>);

fn content(rec: &Recording) -> Content {
    let atts = rec
        .attachment_infos()
        .iter()
        .map(|a| (a.name.clone(), rec.attachment_data(a).unwrap()))
        .collect();
    (common::all_messages(rec), atts)
}

#[test]
fn committed_example_matches_its_generator() {
    let fixture = Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/example.mcap");
    if std::env::var_os("SEASTATE_UPDATE_FIXTURES").is_some() {
        common::Example::default().write(&fixture).unwrap();
    }
    let dir = tempfile::tempdir().unwrap();
    let fresh = dir.path().join("example.mcap");
    common::Example::default().write(&fresh).unwrap();
    let committed = Recording::open(&fixture)
        .expect("fixtures/example.mcap is readable (regenerate with SEASTATE_UPDATE_FIXTURES=1)");
    assert!(
        content(&committed) == content(&Recording::open(&fresh).unwrap()),
        "fixtures/example.mcap differs from what the generator writes: \
         regenerate with SEASTATE_UPDATE_FIXTURES=1 cargo test --test integration fixture::"
    );
}
