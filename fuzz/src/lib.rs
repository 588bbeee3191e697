//! What every fuzz target checks, and how it cuts an input into the files
//! a parser reads: the contract of a parser of outside input is a `Result`,
//! never a panic, and an error whose `Display` is one line (the CLI prints
//! it as its one stderr line).

use std::fmt::Display;

/// Panics (a crash for libFuzzer) when `result` is an error whose message
/// spans more than one line.
pub fn one_line<T, E: Display>(result: Result<T, E>) {
    if let Err(e) = result {
        let message = e.to_string();
        assert!(
            !message.contains('\n'),
            "an error of more than one line: {message:?}"
        );
    }
}

/// The input as the text of one file, as `read_text` would give it: `None`
/// for bytes that are not UTF-8 (refused before any parser sees them).
pub fn text(data: &[u8]) -> Option<&str> {
    std::str::from_utf8(data).ok()
}

/// The input as the texts of two files, cut at the first NUL byte (which no
/// text file seadock reads may hold, so no file's content is lost to the
/// cut): `None` without a NUL or for bytes that are not UTF-8.
pub fn two_texts(data: &[u8]) -> Option<(&str, &str)> {
    let at = data.iter().position(|&b| b == 0)?;
    Some((text(&data[..at])?, text(&data[at + 1..])?))
}
