//! The weights and checkpoint file format.
//!
//! ```text
//! magic      8 bytes   "SIMRUNNN"
//! version    u32 LE    1
//! header_len u32 LE    length of the JSON header
//! header     JSON      {"config": NetConfig, "meta": {...}, "blobs": [{"name": .., "len": ..}, ...]}
//! blobs      bytes     each blob's bytes in header order (burn "burnpack" module/optimizer records)
//! checksum   u64 LE    FNV-1a 64 of everything before it
//! ```
//! The configuration's `encoding` (the depth targets' encoding, `"log"`) is written only when it is
//! not `linear`: a header without it (every file written before it existed) is `linear`, so old
//! files load unchanged and linear files are written byte for byte as before.
//!
//! A weights file holds one blob, `generator`; a training checkpoint holds the generator, the
//! discriminators and the optimizers' states. Files are written to a temporary name and renamed, so a
//! killed writer never leaves a half-written file under the final name; a truncated or altered file
//! fails its length or checksum check with an error naming the file.

use std::io::Write;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::NetError;
use crate::config::NetConfig;
use simrun_hash::fnv1a64;

const MAGIC: &[u8; 8] = b"SIMRUNNN";
const VERSION: u32 = 1;

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct BlobInfo {
    pub name: String,
    pub len: u64,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Header {
    pub config: NetConfig,
    /// Free-form metadata: training schedule, epoch, metrics, git revision.
    pub meta: serde_json::Value,
    pub blobs: Vec<BlobInfo>,
}

/// A parsed file: its header and named blobs.
#[derive(Clone, Debug)]
pub struct Container {
    pub config: NetConfig,
    pub meta: serde_json::Value,
    pub blobs: Vec<(String, Vec<u8>)>,
}

impl Container {
    pub fn blob(&self, name: &str) -> Option<&[u8]> {
        self.blobs
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, b)| b.as_slice())
    }

    /// The serialised file.
    pub fn to_bytes(&self) -> Vec<u8> {
        let header = Header {
            config: self.config.clone(),
            meta: self.meta.clone(),
            blobs: self
                .blobs
                .iter()
                .map(|(name, b)| BlobInfo {
                    name: name.clone(),
                    len: b.len() as u64,
                })
                .collect(),
        };
        let json = serde_json::to_vec(&header).expect("header serialises");
        let mut out = Vec::with_capacity(
            24 + json.len() + self.blobs.iter().map(|b| b.1.len()).sum::<usize>(),
        );
        out.extend_from_slice(MAGIC);
        out.extend_from_slice(&VERSION.to_le_bytes());
        out.extend_from_slice(&(json.len() as u32).to_le_bytes());
        out.extend_from_slice(&json);
        for (_, b) in &self.blobs {
            out.extend_from_slice(b);
        }
        let sum = fnv1a64(&out);
        out.extend_from_slice(&sum.to_le_bytes());
        out
    }

    /// Parse a file's bytes; `path` only names the file in errors.
    pub fn from_bytes(bytes: &[u8], path: &Path) -> Result<Container, NetError> {
        let bad = |problem: String| NetError::Weights {
            path: path.to_path_buf(),
            problem,
        };
        if bytes.len() < 24 || &bytes[..8] != MAGIC {
            return Err(bad(
                "not a simrun weights file (missing the SIMRUNNN signature)".into(),
            ));
        }
        let version = u32::from_le_bytes(bytes[8..12].try_into().unwrap());
        if version != VERSION {
            return Err(bad(format!(
                "format version {version}, this build reads {VERSION}"
            )));
        }
        let body_len = bytes.len() - 8;
        let want = u64::from_le_bytes(bytes[body_len..].try_into().unwrap());
        let header_len = u32::from_le_bytes(bytes[12..16].try_into().unwrap()) as usize;
        if 16 + header_len > body_len {
            return Err(bad(format!(
                "truncated: header of {header_len} bytes but the file has {} bytes",
                bytes.len()
            )));
        }
        let header: Header = serde_json::from_slice(&bytes[16..16 + header_len])
            .map_err(|e| bad(format!("header is not valid (truncated or corrupt?): {e}")))?;
        // Checked sums: a forged header's lengths must not wrap around to the file's size.
        let expected = header
            .blobs
            .iter()
            .try_fold(16 + header_len as u64 + 8, |a, b| a.checked_add(b.len));
        if expected != Some(bytes.len() as u64) {
            return Err(bad(format!(
                "truncated or padded: the header announces {} bytes, the file has {}",
                expected.map_or("more than 2^64".to_string(), |e| e.to_string()),
                bytes.len()
            )));
        }
        if fnv1a64(&bytes[..body_len]) != want {
            return Err(bad(
                "checksum mismatch: the file is corrupt (altered after it was written)".into(),
            ));
        }
        header.config.validate().map_err(|e| bad(e.to_string()))?;
        let mut at = 16 + header_len;
        let blobs = header
            .blobs
            .iter()
            .map(|b| {
                let blob = bytes[at..at + b.len as usize].to_vec();
                at += b.len as usize;
                (b.name.clone(), blob)
            })
            .collect();
        Ok(Container {
            config: header.config,
            meta: header.meta,
            blobs,
        })
    }

    pub fn read(path: &Path) -> Result<Container, NetError> {
        let bytes = std::fs::read(path).map_err(|e| NetError::Weights {
            path: path.to_path_buf(),
            problem: format!("cannot read: {e}"),
        })?;
        Container::from_bytes(&bytes, path)
    }

    /// Write atomically: a temporary file next to `path`, synced, then renamed over it.
    pub fn write(&self, path: &Path) -> Result<(), NetError> {
        let io = |e: std::io::Error| NetError::Io {
            path: path.to_path_buf(),
            source: e,
        };
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(io)?;
        }
        let mut tmp = PathBuf::from(path);
        tmp.as_mut_os_string().push(".tmp");
        let mut f = std::fs::File::create(&tmp).map_err(io)?;
        f.write_all(&self.to_bytes()).map_err(io)?;
        f.sync_all().map_err(io)?;
        drop(f);
        std::fs::rename(&tmp, path).map_err(io)
    }
}
