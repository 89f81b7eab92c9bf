//! Fixed-length arrays read strictly from world and suite files and ONNX sidecars: `[min, max]`
//! must have exactly two values. serde's arrays take the first `N` values of a longer list and drop
//! the rest silently, so `altitude = [2, 6, 40]` would read as `[2, 6]`.

use serde::Deserialize;

/// Exactly `N` values (`#[serde(deserialize_with = "exactly")]`).
pub fn exactly<'de, D, T, const N: usize>(d: D) -> Result<[T; N], D::Error>
where
    D: serde::Deserializer<'de>,
    T: Deserialize<'de>,
{
    let v: Vec<T> = Vec::deserialize(d)?;
    let n = v.len();
    v.try_into().map_err(|_| {
        serde::de::Error::custom(format!("expected a list of exactly {N} values, got {n}"))
    })
}

/// [`exactly`] for an optional field (give it `#[serde(default)]` too).
pub fn exactly_opt<'de, D, T, const N: usize>(d: D) -> Result<Option<[T; N]>, D::Error>
where
    D: serde::Deserializer<'de>,
    T: Deserialize<'de>,
{
    match Option::<Vec<T>>::deserialize(d)? {
        None => Ok(None),
        Some(v) => {
            let n = v.len();
            v.try_into().map(Some).map_err(|_| {
                serde::de::Error::custom(format!("expected a list of exactly {N} values, got {n}"))
            })
        }
    }
}

#[cfg(test)]
mod tests {
    #[derive(serde::Deserialize, Debug)]
    struct T {
        #[serde(deserialize_with = "super::exactly")]
        pair: [f32; 2],
        #[serde(default, deserialize_with = "super::exactly_opt")]
        maybe: Option<[usize; 2]>,
    }

    #[test]
    fn a_list_of_another_length_is_an_error_naming_both_lengths() {
        let t: T = toml::from_str("pair = [1, 2]").unwrap();
        assert_eq!((t.pair, t.maybe), ([1.0, 2.0], None));
        let t: T = toml::from_str("pair = [1, 2]\nmaybe = [3, 4]").unwrap();
        assert_eq!(t.maybe, Some([3, 4]));
        for (text, got) in [
            ("pair = [1, 2, 3]", 3),
            ("pair = [1]", 1),
            ("pair = [1, 2]\nmaybe = [3, 4, 5]", 3),
        ] {
            let e = toml::from_str::<T>(text).unwrap_err().to_string();
            assert!(
                e.contains(&format!("exactly 2 values, got {got}")),
                "{text}: {e}"
            );
        }
    }
}
