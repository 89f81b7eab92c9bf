//! Blocks of the README that a report writes, between a pair of marker lines, so that the README's
//! copy of a result cannot go stale: `<!-- NAME begin: written by `COMMAND`, do not edit -->` and
//! `<!-- NAME end -->`.

use anyhow::{Context, Result, bail};
use std::path::Path;

/// The two marker lines of the block `name`, written by `by`.
pub fn markers(name: &str, by: &str) -> (String, String) {
    (
        format!("<!-- {name} begin: written by `{by}`, do not edit -->"),
        format!("<!-- {name} end -->"),
    )
}

/// `text` with the lines between the markers of `name` replaced by `block`; `None` without
/// markers, an error when the begin marker has no end after it.
pub fn replace_block(text: &str, name: &str, by: &str, block: &str) -> Result<Option<String>> {
    let (begin, end) = markers(name, by);
    let Some(b) = text.find(&begin) else {
        return Ok(None);
    };
    let start = b + begin.len();
    let Some(e) = text[start..].find(&end) else {
        bail!("`{begin}` has no `{end}` after it");
    };
    Ok(Some(format!(
        "{}\n\n{block}\n{}",
        &text[..start],
        &text[start + e..]
    )))
}

/// Replace the block `name` of the README at `readme` by `block`; whether the file changed. A
/// README that does not exist or has no such markers is left alone.
pub fn update(readme: &Path, name: &str, by: &str, block: &str) -> Result<bool> {
    let Ok(text) = std::fs::read_to_string(readme) else {
        return Ok(false);
    };
    match replace_block(&text, name, by, block) {
        Ok(Some(new)) if new != text => {
            std::fs::write(readme, new)
                .with_context(|| format!("cannot write {}", readme.display()))?;
            Ok(true)
        }
        Ok(_) => Ok(false),
        Err(e) => bail!("{}: {e}", readme.display()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_block_is_replaced_between_its_markers_only() {
        let by = "simrun table --paper";
        let (begin, end) = markers("table6", by);
        let text = format!("intro\n{begin}\nold table\n{end}\nafter\n");
        let new = replace_block(&text, "table6", by, "| new |\n")
            .unwrap()
            .unwrap();
        assert_eq!(new, format!("intro\n{begin}\n\n| new |\n\n{end}\nafter\n"));
        // Idempotent: a second pass changes nothing.
        assert_eq!(
            replace_block(&new, "table6", by, "| new |\n")
                .unwrap()
                .unwrap(),
            new
        );
        assert!(
            replace_block("no markers here", "table6", by, "x")
                .unwrap()
                .is_none()
        );
        // Another block, or the same name written by another command, is another pair of markers.
        assert!(
            replace_block(&text, "table6-ceiling", by, "x")
                .unwrap()
                .is_none()
        );
        assert!(
            replace_block(&text, "table6", "simrun study", "x")
                .unwrap()
                .is_none()
        );
        let err = replace_block(&format!("{begin}\nno end"), "table6", by, "x").unwrap_err();
        assert!(err.to_string().contains(&end), "{err}");
    }

    #[test]
    fn update_rewrites_a_readme_with_markers_and_leaves_others() {
        let dir = std::env::temp_dir().join(format!("simrun-readme-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let (begin, end) = markers("b", "cmd");
        let with = dir.join("with.md");
        std::fs::write(&with, format!("{begin}\nold\n{end}\n")).unwrap();
        assert!(update(&with, "b", "cmd", "new\n").unwrap());
        assert!(!update(&with, "b", "cmd", "new\n").unwrap());
        assert_eq!(
            std::fs::read_to_string(&with).unwrap(),
            format!("{begin}\n\nnew\n\n{end}\n")
        );
        let without = dir.join("without.md");
        std::fs::write(&without, "plain\n").unwrap();
        assert!(!update(&without, "b", "cmd", "new\n").unwrap());
        assert!(!update(&dir.join("absent.md"), "b", "cmd", "new\n").unwrap());
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
