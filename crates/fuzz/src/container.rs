//! Inputs of several files (a checkpoint folder, a file tree) as one byte
//! string, so that every input, whatever its reader, is saved and replayed
//! as one file: `name \n length \n bytes \n`, again for each part.

pub type Parts = Vec<(String, Vec<u8>)>;

pub fn encode(parts: &[(String, Vec<u8>)]) -> Vec<u8> {
    let mut out = Vec::new();
    for (name, bytes) in parts {
        out.extend_from_slice(name.as_bytes());
        out.push(b'\n');
        out.extend_from_slice(bytes.len().to_string().as_bytes());
        out.push(b'\n');
        out.extend_from_slice(bytes);
        out.push(b'\n');
    }
    out
}

/// The parts of an encoded input; None when it is not one.
pub fn decode(mut bytes: &[u8]) -> Option<Parts> {
    let mut parts = Vec::new();
    while !bytes.is_empty() {
        let line = |b: &[u8]| b.iter().position(|&c| c == b'\n');
        let end = line(bytes)?;
        let name = String::from_utf8(bytes[..end].to_vec()).ok()?;
        bytes = &bytes[end + 1..];
        let end = line(bytes)?;
        let len: usize = std::str::from_utf8(&bytes[..end]).ok()?.parse().ok()?;
        bytes = &bytes[end + 1..];
        if bytes.len() < len + 1 || bytes[len] != b'\n' {
            return None;
        }
        parts.push((name, bytes[..len].to_vec()));
        bytes = &bytes[len + 1..];
    }
    Some(parts)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trips() {
        let parts = vec![
            ("f:a/b.txt".to_string(), b"x\ny\n".to_vec()),
            ("d:c".to_string(), Vec::new()),
        ];
        assert_eq!(decode(&encode(&parts)).unwrap(), parts);
        assert!(decode(b"a\n5\nab\n").is_none());
    }
}
