//! The tiny protobuf subset carvib needs: the `carvib.Scalar` message (`double value = 1;`)
//! and its `FileDescriptorSet` (the MCAP schema data), encoded by hand (no codegen, no deps).

/// Schema name of scalar channels (MCAP schema name = protobuf full message name).
pub const SCALAR_SCHEMA_NAME: &str = "carvib.Scalar";

fn varint(out: &mut Vec<u8>, mut v: u64) {
    while v >= 0x80 {
        out.push((v as u8) | 0x80);
        v >>= 7;
    }
    out.push(v as u8);
}

fn key(out: &mut Vec<u8>, field: u32, wire: u8) {
    varint(out, ((field as u64) << 3) | wire as u64);
}

fn bytes_field(out: &mut Vec<u8>, field: u32, data: &[u8]) {
    key(out, field, 2);
    varint(out, data.len() as u64);
    out.extend_from_slice(data);
}

fn varint_field(out: &mut Vec<u8>, field: u32, v: u64) {
    key(out, field, 0);
    varint(out, v);
}

/// `google.protobuf.FileDescriptorSet` describing `carvib/scalar.proto`:
///
/// ```proto
/// syntax = "proto3";
/// package carvib;
/// // One sample of a scalar signal; the sample time is the MCAP log_time.
/// message Scalar { double value = 1; }
/// ```
pub fn scalar_descriptor_set() -> Vec<u8> {
    // FieldDescriptorProto: name=1, number=3, label=4, type=5, json_name=10
    let mut field = Vec::new();
    bytes_field(&mut field, 1, b"value");
    varint_field(&mut field, 3, 1);
    varint_field(&mut field, 4, 1); // LABEL_OPTIONAL
    varint_field(&mut field, 5, 1); // TYPE_DOUBLE
    bytes_field(&mut field, 10, b"value");
    // DescriptorProto: name=1, field=2
    let mut msg = Vec::new();
    bytes_field(&mut msg, 1, b"Scalar");
    bytes_field(&mut msg, 2, &field);
    // FileDescriptorProto: name=1, package=2, message_type=4, syntax=12
    let mut file = Vec::new();
    bytes_field(&mut file, 1, b"carvib/scalar.proto");
    bytes_field(&mut file, 2, b"carvib");
    bytes_field(&mut file, 4, &msg);
    bytes_field(&mut file, 12, b"proto3");
    // FileDescriptorSet: file=1
    let mut set = Vec::new();
    bytes_field(&mut set, 1, &file);
    set
}

/// Encode a `carvib.Scalar`. The field is always written (9 bytes), even for 0.0.
#[inline]
pub fn encode_scalar(value: f64) -> [u8; 9] {
    let mut b = [0u8; 9];
    b[0] = 0x09; // field 1, wire type 1 (64-bit)
    b[1..].copy_from_slice(&value.to_le_bytes());
    b
}

/// Decode a `carvib.Scalar` (tolerates omitted/repeated fields and unknown fields).
pub fn decode_scalar(mut data: &[u8]) -> Option<f64> {
    if data.len() == 9 && data[0] == 0x09 {
        return Some(f64::from_le_bytes(data[1..9].try_into().ok()?));
    }
    let mut value = 0.0; // proto3 default
    while !data.is_empty() {
        let (k, n) = read_varint(data)?;
        data = &data[n..];
        let (field, wire) = (k >> 3, (k & 7) as u8);
        match wire {
            0 => data = &data[read_varint(data)?.1..],
            1 => {
                let v = data.get(..8)?;
                if field == 1 {
                    value = f64::from_le_bytes(v.try_into().ok()?);
                }
                data = &data[8..];
            }
            2 => {
                let (len, n) = read_varint(data)?;
                data = data.get(n + len as usize..)?;
            }
            5 => data = data.get(4..)?,
            _ => return None,
        }
    }
    Some(value)
}

// ---- Descriptors of the grouped channels and of `/tf` -------------------------------
//
// Hand-written rather than `prost`/`prost-types`: the grouped messages' fields are the
// scene's sensors, known only at run time, so prost's derive (compile-time messages) does not
// apply; prost-types would only type the ~30 lines of descriptor below, for two crates more.
// The encoding is checked against Google's protobuf runtime and Foxglove's own compiled
// schemas (tests/python/decode_topics.py, `foxglove-schemas-protobuf`).

const TYPE_DOUBLE: u64 = 1;
const TYPE_INT32: u64 = 5;
const TYPE_INT64: u64 = 3;
const TYPE_STRING: u64 = 9;
const TYPE_MESSAGE: u64 = 11;
const LABEL_OPTIONAL: u64 = 1;
const LABEL_REPEATED: u64 = 3;

/// A `FieldDescriptorProto`: name, number, label, type, type_name (messages), json_name.
fn field_descriptor(name: &str, number: u32, label: u64, ty: u64, type_name: &str) -> Vec<u8> {
    let mut f = Vec::new();
    bytes_field(&mut f, 1, name.as_bytes());
    varint_field(&mut f, 3, number as u64);
    varint_field(&mut f, 4, label);
    varint_field(&mut f, 5, ty);
    if !type_name.is_empty() {
        bytes_field(&mut f, 6, type_name.as_bytes());
    }
    bytes_field(&mut f, 10, name.as_bytes());
    f
}

/// A `DescriptorProto` named `name` with the given encoded fields.
fn message_descriptor(name: &str, fields: &[Vec<u8>]) -> Vec<u8> {
    let mut m = Vec::new();
    bytes_field(&mut m, 1, name.as_bytes());
    for f in fields {
        bytes_field(&mut m, 2, f);
    }
    m
}

/// A `FileDescriptorProto` (proto3) of `messages` in `package`, importing `deps`.
fn file_descriptor(name: &str, package: &str, deps: &[&str], messages: &[Vec<u8>]) -> Vec<u8> {
    let mut file = Vec::new();
    bytes_field(&mut file, 1, name.as_bytes());
    bytes_field(&mut file, 2, package.as_bytes());
    for d in deps {
        bytes_field(&mut file, 3, d.as_bytes());
    }
    for m in messages {
        bytes_field(&mut file, 4, m);
    }
    bytes_field(&mut file, 12, b"proto3");
    file
}

/// `FileDescriptorSet` of one message `carvib.<message>` with a `double` field per name,
/// numbered 1, 2, … in order (the grouped channels and their envelopes).
pub fn doubles_descriptor_set(message: &str, fields: &[String]) -> Vec<u8> {
    let fs: Vec<Vec<u8>> = fields
        .iter()
        .enumerate()
        .map(|(i, n)| field_descriptor(n, i as u32 + 1, LABEL_OPTIONAL, TYPE_DOUBLE, ""))
        .collect();
    let file = file_descriptor(
        &format!("carvib/{message}.proto"),
        "carvib",
        &[],
        &[message_descriptor(message, &fs)],
    );
    let mut set = Vec::new();
    bytes_field(&mut set, 1, &file);
    set
}

/// Appends a message of `double` fields 1, 2, … holding `values` (every field written, 0.0
/// too, so each sample has the same size and a reader needs no defaults).
pub fn encode_doubles(out: &mut Vec<u8>, values: &[f64]) {
    for (i, v) in values.iter().enumerate() {
        key(out, i as u32 + 1, 1);
        out.extend_from_slice(&v.to_le_bytes());
    }
}

/// Decodes a message of `double` fields into `values` (field k into `values[k − 1]`; fields
/// not in the message are 0.0, the proto3 default; unknown fields are skipped). `None` for
/// bytes that are not such a message.
pub fn decode_doubles(mut data: &[u8], values: &mut [f64]) -> Option<()> {
    values.iter_mut().for_each(|v| *v = 0.0);
    while !data.is_empty() {
        let (k, n) = read_varint(data)?;
        data = &data[n..];
        let (field, wire) = (k >> 3, (k & 7) as u8);
        match wire {
            0 => data = &data[read_varint(data)?.1..],
            1 => {
                let v = data.get(..8)?;
                if let Some(slot) = (field as usize)
                    .checked_sub(1)
                    .and_then(|i| values.get_mut(i))
                {
                    *slot = f64::from_le_bytes(v.try_into().ok()?);
                }
                data = &data[8..];
            }
            2 => {
                let (len, n) = read_varint(data)?;
                data = data.get(n + len as usize..)?;
            }
            5 => data = data.get(4..)?,
            _ => return None,
        }
    }
    Some(())
}

/// Schema name of `/tf` (Foxglove's well-known type).
pub const FRAME_TRANSFORMS_SCHEMA_NAME: &str = "foxglove.FrameTransforms";

/// `FileDescriptorSet` of `foxglove.FrameTransforms` as Foxglove defines it
/// (`foxglove/FrameTransform.proto` of the foxglove schemas, field numbers checked against
/// the published compiled schemas), with `google.protobuf.Timestamp`.
pub fn frame_transforms_descriptor_set() -> Vec<u8> {
    let d = |n: &str, k: u32| field_descriptor(n, k, LABEL_OPTIONAL, TYPE_DOUBLE, "");
    let timestamp = file_descriptor(
        "google/protobuf/timestamp.proto",
        "google.protobuf",
        &[],
        &[message_descriptor(
            "Timestamp",
            &[
                field_descriptor("seconds", 1, LABEL_OPTIONAL, TYPE_INT64, ""),
                field_descriptor("nanos", 2, LABEL_OPTIONAL, TYPE_INT32, ""),
            ],
        )],
    );
    let m = |n: &str, k: u32, t: &str| field_descriptor(n, k, LABEL_OPTIONAL, TYPE_MESSAGE, t);
    let s = |n: &str, k: u32| field_descriptor(n, k, LABEL_OPTIONAL, TYPE_STRING, "");
    let foxglove = file_descriptor(
        "foxglove/FrameTransforms.proto",
        "foxglove",
        &["google/protobuf/timestamp.proto"],
        &[
            message_descriptor("Vector3", &[d("x", 1), d("y", 2), d("z", 3)]),
            message_descriptor("Quaternion", &[d("x", 1), d("y", 2), d("z", 3), d("w", 4)]),
            message_descriptor(
                "FrameTransform",
                &[
                    m("timestamp", 1, ".google.protobuf.Timestamp"),
                    s("parent_frame_id", 2),
                    s("child_frame_id", 3),
                    m("translation", 4, ".foxglove.Vector3"),
                    m("rotation", 5, ".foxglove.Quaternion"),
                ],
            ),
            message_descriptor(
                "FrameTransforms",
                &[field_descriptor(
                    "transforms",
                    1,
                    LABEL_REPEATED,
                    TYPE_MESSAGE,
                    ".foxglove.FrameTransform",
                )],
            ),
        ],
    );
    let mut set = Vec::new();
    bytes_field(&mut set, 1, &timestamp);
    bytes_field(&mut set, 1, &foxglove);
    set
}

/// One `foxglove.FrameTransform`: the pose of `child_frame_id` in `parent_frame_id` at
/// `timestamp_ns` (log time, ns since the Unix epoch or since the run's start).
#[derive(Debug, Clone, PartialEq)]
pub struct FrameTransform {
    pub parent_frame_id: String,
    pub child_frame_id: String,
    /// Translation [m].
    pub translation: [f64; 3],
    /// Unit quaternion [x, y, z, w].
    pub rotation: [f64; 4],
    pub timestamp_ns: u64,
}

/// Encodes a `foxglove.FrameTransforms` message holding `transforms`, in order.
pub fn encode_frame_transforms(transforms: &[FrameTransform]) -> Vec<u8> {
    let mut out = Vec::with_capacity(transforms.len() * 110);
    let mut t = Vec::with_capacity(128);
    let mut sub = Vec::with_capacity(40);
    for f in transforms {
        t.clear();
        sub.clear();
        varint_field(&mut sub, 1, f.timestamp_ns / 1_000_000_000);
        varint_field(&mut sub, 2, f.timestamp_ns % 1_000_000_000);
        bytes_field(&mut t, 1, &sub);
        bytes_field(&mut t, 2, f.parent_frame_id.as_bytes());
        bytes_field(&mut t, 3, f.child_frame_id.as_bytes());
        sub.clear();
        encode_doubles(&mut sub, &f.translation);
        bytes_field(&mut t, 4, &sub);
        sub.clear();
        encode_doubles(&mut sub, &f.rotation);
        bytes_field(&mut t, 5, &sub);
        bytes_field(&mut out, 1, &t);
    }
    out
}

/// Splits a message into (field, wire type, payload): the varint value's bytes, the 8 or 4
/// fixed bytes, or a length-delimited field's content.
fn fields(mut data: &[u8]) -> Option<Vec<(u64, u8, &[u8])>> {
    let mut out = Vec::new();
    while !data.is_empty() {
        let (k, n) = read_varint(data)?;
        data = &data[n..];
        let (field, wire) = (k >> 3, (k & 7) as u8);
        let len = match wire {
            0 => read_varint(data)?.1,
            1 => 8,
            2 => {
                let (len, n) = read_varint(data)?;
                data = data.get(n..)?;
                usize::try_from(len).ok()?
            }
            5 => 4,
            _ => return None,
        };
        out.push((field, wire, data.get(..len)?));
        data = &data[len..];
    }
    Some(out)
}

/// Decodes a `foxglove.FrameTransforms` message (`None` for bytes that are not one).
pub fn decode_frame_transforms(data: &[u8]) -> Option<Vec<FrameTransform>> {
    let mut out = Vec::new();
    for (field, wire, t) in fields(data)? {
        if field != 1 || wire != 2 {
            continue;
        }
        let mut f = FrameTransform {
            parent_frame_id: String::new(),
            child_frame_id: String::new(),
            translation: [0.0; 3],
            rotation: [0.0; 4],
            timestamp_ns: 0,
        };
        for (k, w, v) in fields(t)? {
            match (k, w) {
                (1, 2) => {
                    for (k, w, v) in fields(v)? {
                        if w == 0 {
                            let x = read_varint(v)?.0;
                            match k {
                                1 => f.timestamp_ns += x.checked_mul(1_000_000_000)?,
                                2 => f.timestamp_ns += x,
                                _ => {}
                            }
                        }
                    }
                }
                (2, 2) => f.parent_frame_id = String::from_utf8(v.to_vec()).ok()?,
                (3, 2) => f.child_frame_id = String::from_utf8(v.to_vec()).ok()?,
                (4, 2) => decode_doubles(v, &mut f.translation)?,
                (5, 2) => decode_doubles(v, &mut f.rotation)?,
                _ => {}
            }
        }
        out.push(f);
    }
    Some(out)
}

fn read_varint(data: &[u8]) -> Option<(u64, usize)> {
    let mut v = 0u64;
    for (i, &b) in data.iter().enumerate().take(10) {
        v |= ((b & 0x7f) as u64) << (7 * i);
        if b < 0x80 {
            return Some((v, i + 1));
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn roundtrip() {
        for v in [0.0, -1.5, 1e300, f64::MIN_POSITIVE] {
            assert_eq!(decode_scalar(&encode_scalar(v)), Some(v));
        }
        assert_eq!(decode_scalar(&[]), Some(0.0));
        // unknown varint field 2 then value
        let mut d = vec![0x10, 0x05];
        d.extend_from_slice(&encode_scalar(2.0));
        assert_eq!(decode_scalar(&d), Some(2.0));
        assert_eq!(decode_scalar(&[0x09, 1, 2]), None);
    }

    #[test]
    fn doubles_and_transforms_roundtrip() {
        let v = [1.5, 0.0, -2e-300, 7.0];
        let mut b = Vec::new();
        encode_doubles(&mut b, &v);
        assert_eq!(b.len(), 4 * 9);
        let mut back = [9.0; 4];
        decode_doubles(&b, &mut back).unwrap();
        assert_eq!(back, v);
        let t = vec![FrameTransform {
            parent_frame_id: "world".into(),
            child_frame_id: "front_body".into(),
            translation: [0.1, -0.2, 0.3],
            rotation: [0.0, 0.0, 0.0, 1.0],
            timestamp_ns: 1_797_500_000_123_456_789,
        }];
        assert_eq!(
            decode_frame_transforms(&encode_frame_transforms(&t)),
            Some(t)
        );
    }
}
