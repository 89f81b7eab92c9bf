//! Blocks of the README and of the user guide (`docs/src/*.md`) that a report writes, between a pair
//! of marker lines, so that a copy of a result cannot go stale: `<!-- NAME begin: written by
//! `COMMAND`, do not edit -->` and `<!-- NAME end -->`. Every document of a repository
//! ([`documents`]) that holds a block's markers gets the block; links in a block are written
//! relative to its document's folder ([`relative`]).

use anyhow::{Context, Result, bail};
use std::path::{Component, Path, PathBuf};

/// The documents of the repository at `root` that may hold blocks: `README.md` and the guide's
/// chapters, `docs/src/*.md`, in name order (those that exist).
pub fn documents(root: &Path) -> Vec<PathBuf> {
    let mut out: Vec<PathBuf> = vec![root.join("README.md")];
    let mut chapters: Vec<PathBuf> = std::fs::read_dir(root.join("docs/src"))
        .into_iter()
        .flatten()
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|x| x == "md"))
        .collect();
    chapters.sort();
    out.extend(chapters);
    out.retain(|p| p.is_file());
    out
}

/// The path of `to` as a link from a document in the folder `from` (both relative to the same
/// root, or both absolute): `results` from `docs/src` is `../../results`; `.` for the folder
/// itself.
pub fn relative(from: &Path, to: &Path) -> String {
    let parts = |p: &Path| -> Vec<String> {
        p.components()
            .filter(|c| !matches!(c, Component::CurDir))
            .map(|c| c.as_os_str().to_string_lossy().into_owned())
            .collect()
    };
    let (f, t) = (parts(from), parts(to));
    let common = f.iter().zip(&t).take_while(|(a, b)| a == b).count();
    let mut out: Vec<String> = vec!["..".into(); f.len() - common];
    out.extend(t[common..].iter().cloned());
    if out.is_empty() {
        ".".into()
    } else {
        out.join("/")
    }
}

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
    fn links_are_relative_to_the_document_folder() {
        assert_eq!(relative(Path::new(""), Path::new("results")), "results");
        assert_eq!(relative(Path::new("."), Path::new("results")), "results");
        assert_eq!(
            relative(Path::new("docs/src"), Path::new("results")),
            "../../results"
        );
        assert_eq!(relative(Path::new("docs/src"), Path::new("docs/src")), ".");
        assert_eq!(relative(Path::new("a/b"), Path::new("a/c/d")), "../c/d");
    }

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
