//! VTK XML unstructured grids (`.vtu`), one per output time, with vertex cells, and a `.pvd`
//! collection that ParaView opens as a time series. Arrays are base64-encoded binary (the
//! `binary` inline format, UInt64 headers).

use std::io::{self, Write};
use std::path::{Path, PathBuf};

use quick_xml::events::{BytesDecl, BytesEnd, BytesStart, BytesText, Event};
use quick_xml::Writer;

use crate::case::Field;
use crate::particles::Particles;

pub(crate) fn f64_bytes(v: impl Iterator<Item = f64>) -> Vec<u8> {
    v.flat_map(f64::to_le_bytes).collect()
}

/// A `DataArray` of `len` bytes in the inline `binary` format (base64 of the UInt64 length
/// and the bytes), its bytes written by `body` straight through the encoder into the file:
/// no copy of the array is held (a 257k-particle file held about 20 MB of them at once).
pub(crate) fn data_array_with<W: Write>(
    w: &mut Writer<W>,
    name: &str,
    ty: &str,
    components: usize,
    len: usize,
    body: impl FnOnce(&mut dyn Write) -> io::Result<()>,
) -> io::Result<()> {
    let mut start = BytesStart::new("DataArray");
    start.push_attribute(("type", ty));
    start.push_attribute(("Name", name));
    start.push_attribute(("NumberOfComponents", components.to_string().as_str()));
    start.push_attribute(("format", "binary"));
    w.write_event(Event::Start(start))?;
    {
        let mut enc = base64::write::EncoderWriter::new(
            io::BufWriter::with_capacity(1 << 16, w.get_mut()),
            &base64::engine::general_purpose::STANDARD,
        );
        enc.write_all(&(len as u64).to_le_bytes())?;
        body(&mut enc)?;
        enc.finish()?.flush()?;
    }
    // An empty text event: the end tag follows the data on its line, as after inline text.
    w.write_event(Event::Text(BytesText::new("")))?;
    w.write_event(Event::End(BytesEnd::new("DataArray")))?;
    Ok(())
}

pub(crate) fn data_array<W: Write>(
    w: &mut Writer<W>,
    name: &str,
    ty: &str,
    components: usize,
    bytes: &[u8],
) -> io::Result<()> {
    data_array_with(w, name, ty, components, bytes.len(), |o| o.write_all(bytes))
}

/// [`data_array_with`] over values of `N` bytes each.
fn values_array<W: Write, const N: usize>(
    w: &mut Writer<W>,
    name: &str,
    ty: &str,
    components: usize,
    count: usize,
    values: impl Iterator<Item = [u8; N]>,
) -> io::Result<()> {
    data_array_with(w, name, ty, components, count * N, |o| {
        for v in values {
            o.write_all(&v)?;
        }
        Ok(())
    })
}

/// Writes the particles (positions, `phase`, `id` and the requested fields) to `path`.
pub fn write_vtu(path: &Path, parts: &Particles, fields: &[Field]) -> io::Result<()> {
    super::write_atomic(path, |out| {
        let n = parts.len();
        let mut w = Writer::new_with_indent(out, b' ', 1);
        w.write_event(Event::Decl(BytesDecl::new("1.0", None, None)))?;
        let mut root = BytesStart::new("VTKFile");
        root.push_attribute(("type", "UnstructuredGrid"));
        root.push_attribute(("version", "1.0"));
        root.push_attribute(("byte_order", "LittleEndian"));
        root.push_attribute(("header_type", "UInt64"));
        w.write_event(Event::Start(root))?;
        w.write_event(Event::Start(BytesStart::new("UnstructuredGrid")))?;
        let mut piece = BytesStart::new("Piece");
        piece.push_attribute(("NumberOfPoints", n.to_string().as_str()));
        piece.push_attribute(("NumberOfCells", n.to_string().as_str()));
        w.write_event(Event::Start(piece))?;

        w.write_event(Event::Start(BytesStart::new("Points")))?;
        let le = f64::to_le_bytes;
        values_array(
            &mut w,
            "Points",
            "Float64",
            3,
            3 * n,
            (0..n).flat_map(|i| parts.position(i)).map(le),
        )?;
        w.write_event(Event::End(BytesEnd::new("Points")))?;

        w.write_event(Event::Start(BytesStart::new("Cells")))?;
        let ints = |r: std::ops::Range<i64>| r.map(i64::to_le_bytes);
        values_array(&mut w, "connectivity", "Int64", 1, n, ints(0..n as i64))?;
        values_array(&mut w, "offsets", "Int64", 1, n, ints(1..n as i64 + 1))?;
        // VTK_VERTEX
        values_array(
            &mut w,
            "types",
            "UInt8",
            1,
            n,
            std::iter::repeat_n([1u8], n),
        )?;
        w.write_event(Event::End(BytesEnd::new("Cells")))?;

        let mut pd = BytesStart::new("PointData");
        if let Some(f) = fields.first() {
            pd.push_attribute(("Scalars", f.name()));
        }
        w.write_event(Event::Start(pd))?;
        let phase = parts.phase.iter().map(|&p| (p as i32).to_le_bytes());
        values_array(&mut w, "phase", "Int32", 1, n, phase)?;
        let id = parts.id.iter().map(|&p| p.to_le_bytes());
        values_array(&mut w, "id", "UInt32", 1, n, id)?;
        for f in fields {
            let values: &[f64] = match f {
                Field::Temperature => &parts.temp,
                Field::TemperatureRate => &parts.temp_rate,
                Field::Density => &parts.rho,
                Field::Mass => &parts.mass,
                Field::HeatCond | Field::HeatCap => {
                    let table = match f {
                        Field::HeatCond => &parts.phase_heat_cond,
                        _ => &parts.phase_heat_cap,
                    };
                    let v = parts.phase.iter().map(|&p| le(table[p as usize]));
                    values_array(&mut w, f.name(), "Float64", 1, n, v)?;
                    continue;
                }
                Field::Pressure => &parts.pressure,
                Field::Velocity => {
                    let v = (0..n).flat_map(|i| parts.velocity(i)).map(le);
                    values_array(&mut w, f.name(), "Float64", 3, 3 * n, v)?;
                    continue;
                }
            };
            values_array(
                &mut w,
                f.name(),
                "Float64",
                1,
                n,
                values.iter().map(|&v| le(v)),
            )?;
        }
        w.write_event(Event::End(BytesEnd::new("PointData")))?;
        w.write_event(Event::End(BytesEnd::new("Piece")))?;
        w.write_event(Event::End(BytesEnd::new("UnstructuredGrid")))?;
        w.write_event(Event::End(BytesEnd::new("VTKFile")))?;
        Ok(())
    })
}

/// A `.pvd` time series; rewritten after each new file so it is always complete.
pub struct Series {
    path: PathBuf,
    entries: Vec<(f64, String)>,
    /// Entries the file on disk holds (`usize::MAX`: unknown, rewrite it whole).
    on_disk: usize,
}

impl Series {
    pub fn new(path: PathBuf) -> Self {
        Series {
            path,
            entries: Vec::new(),
            on_disk: usize::MAX,
        }
    }

    /// Files in the series.
    pub fn len(&self) -> usize {
        self.entries.len()
    }

    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }

    /// Adds a file to the series. The `.pvd` on disk is appended to (its closing tags
    /// rewritten behind the new entry), not rewritten whole: a long series costs the same
    /// per file as a short one. Written whole the first time and after [`Self::truncate`].
    pub fn push(&mut self, time: f64, file_name: String) -> io::Result<()> {
        self.entries.push((time, file_name));
        if self.on_disk >= 1
            && self.on_disk.checked_add(1) == Some(self.entries.len())
            && self.append_last().is_ok()
        {
            self.on_disk = self.entries.len();
            return Ok(());
        }
        self.write_whole()
    }

    /// Drops the entries past the first `n` (a rolled-back run) and returns their file
    /// names; the `.pvd` is rewritten at the next push.
    pub fn truncate(&mut self, n: usize) -> Vec<String> {
        let gone = self.entries.split_off(n.min(self.entries.len()));
        if !gone.is_empty() {
            // Rewritten now; where that fails, whole at the next push.
            self.on_disk = usize::MAX;
            let _ = self.write_whole();
        }
        gone.into_iter().map(|(_, f)| f).collect()
    }

    fn data_set(w: &mut Writer<impl Write>, t: f64, f: &str) -> io::Result<()> {
        let mut e = BytesStart::new("DataSet");
        e.push_attribute(("timestep", format!("{t:e}").as_str()));
        e.push_attribute(("part", "0"));
        e.push_attribute(("file", f));
        w.write_event(Event::Empty(e))?;
        Ok(())
    }

    /// Writes the last entry in place of the closing tags and writes them again after it.
    fn append_last(&self) -> io::Result<()> {
        use std::io::{Read, Seek, SeekFrom};
        let (t, f) = self.entries.last().expect("just pushed");
        let mut file = std::fs::OpenOptions::new()
            .read(true)
            .write(true)
            .open(&self.path)?;
        let len = file.metadata()?.len();
        let back = len.min(256);
        file.seek(SeekFrom::Start(len - back))?;
        let mut tail = Vec::new();
        file.read_to_end(&mut tail)?;
        let close = b"</Collection>";
        let at = tail
            .windows(close.len())
            .rposition(|w| w == close)
            .ok_or_else(|| io::Error::other("no closing tag"))?;
        // From the start of the closing tag's line: its indentation goes with it.
        let line = tail[..at]
            .iter()
            .rposition(|&b| b == b'\n')
            .map_or(0, |k| k + 1);
        let mut entry = Vec::new();
        Self::data_set(&mut Writer::new(&mut entry), *t, f)?;
        let mut out = b"  ".to_vec();
        out.extend_from_slice(&entry);
        out.push(b'\n');
        out.extend_from_slice(&tail[line..]);
        file.seek(SeekFrom::Start(len - back + line as u64))?;
        file.write_all(&out)?;
        file.flush()
    }

    fn write_whole(&mut self) -> io::Result<()> {
        super::write_atomic(&self.path, |out| {
            let mut w = Writer::new_with_indent(out, b' ', 1);
            w.write_event(Event::Decl(BytesDecl::new("1.0", None, None)))?;
            let mut root = BytesStart::new("VTKFile");
            root.push_attribute(("type", "Collection"));
            root.push_attribute(("version", "0.1"));
            w.write_event(Event::Start(root))?;
            w.write_event(Event::Start(BytesStart::new("Collection")))?;
            for (t, f) in &self.entries {
                Self::data_set(&mut w, *t, f)?;
            }
            w.write_event(Event::End(BytesEnd::new("Collection")))?;
            w.write_event(Event::End(BytesEnd::new("VTKFile")))?;
            Ok(())
        })?;
        self.on_disk = self.entries.len();
        Ok(())
    }
}
