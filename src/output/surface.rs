//! Surface heat maps as VTK PolyData (`.vtp`, one per output time, triangles with cell data,
//! in a `.pvd` series) for ParaView, and as CSV (triangle centre, area, normal, values in the
//! reference pose the mesh was placed in) for the tools that map HTC onto a thermal FE model.

use std::io::{self, Write};
use std::path::Path;

use quick_xml::events::{BytesDecl, BytesEnd, BytesStart, Event};
use quick_xml::Writer;

use super::vtk::{data_array, f64_bytes, Series};
use crate::solver::MapFrame;
use crate::surface_map::MapValues;

/// The cell arrays of a map: instantaneous, then averaged (NaN before the window opens, so
/// ParaView shows them blank rather than as zeros).
fn columns<'a>(now: &'a MapValues, avg: Option<&'a MapValues>) -> Vec<(&'static str, Vec<f64>)> {
    let n = now.q.len();
    let blank = || vec![f64::NAN; n];
    let a = |f: fn(&MapValues) -> &Vec<f64>| avg.map_or_else(blank, |v| f(v).clone());
    vec![
        ("q", now.q.clone()),
        ("T_surface", now.t_surface.clone()),
        ("T_ref", now.t_ref.clone()),
        ("htc", now.htc.clone()),
        ("q_avg", a(|v| &v.q)),
        ("T_surface_avg", a(|v| &v.t_surface)),
        ("T_ref_avg", a(|v| &v.t_ref)),
        ("htc_avg", a(|v| &v.htc)),
    ]
}

/// Writes the map `frame` (mesh in its current pose) to `path` as VTK PolyData.
pub fn write_vtp(path: &Path, frame: &MapFrame) -> io::Result<()> {
    let mesh = &frame.map.output.mesh;
    let (nv, nt) = (frame.vertices.len(), mesh.triangles.len());
    super::write_atomic(path, |out| {
        let mut w = Writer::new_with_indent(out, b' ', 1);
        w.write_event(Event::Decl(BytesDecl::new("1.0", None, None)))?;
        let mut root = BytesStart::new("VTKFile");
        root.push_attribute(("type", "PolyData"));
        root.push_attribute(("version", "1.0"));
        root.push_attribute(("byte_order", "LittleEndian"));
        root.push_attribute(("header_type", "UInt64"));
        w.write_event(Event::Start(root))?;
        w.write_event(Event::Start(BytesStart::new("PolyData")))?;
        let mut piece = BytesStart::new("Piece");
        piece.push_attribute(("NumberOfPoints", nv.to_string().as_str()));
        piece.push_attribute(("NumberOfPolys", nt.to_string().as_str()));
        w.write_event(Event::Start(piece))?;
        w.write_event(Event::Start(BytesStart::new("Points")))?;
        let pts = f64_bytes(frame.vertices.iter().flatten().copied());
        data_array(&mut w, "Points", "Float64", 3, &pts)?;
        w.write_event(Event::End(BytesEnd::new("Points")))?;
        w.write_event(Event::Start(BytesStart::new("Polys")))?;
        let conn: Vec<u8> = mesh
            .triangles
            .iter()
            .flatten()
            .flat_map(|&v| (v as i64).to_le_bytes())
            .collect();
        data_array(&mut w, "connectivity", "Int64", 1, &conn)?;
        let offs: Vec<u8> = (1..=nt as i64)
            .flat_map(|k| (3 * k).to_le_bytes())
            .collect();
        data_array(&mut w, "offsets", "Int64", 1, &offs)?;
        w.write_event(Event::End(BytesEnd::new("Polys")))?;
        let mut cd = BytesStart::new("CellData");
        cd.push_attribute(("Scalars", "htc_avg"));
        w.write_event(Event::Start(cd))?;
        for (name, values) in columns(&frame.now, frame.averaged.as_ref()) {
            data_array(&mut w, name, "Float64", 1, &f64_bytes(values.into_iter()))?;
        }
        data_array(
            &mut w,
            "area",
            "Float64",
            1,
            &f64_bytes(frame.map.area.iter().copied()),
        )?;
        w.write_event(Event::End(BytesEnd::new("CellData")))?;
        w.write_event(Event::End(BytesEnd::new("Piece")))?;
        w.write_event(Event::End(BytesEnd::new("PolyData")))?;
        w.write_event(Event::End(BytesEnd::new("VTKFile")))?;
        Ok(())
    })
}

/// Writes the map as CSV: one row per triangle, in the reference pose.
pub fn write_csv(path: &Path, frame: &MapFrame, time: f64) -> io::Result<()> {
    let mesh = &frame.map.output.mesh;
    super::write_atomic(path, |out| {
        writeln!(
            out,
            "# surface map {:?} at t = {time:e} s",
            frame.map.output.name
        )?;
        let cols = columns(&frame.now, frame.averaged.as_ref());
        write!(out, "x,y,z,area,nx,ny,nz")?;
        for (name, _) in &cols {
            write!(out, ",{name}")?;
        }
        writeln!(out)?;
        for t in 0..mesh.triangles.len() {
            let (area, c, n) = mesh.triangle(t);
            write!(
                out,
                "{:e},{:e},{:e},{:e},{:e},{:e},{:e}",
                c[0], c[1], c[2], area, n[0], n[1], n[2]
            )?;
            for (_, v) in &cols {
                write!(out, ",{:e}", v[t])?;
            }
            writeln!(out)?;
        }
        Ok(())
    })
}

/// Writes a solver's surface maps into one folder, keeping a `.pvd` series per map.
pub struct SurfaceWriter {
    series: Vec<Series>,
    written: usize,
}

impl SurfaceWriter {
    pub fn new(dir: &Path, names: impl Iterator<Item = String>) -> Self {
        SurfaceWriter {
            series: names
                .map(|n| Series::new(dir.join(format!("surface_{n}.pvd"))))
                .collect(),
            written: 0,
        }
    }

    /// Files written so far.
    pub fn written(&self) -> usize {
        self.written
    }

    /// Maps of output `k` in its series.
    pub fn count(&self, k: usize) -> usize {
        self.series[k].len()
    }

    /// Takes back the maps of output `k` past its first `n` (a rolled-back run): they leave
    /// the series and their files are removed.
    pub fn truncate(&mut self, dir: &Path, k: usize, n: usize) {
        for vtp in self.series[k].truncate(n) {
            let stem = vtp.trim_end_matches(".vtp");
            for ext in ["vtp", "csv"] {
                if std::fs::remove_file(dir.join(format!("{stem}.{ext}"))).is_ok() {
                    self.written = self.written.saturating_sub(1);
                }
            }
        }
    }

    /// Writes map `k` of `frames` at `time` into `dir`: `surface_<name>_<nnnnn>.vtp` and
    /// `.csv`.
    pub fn write(
        &mut self,
        dir: &Path,
        frames: &[MapFrame],
        k: usize,
        time: f64,
    ) -> io::Result<()> {
        let f = &frames[k];
        let index = self.series[k].len();
        let stem = format!("surface_{}_{index:05}", f.map.output.name);
        write_vtp(&dir.join(format!("{stem}.vtp")), f)?;
        write_csv(&dir.join(format!("{stem}.csv")), f, time)?;
        self.series[k].push(time, format!("{stem}.vtp"))?;
        self.written += 2;
        Ok(())
    }
}
