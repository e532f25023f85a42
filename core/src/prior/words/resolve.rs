//! A read clause turned into regions on one subject.

use super::lexicon::Referent;
use super::parse::{EndWord, Height, Onward, Parsed, Point, Rel};
use super::span::Subject;
use super::{Ctx, Field};
use crate::object::Axis;
use crate::prior::parts::{End, axis_index};
use crate::prior::region::{Along, Region, SurfaceSide};
use parry3d::bounding_volume::BoundingVolume;

/// The regions of a clause on one subject, and notes about readings taken.
pub(super) fn resolve(ctx: &Ctx<'_>, p: &Parsed, s: &Subject) -> (Vec<Region>, Vec<String>) {
    let object = ctx.object;
    let mut notes = Vec::new();
    let len = s.length();
    // Along the long axis: an interval [a, b] of axis fractions, or several (both ends).
    let mut intervals: Vec<(f32, f32)> = vec![(0.0, 1.0)];
    let mut extra: Vec<Region> = Vec::new();
    let rear = s.front.opposite();
    let cut = |ivs: &mut Vec<(f32, f32)>, (a, b): (f32, f32)| {
        *ivs = ivs
            .iter()
            .filter_map(|&(x, y)| {
                let (lo, hi) = (x.max(a), y.min(b));
                (hi > lo + 1e-6).then_some((lo, hi))
            })
            .collect();
    };
    let mut ref_end: Option<End> = None;
    // How far the part the end is named by reaches into the subject (a pan's handle starts 1 cm
    // inside the pan): lengths count from where the subject comes out of it.
    let mut ref_inside = 0.0f32;
    let mut along_used = false;
    // The clause's length went into a relation ("a 1 cm strip next to the forbidden zone").
    let mut len_used = false;
    // A stretch given by distances ("0–12 cm from its free end"): an end word with it needs no
    // default length.
    let ranged = p.rels.iter().any(|r| {
        matches!(
            r,
            Rel::Range(..)
                | Rel::RangeFromEnd(..)
                | Rel::RangeFromPartEnd(..)
                | Rel::BetweenPos(..)
                | Rel::WithinPos(..)
        )
    });
    // Limits on height (object z).
    let mut zlim = (f32::NEG_INFINITY, f32::INFINITY);
    let mut edge_clear = p.edge_clear;
    for rel in &p.rels {
        match *rel {
            Rel::Near(Referent::Part(k)) => match s.end_towards(k, &ctx.frames) {
                Some(e) => {
                    ref_end = Some(e);
                    ref_inside = overlap(ctx, s, e, k);
                }
                None => {
                    let d = p.len.unwrap_or_else(|| default_near(s));
                    if p.len.is_none() {
                        notes.push(format!(
                            "no distance given for nearness to `{}`: took {:.0} mm",
                            object.part_name(k),
                            d * 1e3
                        ));
                    }
                    extra.push(Region::Margin { around: Box::new(Region::part(object.part_name(k))), margin: d });
                    along_used = true;
                }
            },
            // "the peg near its centre": the middle third.
            Rel::NearEnd(EndWord::Inner) if s.referent == Referent::Object => {
                cut(&mut intervals, (1.0 / 3.0, 2.0 / 3.0));
                along_used = true;
            }
            Rel::NearEnd(e) => {
                ref_end = Some(match e {
                    EndWord::Rear | EndWord::Both => rear,
                    e => end_of(e, s, object),
                });
            }
            Rel::MiddleTo(Referent::Part(k)) => {
                if let Some(e) = s.end_towards(k, &ctx.frames) {
                    cut(&mut intervals, s.counted_from(e, 0.0, 0.5));
                    along_used = true;
                }
            }
            Rel::Within(d, Referent::Part(k)) if s.referent == Referent::Object => {
                // "anything within 2 cm of the head": every part, that close.
                extra.push(Region::Margin { around: Box::new(Region::part(object.part_name(k))), margin: d });
                along_used = true;
            }
            Rel::Within(d, Referent::Part(k)) => match s.end_towards(k, &ctx.frames) {
                Some(e) if Referent::Part(k) != s.referent => {
                    let d = d - gap(ctx, s, e, k) + overlap(ctx, s, e, k);
                    cut(&mut intervals, s.counted_from(e, 0.0, d.max(0.0) / len));
                    along_used = true;
                }
                _ => extra.push(Region::Margin { around: Box::new(Region::part(object.part_name(k))), margin: d }),
            },
            Rel::Beyond(d, Referent::Part(k)) if s.referent == Referent::Object => {
                extra.push(Region::Difference {
                    base: Box::new(s.whole(object)),
                    minus: vec![Region::Margin { around: Box::new(Region::part(object.part_name(k))), margin: d }],
                });
                along_used = true;
            }
            Rel::Beyond(d, Referent::Part(k)) => match s.end_towards(k, &ctx.frames) {
                Some(e) if Referent::Part(k) != s.referent => {
                    let d = d - gap(ctx, s, e, k);
                    cut(&mut intervals, s.counted_from(e, d.max(0.0) / len, 1.0));
                    along_used = true;
                }
                _ => {
                    let base = std::mem::take(&mut extra);
                    extra = base;
                    extra.push(Region::Difference {
                        base: Box::new(s.whole(object)),
                        minus: vec![Region::Margin { around: Box::new(Region::part(object.part_name(k))), margin: d }],
                    });
                }
            },
            // "between the preferred zone and the head": from the zone's edge facing the part.
            Rel::Between(Referent::Field(f), b) | Rel::Between(b, Referent::Field(f)) => {
                if let (Some((z0, z1)), Some(tb)) = (field_extent(ctx, s, f), point(ctx, s, Point::Part(b))) {
                    if tb >= z1 {
                        cut(&mut intervals, (z1, tb));
                    } else if tb <= z0 {
                        cut(&mut intervals, (tb, z0));
                    }
                    along_used = true;
                }
            }
            // "next to the forbidden zone": a strip beside it (the length given, or the default).
            Rel::Near(Referent::Field(f)) => {
                let zone = ctx.region_of(Referent::Field(f));
                let d = p.len.unwrap_or_else(|| default_near(s));
                len_used = true;
                extra.push(Region::Difference {
                    base: Box::new(Region::Margin { around: Box::new(zone.clone()), margin: d }),
                    minus: vec![zone],
                });
                along_used = true;
            }
            Rel::Within(d, Referent::Field(f)) => {
                extra.push(Region::Margin { around: Box::new(ctx.region_of(Referent::Field(f))), margin: d });
                along_used = true;
            }
            Rel::Beyond(d, Referent::Field(f)) => {
                extra.push(Region::Difference {
                    base: Box::new(s.whole(object)),
                    minus: vec![Region::Margin { around: Box::new(ctx.region_of(Referent::Field(f))), margin: d }],
                });
                along_used = true;
            }
            Rel::Between(a, b) => {
                if let (Some(ta), Some(tb)) = (point(ctx, s, Point::Part(a)), point(ctx, s, Point::Part(b))) {
                    cut(&mut intervals, (ta.min(tb), ta.max(tb)));
                    along_used = true;
                }
            }
            Rel::Away(Referent::Part(k)) => {
                if let Some(e) = s.end_towards(k, &ctx.frames) {
                    cut(&mut intervals, s.counted_from(e, 1.0 / 3.0, 1.0));
                    along_used = true;
                }
            }
            Rel::Far(Referent::Part(k)) => {
                if let Some(e) = s.end_towards(k, &ctx.frames) {
                    ref_end = Some(e.opposite());
                }
            }
            Rel::Opposite(Referent::Part(k)) => {
                if let Some(f) = ctx.frames.by_index(k) {
                    // The centre of the rest ("the side of the mug opposite the handle": of its
                    // body), so that the handle does not pull the cut towards itself.
                    let c = if s.referent == Referent::Object {
                        ctx.frames
                            .parts
                            .iter()
                            .filter(|q| q.index != k)
                            .map(|q| q.aabb)
                            .reduce(|a, b| a.merged(&b))
                            .map_or(s.aabb.center(), |a| a.center())
                    } else {
                        s.aabb.center()
                    };
                    let mut dir = (f.aabb.center() - c).normalize_or_zero();
                    // Mostly sideways: opposite in the horizontal plane.
                    if dir.z.abs() < 0.5 {
                        dir = crate::math::Vec3::new(dir.x, dir.y, 0.0).normalize_or_zero();
                    }
                    if dir.length() > 0.5 {
                        extra.push(Region::HalfSpace { normal: dir.to_array(), offset: dir.dot(c) });
                        along_used = true;
                    }
                }
            }
            Rel::BetweenPos(a, b) => {
                let (ta, tb) = (point(ctx, s, a), point(ctx, s, b));
                if let (Some(ta), Some(tb)) = (ta, tb) {
                    cut(&mut intervals, (ta.min(tb), ta.max(tb)));
                    along_used = true;
                }
            }
            Rel::WithinPos(d, q) => {
                if let Some(t) = point(ctx, s, q) {
                    cut(&mut intervals, (t - d / len, t + d / len));
                    along_used = true;
                }
            }
            // "the shaft right below the head" on a tool lying down: next to it.
            Rel::Above(_, Height::Part(Referent::Part(k))) | Rel::Below(_, Height::Part(Referent::Part(k)))
                if s.axis != Axis::Z && s.end_towards(k, &ctx.frames).is_some() =>
            {
                ref_end = s.end_towards(k, &ctx.frames);
            }
            Rel::Above(d, h) => {
                if let Some(z) = height(ctx, s, h, true) {
                    zlim.0 = zlim.0.max(z + d);
                    // "a 1 cm band above the base": that high.
                    if let (0.0, Some(l)) = (d, p.len) {
                        zlim.1 = zlim.1.min(z + l);
                    }
                }
            }
            Rel::Below(d, h) => {
                if let Some(z) = height(ctx, s, h, false) {
                    zlim.1 = zlim.1.min(z - d);
                    if let (0.0, Some(l)) = (d, p.len) {
                        zlim.0 = zlim.0.max(z - l);
                    }
                }
            }
            Rel::Range(d1, d2, Height::Part(Referent::Part(k))) => {
                if let Some(e) = s.end_towards(k, &ctx.frames) {
                    let o = overlap(ctx, s, e, k);
                    cut(&mut intervals, s.counted_from(e, (d1 + o) / len, (d2 + o) / len));
                    along_used = true;
                }
            }
            Rel::Coord(axis, lo, hi) => {
                let (olo, ohi) = {
                    let i = axis_index(axis);
                    (ctx.frames.object_aabb.mins[i] - FACE, ctx.frames.object_aabb.maxs[i] + FACE)
                };
                let (lo, hi) = (lo.max(olo), hi.min(ohi));
                if hi > lo {
                    extra.push(axis_slab(ctx, axis, lo, hi));
                } else {
                    notes.push(format!("{axis:?} from {lo:.3} to {hi:.3} m lies outside `{}`", s.name).to_lowercase());
                    return (vec![], notes);
                }
                along_used = true;
            }
            Rel::CloserTo(a, b) => {
                if let (Some(ta), Some(tb)) = (point(ctx, s, Point::Part(a)), point(ctx, s, Point::Part(b))) {
                    let mid = 0.5 * (ta + tb);
                    cut(&mut intervals, if ta <= tb { (0.0, mid) } else { (mid, 1.0) });
                    along_used = true;
                }
            }
            Rel::RangeFromPartEnd(d1, d2, Referent::Part(k), e) => {
                if let Some(other) = Subject::new(Referent::Part(k), object, &ctx.frames) {
                    let i = axis_index(s.axis);
                    // Along the subject's axis: a short part's ends are its sides on that axis.
                    let side = if other.axis == s.axis {
                        end_of(e, &other, object)
                    } else {
                        let c = other.aabb.center()[i];
                        let outward = if c >= ctx.object.aabb.center()[i] { End::Max } else { End::Min };
                        match e {
                            EndWord::Front => s.front,
                            EndWord::Rear | EndWord::Both => s.front.opposite(),
                            EndWord::Outer | EndWord::Free => outward,
                            EndWord::Inner | EndWord::Origin => outward.opposite(),
                        }
                    };
                    let at = if side == End::Min { other.aabb.mins[i] } else { other.aabb.maxs[i] };
                    let (lo, hi) = s.range(s.axis);
                    // Towards the subject's far side from that point.
                    let (a, b) = if at - lo <= hi - at { (at + d1, at + d2) } else { (at - d2, at - d1) };
                    cut(&mut intervals, ((a - lo) / len, (b - lo) / len));
                    along_used = true;
                }
            }
            Rel::Onward(Referent::Part(k), dir, inclusive) => {
                if let Some(f) = ctx.frames.by_index(k) {
                    match dir {
                        Onward::Up => zlim.0 = zlim.0.max(if inclusive { f.aabb.mins.z } else { f.aabb.maxs.z }),
                        Onward::Down => zlim.1 = zlim.1.min(if inclusive { f.aabb.maxs.z } else { f.aabb.mins.z }),
                        _ => {
                            let i = axis_index(s.axis);
                            let (lo, _) = s.range(s.axis);
                            let t = |x: f32| ((x - lo) / len).clamp(0.0, 1.0);
                            let (t0, t1) = (t(f.aabb.mins[i]), t(f.aabb.maxs[i]));
                            let to_max = match dir {
                                Onward::Front => s.front == End::Max,
                                Onward::Rear => s.front == End::Min,
                                _ => f.aabb.center()[i] >= s.aabb.center()[i],
                            };
                            // "up to X": the other side of it.
                            let (to_max, inclusive) =
                                if dir == Onward::Until { (!to_max, false) } else { (to_max, inclusive) };
                            let iv = match (to_max, inclusive) {
                                (true, true) => (t0, 1.0),
                                (true, false) => (t1, 1.0),
                                (false, true) => (0.0, t1),
                                (false, false) => (0.0, t0),
                            };
                            cut(&mut intervals, iv);
                            along_used = true;
                        }
                    }
                }
            }
            // "3 cm to 12 cm from the origin": coordinates along the subject's axis.
            Rel::RangeFromEnd(d1, d2, EndWord::Origin) => {
                let (lo, hi) = s.range(s.axis);
                let (a, b) = if lo.abs() <= hi.abs() { (d1, d2) } else { (-d2, -d1) };
                cut(&mut intervals, ((a - lo) / len, (b - lo) / len));
                along_used = true;
            }
            Rel::RangeFromEnd(d1, d2, e) => {
                let e = end_of(e, s, object);
                cut(&mut intervals, s.counted_from(e, d1 / len, (d2 / len).min(1.0)));
                along_used = true;
            }
            Rel::ZRange(lo, hi, h) => {
                if let Some(z) = height(ctx, s, h, true).zip(height(ctx, s, h, false)).map(|(a, b)| 0.5 * (a + b)) {
                    zlim = (zlim.0.max(z + lo), zlim.1.min(z + hi));
                }
            }
            Rel::Range(d1, d2, h) => {
                if let Some(z) = height(ctx, s, h, h == Height::Top) {
                    if h == Height::Top {
                        zlim = (zlim.0.max(z - d2), zlim.1.min(z - d1));
                    } else {
                        zlim = (zlim.0.max(z + d1), zlim.1.min(z + d2));
                    }
                }
            }
            Rel::Band(d, h) => {
                if let Some(z) = height(ctx, s, h, true).zip(height(ctx, s, h, false)).map(|(a, b)| 0.5 * (a + b)) {
                    zlim = (zlim.0.max(z - d), zlim.1.min(z + d));
                }
            }
            _ => {}
        }
    }
    // A length used up as a strip's height ("a 1 cm band below the rim") is not a length
    // along the subject.
    let strip = p.rels.iter().any(|r| matches!(r, Rel::Above(d, _) | Rel::Below(d, _) if *d == 0.0))
        && zlim != (f32::NEG_INFINITY, f32::INFINITY);
    let amount = if strip || len_used { p.frac } else { p.len.map(|d| d / len).or(p.frac) };
    let mut vertical = p.vertical.or(p.resting.then_some(false));
    // "the uppermost 1.5 cm of the shaft beneath the head" on a tool lying down: the length is
    // along the shaft, at the head's end (the words of the tool held upright).
    if vertical.is_some() && ref_end.is_some() && s.axis != Axis::Z && s.elongated() && amount.is_some() {
        vertical = None;
    }
    // Which end a quantity or a position counts from.
    // ("the far end face of the head (its +x face)": the axis side says which face; "the cap at
    // the +x end": where the cap is)
    let placed = p.locative && matches!(s.referent, Referent::Part(_)) && p.len.is_none() && p.frac.is_none();
    let end_word = if p.direction.is_some() && p.face || placed { None } else { p.end_word };
    let end = ref_end.or(match end_word {
        Some(EndWord::Front) => Some(s.front),
        Some(EndWord::Rear) => Some(rear),
        Some(EndWord::Free) => Some(s.free_end()),
        Some(EndWord::Outer) => Some(s.outer_end(object)),
        Some(EndWord::Inner) => Some(s.outer_end(object).opposite()),
        _ => None,
    });
    let end = end.or_else(|| {
        (p.face
            && vertical.is_none()
            && p.direction.is_none()
            && p.axis_faces.is_none()
            && p.axis_faces.is_none()
            && matches!(s.referent, Referent::Part(_)))
        .then(|| s.free_end())
    });
    if p.face
        && vertical.is_none()
        && p.direction.is_none()
        && let Some(e) = end
    {
        // "the red end face": a thin layer at that end.
        cut(&mut intervals, s.counted_from(e, 0.0, FACE / len));
    } else if p.middle_to.is_some() {
        let e = if p.middle_to == Some(EndWord::Front) { s.front } else { rear };
        cut(&mut intervals, s.counted_from(e, 0.0, 0.75));
    } else if p.middle && (p.face || p.wall) && !s.elongated() {
        // "the middle of the side faces" of a cube: away from the faces' edges, not a slab.
        if p.edge_clear.is_none() {
            let e = s.aabb.extents();
            edge_clear = Some(e.min_element() / 4.0);
            notes.push(format!("'middle' of a face: took {:.0} mm from its edges", e.min_element() / 4.0 * 1e3));
        }
    } else if p.middle {
        let q = amount.filter(|q| *q < 1.0).unwrap_or(0.5);
        cut(&mut intervals, (0.5 - q / 2.0, 0.5 + q / 2.0));
    } else if p.tip && p.len.is_none() && p.frac.is_none() {
        cut(&mut intervals, s.counted_from(end.unwrap_or(s.front), 0.0, 0.2));
    } else if let Some(e) = end {
        let q = match amount {
            Some(q) => q,
            // "the remaining front part": what the other fields leave there, however long.
            None if ranged || p.rest => 1.0,
            None if p.end_word.is_some() || ref_end.is_some() && vertical.is_none() => {
                if ref_end.is_some() && p.end_word.is_none() && !along_used {
                    notes.push(format!("no length given: took the third of `{}` nearest it", s.name));
                }
                1.0 / 3.0
            }
            None => 1.0,
        };
        if q > 1.0 + 1e-6 {
            notes.push(format!("{:.3} m is longer than `{}` ({len:.3} m): took all of it", q * len, s.name));
        }
        let q = if amount.is_some() && ref_end.is_some() { q + ref_inside / len } else { q };
        cut(&mut intervals, s.counted_from(e, 0.0, q.min(1.0)));
    } else if p.end_word == Some(EndWord::Both)
        || (amount.is_some() && vertical.is_none() && (p.len.is_some() || p.first_last))
    {
        // A length with no end: from both ends where forbidden, else from the rear.
        let q = amount.unwrap_or(1.0 / 3.0).min(0.5);
        if ctx.field == Field::Forbidden || p.end_word == Some(EndWord::Both) {
            if p.end_word != Some(EndWord::Both) {
                notes.push(format!(
                    "which end of `{}` is not said: took both ends (the larger forbidden region)",
                    s.name
                ));
            }
            let a = s.counted_from(End::Min, 0.0, q);
            let b = s.counted_from(End::Max, 0.0, q);
            intervals = vec![a, b];
        } else {
            notes.push(format!("which end of `{}` is not said: took the rear", s.name));
            cut(&mut intervals, s.counted_from(rear, 0.0, q));
        }
    } else if amount.is_some_and(|q| (q - 0.5).abs() > 1e-6)
        && vertical.is_none()
        && !along_used
        && p.rels.is_empty()
        && !p.rest
    {
        notes.push(format!("a fraction of `{}` without an end: took all of it", s.name));
    }
    // A side of an axis: "+x face", "the -y half".
    if let Some((axis, positive)) = p.direction.filter(|_| !placed) {
        let (lo, hi) = s.range(axis);
        let q = if p.face { FACE / (hi - lo).max(1e-9) } else { p.frac.unwrap_or(0.5) };
        let (a, b) = if positive { (1.0 - q, 1.0) } else { (0.0, q) };
        if axis == s.axis {
            cut(&mut intervals, (a, b));
        } else {
            let (x0, x1) = (lo + (hi - lo) * a, lo + (hi - lo) * b);
            extra.push(axis_slab(
                ctx,
                axis,
                x0 - if positive { 0.0 } else { FACE },
                x1 + if positive { FACE } else { 0.0 },
            ));
        }
    }
    // Both sides of an axis: "the ±y faces".
    if let Some(axis) = p.axis_faces {
        let (lo, hi) = s.range(axis);
        if axis == s.axis {
            let q = FACE / (hi - lo).max(1e-9);
            intervals = intervals
                .iter()
                .flat_map(|&(x, y)| [(x.max(0.0), y.min(q)), (x.max(1.0 - q), y.min(1.0))])
                .filter(|(a, b)| b > a)
                .collect();
        } else {
            extra.push(Region::Union {
                of: vec![axis_slab(ctx, axis, lo - FACE, lo + FACE), axis_slab(ctx, axis, hi - FACE, hi + FACE)],
            });
        }
    }
    // Height limits from relations.
    if zlim.0 > f32::NEG_INFINITY || zlim.1 < f32::INFINITY {
        let (lo, hi) = s.range(Axis::Z);
        let (z0, z1) = (zlim.0.max(lo - FACE), zlim.1.min(hi + FACE));
        if z1 <= z0 {
            notes.push(format!("the heights asked for leave nothing of `{}`", s.name));
            return (vec![], notes);
        }
        extra.push(axis_slab(ctx, Axis::Z, z0, z1));
    }
    // The edges themselves: the twelve bands ("edges within 3 mm"; 5 mm when no width is said).
    if p.edges && edge_clear.is_none() {
        let d = p
            .len
            .or_else(|| p.rels.iter().find_map(|r| if let Rel::RangeFromEnd(0.0, d, _) = r { Some(*d) } else { None }))
            .unwrap_or(0.005);
        extra.push(Region::Union { of: edge_bands(&s.aabb, d) });
        intervals = vec![(0.0, 1.0)];
    }
    // Away from the edges of the subject's box: its twelve edge bands cut out.
    if let Some(d) = edge_clear {
        extra.push(Region::Difference { base: Box::new(s.whole(object)), minus: edge_bands(&s.aabb, d) });
    }
    // Walls, side faces and a part's outside: without the top and bottom faces.
    if p.wall {
        let (lo, hi) = s.range(Axis::Z);
        extra.push(axis_slab(ctx, Axis::Z, lo + FACE / 2.0, hi - FACE / 2.0));
    }
    // Height: top / bottom along the object's z.
    // "the top", "the bottom" of something bulky (a cube, a mug) is its face; of something
    // tall, a third of its height.
    // ("the bottom of the bottle where it stands on the table": the face it stands on)
    let face = p.face
        || p.frac.is_none()
            && p.len.is_none()
            && (!s.elongated() || s.axis != Axis::Z || p.resting)
            && p.side.is_none();
    if let Some(up) = vertical.filter(|_| face) {
        let (lo, hi) = s.range(Axis::Z);
        let (z0, z1) = if up { (hi - FACE, hi + FACE) } else { (lo - FACE, lo + FACE) };
        extra.push(axis_slab(ctx, Axis::Z, z0, z1));
    } else if let Some(up) = vertical {
        let (lo, hi) = s.range(Axis::Z);
        // "the bottom 5 mm", "the upper half", "the top" (a third).
        let q = p.len.map(|l| l / (hi - lo).max(1e-9)).or(p.frac).unwrap_or(1.0 / 3.0).min(1.0);
        let (a, b) = if up { (1.0 - q, 1.0) } else { (0.0, q) };
        if s.axis == Axis::Z {
            cut(&mut intervals, (a, b));
        } else {
            let (z0, z1) = (lo + (hi - lo) * a, lo + (hi - lo) * b);
            extra.push(crate::prior::structured::z_slab(&ctx.frames, z0, z1));
        }
    }
    if let Some(side) = p.side {
        match s.referent {
            Referent::Part(k) => extra.push(Region::Surface { part: object.part_name(k).to_owned(), side }),
            Referent::Field(_) => {}
            Referent::Object => {
                // The object's inside: the inner side of the parts around its centre (a mug's
                // body, not its handle); its outside: every part's outer side.
                let c = object.aabb.center();
                let mut of: Vec<Region> = Vec::new();
                for (k, name) in object.parts().iter().enumerate() {
                    let planes = crate::prior::parts::hull_planes(object, k);
                    let around = !planes.is_empty() && crate::prior::parts::hull_depth(&planes, c) > 0.0;
                    if side == SurfaceSide::Outer || around {
                        of.push(Region::Surface { part: name.clone(), side });
                    }
                }
                if !of.is_empty() {
                    let sides = if of.len() == 1 { of.remove(0) } else { Region::Union { of } };
                    // Alone, the sides themselves; with heights or a half ("the side opposite the
                    // handle, on the outside, 2 to 6 cm up"), cut by those.
                    if extra.is_empty() && intervals == [(0.0, 1.0)] {
                        return (vec![sides], notes);
                    }
                    extra.push(sides);
                }
            }
        }
    }
    let mut out = Vec::new();
    for (a, b) in intervals {
        let base = s.interval(object, s.axis, a, b);
        out.push(if extra.is_empty() {
            base
        } else {
            let mut of = vec![base];
            of.extend(extra.iter().cloned());
            Region::Intersection { of }
        });
    }
    let _ = ctx.name;
    (out, notes)
}

/// How far part `k` reaches into the subject from its end `e` along its axis (0 when they only
/// touch; at most half the subject).
fn overlap(ctx: &Ctx<'_>, s: &Subject, e: End, k: usize) -> f32 {
    let Some(f) = ctx.frames.by_index(k) else { return 0.0 };
    if s.referent == Referent::Part(k) {
        return 0.0;
    }
    let i = axis_index(s.axis);
    let (lo, hi) = s.range(s.axis);
    let o = match e {
        End::Max => hi - f.aabb.mins[i],
        End::Min => f.aabb.maxs[i] - lo,
    };
    if o > 1e-4 && o < 0.5 * (hi - lo) { o } else { 0.0 }
}

/// How far part `k` lies beyond the subject's end `e` along its axis (0 when it touches).
fn gap(ctx: &Ctx<'_>, s: &Subject, e: End, k: usize) -> f32 {
    let Some(f) = ctx.frames.by_index(k) else { return 0.0 };
    let i = axis_index(s.axis);
    let (lo, hi) = s.range(s.axis);
    match e {
        End::Max => (f.aabb.mins[i] - hi).max(0.0),
        End::Min => (lo - f.aabb.maxs[i]).max(0.0),
    }
}

/// The end an end word names on a subject.
fn end_of(e: EndWord, s: &Subject, object: &crate::object::ObjectModel) -> End {
    match e {
        EndWord::Front => s.front,
        EndWord::Rear | EndWord::Both => s.front.opposite(),
        EndWord::Free => s.free_end(),
        EndWord::Outer => s.outer_end(object),
        EndWord::Inner => s.outer_end(object).opposite(),
        EndWord::Origin => {
            let (lo, hi) = s.range(s.axis);
            if lo.abs() <= hi.abs() { End::Min } else { End::Max }
        }
    }
}

/// The twelve bands within `d` of a box's edges (each a box, reaching a millimetre outside).
fn edge_bands(a: &parry3d::bounding_volume::Aabb, d: f32) -> Vec<Region> {
    let (c, h) = (a.center(), a.half_extents());
    let mut out = Vec::new();
    for along in 0..3 {
        let (b, e) = ((along + 1) % 3, (along + 2) % 3);
        for sb in [-1.0f32, 1.0] {
            for se in [-1.0f32, 1.0] {
                let mut centre = c.to_array();
                let mut half = [0.0f32; 3];
                half[along] = h[along] + 1e-3;
                for (k, sign) in [(b, sb), (e, se)] {
                    // From `d` inside the face to 1 mm outside it.
                    let outer = c[k] + sign * (h[k] + 1e-3);
                    let inner = c[k] + sign * (h[k] - d);
                    centre[k] = 0.5 * (outer + inner);
                    half[k] = 0.5 * (outer - inner).abs();
                }
                out.push(Region::Box { centre, half_extents: half });
            }
        }
    }
    out
}

/// How thick a face is: what lies within this of a part's side is on that face, metres.
const FACE: f32 = 0.001;

/// The object's slab `lo <= axis <= hi` as a box region.
fn axis_slab(ctx: &Ctx<'_>, axis: Axis, lo: f32, hi: f32) -> Region {
    let a = ctx.frames.object_aabb.loosened(1e-3);
    let i = axis_index(axis);
    let mut centre = a.center().to_array();
    let mut half = a.half_extents().to_array();
    centre[i] = 0.5 * (lo + hi);
    half[i] = (0.5 * (hi - lo)).max(1e-6);
    Region::Box { centre, half_extents: half }
}

/// Where a point lies along the subject, as a fraction (0 = the axis minimum).
fn point(ctx: &Ctx<'_>, s: &Subject, q: Point) -> Option<f32> {
    let at = |e: End| if e == End::Min { 0.0 } else { 1.0 };
    Some(match q {
        Point::Rear => at(s.front.opposite()),
        Point::Front => at(s.front),
        Point::Middle => 0.5,
        Point::Part(Referent::Part(k)) => match s.end_towards(k, &ctx.frames) {
            Some(e) => at(e),
            None => {
                let c = ctx.frames.by_index(k)?.aabb.center()[axis_index(s.axis)];
                let (lo, hi) = s.range(s.axis);
                ((c - lo) / (hi - lo).max(1e-9)).clamp(0.0, 1.0)
            }
        },
        Point::Part(Referent::Object | Referent::Field(_)) => return None,
        Point::Joint(Referent::Part(a), Referent::Part(b)) => {
            let (fa, fb) = (ctx.frames.by_index(a)?, ctx.frames.by_index(b)?);
            let i = axis_index(s.axis);
            let (a0, a1, b0, b1) = (fa.aabb.mins[i], fa.aabb.maxs[i], fb.aabb.mins[i], fb.aabb.maxs[i]);
            // Between the two where they are apart or touch, else the middle of their overlap.
            let c = if a1 <= b0 + 1e-4 {
                0.5 * (a1 + b0)
            } else if b1 <= a0 + 1e-4 {
                0.5 * (b1 + a0)
            } else {
                0.5 * (a0.max(b0) + a1.min(b1))
            };
            let (lo, hi) = s.range(s.axis);
            ((c - lo) / (hi - lo).max(1e-9)).clamp(0.0, 1.0)
        }
        Point::Joint(..) => return None,
        Point::Away(Referent::Part(k)) => at(s.end_towards(k, &ctx.frames)?.opposite()),
        Point::Away(_) => return None,
        Point::End(e) => at(end_of(e, s, ctx.object)),
        Point::ObjectCentre => {
            let (lo, hi) = s.range(s.axis);
            ((ctx.frames.object_aabb.center()[axis_index(s.axis)] - lo) / (hi - lo).max(1e-9)).clamp(0.0, 1.0)
        }
        Point::Coord(axis, v) => {
            let (lo, hi) = s.range(axis);
            if axis != s.axis {
                return None;
            }
            ((v - lo) / (hi - lo).max(1e-9)).clamp(0.0, 1.0)
        }
    })
}

/// The height of a reference: the table (the object's lowest point), a part's top (`up`) or
/// bottom, the subject's middle.
fn height(ctx: &Ctx<'_>, s: &Subject, h: Height, up: bool) -> Option<f32> {
    Some(match h {
        Height::Table => ctx.frames.object_aabb.mins.z,
        Height::Centre => s.aabb.center().z,
        Height::Bottom => s.aabb.mins.z,
        Height::Top => s.aabb.maxs.z,
        Height::Part(Referent::Part(k)) => {
            let f = ctx.frames.by_index(k)?;
            if up { f.aabb.maxs.z } else { f.aabb.mins.z }
        }
        Height::Part(Referent::Object | Referent::Field(_)) => return None,
    })
}

/// "Next to" with no distance, for a subject beside its neighbour: a quarter of its length,
/// 1 to 1.5 cm.
fn default_near(s: &Subject) -> f32 {
    (s.length() / 4.0).clamp(0.01, 0.015)
}

/// `r` without `x` (`None`: nothing is left): intervals of one part are cut exactly; a whole
/// other part is disjoint from `r`'s part and changes nothing; anything else becomes a difference.
pub(super) fn subtract(r: Region, x: &Region) -> Option<Region> {
    let difference = |r: Region| Some(Region::Difference { base: Box::new(r), minus: vec![x.clone()] });
    match (&r, x) {
        (Region::Part { part: a, along }, Region::Part { part: b, along: xa }) => {
            if a != b {
                return Some(r);
            }
            let Some(xa) = xa else { return None };
            let ra = along.unwrap_or(Along { axis: xa.axis, from: 0.0, to: 1.0 });
            if ra.axis != xa.axis {
                return difference(r);
            }
            let mut pieces = Vec::new();
            if xa.from > ra.from + 1e-6 {
                pieces.push((ra.from, xa.from.min(ra.to)));
            }
            if xa.to < ra.to - 1e-6 {
                pieces.push((xa.to.max(ra.from), ra.to));
            }
            let mut pieces: Vec<Region> = pieces
                .into_iter()
                .filter(|(f, t)| t > f)
                .map(|(f, t)| Region::Part { part: a.clone(), along: Some(Along { axis: ra.axis, from: f, to: t }) })
                .collect();
            match pieces.len() {
                0 => None,
                1 => pieces.pop(),
                _ => Some(Region::Union { of: pieces }),
            }
        }
        (Region::Union { of }, _) => {
            let mut of: Vec<Region> = of.iter().filter_map(|m| subtract(m.clone(), x)).collect();
            match of.len() {
                0 => None,
                1 => of.pop(),
                _ => Some(Region::Union { of }),
            }
        }
        (_, Region::Margin { around, margin }) if *margin == 0.0 => subtract(r, around),
        (_, Region::Union { of }) => of.iter().try_fold(r, subtract),
        // A whole other part cannot hold a contact on this part's interval.
        (Region::Intersection { of }, Region::Part { part: b, along: None })
            if of.iter().any(|m| matches!(m, Region::Part { part, .. } if part != b)) =>
        {
            Some(r)
        }
        _ => difference(r),
    }
}

/// Where another field's regions lie along the subject: fractions (`None`: unknown or unbounded).
fn field_extent(ctx: &Ctx<'_>, s: &Subject, f: u8) -> Option<(f32, f32)> {
    let regions = ctx.before.get(usize::from(f))?;
    let mut all: Option<parry3d::bounding_volume::Aabb> = None;
    for r in regions {
        let b = region_aabb(ctx, r)?;
        all = Some(all.map_or(b, |a| a.merged(&b)));
    }
    let a = all?;
    let i = axis_index(s.axis);
    let (lo, hi) = s.range(s.axis);
    let t = |x: f32| ((x - lo) / len_of(lo, hi)).clamp(0.0, 1.0);
    Some((t(a.mins[i]), t(a.maxs[i])))
}

fn len_of(lo: f32, hi: f32) -> f32 {
    (hi - lo).max(1e-9)
}

/// A region's bounding box in the object frame (`None`: unbounded or unknown).
fn region_aabb(ctx: &Ctx<'_>, r: &Region) -> Option<parry3d::bounding_volume::Aabb> {
    use parry3d::bounding_volume::Aabb;
    let object = ctx.object;
    Some(match r {
        Region::Part { part, along } => {
            let k = object.part_index(part).ok()?;
            match along {
                Some(a) => crate::prior::mask::part_slab(object, k, a),
                None => ctx.frames.by_index(k)?.aabb,
            }
        }
        Region::Surface { part, .. } => ctx.frames.by_index(object.part_index(part).ok()?)?.aabb,
        Region::Box { centre, half_extents } => {
            let (c, h) = (crate::math::Vec3::from(*centre), crate::math::Vec3::from(*half_extents));
            Aabb::new(c - h, c + h)
        }
        Region::Sphere { centre, radius } => {
            let c = crate::math::Vec3::from(*centre);
            Aabb::new(c - crate::math::Vec3::splat(*radius), c + crate::math::Vec3::splat(*radius))
        }
        Region::Union { of } => {
            let mut it = of.iter().map(|x| region_aabb(ctx, x));
            let first = it.next()??;
            it.try_fold(first, |a, b| Some(a.merged(&b?)))?
        }
        Region::Intersection { of } => {
            // The bounded members' overlap.
            let boxes: Vec<Aabb> = of.iter().filter_map(|x| region_aabb(ctx, x)).collect();
            let mut a = *boxes.first()?;
            for b in &boxes[1..] {
                a = a.intersection(b)?;
            }
            a
        }
        Region::Difference { base, .. } => region_aabb(ctx, base)?,
        Region::Margin { around, margin } => region_aabb(ctx, around)?.loosened(*margin),
        Region::HalfSpace { .. } | Region::Mark { .. } => return None,
    })
}
