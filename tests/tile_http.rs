//! A tile set served by an ordinary static HTTP server (started here on 127.0.0.1, serving the
//! set's real files): streamed like the folder, errors retried with back-off, a stalled or failing
//! tile drawn from its ancestor and named, never a hang or a panic.

mod common;

use std::collections::HashMap;
use std::io::{BufRead, BufReader, Write};
use std::net::{TcpListener, TcpStream};
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use common::tile_sets::{jacksboro_set, low_camera};
use heritage_lod::terrain::select::SelectParams;
use heritage_lod::terrain::tiles::fetch::HttpOptions;
use heritage_lod::terrain::tiles::read::TileSet;
use heritage_lod::terrain::tiles::stream::StreamedTerrain;

/// What the server does with a request for a path.
#[derive(Clone, Copy, PartialEq)]
enum Answer {
    Serve,
    /// 503 for the first `n` requests of each path, then the file.
    FailFirst(u32),
    /// Never answers requests for paths ending so.
    StallOn(&'static str),
    /// 500 for paths ending so.
    FailOn(&'static str),
}

/// A static file server over `dir`; logs every path asked for.
struct Server {
    base: String,
    log: Arc<Mutex<Vec<String>>>,
}

fn serve(dir: PathBuf, answer: Answer) -> Server {
    let listener = TcpListener::bind("127.0.0.1:0").expect("a local port");
    let base = format!("http://{}", listener.local_addr().expect("bound"));
    let log = Arc::new(Mutex::new(Vec::new()));
    let counts = Arc::new(Mutex::new(HashMap::<String, u32>::new()));
    let shared = (log.clone(), counts);
    std::thread::spawn(move || {
        for stream in listener.incoming().flatten() {
            let (dir, (log, counts)) = (dir.clone(), shared.clone());
            std::thread::spawn(move || answer_one(stream, &dir, answer, (&log, &counts)));
        }
    });
    Server { base, log }
}

type Shared<'a> = (&'a Mutex<Vec<String>>, &'a Mutex<HashMap<String, u32>>);

fn answer_one(stream: TcpStream, dir: &Path, answer: Answer, (log, counts): Shared) {
    let mut reader = BufReader::new(stream.try_clone().expect("a socket"));
    let mut request = String::new();
    if reader.read_line(&mut request).is_err() {
        return;
    }
    loop {
        let mut header = String::new();
        match reader.read_line(&mut header) {
            Ok(n) if n > 2 => continue,
            _ => break,
        }
    }
    let path = request
        .split_whitespace()
        .nth(1)
        .unwrap_or("/")
        .trim_start_matches('/')
        .to_string();
    log.lock().expect("log").push(path.clone());
    let seen = {
        let mut counts = counts.lock().expect("counts");
        let n = counts.entry(path.clone()).or_insert(0);
        *n += 1;
        *n
    };
    let status = match answer {
        Answer::StallOn(end) if path.ends_with(end) => {
            std::thread::sleep(Duration::from_secs(30));
            return;
        }
        Answer::FailOn(end) if path.ends_with(end) => Some("500 Internal Server Error"),
        Answer::FailFirst(n) if seen <= n => Some("503 Service Unavailable"),
        _ => None,
    };
    let mut stream = stream;
    let reply = match (status, std::fs::read(dir.join(&path))) {
        (Some(status), _) => {
            format!("HTTP/1.1 {status}\r\nContent-Length: 0\r\nConnection: close\r\n\r\n")
                .into_bytes()
        }
        (None, Ok(body)) => {
            let mut r = format!(
                "HTTP/1.1 200 OK\r\nContent-Length: {}\r\nContent-Type: application/octet-stream\r\nConnection: close\r\n\r\n",
                body.len()
            )
            .into_bytes();
            r.extend(body);
            r
        }
        (None, Err(_)) => {
            b"HTTP/1.1 404 Not Found\r\nContent-Length: 0\r\nConnection: close\r\n\r\n".to_vec()
        }
    };
    let _ = stream.write_all(&reply);
}

fn quick() -> HttpOptions {
    HttpOptions {
        timeout: Duration::from_millis(400),
        retries: 3,
        backoff: Duration::from_millis(20),
    }
}

fn streamed(base: &str) -> StreamedTerrain {
    let set = TileSet::open_url(base, quick()).expect("the served set opens");
    StreamedTerrain::new(Arc::new(set), 64 << 20, 2)
}

#[test]
fn a_served_set_streams_to_the_same_selection_as_the_folder() {
    let dir = tempfile::tempdir().unwrap();
    let map = jacksboro_set(dir.path());
    let server = serve(dir.path().to_path_buf(), Answer::Serve);
    let camera = low_camera(&map);
    let params = SelectParams::default();
    let local = StreamedTerrain::open(dir.path(), 64 << 20, 2).unwrap();
    let want = local.select_complete(&camera, &params);
    assert!(want.waiting.is_empty());
    let remote = streamed(&server.base);
    let got = remote.select_complete(&camera, &params);
    assert!(got.waiting.is_empty() && got.streaming_error_px == 0.0);
    assert_eq!(got.nodes, want.nodes);
    let log = server.log.lock().unwrap();
    assert!(log.iter().any(|p| p == "tileset.json") && log.iter().any(|p| p == "nodes.bin"));
    assert!(
        log.iter().filter(|p| p.ends_with(".tif")).count() > 10,
        "{log:?}"
    );
}

#[test]
fn server_errors_are_retried_with_back_off() {
    let dir = tempfile::tempdir().unwrap();
    let map = jacksboro_set(dir.path());
    let server = serve(dir.path().to_path_buf(), Answer::FailFirst(2));
    let remote = streamed(&server.base);
    let selection = remote.select_complete(&low_camera(&map), &SelectParams::default());
    assert!(
        selection.waiting.is_empty(),
        "every tile arrived after its retries"
    );
    assert_eq!(remote.cache.stats().failed, 0);
    let log = server.log.lock().unwrap();
    let root_tile = log.iter().filter(|p| *p == "0/0/0.tif").count();
    assert_eq!(root_tile, 3, "two 503s, then the file: {log:?}");
}

#[test]
fn a_stalled_or_failing_tile_is_drawn_from_its_ancestor_and_named() {
    let dir = tempfile::tempdir().unwrap();
    let map = jacksboro_set(dir.path());
    let camera = low_camera(&map);
    let params = SelectParams::default();
    let local = StreamedTerrain::open(dir.path(), 64 << 20, 2).unwrap();
    let full = local.select_complete(&camera, &params);
    assert!(full.waiting.is_empty());
    let finest = full
        .nodes
        .iter()
        .map(|n| local.tile_of(n.id))
        .max_by_key(|t| t.level)
        .expect("nodes drawn");
    let end: &'static str =
        Box::leak(format!("{}/{}/{}.tif", finest.level, finest.x, finest.y).into_boxed_str());
    for answer in [Answer::StallOn(end), Answer::FailOn(end)] {
        let server = serve(dir.path().to_path_buf(), answer);
        let remote = streamed(&server.base);
        let start = Instant::now();
        let first = remote.select(&camera, &params);
        assert!(
            start.elapsed() < Duration::from_millis(300),
            "a frame never waits"
        );
        assert!(first.nodes.is_empty());
        let selection = remote.select_complete(&camera, &params);
        assert!(
            start.elapsed() < Duration::from_secs(10),
            "gives up after its retries"
        );
        let failure = remote.cache.failure(finest).expect("the tile failed");
        assert!(
            failure.contains(&server.base) && failure.contains(end),
            "{failure}"
        );
        let why = if answer == Answer::FailOn(end) {
            "HTTP 500"
        } else {
            "timeout"
        };
        assert!(failure.contains(why), "{failure}");
        assert!(selection.streaming_error_px > 0.0);
        assert!(selection
            .nodes
            .iter()
            .all(|n| remote.tile_of(n.id) != finest));
        assert_eq!(remote.cache.stats().failed, 1);
    }
}

#[test]
fn no_server_or_no_set_is_a_clear_error() {
    let closed = TcpListener::bind("127.0.0.1:0").unwrap();
    let base = format!("http://{}", closed.local_addr().unwrap());
    drop(closed);
    let err = format!("{:#}", TileSet::open_url(&base, quick()).unwrap_err());
    assert!(
        err.contains(&base) && err.contains("tileset.json") && err.contains("4 tries"),
        "{err}"
    );
    let empty = tempfile::tempdir().unwrap();
    let server = serve(empty.path().to_path_buf(), Answer::Serve);
    let err = TileSet::open_url(&server.base, quick())
        .unwrap_err()
        .to_string();
    assert!(err.contains("not a tile set"), "{err}");
}

#[test]
fn render_draws_a_served_tile_set_as_it_draws_the_folder() {
    let dir = tempfile::tempdir().unwrap();
    let set = dir.path().join("set");
    jacksboro_set(&set);
    let server = serve(set.clone(), Answer::Serve);
    let (from_folder, _) = common::render_heightmap(dir.path(), set.as_os_str(), "folder.png");
    let served = std::ffi::OsStr::new(&server.base);
    let (served, said) = common::render_heightmap(dir.path(), served, "served.png");
    assert!(said.contains("streaming: +0.00 px"), "{said}");
    assert!(from_folder == served, "the same pixels over HTTP");
    let log = server.log.lock().unwrap();
    assert!(log.iter().any(|p| p == "tileset.json") && log.iter().any(|p| p.ends_with(".tif")));
}
