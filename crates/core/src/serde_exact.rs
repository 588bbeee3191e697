//! serde `deserialize_with` helpers for the fixed-size arrays of seadock's
//! TOML files. serde's own `[T; N]` takes the first `N` elements of a longer
//! array and drops the rest without a word (`image_size = [640, 480, 3]`
//! would pass); these refuse any other length, naming the one they need.

use serde::de::{Deserialize, Deserializer, Error};

/// A list of exactly `N` values.
fn exact_vec<T, E: Error, const N: usize>(values: Vec<T>) -> Result<[T; N], E> {
    let len = values.len();
    values
        .try_into()
        .map_err(|_| E::invalid_length(len, &format!("an array of {N} values").as_str()))
}

/// `[T; N]` from an array of exactly `N` elements.
pub(crate) fn array<'de, D, T, const N: usize>(d: D) -> Result<[T; N], D::Error>
where
    D: Deserializer<'de>,
    T: Deserialize<'de>,
{
    exact_vec(Vec::<T>::deserialize(d)?)
}

/// An optional [`array`].
pub(crate) fn opt_array<'de, D, T, const N: usize>(d: D) -> Result<Option<[T; N]>, D::Error>
where
    D: Deserializer<'de>,
    T: Deserialize<'de>,
{
    Option::<Vec<T>>::deserialize(d)?.map(exact_vec).transpose()
}

/// An optional 3×3 matrix given as three rows of three numbers.
pub(crate) fn opt_matrix3<'de, D>(d: D) -> Result<Option<[[f64; 3]; 3]>, D::Error>
where
    D: Deserializer<'de>,
{
    let Some(rows) = Option::<Vec<Vec<f64>>>::deserialize(d)? else {
        return Ok(None);
    };
    let rows: [Vec<f64>; 3] = exact_vec(rows)?;
    let [a, b, c] = rows;
    Ok(Some([exact_vec(a)?, exact_vec(b)?, exact_vec(c)?]))
}

#[cfg(test)]
mod tests {
    use serde::Deserialize;

    #[derive(Debug, Deserialize)]
    struct T {
        #[serde(deserialize_with = "super::array")]
        size: [u32; 2],
        #[serde(default, deserialize_with = "super::opt_matrix3")]
        rotation: Option<[[f64; 3]; 3]>,
    }

    #[test]
    fn other_lengths_are_refused() {
        let ok: T = toml::from_str("size = [640, 480]").unwrap();
        assert_eq!((ok.size, ok.rotation), ([640, 480], None));
        for bad in [
            "size = [640, 480, 3]",
            "size = [640]",
            "size = [1, 2]\nrotation = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]",
            "size = [1, 2]\nrotation = [[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]",
        ] {
            let e = toml::from_str::<T>(bad).unwrap_err().to_string();
            assert!(e.contains("invalid length"), "{bad}: {e}");
        }
    }
}
