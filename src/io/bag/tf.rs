//! The tf tree of a bag: each frame's parent and its transforms over time
//! (`/tf`, `/tf_static`, or a pose topic), and the pose of one frame in
//! another at a stamp: the chain through their common ancestor, each
//! moving link interpolated between the transforms that bracket the stamp
//! (translation linearly, rotation by slerp).

use glam::{DQuat, DVec3};
use std::collections::{BTreeMap, HashSet};

/// A rigid transform: `p_parent = rotation * p_child + translation`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Rigid {
    /// Where the child frame's origin is in the parent (metres).
    pub translation: DVec3,
    /// How the child frame is turned in the parent (unit quaternion).
    pub rotation: DQuat,
}

impl Rigid {
    /// No motion.
    pub const IDENTITY: Rigid = Rigid {
        translation: DVec3::ZERO,
        rotation: DQuat::IDENTITY,
    };

    /// `self ∘ child`: first `child`, then `self`.
    pub fn then(self, child: Rigid) -> Rigid {
        Rigid {
            translation: self.rotation * child.translation + self.translation,
            rotation: self.rotation * child.rotation,
        }
    }

    /// The transform back: parent in child.
    pub fn inverse(self) -> Rigid {
        let r = self.rotation.conjugate();
        Rigid {
            translation: -(r * self.translation),
            rotation: r,
        }
    }
}

/// One link of the tree: a frame's parent and its transforms.
#[derive(Clone, Debug, Default)]
pub struct Link {
    /// The parent frame.
    pub parent: String,
    /// From `/tf_static`: one transform for all time.
    pub is_static: bool,
    /// (stamp ns, transform), sorted by stamp once the tree is built.
    pub samples: Vec<(i64, Rigid)>,
}

/// Why there is no pose at a stamp.
#[derive(Clone, Debug, PartialEq)]
pub enum LookupError {
    /// No transform covers the stamp: the message is skipped (or, strict,
    /// the run stops) with this message.
    Gap(String),
    /// The tree itself is wrong for this lookup (a cycle, a missing frame,
    /// frames not connected): always an error.
    Tree(String),
}

/// Frames and their links, by child frame.
#[derive(Clone, Debug, Default)]
pub struct TfTree {
    /// Each frame's link to its parent, by frame.
    pub links: BTreeMap<String, Link>,
}

fn secs(ns: i64) -> String {
    format!("{:.9} s", ns as f64 * 1e-9)
}

impl TfTree {
    /// Adds a transform of `child` in `parent` at `stamp`. A frame keeps its
    /// first parent: a second one is an error message.
    pub fn add(
        &mut self,
        parent: &str,
        child: &str,
        stamp: i64,
        t: Rigid,
        is_static: bool,
    ) -> Result<(), String> {
        if parent == child {
            return Err(format!("frame `{child}` is its own parent"));
        }
        let link = self.links.entry(child.to_string()).or_insert_with(|| Link {
            parent: parent.to_string(),
            is_static,
            samples: Vec::new(),
        });
        if link.parent != parent {
            return Err(format!(
                "frame `{child}` has two parents, `{}` and `{parent}`",
                link.parent
            ));
        }
        if is_static {
            // The latest static transform stands for all time.
            link.is_static = true;
            link.samples.clear();
        }
        link.samples.push((stamp, t));
        Ok(())
    }

    /// Sorts each link's transforms by stamp (one transform per stamp: the
    /// last given).
    pub fn finish(&mut self) {
        for link in self.links.values_mut() {
            link.samples.sort_by_key(|s| s.0);
            link.samples.dedup_by(|later, earlier| {
                if later.0 == earlier.0 {
                    *earlier = *later;
                    true
                } else {
                    false
                }
            });
        }
    }

    /// Every frame: children and parents.
    pub fn frames(&self) -> Vec<String> {
        let mut s: Vec<String> = self
            .links
            .iter()
            .flat_map(|(c, l)| [c.clone(), l.parent.clone()])
            .collect();
        s.sort();
        s.dedup();
        s
    }

    /// Whether `f` is a frame of the tree (a child or a parent).
    pub fn has_frame(&self, f: &str) -> bool {
        self.links.contains_key(f) || self.links.values().any(|l| l.parent == f)
    }

    /// A frame not in the tree is an error that lists those that are.
    fn known(&self, f: &str) -> Result<(), LookupError> {
        if self.has_frame(f) {
            return Ok(());
        }
        Err(LookupError::Tree(format!(
            "frame `{f}` is not in the tf tree (frames: {})",
            list(&self.frames())
        )))
    }

    /// `frame`, its parent, its parent's parent, ... to the root.
    fn chain(&self, frame: &str) -> Result<Vec<String>, LookupError> {
        let mut chain = vec![frame.to_string()];
        let mut seen: HashSet<&str> = HashSet::new();
        seen.insert(frame);
        let mut at = frame;
        while let Some(link) = self.links.get(at) {
            if !seen.insert(link.parent.as_str()) {
                chain.push(link.parent.clone());
                return Err(LookupError::Tree(format!(
                    "the tf tree has a cycle: {}",
                    chain.join(" → ")
                )));
            }
            chain.push(link.parent.clone());
            at = &link.parent;
        }
        Ok(chain)
    }

    /// The root of `frame`'s tree.
    pub fn root_of(&self, frame: &str) -> Result<String, LookupError> {
        self.known(frame)?;
        Ok(self.chain(frame)?.pop().expect("a chain holds its frame"))
    }

    fn link_at(&self, child: &str, t: i64) -> Result<Rigid, LookupError> {
        sample(&self.links[child], child, t)
    }

    /// The pose of `source` in `target` at `t` (`p_target = pose * p_source`).
    pub fn lookup(&self, source: &str, target: &str, t: i64) -> Result<Rigid, LookupError> {
        if source == target {
            return Ok(Rigid::IDENTITY);
        }
        self.known(source)?;
        self.known(target)?;
        let up = self.chain(source)?;
        let down = self.chain(target)?;
        let Some(common) = up.iter().find(|f| down.contains(f)).cloned() else {
            return Err(LookupError::Tree(format!(
                "frames `{source}` and `{target}` are not connected in the tf tree \
                 (their roots: `{}` and `{}`)",
                up[up.len() - 1],
                down[down.len() - 1]
            )));
        };
        // common ← ... ← source, and common ← ... ← target.
        let to_common = |chain: &[String]| -> Result<Rigid, LookupError> {
            let mut pose = Rigid::IDENTITY;
            for f in chain.iter().take_while(|f| **f != common) {
                pose = self.link_at(f, t)?.then(pose);
            }
            Ok(pose)
        };
        let source_in_common = to_common(&up)?;
        let target_in_common = to_common(&down)?;
        Ok(target_in_common.inverse().then(source_in_common))
    }
}

/// The transform of `child` (through `link`) in its parent at `t`.
pub fn sample(link: &Link, child: &str, t: i64) -> Result<Rigid, LookupError> {
    let s = &link.samples;
    if s.is_empty() {
        return Err(LookupError::Gap(format!(
            "no transform {} → {child} at all",
            link.parent
        )));
    }
    if link.is_static {
        return Ok(s[s.len() - 1].1);
    }
    let after = s.partition_point(|x| x.0 <= t);
    if after > 0 && s[after - 1].0 == t {
        return Ok(s[after - 1].1);
    }
    if after == 0 || after == s.len() {
        let (first, last) = (s[0].0, s[s.len() - 1].0);
        let gap = if t < first { first - t } else { t - last };
        return Err(LookupError::Gap(format!(
            "no transform {} → {child} at {}: tf has it from {} to {} ({} {} its {})",
            link.parent,
            secs(t),
            secs(first),
            secs(last),
            secs(gap),
            if t < first { "before" } else { "past" },
            if t < first { "start" } else { "end" },
        )));
    }
    let ((t0, a), (t1, b)) = (s[after - 1], s[after]);
    let alpha = (t - t0) as f64 / (t1 - t0) as f64;
    Ok(Rigid {
        translation: a.translation.lerp(b.translation, alpha),
        rotation: a.rotation.slerp(b.rotation, alpha).normalize(),
    })
}

/// Names for a message: up to 20, in backquotes.
pub fn list(names: &[String]) -> String {
    if names.is_empty() {
        return "none".into();
    }
    let mut s: Vec<String> = names.iter().take(20).map(|n| format!("`{n}`")).collect();
    if names.len() > 20 {
        s.push(format!("and {} more", names.len() - 20));
    }
    s.join(", ")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn at(x: f64, yaw: f64) -> Rigid {
        Rigid {
            translation: DVec3::new(x, 0.0, 0.0),
            rotation: DQuat::from_rotation_z(yaw),
        }
    }

    #[test]
    fn chain_interpolates_each_moving_link() {
        let mut tf = TfTree::default();
        tf.add("map", "odom", 0, at(1.0, 0.0), true).unwrap();
        tf.add("odom", "base", 0, at(0.0, 0.0), false).unwrap();
        tf.add("odom", "base", 100, at(2.0, 0.5), false).unwrap();
        tf.add("base", "laser", 0, at(0.5, 0.0), true).unwrap();
        tf.finish();
        let p = tf.lookup("laser", "map", 50).unwrap();
        let yaw = 0.25f64;
        let want = DVec3::new(1.0 + 1.0 + 0.5 * yaw.cos(), 0.5 * yaw.sin(), 0.0);
        assert!((p.translation - want).length() < 1e-12, "{p:?}");
        assert!(p.rotation.angle_between(DQuat::from_rotation_z(yaw)) < 1e-12);
        // The inverse direction.
        let q = tf.lookup("map", "laser", 50).unwrap();
        assert!((q.then(p).translation).length() < 1e-12);
        assert!(matches!(
            tf.lookup("laser", "map", 101),
            Err(LookupError::Gap(_))
        ));
        assert!(matches!(
            tf.lookup("laser", "nowhere", 50),
            Err(LookupError::Tree(_))
        ));
    }

    #[test]
    fn a_cycle_is_named() {
        let mut tf = TfTree::default();
        tf.add("a", "b", 0, Rigid::IDENTITY, true).unwrap();
        tf.add("b", "c", 0, Rigid::IDENTITY, true).unwrap();
        tf.add("c", "a", 0, Rigid::IDENTITY, true).unwrap();
        tf.finish();
        match tf.lookup("c", "x", 0) {
            Err(LookupError::Tree(m)) => assert!(m.contains("x") || m.contains("cycle"), "{m}"),
            r => panic!("{r:?}"),
        }
        tf.add("x", "y", 0, Rigid::IDENTITY, true).unwrap();
        match tf.lookup("c", "x", 0) {
            Err(LookupError::Tree(m)) => assert!(m.contains("cycle"), "{m}"),
            r => panic!("{r:?}"),
        }
    }
}
