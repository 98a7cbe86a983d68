//! The crate docs' quick start is the README's, for this crate and for the Bevy plugin
//! (the repository's root package), so that a reader who tries one tries the other.
//! It reads the plugin's files, outside this package: it runs in the repository only.

/// The lines of the first code block opened by `fence` after the line `heading`, in
/// `text` with `prefix` taken off each line (`"//! "` for crate docs).
fn first_block(text: &str, prefix: &str, heading: &str, fence: &str) -> String {
    let mut lines = text.lines().map(|line| {
        line.strip_prefix(prefix)
            .or_else(|| line.strip_prefix(prefix.trim_end()))
            .unwrap_or(line)
    });
    lines.find(|line| *line == heading).expect("the heading");
    lines.find(|line| *line == fence).expect("the code block");
    lines
        .take_while(|line| *line != "```")
        .collect::<Vec<_>>()
        .join("\n")
}

/// Asserts that the quick start of the crate docs `docs` (the file `path`) is the one of
/// `readme`.
fn assert_same_quick_start(docs: &str, readme: &str, path: &str) {
    assert_eq!(
        first_block(docs, "//! ", "# Quick start", "```"),
        first_block(readme, "", "## Quick start", "```rust"),
        "keep the quick start of {path} and its README.md the same"
    );
}

#[test]
fn the_crate_docs_quick_start_is_the_readmes() {
    assert_same_quick_start(
        include_str!("../src/lib.rs"),
        include_str!("../README.md"),
        "crates/jacobian_ik/src/lib.rs",
    );
}

#[test]
fn the_plugins_crate_docs_quick_start_is_its_readmes() {
    assert_same_quick_start(
        include_str!("../../../src/lib.rs"),
        include_str!("../../../README.md"),
        "src/lib.rs",
    );
}
