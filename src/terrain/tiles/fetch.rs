//! Where a tile set's files come from: a folder, or an `http(s)://` base URL on any static server,
//! CDN or object store (one GET per file; no server of ours). Over HTTP every request has a
//! timeout, and timeouts, connection errors and 5xx answers are retried with doubling back-off;
//! a 404 is "no such file", any other answer an error naming the URL and the status.

use std::path::PathBuf;
use std::time::Duration;

use anyhow::{Context, Result};

/// Reads a tile set's files by their path inside the set (`tileset.json`, `7/3/5.tif`).
pub trait Fetch: Send + Sync {
    /// The file's bytes, `None` when it does not exist.
    fn fetch(&self, rel: &str) -> Result<Option<Vec<u8>>>;
    /// The file's full name, for messages.
    fn name(&self, rel: &str) -> String;
}

/// Files in a folder.
pub struct DirFetch(pub PathBuf);

impl Fetch for DirFetch {
    fn fetch(&self, rel: &str) -> Result<Option<Vec<u8>>> {
        let path = self.0.join(rel);
        match std::fs::read(&path) {
            Ok(bytes) => Ok(Some(bytes)),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
            Err(e) => Err(e).with_context(|| format!("{}: cannot read", path.display())),
        }
    }
    fn name(&self, rel: &str) -> String {
        self.0.join(rel).display().to_string()
    }
}

/// How patient HTTP reads are.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HttpOptions {
    /// For each request, from connecting to the last byte.
    pub timeout: Duration,
    /// Tries after the first.
    pub retries: u32,
    /// Wait before the first retry; doubles each time.
    pub backoff: Duration,
}

impl Default for HttpOptions {
    fn default() -> Self {
        Self {
            timeout: Duration::from_secs(10),
            retries: 3,
            backoff: Duration::from_millis(200),
        }
    }
}

/// The largest file a tile set holds that we accept (the node file of a 65537² map is 67 MB).
const MAX_FILE_BYTES: u64 = 1 << 30;

/// Files under an HTTP(S) base URL.
pub struct HttpFetch {
    base: String,
    agent: ureq::Agent,
    options: HttpOptions,
}

impl HttpFetch {
    pub fn new(base: &str, options: HttpOptions) -> Self {
        let agent = ureq::Agent::config_builder()
            .timeout_global(Some(options.timeout))
            .http_status_as_error(false)
            .build()
            .into();
        Self {
            base: base.trim_end_matches('/').to_string(),
            agent,
            options,
        }
    }

    /// One request: `Ok(None)` for 404, `Err((retry, message))` otherwise on failure.
    fn get_once(&self, url: &str) -> Result<Option<Vec<u8>>, (bool, String)> {
        let mut response = self
            .agent
            .get(url)
            .call()
            .map_err(|e| (true, e.to_string()))?;
        let status = response.status().as_u16();
        match status {
            200 => response
                .body_mut()
                .with_config()
                .limit(MAX_FILE_BYTES)
                .read_to_vec()
                .map(Some)
                .map_err(|e| (true, e.to_string())),
            404 | 410 => Ok(None),
            s if s >= 500 || s == 429 => Err((true, format!("HTTP {s}"))),
            s => Err((false, format!("HTTP {s}"))),
        }
    }
}

impl Fetch for HttpFetch {
    fn fetch(&self, rel: &str) -> Result<Option<Vec<u8>>> {
        let url = self.name(rel);
        let mut wait = self.options.backoff;
        let mut tries = 0;
        loop {
            match self.get_once(&url) {
                Ok(found) => return Ok(found),
                Err((retry, message)) if retry && tries < self.options.retries => {
                    log::debug!("{url}: {message}; retrying in {wait:?}");
                    std::thread::sleep(wait);
                    wait *= 2;
                    tries += 1;
                }
                Err((_, message)) => {
                    anyhow::bail!("{url}: {message} (after {} tries)", tries + 1)
                }
            }
        }
    }
    fn name(&self, rel: &str) -> String {
        format!("{}/{rel}", self.base)
    }
}

/// Whether a location names a URL rather than a folder.
pub fn is_url(location: &str) -> bool {
    let scheme = |s: &str| {
        location
            .get(..s.len())
            .is_some_and(|p| p.eq_ignore_ascii_case(s))
    };
    scheme("http://") || scheme("https://")
}
