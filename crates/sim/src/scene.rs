//! What the cameras look at besides the marker: the docking station's face,
//! the water and the light, as one serde-deserialisable configuration.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::lighting::Lighting;
use crate::water::{Radiance, WaterConfig};

/// The docking station's face: a panel behind the marker with the docking hole.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Station {
    /// The panel lies in the plane `x_M = panel_offset_mm`, facing −x_M (the vehicle).
    pub panel_offset_mm: f64,
    /// Centre of the panel in its plane, `(y_M, z_M)` mm (the marker sits
    /// off-centre on a panel offset from it).
    pub panel_center_mm: [f64; 2],
    /// Half the panel's extent along y_M, mm.
    pub panel_half_width_mm: f64,
    /// Half the panel's extent along z_M, mm.
    pub panel_half_height_mm: f64,
    /// Centre of the docking hole in the panel, `(y_M, z_M)` mm.
    pub hole_center_mm: [f64; 2],
    /// Radius of the docking hole, mm.
    pub hole_radius_mm: f64,
    /// Linear albedo of the panel.
    pub panel_albedo: Radiance,
}

impl Default for Station {
    /// Section 6.1.1: the Ø130 mm hole 145 mm from the marker centre, on the
    /// station's left (the vehicle's starboard, where its rod is, Fig. 17).
    fn default() -> Self {
        Station {
            panel_offset_mm: 50.0,
            panel_center_mm: [0.0, 0.0],
            panel_half_width_mm: 300.0,
            panel_half_height_mm: 500.0,
            hole_center_mm: [145.0, 0.0],
            hole_radius_mm: 65.0,
            panel_albedo: [0.42, 0.42, 0.40],
        }
    }
}

/// The scene a [`Renderer`](crate::Renderer) draws around the marker: the
/// station, the water between everything and the light sources. Every part
/// has a default (the tank of section 5.1 in clear water), so a scene file
/// names only what it changes.
///
/// ```
/// use seadock_sim::{SceneConfig, WaterConfig};
/// let scene: SceneConfig = toml::from_str(r#"
///     [water]
///     kind = "clear"
///     [[lighting.lamps]]
///     half_angle_deg = 25.0
/// "#).unwrap();
/// assert_eq!(scene.water, WaterConfig::default());
/// assert_eq!(scene.lighting.lamps.len(), 1);
/// assert_eq!(scene.station, SceneConfig::default().station);
/// ```
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SceneConfig {
    /// The docking station's face.
    pub station: Station,
    /// The water the cameras look through.
    pub water: WaterConfig,
    /// The light sources.
    pub lighting: Lighting,
}

/// A scene file that cannot be used, named by its path.
#[derive(Debug, thiserror::Error)]
pub enum SceneError {
    /// The file cannot be read.
    #[error("{}: {source}", path.display())]
    Io {
        /// The scene file.
        path: PathBuf,
        /// What the operating system said.
        source: std::io::Error,
    },
    /// The file is not a scene: bad TOML, an unknown field, a wrong value.
    #[error("{}: {message}", path.display())]
    Invalid {
        /// The scene file.
        path: PathBuf,
        /// What is wrong, with its line, on one line.
        message: String,
    },
}

impl SceneConfig {
    /// Reads a scene from a TOML file; every part it leaves out keeps its
    /// default, a field it misspells is refused.
    pub fn load(path: &Path) -> Result<SceneConfig, SceneError> {
        let text = std::fs::read_to_string(path).map_err(|source| SceneError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        toml::from_str(&text).map_err(|e| SceneError::Invalid {
            path: path.to_path_buf(),
            message: seadock_core::error::toml_error(&text, &e),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_empty_scene_file_is_the_default_scene_and_typos_are_refused() {
        let scene: SceneConfig = toml::from_str("").unwrap();
        assert_eq!(scene, SceneConfig::default());
        let bad = toml::from_str::<SceneConfig>("[water]\nkind = \"clear\"\nveiling = 1\n");
        assert!(bad.is_err());
        assert!(toml::from_str::<SceneConfig>("[staton]\n").is_err());
        let moved: SceneConfig = toml::from_str("[station]\nhole_radius_mm = 80.0\n").unwrap();
        assert_eq!(moved.station.hole_radius_mm, 80.0);
        assert_eq!(
            moved.station.panel_offset_mm,
            Station::default().panel_offset_mm
        );
    }

    #[test]
    fn a_scene_file_names_its_water_and_its_errors_name_the_file() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("harbour.toml");
        std::fs::write(&path, "[water]\nkind = \"jerlov\"\nwater_type = \"7C\"\n").unwrap();
        let scene = SceneConfig::load(&path).unwrap();
        assert_eq!(scene.water, "7C".parse().unwrap());
        std::fs::write(&path, "[water]\nkind = \"turbid\"\nftu = 10.0\nmud = 1\n").unwrap();
        let e = SceneConfig::load(&path).unwrap_err().to_string();
        assert!(
            e.contains("harbour.toml") && e.contains("line ") && !e.contains('\n'),
            "{e}"
        );
        let e = SceneConfig::load(&dir.path().join("none.toml")).unwrap_err();
        assert!(matches!(e, SceneError::Io { .. }) && e.to_string().contains("none.toml"));
    }
}
