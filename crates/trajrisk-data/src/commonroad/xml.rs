//! Reading the XML: error positions, child elements, obstacles and their states.

use std::path::Path;

use roxmltree::{Document, Node};

use super::MAX_TIME_STEP;
use crate::error::{DataError, Result};

/// Error context: the file and the parsed document, for positions.
pub(super) struct Ctx<'a, 'input> {
    pub(super) path: &'a Path,
    pub(super) doc: &'a Document<'input>,
}

impl Ctx<'_, '_> {
    pub(super) fn err(&self, node: Node, message: impl Into<String>) -> DataError {
        let pos = self.doc.text_pos_at(node.range().start);
        DataError::Xml {
            path: self.path.to_owned(),
            line: u64::from(pos.row),
            column: u64::from(pos.col),
            element: node.tag_name().name().to_owned(),
            message: message.into(),
        }
    }

    pub(super) fn child<'a, 'i>(&self, node: Node<'a, 'i>, name: &str) -> Result<Node<'a, 'i>> {
        child(node, name).ok_or_else(|| self.err(node, format!("missing `<{name}>`")))
    }

    /// The number in an element's text.
    pub(super) fn number(&self, node: Node) -> Result<f64> {
        let text = node.text().unwrap_or("").trim();
        let v: f64 = text
            .parse()
            .map_err(|_| self.err(node, format!("`{text}` is not a number")))?;
        if !v.is_finite() {
            return Err(self.err(node, format!("`{text}` is not finite")));
        }
        Ok(v)
    }

    /// The `<exact>` value of child `name` of `node`; `None` when the child is absent. Interval
    /// values are refused.
    pub(super) fn exact(&self, node: Node, name: &str) -> Result<Option<f64>> {
        let Some(c) = child(node, name) else {
            return Ok(None);
        };
        if let Some(e) = child(c, "exact") {
            return self.number(e).map(Some);
        }
        if child(c, "intervalStart").is_some() || child(c, "intervalEnd").is_some() {
            return Err(self.err(
                c,
                "interval values are not supported (only `<exact>` values)",
            ));
        }
        Err(self.err(c, "missing `<exact>`"))
    }

    pub(super) fn required_exact(&self, node: Node, name: &str) -> Result<f64> {
        self.exact(node, name)?
            .ok_or_else(|| self.err(node, format!("missing `<{name}>`")))
    }

    pub(super) fn point(&self, node: Node) -> Result<[f64; 2]> {
        Ok([
            self.number(self.child(node, "x")?)?,
            self.number(self.child(node, "y")?)?,
        ])
    }

    pub(super) fn id(&self, node: Node) -> Result<i64> {
        let text = node
            .attribute("id")
            .ok_or_else(|| self.err(node, "missing attribute `id`"))?;
        text.trim()
            .parse()
            .map_err(|_| self.err(node, format!("attribute `id`: `{text}` is not an integer")))
    }
}

pub(super) fn child<'a, 'i>(node: Node<'a, 'i>, name: &str) -> Option<Node<'a, 'i>> {
    node.children()
        .find(|c| c.is_element() && c.tag_name().name() == name)
}

pub(super) fn children<'a, 'i: 'a>(
    node: Node<'a, 'i>,
    name: &'a str,
) -> impl Iterator<Item = Node<'a, 'i>> {
    node.children()
        .filter(move |c| c.is_element() && c.tag_name().name() == name)
}

/// One state as read, in world coordinates.
#[derive(Debug, Clone, Copy)]
pub(super) struct RawState {
    pub(super) step: i64,
    pub(super) xy: [f64; 2],
    pub(super) orientation_rad: f64,
    pub(super) speed_mps: f64,
    pub(super) accel_mps2: Option<f64>,
}

pub(super) fn read_state(
    ctx: &Ctx,
    node: Node,
    old_layout: bool,
    frame_s: f64,
) -> Result<RawState> {
    let pos = ctx.child(node, "position")?;
    let xy = match child(pos, "point") {
        Some(p) => ctx.point(p)?,
        None => {
            let what = pos
                .children()
                .find(Node::is_element)
                .map_or("nothing".to_owned(), |c| {
                    format!("`<{}>`", c.tag_name().name())
                });
            return Err(ctx.err(
                pos,
                format!("holds {what}; only a `<point>` position is supported"),
            ));
        }
    };
    let time = ctx.required_exact(node, "time")?;
    let step_f = if old_layout { time / frame_s } else { time };
    let step = step_f.round();
    if !(0.0..=MAX_TIME_STEP).contains(&step) {
        let time_node = child(node, "time").unwrap_or(node);
        return Err(ctx.err(
            time_node,
            format!("time step {step} is outside 0..={MAX_TIME_STEP} (a scenario of at most {MAX_TIME_STEP} steps)"),
        ));
    }
    if (step_f - step).abs() > 1e-3 {
        let time_node = child(node, "time").unwrap_or(node);
        return Err(ctx.err(
            time_node,
            if old_layout {
                format!("time {time} s is not a whole number of timeStepSize {frame_s} s")
            } else {
                format!("time {time} is not an integer time step")
            },
        ));
    }
    Ok(RawState {
        step: step as i64,
        xy,
        orientation_rad: ctx.required_exact(node, "orientation")?,
        speed_mps: ctx.required_exact(node, "velocity")?,
        accel_mps2: ctx.exact(node, "acceleration")?,
    })
}

/// What kind of obstacle an element is.
pub(super) enum Obstacle<'a, 'i> {
    /// A dynamic obstacle with its state elements in time order and its shape.
    Trajectory {
        node: Node<'a, 'i>,
        states: Vec<Node<'a, 'i>>,
    },
    SetBased,
    Other,
}

pub(super) fn classify<'a, 'i>(
    ctx: &Ctx,
    node: Node<'a, 'i>,
    old_layout: bool,
) -> Result<Obstacle<'a, 'i>> {
    let name = node.tag_name().name();
    let dynamic = if old_layout {
        if name != "obstacle" {
            return Ok(Obstacle::Other);
        }
        let role = ctx.child(node, "role")?;
        role.text().map(str::trim) == Some("dynamic")
    } else {
        match name {
            "dynamicObstacle" => true,
            "staticObstacle" | "environmentObstacle" | "phantomObstacle" => false,
            _ => return Ok(Obstacle::Other),
        }
    };
    if !dynamic {
        return Ok(Obstacle::Other);
    }
    if child(node, "occupancySet").is_some() {
        return Ok(Obstacle::SetBased);
    }
    let mut states: Vec<Node> = Vec::new();
    if !old_layout {
        states.push(ctx.child(node, "initialState")?);
    }
    match child(node, "trajectory") {
        Some(t) => states.extend(children(t, "state")),
        None if old_layout => return Err(ctx.err(node, "missing `<trajectory>`")),
        None => {}
    }
    Ok(Obstacle::Trajectory { node, states })
}
