//! The job-spec parser (JSON document, field validation, frame-set parsing) on arbitrary text.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(text) = std::str::from_utf8(data) {
        let _ = kinetrace_jobs::spec::parse_spec(text, "fuzz");
    }
});
