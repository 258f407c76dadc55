//! A static file server for the planner page: GET and HEAD of files under one folder, on
//! 127.0.0.1 only, one thread per connection, nothing outside the folder and no dot files.
//! A file with a gzip copy beside it (`FILE.gz`, as `scripts/build-web.sh` writes for the
//! wasm) is sent compressed to a browser that accepts gzip, unless the copy is older than
//! the file.
//!
//! It depends on nothing but the standard library, so that the README's main command can
//! serve the page without building the planning core or burn natively. `c2t serve` and the
//! `c2t-serve` binary both call [`serve`].

use std::io::{BufRead, BufReader, Write};
use std::net::{TcpListener, TcpStream};
use std::path::{Path, PathBuf};

/// Why the server could not start.
#[derive(Debug)]
pub enum ServeError {
    /// The folder to serve does not exist or cannot be read.
    Root(PathBuf, std::io::Error),
    /// The folder has no `index.html`, so it is not the repository root.
    NoIndex(PathBuf),
    /// The port could not be bound.
    Bind(u16, std::io::Error),
}

impl std::fmt::Display for ServeError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ServeError::Root(root, e) => write!(f, "{}: {e}", root.display()),
            ServeError::NoIndex(root) => {
                write!(f, "{}: no index.html to serve (give the repository root with --root)", root.display())
            }
            ServeError::Bind(port, e) => write!(f, "port {port}: {e}"),
        }
    }
}

impl std::error::Error for ServeError {}

/// A bound server over one folder; [`Server::run`] answers requests until the process ends.
pub struct Server {
    root: PathBuf,
    listener: TcpListener,
}

impl Server {
    /// Binds `127.0.0.1:port` (0 picks a free port) to serve `root`, which must hold an
    /// `index.html`.
    pub fn bind(root: &Path, port: u16) -> Result<Server, ServeError> {
        let root = root.canonicalize().map_err(|e| ServeError::Root(root.to_path_buf(), e))?;
        if !root.join("index.html").is_file() {
            return Err(ServeError::NoIndex(root));
        }
        let listener = TcpListener::bind(("127.0.0.1", port)).map_err(|e| ServeError::Bind(port, e))?;
        Ok(Server { root, listener })
    }

    /// The URL the page is served at, such as `http://127.0.0.1:8080/`.
    pub fn url(&self) -> std::io::Result<String> {
        Ok(format!("http://{}/", self.listener.local_addr()?))
    }

    /// The canonical folder being served.
    pub fn root(&self) -> &Path {
        &self.root
    }

    /// Answers every connection on its own thread; a failed connection is reported on
    /// standard error and the server goes on.
    pub fn run(self) -> ! {
        loop {
            let Ok((stream, _)) = self.listener.accept() else {
                continue;
            };
            let root = self.root.clone();
            std::thread::spawn(move || {
                match answer(&root, stream) {
                    // A browser that closes a connection early (a cancelled fetch, a page
                    // that navigates away) is not the server's failure.
                    Err(e)
                        if matches!(e.kind(), std::io::ErrorKind::BrokenPipe | std::io::ErrorKind::ConnectionReset) => {
                    }
                    Err(e) => eprintln!("serve: {e}"),
                    Ok(()) => {}
                }
            });
        }
    }
}

/// Binds, prints `serving ROOT on URL` on standard output (the line the browser tests and
/// scripts read), then serves until the process ends.
pub fn serve(root: &Path, port: u16) -> Result<std::convert::Infallible, ServeError> {
    let server = Server::bind(root, port)?;
    let url = server.url().map_err(|e| ServeError::Bind(port, e))?;
    println!("serving {} on {url}", server.root().display());
    let _ = std::io::stdout().flush();
    server.run()
}

/// The MIME type of a served file, by extension.
pub fn content_type(path: &Path) -> &'static str {
    match path.extension().and_then(|e| e.to_str()).unwrap_or("") {
        "html" => "text/html; charset=utf-8",
        "js" | "mjs" => "text/javascript; charset=utf-8",
        "css" => "text/css; charset=utf-8",
        "json" => "application/json",
        "wasm" => "application/wasm",
        "svg" => "image/svg+xml",
        "png" => "image/png",
        "md" | "txt" | "toml" => "text/plain; charset=utf-8",
        _ => "application/octet-stream",
    }
}

/// The file a request path names under `root`, or `None` when the path leaves the folder
/// or names a dot file. A path ending in `/` names that folder's `index.html`.
pub fn resolve(root: &Path, target: &str) -> Option<PathBuf> {
    let path = target.split(['?', '#']).next().unwrap_or("/");
    let mut file = root.to_path_buf();
    for part in path.split('/').filter(|p| !p.is_empty()) {
        if part == ".." || part.contains('\\') || part.starts_with('.') {
            return None;
        }
        file.push(part);
    }
    if path.ends_with('/') || path.is_empty() {
        file.push("index.html");
    }
    Some(file)
}

/// What the server sends back for one request.
#[derive(Debug, PartialEq, Eq)]
pub struct Reply {
    pub status: &'static str,
    pub kind: &'static str,
    pub body: Vec<u8>,
    /// The body is the file's gzip copy; the file itself has this many bytes.
    pub gzipped: Option<u64>,
}

/// The reply to `method target` under `root`; `gzip` says whether the client accepts gzip.
pub fn reply(root: &Path, method: &str, target: &str, gzip: bool) -> Reply {
    let plain = |status, body: &[u8]| Reply { status, kind: "text/plain", body: body.to_vec(), gzipped: None };
    if !matches!(method, "GET" | "HEAD") {
        return plain("405 Method Not Allowed", b"only GET and HEAD");
    }
    let Some(file) = resolve(root, target) else { return plain("403 Forbidden", b"forbidden") };
    let Ok(meta) = std::fs::metadata(&file) else { return plain("404 Not Found", b"not found") };
    if gzip {
        if let Some(body) = fresh_gzip_copy(&file, &meta) {
            return Reply { status: "200 OK", kind: content_type(&file), body, gzipped: Some(meta.len()) };
        }
    }
    match std::fs::read(&file) {
        Ok(body) => Reply { status: "200 OK", kind: content_type(&file), body, gzipped: None },
        Err(_) => plain("404 Not Found", b"not found"),
    }
}

/// The bytes of `FILE.gz` when it exists and is not older than the file.
fn fresh_gzip_copy(file: &Path, meta: &std::fs::Metadata) -> Option<Vec<u8>> {
    let mut name = file.as_os_str().to_owned();
    name.push(".gz");
    let copy = PathBuf::from(name);
    let copy_meta = std::fs::metadata(&copy).ok()?;
    if copy_meta.modified().ok()? < meta.modified().ok()? {
        return None;
    }
    std::fs::read(copy).ok()
}

/// Whether an `Accept-Encoding` header's value accepts gzip (a `q=0` refuses it).
pub fn accepts_gzip(value: &str) -> bool {
    value.split(',').any(|coding| {
        let mut parts = coding.split(';').map(str::trim);
        let refused = |p: &str| p.replace(' ', "").strip_prefix("q=").and_then(|q| q.parse::<f64>().ok()) == Some(0.0);
        parts.next().is_some_and(|name| name.eq_ignore_ascii_case("gzip")) && !parts.any(refused)
    })
}

/// Answers one HTTP/1.1 request on `stream`, then closes it.
fn answer(root: &Path, stream: TcpStream) -> std::io::Result<()> {
    let mut reader = BufReader::new(stream.try_clone()?);
    let mut request = String::new();
    reader.read_line(&mut request)?;
    let mut gzip = false;
    loop {
        let mut header = String::new();
        if reader.read_line(&mut header)? == 0 || header == "\r\n" || header == "\n" {
            break;
        }
        if let Some((name, value)) = header.split_once(':') {
            if name.trim().eq_ignore_ascii_case("accept-encoding") {
                gzip = accepts_gzip(value.trim());
            }
        }
    }
    let mut parts = request.split_whitespace();
    let (method, target) = (parts.next().unwrap_or(""), parts.next().unwrap_or("/"));
    let reply = reply(root, method, target, gzip);
    let encoding = match reply.gzipped {
        // The page's downloads show their progress against the file's own size.
        Some(length) => format!("Content-Encoding: gzip\r\nX-Uncompressed-Length: {length}\r\n"),
        None => String::new(),
    };
    let mut stream = stream;
    write!(
        stream,
        "HTTP/1.1 {}\r\nContent-Type: {}\r\nContent-Length: {}\r\n{encoding}Vary: Accept-Encoding\r\n\
         Cache-Control: no-cache\r\nConnection: close\r\n\r\n",
        reply.status,
        reply.kind,
        reply.body.len()
    )?;
    if method != "HEAD" {
        stream.write_all(&reply.body)?;
    }
    stream.flush()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paths_stay_inside_the_root() {
        let root = Path::new("/srv");
        assert_eq!(resolve(root, "/"), Some(PathBuf::from("/srv/index.html")));
        assert_eq!(resolve(root, "/web/app.js?v=2"), Some(PathBuf::from("/srv/web/app.js")));
        assert_eq!(resolve(root, "/models/"), Some(PathBuf::from("/srv/models/index.html")));
        assert_eq!(resolve(root, "/../etc/passwd"), None);
        assert_eq!(resolve(root, "/web/../../x"), None);
        assert_eq!(resolve(root, "/.git/config"), None);
        assert_eq!(resolve(root, "/a\\b"), None);
    }

    #[test]
    fn wasm_is_served_as_wasm() {
        assert_eq!(content_type(Path::new("pkg/c2t_web_bg.wasm")), "application/wasm");
        assert_eq!(content_type(Path::new("web/app.js")), "text/javascript; charset=utf-8");
        assert_eq!(content_type(Path::new("LICENSE")), "application/octet-stream");
    }

    #[test]
    fn a_fresh_gzip_copy_goes_to_clients_that_accept_gzip() {
        let dir = std::env::temp_dir().join(format!("c2t-serve-gzip-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join("index.html"), "<p>hi</p>").unwrap();
        std::fs::write(dir.join("a.wasm"), b"plain bytes").unwrap();
        std::fs::write(dir.join("a.wasm.gz"), b"gz").unwrap();
        let gzipped = reply(&dir, "GET", "/a.wasm", true);
        assert_eq!((gzipped.status, gzipped.kind), ("200 OK", "application/wasm"));
        assert_eq!((gzipped.body.as_slice(), gzipped.gzipped), (b"gz".as_slice(), Some(11)));
        let plain = reply(&dir, "GET", "/a.wasm", false);
        assert_eq!((plain.body.as_slice(), plain.gzipped), (b"plain bytes".as_slice(), None));
        // A copy older than its file is stale: the file itself goes out.
        let old = std::time::SystemTime::now() - std::time::Duration::from_secs(3600);
        std::fs::File::options().write(true).open(dir.join("a.wasm.gz")).unwrap().set_modified(old).unwrap();
        assert_eq!(reply(&dir, "GET", "/a.wasm", true).gzipped, None);
        assert_eq!(reply(&dir, "GET", "/index.html", true).body, b"<p>hi</p>");
        assert_eq!(reply(&dir, "GET", "/missing.js", true).status, "404 Not Found");
        assert_eq!(reply(&dir, "POST", "/a.wasm", true).status, "405 Method Not Allowed");
        assert_eq!(reply(&dir, "GET", "/../x", true).status, "403 Forbidden");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn accept_encoding_is_read_as_browsers_write_it() {
        assert!(accepts_gzip("gzip, deflate, br, zstd"));
        assert!(accepts_gzip("br;q=1.0, GZIP;q=0.5"));
        assert!(!accepts_gzip("br, deflate"));
        assert!(!accepts_gzip("gzip;q=0"));
        assert!(!accepts_gzip("gzip; q=0.000"));
        assert!(!accepts_gzip(""));
    }

    #[test]
    fn a_folder_without_index_html_is_refused() {
        let dir = std::env::temp_dir().join(format!("c2t-serve-test-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let err = Server::bind(&dir, 0).err().expect("no index.html");
        assert!(err.to_string().ends_with("no index.html to serve (give the repository root with --root)"), "{err}");
        std::fs::write(dir.join("index.html"), "<p>hi</p>").unwrap();
        let server = Server::bind(&dir, 0).unwrap();
        assert!(server.url().unwrap().starts_with("http://127.0.0.1:"));
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
