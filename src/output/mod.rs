//! Result files: VTK particle files (ParaView) and the CSV time history of the monitors.
//! Files are written to a temporary name and renamed, so a reader never sees half a file.

pub mod monitor_csv;
pub mod surface;
pub mod vtk;

use std::io;
use std::path::Path;

/// Writes `path` atomically: into `path.tmp`, then renamed over `path`.
pub(crate) fn write_atomic(
    path: &Path,
    write: impl FnOnce(&mut io::BufWriter<std::fs::File>) -> io::Result<()>,
) -> io::Result<()> {
    let tmp = path.with_extension(format!(
        "{}.tmp",
        path.extension().and_then(|e| e.to_str()).unwrap_or("")
    ));
    {
        let file = std::fs::File::create(&tmp)?;
        let mut w = io::BufWriter::new(file);
        write(&mut w)?;
        io::Write::flush(&mut w)?;
    }
    std::fs::rename(&tmp, path)
}
