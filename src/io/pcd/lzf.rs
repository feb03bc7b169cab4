//! LZF decompression, as PCL's `binary_compressed` PCD data uses it.

/// LZF turns at most 3 input bytes into 264 output bytes (a back reference
/// of the longest length): a raw size beyond 88 times the compressed block
/// cannot be what the block holds.
pub(super) const LZF_MAX_RATIO: u64 = 88;

/// LZF (liblzf, as PCL uses it): a control byte below 32 copies that many
/// plus one literal bytes; otherwise its top 3 bits (7: plus the next byte)
/// plus 2 is a length to copy from `1 + (low 5 bits << 8 | next byte)` bytes
/// back. The output must come out exactly `expected` bytes long.
pub(super) fn lzf_decompress(
    input: &[u8],
    expected: usize,
) -> std::result::Result<Vec<u8>, String> {
    // Never more than LZF can make of the input, whatever `expected` says.
    let mut out =
        Vec::with_capacity(expected.min(input.len().saturating_mul(LZF_MAX_RATIO as usize)));
    let mut ip = 0;
    while ip < input.len() {
        let ctrl = input[ip] as usize;
        ip += 1;
        if ctrl < 32 {
            let len = ctrl + 1;
            if ip + len > input.len() {
                return Err(format!("literal run of {len} bytes passes the end"));
            }
            out.extend_from_slice(&input[ip..ip + len]);
            ip += len;
        } else {
            let mut len = ctrl >> 5;
            if len == 7 {
                len += *input.get(ip).ok_or("length byte missing")? as usize;
                ip += 1;
            }
            let back =
                ((ctrl & 0x1f) << 8) + *input.get(ip).ok_or("offset byte missing")? as usize + 1;
            ip += 1;
            if back > out.len() {
                return Err(format!("back reference {back} before the start"));
            }
            let start = out.len() - back;
            // Byte by byte: the copy may overlap what it writes.
            for k in 0..len + 2 {
                let b = out[start + k];
                out.push(b);
            }
        }
        if out.len() > expected {
            return Err(format!("more than the {expected} bytes declared"));
        }
    }
    if out.len() != expected {
        return Err(format!(
            "{} bytes instead of the {expected} declared",
            out.len()
        ));
    }
    Ok(out)
}
