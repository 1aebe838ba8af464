//! VTK XML unstructured grid (`.vtu`) snapshots through vtkio.
//!
//! A `.vtu` of quads is the one VTK XML form that both pyvista and meshio read (meshio reads no
//! `.vtr`; it rejects VTK_PIXEL cells), so the grid is written as `(nx+1)(ny+1)` points and
//! `nx ny` VTK_QUAD cells (type 9), counter-clockwise, cell data at the cell centres, base64
//! binary in double or single precision ([`VtkOptions`]). vtkio's zlib path writes value by
//! value through the compressor and cost 20 % of a 7,680-cell collapse run (measured with perf),
//! so compression is an option, off by default.

use crate::error::{Error, Result};
use crate::grid::Grid;
use std::path::Path;
use vtkio::model::{
    Attribute, Attributes, ByteOrder, CellType, Cells, DataArray, DataSet, ElementType,
    UnstructuredGridPiece, Version, VertexNumbers, Vtk,
};
use vtkio::xml::Compressor;

/// Encoding of the snapshots.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct VtkOptions {
    /// zlib compression (smaller files, slower to write)
    pub compress: bool,
    /// write cell data in single precision
    pub single_precision: bool,
}

impl Default for VtkOptions {
    fn default() -> Self {
        Self {
            compress: false,
            single_precision: false,
        }
    }
}

/// One cell-data array: `ncomp` components per cell, cell-major.
pub struct CellArray<'a> {
    pub name: &'a str,
    pub ncomp: u32,
    pub values: Vec<f64>,
}

impl<'a> CellArray<'a> {
    pub fn scalar(name: &'a str, values: &[f64]) -> Self {
        Self {
            name,
            ncomp: 1,
            values: values.to_vec(),
        }
    }
    /// A 3-component vector from two components (z = 0), as VTK tools expect.
    pub fn vector2(name: &'a str, x: &[f64], y: &[f64]) -> Self {
        let mut v = Vec::with_capacity(3 * x.len());
        for k in 0..x.len() {
            v.extend_from_slice(&[x[k], y[k], 0.0]);
        }
        Self {
            name,
            ncomp: 3,
            values: v,
        }
    }
}

/// Encode a snapshot as `.vtu` bytes.
pub fn vtu_bytes(
    grid: &Grid,
    arrays: &[CellArray<'_>],
    title: &str,
    opts: VtkOptions,
) -> Result<Vec<u8>> {
    let (nx, ny) = (grid.nx(), grid.ny());
    let npx = nx + 1;
    let mut points = Vec::with_capacity(3 * npx * (ny + 1));
    for j in 0..=ny {
        for i in 0..=nx {
            points.extend_from_slice(&[grid.x.node(i), grid.y.node(j), 0.0]);
        }
    }
    let mut connectivity = Vec::with_capacity(4 * nx * ny);
    let mut offsets = Vec::with_capacity(nx * ny);
    for j in 0..ny {
        for i in 0..nx {
            let p = (j * npx + i) as u64;
            let q = ((j + 1) * npx + i) as u64;
            connectivity.extend_from_slice(&[p, p + 1, q + 1, q]);
            offsets.push(connectivity.len() as u64);
        }
    }
    let cell_attrs = arrays
        .iter()
        .map(|a| {
            assert_eq!(
                a.values.len(),
                a.ncomp as usize * nx * ny,
                "array {}",
                a.name
            );
            let elem = if a.ncomp == 3 {
                ElementType::Vectors
            } else {
                ElementType::Scalars {
                    num_comp: a.ncomp,
                    lookup_table: None,
                }
            };
            let data = if opts.single_precision {
                a.values
                    .iter()
                    .map(|&v| v as f32)
                    .collect::<Vec<f32>>()
                    .into()
            } else {
                a.values.clone().into()
            };
            Attribute::DataArray(DataArray {
                name: a.name.to_string(),
                elem,
                data,
            })
        })
        .collect();
    let vtk = Vtk {
        version: Version::new_xml(1, 0),
        byte_order: ByteOrder::LittleEndian,
        title: title.to_string(),
        file_path: None,
        data: DataSet::inline(UnstructuredGridPiece {
            points: points.into(),
            cells: Cells {
                cell_verts: VertexNumbers::XML {
                    connectivity,
                    offsets,
                },
                types: vec![CellType::Quad; nx * ny],
            },
            data: Attributes {
                point: Vec::new(),
                cell: cell_attrs,
            },
        }),
    };
    let xml = vtk
        .try_into_xml_format(
            if opts.compress {
                Compressor::ZLib
            } else {
                Compressor::None
            },
            if opts.compress { 1 } else { 0 },
        )
        .map_err(|e| Error::Other(format!("vtk encoding: {e}")))?;
    let mut out = Vec::new();
    xml.write(&mut out)
        .map_err(|e| Error::Other(format!("vtk encoding: {e}")))?;
    Ok(out)
}

/// Write a snapshot atomically.
pub fn write_vtu(
    path: &Path,
    grid: &Grid,
    arrays: &[CellArray<'_>],
    title: &str,
    opts: VtkOptions,
) -> Result<()> {
    let bytes = vtu_bytes(grid, arrays, title, opts)?;
    super::atomic_write(path, &bytes)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn vtu_reads_back_through_vtkio() {
        let g = Grid::uniform(2.0, 1.0, 3, 2, false).unwrap();
        let phi: Vec<f64> = (0..6).map(|k| k as f64 / 10.0).collect();
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("s.vtu");
        for compress in [false, true] {
            let opts = VtkOptions {
                compress,
                single_precision: false,
            };
            write_vtu(
                &p,
                &g,
                &[
                    CellArray::scalar("phi", &phi),
                    CellArray::vector2("velocity", &phi, &phi),
                ],
                "t",
                opts,
            )
            .unwrap();
            let vtk = Vtk::import(&p).unwrap();
            let DataSet::UnstructuredGrid { pieces, .. } = vtk.data else {
                panic!("not a vtu")
            };
            let piece = pieces[0].load_piece_data(None).unwrap();
            assert_eq!(piece.cells.types.len(), 6);
            let Attribute::DataArray(a) = &piece.data.cell[0] else {
                panic!()
            };
            let back: Vec<f64> = a.data.clone().cast_into().unwrap();
            assert_eq!(back, phi);
        }
    }
}
