//! The docking geometry of Fig. 17: the station's face with its Ø130 mm hole
//! 145 mm from the marker centre (section 6.1.1, as the renderer's
//! [`Station`] draws it) and the vehicle's 8 × 6 mm rod on its right-hand
//! side; whether the rod's tip has entered the hole or struck the face.

use serde::Serialize;

use seadock_core::geometry::{MarkerPose, Point, Vehicle};
use seadock_sim::Station;

/// The vehicle's docking rod, Σ_H.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Rod {
    /// The rod's tip in Σ_H, mm: ahead of the cameras on the vehicle's right,
    /// level with the hole when the marker is centred (y = 145 mm).
    pub tip_mm: [f64; 3],
    /// Cross-section, mm (Fig. 17: 8 × 6 mm).
    pub section_mm: [f64; 2],
}

impl Default for Rod {
    /// The tip 380 mm ahead of Σ_H: it meets the face (50 mm behind the
    /// marker centre) when the marker is 330 mm away, past the docking
    /// stage's 350 mm, so that the completion stage makes the insertion.
    fn default() -> Self {
        Rod {
            tip_mm: [380.0, 145.0, 0.0],
            section_mm: [8.0, 6.0],
        }
    }
}

impl Rod {
    /// Half the diagonal of the cross-section, mm: how far the rod reaches
    /// from its axis in any direction.
    pub fn half_diagonal_mm(&self) -> f64 {
        self.section_mm[0].hypot(self.section_mm[1]) / 2.0
    }
}

/// Where the rod's tip is with respect to the station's face.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct TipPlacement {
    /// Distance of the tip in front of the face along −x_M, mm (negative:
    /// through the face's plane).
    pub gap_mm: f64,
    /// Distance of the rod's axis from the hole's axis, mm.
    pub offset_mm: f64,
}

/// What the rod's tip did in one step.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Contact {
    /// Still in front of the face.
    Free,
    /// Crossed the face's plane inside the hole's clearance: docked.
    Entered,
    /// Crossed the face's plane on the panel outside the clearance.
    Struck,
}

/// The station and the rod.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct DockGeometry {
    /// The station's face (the renderer's).
    #[serde(skip)]
    pub station: Station,
    /// The vehicle's rod.
    pub rod: Rod,
}

impl DockGeometry {
    /// Radial room between the rod and the hole's rim, mm.
    pub fn clearance_mm(&self) -> f64 {
        self.station.hole_radius_mm - self.rod.half_diagonal_mm()
    }

    /// The tip's placement with the marker at `pose` (Σ_M in Σ_H).
    pub fn placement(&self, pose: &MarkerPose) -> TipPlacement {
        let [tx, ty, tz] = self.rod.tip_mm;
        let tip: Point<Vehicle> = Point::new(tx, ty, tz);
        let m = pose.inverse().apply(&tip);
        let p = m.mm();
        let [hy, hz] = self.station.hole_center_mm;
        TipPlacement {
            gap_mm: self.station.panel_offset_mm - p.x,
            offset_mm: (p.y - hy).hypot(p.z - hz),
        }
    }

    /// Whether the tip, moving from `before` to `after`, entered the hole,
    /// struck the face or is still free. A tip that crosses the plane away
    /// from the panel (beyond its edges) is free.
    pub fn contact(
        &self,
        before: &TipPlacement,
        after: &TipPlacement,
        pose: &MarkerPose,
    ) -> Contact {
        if !(before.gap_mm > 0.0 && after.gap_mm <= 0.0) {
            return Contact::Free;
        }
        if after.offset_mm <= self.clearance_mm() {
            return Contact::Entered;
        }
        let [tx, ty, tz] = self.rod.tip_mm;
        let tip: Point<Vehicle> = Point::new(tx, ty, tz);
        let p = *pose.inverse().apply(&tip).mm();
        let s = &self.station;
        let on_panel = (p.y - s.panel_center_mm[0]).abs() <= s.panel_half_width_mm
            && (p.z - s.panel_center_mm[1]).abs() <= s.panel_half_height_mm;
        if on_panel {
            Contact::Struck
        } else {
            Contact::Free
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{UnitQuaternion, Vector3};

    fn at(x: f64, y: f64, z: f64) -> MarkerPose {
        MarkerPose::from_parts(Vector3::new(x, y, z), UnitQuaternion::identity())
    }

    #[test]
    fn a_centred_rod_meets_the_face_at_330_mm_inside_the_hole() {
        let g = DockGeometry::default();
        let far = g.placement(&at(331.0, 0.0, 0.0));
        let near = g.placement(&at(329.0, 0.0, 0.0));
        assert!((far.gap_mm - 1.0).abs() < 1e-9 && near.offset_mm < 1e-9);
        assert_eq!(
            g.contact(&far, &near, &at(329.0, 0.0, 0.0)),
            Contact::Entered
        );
        // The clearance: Ø130 mm hole, 8 × 6 mm rod.
        assert!((g.clearance_mm() - 60.0).abs() < 1e-9);
    }

    #[test]
    fn a_rod_off_the_hole_strikes_the_face_and_one_short_of_it_is_free() {
        let g = DockGeometry::default();
        // The marker 70 mm to starboard: the rod is 70 mm left of the hole.
        let (a, b) = (at(331.0, 70.0, 0.0), at(329.0, 70.0, 0.0));
        let (pa, pb) = (g.placement(&a), g.placement(&b));
        assert!((pb.offset_mm - 70.0).abs() < 1e-9);
        assert_eq!(g.contact(&pa, &pb, &b), Contact::Struck);
        let c = at(335.0, 0.0, 0.0);
        assert_eq!(g.contact(&pa, &g.placement(&c), &c), Contact::Free);
    }
}
