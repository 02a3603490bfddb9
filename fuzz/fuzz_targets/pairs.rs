//! The `--pairs` list (`locator::PairList`), read from bytes as from a stream: every item is
//! a pair of paths or an error, and the list ends.
#![no_main]
use libfuzzer_sys::fuzz_target;
use std::path::PathBuf;
use surfgrasp::locator::PairList;

fuzz_target!(|data: &[u8]| {
    let list = PairList::new(
        std::io::Cursor::new(data),
        PathBuf::from("base"),
        "fuzz".into(),
    );
    let mut items = 0;
    for item in list {
        items += 1;
        assert!(items <= data.len() + 1, "more items than bytes");
        if let Ok([l, r]) = item {
            assert!(l.starts_with("base") || l.is_absolute());
            assert!(r.starts_with("base") || r.is_absolute());
        }
    }
});
