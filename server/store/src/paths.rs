//! Where the default study database lives.

use std::path::PathBuf;

/// File name of the default database inside the data folder.
pub const DATABASE_FILE: &str = "jetcodesign.db";

/// `$XDG_DATA_HOME/jetcodesign/jetcodesign.db`, else `$HOME/.local/share/jetcodesign/jetcodesign.db`,
/// else `./jetcodesign.db` when neither variable is set.
pub fn default_database_path() -> PathBuf {
    let non_empty = |name: &str| std::env::var_os(name).filter(|v| !v.is_empty());
    if let Some(data) = non_empty("XDG_DATA_HOME") {
        return PathBuf::from(data).join("jetcodesign").join(DATABASE_FILE);
    }
    if let Some(home) = non_empty("HOME") {
        return PathBuf::from(home)
            .join(".local/share/jetcodesign")
            .join(DATABASE_FILE);
    }
    PathBuf::from(DATABASE_FILE)
}
