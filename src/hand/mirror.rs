//! Generation of the left hand MJCF as the mirror image of the right one.
//!
//! Mirroring through the palm's x = 0 plane (M = diag(−1, 1, 1)), applied to every
//! attribute that carries a frame:
//! - positions `pos` (x, y, z) → (−x, y, z); segments `fromto` likewise at both ends;
//! - quaternions `quat` (w, x, y, z) → (w, x, −y, −z) (the rotation M R M);
//! - hinge axes `axis` a → (a_x, −a_y, −a_z) (an axial vector: −M a), so that the same
//!   joint angle gives the mirror-image configuration;
//! - everything else (sizes, ranges, gains, inertia diagonals) unchanged.
//!
//! Names: `rh_` → `lh_`. The right file must not use `euler`, `axisangle`, `xyaxes`,
//! `zaxis` or `fullinertia` (they would need their own rules); [`mirror_mjcf`] refuses them.

/// Side-specific sentences of the right file's header and their left-hand versions.
const HEADER_REWRITES: [(&str, &str); 3] = [
    (
        "Shadow Hand E3M5, RIGHT hand, without forearm and wrist.",
        "Shadow Hand E3M5, LEFT hand, without forearm and wrist.\n  GENERATED from models/right_hand.xml by dualgrasp::hand::mirror_mjcf; do not edit.",
    ),
    ("thumb on the +x side for this hand", "thumb on the -x side for this hand"),
    (
        "the left hand file is generated from this one by mirroring through the palm's x = 0 plane.",
        "this file is the right hand mirrored through the palm's x = 0 plane.",
    ),
];

const REFUSED: [&str; 5] = ["euler=", "axisangle=", "xyaxes=", "zaxis=", "fullinertia="];

/// Which components of an attribute's numbers change sign.
fn negated_components(attr: &str) -> Option<&'static [usize]> {
    match attr {
        "pos" => Some(&[0]),
        "fromto" => Some(&[0, 3]),
        "quat" => Some(&[2, 3]),
        "axis" => Some(&[1, 2]),
        _ => None,
    }
}

/// Negates a number written in the file, textually (no reformatting); zero stays as is.
fn negate(token: &str) -> String {
    match token.parse::<f64>() {
        Ok(0.0) => token.to_string(),
        _ => match token.strip_prefix('-') {
            Some(rest) => rest.to_string(),
            None => format!("-{token}"),
        },
    }
}

/// The left hand MJCF generated from the right hand MJCF (see the module doc). Errors
/// name an attribute the mirror rules do not cover.
pub fn mirror_mjcf(right: &str) -> Result<String, String> {
    for bad in REFUSED {
        if let Some(at) = right.find(bad) {
            return Err(format!("attribute `{bad}` at byte {at} has no mirror rule"));
        }
    }
    let mut text = right.to_string();
    for (from, to) in HEADER_REWRITES {
        if !text.contains(from) {
            return Err(format!("header sentence not found: `{from}`"));
        }
        text = text.replace(from, to);
    }
    let text = text.replace("rh_", "lh_");

    let mut out = String::with_capacity(text.len() + 64);
    let mut rest = text.as_str();
    while let Some(eq) = rest.find("=\"") {
        // The attribute name is the identifier just before `="`.
        let name_start = rest[..eq]
            .rfind(|c: char| !(c.is_ascii_alphanumeric() || c == '_'))
            .map_or(0, |i| i + 1);
        let attr = &rest[name_start..eq];
        let value_start = eq + 2;
        let value_len = rest[value_start..]
            .find('"')
            .ok_or("unterminated attribute value")?;
        let value = &rest[value_start..value_start + value_len];
        out.push_str(&rest[..value_start]);
        match negated_components(attr) {
            Some(neg) => {
                let tokens: Vec<&str> = value.split_whitespace().collect();
                let mirrored: Vec<String> = tokens
                    .iter()
                    .enumerate()
                    .map(|(k, t)| {
                        if neg.contains(&k) {
                            negate(t)
                        } else {
                            t.to_string()
                        }
                    })
                    .collect();
                out.push_str(&mirrored.join(" "));
            }
            None => out.push_str(value),
        }
        rest = &rest[value_start + value_len..];
    }
    out.push_str(rest);
    Ok(out)
}
