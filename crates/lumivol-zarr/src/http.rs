//! Stores served over HTTP (`http://host:port/path/to/image.ome.zarr`): a small HTTP/1.1 client
//! on `std::net`, so a store on a cluster's web server or an object store's HTTP endpoint
//! renders without copying it. Every request has a connect and a read timeout (30 s, or
//! `LUMIVOL_HTTP_TIMEOUT` seconds) and a whole-response deadline of four timeouts, so a server
//! that stalls or trickles gives an error, never a hang; a
//! body is read up to a limit the caller sets (no response can make it allocate more); 404 is
//! an absent key (a missing chunk); any other status but 200 and 206 is an error naming it.
//! Byte ranges are asked for with `Range:`; a server that ignores them (200) is answered from
//! the whole body. `https://` needs TLS, which lumivol does not carry: it is refused with a hint.

use std::io::{BufRead, BufReader, Read, Write};
use std::net::{TcpStream, ToSocketAddrs};
use std::time::Duration;

/// The most bytes a response body may have when the caller sets no lower limit (a shard read
/// whole by a server that ignores ranges).
pub const MAX_BODY_BYTES: u64 = 1 << 30;

/// The root URL of a store served over HTTP.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct HttpRoot {
    host: String,
    port: u16,
    /// The path below the host, without a trailing slash.
    path: String,
    timeout: Duration,
}

/// One response.
struct Response {
    status: u16,
    length: Option<u64>,
    body: Vec<u8>,
}

impl HttpRoot {
    /// Parses `http://host[:port][/path]`, with the timeout of `LUMIVOL_HTTP_TIMEOUT` (seconds,
    /// default 30).
    pub fn parse(url: &str) -> Result<HttpRoot, String> {
        let timeout = std::env::var("LUMIVOL_HTTP_TIMEOUT")
            .ok()
            .and_then(|s| s.parse::<f64>().ok())
            .filter(|s| s.is_finite() && *s > 0.0)
            .map_or(Duration::from_secs(30), Duration::from_secs_f64);
        if url.starts_with("https://") {
            return Err(format!(
                "{url}: https needs TLS, which this build does not carry: serve the store over http (on a \
                 trusted network), or mount it"
            ));
        }
        let rest = url.strip_prefix("http://").ok_or_else(|| format!("{url}: not an http:// URL"))?;
        let (authority, path) = rest.split_once('/').map_or((rest, ""), |(a, p)| (a, p));
        let (host, port) = match authority.rsplit_once(':') {
            Some((h, p)) => (h, p.parse::<u16>().map_err(|_| format!("{url}: bad port {p:?}"))?),
            None => (authority, 80),
        };
        if host.is_empty() || host.contains(['/', '@', ' ']) {
            return Err(format!("{url}: bad host {host:?}"));
        }
        let path = path.trim_end_matches('/');
        if path.bytes().any(|b| b <= b' ' || b == 0x7f) {
            return Err(format!("{url}: spaces and control characters in a URL must be %-escaped"));
        }
        Ok(HttpRoot { host: host.to_string(), port, path: format!("/{path}"), timeout })
    }

    /// The same root with another timeout.
    pub fn with_timeout(self, timeout: Duration) -> HttpRoot {
        HttpRoot { timeout, ..self }
    }

    /// The URL of `key` below the root.
    pub fn url(&self, key: &str) -> String {
        format!("http://{}:{}{}", self.host, self.port, self.target(key))
    }

    fn target(&self, key: &str) -> String {
        let mut t = self.path.trim_end_matches('/').to_string();
        for part in key.split('/').filter(|p| !p.is_empty()) {
            t.push('/');
            for b in part.bytes() {
                if b.is_ascii_alphanumeric() || b"-._~".contains(&b) {
                    t.push(b as char);
                } else {
                    t.push_str(&format!("%{b:02X}"));
                }
            }
        }
        if t.is_empty() {
            t.push('/');
        }
        t
    }

    fn request(
        &self,
        method: &str,
        key: &str,
        range: Option<(u64, Option<u64>)>,
        max: u64,
    ) -> Result<Response, String> {
        let url = self.url(key);
        let err = |e: std::io::Error| match e.kind() {
            std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut => {
                let t = self.timeout.as_secs_f64();
                format!(
                    "{url}: no answer within {t:.0} s, or none complete within {:.0} s (the server stalls)",
                    4.0 * t
                )
            }
            _ => format!("{url}: {e}"),
        };
        let addr = (self.host.as_str(), self.port)
            .to_socket_addrs()
            .map_err(err)?
            .next()
            .ok_or_else(|| format!("{url}: the host has no address"))?;
        let mut s = TcpStream::connect_timeout(&addr, self.timeout).map_err(err)?;
        s.set_read_timeout(Some(self.timeout)).map_err(err)?;
        s.set_write_timeout(Some(self.timeout)).map_err(err)?;
        let range = match range {
            Some((a, Some(n))) if n > 0 => format!("Range: bytes={a}-{}\r\n", a + n - 1),
            Some((a, None)) if a > 0 => format!("Range: bytes={a}-\r\n"),
            _ => String::new(),
        };
        let req = format!(
            "{method} {} HTTP/1.1\r\nHost: {}:{}\r\n{range}User-Agent: lumivol\r\nAccept-Encoding: identity\r\nConnection: close\r\n\r\n",
            self.target(key),
            self.host,
            self.port
        );
        s.write_all(req.as_bytes()).map_err(err)?;
        let mut r =
            BufReader::new(Deadline { inner: s, until: std::time::Instant::now() + 4 * self.timeout });
        let mut line = String::new();
        r.by_ref().take(8192).read_line(&mut line).map_err(err)?;
        let status = line
            .split_whitespace()
            .nth(1)
            .and_then(|c| c.parse::<u16>().ok())
            .filter(|_| line.starts_with("HTTP/1."))
            .ok_or_else(|| format!("{url}: not an HTTP response ({:?})", line.trim_end()))?;
        let (mut length, mut chunked) = (None, false);
        for _ in 0..200 {
            line.clear();
            r.by_ref().take(8192).read_line(&mut line).map_err(err)?;
            let h = line.trim_end();
            if h.is_empty() {
                break;
            }
            let Some((name, value)) = h.split_once(':') else { continue };
            let (name, value) = (name.trim().to_ascii_lowercase(), value.trim());
            if name == "content-length" {
                length =
                    Some(value.parse::<u64>().map_err(|_| format!("{url}: bad Content-Length {value:?}"))?);
            } else if name == "transfer-encoding" && value.to_ascii_lowercase().contains("chunked") {
                chunked = true;
            }
        }
        if method == "HEAD" || !(200..300).contains(&status) {
            return Ok(Response { status, length, body: Vec::new() });
        }
        let too_big = |n: u64| format!("{url}: a body of {n} bytes, more than the {max} expected (refused)");
        let body = if chunked {
            read_chunked(&mut r, max).map_err(|e| match e {
                Chunked::Io(e) => err(e),
                Chunked::Bad(m) => format!("{url}: {m}"),
                Chunked::TooBig(n) => too_big(n),
            })?
        } else if let Some(n) = length {
            if n > max {
                return Err(too_big(n));
            }
            let mut b = Vec::with_capacity(n as usize);
            r.by_ref().take(n).read_to_end(&mut b).map_err(err)?;
            if (b.len() as u64) < n {
                return Err(format!("{url}: the body ended after {} of {n} bytes", b.len()));
            }
            b
        } else {
            let mut b = Vec::new();
            r.by_ref().take(max + 1).read_to_end(&mut b).map_err(err)?;
            if b.len() as u64 > max {
                return Err(too_big(b.len() as u64));
            }
            b
        };
        Ok(Response { status, length, body })
    }

    /// The size of `key`, or `None` when the server says 404.
    pub fn size(&self, key: &str) -> Result<Option<u64>, String> {
        let r = self.request("HEAD", key, None, 0)?;
        match r.status {
            404 => Ok(None),
            200..=299 => r.length.map(Some).ok_or_else(|| format!("{}: no Content-Length", self.url(key))),
            s => Err(format!("{}: HTTP {s}", self.url(key))),
        }
    }

    /// `key`'s bytes `offset .. offset + len` (to the end without `len`), at most `max` bytes;
    /// `None` when the server says 404.
    pub fn get(&self, key: &str, offset: u64, len: Option<u64>, max: u64) -> Result<Option<Vec<u8>>, String> {
        let ranged = offset > 0 || len.is_some();
        // A server that ignores the range sends the whole file: allow for it, up to the limit.
        let limit = if ranged { MAX_BODY_BYTES.max(max) } else { max };
        let r = self.request("GET", key, ranged.then_some((offset, len)), limit)?;
        match r.status {
            404 => Ok(None),
            206 => Ok(Some(r.body)),
            200 => {
                let b = r.body;
                let start = (offset as usize).min(b.len());
                let end = len.map_or(b.len(), |n| (start + n as usize).min(b.len()));
                if len.is_some_and(|n| (end - start) as u64 != n) {
                    return Err(format!(
                        "{}: bytes {offset}+{len:?} asked for, the file has {}",
                        self.url(key),
                        b.len()
                    ));
                }
                Ok(Some(b[start..end].to_vec()))
            }
            s => Err(format!("{}: HTTP {s}", self.url(key))),
        }
    }
}

/// A reader that fails once its deadline has passed: a server that trickles a byte at a time
/// (each within the socket's read timeout) cannot hold a request open for longer than four
/// timeouts.
struct Deadline<R> {
    inner: R,
    until: std::time::Instant,
}

impl<R: Read> Read for Deadline<R> {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        if std::time::Instant::now() > self.until {
            return Err(std::io::Error::new(std::io::ErrorKind::TimedOut, "the response is too slow"));
        }
        self.inner.read(buf)
    }
}

enum Chunked {
    Io(std::io::Error),
    Bad(&'static str),
    TooBig(u64),
}

/// A chunked body, at most `max` bytes.
fn read_chunked(r: &mut impl BufRead, max: u64) -> Result<Vec<u8>, Chunked> {
    let mut body = Vec::new();
    let mut line = String::new();
    loop {
        line.clear();
        r.by_ref().take(1024).read_line(&mut line).map_err(Chunked::Io)?;
        let size = line.trim().split(';').next().unwrap_or("");
        let n =
            u64::from_str_radix(size, 16).map_err(|_| Chunked::Bad("bad chunk size in a chunked body"))?;
        if n == 0 {
            return Ok(body);
        }
        if body.len() as u64 + n > max {
            return Err(Chunked::TooBig(body.len() as u64 + n));
        }
        let start = body.len();
        r.by_ref().take(n).read_to_end(&mut body).map_err(Chunked::Io)?;
        if (body.len() - start) as u64 != n {
            return Err(Chunked::Bad("a chunked body ended early"));
        }
        line.clear();
        r.by_ref().take(2).read_line(&mut line).map_err(Chunked::Io)?;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn urls_parse_and_keys_are_escaped() {
        // The root as written (already escaped), the keys escaped.
        let r = HttpRoot::parse("http://127.0.0.1:8123/data/a%20b.zarr/").unwrap();
        assert_eq!(r.url("0/c/1/2"), "http://127.0.0.1:8123/data/a%20b.zarr/0/c/1/2");
        assert_eq!(r.url("x y"), "http://127.0.0.1:8123/data/a%20b.zarr/x%20y");
        assert!(HttpRoot::parse("http://host/a b").unwrap_err().contains("escaped"));
        assert_eq!(HttpRoot::parse("http://host").unwrap().url("zarr.json"), "http://host:80/zarr.json");
        assert!(HttpRoot::parse("https://host/x").unwrap_err().contains("TLS"));
        assert!(HttpRoot::parse("ftp://host/x").is_err());
        assert!(HttpRoot::parse("http://host:99999/x").is_err());
        assert!(HttpRoot::parse("http://:80/x").is_err());
    }

    #[test]
    fn chunked_bodies_are_read_and_bounded() {
        let mut r = &b"4\r\nWiki\r\n5;x=1\r\npedia\r\n0\r\n\r\n"[..];
        assert_eq!(read_chunked(&mut r, 100).ok().unwrap(), b"Wikipedia");
        let mut r = &b"ffffffff\r\n"[..];
        assert!(matches!(read_chunked(&mut r, 100), Err(Chunked::TooBig(_))));
        let mut r = &b"zz\r\n"[..];
        assert!(matches!(read_chunked(&mut r, 100), Err(Chunked::Bad(_))));
    }
}
