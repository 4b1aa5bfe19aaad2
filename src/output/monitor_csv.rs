//! The monitor time history as CSV: one row per monitor time, flushed as it is written so a
//! run that stops early leaves a readable file.

use std::fs::File;
use std::io;
use std::path::Path;

use crate::monitors::Monitors;

pub struct MonitorCsv {
    writer: csv::Writer<File>,
}

impl MonitorCsv {
    pub fn create(path: &Path, first: &Monitors) -> io::Result<Self> {
        let mut writer = csv::Writer::from_path(path)?;
        writer.write_record(first.columns())?;
        let mut m = MonitorCsv { writer };
        m.push(first)?;
        Ok(m)
    }

    pub fn push(&mut self, m: &Monitors) -> io::Result<()> {
        self.writer.write_record(m.cells())?;
        self.writer.flush()
    }
}
