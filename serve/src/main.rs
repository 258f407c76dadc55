//! `c2t-serve [--port PORT] [--root DIR]`: serves the planner page on localhost, as
//! `c2t serve` does, without building the planner natively.

use std::path::PathBuf;
use std::process::ExitCode;

const USAGE: &str = "usage: c2t-serve [--port PORT] [--root DIR]
  --port PORT  the port on 127.0.0.1 (default 8080; 0 picks a free one)
  --root DIR   the folder to serve: the repository root (default .)";

fn main() -> ExitCode {
    let mut port: u16 = 8080;
    let mut root = PathBuf::from(".");
    let mut args = std::env::args().skip(1);
    while let Some(arg) = args.next() {
        match arg.as_str() {
            "--port" => match args.next().map(|p| p.parse::<u16>()) {
                Some(Ok(p)) => port = p,
                Some(Err(_)) | None => return fail("--port needs a number from 0 to 65535"),
            },
            "--root" => match args.next() {
                Some(dir) => root = PathBuf::from(dir),
                None => return fail("--root needs a folder"),
            },
            "-h" | "--help" => {
                println!("{USAGE}");
                return ExitCode::SUCCESS;
            }
            other => return fail(&format!("unknown argument {other:?}")),
        }
    }
    match c2t_serve::serve(&root, port) {
        Ok(never) => match never {},
        Err(e) => fail(&e.to_string()),
    }
}

fn fail(message: &str) -> ExitCode {
    eprintln!("c2t-serve: {message}\n{USAGE}");
    ExitCode::from(2)
}
