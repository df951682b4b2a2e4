//! The content digest that makes a recording checkable end to end.
//!
//! Rerun's own framing tolerates damage: a file cut by a few bytes still
//! decodes, a flipped bit inside a value decodes to another value, and some
//! damage makes its decoder panic or ask for any amount of memory (a flipped
//! `uncompressed_size`). So when a recording is finished, the bytes written
//! so far (all but this digest and Rerun's footer) are summed with
//! CRC-64/ECMA-182 and the sum is logged, with the number of bytes it
//! covers, as the last message: the recording property `digest`
//! (`__properties/digest`, which the viewer hides).
//!
//! [`check`] runs before Rerun's decoder sees a byte: it checks the stream
//! footer and its checksum, walks the message frames (headers only), reads
//! the digest out of the last message (its protobuf fields and LZ4 block by
//! hand, every length bounded) and sums the bytes it covers. A CRC finds
//! every cut and every burst of damage up to 64 bits; it guards against
//! accidents, not against someone who edits the file and the digest together.

use crc::{CRC_64_ECMA_182, Crc, Table};
use rerun::external::re_log_encoding::external::lz4_flex;
use rerun::external::re_log_encoding::{MessageHeader, RRD_FOURCC, StreamFooter, StreamHeader};
use std::io::{Read, Seek, SeekFrom};
use std::path::Path;

/// The property's name: the entity is `__properties/digest`.
pub(crate) const DIGEST: &str = "digest";
/// The entity path the property is logged at, as [`super::Recording`] names entities.
pub(crate) const DIGEST_ENTITY: &str = "__properties/digest";

const CRC64: Crc<u64, Table<16>> = Crc::<u64, Table<16>>::new(&CRC_64_ECMA_182);
const PREFIX: &str = "crc64-ecma-182";

/// The digest's text: `crc64-ecma-182 bytes=N value=HHHHHHHHHHHHHHHH`.
pub fn text(bytes: u64, value: u64) -> String {
    format!("{PREFIX} bytes={bytes} value={value:016x}")
}

/// Parses [`text`].
fn parse(s: &str) -> Option<(u64, u64)> {
    let mut words = s.split(' ');
    if words.next()? != PREFIX {
        return None;
    }
    let bytes = words.next()?.strip_prefix("bytes=")?.parse().ok()?;
    let value = u64::from_str_radix(words.next()?.strip_prefix("value=")?, 16).ok()?;
    words.next().is_none().then_some((bytes, value))
}

/// CRC-64 of the first `n` bytes of `file`, read in pieces.
pub(crate) fn crc_of_prefix(file: &mut std::fs::File, n: u64) -> std::io::Result<u64> {
    file.seek(SeekFrom::Start(0))?;
    let mut digest = CRC64.digest();
    let mut left = n;
    let mut buf = vec![0u8; 1 << 20];
    while left > 0 {
        let want = usize::try_from(left.min(buf.len() as u64)).unwrap_or(buf.len());
        let got = file.read(&mut buf[..want])?;
        if got == 0 {
            return Err(std::io::ErrorKind::UnexpectedEof.into());
        }
        digest.update(&buf[..got]);
        left -= got as u64;
    }
    Ok(digest.finalize())
}

/// The digest of what `path` holds now: its length and the CRC of all of it.
pub(crate) fn stamp(path: &Path) -> std::io::Result<String> {
    let mut f = std::fs::File::open(path)?;
    let n = f.metadata()?.len();
    Ok(text(n, crc_of_prefix(&mut f, n)?))
}

/// Checks `path` end to end before it is decoded: the footer, the frames,
/// and the digest against the bytes it covers. Returns the digest's text
/// (which the decoded recording must hold too); the message says what is wrong.
pub fn check(path: &Path) -> Result<String, Damage> {
    let io = |e: std::io::Error| Damage::NotRrd(e.to_string());
    let mut f = std::fs::File::open(path).map_err(io)?;
    let len = f.metadata().map_err(io)?.len();
    let mut head = [0u8; StreamHeader::ENCODED_SIZE_BYTES];
    if f.read_exact(&mut head).is_err() || head[0..4] != RRD_FOURCC {
        return Err(Damage::NotRrd("no RRF2 stream header".into()));
    }
    check_frames(&mut f, len).map_err(Damage::Damaged)
}

/// Why [`check`] refused a file.
#[derive(Debug)]
pub enum Damage {
    /// Not a Rerun recording at all.
    NotRrd(String),
    /// A Rerun recording, cut or altered.
    Damaged(String),
}

fn check_frames(f: &mut std::fs::File, len: u64) -> Result<String, String> {
    let io = |e: std::io::Error| e.to_string();
    let end = footer_intact(f, len)?;
    let (at, size) = last_message(f, end)?;
    if size > MAX_DIGEST_MESSAGE {
        return Err(no_digest());
    }
    let mut msg = vec![0u8; size as usize];
    f.seek(SeekFrom::Start(
        at + MessageHeader::ENCODED_SIZE_BYTES as u64,
    ))
    .and_then(|_| f.read_exact(&mut msg))
    .map_err(io)?;
    let digest = digest_in(&msg).ok_or_else(no_digest)?;
    let (n, value) = parse(&digest).ok_or_else(no_digest)?;
    if n != at {
        return Err(format!(
            "altered: the digest covers {n} bytes, its message starts at byte {at}"
        ));
    }
    let got = crc_of_prefix(f, n).map_err(io)?;
    if got != value {
        return Err(format!(
            "altered: the CRC-64 of its first {n} bytes is {got:016x}, the digest says {value:016x}"
        ));
    }
    Ok(digest)
}

/// The digest's message is a few hundred bytes; a last message larger than
/// this is not one.
const MAX_DIGEST_MESSAGE: u64 = 64 * 1024;

fn no_digest() -> String {
    "no content digest in its last message (not written by this version of needle-twin)".into()
}

fn header_at(f: &mut std::fs::File, at: u64) -> Result<(u64, u64), String> {
    let mut h = [0u8; MessageHeader::ENCODED_SIZE_BYTES];
    f.seek(SeekFrom::Start(at))
        .and_then(|_| f.read_exact(&mut h))
        .map_err(|e| e.to_string())?;
    let word = |i: usize| u64::from_le_bytes(h[i..i + 8].try_into().unwrap_or([0; 8]));
    Ok((word(0), word(8)))
}

/// Walks the message frames from the stream header to the `End` message at
/// `end` (the byte where its header starts) and returns the offset and
/// payload length of the last message before it.
fn last_message(f: &mut std::fs::File, end: u64) -> Result<(u64, u64), String> {
    let frame = MessageHeader::ENCODED_SIZE_BYTES as u64;
    let mut at = StreamHeader::ENCODED_SIZE_BYTES as u64;
    let mut last = None;
    while at < end {
        let (kind, len) = header_at(f, at)?;
        // 1 SetStoreInfo, 2 ArrowMsg, 3 BlueprintActivationCommand; 0 End only at `end`.
        if !(1..=3).contains(&kind) {
            return Err(format!("altered: message at byte {at} has kind {kind}"));
        }
        last = Some((at, len));
        at = at
            .checked_add(frame)
            .and_then(|a| a.checked_add(len))
            .filter(|a| *a <= end)
            .ok_or_else(|| format!("altered: message at byte {at} runs past the end"))?;
    }
    let (kind, _) = header_at(f, end)?;
    if at != end || kind != 0 {
        return Err("altered: the frames do not meet the end-of-stream message".into());
    }
    last.ok_or_else(no_digest)
}

/// Reads a protobuf varint at `*i`.
fn varint(b: &[u8], i: &mut usize) -> Option<u64> {
    let mut v = 0u64;
    for shift in (0..64).step_by(7) {
        let byte = *b.get(*i)?;
        *i += 1;
        v |= u64::from(byte & 0x7f) << shift;
        if byte & 0x80 == 0 {
            return Some(v);
        }
    }
    None
}

/// The digest text inside an `ArrowMsg` protobuf: its payload (field 5),
/// LZ4-decompressed if field 2 says so (2 = LZ4) to the size of field 3,
/// holds the text verbatim as the Arrow string's bytes.
fn digest_in(msg: &[u8]) -> Option<String> {
    let (mut compression, mut size, mut payload) = (1, 0, None);
    let mut i = 0;
    while i < msg.len() {
        let key = varint(msg, &mut i)?;
        match (key >> 3, key & 7) {
            (2, 0) => compression = varint(msg, &mut i)?,
            (3, 0) => size = varint(msg, &mut i)?,
            (5, 2) => {
                let n = usize::try_from(varint(msg, &mut i)?).ok()?;
                payload = Some(msg.get(i..i.checked_add(n)?)?);
                i += n;
            }
            (_, 0) => {
                varint(msg, &mut i)?;
            }
            (_, 2) => {
                let n = usize::try_from(varint(msg, &mut i)?).ok()?;
                i = i.checked_add(n).filter(|j| *j <= msg.len())?;
            }
            _ => return None,
        }
    }
    let payload = payload?;
    let plain = match compression {
        2 if size <= 16 * MAX_DIGEST_MESSAGE => {
            let mut out = vec![0u8; size as usize];
            let n = lz4_flex::block::decompress_into(payload, &mut out).ok()?;
            out.truncate(n);
            out
        }
        1 => payload.to_vec(),
        _ => return None,
    };
    let start = plain
        .windows(PREFIX.len())
        .position(|w| w == PREFIX.as_bytes())?;
    let text: Vec<u8> = plain[start..]
        .iter()
        .copied()
        .take_while(|c| c.is_ascii_alphanumeric() || b" =-".contains(c))
        .collect();
    String::from_utf8(text).ok()
}

/// Checks that the file ends in Rerun's stream footer pointing at one
/// footer payload that matches its checksum, and returns where the `End`
/// message holding that payload starts. Read here rather than by Rerun's
/// parser, which indexes past its buffer when the footer's entry count is
/// damaged (a panic, not an error).
fn footer_intact(f: &mut std::fs::File, len: u64) -> Result<u64, String> {
    // fourcc, "FOOT", entry count (u32 LE) last; before them one entry:
    // span start (u64 LE), span length (u64 LE), xxh32 of the span (u32 LE).
    let size = StreamFooter::ENCODED_SIZE_BYTES as u64;
    let cut = || "cut short: the file does not end in Rerun's stream footer".to_string();
    if len < size {
        return Err(cut());
    }
    let mut tail = [0u8; StreamFooter::ENCODED_SIZE_BYTES];
    f.seek(SeekFrom::Start(len - size))
        .and_then(|_| f.read_exact(&mut tail))
        .map_err(|e| e.to_string())?;
    let word = |at: usize| u64::from_le_bytes(tail[at..at + 8].try_into().unwrap_or([0; 8]));
    let (start, span_len) = (word(0), word(8));
    let crc = u32::from_le_bytes(tail[16..20].try_into().unwrap_or([0; 4]));
    if tail[20..24] != RRD_FOURCC
        || tail[24..28] != StreamFooter::RRD_IDENTIFIER
        || tail[28..32] != 1u32.to_le_bytes()
    {
        return Err(cut());
    }
    if start
        .checked_add(span_len)
        .is_none_or(|end| end > len - size)
    {
        return Err("altered: Rerun's stream footer points outside the file".into());
    }
    let mut payload = vec![0u8; usize::try_from(span_len).map_err(|e| e.to_string())?];
    f.seek(SeekFrom::Start(start))
        .and_then(|_| f.read_exact(&mut payload))
        .map_err(|e| e.to_string())?;
    if StreamFooter::compute_crc(&payload) != crc {
        return Err("altered: Rerun's footer does not match its checksum".into());
    }
    start
        .checked_sub(MessageHeader::ENCODED_SIZE_BYTES as u64)
        .ok_or_else(cut)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn text_round_trips_and_refuses_near_misses() {
        let t = text(37_716_143, 0x0123_4567_89ab_cdef);
        assert_eq!(t, "crc64-ecma-182 bytes=37716143 value=0123456789abcdef");
        assert_eq!(parse(&t), Some((37_716_143, 0x0123_4567_89ab_cdef)));
        for bad in [
            "crc64-ecma-182 bytes=1",
            "crc32 bytes=1 value=00",
            "crc64-ecma-182 bytes=x value=00",
            "crc64-ecma-182 bytes=1 value=00 extra",
        ] {
            assert_eq!(parse(bad), None, "{bad}");
        }
    }

    #[test]
    fn crc_of_prefix_is_the_catalogue_check_value() {
        // CRC-64/ECMA-182 of "123456789" is 0x6C40DF5F0B497347 (the CRC catalogue's check value).
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("f");
        std::fs::write(&p, b"123456789 and more").unwrap();
        let mut f = std::fs::File::open(&p).unwrap();
        assert_eq!(crc_of_prefix(&mut f, 9).unwrap(), 0x6C40_DF5F_0B49_7347);
        assert!(crc_of_prefix(&mut f, 100).is_err());
    }
}
