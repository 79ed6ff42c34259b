//! Legacy VTK output of particle fields (`# vtk DataFile Version 3.0`, an UNSTRUCTURED_GRID of
//! one vertex cell per particle and one line cell per broken bond), ASCII or binary (big-endian,
//! as the legacy format requires), and a small reader for the same subset, used by the tests
//! and handy for scripts. ParaView, VTK and meshio read it.
//!
//! Point data written by [`write_particles`](crate::vtk::write_particles): `displacement` and
//! `velocity` (VECTORS, m and m/s), `strain` and `stress` (TENSORS, the full symmetric 3 x 3;
//! dimensionless and Pa), the six components of each again as SCALARS `eps_xx`, `eps_yy`,
//! `eps_zz`, `eps_yz`, `eps_xz`, `eps_xy` and `sig_xx`, ... `sig_xy` (easy to colour by in
//! ParaView), and `damage` (SCALARS, fraction of a particle's bonds broken). Cell data
//! `cell_kind` (int): 0 for a particle's vertex, 1 for a bond broken by the law, 2 for a bond
//! cut by a pre-crack. Field data `TIME` holds the simulated time (s).

use crate::error::{Error, Result};
use crate::strain::Sym3;
use std::collections::BTreeMap;
use std::io::Write;
use std::path::Path;

/// ASCII or binary legacy VTK.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    Ascii,
    Binary,
}

/// The particle fields of one snapshot. All slices have one entry per particle.
pub struct Particles<'a> {
    /// Simulated time (s).
    pub time: f64,
    /// Reference positions (m).
    pub positions: &'a [[f64; 3]],
    pub displacement: &'a [[f64; 3]],
    pub velocity: &'a [[f64; 3]],
    /// [xx, yy, zz, yz, xz, xy].
    pub strain: &'a [Sym3],
    /// Stress (Pa), [xx, yy, zz, yz, xz, xy].
    pub stress: &'a [Sym3],
    pub damage: &'a [f64],
    /// Line cells: (i, j, kind) for each broken bond, kind 1 by the law, 2 cut.
    pub lines: &'a [(usize, usize, i32)],
}

fn io(path: &Path, e: std::io::Error) -> Error {
    Error::invalid(format!("cannot write {}: {e}", path.display()))
}

struct Out<W: Write> {
    w: W,
    fmt: Format,
}

impl<W: Write> Out<W> {
    fn line(&mut self, s: &str) -> std::io::Result<()> {
        self.w.write_all(s.as_bytes())?;
        self.w.write_all(b"\n")
    }
    /// Values `per_line` to a line in ASCII; big-endian f32 in binary, then a newline.
    fn floats(&mut self, v: impl Iterator<Item = f64>, per_line: usize) -> std::io::Result<()> {
        // Legacy readers do not take `NaN`; a non-finite value is written as 0.
        let v = v.map(|x| if x.is_finite() { x as f32 } else { 0.0 });
        self.values(v, per_line, f32::to_be_bytes)
    }
    fn ints(&mut self, v: impl Iterator<Item = i32>, per_line: usize) -> std::io::Result<()> {
        self.values(v, per_line, i32::to_be_bytes)
    }
    /// Values `per_line` to a line in ASCII; `be` (big-endian bytes) in binary, then a newline.
    fn values<T: std::fmt::Display>(
        &mut self,
        v: impl Iterator<Item = T>,
        per_line: usize,
        be: fn(T) -> [u8; 4],
    ) -> std::io::Result<()> {
        match self.fmt {
            Format::Ascii => {
                let mut n = 0;
                for x in v {
                    write!(self.w, "{}{}", if n % per_line == 0 { "" } else { " " }, x)?;
                    n += 1;
                    if n % per_line == 0 {
                        self.w.write_all(b"\n")?;
                    }
                }
                if n % per_line != 0 {
                    self.w.write_all(b"\n")?;
                }
            }
            Format::Binary => {
                for x in v {
                    self.w.write_all(&be(x))?;
                }
                self.w.write_all(b"\n")?;
            }
        }
        Ok(())
    }
}

/// Write one snapshot as a legacy VTK file (see the module doc), atomically: to a temporary
/// file in the same directory, flushed and renamed over `path`.
pub fn write_particles(path: &Path, title: &str, p: &Particles, fmt: Format) -> Result<()> {
    let bytes = encode(title, p, fmt)?;
    crate::model::checkpoint::write_atomic(path, &bytes).map_err(|e| io(path, e))
}

/// [xx, yy, zz, yz, xz, xy] -> row-major 3 x 3.
fn full(e: &Sym3) -> [f64; 9] {
    [e[0], e[5], e[4], e[5], e[1], e[3], e[4], e[3], e[2]]
}

/// One snapshot as the bytes of a legacy VTK file (see the module doc).
pub fn encode(title: &str, p: &Particles, fmt: Format) -> Result<Vec<u8>> {
    let n = p.positions.len();
    if p.displacement.len() != n
        || p.velocity.len() != n
        || p.strain.len() != n
        || p.stress.len() != n
        || p.damage.len() != n
    {
        return Err(Error::invalid(
            "VTK: every field needs one entry per particle",
        ));
    }
    if let Some(l) = p.lines.iter().find(|l| l.0 >= n || l.1 >= n) {
        return Err(Error::invalid(format!(
            "VTK: line ({}, {}) names a particle beyond the {n}",
            l.0, l.1
        )));
    }
    let ncells = n + p.lines.len();
    if n > i32::MAX as usize || 2 * n + 3 * p.lines.len() > i32::MAX as usize {
        return Err(Error::invalid(format!(
            "VTK: {n} particles and {} lines do not fit the legacy format's 32-bit indices",
            p.lines.len()
        )));
    }
    let mut o = Out { w: Vec::new(), fmt };
    let body = |o: &mut Out<Vec<u8>>| -> std::io::Result<()> {
        o.line("# vtk DataFile Version 3.0")?;
        // The title line is at most 256 characters and one line.
        let t: String = title
            .chars()
            .filter(|c| *c != '\n' && *c != '\r')
            .take(255)
            .collect();
        o.line(&t)?;
        o.line(if fmt == Format::Ascii {
            "ASCII"
        } else {
            "BINARY"
        })?;
        o.line("DATASET UNSTRUCTURED_GRID")?;
        o.line("FIELD FieldData 1")?;
        o.line("TIME 1 1 double")?;
        match fmt {
            Format::Ascii => o.line(&format!("{:e}", p.time))?,
            Format::Binary => {
                o.w.write_all(&p.time.to_be_bytes())?;
                o.w.write_all(b"\n")?;
            }
        }
        o.line(&format!("POINTS {n} float"))?;
        o.floats(p.positions.iter().flat_map(|x| x.iter().copied()), 3)?;
        o.line(&format!("CELLS {ncells} {}", 2 * n + 3 * p.lines.len()))?;
        // One block (a binary block ends with a newline): the vertices, then the lines.
        o.ints(
            (0..n as i32)
                .flat_map(|i| [1, i])
                .chain(p.lines.iter().flat_map(|l| [2, l.0 as i32, l.1 as i32])),
            9,
        )?;
        o.line(&format!("CELL_TYPES {ncells}"))?;
        // VTK_VERTEX = 1, VTK_LINE = 3.
        o.ints((0..n).map(|_| 1).chain(p.lines.iter().map(|_| 3)), 9)?;
        o.line(&format!("CELL_DATA {ncells}"))?;
        o.line("SCALARS cell_kind int 1")?;
        o.line("LOOKUP_TABLE default")?;
        o.ints((0..n).map(|_| 0).chain(p.lines.iter().map(|l| l.2)), 9)?;
        o.line(&format!("POINT_DATA {n}"))?;
        o.line("VECTORS displacement float")?;
        o.floats(p.displacement.iter().flat_map(|x| x.iter().copied()), 3)?;
        o.line("VECTORS velocity float")?;
        o.floats(p.velocity.iter().flat_map(|x| x.iter().copied()), 3)?;
        for (field, names, tensor) in [
            (
                p.strain,
                ["eps_xx", "eps_yy", "eps_zz", "eps_yz", "eps_xz", "eps_xy"],
                "strain",
            ),
            (
                p.stress,
                ["sig_xx", "sig_yy", "sig_zz", "sig_yz", "sig_xz", "sig_xy"],
                "stress",
            ),
        ] {
            o.line(&format!("TENSORS {tensor} float"))?;
            o.floats(field.iter().flat_map(full), 3)?;
            for (k, name) in names.iter().enumerate() {
                o.line(&format!("SCALARS {name} float 1"))?;
                o.line("LOOKUP_TABLE default")?;
                o.floats(field.iter().map(|e| e[k]), 9)?;
            }
        }
        o.line("SCALARS damage float 1")?;
        o.line("LOOKUP_TABLE default")?;
        o.floats(p.damage.iter().copied(), 9)?;
        Ok(())
    };
    body(&mut o).map_err(|e| Error::invalid(format!("VTK: {e}")))?;
    Ok(o.w)
}

/// What [`read`] found in a legacy VTK file.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Parsed {
    pub version_line: String,
    pub title: String,
    pub binary: bool,
    pub dataset: String,
    /// Field data arrays (name -> values).
    pub field: BTreeMap<String, Vec<f64>>,
    pub points: Vec<[f64; 3]>,
    /// Vertex cells (POLYDATA VERTICES, or CELLS of type 1).
    pub vertices: usize,
    /// Line cells (CELLS of type 3): their two points.
    pub lines: Vec<[usize; 2]>,
    /// Point data arrays: name -> (components per point, values).
    pub point_data: BTreeMap<String, (usize, Vec<f64>)>,
    /// Cell data arrays: name -> (components per cell, values).
    pub cell_data: BTreeMap<String, (usize, Vec<f64>)>,
}

struct Cursor<'a> {
    b: &'a [u8],
    i: usize,
}

impl<'a> Cursor<'a> {
    fn line(&mut self) -> Option<&'a str> {
        if self.i >= self.b.len() {
            return None;
        }
        let s = self.i;
        while self.i < self.b.len() && self.b[self.i] != b'\n' {
            self.i += 1;
        }
        let l = &self.b[s..self.i];
        self.i = (self.i + 1).min(self.b.len());
        std::str::from_utf8(l)
            .ok()
            .map(|l| l.trim_end_matches('\r'))
    }
    /// The next non-empty line.
    fn keyword_line(&mut self) -> Option<&'a str> {
        loop {
            let l = self.line()?;
            if !l.trim().is_empty() {
                return Some(l);
            }
        }
    }
    fn token(&mut self) -> Option<&'a str> {
        while self.i < self.b.len() && self.b[self.i].is_ascii_whitespace() {
            self.i += 1;
        }
        let s = self.i;
        while self.i < self.b.len() && !self.b[self.i].is_ascii_whitespace() {
            self.i += 1;
        }
        if s == self.i {
            None
        } else {
            std::str::from_utf8(&self.b[s..self.i]).ok()
        }
    }
    /// `n` values of type `ty` (float, double, int).
    fn values(
        &mut self,
        n: usize,
        ty: &str,
        binary: bool,
    ) -> std::result::Result<Vec<f64>, String> {
        let mut v = Vec::with_capacity(n);
        if binary {
            let size = match ty {
                "float" | "int" => 4,
                "double" => 8,
                _ => return Err(format!("unsupported type `{ty}`")),
            };
            if self.i + n * size > self.b.len() {
                return Err(format!(
                    "binary block of {n} {ty} runs past the end of the file"
                ));
            }
            for k in 0..n {
                let c = &self.b[self.i + k * size..self.i + (k + 1) * size];
                v.push(match ty {
                    "float" => f32::from_be_bytes(c.try_into().unwrap()) as f64,
                    "int" => i32::from_be_bytes(c.try_into().unwrap()) as f64,
                    _ => f64::from_be_bytes(c.try_into().unwrap()),
                });
            }
            self.i += n * size;
            // The newline that ends the block.
            if self.i < self.b.len() && self.b[self.i] == b'\n' {
                self.i += 1;
            }
        } else {
            for _ in 0..n {
                let t = self
                    .token()
                    .ok_or_else(|| format!("expected {n} values, file ended"))?;
                v.push(
                    t.parse::<f64>()
                        .map_err(|_| format!("`{t}` is not a number"))?,
                );
            }
            // Rest of the last line.
            self.line();
        }
        Ok(v)
    }
}

/// Read the subset of legacy VTK that [`write_particles`] writes (POLYDATA or UNSTRUCTURED_GRID
/// points, VERTICES, CELLS of vertices and lines, FIELD, and SCALARS/VECTORS/TENSORS point and
/// cell data), checking every array's length.
pub fn read(bytes: &[u8]) -> std::result::Result<Parsed, String> {
    let mut c = Cursor { b: bytes, i: 0 };
    let mut p = Parsed {
        version_line: c.line().ok_or("empty file")?.to_string(),
        ..Default::default()
    };
    if !p.version_line.starts_with("# vtk DataFile Version") {
        return Err(format!("not a legacy VTK file: `{}`", p.version_line));
    }
    p.title = c.line().ok_or("no title line")?.to_string();
    p.binary = match c.line().map(|l| l.trim()) {
        Some("ASCII") => false,
        Some("BINARY") => true,
        other => return Err(format!("expected ASCII or BINARY, got {other:?}")),
    };
    let ds = c.keyword_line().ok_or("no DATASET line")?;
    p.dataset = ds
        .strip_prefix("DATASET ")
        .ok_or_else(|| format!("expected DATASET, got `{ds}`"))?
        .trim()
        .to_string();
    let mut npoint_data: Option<usize> = None;
    let (mut ncell_data, mut on_cells, mut cells) = (None::<usize>, false, Vec::new());
    while let Some(l) = c.keyword_line() {
        let w: Vec<&str> = l.split_whitespace().collect();
        let num = |k: usize| -> std::result::Result<usize, String> {
            w.get(k)
                .and_then(|s| s.parse::<usize>().ok())
                .ok_or_else(|| format!("bad line `{l}`"))
        };
        match w[0] {
            "FIELD" => {
                for _ in 0..num(2)? {
                    let h = c.keyword_line().ok_or("FIELD: array header missing")?;
                    let hw: Vec<&str> = h.split_whitespace().collect();
                    if hw.len() != 4 {
                        return Err(format!("bad FIELD array header `{h}`"));
                    }
                    let (nc, nt) = (
                        hw[1].parse::<usize>().map_err(|e| e.to_string())?,
                        hw[2].parse::<usize>().map_err(|e| e.to_string())?,
                    );
                    let v = c.values(nc * nt, hw[3], p.binary)?;
                    p.field.insert(hw[0].to_string(), v);
                }
            }
            "POINTS" => {
                let n = num(1)?;
                let v = c.values(3 * n, w.get(2).copied().unwrap_or("float"), p.binary)?;
                p.points = v.chunks(3).map(|x| [x[0], x[1], x[2]]).collect();
            }
            "VERTICES" | "CELLS" => {
                let (n, size) = (num(1)?, num(2)?);
                let v = c.values(size, "int", p.binary)?;
                if w[0] == "VERTICES" {
                    p.vertices = n;
                } else {
                    cells = v;
                }
            }
            "CELL_TYPES" => {
                let types = c.values(num(1)?, "int", p.binary)?;
                let mut at = 0;
                for t in types {
                    let k = *cells.get(at).ok_or("CELLS shorter than CELL_TYPES")? as usize;
                    let ids = cells.get(at + 1..at + 1 + k).ok_or("CELLS truncated")?;
                    match (t as i32, k) {
                        (1, 1) => p.vertices += 1,
                        (3, 2) => p.lines.push([ids[0] as usize, ids[1] as usize]),
                        _ => return Err(format!("unsupported cell type {t} of {k} points")),
                    }
                    at += 1 + k;
                }
            }
            "POINT_DATA" => {
                npoint_data = Some(num(1)?);
                on_cells = false;
            }
            "CELL_DATA" => {
                ncell_data = Some(num(1)?);
                on_cells = true;
            }
            "SCALARS" | "VECTORS" | "TENSORS" => {
                let n = if on_cells { ncell_data } else { npoint_data }
                    .ok_or_else(|| format!("`{l}` before POINT_DATA or CELL_DATA"))?;
                let name = w
                    .get(1)
                    .ok_or_else(|| format!("bad line `{l}`"))?
                    .to_string();
                let ty = w.get(2).copied().unwrap_or("float");
                let comps = match w[0] {
                    "SCALARS" => {
                        let k = w.get(3).and_then(|s| s.parse::<usize>().ok()).unwrap_or(1);
                        let lt = c.keyword_line().ok_or("LOOKUP_TABLE missing")?;
                        if !lt.starts_with("LOOKUP_TABLE") {
                            return Err(format!("expected LOOKUP_TABLE, got `{lt}`"));
                        }
                        k
                    }
                    "VECTORS" => 3,
                    _ => 9,
                };
                let v = c.values(n * comps, ty, p.binary)?;
                if on_cells {
                    p.cell_data.insert(name, (comps, v));
                } else {
                    p.point_data.insert(name, (comps, v));
                }
            }
            other => return Err(format!("unsupported keyword `{other}`")),
        }
    }
    if let Some(n) = npoint_data {
        if n != p.points.len() {
            return Err(format!("POINT_DATA {n} but {} points", p.points.len()));
        }
    }
    Ok(p)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(fmt: Format) -> Parsed {
        let pos = [[0.0, 0.0, 0.0], [1e-4, 0.0, 0.0], [0.0, 1e-4, 0.0]];
        let u = [[1e-6, 2e-6, 0.0], [0.0, 0.0, 0.0], [-1e-6, 0.5e-6, 0.0]];
        let v = [[1.0, 0.0, 0.0], [0.0, -2.0, 0.0], [0.0, 0.0, 3.0]];
        let e = [[1e-3, 2e-3, 0.0, 0.0, 0.0, 5e-4]; 3];
        let d = [0.0, 0.25, 1.0];
        let sig = [[1e6, -2e6, 0.0, 3e5, 0.0, 0.0]; 3];
        let p = Particles {
            time: 5e-6,
            positions: &pos,
            displacement: &u,
            velocity: &v,
            strain: &e,
            stress: &sig,
            damage: &d,
            lines: &[(0, 2, 1)],
        };
        let dir = std::env::temp_dir().join(format!("dlsm_vtk_{}_{:?}", std::process::id(), fmt));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("t.vtk");
        write_particles(&path, "test", &p, fmt).unwrap();
        let parsed = read(&std::fs::read(&path).unwrap()).unwrap();
        std::fs::remove_dir_all(&dir).ok();
        parsed
    }

    #[test]
    fn round_trip_ascii_and_binary() {
        for fmt in [Format::Ascii, Format::Binary] {
            let p = sample(fmt);
            assert_eq!(p.binary, fmt == Format::Binary);
            assert_eq!(p.dataset, "UNSTRUCTURED_GRID");
            assert_eq!(p.points.len(), 3);
            assert_eq!(p.vertices, 3);
            assert_eq!(p.lines, vec![[0, 2]]);
            assert_eq!(p.cell_data["cell_kind"].1, vec![0.0, 0.0, 0.0, 1.0]);
            assert_eq!(p.point_data["stress"].1[5], 3e5, "yz lands at (1, 2)");
            assert_eq!(p.point_data["sig_yy"].1[1], -2e6);
            assert!((p.field["TIME"][0] - 5e-6).abs() < 1e-18);
            assert_eq!(p.point_data["displacement"].1.len(), 9);
            assert_eq!(p.point_data["strain"].1.len(), 27);
            assert!(
                (p.point_data["strain"].1[1] - 5e-4).abs() < 1e-9,
                "xy lands at (0, 1)"
            );
            assert!((p.point_data["eps_yy"].1[2] - 2e-3).abs() < 1e-9);
            assert_eq!(p.point_data["damage"].1, vec![0.0, 0.25, 1.0]);
            assert!((p.points[1][0] - 1e-4).abs() < 1e-10);
        }
    }
}
