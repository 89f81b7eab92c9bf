//! One estimator of a population (a study's, a grid's): a label, a method and, for a learned
//! method, its weights file, written `METHOD`, `METHOD@WEIGHTS` or `LABEL=METHOD[@WEIGHTS]`, so
//! that the open-loop evaluation and a grid of flights name the same estimators the same way.

use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// One estimator of a study's population: a label, a method and its weights (learned methods).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Estimator {
    pub label: String,
    pub method: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub weights: Option<PathBuf>,
}

impl std::str::FromStr for Estimator {
    type Err = String;
    /// `METHOD`, `METHOD@WEIGHTS` or `LABEL=METHOD[@WEIGHTS]` (the label defaults to the method,
    /// with the weights file's stem when there is one).
    fn from_str(s: &str) -> Result<Self, String> {
        let (label, rest) = match s.split_once('=') {
            Some((l, r)) if !l.is_empty() && !l.contains(':') => (Some(l), r),
            _ => (None, s),
        };
        let (method, weights) = match rest.split_once('@') {
            Some((m, w)) if !w.is_empty() => (m, Some(PathBuf::from(w))),
            Some(_) => return Err(format!("estimator `{s}`: no weights file after `@`")),
            None => (rest, None),
        };
        if method.is_empty() {
            return Err(format!(
                "estimator `{s}`: give METHOD, METHOD@WEIGHTS or LABEL=METHOD[@WEIGHTS]"
            ));
        }
        let label = match (label, &weights) {
            (Some(l), _) => l.to_string(),
            (None, Some(w)) => format!(
                "{method}@{}",
                w.file_stem().map_or("?".into(), |f| f.to_string_lossy())
            ),
            (None, None) => method.to_string(),
        };
        Ok(Estimator {
            label,
            method: method.to_string(),
            weights,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    #[test]
    fn estimators_parse_with_labels_and_weights() {
        let e: Estimator = "depth255:noise=0.5".parse().unwrap();
        assert_eq!((e.label.as_str(), e.weights), ("depth255:noise=0.5", None));
        let e: Estimator = "ours@results/models/epoch2/ours.bin".parse().unwrap();
        assert_eq!(e.label, "ours@ours");
        assert_eq!(e.method, "ours");
        assert_eq!(
            e.weights.unwrap(),
            Path::new("results/models/epoch2/ours.bin")
        );
        let e: Estimator = "ours-2ep=ours@results/models/epoch2/ours.bin"
            .parse()
            .unwrap();
        assert_eq!((e.label.as_str(), e.method.as_str()), ("ours-2ep", "ours"));
        assert!("ours@".parse::<Estimator>().is_err());
        assert!("x=".parse::<Estimator>().is_err());
    }
}
