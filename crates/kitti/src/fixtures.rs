//! Where the real KITTI fixtures are, for tests and the demo: `$FUSENAV_KITTI`
//! when set, else `../shared/kitti` beside the workspace.

use std::path::PathBuf;

/// The fixture folder, or a message saying what is missing.
pub fn kitti_fixtures() -> Result<PathBuf, String> {
    let (path, origin) = match std::env::var_os("FUSENAV_KITTI") {
        Some(p) => (PathBuf::from(p), "$FUSENAV_KITTI"),
        None => (
            PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/kitti"),
            "the default location ../shared/kitti beside the repository",
        ),
    };
    if path.join("raw").is_dir() && path.join("odometry").is_dir() {
        Ok(path)
    } else {
        Err(format!(
            "the real KITTI fixtures are missing: {} ({origin}) has no raw/ and odometry/ folders; \
             set FUSENAV_KITTI to the folder that holds them",
            path.display()
        ))
    }
}
