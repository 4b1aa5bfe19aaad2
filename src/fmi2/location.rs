//! `fmuResourceLocation`: the `file:` URI of the FMU's resources folder, as the importer's
//! platform writes it. FMI 2.0 gives `file:///C:/temp/MyFMU/resources` and
//! `file:/C:/temp/...` as examples; importers also write `file://localhost/...`, UNC shares
//! (`file://server/share/...`, Windows only) and percent-encoded characters.
//!
//! The URI is parsed by the `url` crate (WHATWG rules: `localhost` is no host, `file://C:/x`
//! is a drive); turning it into a path is a pure function of the URI and the platform's path
//! style, so the Windows rules are tested on every platform.

use std::path::PathBuf;

use percent_encoding::percent_decode_str;

/// Whose paths a location is turned into.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PathStyle {
    /// `/dir/resources`; a URI with a host other than `localhost` is refused.
    Posix,
    /// `C:\dir\resources` or `\\server\share\resources`; a URI with neither a drive letter nor
    /// a host is refused.
    Windows,
}

impl PathStyle {
    /// The style of the platform this library runs on.
    pub const HOST: PathStyle = if cfg!(windows) {
        PathStyle::Windows
    } else {
        PathStyle::Posix
    };
}

/// The folder `location` names, as a path of `style`. Anything else is refused by name: an
/// empty location would load `./case.toml` from wherever the host happens to run, `http://` is
/// no folder, and a path that decodes to a NUL or to bytes that are not UTF-8 is refused.
pub fn resource_path(location: &str, style: PathStyle) -> Result<String, String> {
    if location.trim().is_empty() {
        return Err(
            "fmuResourceLocation is empty: expected the file: URI of the FMU's resources folder"
                .into(),
        );
    }
    let u = url::Url::parse(location).map_err(|e| {
        format!("fmuResourceLocation {location:?} is not a URI ({e}): expected file:///path/to/resources")
    })?;
    if u.scheme() != "file" {
        return Err(format!(
            "fmuResourceLocation {location:?} has scheme {:?}: this FMU reads its resources from a local folder (file: URI)",
            u.scheme()
        ));
    }
    let segments: Vec<String> = u
        .path_segments()
        .ok_or_else(|| format!("fmuResourceLocation {location:?} has no path"))?
        .map(|s| {
            let decoded = percent_decode_str(s).decode_utf8().map_err(|_| {
                format!("fmuResourceLocation {location:?} decodes to a path that is not UTF-8")
            })?;
            if decoded.contains('\0') {
                return Err(format!(
                    "fmuResourceLocation {location:?} decodes to a path with a NUL character"
                ));
            }
            Ok(decoded.into_owned())
        })
        .collect::<Result<_, _>>()?;
    let host = u.host_str().filter(|h| !h.is_empty());
    match style {
        PathStyle::Posix => match host {
            Some(h) => Err(format!(
                "fmuResourceLocation {location:?} names host {h:?}: this FMU reads its resources from a local folder (file:///path/to/resources)"
            )),
            None => Ok(format!("/{}", segments.join("/"))),
        },
        PathStyle::Windows => {
            let drive = segments.first().filter(|s| {
                let b = s.as_bytes();
                b.len() == 2 && b[0].is_ascii_alphabetic() && matches!(b[1], b':' | b'|')
            });
            match (host, drive) {
                (None, Some(drive)) => {
                    let rest = segments[1..].join("\\");
                    Ok(format!("{}:\\{rest}", &drive[..1]))
                }
                (Some(h), None) if segments.first().is_some_and(|s| !s.is_empty()) => {
                    Ok(format!("\\\\{h}\\{}", segments.join("\\")))
                }
                (Some(h), None) => Err(format!(
                    "fmuResourceLocation {location:?} names server {h:?} but no share: expected file://server/share/path/to/resources"
                )),
                (Some(h), Some(_)) => Err(format!(
                    "fmuResourceLocation {location:?} names both host {h:?} and a drive letter: expected file:///C:/path/to/resources or file://server/share/path/to/resources"
                )),
                (None, None) => Err(format!(
                    "fmuResourceLocation {location:?} names neither a drive letter nor a host: on Windows expected file:///C:/path/to/resources or file://server/share/path/to/resources"
                )),
            }
        }
    }
}

/// The folder `location` names on this platform (see [`resource_path`]).
pub fn resource_dir(location: &str) -> Result<PathBuf, String> {
    resource_path(location, PathStyle::HOST).map(PathBuf::from)
}

#[cfg(test)]
mod tests {
    use super::PathStyle::{Posix, Windows};
    use super::*;

    #[test]
    fn windows_drive_paths_in_every_spelling() {
        for loc in [
            "file:///C:/temp/My%20FMU/resources",
            "file:/C:/temp/My%20FMU/resources",
            "file://localhost/C:/temp/My%20FMU/resources",
            "file://C:/temp/My%20FMU/resources",
            "file:///C|/temp/My%20FMU/resources",
            "file:///C:/temp/My FMU/resources",
        ] {
            assert_eq!(
                resource_path(loc, Windows).as_deref(),
                Ok("C:\\temp\\My FMU\\resources"),
                "{loc}"
            );
        }
        assert_eq!(resource_path("file:///d:/", Windows).as_deref(), Ok("d:\\"));
        assert_eq!(
            resource_path("file:///C:/r%C3%A9sum%C3%A9/x%25y/resources/", Windows).as_deref(),
            Ok("C:\\résumé\\x%y\\resources\\")
        );
    }

    #[test]
    fn windows_unc_shares() {
        assert_eq!(
            resource_path("file://server/share/fmus/My%20FMU/resources", Windows).as_deref(),
            Ok("\\\\server\\share\\fmus\\My FMU\\resources")
        );
        let err = resource_path("file://server/", Windows).unwrap_err();
        assert!(err.contains("no share"), "{err}");
    }

    #[test]
    fn windows_refuses_a_location_without_drive_or_host_by_name() {
        for loc in [
            "file:///tmp/x/resources",
            "file:/tmp/x",
            "file://localhost/tmp/x",
        ] {
            let err = resource_path(loc, Windows).unwrap_err();
            assert!(
                err.contains("neither a drive letter nor a host") && err.contains(loc),
                "{loc}: {err}"
            );
        }
    }

    #[test]
    fn posix_paths_and_hosts() {
        for loc in [
            "file:///tmp/My%20FMU/resources",
            "file:/tmp/My%20FMU/resources",
            "file://localhost/tmp/My%20FMU/resources",
        ] {
            assert_eq!(
                resource_path(loc, Posix).as_deref(),
                Ok("/tmp/My FMU/resources"),
                "{loc}"
            );
        }
        let err = resource_path("file://server/share/resources", Posix).unwrap_err();
        assert!(err.contains("names host \"server\""), "{err}");
    }

    #[test]
    fn refused_on_every_platform() {
        for style in [Posix, Windows] {
            for (bad, says) in [
                ("", "empty"),
                ("  ", "empty"),
                ("http://example.org/resources", "scheme \"http\""),
                ("resources", "not a URI"),
                ("file:///C:/a%00b", "NUL"),
                ("file:///C:/a%FFb", "not UTF-8"),
            ] {
                let err = resource_path(bad, style).unwrap_err();
                assert!(err.contains(says), "{style:?} {bad:?}: {err}");
            }
        }
    }
}
