//! The arms an export can be solved for by name: every `NAME.urdf` in the
//! server's URDF folder (`--urdf-dir`, the repository's `urdf/` by default).

use std::path::PathBuf;

use serde::Serialize;

use crate::error::ApiError;

/// The largest URDF read from the folder (bytes), as for an uploaded one.
const MAX_URDF_BYTES: u64 = crate::BODY_LIMIT as u64;

/// A folder of named URDFs; none when the server has no folder.
#[derive(Debug, Clone, Default)]
pub struct UrdfLibrary {
    dir: Option<PathBuf>,
}

/// One arm of the library, as `GET /api/v1/urdfs` lists it.
#[derive(Debug, Clone, Serialize, utoipa::ToSchema)]
pub struct UrdfEntry {
    /// The file's name without `.urdf`: what `urdf_name` takes.
    pub name: String,
    /// The URDF's own robot name.
    pub robot: Option<String>,
    /// The movable joints of the chain to the default end.
    pub joints: Vec<String>,
    /// The joint the chain ends at by default: the tool frame (`tool0`, a
    /// TCP, a flange) where the URDF has one, never a gripper's finger.
    pub end_joint: Option<String>,
    /// Every link: `end_joint` takes any of them (or any joint's name).
    pub links: Vec<String>,
    /// Where a taught path is best centred in front of the arm, in the
    /// export's base frame (m), from `NAME.arm.json` beside the URDF;
    /// null where none is given. The UI places the accepted path there.
    pub comfortable_center_m: Option<[f64; 3]>,
    /// Why the file cannot be used, where it cannot.
    pub error: Option<String>,
}

impl UrdfLibrary {
    pub fn new(dir: Option<PathBuf>) -> Self {
        Self { dir }
    }

    /// Every `*.urdf` of the folder, by name, each parsed to show its chain.
    pub fn list(&self) -> Vec<UrdfEntry> {
        let Some(dir) = &self.dir else {
            return Vec::new();
        };
        let Ok(read) = std::fs::read_dir(dir) else {
            return Vec::new();
        };
        let mut names: Vec<String> = read
            .filter_map(|e| {
                let p = e.ok()?.path();
                (p.extension()? == "urdf").then(|| p.file_stem()?.to_str().map(str::to_owned))?
            })
            .filter(|n| valid_name(n))
            .collect();
        names.sort();
        names
            .into_iter()
            .map(|name| match self.load(&name) {
                Ok(text) => match silc_export::UrdfArm::new(&text, None) {
                    Ok(arm) => UrdfEntry {
                        comfortable_center_m: self.notes(&name).and_then(|n| n.center_m),
                        name,
                        robot: Some(arm.robot_name),
                        joints: arm.joint_names,
                        end_joint: Some(arm.end_joint),
                        links: arm.links,
                        error: None,
                    },
                    Err(e) => UrdfEntry {
                        name,
                        robot: None,
                        joints: Vec::new(),
                        end_joint: None,
                        links: Vec::new(),
                        comfortable_center_m: None,
                        error: Some(e.to_string()),
                    },
                },
                Err(e) => UrdfEntry {
                    name,
                    robot: None,
                    joints: Vec::new(),
                    end_joint: None,
                    links: Vec::new(),
                    comfortable_center_m: None,
                    error: Some(e.message),
                },
            })
            .collect()
    }

    /// `NAME.arm.json` beside the URDF, if there is a readable one (a
    /// broken one is said in the log).
    fn notes(&self, name: &str) -> Option<silc_export::ArmNotes> {
        let path = self.dir.as_ref()?.join(format!("{name}.arm.json"));
        let text = std::fs::read_to_string(&path).ok()?;
        silc_export::ArmNotes::parse(&text)
            .map_err(|e| tracing::warn!("{}: {e}", path.display()))
            .ok()
    }

    /// An export, a URDF named in it read from this library.
    ///
    /// # Errors
    /// As [`silc_export::render`]; an unknown URDF name (`urdf_name`).
    pub fn render(
        &self,
        request: &silc_export::ExportRequest,
        stored: silc_export::StoredPath,
        about: silc_export::About,
        progress: &silc_export::Progress,
    ) -> Result<silc_export::Rendered, silc_export::ExportError> {
        silc_export::render_with_progress(request, stored, about, |n| self.named(n), progress)
    }

    /// How much of `stored` the arm `request` names reaches where it is
    /// placed, the URDF read from this library.
    ///
    /// # Errors
    /// As [`silc_export::reach`]; an unknown URDF name (`urdf_name`).
    pub fn reach(
        &self,
        request: &silc_export::ExportRequest,
        stored: silc_export::StoredPath,
    ) -> Result<silc_export::ReachReport, silc_export::ExportError> {
        silc_export::reach(request, stored, |n| self.named(n))
    }

    /// The URDF named `name` and its datasheet, as the export pipeline
    /// asks for them.
    fn named(&self, name: &str) -> Result<silc_export::NamedArm, silc_export::ExportError> {
        let urdf = self
            .load(name)
            .map_err(|e| silc_export::ExportError::invalid("urdf_name", e.message))?;
        Ok(silc_export::NamedArm::new(urdf, self.notes(name).as_ref()))
    }

    /// The text of the URDF named `name`.
    ///
    /// # Errors
    /// A name that is not a plain file name (422), no such URDF (422, with
    /// the names there are), a file that cannot be read.
    pub fn load(&self, name: &str) -> Result<String, ApiError> {
        if !valid_name(name) {
            return Err(ApiError::invalid(
                "urdf_name",
                "letters, digits, '-' and '_' only (the file name without .urdf)",
            ));
        }
        let Some(dir) = &self.dir else {
            return Err(ApiError::invalid(
                "urdf_name",
                "this server has no URDF folder (--urdf-dir); send the URDF itself",
            ));
        };
        let path = dir.join(format!("{name}.urdf"));
        let meta = std::fs::metadata(&path).map_err(|_| {
            let known: Vec<String> = self.list().into_iter().map(|e| e.name).collect();
            let known = if known.is_empty() {
                format!("{} holds no .urdf file", dir.display())
            } else {
                format!("known: {}", known.join(", "))
            };
            ApiError::invalid("urdf_name", format!("no URDF named {name:?}; {known}"))
        })?;
        if meta.len() > MAX_URDF_BYTES {
            return Err(ApiError::invalid(
                "urdf_name",
                "the URDF file is over 1 MiB",
            ));
        }
        std::fs::read_to_string(&path)
            .map_err(|e| ApiError::internal(format!("{}: {e}", path.display())))
    }
}

fn valid_name(name: &str) -> bool {
    !name.is_empty()
        && name.len() <= 64
        && name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_')
}
