//! The git revision this workspace was built from (`-dirty` with uncommitted changes to tracked
//! files), which result files, datasets and training logs carry. It knows nothing else; the
//! simulator's fingerprint is `simrun-experiment`'s.

/// The git revision (12 hex digits, `-dirty` when tracked files had uncommitted changes, `unknown`
/// outside a git checkout).
pub const GIT_REVISION: &str = env!("SIMRUN_GIT_REVISION");

#[cfg(test)]
mod tests {
    #[test]
    fn the_revision_is_a_short_hash_or_unknown() {
        let r = super::GIT_REVISION;
        let hash = r.strip_suffix("-dirty").unwrap_or(r);
        assert!(
            r == "unknown" || (hash.len() == 12 && hash.chars().all(|c| c.is_ascii_hexdigit())),
            "{r}"
        );
    }
}
