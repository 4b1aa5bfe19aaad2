//! Writes an `.fmu`: `modelDescription.xml`, `binaries/linux64/<modelIdentifier>.so` and the
//! case (with any CSV particle files) under `resources/`.

use std::io::Write;
use std::path::{Path, PathBuf};

use zip::write::SimpleFileOptions;

use super::model_description::{model_description, MODEL_IDENTIFIER};
use crate::case::{Case, CaseError, Shape};

#[derive(Debug, thiserror::Error)]
pub enum PackageError {
    #[error(transparent)]
    Case(#[from] CaseError),
    #[error("{0}: the FMU's variables are all thermal, so the case needs energy_transport = true")]
    NoEnergyTransport(String),
    #[error("the FMU binary ({0}) does not exist: build the library first (cargo build --release) or pass --binary")]
    NoBinary(PathBuf),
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

/// Packages `case_path` with `binary` (default: [`default_binary`]) into `out`. Validates the
/// case before looking for the binary and writes the archive under a temporary name, so a
/// failure never leaves a half-written FMU.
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
    let name = case_path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "case".into());
    let description = model_description(&case, &text, &name);
    let so = std::fs::read(binary).map_err(io(binary))?;

    let tmp = out.with_extension("fmu.tmp");
    let zip_err = |source| PackageError::Zip {
        path: out.to_path_buf(),
        source,
    };
    {
        let file = std::fs::File::create(&tmp).map_err(io(&tmp))?;
        let mut zip = zip::ZipWriter::new(file);
        let opts =
            SimpleFileOptions::default().compression_method(zip::CompressionMethod::Deflated);
        let mut add = |name: &str, data: &[u8]| -> Result<(), PackageError> {
            zip.start_file(name, opts).map_err(zip_err)?;
            zip.write_all(data).map_err(io(&tmp))
        };
        add("modelDescription.xml", description.as_bytes())?;
        add(&format!("binaries/linux64/{MODEL_IDENTIFIER}.so"), &so)?;
        add("resources/case.toml", text.as_bytes())?;
        for region in &case.regions {
            if let Shape::Csv { path } = &region.shape {
                // Keep the relative path the case names, so it resolves inside resources/.
                let rel = path.strip_prefix(&case.base_dir).unwrap_or(path);
                let data = std::fs::read(path).map_err(io(path))?;
                add(&format!("resources/{}", rel.display()), &data)?;
            }
        }
        zip.finish().map_err(zip_err)?;
    }
    std::fs::rename(&tmp, out).map_err(io(out))
}
