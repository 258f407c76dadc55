//! A static file server for the planner page: GET and HEAD of files under one folder, on
//! 127.0.0.1 only, one thread per connection, nothing outside the folder and no dot files.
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

/// Answers one HTTP/1.1 request on `stream`, then closes it.
fn answer(root: &Path, stream: TcpStream) -> std::io::Result<()> {
    let mut reader = BufReader::new(stream.try_clone()?);
    let mut request = String::new();
    reader.read_line(&mut request)?;
    loop {
        let mut header = String::new();
        if reader.read_line(&mut header)? == 0 || header == "\r\n" || header == "\n" {
            break;
        }
    }
    let mut parts = request.split_whitespace();
    let (method, target) = (parts.next().unwrap_or(""), parts.next().unwrap_or("/"));
    let (status, body, kind) = if !matches!(method, "GET" | "HEAD") {
        ("405 Method Not Allowed", b"only GET and HEAD".to_vec(), "text/plain")
    } else {
        match resolve(root, target) {
            None => ("403 Forbidden", b"forbidden".to_vec(), "text/plain"),
            Some(file) => match std::fs::read(&file) {
                Ok(bytes) => ("200 OK", bytes, content_type(&file)),
                Err(_) => ("404 Not Found", b"not found".to_vec(), "text/plain"),
            },
        }
    };
    let mut stream = stream;
    write!(
        stream,
        "HTTP/1.1 {status}\r\nContent-Type: {kind}\r\nContent-Length: {}\r\n\
         Cache-Control: no-cache\r\nConnection: close\r\n\r\n",
        body.len()
    )?;
    if method != "HEAD" {
        stream.write_all(&body)?;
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
