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
}
