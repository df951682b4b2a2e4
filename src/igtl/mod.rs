//! The OpenIGTLink wire format, as far as the robot protocol uses it: the
//! 58-byte header (version 1, and version 2 of OpenIGTLink 3 with its
//! extended header and metadata, read and written), the `TRANSFORM`,
//! `STRING` and `STATUS` bodies, and the `GET_` queries. Only this module
//! knows the bytes; `serve` works with [`Message`].
//!
//! Big-endian throughout; the header's CRC is CRC-64/ECMA-182 of the body
//! (the reference library's `igtl_util` CRC: polynomial 0x42F0E1EBA9EA3693,
//! initial value 0, no reflection, no final XOR).

use crc::{CRC_64_ECMA_182, Crc};

/// Bytes of a header.
pub const HEADER_SIZE: usize = 58;
/// The largest body accepted, bytes: the robot protocol's bodies are at
/// most a few hundred bytes; anything larger cannot be framed safely.
pub const MAX_BODY: u64 = 64 * 1024;

const CRC64: Crc<u64> = Crc::<u64>::new(&CRC_64_ECMA_182);

/// CRC-64/ECMA-182 of `bytes`, as the header carries it.
pub fn crc64(bytes: &[u8]) -> u64 {
    CRC64.checksum(bytes)
}

/// The `STATUS` codes, as the reference library's `igtlStatusMessage.h`
/// numbers them (OpenIGTLink's `STATUS_*` enum).
pub mod code {
    /// `STATUS_OK`.
    pub const OK: u16 = 1;
    /// `STATUS_NOT_FOUND`: the answer to a query for something the robot
    /// does not have.
    pub const NOT_FOUND: u16 = 4;
    /// `STATUS_ACCESS_DENIED`.
    pub const ACCESS_DENIED: u16 = 5;
    /// `STATUS_BUSY`: another navigation session holds the robot.
    pub const BUSY: u16 = 6;
    /// `STATUS_CONFIG_ERROR`: a calibration or target the robot cannot use.
    pub const CONFIG_ERROR: u16 = 10;
    /// `STATUS_UNKNOWN_INSTRUCTION`: a workphase the protocol does not have.
    pub const UNKNOWN_INSTRUCTION: u16 = 12;
    /// `STATUS_NOT_READY`.
    pub const NOT_READY: u16 = 13;
    /// `STATUS_MANUAL_MODE`.
    pub const MANUAL_MODE: u16 = 14;
    /// `STATUS_HARDWARE_FAILURE`.
    pub const HARDWARE_FAILURE: u16 = 18;
}

/// The bodies the robot protocol uses.
#[derive(Clone, Debug, PartialEq)]
pub enum Body {
    /// `TRANSFORM`: the upper 3x4 of a homogeneous matrix, column-major:
    /// R11 R21 R31 R12 R22 R32 R13 R23 R33 TX TY TZ (mm).
    Transform([f32; 12]),
    /// `STRING`: encoding (3 = US-ASCII) and text.
    String {
        /// The MIBenum encoding.
        encoding: u16,
        /// The text.
        text: String,
    },
    /// `STATUS`: code, subcode, error name (at most 20 bytes) and message.
    Status {
        /// 1 OK, 5 access denied, 10 configuration error, 13 not ready, 14
        /// manual mode, 18 hardware failure.
        code: u16,
        /// Subcode.
        subcode: i64,
        /// The error name.
        error_name: String,
        /// The status message.
        message: String,
    },
    /// A query, `GET_<TYPE>` (its body, empty in the protocol, is not read):
    /// the type it asks for, e.g. `TRANSFORM` (sent as `GET_TRANS`, which
    /// fits the header's 12 bytes) or `STATUS`.
    Get(String),
}

impl Body {
    /// The header's type name.
    pub fn type_name(&self) -> String {
        match self {
            Body::Transform(_) => "TRANSFORM".into(),
            Body::String { .. } => "STRING".into(),
            Body::Status { .. } => "STATUS".into(),
            // The header has 12 bytes for the type: the reference library
            // (and OpenIGTLink's specification) ask for a TRANSFORM as GET_TRANS.
            Body::Get(asked) if asked == "TRANSFORM" => "GET_TRANS".into(),
            Body::Get(asked) => format!("GET_{asked}"),
        }
    }
}

/// The header versions: 1 (OpenIGTLink 1 and 2) and 2 (OpenIGTLink 3, an
/// extended header and metadata in the body).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Version {
    /// Header version 1.
    #[default]
    V1,
    /// Header version 2, with its message id.
    V2 {
        /// The extended header's message id.
        message_id: u32,
    },
}

/// One message: device name, timestamp and body, and for header version 2
/// its metadata.
#[derive(Clone, Debug, PartialEq)]
pub struct Message {
    /// Device name (at most 20 bytes).
    pub device: String,
    /// Seconds since the epoch in the high 32 bits, fraction in the low 32.
    pub timestamp: u64,
    /// The body.
    pub body: Body,
    /// The header version it came in or goes out with.
    pub version: Version,
    /// Version 2's metadata, key and value (US-ASCII or UTF-8), in order.
    pub metadata: Vec<(String, String)>,
}

impl Message {
    /// A `STRING` message.
    pub fn string(device: &str, text: &str) -> Self {
        Self {
            device: device.to_string(),
            timestamp: 0,
            body: Body::String {
                encoding: 3,
                text: text.to_string(),
            },
            version: Version::V1,
            metadata: Vec::new(),
        }
    }

    /// A `STATUS` message.
    pub fn status(device: &str, code: u16, error_name: &str, message: &str) -> Self {
        Self {
            device: device.to_string(),
            timestamp: 0,
            body: Body::Status {
                code,
                subcode: 0,
                error_name: error_name.to_string(),
                message: message.to_string(),
            },
            version: Version::V1,
            metadata: Vec::new(),
        }
    }

    /// A `TRANSFORM` message of a row-major 3x4 matrix (mm).
    pub fn transform(device: &str, rows: &[[f64; 4]; 3]) -> Self {
        let mut m = [0f32; 12];
        for c in 0..3 {
            for r in 0..3 {
                m[c * 3 + r] = rows[r][c] as f32;
            }
        }
        for r in 0..3 {
            m[9 + r] = rows[r][3] as f32;
        }
        Self {
            device: device.to_string(),
            timestamp: 0,
            body: Body::Transform(m),
            version: Version::V1,
            metadata: Vec::new(),
        }
    }

    /// A query `GET_<asked>` for `device` (empty body).
    pub fn get(asked: &str, device: &str) -> Self {
        Self {
            device: device.to_string(),
            timestamp: 0,
            body: Body::Get(asked.to_string()),
            version: Version::V1,
            metadata: Vec::new(),
        }
    }

    /// The same message in header version `version` with `metadata`.
    pub fn with_version(mut self, version: Version, metadata: Vec<(String, String)>) -> Self {
        self.version = version;
        self.metadata = metadata;
        self
    }

    /// The row-major 3x4 matrix of a `TRANSFORM` (none for other bodies).
    pub fn matrix(&self) -> Option<[[f64; 4]; 3]> {
        let Body::Transform(m) = &self.body else {
            return None;
        };
        let mut rows = [[0.0; 4]; 3];
        for c in 0..3 {
            for r in 0..3 {
                rows[r][c] = f64::from(m[c * 3 + r]);
            }
        }
        for r in 0..3 {
            rows[r][3] = f64::from(m[9 + r]);
        }
        Some(rows)
    }

    /// The text of a `STRING` (none for other bodies).
    pub fn text(&self) -> Option<&str> {
        match &self.body {
            Body::String { text, .. } => Some(text),
            _ => None,
        }
    }

    /// The whole message as it goes on the wire, in its header version.
    pub fn encode(&self) -> Vec<u8> {
        let content = encode_body(&self.body);
        let (version, body) = match self.version {
            Version::V1 => (1u16, content),
            Version::V2 { message_id } => (2, wrap_v2(&content, message_id, &self.metadata)),
        };
        let mut out = Vec::with_capacity(HEADER_SIZE + body.len());
        out.extend_from_slice(&version.to_be_bytes());
        out.extend_from_slice(&fixed::<12>(&self.body.type_name()));
        out.extend_from_slice(&fixed::<20>(&self.device));
        out.extend_from_slice(&self.timestamp.to_be_bytes());
        out.extend_from_slice(&(body.len() as u64).to_be_bytes());
        out.extend_from_slice(&crc64(&body).to_be_bytes());
        out.extend_from_slice(&body);
        out
    }

    /// A one-line description: type, device and content.
    pub fn describe(&self) -> String {
        match &self.body {
            Body::String { text, .. } => format!("STRING {} \"{}\"", self.device, text),
            Body::Status {
                code,
                error_name,
                message,
                ..
            } => format!(
                "STATUS {} code {code} {error_name}{}",
                self.device,
                if message.is_empty() {
                    String::new()
                } else {
                    format!(": {message}")
                }
            ),
            Body::Transform(_) => {
                let m = self.matrix().unwrap_or_default();
                format!(
                    "TRANSFORM {} t = ({:.3}, {:.3}, {:.3}) mm",
                    self.device, m[0][3], m[1][3], m[2][3]
                )
            }
            Body::Get(asked) => format!("GET_{asked} {}", self.device),
        }
    }
}

/// `s` NUL-padded (and cut) to `N` bytes.
fn fixed<const N: usize>(s: &str) -> [u8; N] {
    let mut out = [0u8; N];
    let bytes = s.as_bytes();
    let n = bytes.len().min(N);
    out[..n].copy_from_slice(&bytes[..n]);
    out
}

/// The text of a NUL-padded field.
fn unfixed(bytes: &[u8]) -> String {
    let end = bytes.iter().position(|b| *b == 0).unwrap_or(bytes.len());
    String::from_utf8_lossy(&bytes[..end]).into_owned()
}

fn encode_body(body: &Body) -> Vec<u8> {
    match body {
        Body::Transform(m) => m.iter().flat_map(|v| v.to_be_bytes()).collect(),
        Body::String { encoding, text } => {
            let bytes = text.as_bytes();
            let n = bytes.len().min(u16::MAX as usize);
            let mut out = Vec::with_capacity(4 + n);
            out.extend_from_slice(&encoding.to_be_bytes());
            out.extend_from_slice(&(n as u16).to_be_bytes());
            out.extend_from_slice(&bytes[..n]);
            out
        }
        Body::Status {
            code,
            subcode,
            error_name,
            message,
        } => {
            let mut out = Vec::with_capacity(30 + message.len() + 1);
            out.extend_from_slice(&code.to_be_bytes());
            out.extend_from_slice(&subcode.to_be_bytes());
            out.extend_from_slice(&fixed::<20>(error_name));
            out.extend_from_slice(message.as_bytes());
            out.push(0);
            out
        }
        Body::Get(_) => Vec::new(),
    }
}

/// Bytes of version 2's extended header: its own size (u16), the metadata
/// header's size (u16), the metadata's size (u32), the message id (u32).
const EXTENDED_HEADER_SIZE: usize = 12;
/// The metadata's value encodings (IANA MIBenum): US-ASCII where the value
/// is, as the reference library and pyigtl write it, else UTF-8.
const US_ASCII: u16 = 3;
const UTF8: u16 = 106;

/// A version 2 body: extended header, `content`, metadata header (the
/// count, then per entry key size u16, value encoding u16, value size
/// u32), the keys and values.
fn wrap_v2(content: &[u8], message_id: u32, metadata: &[(String, String)]) -> Vec<u8> {
    let entries: Vec<(&[u8], &[u8])> = metadata
        .iter()
        .map(|(k, v)| (k.as_bytes(), v.as_bytes()))
        .filter(|(k, _)| k.len() <= u16::MAX as usize)
        .take(u16::MAX as usize)
        .collect();
    let meta_header = 2 + 8 * entries.len();
    let meta: usize = entries.iter().map(|(k, v)| k.len() + v.len()).sum();
    let mut out = Vec::with_capacity(EXTENDED_HEADER_SIZE + content.len() + meta_header + meta);
    out.extend_from_slice(&(EXTENDED_HEADER_SIZE as u16).to_be_bytes());
    out.extend_from_slice(&(meta_header as u16).to_be_bytes());
    out.extend_from_slice(&(meta as u32).to_be_bytes());
    out.extend_from_slice(&message_id.to_be_bytes());
    out.extend_from_slice(content);
    out.extend_from_slice(&(entries.len() as u16).to_be_bytes());
    for (k, v) in &entries {
        out.extend_from_slice(&(k.len() as u16).to_be_bytes());
        let encoding = if v.is_ascii() { US_ASCII } else { UTF8 };
        out.extend_from_slice(&encoding.to_be_bytes());
        out.extend_from_slice(&(v.len() as u32).to_be_bytes());
    }
    for (k, v) in &entries {
        out.extend_from_slice(k);
        out.extend_from_slice(v);
    }
    out
}

/// Why a message was not decoded.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum DecodeError {
    /// The body's CRC does not match the header's: the message is dropped.
    #[error("{type_name} {device}: CRC {got:#018x} does not match the header's {want:#018x}")]
    Crc {
        /// Type name.
        type_name: String,
        /// Device name.
        device: String,
        /// CRC of the body received.
        got: u64,
        /// CRC the header gives.
        want: u64,
    },
    /// A type this robot does not speak: the message is dropped.
    #[error("{type_name} {device}: a message type the robot protocol does not use")]
    UnknownType {
        /// Type name.
        type_name: String,
        /// Device name.
        device: String,
    },
    /// A body that does not parse as its type: the message is dropped.
    #[error("{type_name} {device}: {problem}")]
    Body {
        /// Type name.
        type_name: String,
        /// Device name.
        device: String,
        /// What is wrong.
        problem: String,
    },
    /// The framing is lost (an unknown header version or a body size beyond
    /// [`MAX_BODY`]): the connection must close.
    #[error("framing lost: {0}")]
    Framing(String),
}

impl DecodeError {
    /// Whether the stream can go on after it.
    pub fn recoverable(&self) -> bool {
        !matches!(self, DecodeError::Framing(_))
    }
}

/// Splits a byte stream into messages. Holds at most one header and one
/// body ([`MAX_BODY`]) of bytes.
#[derive(Debug, Default)]
pub struct Decoder {
    buf: Vec<u8>,
    failed: bool,
}

impl Decoder {
    /// Appends bytes read from the stream.
    pub fn push(&mut self, bytes: &[u8]) {
        if !self.failed {
            self.buf.extend_from_slice(bytes);
        }
    }

    /// The next complete message, a message that was dropped (recoverable
    /// error) or lost framing (after which nothing more is decoded); none
    /// while more bytes are needed.
    pub fn next_message(&mut self) -> Option<Result<Message, DecodeError>> {
        if self.failed || self.buf.len() < HEADER_SIZE {
            return None;
        }
        let h = &self.buf[..HEADER_SIZE];
        let version = u16::from_be_bytes([h[0], h[1]]);
        let type_name = unfixed(&h[2..14]);
        let device = unfixed(&h[14..34]);
        let timestamp = u64::from_be_bytes(h[34..42].try_into().unwrap_or_default());
        let size = u64::from_be_bytes(h[42..50].try_into().unwrap_or_default());
        let want = u64::from_be_bytes(h[50..58].try_into().unwrap_or_default());
        if !(1..=2).contains(&version) {
            self.failed = true;
            return Some(Err(DecodeError::Framing(format!(
                "header version {version} (1 and 2 are known)"
            ))));
        }
        if size > MAX_BODY {
            self.failed = true;
            return Some(Err(DecodeError::Framing(format!(
                "{type_name} {device}: a body of {size} bytes (at most {MAX_BODY})"
            ))));
        }
        let total = HEADER_SIZE + size as usize;
        if self.buf.len() < total {
            return None;
        }
        let body: Vec<u8> = self.buf[HEADER_SIZE..total].to_vec();
        self.buf.drain(..total);
        let got = crc64(&body);
        if got != want {
            return Some(Err(DecodeError::Crc {
                type_name,
                device,
                got,
                want,
            }));
        }
        let (content, version, metadata) = if version == 2 {
            match split_v2(&body) {
                Ok(parts) => parts,
                Err(problem) => {
                    return Some(Err(DecodeError::Body {
                        type_name,
                        device,
                        problem,
                    }));
                }
            }
        } else {
            (&body[..], Version::V1, Vec::new())
        };
        Some(
            decode_body(&type_name, content)
                .map(|body| Message {
                    device: device.clone(),
                    timestamp,
                    body,
                    version,
                    metadata,
                })
                .map_err(|e| match e {
                    None => DecodeError::UnknownType {
                        type_name: type_name.clone(),
                        device: device.clone(),
                    },
                    Some(problem) => DecodeError::Body {
                        type_name: type_name.clone(),
                        device: device.clone(),
                        problem,
                    },
                }),
        )
    }
}

/// A metadata list, as version 2 carries it.
type Metadata = Vec<(String, String)>;

/// A version 2 body's content (after its extended header, before its
/// metadata), its message id and its metadata.
fn split_v2(body: &[u8]) -> Result<(&[u8], Version, Metadata), String> {
    let be16 = |b: &[u8], at: usize| u16::from_be_bytes([b[at], b[at + 1]]) as usize;
    let be32 = |b: &[u8], at: usize| u32::from_be_bytes([b[at], b[at + 1], b[at + 2], b[at + 3]]);
    if body.len() < EXTENDED_HEADER_SIZE {
        return Err(format!(
            "a version 2 body of {} bytes has no extended header",
            body.len()
        ));
    }
    let ext = be16(body, 0);
    let meta_header = be16(body, 2);
    let meta = be32(body, 4) as usize;
    let message_id = be32(body, 8);
    let end = body
        .len()
        .checked_sub(meta_header)
        .and_then(|e| e.checked_sub(meta))
        .filter(|end| ext >= EXTENDED_HEADER_SIZE && ext <= *end);
    let Some(end) = end else {
        return Err(format!(
            "extended header {ext} and metadata {meta_header} + {meta} bytes do not fit a body of {}",
            body.len()
        ));
    };
    let metadata = metadata_of(&body[end..end + meta_header], &body[end + meta_header..])?;
    Ok((&body[ext..end], Version::V2 { message_id }, metadata))
}

/// The metadata of its header (count, then 8 bytes an entry) and its bytes.
fn metadata_of(header: &[u8], bytes: &[u8]) -> Result<Metadata, String> {
    if header.len() < 2 {
        return Ok(Vec::new());
    }
    let count = u16::from_be_bytes([header[0], header[1]]) as usize;
    if header.len() < 2 + 8 * count {
        return Err(format!(
            "a metadata header of {} bytes for {count} entries",
            header.len()
        ));
    }
    let mut out = Vec::with_capacity(count);
    let mut at = 0usize;
    for e in header[2..2 + 8 * count].chunks_exact(8) {
        let key = u16::from_be_bytes([e[0], e[1]]) as usize;
        let value = u32::from_be_bytes([e[4], e[5], e[6], e[7]]) as usize;
        let (k, v) = (at, at + key);
        let stop = v.checked_add(value).filter(|s| *s <= bytes.len());
        let Some(stop) = stop else {
            return Err(format!(
                "metadata entries of {} bytes in {} bytes of metadata",
                v.saturating_add(value),
                bytes.len()
            ));
        };
        out.push((
            String::from_utf8_lossy(&bytes[k..v]).into_owned(),
            String::from_utf8_lossy(&bytes[v..stop]).into_owned(),
        ));
        at = stop;
    }
    Ok(out)
}

/// The body of `type_name`; `Err(None)` for a type not spoken here.
fn decode_body(type_name: &str, b: &[u8]) -> Result<Body, Option<String>> {
    match type_name {
        "TRANSFORM" => {
            if b.len() != 48 {
                return Err(Some(format!(
                    "a TRANSFORM body is 48 bytes, got {}",
                    b.len()
                )));
            }
            let mut m = [0f32; 12];
            for (k, v) in m.iter_mut().enumerate() {
                *v = f32::from_be_bytes([b[4 * k], b[4 * k + 1], b[4 * k + 2], b[4 * k + 3]]);
            }
            Ok(Body::Transform(m))
        }
        "STRING" => {
            if b.len() < 4 {
                return Err(Some(format!("a STRING body of {} bytes", b.len())));
            }
            let encoding = u16::from_be_bytes([b[0], b[1]]);
            let n = u16::from_be_bytes([b[2], b[3]]) as usize;
            if b.len() < 4 + n {
                return Err(Some(format!(
                    "a STRING of {n} bytes in a body of {}",
                    b.len()
                )));
            }
            Ok(Body::String {
                encoding,
                text: String::from_utf8_lossy(&b[4..4 + n]).into_owned(),
            })
        }
        "STATUS" => {
            if b.len() < 30 {
                return Err(Some(format!("a STATUS body of {} bytes", b.len())));
            }
            Ok(Body::Status {
                code: u16::from_be_bytes([b[0], b[1]]),
                subcode: i64::from_be_bytes(b[2..10].try_into().unwrap_or_default()),
                error_name: unfixed(&b[10..30]),
                message: unfixed(&b[30..]),
            })
        }
        // GET_TRANS as the reference library sends it; GET_TRANSFOR as the
        // specification's table writes it (TRANSFORM cut to 12 bytes).
        "GET_TRANS" | "GET_TRANSFOR" => Ok(Body::Get("TRANSFORM".into())),
        asked if asked.starts_with("GET_") => Ok(Body::Get(asked["GET_".len()..].to_string())),
        _ => Err(None),
    }
}
