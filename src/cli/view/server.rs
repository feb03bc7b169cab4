//! The HTTP side of `occmap view`: read-only, a fixed table of routes.
//!
//! Only GET is answered (anything else: 405). Paths are matched whole
//! against the table below; nothing is read from the disk by path, and a
//! path that is not in the table, holds `..`, a backslash or an empty
//! segment, or is not origin-form (`/...`), is 404. No CORS headers are
//! sent, so other sites' pages cannot read the answers. When bound to a
//! loopback address, a request whose Host header names another host is
//! refused (403), so a DNS-rebinding page cannot reach the server either.

use super::lod::Pyramid;
use super::page;
use super::served::{info_of, Served, Snapshot};
use crate::cli::query;
use serde_json::json;
use std::sync::Arc;
use tiny_http::{Header, Method, Request, Response};

/// The answer to one request.
pub struct Reply {
    pub status: u16,
    pub content_type: &'static str,
    pub body: Vec<u8>,
}

impl Reply {
    fn ok(content_type: &'static str, body: Vec<u8>) -> Reply {
        Reply {
            status: 200,
            content_type,
            body,
        }
    }

    fn json(v: &serde_json::Value) -> Reply {
        Reply::ok("application/json", v.to_string().into_bytes())
    }

    fn error(status: u16, msg: &str) -> Reply {
        Reply {
            status,
            content_type: "application/json",
            body: json!({ "error": msg }).to_string().into_bytes(),
        }
    }
}

/// What the server was started with.
pub struct Options {
    /// Most instances the page shows at once.
    pub budget: usize,
    /// Host names the Host header may give (empty: any, for `--host`).
    pub allowed_hosts: Vec<String>,
}

/// Answers requests from `threads` threads until the process ends.
pub fn serve(server: tiny_http::Server, served: Arc<Served>, opts: Options, threads: usize) {
    let server = Arc::new(server);
    let opts = Arc::new(opts);
    let workers: Vec<_> = (0..threads)
        .map(|_| {
            let (server, served, opts) = (server.clone(), served.clone(), opts.clone());
            std::thread::spawn(move || {
                while let Ok(req) = server.recv() {
                    let reply = answer(&req, &served, &opts);
                    respond(req, reply);
                }
            })
        })
        .collect();
    for w in workers {
        let _ = w.join();
    }
}

fn respond(req: Request, r: Reply) {
    let header = |k: &str, v: &str| Header::from_bytes(k, v).expect("ASCII header");
    let mut resp = Response::from_data(r.body)
        .with_status_code(r.status)
        .with_header(header("Content-Type", r.content_type))
        .with_header(header("Cache-Control", "no-store"))
        .with_header(header("X-Content-Type-Options", "nosniff"))
        .with_header(header(
            "Content-Security-Policy",
            "default-src 'self'; img-src 'self' data: blob:; style-src 'self' 'unsafe-inline'",
        ));
    if r.status == 405 {
        resp = resp.with_header(header("Allow", "GET"));
    }
    // The client may have gone; nothing to do about it.
    let _ = req.respond(resp);
}

fn answer(req: &Request, served: &Served, opts: &Options) -> Reply {
    if *req.method() != Method::Get {
        return Reply::error(405, "only GET is served");
    }
    if !opts.allowed_hosts.is_empty() {
        let host = req
            .headers()
            .iter()
            .find(|h| h.field.equiv("Host"))
            .map(|h| h.value.as_str().to_ascii_lowercase());
        if !host.is_some_and(|h| opts.allowed_hosts.contains(&h)) {
            return Reply::error(
                403,
                "this server answers only requests addressed to it by its loopback address",
            );
        }
    }
    let (path, query) = match req.url().split_once('?') {
        Some((p, q)) => (p, q),
        None => (req.url(), ""),
    };
    if !clean_path(path) {
        return Reply::error(404, "not found");
    }
    route(path, &Params::parse(query), served, opts)
}

/// An origin-form path with no `..`, backslash or empty segment, before and
/// after percent-decoding.
pub fn clean_path(path: &str) -> bool {
    let ok = |p: &str| {
        p.starts_with('/')
            && !p.contains('\\')
            && !p.contains("//")
            && !p.split('/').any(|s| s == ".." || s == ".")
    };
    ok(path) && percent_decode(path).is_some_and(|d| ok(&d) && !d.contains('\0'))
}

fn percent_decode(s: &str) -> Option<String> {
    let b = s.as_bytes();
    let mut out = Vec::with_capacity(b.len());
    let mut i = 0;
    while i < b.len() {
        if b[i] == b'%' {
            let hex = std::str::from_utf8(b.get(i + 1..i + 3)?).ok()?;
            out.push(u8::from_str_radix(hex, 16).ok()?);
            i += 3;
        } else {
            out.push(b[i]);
            i += 1;
        }
    }
    String::from_utf8(out).ok()
}

/// `a=1&b=2,3`: the query string's parameters.
struct Params(Vec<(String, String)>);

impl Params {
    fn parse(q: &str) -> Params {
        Params(
            q.split('&')
                .filter(|s| !s.is_empty())
                .map(|kv| {
                    let (k, v) = kv.split_once('=').unwrap_or((kv, ""));
                    let dec = |s: &str| percent_decode(s).unwrap_or_default();
                    (dec(k), dec(v))
                })
                .collect(),
        )
    }

    fn get(&self, key: &str) -> Option<&str> {
        self.0
            .iter()
            .find(|(k, _)| k == key)
            .map(|(_, v)| v.as_str())
    }

    fn num(&self, key: &str) -> Result<f64, String> {
        let v = self.get(key).ok_or(format!("`{key}` is missing"))?;
        v.parse::<f64>()
            .ok()
            .filter(|x| x.is_finite())
            .ok_or(format!("`{key}={v}` is not a finite number"))
    }

    fn point(&self, key: &str) -> Result<[f64; 3], String> {
        let v = self.get(key).ok_or(format!("`{key}` is missing"))?;
        let parts: Vec<f64> = v
            .split(',')
            .map(|t| t.parse::<f64>().ok().filter(|x| x.is_finite()))
            .collect::<Option<_>>()
            .ok_or(format!("`{key}={v}` is not X,Y,Z in metres"))?;
        <[f64; 3]>::try_from(parts).map_err(|_| format!("`{key}={v}` is not X,Y,Z in metres"))
    }
}

fn route(path: &str, p: &Params, served: &Served, opts: &Options) -> Reply {
    let asset = |ct, body: &str| Reply::ok(ct, body.as_bytes().to_vec());
    match path {
        "/" | "/index.html" => return asset("text/html; charset=utf-8", page::INDEX_HTML),
        "/gl.js" => return asset("text/javascript; charset=utf-8", page::GL_JS),
        "/viewer.js" => return asset("text/javascript; charset=utf-8", page::VIEWER_JS),
        "/api/info" => return Reply::json(&info(served, opts)),
        _ => {}
    }
    let snap = served.current();
    // Data requests name the version they belong to, so that the page never
    // puts cells of two versions of the file together.
    if let Some(v) = p.get("v") {
        if v != snap.version {
            return Reply::error(409, "the map file changed: reload /api/info");
        }
    }
    let result = match path {
        "/api/cells" => cells(&snap, p),
        "/api/detail" => detail(&snap, p),
        "/api/free" => free(&snap, p),
        "/api/query" => p.point("p").and_then(|pt| {
            let map = snap.around(pt, pt).map_err(|e| e.to_string())?;
            query::point_json(&map, pt)
                .map(|v| Reply::json(&v))
                .map_err(|e| e.to_string())
        }),
        "/api/ray" => ray(&snap, p),
        "/api/image.png" => match &snap.image {
            Some((png, _)) => Ok(Reply::ok("image/png", png.clone())),
            None => Err("a 3D map has no image".into()),
        },
        _ => return Reply::error(404, "not found"),
    };
    match result {
        Ok(r) => r,
        // A tile that no longer matches this version's manifest: a run
        // rewrote the store, and the page is to take the new version.
        Err(_) if served.changed_since(&snap) => {
            Reply::error(409, "the map file changed: reload /api/info")
        }
        Err(e) => Reply::error(400, &e),
    }
}

fn info(served: &Served, opts: &Options) -> serde_json::Value {
    let snap = served.current();
    let name = served
        .path
        .file_name()
        .map_or(String::new(), |n| n.to_string_lossy().into_owned());
    let mut v = info_of(&snap, &name, opts.budget);
    v["problem"] = served.problem().into();
    v
}

/// The pyramid level that parameter `key` names.
fn level_of(pyr: &Pyramid, p: &Params, key: &str) -> Result<usize, String> {
    let l = p.num(key)?;
    let n = pyr.levels.len();
    if l.fract() != 0.0 || l < 0.0 || l >= n as f64 {
        return Err(format!(
            "`{key}={l}`: the levels are 0 to {}",
            n.saturating_sub(1)
        ));
    }
    Ok(l as usize)
}

/// `/api/cells?level=K`: a whole level, when it fits the budget.
fn cells(snap: &Snapshot, p: &Params) -> Result<Reply, String> {
    let level = level_of(&snap.pyramid, p, "level")?;
    let l = &snap.pyramid.levels[level];
    Ok(Reply::ok("application/octet-stream", l.encode(level, None)))
}

/// `/api/detail?min=X,Y,Z&max=X,Y,Z&below=K&budget=N`: the cells in the box
/// at the finest level coarser than none and finer than K whose cells there
/// number at most N; none (count 0, level K) when no finer level fits.
fn detail(snap: &Snapshot, p: &Params) -> Result<Reply, String> {
    let (min, max) = (p.point("min")?, p.point("max")?);
    let below = level_of(&snap.pyramid, p, "below")?;
    let budget = p.num("budget")?.clamp(0.0, 50_000_000.0) as usize;
    let r = snap.config().resolution;
    let body = match snap.pyramid.finest_in_box(r, min, max, below, budget) {
        Some((level, ix)) => snap.pyramid.levels[level].encode(level, Some(&ix)),
        None => snap.pyramid.levels[below].encode(below, Some(&[])),
    };
    Ok(Reply::ok("application/octet-stream", body))
}

/// `/api/free?budget=N`: the free cells at the finest level of their
/// pyramid that has at most N cells (the coarsest when none has).
fn free(snap: &Snapshot, p: &Params) -> Result<Reply, String> {
    if snap.image.is_some() {
        return Err("a 2D map shows its free cells in its picture".into());
    }
    let budget = p.num("budget")?.clamp(0.0, 50_000_000.0) as usize;
    let pyr = snap.free()?;
    let level = pyr.finest_within(budget);
    Ok(Reply::ok(
        "application/octet-stream",
        pyr.levels[level].encode(level, None),
    ))
}

/// `/api/ray?o=X,Y,Z&d=X,Y,Z&max_range=M`: `occmap query --ray`'s answer.
fn ray(snap: &Snapshot, p: &Params) -> Result<Reply, String> {
    let (o, d) = (p.point("o")?, p.point("d")?);
    let max_range = p.get("max_range").map(|_| p.num("max_range")).transpose()?;
    // The cells the ray can reach: the box of its segment, or everywhere.
    let (lo, hi) = match max_range {
        Some(r) => {
            let n = d
                .iter()
                .map(|v| v * v)
                .sum::<f64>()
                .sqrt()
                .max(f64::MIN_POSITIVE);
            let end: [f64; 3] = std::array::from_fn(|a| o[a] + d[a] / n * r.max(0.0));
            (
                std::array::from_fn(|a| o[a].min(end[a])),
                std::array::from_fn(|a| o[a].max(end[a])),
            )
        }
        None => ([f64::NEG_INFINITY; 3], [f64::INFINITY; 3]),
    };
    let map = snap.around(lo, hi).map_err(|e| e.to_string())?;
    query::ray_json(&map, o, d, max_range)
        .map(|v| Reply::json(&v))
        .map_err(|e| e.to_string())
}

#[cfg(test)]
mod tests {
    use super::clean_path;

    #[test]
    fn paths_that_climb_or_are_not_origin_form_are_not_clean() {
        for p in ["/", "/viewer.js", "/api/info"] {
            assert!(clean_path(p), "{p}");
        }
        for p in [
            "/../etc/passwd",
            "/%2e%2e/etc/passwd",
            "/api/%2E%2E/x",
            "//etc/passwd",
            "/a//b",
            "http://127.0.0.1/etc/passwd",
            "etc/passwd",
            "/a\\..\\b",
            "/a%5c..%5cb",
            "/%00",
            "/%zz",
            "/./x",
        ] {
            assert!(!clean_path(p), "{p}");
        }
    }
}
