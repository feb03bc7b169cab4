//! `occmap view`'s server, over raw HTTP: where it listens, what it refuses
//! (climbing paths, other methods, other hosts), no CORS, a map file that
//! changes while served, and the level-of-detail answers. The page itself is
//! tested in a browser (python/tests/test_viewer.py).

mod common;

use common::cli::{occmap, text, tmp};
use occmap::{Dims, Map, MapConfig};
use std::io::{BufRead, BufReader, Read, Write};
use std::net::TcpStream;
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

const RES: f64 = 0.5;

fn map_of(cells: &[[i32; 3]]) -> Map {
    let config = MapConfig {
        resolution: RES,
        dims: Dims::Three,
        ..MapConfig::default()
    };
    let mut m = Map::new(config);
    let occupied = m.config.fixed().l_occupied + 1000;
    for &c in cells {
        m.set(c, occupied);
    }
    m
}

fn write_map(m: &Map, path: &Path) {
    occmap::io::occ::write_occ(m, path).unwrap();
}

/// `occmap view PATH --port 0 ARGS` until dropped; `addr` is host:port.
struct Server {
    child: Child,
    addr: String,
    url: String,
}

impl Server {
    fn start(map: &Path, args: &[&str]) -> Server {
        let mut child = Command::new(env!("CARGO_BIN_EXE_occmap"))
            .arg("view")
            .arg(map)
            .args(["--port", "0"])
            .args(args)
            .stdout(Stdio::piped())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        let mut line = String::new();
        BufReader::new(child.stdout.take().unwrap())
            .read_line(&mut line)
            .unwrap();
        let url = line
            .split_whitespace()
            .find(|w| w.starts_with("http://"))
            .unwrap_or_else(|| panic!("no URL in {line:?}"))
            .to_string();
        let addr = url
            .trim_start_matches("http://")
            .trim_end_matches('/')
            .to_string();
        Server { child, addr, url }
    }

    fn port(&self) -> u16 {
        self.addr.rsplit(':').next().unwrap().parse().unwrap()
    }

    /// One request, sent as written (`METHOD TARGET`), with a Host header
    /// of the server's own address unless `extra` gives one.
    fn raw(&self, method_target: &str, extra: &str) -> (u16, String, Vec<u8>) {
        let port = self.port();
        let mut s = TcpStream::connect(("127.0.0.1", port)).unwrap();
        let host = if extra.contains("Host:") {
            String::new()
        } else {
            format!("Host: 127.0.0.1:{port}\r\n")
        };
        write!(
            s,
            "{method_target} HTTP/1.1\r\n{host}{extra}Connection: close\r\nContent-Length: 0\r\n\r\n"
        )
        .unwrap();
        let mut all = Vec::new();
        s.read_to_end(&mut all).unwrap();
        let split = all
            .windows(4)
            .position(|w| w == b"\r\n\r\n")
            .expect("a header");
        let head = String::from_utf8_lossy(&all[..split]).into_owned();
        let status = head.split_whitespace().nth(1).unwrap().parse().unwrap();
        let body = &all[split + 4..];
        let chunked = head
            .to_ascii_lowercase()
            .contains("transfer-encoding: chunked");
        let body = if chunked {
            unchunk(body)
        } else {
            body.to_vec()
        };
        (status, head, body)
    }

    fn get(&self, target: &str) -> (u16, Vec<u8>) {
        let (status, _, body) = self.raw(&format!("GET {target}"), "");
        (status, body)
    }

    fn json(&self, target: &str) -> serde_json::Value {
        let (status, body) = self.get(target);
        assert_eq!(status, 200, "{target}: {}", String::from_utf8_lossy(&body));
        serde_json::from_slice(&body).unwrap()
    }
}

impl Drop for Server {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// The body of a chunked transfer: hex size, CRLF, data, CRLF, ..., 0.
fn unchunk(mut b: &[u8]) -> Vec<u8> {
    let mut out = Vec::new();
    loop {
        let eol = b.windows(2).position(|w| w == b"\r\n").unwrap();
        let n = usize::from_str_radix(std::str::from_utf8(&b[..eol]).unwrap().trim(), 16).unwrap();
        if n == 0 {
            return out;
        }
        out.extend_from_slice(&b[eol + 2..eol + 2 + n]);
        b = &b[eol + 4 + n..];
    }
}

/// Keys of an `OCCV` cell block.
fn keys_of(block: &[u8]) -> (u32, Vec<[i32; 3]>) {
    assert_eq!(&block[..4], b"OCCV");
    let u = |i: usize| u32::from_le_bytes(block[i..i + 4].try_into().unwrap());
    let (level, n) = (u(4), u(8) as usize);
    let keys = (0..n)
        .map(|i| [0, 1, 2].map(|a| u(16 + 12 * i + 4 * a) as i32))
        .collect();
    (level, keys)
}

/// The listening sockets of /proc/net/tcp on `port`, as "ADDR:PORT" in its hex.
fn listening_on(port: u16) -> Vec<String> {
    let table = std::fs::read_to_string("/proc/net/tcp").unwrap();
    table
        .lines()
        .skip(1)
        .filter_map(|l| {
            let f: Vec<&str> = l.split_whitespace().collect();
            (f[3] == "0A" && f[1].ends_with(&format!(":{port:04X}"))).then(|| f[1].to_string())
        })
        .collect()
}

#[test]
fn it_listens_on_127_0_0_1_unless_host_says_otherwise() {
    let dir = tmp("view", "bind");
    let map = dir.join("m.occ");
    write_map(&map_of(&[[0, 0, 0]]), &map);
    let s = Server::start(&map, &[]);
    assert!(s.url.starts_with("http://127.0.0.1:"), "{}", s.url);
    assert_eq!(
        listening_on(s.port()),
        vec![format!("0100007F:{:04X}", s.port())]
    );
    drop(s);
    let s = Server::start(&map, &["--host", "0.0.0.0"]);
    assert_eq!(
        listening_on(s.port()),
        vec![format!("00000000:{:04X}", s.port())]
    );
}

#[test]
fn paths_that_climb_or_are_absolute_are_404_and_nothing_is_read_from_disk() {
    let dir = tmp("view", "paths");
    let map = dir.join("m.occ");
    write_map(&map_of(&[[0, 0, 0]]), &map);
    std::fs::write(dir.join("secret.txt"), "SECRET-CONTENTS").unwrap();
    let s = Server::start(&map, &[]);
    assert_eq!(s.get("/").0, 200);
    assert_eq!(s.get("/viewer.js").0, 200);
    let d = dir.display().to_string();
    for target in [
        "/secret.txt".to_string(),
        "/m.occ".to_string(),
        "/../secret.txt".to_string(),
        "/api/../../secret.txt".to_string(),
        "/%2e%2e/secret.txt".to_string(),
        "/%2E%2E%2Fsecret.txt".to_string(),
        "/..%5csecret.txt".to_string(),
        "//etc/passwd".to_string(),
        "/etc/passwd".to_string(),
        format!("{d}/secret.txt"),
        format!("/{d}/secret.txt"),
        format!("http://127.0.0.1:{}{d}/secret.txt", s.port()),
        "/viewer.js/..".to_string(),
        "/./viewer.js".to_string(),
    ] {
        let (status, body) = s.get(&target);
        assert_eq!(status, 404, "{target}");
        assert!(
            !String::from_utf8_lossy(&body).contains("SECRET"),
            "{target}"
        );
    }
}

#[test]
fn methods_other_than_get_are_refused_and_no_cors_headers_are_sent() {
    let dir = tmp("view", "methods");
    let map = dir.join("m.occ");
    write_map(&map_of(&[[0, 0, 0]]), &map);
    let s = Server::start(&map, &[]);
    for m in ["POST", "PUT", "DELETE", "PATCH", "HEAD", "OPTIONS"] {
        for target in ["/", "/api/info", "/api/query?p=0,0,0"] {
            let (status, head, _) = s.raw(&format!("{m} {target}"), "");
            assert_eq!(status, 405, "{m} {target}");
            assert!(head.contains("Allow: GET"), "{m} {target}: {head}");
        }
    }
    for target in ["/", "/api/info", "/api/cells?level=0", "/nothing"] {
        let (_, head, _) = s.raw(&format!("GET {target}"), "Origin: http://evil.example\r\n");
        assert!(
            !head.to_ascii_lowercase().contains("access-control"),
            "{target}: {head}"
        );
    }
}

#[test]
fn a_request_for_another_host_is_refused_on_loopback() {
    let dir = tmp("view", "host");
    let map = dir.join("m.occ");
    write_map(&map_of(&[[0, 0, 0]]), &map);
    let s = Server::start(&map, &[]);
    let (status, _, _) = s.raw("GET /api/info", "Host: attacker.example:80\r\n");
    assert_eq!(status, 403);
    let port = s.port();
    let (status, _, _) = s.raw("GET /api/info", &format!("Host: localhost:{port}\r\n"));
    assert_eq!(status, 200);
}

fn wait_for(what: &str, mut ok: impl FnMut() -> bool) {
    let t = Instant::now();
    while !ok() {
        assert!(t.elapsed() < Duration::from_secs(15), "timed out: {what}");
        std::thread::sleep(Duration::from_millis(100));
    }
}

#[test]
fn a_changed_map_file_is_served_whole_in_its_new_version_and_a_bad_one_is_reported() {
    let dir = tmp("view", "change");
    let map = dir.join("m.occ");
    let a = map_of(&[[0, 0, 0], [4, 0, 0]]);
    let b = map_of(&[[0, 0, 0], [1, 1, 1], [2, 2, 2], [3, 3, 3], [-4, 2, 1]]);
    write_map(&a, &map);
    let s = Server::start(&map, &[]);
    let info = s.json("/api/info");
    let va = info["version"].as_str().unwrap().to_string();
    assert_eq!(info["levels"][0], 2);
    let (st, body) = s.get(&format!("/api/cells?level=0&v={va}"));
    assert_eq!((st, keys_of(&body).1.len()), (200, 2));

    // A writer that replaces the file (write beside it, rename over it).
    let beside = dir.join("m.occ.new");
    write_map(&b, &beside);
    std::fs::rename(&beside, &map).unwrap();
    let mut vb = String::new();
    wait_for("the new version", || {
        vb = s.json("/api/info")["version"].as_str().unwrap().to_string();
        vb != va
    });
    let info = s.json("/api/info");
    assert_eq!(info["levels"][0], 5);
    assert!(info["problem"].is_null());
    // The page's requests name their version: the old one is refused, so
    // it cannot mix cells of both.
    assert_eq!(s.get(&format!("/api/cells?level=0&v={va}")).0, 409);
    assert_eq!(s.get(&format!("/api/query?p=0.75,0.75,0.75&v={va}")).0, 409);
    let (st, body) = s.get(&format!("/api/cells?level=0&v={vb}"));
    assert_eq!(st, 200);
    let mut keys = keys_of(&body).1;
    keys.sort();
    assert_eq!(
        keys,
        vec![[-4, 2, 1], [0, 0, 0], [1, 1, 1], [2, 2, 2], [3, 3, 3]]
    );
    let q = s.json(&format!("/api/query?p=0.75,0.75,0.75&v={vb}"));
    assert_eq!(q["state"], "occupied");

    // A writer in place that is cut off half way: reported, and the last
    // good version is still the one served.
    let bytes = occmap::io::occ::encode_occ(&a);
    std::fs::write(&map, &bytes[..bytes.len() / 2]).unwrap();
    wait_for("the report", || !s.json("/api/info")["problem"].is_null());
    let info = s.json("/api/info");
    assert_eq!(info["version"], vb.as_str());
    assert!(
        info["problem"].as_str().unwrap().contains("m.occ"),
        "{}",
        info["problem"]
    );
    let (st, body) = s.get(&format!("/api/cells?level=0&v={vb}"));
    assert_eq!((st, keys_of(&body).1.len()), (200, 5));
    // Once the write completes, the file is served again.
    std::fs::write(&map, &bytes).unwrap();
    wait_for("the completed file", || {
        let i = s.json("/api/info");
        i["problem"].is_null() && i["levels"][0] == 2
    });
}

#[test]
fn the_pyramid_merges_2x2x2_cells_and_detail_stays_within_its_budget() {
    let dir = tmp("view", "lod");
    let map = dir.join("m.occ");
    // A floor of 120 x 120 cells and a wall on it: 14,400 + 3,600 cells.
    let mut cells = Vec::new();
    for x in 0..120 {
        for y in 0..120 {
            cells.push([x, y, 0]);
        }
        for z in 1..31 {
            cells.push([x, 60, z]);
        }
    }
    write_map(&map_of(&cells), &map);
    let s = Server::start(&map, &["--budget", "1000"]);
    let info = s.json("/api/info");
    let levels: Vec<u64> = info["levels"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_u64().unwrap())
        .collect();
    assert_eq!(levels[0], cells.len() as u64);
    // Level 1: the floor's 60 x 60 and the wall's 60 x 15 (its z 1 merges
    // with the floor's 0 at z 0), 2 x 2 x 2 blocks each.
    assert_eq!(levels[1], 3600 + 60 * 15);
    assert!(levels.windows(2).all(|w| w[1] < w[0]), "{levels:?}");
    // Every level-1 cell has an occupied child, and every cell a parent.
    let (l, k1) = keys_of(&s.get("/api/cells?level=1").1);
    assert_eq!(l, 1);
    let mut parents: Vec<[i32; 3]> = cells.iter().map(|c| c.map(|v| v >> 1)).collect();
    parents.sort();
    parents.dedup();
    let mut k1 = k1;
    k1.sort();
    assert_eq!(k1, parents);
    // A box of 10 x 10 x 1 cells near the floor's corner, under a budget of
    // 150: level 0 fits (100 cells) and is what comes back.
    let (l, k) = keys_of(
        &s.get("/api/detail?min=0,0,0&max=4.9,4.9,0.4&below=3&budget=150")
            .1,
    );
    assert_eq!((l, k.len()), (0, 100));
    assert!(k.iter().all(|c| c[0] < 10 && c[1] < 10 && c[2] == 0));
    // Under a budget of 50, level 1 (25 cells) does.
    let (l, k) = keys_of(
        &s.get("/api/detail?min=0,0,0&max=4.9,4.9,0.4&below=3&budget=50")
            .1,
    );
    assert_eq!((l, k.len()), (1, 25));
    // Nothing finer than level 3 fits 5 cells: none, at level 3.
    let (l, k) = keys_of(
        &s.get("/api/detail?min=0,0,0&max=4.9,4.9,0.4&below=3&budget=5")
            .1,
    );
    assert_eq!((l, k.len()), (3, 0));
    // Bad parameters are 400 with the reason.
    let (st, body) = s.get("/api/detail?min=0,0&max=1,1,1&below=1&budget=5");
    assert_eq!(st, 400);
    assert!(String::from_utf8_lossy(&body).contains("min"));
    assert_eq!(s.get("/api/cells?level=99").0, 400);
}

#[test]
fn export_writes_one_html_file_with_the_data_and_refuses_big_maps() {
    let dir = tmp("view", "export");
    let small = dir.join("small.occ");
    write_map(&map_of(&[[0, 0, 0], [3, 1, 2]]), &small);
    let o = occmap(&dir, &["export", "small.occ", "small.html"]);
    assert!(o.status.success(), "{}", text(&o));
    let html = std::fs::read_to_string(dir.join("small.html")).unwrap();
    assert!(html.contains("window.OCCMAP_EMBED = {"));
    assert!(!html.contains("<script src="), "scripts must be inline");
    assert!(!html.contains("http://") && !html.contains("https://"));

    let mut cells = Vec::new();
    for x in 0..101 {
        for y in 0..100 {
            for z in 0..100 {
                cells.push([x, y, z]);
            }
        }
    }
    write_map(&map_of(&cells), &dir.join("big.occ"));
    let o = occmap(&dir, &["export", "big.occ", "big.html"]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("occmap view big.occ"), "{}", text(&o));
    assert!(!dir.join("big.html").exists());
}

#[test]
fn bad_flags_and_missing_maps_are_clear_errors() {
    let dir = tmp("view", "flags");
    let o = occmap(&dir, &["view", "missing.occ", "--port", "0"]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("missing.occ"), "{}", text(&o));
    write_map(&map_of(&[[0, 0, 0]]), &dir.join("m.occ"));
    let o = occmap(&dir, &["view", "m.occ", "--host", "nowhere", "--port", "0"]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("--host"), "{}", text(&o));
}

#[test]
fn free_space_is_served_at_the_finest_level_within_its_budget() {
    let dir = tmp("view", "free");
    let map = dir.join("m.occ");
    let mut m = map_of(&[[0, 0, 9]]);
    let free = m.config.fixed().l_occupied - 1000;
    // A block of 16 x 16 x 8 free cells under the occupied one: 2,048
    // cells, 256 at level 1 (where the pyramid stops: under 1,000).
    let mut want = Vec::new();
    for x in 0..16 {
        for y in 0..16 {
            for z in 0..8 {
                m.set([x, y, z], free);
                want.push([x, y, z]);
            }
        }
    }
    write_map(&m, &map);
    let s = Server::start(&map, &[]);
    let info = s.json("/api/info");
    assert_eq!(info["free_cells"], 2048);
    assert_eq!(info["occupied_cells"], 1);
    let (st, body) = s.get("/api/free?budget=3000");
    assert_eq!(st, 200);
    let (l, mut k) = keys_of(&body);
    k.sort();
    assert_eq!((l, k), (0, want.clone()));
    let (l, mut k) = keys_of(&s.get("/api/free?budget=1000").1);
    k.sort();
    let mut parents: Vec<[i32; 3]> = want.iter().map(|c| c.map(|v| v >> 1)).collect();
    parents.sort();
    parents.dedup();
    assert_eq!((l, k), (1, parents));
    // None fits 100: the coarsest level.
    let (l, k) = keys_of(&s.get("/api/free?budget=100").1);
    assert_eq!((l, k.len()), (1, 256));
    // The occupied cell is not free space.
    let (_, k) = keys_of(&s.get("/api/cells?level=0").1);
    assert_eq!(k, vec![[0, 0, 9]]);
    let (st, body) = s.get("/api/free");
    assert_eq!(st, 400, "{}", String::from_utf8_lossy(&body));
    assert!(String::from_utf8_lossy(&body).contains("budget"));
}

/// Every answer the page asks for, from one server, for comparing two.
fn answers(s: &Server) -> Vec<(String, Vec<u8>)> {
    let mut info = s.json("/api/info");
    let levels = info["levels"].as_array().unwrap().len();
    for k in ["name", "version", "loaded_at"] {
        info[k] = serde_json::Value::Null;
    }
    let mut out = vec![("/api/info".to_string(), info.to_string().into_bytes())];
    let mut targets: Vec<String> = (0..levels)
        .map(|l| format!("/api/cells?level={l}"))
        .collect();
    targets.extend([
        "/api/free?budget=50000000".to_string(),
        "/api/free?budget=2000".to_string(),
        "/api/detail?min=10,2,0&max=20,8,4&below=2&budget=100000".to_string(),
    ]);
    for x in [2.1, 10.5, 20.3, 33.7, 46.9] {
        for y in [0.3, 5.1, 9.7] {
            targets.push(format!("/api/query?p={x},{y},1.1"));
        }
    }
    targets.push("/api/ray?o=1,5,1.6&d=1,0.2,0&max_range=30".to_string());
    for t in targets {
        let (st, body) = s.get(&t);
        assert_eq!(st, 200, "{t}: {}", String::from_utf8_lossy(&body));
        out.push((t, body));
    }
    out
}

#[test]
fn a_tile_store_is_served_exactly_as_its_merged_map() {
    let dir = tmp("view", "store");
    let scene = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/tiles/street.toml");
    let scene = scene.to_str().unwrap();
    let flags = [
        "--resolution",
        "0.2",
        "--max-range",
        "8",
        "--backend",
        "cpu",
    ];
    let mut args = vec!["map", scene, "--tiles", "store", "--tile-size", "3.2"];
    args.extend(flags);
    let o = occmap(&dir, &args);
    assert!(o.status.success(), "{}", text(&o));
    let o = occmap(&dir, &["merge", "store", "-o", "merged.occ"]);
    assert!(o.status.success(), "{}", text(&o));
    let tiles = std::fs::read_dir(dir.join("store/tiles")).unwrap().count();
    assert!(
        tiles > 4,
        "{tiles} tile files: the store should have several"
    );

    let served = Server::start(&dir.join("store"), &[]);
    let from_store = answers(&served);
    let from_file = answers(&Server::start(&dir.join("merged.occ"), &[]));
    assert_eq!(from_store.len(), from_file.len());
    for ((t, a), (_, b)) in from_store.iter().zip(&from_file) {
        assert!(
            a == b,
            "{t}: the store's answer differs from the merged map's:\n{}\n{}",
            String::from_utf8_lossy(&a[..a.len().min(300)]),
            String::from_utf8_lossy(&b[..b.len().min(300)])
        );
    }
    let occupied = &from_store[1].1;
    assert!(keys_of(occupied).1.len() > 100, "the street has walls");

    // Queries read tiles as they need them, each checked against the
    // manifest served: a tile damaged since is named, never read as cells.
    let manifest: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.join("store/manifest.json")).unwrap()).unwrap();
    let tile = manifest["tiles"]
        .as_array()
        .unwrap()
        .iter()
        .find(|t| t["known_cells"].as_u64().unwrap() > 0)
        .unwrap();
    let (lo, hi) = (&tile["known_min"], &tile["known_max"]);
    let mid: Vec<f64> = (0..3)
        .map(|a| (lo[a].as_f64().unwrap() + hi[a].as_f64().unwrap()) / 2.0)
        .collect();
    let q = format!("/api/query?p={},{},{}", mid[0], mid[1], mid[2]);
    assert_eq!(served.get(&q).0, 200);
    let file = dir.join("store").join(tile["file"].as_str().unwrap());
    let len = std::fs::metadata(&file).unwrap().len() as usize;
    std::fs::write(&file, vec![0u8; len]).unwrap();
    let (st, body) = served.get(&q);
    let body = String::from_utf8_lossy(&body).into_owned();
    assert_eq!(st, 400, "{body}");
    assert!(body.contains("damaged"), "{body}");
    assert_eq!(served.get("/api/cells?level=0").1, from_store[1].1);

    // A folder that is not a finished store is a clear error.
    std::fs::create_dir_all(dir.join("empty")).unwrap();
    let o = occmap(&dir, &["view", "empty", "--port", "0"]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("manifest.json"), "{}", text(&o));
}
