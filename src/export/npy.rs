//! NumPy `.npy` files holding pickled Python objects, as `np.save` writes a list of dicts or
//! a dict and `np.load(path, allow_pickle=True)` reads them back: the header (magic, version,
//! `{'descr': '|O', 'fortran_order': False, 'shape': …}`) is written and read by `npyz`, the
//! objects are pickled and unpickled by `serde-pickle`.
//!
//! An object array's payload is a pickle of the ndarray itself. `serde-pickle` writes only
//! built-in Python types, so the payload is the pickle of `numpy.array(obj)`: one GLOBAL
//! opcode naming `numpy.array` (stable across numpy 1 and 2), the object as serde-pickle
//! writes it, then TUPLE1 and REDUCE. Unpickling calls `numpy.array(obj)`, which gives a
//! 0-d object array for a dict (so `.item()` returns it, as DexGraspBench reads its files)
//! and a 1-d object array for a list of dicts (indexable, as BimanGrasp reads its dataset).
use std::io::Read;
use std::path::Path;

use anyhow::Context as _;
use serde_pickle::Value;

/// Pickle protocol 3 (Python 3), as serde-pickle writes it by default.
const PROTO: &[u8] = b"\x80\x03";
/// `numpy.array`, the callable the payload is reduced with.
const GLOBAL_NUMPY_ARRAY: &[u8] = b"cnumpy\narray\n";
/// TUPLE1, REDUCE, STOP.
const CALL_AND_STOP: &[u8] = b"\x85R.";

/// Writes `value` as an `.npy` object array of `shape` (`[]` for one object, `[n]` for a list
/// of n).
pub fn write(path: &Path, shape: &[u64], value: &Value) -> anyhow::Result<()> {
    use npyz::WriterBuilder as _;
    let mut out = Vec::new();
    let dtype = npyz::DType::new_scalar("|O".parse().expect("a valid type string"));
    npyz::WriteOptions::new_header_only()
        .dtype(dtype)
        .shape(shape)
        .writer(&mut out)
        .write_header_only()?;
    let pickled = serde_pickle::value_to_vec(value, serde_pickle::SerOptions::new())?;
    // serde-pickle's stream is PROTO 3, the object, STOP: keep the object, call numpy.array on it.
    let body = pickled
        .strip_prefix(PROTO)
        .and_then(|b| b.strip_suffix(b"."))
        .context("serde-pickle wrote an unexpected pickle frame (expected protocol 3)")?;
    out.extend_from_slice(PROTO);
    out.extend_from_slice(GLOBAL_NUMPY_ARRAY);
    out.extend_from_slice(body);
    out.extend_from_slice(CALL_AND_STOP);
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    }
    crate::files::write_atomically(path, &out)
        .with_context(|| format!("cannot write {}", path.display()))
}

/// Reads an `.npy` object array written by [`write`]: its shape and the pickled object.
pub fn read(path: &Path) -> anyhow::Result<(Vec<u64>, Value)> {
    let bytes = std::fs::read(path).with_context(|| format!("cannot read {}", path.display()))?;
    let mut reader = bytes.as_slice();
    let header = npyz::NpyHeader::from_reader(&mut reader)
        .with_context(|| format!("{}: not a NumPy .npy file", path.display()))?;
    if !header.uses_pickled_array() {
        anyhow::bail!(
            "{}: holds a plain array ({}), not pickled objects",
            path.display(),
            header.dtype().descr()
        );
    }
    let mut rest = Vec::new();
    reader.read_to_end(&mut rest)?;
    // `keep_restore_state`: the reduce of numpy.array(obj) is kept as the tuple (obj,).
    let options = serde_pickle::DeOptions::new().keep_restore_state();
    let value = serde_pickle::value_from_slice(&rest, options)
        .with_context(|| format!("{}: the pickled objects do not unpickle", path.display()))?;
    let value = match value {
        Value::Tuple(mut items) if items.len() == 1 => items.pop().expect("one item"),
        other => anyhow::bail!("{}: not written by dualgrasp's exporter (a numpy.array(…) call was expected, got {other:?})", path.display()),
    };
    Ok((header.shape().to_vec(), value))
}

/// A Python dict with string keys, in the given order.
pub fn dict(entries: impl IntoIterator<Item = (String, Value)>) -> Value {
    Value::Dict(
        entries
            .into_iter()
            .map(|(k, v)| (serde_pickle::HashableValue::String(k), v))
            .collect(),
    )
}

/// A list of floats.
pub fn floats(x: &[f64]) -> Value {
    Value::List(x.iter().map(|&v| Value::F64(v)).collect())
}

/// `value[key]` of a dict read back.
pub fn get<'a>(value: &'a Value, key: &str) -> anyhow::Result<&'a Value> {
    match value {
        Value::Dict(d) => d
            .get(&serde_pickle::HashableValue::String(key.into()))
            .with_context(|| format!("no key {key:?}")),
        other => anyhow::bail!("expected a dict with {key:?}, got {other:?}"),
    }
}

/// A float read back (ints accepted).
pub fn as_f64(value: &Value) -> anyhow::Result<f64> {
    match value {
        Value::F64(x) => Ok(*x),
        Value::I64(i) => Ok(*i as f64),
        other => anyhow::bail!("expected a number, got {other:?}"),
    }
}

/// A list of floats read back.
pub fn as_floats(value: &Value) -> anyhow::Result<Vec<f64>> {
    match value {
        Value::List(items) | Value::Tuple(items) => items.iter().map(as_f64).collect(),
        other => anyhow::bail!("expected a list of numbers, got {other:?}"),
    }
}

/// Writes a mesh as Wavefront OBJ with every coordinate at full precision (Rust's shortest
/// round-trip decimal), so a reader gets the same numbers back.
pub fn write_obj(path: &Path, mesh: &crate::object::Mesh) -> anyhow::Result<()> {
    let mut s = String::with_capacity(mesh.vertices.len() * 60 + mesh.faces.len() * 24);
    for v in &mesh.vertices {
        s.push_str(&format!("v {:?} {:?} {:?}\n", v.x, v.y, v.z));
    }
    for f in &mesh.faces {
        s.push_str(&format!("f {} {} {}\n", f[0] + 1, f[1] + 1, f[2] + 1));
    }
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    }
    crate::files::write_atomically(path, s.as_bytes())
        .with_context(|| format!("cannot write {}", path.display()))
}
