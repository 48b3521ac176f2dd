//! The coefficient file reader (docs/formats.md §2): never panics; a refusal names a
//! key or a line; a file it accepts, written back by `to_toml`, reads back equal.
#![no_main]

use libfuzzer_sys::fuzz_target;
use mimu::coeffs::Coefficients;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let c = match Coefficients::parse(text) {
        Ok(c) => c,
        Err(e) => {
            assert!(
                e.key().is_some() || e.line().is_some(),
                "a refusal names its key or line: {e}"
            );
            return;
        }
    };
    // Extra tables are kept as they are, so a non-finite number there is refused on
    // writing; everything else that was read can be written.
    let Ok(written) = c.to_toml() else {
        return;
    };
    let back = Coefficients::parse(&written)
        .unwrap_or_else(|e| panic!("the written file is refused: {e}\n{written}"));
    assert_eq!(back, c, "{written}");
});
