//! Writes an `.fmu`: `modelDescription.xml`, `binaries/linux64/<modelIdentifier>.so` and the
//! case (with any CSV particle files) under `resources/`.

use std::io::Write;
use std::path::{Path, PathBuf};

use zip::write::SimpleFileOptions;

use super::model_description::{model_description, MODEL_IDENTIFIER};
use crate::case::{Case, CaseError};

#[derive(Debug, thiserror::Error)]
pub enum PackageError {
    #[error(transparent)]
    Case(#[from] CaseError),
    #[error("{0}: the FMU's variables are all thermal, so the case needs energy_transport = true")]
    NoEnergyTransport(String),
    #[error("the FMU binary ({0}) does not exist: build the library first (cargo build --release) or pass --binary")]
    NoBinary(PathBuf),
    #[error("{0}")]
    Output(String),
    #[error("cannot write {path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("cannot write {path}: {source}")]
    Zip {
        path: PathBuf,
        #[source]
        source: zip::result::ZipError,
    },
}

/// The library next to the running executable (`target/<profile>/libsph_thermal.so`).
pub fn default_binary() -> Option<PathBuf> {
    let exe = std::env::current_exe().ok()?;
    let dir = exe.parent()?;
    [dir.to_path_buf(), dir.join("..")]
        .into_iter()
        .map(|d| d.join(format!("lib{MODEL_IDENTIFIER}.so")))
        .find(|p| p.is_file())
}

/// A file name reduced to characters that are safe in an archive entry and on every file
/// system: ASCII letters, digits, `.`, `-` and `_` (anything else becomes `_`).
fn clean_name(path: &Path) -> String {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let clean: String = name
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || matches!(c, '.' | '-' | '_') {
                c
            } else {
                '_'
            }
        })
        .collect();
    let clean = clean.trim_start_matches('.').to_string();
    if clean.is_empty() {
        "file".into()
    } else {
        clean
    }
}

/// Whether `name` is an archive entry that unpacks inside the FMU's folder: relative, no
/// `..`, no empty or `.` components, no backslashes or drive letters.
pub fn entry_name_ok(name: &str) -> bool {
    !name.is_empty()
        && !name.starts_with('/')
        && !name.contains('\\')
        && !name.contains(':')
        && name
            .split('/')
            .all(|c| !c.is_empty() && c != "." && c != "..")
}

/// The case text as packed: every file it names (CSV particles, pose tables) rewritten to a
/// clean, unique name under `resources/files/`, with the files to copy there. The same file
/// named twice is copied once.
pub fn packed_case(case: &Case, text: &str) -> (String, Vec<(String, PathBuf)>) {
    let mut files: Vec<(String, PathBuf)> = Vec::new();
    let mut edits: Vec<(std::ops::Range<usize>, String)> = Vec::new();
    for f in &case.files {
        let canonical = std::fs::canonicalize(&f.path).unwrap_or_else(|_| f.path.clone());
        let rel = match files.iter().position(|(_, p)| *p == canonical) {
            Some(k) => files[k].0.clone(),
            None => {
                let rel = format!("files/{}_{}", files.len(), clean_name(&f.path));
                files.push((rel.clone(), canonical));
                rel
            }
        };
        // A TOML basic string: the clean name needs no escapes.
        edits.push((f.span.clone(), format!("\"{rel}\"")));
    }
    edits.sort_by_key(|e| std::cmp::Reverse(e.0.start));
    let mut packed = text.to_string();
    for (span, with) in edits {
        packed.replace_range(span, &with);
    }
    (packed, files)
}

/// Packages `case_path` with `binary` (default: [`default_binary`]) into `out`. Validates the
/// case before looking for the binary and writes the archive under a temporary name next to
/// `out`, removed on failure, so a failure never leaves a half-written FMU or a stray file.
/// Files the case names are copied under `resources/files/` with clean names, and the packed
/// case is rewritten to them (a case that names `../../x.csv` packs no entry outside the FMU).
pub fn write_fmu(case_path: &Path, binary: Option<&Path>, out: &Path) -> Result<(), PackageError> {
    let io = |path: &Path| {
        let path = path.to_path_buf();
        move |source| PackageError::Io { path, source }
    };
    let case = Case::load(case_path)?;
    if !case.simulation.energy_transport {
        return Err(PackageError::NoEnergyTransport(
            case_path.display().to_string(),
        ));
    }
    if out.is_dir() {
        return Err(PackageError::Output(format!(
            "{} is a folder: name the .fmu file to write",
            out.display()
        )));
    }
    // Never write over the case or a file it needs.
    let same = |a: &Path, b: &Path| match (std::fs::canonicalize(a), std::fs::canonicalize(b)) {
        (Ok(a), Ok(b)) => a == b,
        _ => false,
    };
    if let Some(input) = std::iter::once(case_path)
        .chain(case.files.iter().map(|f| f.path.as_path()))
        .find(|p| same(p, out))
    {
        return Err(PackageError::Output(format!(
            "{} is an input of the case ({}): writing the FMU there would destroy it",
            out.display(),
            input.display()
        )));
    }
    // Particles must generate: an FMU whose case cannot run is refused here, not at
    // fmi2Instantiate on a user's machine.
    crate::geometry::generate(&case)?;
    let binary = match binary {
        Some(b) => b.to_path_buf(),
        None => default_binary().ok_or_else(|| {
            PackageError::NoBinary(PathBuf::from(format!(
                "lib{MODEL_IDENTIFIER}.so next to this executable"
            )))
        })?,
    };
    if !binary.is_file() {
        return Err(PackageError::NoBinary(binary));
    }
    let binary = binary.as_path();
    let text = std::fs::read_to_string(case_path).map_err(io(case_path))?;
    let (packed, files) = packed_case(&case, &text);
    let name = case_path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "case".into());
    let description = model_description(&case, &packed, &name);
    let so = std::fs::read(binary).map_err(io(binary))?;

    let mut tmp_name = out.as_os_str().to_owned();
    tmp_name.push(".tmp");
    let tmp = PathBuf::from(tmp_name);
    let zip_err = |source| PackageError::Zip {
        path: out.to_path_buf(),
        source,
    };
    let written = (|| -> Result<(), PackageError> {
        let file = std::fs::File::create(&tmp).map_err(io(&tmp))?;
        let mut zip = zip::ZipWriter::new(file);
        let opts =
            SimpleFileOptions::default().compression_method(zip::CompressionMethod::Deflated);
        let mut add = |name: &str, data: &[u8]| -> Result<(), PackageError> {
            assert!(entry_name_ok(name), "archive entry {name:?} is built clean");
            zip.start_file(name, opts).map_err(zip_err)?;
            zip.write_all(data).map_err(io(&tmp))
        };
        add("modelDescription.xml", description.as_bytes())?;
        add(&format!("binaries/linux64/{MODEL_IDENTIFIER}.so"), &so)?;
        add("resources/case.toml", packed.as_bytes())?;
        for (rel, path) in &files {
            let data = std::fs::read(path).map_err(io(path))?;
            add(&format!("resources/{rel}"), &data)?;
        }
        zip.finish().map_err(zip_err)?;
        std::fs::rename(&tmp, out).map_err(io(out))
    })();
    if written.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    written
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_are_cleaned_and_entries_checked() {
        assert_eq!(clean_name(Path::new("../../x y.csv")), "x_y.csv");
        assert_eq!(clean_name(Path::new("/abs/..hidden")), "hidden");
        assert_eq!(clean_name(Path::new("ünï.csv")), "_n_.csv");
        assert!(entry_name_ok("resources/files/0_x.csv"));
        for bad in [
            "resources/../../x.csv",
            "resources//abs/path",
            "/etc/passwd",
            "resources/./x",
            "C:/x",
            "a\\b",
            "",
        ] {
            assert!(!entry_name_ok(bad), "{bad}");
        }
    }
}
