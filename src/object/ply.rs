//! A small PLY reader: ascii, binary_little_endian and binary_big_endian; vertex x, y, z
//! of any numeric type; faces from the `vertex_indices` (or `vertex_index`) list,
//! fan-triangulated. Other elements and properties are skipped.
use nalgebra::Point3;

#[derive(Debug, Clone, Copy, PartialEq)]
enum Scalar {
    I8,
    U8,
    I16,
    U16,
    I32,
    U32,
    F32,
    F64,
}

impl Scalar {
    fn parse(name: &str) -> Result<Scalar, String> {
        Ok(match name {
            "char" | "int8" => Scalar::I8,
            "uchar" | "uint8" => Scalar::U8,
            "short" | "int16" => Scalar::I16,
            "ushort" | "uint16" => Scalar::U16,
            "int" | "int32" => Scalar::I32,
            "uint" | "uint32" => Scalar::U32,
            "float" | "float32" => Scalar::F32,
            "double" | "float64" => Scalar::F64,
            other => return Err(format!("unknown PLY property type {other:?}")),
        })
    }
    fn size(self) -> usize {
        match self {
            Scalar::I8 | Scalar::U8 => 1,
            Scalar::I16 | Scalar::U16 => 2,
            Scalar::I32 | Scalar::U32 | Scalar::F32 => 4,
            Scalar::F64 => 8,
        }
    }
}

#[derive(Debug)]
enum Property {
    Value(Scalar, String),
    List(Scalar, Scalar, String),
}

#[derive(Debug)]
struct Element {
    name: String,
    count: usize,
    properties: Vec<Property>,
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Encoding {
    Ascii,
    Little,
    Big,
}

/// Where the values come from: whitespace tokens or fixed-size binary numbers.
struct Body<'a> {
    bytes: &'a [u8],
    pos: usize,
    encoding: Encoding,
}

impl Body<'_> {
    fn next(&mut self, t: Scalar) -> Result<f64, String> {
        if self.encoding == Encoding::Ascii {
            while self.pos < self.bytes.len() && self.bytes[self.pos].is_ascii_whitespace() {
                self.pos += 1;
            }
            let start = self.pos;
            while self.pos < self.bytes.len() && !self.bytes[self.pos].is_ascii_whitespace() {
                self.pos += 1;
            }
            if start == self.pos {
                return Err("unexpected end of file in the PLY body".into());
            }
            let tok = std::str::from_utf8(&self.bytes[start..self.pos])
                .map_err(|_| "non-text bytes in an ascii PLY body".to_string())?;
            return tok
                .parse::<f64>()
                .map_err(|_| format!("bad number {tok:?} in the PLY body"));
        }
        let n = t.size();
        if self.pos + n > self.bytes.len() {
            return Err(format!(
                "PLY body truncated at byte {} (file has {} bytes)",
                self.pos,
                self.bytes.len()
            ));
        }
        let mut b = [0u8; 8];
        b[..n].copy_from_slice(&self.bytes[self.pos..self.pos + n]);
        if self.encoding == Encoding::Big {
            b[..n].reverse();
        }
        self.pos += n;
        Ok(match t {
            Scalar::I8 => b[0] as i8 as f64,
            Scalar::U8 => b[0] as f64,
            Scalar::I16 => i16::from_le_bytes([b[0], b[1]]) as f64,
            Scalar::U16 => u16::from_le_bytes([b[0], b[1]]) as f64,
            Scalar::I32 => i32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64,
            Scalar::U32 => u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64,
            Scalar::F32 => f32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64,
            Scalar::F64 => f64::from_le_bytes(b),
        })
    }
}

/// Parses the header: elements and where the body starts.
fn parse_header(bytes: &[u8]) -> Result<(Encoding, Vec<Element>, usize), String> {
    let end = find(bytes, b"end_header").ok_or("not a PLY file: no end_header line")?;
    let mut body = end + b"end_header".len();
    if bytes.get(body) == Some(&b'\r') {
        body += 1;
    }
    if bytes.get(body) == Some(&b'\n') {
        body += 1;
    }
    let header = std::str::from_utf8(&bytes[..end]).map_err(|_| "PLY header is not text")?;
    let mut lines = header.lines();
    if lines.next().map(str::trim) != Some("ply") {
        return Err("not a PLY file: the first line is not \"ply\"".into());
    }
    let mut encoding = None;
    let mut elements: Vec<Element> = Vec::new();
    for line in lines {
        let tok: Vec<&str> = line.split_whitespace().collect();
        match tok.as_slice() {
            ["format", f, ..] => {
                encoding = Some(match *f {
                    "ascii" => Encoding::Ascii,
                    "binary_little_endian" => Encoding::Little,
                    "binary_big_endian" => Encoding::Big,
                    other => return Err(format!("unknown PLY format {other:?}")),
                })
            }
            ["element", name, count] => {
                let count = count
                    .parse()
                    .map_err(|_| format!("bad element count {count:?}"))?;
                elements.push(Element {
                    name: name.to_string(),
                    count,
                    properties: Vec::new(),
                });
            }
            ["property", "list", c, t, name] => {
                let e = elements
                    .last_mut()
                    .ok_or("PLY property before any element")?;
                e.properties.push(Property::List(
                    Scalar::parse(c)?,
                    Scalar::parse(t)?,
                    name.to_string(),
                ));
            }
            ["property", t, name] => {
                let e = elements
                    .last_mut()
                    .ok_or("PLY property before any element")?;
                e.properties
                    .push(Property::Value(Scalar::parse(t)?, name.to_string()));
            }
            [] | ["comment", ..] | ["obj_info", ..] => {}
            _ => return Err(format!("unrecognised PLY header line {line:?}")),
        }
    }
    Ok((
        encoding.ok_or("PLY header has no format line")?,
        elements,
        body,
    ))
}

fn find(hay: &[u8], needle: &[u8]) -> Option<usize> {
    hay.windows(needle.len()).position(|w| w == needle)
}

/// Reads vertices and fan-triangulated faces (indices as in the file, not yet checked).
pub(crate) fn read_ply(bytes: &[u8]) -> Result<(Vec<Point3<f64>>, Vec<[i64; 3]>), String> {
    let (encoding, elements, start) = parse_header(bytes)?;
    let mut body = Body {
        bytes,
        pos: start,
        encoding,
    };
    let mut vertices = Vec::new();
    let mut faces = Vec::new();
    for e in &elements {
        let xyz: Vec<Option<usize>> = e
            .properties
            .iter()
            .map(|p| match p {
                Property::Value(_, n) => ["x", "y", "z"].iter().position(|a| a == n),
                _ => None,
            })
            .collect();
        if e.name == "vertex" && xyz.iter().flatten().count() != 3 {
            return Err("PLY vertex element lacks x, y or z".into());
        }
        let mut polygon = Vec::new();
        for _ in 0..e.count {
            let mut p = [0.0; 3];
            for (prop, axis) in e.properties.iter().zip(&xyz) {
                match prop {
                    Property::Value(t, _) => {
                        let v = body.next(*t)?;
                        if let Some(a) = axis {
                            p[*a] = v;
                        }
                    }
                    Property::List(ct, it, name) => {
                        let n = body.next(*ct)?;
                        if !(0.0..=1e6).contains(&n) || n.fract() != 0.0 {
                            return Err(format!("bad PLY list length {n}"));
                        }
                        polygon.clear();
                        for _ in 0..n as usize {
                            polygon.push(body.next(*it)? as i64);
                        }
                        let is_face = e.name == "face"
                            && (name == "vertex_indices" || name == "vertex_index");
                        if is_face {
                            for k in 1..polygon.len().saturating_sub(1) {
                                faces.push([polygon[0], polygon[k], polygon[k + 1]]);
                            }
                        }
                    }
                }
            }
            if e.name == "vertex" {
                vertices.push(Point3::from(p));
            }
        }
    }
    Ok((vertices, faces))
}

/// An ASCII PLY point cloud of `points`: one `vertex` element with `x y z nx ny nz`
/// (doubles), no faces, each line of `comments` as a header comment. Positions are written
/// in Rust's shortest round-trip form, so reading them back gives the same `f64`s (a cloud
/// read from the file fits the same GPIS); normals, unit vectors, to 6 decimals.
pub fn point_cloud_ply(points: &[super::SurfacePoint], comments: &[&str]) -> String {
    use std::fmt::Write as _;
    let mut s = String::from("ply\nformat ascii 1.0\n");
    for c in comments {
        // A header line ends at a newline; keep each comment on its own line.
        for line in c.lines() {
            let _ = writeln!(s, "comment {line}");
        }
    }
    let _ = write!(
        s,
        "element vertex {}\nproperty double x\nproperty double y\nproperty double z\n\
         property double nx\nproperty double ny\nproperty double nz\nend_header\n",
        points.len()
    );
    for p in points {
        let (x, n) = (p.position, p.normal);
        let _ = writeln!(
            s,
            "{} {} {} {:.6} {:.6} {:.6}",
            x.x, x.y, x.z, n.x, n.y, n.z
        );
    }
    s
}
