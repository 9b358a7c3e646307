//! Reading a robot's URDF: urdf-rs parses it, then everything that
//! rapier3d-urdf would take on trust is checked, so that a bad file is an
//! error naming the file and the element (never a panic inside the loader).
//! Both robots' models read their files through [`parse_checked`].

use std::path::Path;

use rapier3d::math::Real;
use rapier3d_urdf::urdf_rs;

use crate::error::SimError;

/// Parses a URDF with urdf-rs and checks what rapier3d-urdf would take on
/// trust: every number finite and every size positive, every joint's links
/// present (the loader panics on a missing one).
pub(crate) fn parse_checked(text: &str, path: &Path) -> Result<urdf_rs::Robot, SimError> {
    let urdf_err = |message: String| SimError::Urdf { path: path.into(), message };
    // Parse with urdf-rs first so syntax errors read as such; the loader panics on none of them then.
    let parsed = urdf_rs::read_from_string(text).map_err(|e| urdf_err(explain_xml_error(text, e.to_string())))?;
    // A non-finite or non-positive size reaches rapier as is: refuse it here, by name.
    check_numbers(&parsed).map_err(|message| SimError::Model { path: path.into(), message })?;
    for joint in &parsed.joints {
        for (role, link) in [("parent", &joint.parent.link), ("child", &joint.child.link)] {
            if !parsed.links.iter().any(|l| &l.name == link) {
                return Err(urdf_err(format!("joint `{}`: {role} link `{link}` does not exist", joint.name)));
            }
        }
    }
    Ok(parsed)
}

/// The message for a URDF that urdf-rs refused. Its XML parser says only
/// "No elements found" for a file cut short, so the text is scanned for the
/// first construct left open (or closed out of turn) and that is named.
fn explain_xml_error(text: &str, parser: String) -> String {
    if text.trim().is_empty() {
        return "the file is empty".into();
    }
    match xml_structure_error(text) {
        Some(detail) => format!("the XML is truncated or malformed: {detail} (parser: {parser})"),
        None if parser == "No elements found" => {
            "the XML holds no element: the file is truncated before `<robot>`, or is not URDF".into()
        }
        None => parser,
    }
}

/// The first nesting fault of `text`: a comment, tag or element that is
/// never closed, or a closing tag that does not match. `None` if the tags
/// balance (whatever else is wrong).
fn xml_structure_error(text: &str) -> Option<String> {
    // Lines are counted only for the one construct reported.
    let line = |pos: usize| text[..pos].matches('\n').count() + 1;
    let mut open: Vec<(&str, usize)> = Vec::new();
    let mut i = 0;
    while let Some(off) = text[i..].find('<') {
        let start = i + off;
        let tail = &text[start..];
        let special = [("<!--", "-->", "comment"), ("<![CDATA[", "]]>", "CDATA section"), ("<?", "?>", "`<?...?>`")];
        if let Some((_, end, what)) = special.iter().find(|(begin, _, _)| tail.starts_with(begin)) {
            let Some(k) = tail.find(end) else {
                return Some(format!("the {what} that starts on line {} is never closed", line(start)));
            };
            i = start + k + end.len();
            continue;
        }
        // A tag ends at the first `>` outside a quoted attribute value.
        let mut quote = None;
        let Some(len) = tail.char_indices().skip(1).find_map(|(k, c)| {
            match (quote, c) {
                (None, '"' | '\'') => quote = Some(c),
                (Some(q), c) if c == q => quote = None,
                (None, '>') => return Some(k),
                _ => {}
            }
            None
        }) else {
            return Some(format!("the tag that starts on line {} is never closed (`>` missing)", line(start)));
        };
        let inner = &tail[1..len];
        if let Some(closing) = inner.strip_prefix('/') {
            let name = tag_name(closing.trim_start());
            match open.pop() {
                Some((n, _)) if n == name => {}
                Some((n, at)) => {
                    let (l, opened) = (line(start), line(at));
                    return Some(format!("`</{name}>` on line {l} closes `<{n}>` from line {opened}"));
                }
                None => return Some(format!("`</{name}>` on line {} closes no element", line(start))),
            }
        } else if !inner.starts_with('!') && !inner.ends_with('/') {
            open.push((tag_name(inner), start));
        }
        i = start + len + 1;
    }
    let (name, at) = open.last()?;
    let l = line(*at);
    Some(format!("element `<{name}>` opened on line {l} is never closed ({} element(s) left open)", open.len()))
}

/// Every number rapier is given must be finite (also once rounded to its
/// [`Real`]), and every size positive: the first one that is not, named by
/// link or joint and field.
fn check_numbers(robot: &urdf_rs::Robot) -> Result<(), String> {
    fn finite(what: &dyn Fn() -> String, values: &[f64]) -> Result<(), String> {
        match values.iter().find(|v| !(v.is_finite() && (**v as Real).is_finite())) {
            // Debug prints 1e300 where Display writes out three hundred digits.
            Some(v) => Err(format!("{} = {v:?}: must be finite (|x| < {:e})", what(), Real::MAX)),
            None => Ok(()),
        }
    }
    fn positive(what: &dyn Fn() -> String, values: &[f64]) -> Result<(), String> {
        finite(what, values)?;
        match values.iter().find(|v| !(**v > 0.0)) {
            Some(v) => Err(format!("{} = {v:?}: must be > 0", what())),
            None => Ok(()),
        }
    }
    let pose = |what: &dyn Fn() -> String, p: &urdf_rs::Pose| {
        finite(&|| format!("{} origin xyz", what()), &p.xyz.0)?;
        finite(&|| format!("{} origin rpy", what()), &p.rpy.0)
    };
    let geometry = |what: &dyn Fn() -> String, g: &urdf_rs::Geometry| match g {
        urdf_rs::Geometry::Box { size } => positive(&|| format!("{} box size", what()), &size.0),
        urdf_rs::Geometry::Sphere { radius } => positive(&|| format!("{} sphere radius", what()), &[*radius]),
        urdf_rs::Geometry::Cylinder { radius, length } | urdf_rs::Geometry::Capsule { radius, length } => {
            positive(&|| format!("{} radius and length", what()), &[*radius, *length])
        }
        urdf_rs::Geometry::Mesh { scale, .. } => {
            scale.as_ref().map_or(Ok(()), |s| finite(&|| format!("{} mesh scale", what()), &s.0))
        }
    };
    for l in &robot.links {
        let link = || format!("link `{}`", l.name);
        let inertial = &l.inertial;
        pose(&|| format!("{}: inertial", link()), &inertial.origin)?;
        finite(&|| format!("{}: mass", link()), &[inertial.mass.value])?;
        let i = &inertial.inertia;
        finite(&|| format!("{}: inertia", link()), &[i.ixx, i.ixy, i.ixz, i.iyy, i.iyz, i.izz])?;
        let shapes = l.visual.iter().map(|v| ("visual", &v.name, &v.origin, &v.geometry));
        for (kind, name, origin, geom) in
            shapes.chain(l.collision.iter().map(|c| ("collision", &c.name, &c.origin, &c.geometry)))
        {
            let what = || format!("{}: {kind} `{}`", link(), name.as_deref().unwrap_or("(unnamed)"));
            pose(&what, origin)?;
            geometry(&what, geom)?;
        }
    }
    for j in &robot.joints {
        let joint = || format!("joint `{}`", j.name);
        pose(&joint, &j.origin)?;
        finite(&|| format!("{}: axis", joint()), &j.axis.xyz.0)?;
        let l = &j.limit;
        finite(&|| format!("{}: limit", joint()), &[l.lower, l.upper, l.effort, l.velocity])?;
        if let Some(d) = &j.dynamics {
            finite(&|| format!("{}: dynamics", joint()), &[d.damping, d.friction])?;
        }
    }
    Ok(())
}

fn tag_name(tag: &str) -> &str {
    tag.split(|c: char| c.is_whitespace() || c == '/').next().unwrap_or("")
}
