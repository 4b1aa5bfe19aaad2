//! Writes an `.fmu`: `modelDescription.xml`, a binary per platform
//! (`binaries/linux64/<modelIdentifier>.so`, `binaries/win64/<modelIdentifier>.dll`) and the
//! case (with any CSV particle files) under `resources/`.
//!
//! Packaging only collects binaries; it never builds them. By default it takes the libraries
//! cargo left beside this executable (`target/<profile>/libsph_thermal.so`) and in the
//! cross-build's folder (`target/x86_64-pc-windows-gnu/release/sph_thermal.dll`, built by
//! `scripts/build_win64.sh`). A binary found there that is older than the newest source file of
//! the checkout it was built from (`src/`, `Cargo.toml`, `Cargo.lock`, `.cargo/config.toml`;
//! checked only where that checkout exists) is stale: refused if its platform was asked for,
//! left out with a note otherwise. Binaries named explicitly are packed as given.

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
    #[error("the {platform} binary {} does not exist: {}", .path.display(), .platform.how_to_build())]
    MissingPlatform { platform: Platform, path: PathBuf },
    #[error("the {platform} binary {} is older than {}: rebuild it ({}) or leave {platform} out (--platforms)", .path.display(), .newer.display(), .platform.how_to_build())]
    StalePlatform {
        platform: Platform,
        path: PathBuf,
        newer: PathBuf,
    },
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

/// A platform an FMU can carry a binary for (FMI 2.0's names for its `binaries/` folders).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Platform {
    /// x86-64 Linux (glibc).
    Linux64,
    /// x86-64 Windows 10 or later (the DLL imports the synch API set and bcryptprimitives).
    Win64,
}

impl Platform {
    pub const ALL: [Platform; 2] = [Platform::Linux64, Platform::Win64];

    /// The folder name under `binaries/`.
    pub fn name(self) -> &'static str {
        match self {
            Platform::Linux64 => "linux64",
            Platform::Win64 => "win64",
        }
    }

    /// The binary's entry in the FMU.
    pub fn entry(self) -> String {
        match self {
            Platform::Linux64 => format!("binaries/linux64/{MODEL_IDENTIFIER}.so"),
            Platform::Win64 => format!("binaries/win64/{MODEL_IDENTIFIER}.dll"),
        }
    }

    /// The file cargo writes, and the target folder it writes it in (`None`: the host's).
    fn built(self) -> (String, Option<&'static str>) {
        match self {
            Platform::Linux64 => (format!("lib{MODEL_IDENTIFIER}.so"), None),
            Platform::Win64 => (
                format!("{MODEL_IDENTIFIER}.dll"),
                Some("x86_64-pc-windows-gnu"),
            ),
        }
    }

    fn how_to_build(self) -> &'static str {
        match self {
            Platform::Linux64 => "cargo build --release",
            Platform::Win64 => "scripts/build_win64.sh",
        }
    }
}

impl std::fmt::Display for Platform {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for Platform {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        Platform::ALL
            .into_iter()
            .find(|p| p.name() == s)
            .ok_or_else(|| format!("unknown platform {s:?}: expected linux64 or win64"))
    }
}

/// Which binaries an FMU carries.
#[derive(Debug, Clone, Default)]
pub struct Binaries {
    /// The platforms required, exactly these packed (default: linux64, and win64 where it is
    /// built and not stale).
    pub platforms: Option<Vec<Platform>>,
    /// Binaries named explicitly, packed as given instead of looked up.
    pub paths: Vec<(Platform, PathBuf)>,
}

/// What [`write_fmu_with`] packed, and the platforms it left out with the reason.
#[derive(Debug, Clone, Default)]
pub struct Packed {
    pub platforms: Vec<Platform>,
    pub left_out: Vec<(Platform, String)>,
}

/// Where cargo leaves `platform`'s library for the running executable (`target/<profile>/`
/// beside it, or `target/<triple>/<profile>/`, where the profile is the executable's or
/// `release`), and whether it is there.
pub fn platform_binary(platform: Platform) -> (PathBuf, bool) {
    let (file, triple) = platform.built();
    let mut candidates = Vec::new();
    if let Some(dir) = std::env::current_exe()
        .ok()
        .and_then(|e| e.parent().map(Path::to_path_buf))
    {
        // target/<profile>/sph-thermal, or target/<profile>/deps/<test> for the tests.
        for profile_dir in [dir.clone(), dir.join("..")] {
            match triple {
                None => candidates.push(profile_dir.join(&file)),
                Some(triple) => {
                    let profile = std::fs::canonicalize(&profile_dir)
                        .ok()
                        .and_then(|d| d.file_name().map(|n| n.to_owned()));
                    let target = profile_dir.join("..").join(triple);
                    if let Some(profile) = profile {
                        candidates.push(target.join(profile).join(&file));
                    }
                    candidates.push(target.join("release").join(&file));
                }
            }
        }
    }
    match candidates.iter().find(|p| p.is_file()) {
        Some(p) => (p.clone(), true),
        None => (
            candidates
                .into_iter()
                .next_back()
                .unwrap_or_else(|| PathBuf::from(&file)),
            false,
        ),
    }
}

/// The library next to the running executable (`target/<profile>/libsph_thermal.so`).
pub fn default_binary() -> Option<PathBuf> {
    match platform_binary(Platform::Linux64) {
        (p, true) => Some(p),
        _ => None,
    }
}

/// The newest source file of the checkout this executable was built from, if that checkout is
/// still there.
fn newest_source() -> Option<(PathBuf, std::time::SystemTime)> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let src = root.join("src");
    if !src.is_dir() {
        return None;
    }
    let mut newest: Option<(PathBuf, std::time::SystemTime)> = None;
    let mut consider = |p: PathBuf| {
        if let Ok(t) = std::fs::metadata(&p).and_then(|m| m.modified()) {
            if newest.as_ref().is_none_or(|(_, n)| t > *n) {
                newest = Some((p, t));
            }
        }
    };
    let mut dirs = vec![src];
    while let Some(d) = dirs.pop() {
        for e in std::fs::read_dir(&d).into_iter().flatten().flatten() {
            let p = e.path();
            if p.is_dir() {
                dirs.push(p);
            } else {
                consider(p);
            }
        }
    }
    for f in ["Cargo.toml", "Cargo.lock", ".cargo/config.toml"] {
        consider(root.join(f));
    }
    newest
}

/// The source file `binary` is older than, if any (see [`newest_source`]).
fn stale_against_source(binary: &Path) -> Option<PathBuf> {
    let built = std::fs::metadata(binary).and_then(|m| m.modified()).ok()?;
    let (newest, t) = newest_source()?;
    (t > built).then_some(newest)
}

/// The binary of each platform to pack, and the platforms left out with the reason.
fn collect_binaries(b: &Binaries) -> Result<(Vec<(Platform, PathBuf)>, Packed), PackageError> {
    let (wanted, required): (Vec<Platform>, bool) = match &b.platforms {
        Some(p) => (p.clone(), true),
        None => (Platform::ALL.to_vec(), false),
    };
    let mut chosen = Vec::new();
    let mut report = Packed::default();
    for platform in wanted {
        if chosen.iter().any(|(p, _)| *p == platform) {
            continue;
        }
        // linux64 is always required by default: an FMU with no binary for this host is no use.
        let required = required || platform == Platform::Linux64;
        if let Some((_, path)) = b.paths.iter().find(|(p, _)| *p == platform) {
            if !path.is_file() {
                return Err(if platform == Platform::Linux64 && b.platforms.is_none() {
                    PackageError::NoBinary(path.clone())
                } else {
                    PackageError::MissingPlatform {
                        platform,
                        path: path.clone(),
                    }
                });
            }
            chosen.push((platform, path.clone()));
            continue;
        }
        let (path, found) = platform_binary(platform);
        if !found {
            if required {
                return Err(PackageError::MissingPlatform { platform, path });
            }
            report.left_out.push((
                platform,
                format!(
                    "not built ({} does not exist; {})",
                    path.display(),
                    platform.how_to_build()
                ),
            ));
            continue;
        }
        if let Some(newer) = stale_against_source(&path) {
            if required {
                return Err(PackageError::StalePlatform {
                    platform,
                    path,
                    newer,
                });
            }
            report.left_out.push((
                platform,
                format!(
                    "{} is older than {} (stale; {})",
                    path.display(),
                    newer.display(),
                    platform.how_to_build()
                ),
            ));
            continue;
        }
        chosen.push((platform, path));
    }
    if chosen.is_empty() {
        return Err(PackageError::Output("--platforms names no platform".into()));
    }
    report.platforms = chosen.iter().map(|(p, _)| *p).collect();
    Ok((chosen, report))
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

/// Packages `case_path` with `binary` as its linux64 binary (default: [`default_binary`]) and
/// the win64 DLL where it is built, into `out` (see [`write_fmu_with`]).
pub fn write_fmu(case_path: &Path, binary: Option<&Path>, out: &Path) -> Result<(), PackageError> {
    let binaries = Binaries {
        platforms: None,
        paths: binary
            .map(|b| vec![(Platform::Linux64, b.to_path_buf())])
            .unwrap_or_default(),
    };
    write_fmu_with(case_path, &binaries, out).map(|_| ())
}

/// Packages `case_path` with the binaries `binaries` asks for into `out`. Validates the
/// case before looking for the binaries and writes the archive under a temporary name next to
/// `out`, removed on failure, so a failure never leaves a half-written FMU or a stray file.
/// Files the case names are copied under `resources/files/` with clean names, and the packed
/// case is rewritten to them (a case that names `../../x.csv` packs no entry outside the FMU).
/// The model description is the same whatever platforms are packed.
pub fn write_fmu_with(
    case_path: &Path,
    binaries: &Binaries,
    out: &Path,
) -> Result<Packed, PackageError> {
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
    let (chosen, report) = collect_binaries(binaries)?;
    let text = std::fs::read_to_string(case_path).map_err(io(case_path))?;
    let (packed, files) = packed_case(&case, &text);
    let name = case_path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "case".into());
    let description = model_description(&case, &packed, &name);
    let libraries = chosen
        .iter()
        .map(|(p, path)| Ok((p.entry(), std::fs::read(path).map_err(io(path))?)))
        .collect::<Result<Vec<_>, PackageError>>()?;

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
        for (entry, data) in &libraries {
            add(entry, data)?;
        }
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
    written.map(|()| report)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn platforms_by_name() {
        assert_eq!("win64".parse(), Ok(Platform::Win64));
        assert_eq!("linux64".parse(), Ok(Platform::Linux64));
        let err = "win32".parse::<Platform>().unwrap_err();
        assert!(
            err.contains("\"win32\"") && err.contains("linux64 or win64"),
            "{err}"
        );
        assert_eq!(Platform::Win64.entry(), "binaries/win64/sph_thermal.dll");
        assert_eq!(Platform::Linux64.entry(), "binaries/linux64/sph_thermal.so");
    }

    #[test]
    fn a_binary_older_than_the_sources_is_stale() {
        let dir = tempfile::tempdir().unwrap();
        let old = dir.path().join("old.dll");
        std::fs::write(&old, b"x").unwrap();
        let f = std::fs::File::options().write(true).open(&old).unwrap();
        f.set_modified(std::time::UNIX_EPOCH + std::time::Duration::from_secs(86_400))
            .unwrap();
        // This checkout's sources are newer than 1970.
        let newer = stale_against_source(&old).expect("stale");
        assert!(
            newer.starts_with(env!("CARGO_MANIFEST_DIR")),
            "{}",
            newer.display()
        );
        let fresh = dir.path().join("fresh.dll");
        std::fs::write(&fresh, b"x").unwrap();
        assert_eq!(stale_against_source(&fresh), None);
    }

    #[test]
    fn a_required_platform_without_its_binary_is_named() {
        let dir = tempfile::tempdir().unwrap();
        let so = dir.path().join("lib.so");
        std::fs::write(&so, b"x").unwrap();
        let missing = dir.path().join("none.dll");
        let b = Binaries {
            platforms: Some(vec![Platform::Linux64, Platform::Win64]),
            paths: vec![(Platform::Linux64, so.clone()), (Platform::Win64, missing)],
        };
        let err = collect_binaries(&b).unwrap_err().to_string();
        assert!(
            err.contains("win64 binary") && err.contains("none.dll"),
            "{err}"
        );
        // Asked for linux64 only: the win64 path is not even looked at.
        let b = Binaries {
            platforms: Some(vec![Platform::Linux64]),
            ..b
        };
        let (chosen, packed) = collect_binaries(&b).unwrap();
        assert_eq!(chosen, [(Platform::Linux64, so)]);
        assert_eq!(packed.platforms, [Platform::Linux64]);
        let none = Binaries {
            platforms: Some(vec![]),
            paths: vec![],
        };
        assert!(collect_binaries(&none).is_err());
    }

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
