//! `occmap view`: a map in the browser, served from this machine.
//!
//! The page (page/, embedded in the binary) draws a 3D map's occupied cells
//! as instanced boxes with WebGL2, and a 2D map as the picture `occmap
//! render` draws. It asks the server for the levels of the map's pyramid
//! (lod.rs) its view needs, within a budget of boxes, and a click's readout
//! is `occmap query`'s answer, computed by the server with the same code.
//! `occmap export MAP x.html` writes the same page with the data inside.

mod lod;
pub mod page;
mod served;
mod server;
mod store;

use clap::Args;
use occmap::{Error, Result};
use std::io::Write;
use std::net::{IpAddr, Ipv4Addr, SocketAddr};
use std::path::PathBuf;

#[derive(Args, Debug)]
pub struct ViewArgs {
    /// Map file (any format occmap reads) or tile store (a folder made by
    /// `occmap map --tiles`). When it changes, the page reloads it.
    pub map: PathBuf,
    /// Port to listen on; 0 picks a free one. The URL is printed.
    #[arg(long, default_value_t = 8000)]
    pub port: u16,
    /// Address to listen on. The default serves this machine only; another
    /// (0.0.0.0: every interface) lets others on the network see the map.
    #[arg(long, default_value = "127.0.0.1")]
    pub host: String,
    /// Open the page in the default browser (xdg-open / open).
    #[arg(long)]
    pub open: bool,
    /// Most boxes the page draws at once; past it, coarser levels are shown
    /// and refined where the view zooms in.
    #[arg(long, default_value_t = 2_000_000, value_name = "BOXES")]
    pub budget: usize,
}

fn bad_flag(field: &str, reason: String) -> Error {
    Error::input("command line", 0, field, reason)
}

pub fn run(a: ViewArgs) -> Result<i32> {
    let ip: IpAddr = match a.host.as_str() {
        "localhost" => IpAddr::V4(Ipv4Addr::LOCALHOST),
        h => h.trim_matches(['[', ']']).parse().map_err(|_| {
            bad_flag(
                "--host",
                format!("`{h}` is not an IP address (e.g. 127.0.0.1 or 0.0.0.0)"),
            )
        })?,
    };
    if !(1_000..=100_000_000).contains(&a.budget) {
        return Err(bad_flag(
            "--budget",
            format!("{} boxes: must be 1000 to 100000000", a.budget),
        ));
    }
    let (served, stamp) = served::Served::open(&a.map)?;
    let server =
        tiny_http::Server::http(SocketAddr::new(ip, a.port)).map_err(|e| Error::Invalid {
            what: "--port",
            reason: format!(
                "cannot listen on {}: {e} (another port: --port N, or --port 0 for a free one)",
                SocketAddr::new(ip, a.port)
            ),
        })?;
    let addr = server
        .server_addr()
        .to_ip()
        .expect("an IP listener has an IP address");
    let url = format!("http://{addr}/");
    let allowed_hosts = if ip.is_loopback() {
        let p = addr.port();
        vec![
            format!("127.0.0.1:{p}"),
            format!("localhost:{p}"),
            format!("[::1]:{p}"),
        ]
    } else {
        Vec::new()
    };
    let snap = served.current();
    let what = match &snap.image {
        Some(_) => "2D map".to_string(),
        None => format!(
            "3D map, {} occupied cells, {} levels",
            occmap::text::s_int(snap.pyramid.levels[0].keys.len() as u64),
            snap.pyramid.levels.len()
        ),
    };
    drop(snap);
    println!(
        "occmap view: serving {} ({what}) at {url}  (Ctrl-C stops)",
        a.map.display()
    );
    if !ip.is_loopback() {
        println!("note: --host {ip}: anyone who can reach this machine can read the map");
    }
    let _ = std::io::stdout().flush();
    if a.open {
        open_browser(&url);
    }
    served.clone().watch(stamp);
    let opts = server::Options {
        budget: a.budget,
        allowed_hosts,
    };
    server::serve(server, served, opts, 4);
    Ok(0)
}

fn open_browser(url: &str) {
    let opener = if cfg!(target_os = "macos") {
        "open"
    } else {
        "xdg-open"
    };
    if let Err(e) = std::process::Command::new(opener).arg(url).spawn() {
        eprintln!("occmap view: could not start `{opener}` ({e}); open {url} yourself");
    }
}
