//! Stores served over HTTP: a store on a local web server (Python's `http.server` on
//! 127.0.0.1, started here) reads to the same levels and blocks as the same store on disk,
//! sharded or not; a missing chunk reads as the fill value with a warning; a server that fails
//! or stalls gives a clear error within the timeout, never a hang or a panic.

mod common;

use common::{generated, written};
use lumivol_core::multires::stream::BlockSource;
use lumivol_core::multires::{BlockLayout, BlockSize};
use lumivol_core::Limits;
use lumivol_zarr::{OmeZarr, Selection, WriteOptions, ZarrBlocks};
use std::io::{Read, Write};
use std::net::{TcpListener, TcpStream};
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// Python's file server over `dir` on a free port of 127.0.0.1, killed when dropped.
struct Server(Child, u16);

impl Drop for Server {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn serve(dir: &Path) -> Option<Server> {
    let port = TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
    let child = Command::new("python3")
        .args(["-m", "http.server", "--bind", "127.0.0.1", &port.to_string(), "--directory"])
        .arg(dir)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn();
    let Ok(child) = child else {
        assert!(std::env::var_os("CI").is_none(), "no python3 under CI to serve a store");
        eprintln!("SKIPPED http stores: no python3 for a local web server");
        return None;
    };
    let server = Server(child, port);
    let t = Instant::now();
    while TcpStream::connect(("127.0.0.1", port)).is_err() {
        assert!(t.elapsed() < Duration::from_secs(20), "the web server did not start");
        std::thread::sleep(Duration::from_millis(50));
    }
    Some(server)
}

fn timeout() {
    // Every test here: 3 s (the default, 30 s, would make the stall test slow).
    std::env::set_var("LUMIVOL_HTTP_TIMEOUT", "3");
}

#[test]
fn a_served_store_reads_as_the_store_on_disk() {
    timeout();
    let dir = tempfile::tempdir().unwrap();
    let vol = generated();
    let plain = WriteOptions { chunk: 16, ..WriteOptions::default() };
    let sharded = WriteOptions { chunk: 8, shard: Some(2), ..WriteOptions::default() };
    written(&vol, dir.path(), "plain.zarr", &plain);
    written(&vol, dir.path(), "sharded.zarr", &sharded);
    let Some(server) = serve(dir.path()) else { return };
    for name in ["plain.zarr", "sharded.zarr"] {
        let local = OmeZarr::open(&dir.path().join(name)).unwrap();
        let url = format!("http://127.0.0.1:{}/{name}", server.1);
        let remote = OmeZarr::open(Path::new(&url)).unwrap();
        assert_eq!(remote.levels.len(), local.levels.len(), "{name}");
        for l in 0..local.levels.len() {
            let sel = Selection { level: l, strict: true, ..Selection::default() };
            let (a, ra) = local.read_level(&sel, &Limits::default()).unwrap();
            let (b, rb) = remote.read_level(&sel, &Limits::default()).unwrap();
            assert_eq!(a.data(), b.data(), "{name} level {l}");
            assert_eq!(a.geometry, b.geometry, "{name} level {l}");
            assert_eq!((ra.missing, rb.missing), (0, 0));
        }
        // Block by block (the streamed path), the same blocks.
        let lay = BlockLayout::new(vol.dims(), BlockSize::B8);
        let (sa, sb) = (
            ZarrBlocks::open(local, Selection::default()).unwrap(),
            ZarrBlocks::open(remote, Selection::default()).unwrap(),
        );
        for b in [0, 7, lay.block_count() - 1] {
            for l in 0..3 {
                assert_eq!(
                    sa.read_block(&lay, b, l).unwrap(),
                    sb.read_block(&lay, b, l).unwrap(),
                    "{name} block {b} level {l}"
                );
            }
        }
        assert!(sb.bytes_read() > 0);
    }
    // A missing chunk: the fill value, with a warning; strict: an error.
    std::fs::remove_file(dir.path().join("plain.zarr/0/c/0/0/0")).unwrap();
    let url = format!("http://127.0.0.1:{}/plain.zarr", server.1);
    let z = OmeZarr::open(Path::new(&url)).unwrap();
    let (v, r) = z.read_level(&Selection::default(), &Limits::default()).unwrap();
    assert_eq!((r.missing, v.value(0, 0, 0)), (1, 0.0));
    let strict = Selection { strict: true, ..Selection::default() };
    assert!(z.read_level(&strict, &Limits::default()).unwrap_err().to_string().contains("missing"));
    // No store there: a clear error.
    let e = OmeZarr::open(Path::new(&format!("http://127.0.0.1:{}/nothing.zarr", server.1))).unwrap_err();
    assert!(e.to_string().contains("no zarr.json or .zattrs"), "{e}");
}

/// A server on a free port that answers with the status line of a body it then sends a byte
/// every half second, forever.
fn trickling_server() -> u16 {
    let l = TcpListener::bind("127.0.0.1:0").unwrap();
    let port = l.local_addr().unwrap().port();
    std::thread::spawn(move || {
        for s in l.incoming() {
            let Ok(mut s) = s else { continue };
            std::thread::spawn(move || {
                let mut buf = [0u8; 4096];
                let _ = s.read(&mut buf);
                let _ = s.write_all(b"HTTP/1.1 200 OK\r\nContent-Length: 1000000\r\n\r\n");
                while s.write_all(b"{").is_ok() {
                    std::thread::sleep(Duration::from_millis(500));
                }
            });
        }
    });
    port
}

/// A server on a free port that answers every request with `reply` (or, with `None`, reads
/// the request and never answers).
fn fake_server(reply: Option<&'static str>) -> u16 {
    let l = TcpListener::bind("127.0.0.1:0").unwrap();
    let port = l.local_addr().unwrap().port();
    std::thread::spawn(move || {
        let mut held = Vec::new();
        for s in l.incoming() {
            let Ok(mut s) = s else { continue };
            let mut buf = [0u8; 4096];
            let _ = s.read(&mut buf);
            match reply {
                Some(r) => {
                    let _ = s.write_all(r.as_bytes());
                }
                None => held.push(s),
            }
        }
    });
    port
}

#[test]
fn a_server_that_fails_or_stalls_gives_an_error_not_a_hang() {
    timeout();
    let port = fake_server(Some("HTTP/1.1 500 Internal Server Error\r\nContent-Length: 0\r\n\r\n"));
    let e = OmeZarr::open(Path::new(&format!("http://127.0.0.1:{port}/s.zarr"))).unwrap_err();
    assert!(e.to_string().contains("HTTP 500"), "{e}");
    let port = fake_server(Some("HTTP/1.1 200 OK\r\nContent-Length: 99999999999\r\n\r\n{"));
    let e = OmeZarr::open(Path::new(&format!("http://127.0.0.1:{port}/s.zarr"))).unwrap_err();
    assert!(e.to_string().contains("more than"), "{e}");
    let port = fake_server(Some("SSH-2.0-OpenSSH\r\n"));
    let e = OmeZarr::open(Path::new(&format!("http://127.0.0.1:{port}/s.zarr"))).unwrap_err();
    assert!(e.to_string().contains("not an HTTP response"), "{e}");
    let port = fake_server(None);
    let t = Instant::now();
    let e = OmeZarr::open(Path::new(&format!("http://127.0.0.1:{port}/s.zarr"))).unwrap_err();
    assert!(e.to_string().contains("stalls"), "{e}");
    assert!(t.elapsed() < Duration::from_secs(10), "{:?}", t.elapsed());
    // A byte every half second, each within the 3 s read timeout: the 12 s deadline ends it.
    let port = trickling_server();
    let t = Instant::now();
    let e = OmeZarr::open(Path::new(&format!("http://127.0.0.1:{port}/s.zarr"))).unwrap_err();
    assert!(e.to_string().contains("stalls"), "{e}");
    assert!(t.elapsed() < Duration::from_secs(20), "{:?}", t.elapsed());
    let e = OmeZarr::open(Path::new("https://127.0.0.1/s.zarr")).unwrap_err();
    assert!(e.to_string().contains("TLS"), "{e}");
}
