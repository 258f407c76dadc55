//! Reading and writing the files the subcommands take and give, and loading models onto the
//! device. Every error names the file it is about.

use std::io::{Read, Write};
use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use c2t::model::backend::DeviceChoice;
use c2t::{Instance, LoadedModel};

/// The text of a file, or of standard input for `-`.
pub fn read_input(path: &str) -> Result<String> {
    let mut text = String::new();
    if path == "-" {
        std::io::stdin().read_to_string(&mut text).context("standard input")?;
    } else {
        text = std::fs::read_to_string(path).with_context(|| path.to_string())?;
    }
    Ok(text)
}

/// An instance file (`-`: standard input), checked.
pub fn read_instance(path: &str) -> Result<Instance> {
    Instance::from_json(&read_input(path)?).with_context(|| path.to_string())
}

/// Writes a file by way of a temporary file and a rename, so that an interrupted write
/// never leaves a half-written file where a good one was.
pub fn write_atomic(path: &Path, bytes: impl AsRef<[u8]>) -> Result<()> {
    let Some(file_name) = path.file_name() else { bail!("{}: not a file path", path.display()) };
    let temporary = path.with_file_name(format!(".{}.tmp", file_name.to_string_lossy()));
    std::fs::write(&temporary, bytes).with_context(|| temporary.display().to_string())?;
    std::fs::rename(&temporary, path).with_context(|| path.display().to_string())
}

/// Writes `text` to a file, or to standard output for `-`.
pub fn write_output(out: &str, text: &str) -> Result<()> {
    if out == "-" {
        std::io::stdout().write_all(text.as_bytes()).context("standard output")
    } else {
        write_atomic(Path::new(out), text)
    }
}

/// Every `*.json` file directly in `dir`, sorted by name; at least one.
pub fn instance_files(dir: &Path) -> Result<Vec<PathBuf>> {
    let entries = std::fs::read_dir(dir).with_context(|| dir.display().to_string())?;
    let mut files = Vec::new();
    for entry in entries {
        let path = entry.with_context(|| dir.display().to_string())?.path();
        if path.extension().is_some_and(|x| x == "json") && path.is_file() {
            files.push(path);
        }
    }
    files.sort();
    if files.is_empty() {
        bail!("{}: no *.json instance files", dir.display());
    }
    Ok(files)
}

/// Opens the device `--device` names.
pub fn open_device(choice: DeviceChoice) -> Result<c2t::model::Device> {
    choice.open().with_context(|| format!("--device {}", choice.name()))
}

/// Loads a model file onto the device.
pub fn load_model(path: &Path, device: DeviceChoice) -> Result<LoadedModel> {
    let bytes = std::fs::read(path).with_context(|| path.display().to_string())?;
    load_model_bytes(&bytes, &path.display().to_string(), device)
}

/// A model file's bytes onto the device; `name` says where they came from in an error.
pub fn load_model_bytes(bytes: &[u8], name: &str, device: DeviceChoice) -> Result<LoadedModel> {
    let device = open_device(device)?;
    let (header, network) = c2t::model::store::from_bytes(bytes, &device).with_context(|| name.to_string())?;
    Ok(LoadedModel { header, network, device })
}
