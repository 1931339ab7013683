//! ESRI ASCII grids (`.asc`, the raster format GDAL and QGIS read and write): a header of
//! `ncols`, `nrows`, `xllcorner`|`xllcenter`, `yllcorner`|`yllcenter`, `cellsize` (or `dx`
//! and `dy`) and an optional `NODATA_value`, then `nrows` rows of `ncols` values, the
//! northernmost row first. Keys are case-insensitive; values may wrap across lines.
//!
//! Values sit at cell centres; [`Grid::sample`] interpolates bilinearly between them.

use std::path::Path;

/// Why a grid file was refused: the line and what is wrong.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GridError {
    #[error("{path}: {message}")]
    Io { path: String, message: String },
    #[error("{path}: line {line}: {message}")]
    Format {
        path: String,
        line: usize,
        message: String,
    },
}

/// A regular grid of values at cell centres.
#[derive(Debug, Clone, PartialEq)]
pub struct Grid {
    pub ncols: usize,
    pub nrows: usize,
    /// Centre of the south-west cell.
    pub x0: f64,
    pub y0: f64,
    pub dx: f64,
    pub dy: f64,
    /// Row-major from the south row (`values[row * ncols + col]`, row 0 southernmost);
    /// `None` where the file holds its NODATA value.
    pub values: Vec<Option<f64>>,
}

impl Grid {
    pub fn read(path: &Path) -> Result<Grid, GridError> {
        let text = std::fs::read_to_string(path).map_err(|e| GridError::Io {
            path: path.display().to_string(),
            message: e.to_string(),
        })?;
        Grid::parse(&text, &path.display().to_string())
    }

    /// Parse the text of a grid file; `path` names it in errors.
    pub fn parse(text: &str, path: &str) -> Result<Grid, GridError> {
        let fail = |line: usize, message: String| GridError::Format {
            path: path.to_string(),
            line,
            message,
        };
        let mut header: Vec<(String, f64, usize)> = Vec::new();
        let mut lines = text.lines().enumerate().peekable();
        while let Some((i, l)) = lines.peek().copied() {
            let mut words = l.split_whitespace();
            let Some(key) = words.next() else {
                lines.next();
                continue;
            };
            if !key.chars().next().is_some_and(char::is_alphabetic) {
                break;
            }
            let key = key.to_ascii_lowercase();
            let value = words
                .next()
                .ok_or_else(|| fail(i + 1, format!("header `{key}` has no value")))?;
            let value: f64 = value
                .parse()
                .map_err(|_| fail(i + 1, format!("header `{key}`: {value:?} is not a number")))?;
            if !value.is_finite() {
                return Err(fail(i + 1, format!("header `{key}` is not finite")));
            }
            if words.next().is_some() {
                return Err(fail(i + 1, format!("header `{key}`: one value expected")));
            }
            if header.iter().any(|h| h.0 == key) {
                return Err(fail(i + 1, format!("header `{key}` given twice")));
            }
            header.push((key, value, i + 1));
            lines.next();
        }
        let get = |k: &str| header.iter().find(|h| h.0 == k).map(|h| (h.1, h.2));
        let known = [
            "ncols",
            "nrows",
            "xllcorner",
            "xllcenter",
            "yllcorner",
            "yllcenter",
            "cellsize",
            "dx",
            "dy",
            "nodata_value",
        ];
        if let Some(h) = header.iter().find(|h| !known.contains(&h.0.as_str())) {
            return Err(fail(h.2, format!("unknown header `{}`", h.0)));
        }
        let count = |k: &str| -> Result<usize, GridError> {
            let (v, line) = get(k).ok_or_else(|| fail(1, format!("no `{k}` in the header")))?;
            if v >= 1.0 && v.fract() == 0.0 && v <= 1e7 {
                Ok(v as usize)
            } else {
                Err(fail(
                    line,
                    format!("`{k}` must be a whole number ≥ 1, got {v}"),
                ))
            }
        };
        let ncols = count("ncols")?;
        let nrows = count("nrows")?;
        let (dx, dy) = match (get("cellsize"), get("dx"), get("dy")) {
            (Some((c, l)), None, None) => ((c, l), (c, l)),
            (None, Some(x), Some(y)) => (x, y),
            _ => {
                return Err(fail(
                    1,
                    "the header needs `cellsize`, or both `dx` and `dy`".into(),
                ));
            }
        };
        for (v, line) in [dx, dy] {
            if v <= 0.0 {
                return Err(fail(line, format!("cell size must be positive, got {v}")));
            }
        }
        let (dx, dy) = (dx.0, dy.0);
        let origin = |corner: &str, center: &str, cell: f64| match (get(corner), get(center)) {
            (Some((v, _)), None) => Ok(v + 0.5 * cell),
            (None, Some((v, _))) => Ok(v),
            _ => Err(fail(
                1,
                format!("the header needs exactly one of `{corner}` and `{center}`"),
            )),
        };
        let x0 = origin("xllcorner", "xllcenter", dx)?;
        let y0 = origin("yllcorner", "yllcenter", dy)?;
        let nodata = get("nodata_value").map(|v| v.0);
        let mut rows_from_north: Vec<Option<f64>> = Vec::with_capacity(ncols * nrows);
        let mut last_line = header.last().map_or(0, |h| h.2);
        for (i, l) in lines {
            last_line = i + 1;
            for w in l.split_whitespace() {
                let v: f64 = w
                    .parse()
                    .map_err(|_| fail(i + 1, format!("{w:?} is not a number")))?;
                if !v.is_finite() {
                    return Err(fail(i + 1, format!("{w:?} is not finite")));
                }
                if rows_from_north.len() == ncols * nrows {
                    return Err(fail(
                        i + 1,
                        format!("more than ncols × nrows = {} values", ncols * nrows),
                    ));
                }
                rows_from_north.push(if Some(v) == nodata { None } else { Some(v) });
            }
        }
        if rows_from_north.len() != ncols * nrows {
            return Err(fail(
                last_line,
                format!(
                    "{} values, expected ncols × nrows = {} × {} = {}",
                    rows_from_north.len(),
                    ncols,
                    nrows,
                    ncols * nrows
                ),
            ));
        }
        let mut values = Vec::with_capacity(ncols * nrows);
        for row in (0..nrows).rev() {
            values.extend_from_slice(&rows_from_north[row * ncols..(row + 1) * ncols]);
        }
        Ok(Grid {
            ncols,
            nrows,
            x0,
            y0,
            dx,
            dy,
            values,
        })
    }

    pub fn at(&self, col: usize, row: usize) -> Option<f64> {
        self.values.get(row * self.ncols + col).copied().flatten()
    }

    /// Centre of cell (col, row).
    pub fn center(&self, col: usize, row: usize) -> [f64; 2] {
        [
            self.x0 + col as f64 * self.dx,
            self.y0 + row as f64 * self.dy,
        ]
    }

    /// The extent of the cells: [x_min, y_min, x_max, y_max].
    pub fn extent(&self) -> [f64; 4] {
        [
            self.x0 - 0.5 * self.dx,
            self.y0 - 0.5 * self.dy,
            self.x0 + (self.ncols as f64 - 0.5) * self.dx,
            self.y0 + (self.nrows as f64 - 0.5) * self.dy,
        ]
    }

    /// Bilinear interpolation between the four cell centres around (x, y); within half a
    /// cell of the edge the edge cells' values extend outwards. `None` outside the grid's
    /// cells or where a needed value is NODATA.
    pub fn sample(&self, x: f64, y: f64) -> Option<f64> {
        let e = self.extent();
        if !(x >= e[0] && x <= e[2] && y >= e[1] && y <= e[3]) {
            return None;
        }
        let fx = ((x - self.x0) / self.dx).clamp(0.0, (self.ncols - 1) as f64);
        let fy = ((y - self.y0) / self.dy).clamp(0.0, (self.nrows - 1) as f64);
        let (c0, r0) = (fx.floor() as usize, fy.floor() as usize);
        let (c1, r1) = ((c0 + 1).min(self.ncols - 1), (r0 + 1).min(self.nrows - 1));
        let (tx, ty) = (fx - c0 as f64, fy - r0 as f64);
        let v00 = self.at(c0, r0)?;
        let v10 = self.at(c1, r0)?;
        let v01 = self.at(c0, r1)?;
        let v11 = self.at(c1, r1)?;
        let south = v00 + (v10 - v00) * tx;
        let north = v01 + (v11 - v01) * tx;
        Some(south + (north - south) * ty)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const SMALL: &str = "ncols 3\nnrows 2\nxllcorner 100\nyllcorner 200\ncellsize 10\nNODATA_value -9999\n1 2 3\n4 5 -9999\n";

    #[test]
    fn rows_are_read_from_the_north_and_sampled_between_centres() {
        let g = Grid::parse(SMALL, "small.asc").unwrap();
        assert_eq!((g.ncols, g.nrows), (3, 2));
        // The first row in the file is the northern one: row 1 here.
        assert_eq!(g.at(0, 1), Some(1.0));
        assert_eq!(g.at(0, 0), Some(4.0));
        assert_eq!(g.at(2, 0), None);
        assert_eq!(g.center(0, 0), [105.0, 205.0]);
        // Half way between the two western centres: (4 + 1) / 2.
        assert_eq!(g.sample(105.0, 210.0), Some(2.5));
        // Between (1, 0) = 5, (0, 0) = 4, (1, 1) = 2, (0, 1) = 1 at a quarter each way.
        let v = g.sample(107.5, 207.5).unwrap();
        let want = 0.75 * (0.75 * 4.0 + 0.25 * 5.0) + 0.25 * (0.75 * 1.0 + 0.25 * 2.0);
        assert!((v - want).abs() < 1e-12);
        // NODATA in the way, and outside the cells.
        assert_eq!(g.sample(124.0, 205.0), None);
        assert_eq!(g.sample(99.0, 205.0), None);
        assert_eq!(g.extent(), [100.0, 200.0, 130.0, 220.0]);
    }

    #[test]
    fn centres_dx_dy_and_case_are_accepted() {
        let g = Grid::parse(
            "NCOLS 2\nNROWS 2\nXLLCENTER 0\nYLLCENTER 0\nDX 2\nDY 4\n1 2\n3 4\n",
            "g",
        )
        .unwrap();
        assert_eq!((g.x0, g.y0, g.dx, g.dy), (0.0, 0.0, 2.0, 4.0));
        assert_eq!(g.sample(1.0, 2.0), Some(2.5));
    }

    #[test]
    fn malformed_grids_name_the_line() {
        for (text, says, line) in [
            (
                "ncols 3\nnrows 2\nxllcorner 0\nyllcorner 0\ncellsize 10\n1 2 3\n4 5\n",
                "5 values",
                7,
            ),
            (
                "ncols 3\nnrows 2\nxllcorner 0\nyllcorner 0\ncellsize 10\n1 2 3\n4 x 6\n",
                "\"x\" is not a number",
                7,
            ),
            (
                "ncols 3\nnrows 2\nxllcorner 0\nyllcorner 0\ncellsize -1\n1 2 3\n4 5 6\n",
                "positive",
                5,
            ),
            (
                "ncols 3\nnrows 2.5\nxllcorner 0\nyllcorner 0\ncellsize 1\n1\n",
                "whole number",
                2,
            ),
            (
                "ncols 3\nxllcorner 0\nyllcorner 0\ncellsize 1\n1 2 3\n",
                "no `nrows`",
                1,
            ),
            (
                "ncols 1\nnrows 1\nxllcorner 0\nyllcorner 0\ncellsize 1\nfoo 3\n1\n",
                "unknown header",
                6,
            ),
            (
                "ncols 1\nnrows 1\nxllcorner 0\nxllcenter 0\nyllcorner 0\ncellsize 1\n1\n",
                "exactly one",
                1,
            ),
            (
                "ncols 1\nnrows 1\nxllcorner 0\nyllcorner 0\ncellsize 1\n1 2\n",
                "more than",
                6,
            ),
        ] {
            let e = Grid::parse(text, "bad.asc").unwrap_err().to_string();
            assert!(
                e.contains(says) && e.contains(&format!("line {line}")),
                "{e}"
            );
            assert!(e.starts_with("bad.asc: "), "{e}");
        }
    }
}
