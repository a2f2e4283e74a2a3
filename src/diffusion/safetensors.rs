//! The safetensors file format, for f32 tensors: an 8-byte little-endian header length, a
//! JSON header `{"name": {"dtype": "F32", "shape": [...], "data_offsets": [begin, end]}, …}`
//! (an optional `"__metadata__"` entry of strings), then the tensors' bytes, little-endian.
//!
//! [`write`] lays the file out as the `safetensors` crate (which candle used) does for f32
//! tensors: the tensors in name order, the header compact JSON in that order, padded with
//! spaces to a multiple of 8 bytes. So the same tensors give the same bytes either way.
use std::collections::BTreeMap;

use super::net::Tensor;

/// Why a file could not be read.
#[derive(Debug, thiserror::Error)]
pub enum SafetensorsError {
    #[error("not a safetensors file: {0}")]
    Format(String),
    #[error("tensor {name}: dtype {dtype}, only F32 is read")]
    Dtype { name: String, dtype: String },
}

/// The tensors of a safetensors file, by name.
pub fn read(bytes: &[u8]) -> Result<BTreeMap<String, Tensor>, SafetensorsError> {
    let bad = |s: &str| SafetensorsError::Format(s.to_string());
    if bytes.len() < 8 {
        return Err(bad("shorter than its 8-byte header length"));
    }
    let n = u64::from_le_bytes(bytes[..8].try_into().expect("8 bytes"));
    let data_start = 8usize
        .checked_add(usize::try_from(n).map_err(|_| bad("header length too large"))?)
        .filter(|&e| e <= bytes.len())
        .ok_or_else(|| bad("header longer than the file"))?;
    let header: serde_json::Map<String, serde_json::Value> =
        serde_json::from_slice(&bytes[8..data_start])
            .map_err(|e| SafetensorsError::Format(format!("header: {e}")))?;
    let data = &bytes[data_start..];
    let mut out = BTreeMap::new();
    let mut spans = Vec::new();
    for (name, info) in &header {
        if name == "__metadata__" {
            continue;
        }
        let field = |k: &str| {
            info.get(k)
                .ok_or_else(|| SafetensorsError::Format(format!("tensor {name}: no {k}")))
        };
        let dtype = field("dtype")?
            .as_str()
            .ok_or_else(|| bad("dtype is not a string"))?;
        if dtype != "F32" {
            return Err(SafetensorsError::Dtype {
                name: name.clone(),
                dtype: dtype.to_string(),
            });
        }
        let numbers = |v: &serde_json::Value| -> Option<Vec<usize>> {
            v.as_array()?
                .iter()
                .map(|x| x.as_u64().and_then(|x| usize::try_from(x).ok()))
                .collect()
        };
        let shape = numbers(field("shape")?)
            .ok_or_else(|| SafetensorsError::Format(format!("tensor {name}: bad shape")))?;
        let offsets = numbers(field("data_offsets")?)
            .filter(|o| o.len() == 2 && o[0] <= o[1] && o[1] <= data.len())
            .ok_or_else(|| SafetensorsError::Format(format!("tensor {name}: bad data_offsets")))?;
        let count = shape
            .iter()
            .try_fold(1usize, |a, &d| a.checked_mul(d))
            .filter(|c| c.checked_mul(4) == Some(offsets[1] - offsets[0]))
            .ok_or_else(|| {
                SafetensorsError::Format(format!("tensor {name}: shape and size disagree"))
            })?;
        let values: Vec<f32> = data[offsets[0]..offsets[1]]
            .chunks_exact(4)
            .map(|b| f32::from_le_bytes(b.try_into().expect("4 bytes")))
            .collect();
        debug_assert_eq!(values.len(), count);
        spans.push((offsets[0], offsets[1]));
        out.insert(name.clone(), Tensor::new(shape, values));
    }
    spans.sort();
    if spans.windows(2).any(|w| w[0].1 > w[1].0) {
        return Err(bad("tensors overlap"));
    }
    Ok(out)
}

/// The safetensors bytes of `tensors` (f32, in name order).
pub fn write(tensors: &BTreeMap<String, Tensor>) -> Vec<u8> {
    let mut header = String::from("{");
    let mut offset = 0usize;
    for (i, (name, t)) in tensors.iter().enumerate() {
        let end = offset + 4 * t.data.len();
        if i > 0 {
            header.push(',');
        }
        header.push_str(&serde_json::to_string(name).expect("a string serialises"));
        header.push_str(":{\"dtype\":\"F32\",\"shape\":");
        header.push_str(&serde_json::to_string(&t.shape).expect("numbers serialise"));
        header.push_str(&format!(",\"data_offsets\":[{offset},{end}]}}"));
        offset = end;
    }
    header.push('}');
    while (8 + header.len()) % 8 != 0 {
        header.push(' ');
    }
    let mut out = Vec::with_capacity(8 + header.len() + offset);
    out.extend_from_slice(&(header.len() as u64).to_le_bytes());
    out.extend_from_slice(header.as_bytes());
    for t in tensors.values() {
        for v in &t.data {
            out.extend_from_slice(&v.to_le_bytes());
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> BTreeMap<String, Tensor> {
        let mut m = BTreeMap::new();
        m.insert(
            "b.weight".to_string(),
            Tensor::new(
                vec![2, 3],
                vec![1.0, -2.5, 3.25, 0.0, f32::MIN_POSITIVE, -0.0],
            ),
        );
        m.insert("a.bias".to_string(), Tensor::new(vec![2], vec![0.5, 7.0]));
        m
    }

    #[test]
    fn written_tensors_read_back_bit_for_bit() {
        let bytes = write(&sample());
        let n = u64::from_le_bytes(bytes[..8].try_into().unwrap()) as usize;
        assert_eq!((8 + n) % 8, 0, "the header padded to 8 bytes");
        let header = std::str::from_utf8(&bytes[8..8 + n]).unwrap();
        assert!(
            header.starts_with(r#"{"a.bias":{"dtype":"F32","shape":[2],"data_offsets":[0,8]},"b.weight":{"dtype":"F32","shape":[2,3],"data_offsets":[8,32]}}"#),
            "{header}"
        );
        let back = read(&bytes).unwrap();
        for (k, t) in sample() {
            assert_eq!(back[&k].shape, t.shape);
            let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&back[&k].data), bits(&t.data), "{k}");
        }
    }

    /// A file candle-core 0.11 wrote (`candle_core::safetensors::save`, before this reader
    /// replaced it): the same tensors read back, and written again to the same bytes, so
    /// models and checkpoints written by the earlier program still load.
    #[test]
    fn a_file_written_by_candle_reads_and_writes_back_to_the_same_bytes() {
        let bytes = include_bytes!("../../tests/fixtures/safetensors/candle_0_11.safetensors");
        let t = read(bytes).unwrap();
        assert_eq!(
            t.keys().collect::<Vec<_>>(),
            ["layer.bias", "layer.weight", "m/z"]
        );
        assert_eq!(t["layer.bias"].shape, [2]);
        assert_eq!(t["layer.bias"].data, [0.5, 7.0]);
        assert_eq!(t["layer.weight"].shape, [2, 3]);
        assert_eq!(t["layer.weight"].data, [1.0, -2.5, 3.25, 0.0, 1e-38, -0.0]);
        assert!(t["layer.weight"].data[5].is_sign_negative());
        assert_eq!(t["m/z"].shape, [1, 2, 2]);
        assert_eq!(
            t["m/z"].data,
            [f32::MAX, f32::MIN_POSITIVE, -1.0e-45, 123456.79]
        );
        assert_eq!(write(&t), bytes.as_slice());
    }

    #[test]
    fn damaged_or_foreign_files_are_refused() {
        let good = write(&sample());
        assert!(read(&good[..7]).is_err());
        assert!(read(&good[..good.len() - 4]).is_err(), "truncated data");
        assert!(
            read(b"\x04\0\0\0\0\0\0\0{}").is_err(),
            "header past the end"
        );
        let f16 = br#"{"x":{"dtype":"F16","shape":[1],"data_offsets":[0,2]}}"#;
        let mut b = (f16.len() as u64).to_le_bytes().to_vec();
        b.extend_from_slice(f16);
        b.extend_from_slice(&[0, 0]);
        assert!(matches!(read(&b), Err(SafetensorsError::Dtype { .. })));
        // A metadata entry is skipped.
        let meta = br#"{"__metadata__":{"format":"pt"},"x":{"dtype":"F32","shape":[],"data_offsets":[0,4]}}"#;
        let mut b = (meta.len() as u64).to_le_bytes().to_vec();
        b.extend_from_slice(meta);
        b.extend_from_slice(&1.5f32.to_le_bytes());
        let t = read(&b).unwrap();
        assert_eq!((t.len(), t["x"].data.as_slice()), (1, [1.5f32].as_slice()));
    }
}
