//! Header classification and the layout built from it: what each field of a data row means.

use std::path::Path;

use super::cells::{Cell, looks_numeric, split_cells, split_unit, unit_row_unit};
use super::{ExtraKind, TimeUnit, Unit};
use crate::error::IngestError;

// ------------------------------------------------------------------------------------------
// Header classification
// ------------------------------------------------------------------------------------------

/// Coordinate axis.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Axis {
    X,
    Y,
}

impl Axis {
    fn letter(self) -> char {
        match self {
            Axis::X => 'X',
            Axis::Y => 'Y',
        }
    }
}

/// What a header cell denotes.
#[derive(Debug, Clone, PartialEq)]
pub(super) enum ColumnKind {
    Empty,
    Time {
        unit: Option<String>,
    },
    Frame,
    Coord {
        name: String,
        axis: Axis,
        unit: Option<String>,
    },
    Extra {
        name: String,
        point: Option<String>,
        kind: ExtraKind,
        unit: Option<String>,
    },
}

impl ColumnKind {
    fn is_recognized(&self) -> bool {
        matches!(
            self,
            ColumnKind::Time { .. } | ColumnKind::Frame | ColumnKind::Coord { .. }
        )
    }
}

const NAME_SEPARATORS: [char; 4] = [' ', '_', '.', '-'];

/// What a header cell denotes: time, frame, a coordinate or an extra column.
pub(super) fn classify_header(text: &str) -> ColumnKind {
    let (base, unit) = split_unit(text);
    if base.is_empty() && unit.is_none() {
        return ColumnKind::Empty;
    }
    let unit_owned = unit.map(str::to_owned);
    let lower = base.to_lowercase();
    if matches!(lower.as_str(), "time" | "t" | "zeit") {
        return ColumnKind::Time { unit: unit_owned };
    }
    let frame_norm: String = lower.chars().filter(|c| !matches!(c, ' ' | '.')).collect();
    if matches!(
        frame_norm.as_str(),
        "frame"
            | "frame#"
            | "frameno"
            | "framenr"
            | "framenumber"
            | "bild"
            | "bild#"
            | "bildnr"
            | "bildnummer"
    ) {
        return ColumnKind::Frame;
    }
    let velocity_unit = unit.is_some_and(|u| u.contains('/'));
    let mut rev = base.chars().rev();
    if let (Some(last), Some(before)) = (rev.next(), rev.next()) {
        let axis = match last {
            'X' | 'x' => Some(Axis::X),
            'Y' | 'y' => Some(Axis::Y),
            _ => None,
        };
        if let Some(axis) = axis
            && NAME_SEPARATORS.contains(&before)
            && !velocity_unit
        {
            // Both are ASCII, so the cut is on a character boundary.
            let name = base.get(..base.len() - 2).unwrap_or("").trim();
            if !name.is_empty() {
                return ColumnKind::Coord {
                    name: name.to_owned(),
                    axis,
                    unit: unit_owned,
                };
            }
        }
    }
    let (point, token) = match base.rfind(NAME_SEPARATORS) {
        Some(at) => (
            base.get(..at).unwrap_or("").trim(),
            base.get(at + 1..).unwrap_or(""),
        ),
        None => ("", base),
    };
    let kind = match token.to_lowercase().as_str() {
        "v" | "vx" | "vy" | "vabs" => ExtraKind::Velocity,
        "a" | "ax" | "ay" | "aabs" => ExtraKind::Acceleration,
        _ => ExtraKind::Other,
    };
    let point = (kind != ExtraKind::Other && !point.is_empty()).then(|| point.to_owned());
    ColumnKind::Extra {
        name: base.to_owned(),
        point,
        kind,
        unit: unit_owned,
    }
}

/// Scores a line as header candidate: `Some(recognized columns)` if it qualifies.
pub(super) fn header_score(line: &str, sep: u8, trim_tab: bool) -> Option<usize> {
    let cells = split_cells(line, sep, trim_tab);
    let non_empty = cells.iter().filter(|c| !c.text.is_empty()).count();
    if non_empty < 2 || cells.iter().any(|c| looks_numeric(&c.text)) {
        return None;
    }
    let recognized = cells
        .iter()
        .filter(|c| classify_header(&c.text).is_recognized())
        .count();
    (recognized > 0).then_some(recognized)
}

// ------------------------------------------------------------------------------------------
// Layout: what each field of a data row means
// ------------------------------------------------------------------------------------------

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Role {
    Ignore,
    Time,
    Frame,
    Value,
}

#[derive(Debug)]
pub(super) struct PointLayout {
    pub(super) name: String,
    pub(super) x: Option<usize>,
    pub(super) y: Option<usize>,
    pub(super) unit: Option<Unit>,
    /// The resolved unit of the X and of the Y column with its source, for conflict
    /// reports.
    axis_units: [Option<(Unit, UnitText)>; 2],
}

#[derive(Debug)]
pub(super) struct ExtraLayout {
    pub(super) field: usize,
    pub(super) name: String,
    pub(super) point: Option<String>,
    pub(super) kind: ExtraKind,
    pub(super) unit: Option<String>,
}

#[derive(Debug)]
pub(super) struct Layout {
    pub(super) roles: Vec<Role>,
    pub(super) headers: Vec<String>,
    pub(super) time: Option<(usize, TimeUnit)>,
    pub(super) frame: Option<usize>,
    pub(super) points: Vec<PointLayout>,
    pub(super) extras: Vec<ExtraLayout>,
}

impl Layout {
    /// Gives field `i` its role.
    fn set_role(&mut self, i: usize, role: Role) {
        if let Some(r) = self.roles.get_mut(i) {
            *r = role;
        }
    }
}

/// A unit as written, with its position (for error messages).
#[derive(Debug, Clone)]
pub(super) struct UnitText {
    pub(super) text: String,
    pub(super) line: usize,
    pub(super) column: usize,
}

/// What the layout is built from: the header's cells, the unit row's, the `Unit:` line's unit.
pub(super) struct HeaderContext<'a> {
    pub(super) path: &'a Path,
    pub(super) header_line: usize,
    pub(super) cells: &'a [Cell],
    pub(super) unit_row: Option<(usize, &'a [Cell])>,
    pub(super) meta_unit: Option<(Unit, UnitText)>,
}

impl HeaderContext<'_> {
    /// The unit of field `i` from the header bracket and/or the unit row.
    fn unit_text(
        &self,
        i: usize,
        header_unit: Option<&str>,
    ) -> (Option<UnitText>, Option<UnitText>) {
        let column = self.cells.get(i).map_or(1, |c| c.column);
        let from_header = header_unit.map(|u| UnitText {
            text: u.to_owned(),
            line: self.header_line,
            column,
        });
        let from_row = self.unit_row.and_then(|(line, cells)| {
            let cell = cells.get(i)?;
            unit_row_unit(&cell.text).map(|u| UnitText {
                text: u.to_owned(),
                line,
                column: cell.column,
            })
        });
        (from_header, from_row)
    }

    /// The header text of field `i` (empty past the last cell).
    fn header_text(&self, i: usize) -> String {
        self.cells
            .get(i)
            .map(|c| c.text.clone())
            .unwrap_or_default()
    }

    /// The unit the `sources` (header bracket, unit row) give, parsed by `parse`; an
    /// unknown unit or two different ones are errors.
    fn resolve<U: Copy + PartialEq>(
        &self,
        what: &str,
        sources: (Option<UnitText>, Option<UnitText>),
        parse: fn(&str) -> Option<U>,
        supported: &'static str,
    ) -> Result<Option<(U, UnitText)>, IngestError> {
        let mut found: Option<(U, UnitText)> = None;
        for src in [sources.0, sources.1].into_iter().flatten() {
            let unit = parse(&src.text).ok_or_else(|| IngestError::UnknownUnit {
                path: self.path.to_path_buf(),
                line: src.line,
                column: src.column,
                unit: src.text.clone(),
                what: what.to_owned(),
                supported,
            })?;
            match &found {
                Some((first, first_text)) if *first != unit => {
                    return Err(IngestError::UnitConflict {
                        path: self.path.to_path_buf(),
                        line: src.line,
                        column: src.column,
                        what: what.to_owned(),
                        first: first_text.text.clone(),
                        second: src.text,
                    });
                }
                Some(_) => {}
                None => found = Some((unit, src)),
            }
        }
        Ok(found)
    }

    /// The error for field `i`, a second `what` column after field `first`.
    fn duplicate(&self, i: usize, first: usize, what: String) -> IngestError {
        IngestError::DuplicateColumn {
            path: self.path.to_path_buf(),
            line: self.header_line,
            column: self.cells.get(i).map_or(1, |c| c.column),
            field: i + 1,
            first_field: first + 1,
            header: self.header_text(i),
            what,
        }
    }

    /// The layout of the data rows: each header cell classified and recorded by its kind
    /// (the unit of each column resolved from its bracket, the unit row and the `Unit:`
    /// line), then every point checked for its X/Y pair.
    pub(super) fn build(&self, warnings: &mut Vec<String>) -> Result<Layout, IngestError> {
        let n = self.cells.len();
        let mut layout = Layout {
            roles: vec![Role::Ignore; n],
            headers: self.cells.iter().map(|c| c.text.clone()).collect(),
            time: None,
            frame: None,
            points: Vec::new(),
            extras: Vec::new(),
        };
        for (i, cell) in self.cells.iter().enumerate() {
            match classify_header(&cell.text) {
                ColumnKind::Empty => {
                    warnings.push(format!(
                        "line {}, field {}: the column has no name; its cells are ignored",
                        self.header_line,
                        i + 1
                    ));
                }
                ColumnKind::Time { unit } => {
                    self.time_column(&mut layout, i, cell, unit.as_deref())?;
                }
                ColumnKind::Frame => self.frame_column(&mut layout, i)?,
                ColumnKind::Coord { name, axis, unit } => {
                    self.coord_column(&mut layout, i, cell, name, axis, unit.as_deref())?;
                }
                ColumnKind::Extra {
                    name,
                    point,
                    kind,
                    unit,
                } => {
                    let unit = self.extra_unit(i, cell, unit.as_deref(), warnings);
                    if kind == ExtraKind::Other {
                        warnings.push(format!(
                            "line {}, field {}: column `{}` is not a time, frame, coordinate, \
                             velocity or acceleration column; it is kept as an extra column",
                            self.header_line,
                            i + 1,
                            cell.text
                        ));
                    }
                    layout.extras.push(ExtraLayout {
                        field: i,
                        name,
                        point,
                        kind,
                        unit,
                    });
                    layout.set_role(i, Role::Value);
                }
            }
        }
        self.pair_points(&mut layout.points)?;
        Ok(layout)
    }

    /// Records field `i` as the time column, in its unit (seconds when none is given); a
    /// second time column is an error.
    fn time_column(
        &self,
        layout: &mut Layout,
        i: usize,
        cell: &Cell,
        unit: Option<&str>,
    ) -> Result<(), IngestError> {
        if let Some((first, _)) = layout.time {
            return Err(self.duplicate(i, first, "time".to_owned()));
        }
        let sources = self.unit_text(i, unit);
        let resolved = self.resolve(
            &format!("the time column `{}`", cell.text),
            sources,
            TimeUnit::parse,
            TimeUnit::SUPPORTED,
        )?;
        let unit = resolved.map_or(TimeUnit::S, |(u, _)| u);
        layout.time = Some((i, unit));
        layout.set_role(i, Role::Time);
        Ok(())
    }

    /// Records field `i` as the frame column; a second frame column is an error.
    fn frame_column(&self, layout: &mut Layout, i: usize) -> Result<(), IngestError> {
        if let Some(first) = layout.frame {
            return Err(self.duplicate(i, first, "frame".to_owned()));
        }
        layout.frame = Some(i);
        layout.set_role(i, Role::Frame);
        Ok(())
    }

    /// Records field `i` as the `axis` column of point `name` (added on its first column),
    /// with its unit (bracket or unit row, else the `Unit:` line); a second column of the
    /// same point and axis is an error.
    fn coord_column(
        &self,
        layout: &mut Layout,
        i: usize,
        cell: &Cell,
        name: String,
        axis: Axis,
        unit: Option<&str>,
    ) -> Result<(), IngestError> {
        let sources = self.unit_text(i, unit);
        let what = format!("column `{}`", cell.text);
        let resolved = self
            .resolve(&what, sources, Unit::parse, Unit::SUPPORTED)?
            .or_else(|| self.meta_unit.clone());
        let idx = match layout.points.iter().position(|p| p.name == name) {
            Some(idx) => idx,
            None => {
                layout.points.push(PointLayout {
                    name: name.clone(),
                    x: None,
                    y: None,
                    unit: None,
                    axis_units: [None, None],
                });
                layout.points.len() - 1
            }
        };
        let Some(point) = layout.points.get_mut(idx) else {
            return Ok(());
        };
        let (slot, unit_slot) = match axis {
            Axis::X => (&mut point.x, &mut point.axis_units[0]),
            Axis::Y => (&mut point.y, &mut point.axis_units[1]),
        };
        if let Some(first) = *slot {
            return Err(self.duplicate(i, first, format!("`{name}` {}", axis.letter())));
        }
        *slot = Some(i);
        *unit_slot = resolved;
        layout.set_role(i, Role::Value);
        Ok(())
    }

    /// The unit text of extra column `i`: the header's bracket, else the unit row's cell
    /// (free form, not parsed); a warning when both are given and differ.
    fn extra_unit(
        &self,
        i: usize,
        cell: &Cell,
        unit: Option<&str>,
        warnings: &mut Vec<String>,
    ) -> Option<String> {
        let (from_header, from_row) = self.unit_text(i, unit);
        if let (Some(h), Some(r)) = (&from_header, &from_row)
            && h.text != r.text
        {
            warnings.push(format!(
                "line {}: column `{}` has unit `{}` in the header and `{}` in \
                     the unit row; the header's unit is kept",
                r.line, cell.text, h.text, r.text
            ));
        }
        from_header.or(from_row).map(|u| u.text)
    }

    /// Checks that every point has both an X and a Y column, in one unit, and gives each
    /// point that unit.
    fn pair_points(&self, points: &mut [PointLayout]) -> Result<(), IngestError> {
        for point in points.iter_mut() {
            let (field, found, missing) = match (point.x, point.y) {
                (Some(_), Some(_)) => {
                    let [x_unit, y_unit] = &point.axis_units;
                    if let (Some((xu, xt)), Some((yu, yt))) = (x_unit, y_unit)
                        && xu != yu
                    {
                        return Err(IngestError::UnitConflict {
                            path: self.path.to_path_buf(),
                            line: yt.line,
                            column: yt.column,
                            what: format!("point `{}` (X and Y)", point.name),
                            first: xt.text.clone(),
                            second: yt.text.clone(),
                        });
                    }
                    point.unit = x_unit.as_ref().or(y_unit.as_ref()).map(|(u, _)| *u);
                    continue;
                }
                (Some(x), None) => (x, 'X', 'Y'),
                (None, Some(y)) => (y, 'Y', 'X'),
                (None, None) => continue,
            };
            return Err(IngestError::UnpairedCoordinate {
                path: self.path.to_path_buf(),
                line: self.header_line,
                column: self.cells.get(field).map_or(1, |c| c.column),
                field: field + 1,
                header: self.header_text(field),
                point: point.name.clone(),
                found,
                missing,
            });
        }
        Ok(())
    }
}
