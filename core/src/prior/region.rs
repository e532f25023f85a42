//! Grounded regions and geometric rules: the machine-readable layer of a task prior.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use crate::object::Axis;

/// An interval of a part's extent along an object axis, as fractions of the part's bounding
/// box: 0 is the part's minimum along `axis`, 1 its maximum ("rear half" of a handle along x
/// is `from = 0, to = 0.5` when the hook is at +x).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Along {
    /// Object-frame axis.
    pub axis: Axis,
    /// Start fraction, 0..=1.
    pub from: f32,
    /// End fraction, from..=1.
    pub to: f32,
}

/// A region of the object (object frame).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Region {
    /// A named part, optionally only an interval of it along an axis.
    Part {
        /// Part name (must exist on the object).
        part: String,
        /// Sub-interval of the part.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        along: Option<Along>,
    },
    /// A Set-of-Mark id (resolved through the prior's mark table).
    Mark {
        /// The number shown to the VLM.
        id: u32,
    },
    /// An axis-aligned box in the object frame.
    Box {
        /// Centre.
        centre: [f32; 3],
        /// Half extents.
        half_extents: [f32; 3],
    },
    /// A ball in the object frame.
    Sphere {
        /// Centre.
        centre: [f32; 3],
        /// Radius.
        radius: f32,
    },
    /// The half-space `normal · p <= offset` in the object frame.
    HalfSpace {
        /// Outward normal of the half-space.
        normal: [f32; 3],
        /// Offset along the normal.
        offset: f32,
    },
    /// Any of several regions.
    Union {
        /// The members.
        of: Vec<Region>,
    },
    /// `base` minus the other regions.
    Difference {
        /// The region to cut from.
        base: std::boxed::Box<Region>,
        /// What is removed.
        minus: Vec<Region>,
    },
    /// What all of several regions share ("the body next to the handle": the body and within
    /// 1 cm of the handle).
    Intersection {
        /// The members.
        of: Vec<Region>,
    },
    /// One side of a part's surface: its outer side (within a few millimetres of the part's
    /// convex hull: the outer wall of a mug) or its inner side (deeper inside the hull: the
    /// mug's inside).
    Surface {
        /// Part name.
        part: String,
        /// Which side.
        side: SurfaceSide,
    },
    /// Everything within `margin` of a region (the region itself included).
    Margin {
        /// The region grown.
        around: std::boxed::Box<Region>,
        /// Distance, metres.
        margin: f32,
    },
}

impl Region {
    /// A whole part.
    pub fn part(name: &str) -> Self {
        Self::Part { part: name.into(), along: None }
    }

    /// An interval of a part along an axis.
    pub fn part_along(name: &str, axis: Axis, from: f32, to: f32) -> Self {
        Self::Part { part: name.into(), along: Some(Along { axis, from, to }) }
    }

    /// Words for people: `part \`handle\` (x 0–70%)`.
    pub fn describe(&self) -> String {
        match self {
            Self::Part { part, along: None } => format!("part `{part}`"),
            Self::Part { part, along: Some(a) } => {
                format!("part `{part}` ({:?} {:.0}–{:.0}%)", a.axis, a.from * 100.0, a.to * 100.0).to_lowercase()
            }
            Self::Mark { id } => format!("mark {id}"),
            Self::Box { centre, .. } => format!("box at {centre:?}"),
            Self::Sphere { centre, radius } => format!("sphere r={radius} at {centre:?}"),
            Self::HalfSpace { normal, offset } => format!("half-space n={normal:?} d={offset}"),
            Self::Union { of } => of.iter().map(Self::describe).collect::<Vec<_>>().join(" or "),
            Self::Difference { base, minus } => {
                format!(
                    "{} except {}",
                    base.describe(),
                    minus.iter().map(Self::describe).collect::<Vec<_>>().join(", ")
                )
            }
            Self::Intersection { of } => of.iter().map(Self::describe).collect::<Vec<_>>().join(" and "),
            Self::Surface { part, side } => format!("{} side of part `{part}`", side_word(*side)),
            Self::Margin { around, margin } => format!("within {:.0} mm of {}", margin * 1e3, around.describe()),
        }
    }

    /// Words for people with the object's geometry: intervals in metres
    /// (`handle x ∈ [0.210, 0.240] m`), marks with what they stand for.
    ///
    /// ```
    /// use gtpfa::prior::Region;
    /// use gtpfa::object::Axis;
    /// let tool = gtpfa::assets::object("l_tool").unwrap();
    /// let r = Region::part_along("handle", Axis::X, 0.0, 0.5);
    /// assert_eq!(r.describe_on(&tool), "handle x ∈ [0.000, 0.075] m");
    /// ```
    pub fn describe_on(&self, object: &crate::object::ObjectModel) -> String {
        // Members that are unions themselves are bracketed: "(a or b) and c".
        let d = |r: &Region| match r {
            Region::Union { of } if of.len() > 1 => format!("({})", r.describe_on(object)),
            _ => r.describe_on(object),
        };
        match self {
            Self::Part { part, along: None } => format!("part `{part}`"),
            Self::Part { part, along: Some(a) } => match super::parts::part_range(object, part, a.axis) {
                Some((lo, hi)) => {
                    let (x0, x1) = (lo + (hi - lo) * a.from, lo + (hi - lo) * a.to);
                    format!("{part} {} ∈ [{x0:.3}, {x1:.3}] m", axis_word(a.axis))
                }
                None => self.describe(),
            },
            Self::Box { centre, half_extents } => {
                let r = |k: usize| format!("[{:.3}, {:.3}]", centre[k] - half_extents[k], centre[k] + half_extents[k]);
                format!("box x ∈ {} y ∈ {} z ∈ {} m", r(0), r(1), r(2))
            }
            // The twelve bands along a box's edges.
            Self::Union { of } if of.len() == 12 && of.iter().all(|r| matches!(r, Self::Box { .. })) => {
                "12 boxes (edge bands)".to_owned()
            }
            Self::Union { of } => of.iter().map(|r| r.describe_on(object)).collect::<Vec<_>>().join(" or "),
            Self::Intersection { of } => of.iter().map(d).collect::<Vec<_>>().join(" and "),
            Self::Difference { base, minus } if minus.len() > 3 => {
                format!("{} except {} boxes (its edge bands)", d(base), minus.len())
            }
            Self::Difference { base, minus } => {
                format!("{} except {}", d(base), minus.iter().map(d).collect::<Vec<_>>().join(", "))
            }
            Self::Margin { around, margin } => format!("within {:.0} mm of {}", margin * 1e3, d(around)),
            other => other.describe(),
        }
    }
}

fn axis_word(a: Axis) -> &'static str {
    match a {
        Axis::X => "x",
        Axis::Y => "y",
        Axis::Z => "z",
    }
}

fn side_word(s: SurfaceSide) -> &'static str {
    match s {
        SurfaceSide::Outer => "outer",
        SurfaceSide::Inner => "inner",
    }
}

/// A side of a part's surface.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SurfaceSide {
    /// On (within [`SurfaceSide::DEPTH`] of) the part's convex hull.
    Outer,
    /// Deeper inside the part's convex hull than [`SurfaceSide::DEPTH`].
    Inner,
}

impl SurfaceSide {
    /// How far inside its convex hull a point of a part may lie and still be on its outer
    /// side, metres (thinner than a mug's wall, thicker than mesh noise).
    pub const DEPTH: f32 = 0.002;
}

/// A geometric rule a candidate must satisfy.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "rule", rename_all = "snake_case", deny_unknown_fields)]
pub enum GeometricRule {
    /// The approach direction (world frame) lies within `max_angle_deg` of `axis` (default
    /// straight down: a top-down cone).
    ApproachCone {
        /// Cone axis in the world frame.
        #[serde(default = "down")]
        axis: [f32; 3],
        /// Half angle, degrees.
        max_angle_deg: f32,
    },
    /// No approach from below: the approach direction's world z is at most `max_up` (0 forbids
    /// any upward component).
    NoApproachFromBelow {
        /// Largest allowed upward component of the unit approach vector.
        #[serde(default)]
        max_up: f32,
    },
    /// The grasp centre (midpoint of the contacts) lies inside the object's main body.
    CentreInsideBody,
    /// Where the closing line meets the surface keeps at least `min_distance` from the edges
    /// and corners of box pieces (no corner or edge grasps).
    AwayFromEdges {
        /// Metres.
        min_distance: f32,
    },
    /// No contact on this part.
    ContactsNotOn {
        /// Part name.
        part: String,
    },
    /// The grasp centre is at least `height` above the table.
    MinCentreHeight {
        /// Metres.
        height: f32,
    },
}

fn down() -> [f32; 3] {
    [0.0, 0.0, -1.0]
}

impl GeometricRule {
    /// A short code for counts (`approach_cone`, …).
    pub fn code(&self) -> &'static str {
        match self {
            Self::ApproachCone { .. } => "approach_cone",
            Self::NoApproachFromBelow { .. } => "no_approach_from_below",
            Self::CentreInsideBody => "centre_inside_body",
            Self::AwayFromEdges { .. } => "away_from_edges",
            Self::ContactsNotOn { .. } => "contacts_not_on",
            Self::MinCentreHeight { .. } => "min_centre_height",
        }
    }
}

/// The machine-readable layer of a task prior.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GroundedPrior {
    /// Regions to grasp.
    pub preferred: Vec<Region>,
    /// Regions never to touch (contacts or closed fingers).
    pub forbidden: Vec<Region>,
    /// Regions that mark a candidate `buffer` (kept with a penalty).
    pub buffer: Vec<Region>,
    /// Everything within this distance of a forbidden region is buffer too, metres.
    pub buffer_margin: f32,
    /// Geometric rules; a violated rule drops the candidate.
    pub rules: Vec<GeometricRule>,
    /// Drop candidates with no contact in a preferred region (default: keep them, s_prior 0).
    pub require_preferred: bool,
    /// Set-of-Mark ids and the regions they stand for.
    pub marks: BTreeMap<u32, Region>,
}
