//! The procedure file reader: never panics; a refusal names a key or a line; a
//! procedure it accepts, written back by `to_toml`, reads back equal.
#![no_main]

use libfuzzer_sys::fuzz_target;
use mimu::procedure::Procedure;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let p = match Procedure::parse(text) {
        Ok(p) => p,
        Err(e) => {
            assert!(
                e.key().is_some() || e.line().is_some(),
                "a refusal names its key or line: {e}"
            );
            return;
        }
    };
    let written = p.to_toml();
    let back = Procedure::parse(&written)
        .unwrap_or_else(|e| panic!("the written procedure is refused: {e}\n{written}"));
    assert_eq!(back, p, "{written}");
});
